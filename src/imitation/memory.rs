//! The memory a training run holds for its parameters, estimated from the config and the
//! policy's size before any of it is allocated, so that a run too large for the machine is an
//! error naming its keys instead of an out-of-memory abort hours in.

use super::config::{AlgoConfig, TrainConfig};
use crate::error::Result;

/// Bytes of one `f32` parameter vector of `d` entries.
fn vector(d: usize) -> u128 {
    4 * d as u128
}

/// What a run of `cfg` holds for a policy of `d` parameters: the parameters, the best ones,
/// the gradient and the Polyak average (when on), the learner's Adam moments, and the
/// natural gradient's K x P score matrix (the largest: K = 50 at `hidden = 4096` is tens of
/// GB). Activations of the roll-outs scale with the data, not the policy, and are left out.
pub fn training_bytes(cfg: &TrainConfig, d: usize) -> u128 {
    let run = 3 + usize::from(cfg.average > 0.0);
    // Each Adam keeps two moments; AggreVaTeD keeps one for its update and one for its
    // behaviour-cloning iterations.
    let (adams, scored) = match &cfg.algo {
        AlgoConfig::Aggrevated(_) => (2, 0),
        AlgoConfig::AggrevatedNatural(s) => (1, s.episodes),
        AlgoConfig::Tnpg(s) => (0, s.episodes),
        AlgoConfig::Sl(_)
        | AlgoConfig::SlRl(_)
        | AlgoConfig::Rl(_)
        | AlgoConfig::Dagger(_)
        | AlgoConfig::Aggrevate(_)
        | AlgoConfig::Cpi(_)
        | AlgoConfig::Boosting(_) => (1, 0),
        // The fit's score rows, one per sampled state and action (two actions counted).
        AlgoConfig::Npg(s) => (0, s.episodes * s.states * 2),
        AlgoConfig::Random(_) => (0, 0),
    };
    vector(d) * (run + 2 * adams + scored) as u128
}

/// Error unless a run of `cfg` on a policy of `d` parameters fits the memory the machine has
/// available now, naming the keys that set its size.
pub fn check_training_memory(cfg: &TrainConfig, d: usize) -> Result<()> {
    check_against(cfg, d, crate::process::available_memory())
}

fn check_against(cfg: &TrainConfig, d: usize, available: Option<u64>) -> Result<()> {
    let what = match cfg.algo.episodes() {
        Some(k)
            if matches!(
                cfg.algo,
                AlgoConfig::AggrevatedNatural(_) | AlgoConfig::Tnpg(_)
            ) =>
        {
            format!(
                "{} with episodes = {k} on a policy of {d} parameters (its {k} x {d} score \
                 matrix; policy.hidden sets the parameters)",
                cfg.algo().name()
            )
        }
        _ => format!(
            "{} on a policy of {d} parameters (policy.hidden sets them)",
            cfg.algo().name()
        ),
    };
    crate::process::check_fits(&what, training_bytes(cfg, d), available)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imitation::Algo;

    #[test]
    fn the_estimate_counts_each_vector_the_learner_keeps() {
        let d = 1000;
        let mut natural = TrainConfig::for_algo(Algo::AggrevatedNatural);
        natural.algo.set_episodes(50).unwrap();
        natural.average = 0.0;
        // Parameters, best, gradient; one Adam; 50 score rows.
        assert_eq!(training_bytes(&natural, d), 4 * 1000 * (3 + 2 + 50));
        let mut regular = TrainConfig::for_algo(Algo::Aggrevated);
        regular.average = 0.9;
        assert_eq!(training_bytes(&regular, d), 4 * 1000 * (4 + 4));
        let mut random = TrainConfig::for_algo(Algo::Random);
        random.average = 0.0;
        assert_eq!(training_bytes(&random, d), 4 * 1000 * 3);
    }

    #[test]
    fn a_score_matrix_beyond_the_memory_is_refused_naming_its_keys() {
        let mut natural = TrainConfig::for_algo(Algo::AggrevatedNatural);
        natural.algo.set_episodes(50).unwrap();
        let d = 160_000_000;
        let e = check_against(&natural, d, Some(24 << 30))
            .unwrap_err()
            .to_string();
        assert!(e.contains("episodes = 50"), "{e}");
        assert!(e.contains("50 x 160000000 score matrix"), "{e}");
        assert!(e.contains("policy.hidden"), "{e}");
        assert!(e.contains("24.0 GiB available"), "{e}");
        // The same policy with the regular gradient fits.
        let regular = TrainConfig::for_algo(Algo::Aggrevated);
        assert!(check_against(&regular, d, Some(24 << 30)).is_ok());
        // Unknown memory: no check.
        assert!(check_against(&natural, d, None).is_ok());
    }
}
