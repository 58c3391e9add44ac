//! Validation of each algorithm's `[algo]` settings, once, into the errors that name their key.

use super::algo::{AlgoConfig, ContinuousSettings};
use super::place::KeyError;
use super::AlphaSchedule;
use crate::nn::{AdamConfig, NaturalConfig, NaturalGradient};

/// A failed check of `[algo]`: the key under it, dotted, and the message.
type Checked<T = ()> = std::result::Result<T, KeyError>;

fn bad<T>(key: &str, msg: String) -> Checked<T> {
    Err(KeyError::new(format!("algo.{key}"), msg))
}

fn check_continuous(c: &ContinuousSettings, iterations: usize) -> Checked {
    if c.switches == 0 {
        return bad(
            "continuous.switches",
            "continuous.switches must be at least 1".into(),
        );
    }
    if !(c.ridge.is_finite() && c.ridge > 0.0) {
        let m = format!("continuous.ridge must be positive, got {}", c.ridge);
        return bad("continuous.ridge", m);
    }
    if c.clone_steps == 0 {
        let m = "continuous.clone_steps must be at least 1".into();
        return bad("continuous.clone_steps", m);
    }
    if c.clone_iterations >= iterations {
        let m = format!(
            "continuous.clone_iterations ({}) must be below iterations ({iterations})",
            c.clone_iterations
        );
        return Err(KeyError::new("algo.continuous.clone_iterations", m).or_at("iterations"));
    }
    Ok(())
}

fn check_episodes(k: usize) -> Checked {
    if k == 0 {
        return bad("episodes", "episodes (K) must be at least 1".into());
    }
    super::check_size(
        "episodes",
        k,
        super::MAX_EPISODES,
        "an iteration holds every episode's trajectory",
    )
    .or_else(|m| bad("episodes", m))
}

fn check_alpha(a: &AlphaSchedule) -> Checked {
    for (key, v) in [("initial", a.initial), ("decay", a.decay)] {
        if !(0.0..=1.0).contains(&v) {
            let m = format!(
                "alpha initial {} and decay {} must be in [0, 1]",
                a.initial, a.decay
            );
            return bad(&format!("alpha.{key}"), m);
        }
    }
    Ok(())
}

fn check_entropy(tau: f64) -> Checked {
    if !(tau.is_finite() && tau >= 0.0) {
        return bad(
            "entropy",
            format!("entropy must be finite and >= 0, got {tau}"),
        );
    }
    Ok(())
}

fn check_steps(steps: usize) -> Checked {
    if steps == 0 {
        return bad("steps", "steps must be at least 1".into());
    }
    Ok(())
}

/// The current policy's advantages by roll-outs: `states` per trajectory, `rollouts` each.
fn check_roll_outs(states: usize, rollouts: usize) -> Checked {
    if states == 0 || rollouts == 0 {
        let key = if states == 0 { "states" } else { "rollouts" };
        return bad(key, format!("{key} must be at least 1"));
    }
    let per_state = "roll-outs per state";
    super::check_size("states", states, super::MAX_EPISODES, per_state)
        .or_else(|m| bad("states", m))?;
    super::check_size("rollouts", rollouts, 1000, "roll-outs per state and action")
        .or_else(|m| bad("rollouts", m))
}

/// Adam settings with the schedule and input dropout that go with them.
fn check_adam(
    adams: &[(&str, &AdamConfig)],
    lr_final: f64,
    weight_decay: f64,
    input_dropout: f64,
) -> Checked {
    for (name, adam) in adams {
        if let Some((key, m)) = adam.invalid_field() {
            return bad(&format!("{name}.{key}"), format!("{name}: {m}"));
        }
    }
    if !(0.0..1.0).contains(&input_dropout) {
        let m = format!("input_dropout must be in [0, 1), got {input_dropout}");
        return bad("input_dropout", m);
    }
    if !(lr_final > 0.0 && lr_final <= 1.0) {
        return bad(
            "lr_final",
            format!("lr_final must be in (0, 1], got {lr_final}"),
        );
    }
    if !(weight_decay.is_finite() && weight_decay >= 0.0) {
        let m = format!("weight_decay must be finite and >= 0, got {weight_decay}");
        return bad("weight_decay", m);
    }
    let lr = adams.iter().map(|(_, a)| a.lr).fold(0.0, f64::max);
    if weight_decay * lr >= 1.0 {
        let m = format!("weight_decay {weight_decay} times the learning rate must stay below 1");
        return bad("weight_decay", m);
    }
    Ok(())
}

/// The natural gradient's solver, or the error of the first invalid key of `[algo.natural]`.
fn build_natural(n: &NaturalConfig) -> Checked<NaturalGradient> {
    if let Some((key, m)) = n.invalid_field() {
        return bad(&format!("natural.{key}"), format!("natural: {m}"));
    }
    n.build()
        .or_else(|e| bad("natural", format!("natural: {e}")))
}

/// Checks `algo`'s settings for a run of `iterations`; builds the natural gradient's solver.
pub(super) fn check(algo: &AlgoConfig, iterations: usize) -> Checked<Option<NaturalGradient>> {
    match algo {
        AlgoConfig::Aggrevated(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_entropy(s.entropy)?;
            check_steps(s.steps)?;
            check_continuous(&s.continuous, iterations)?;
            check_adam(
                &[("adam", &s.adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
        }
        AlgoConfig::AggrevatedNatural(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_entropy(s.entropy)?;
            check_steps(s.steps)?;
            check_continuous(&s.continuous, iterations)?;
            return build_natural(&s.natural).map(Some);
        }
        AlgoConfig::Sl(s) => {
            check_episodes(s.episodes)?;
            check_adam(
                &[("adam", &s.adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
        }
        AlgoConfig::SlRl(s) => {
            check_episodes(s.episodes)?;
            check_adam(
                &[("adam", &s.adam), ("rl_adam", &s.rl_adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
            if s.sl_iterations >= iterations {
                let m = format!(
                    "sl_iterations ({}) must be below iterations ({iterations})",
                    s.sl_iterations
                );
                return Err(KeyError::new("algo.sl_iterations", m).or_at("iterations"));
            }
        }
        AlgoConfig::Rl(s) => {
            check_episodes(s.episodes)?;
            check_adam(&[("adam", &s.adam)], s.lr_final, s.weight_decay, 0.0)?;
        }
        AlgoConfig::Tnpg(s) => {
            check_episodes(s.episodes)?;
            return build_natural(&s.natural).map(Some);
        }
        AlgoConfig::Aggrevate(s) => {
            check_entropy(s.entropy)?;
            return check(&AlgoConfig::Dagger(s.parts().0), iterations);
        }
        AlgoConfig::Dagger(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_steps(s.steps)?;
            check_adam(
                &[("adam", &s.adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
        }
        AlgoConfig::Cpi(s) => {
            check_episodes(s.episodes)?;
            check_steps(s.steps)?;
            check_entropy(s.entropy)?;
            check_adam(&[("adam", &s.adam)], 1.0, 0.0, 0.0)?;
            check_roll_outs(s.states, s.rollouts)?;
            if !(s.eta.is_finite() && (0.0..=1.0).contains(&s.eta)) {
                let m = format!(
                    "eta must be 0 (the step 1 / (n + 1)) or in (0, 1], got {}",
                    s.eta
                );
                return bad("eta", m);
            }
        }
        AlgoConfig::Boosting(s) => {
            check_episodes(s.episodes)?;
            check_steps(s.steps)?;
            check_adam(&[("adam", &s.adam)], 1.0, 0.0, 0.0)?;
            if !(s.eta.is_finite() && s.eta > 0.0) {
                return bad("eta", format!("eta must be finite and > 0, got {}", s.eta));
            }
        }
        AlgoConfig::Npg(s) => {
            check_episodes(s.episodes)?;
            check_roll_outs(s.states, s.rollouts)?;
            for (key, v) in [("lambda", s.lambda), ("max_kl", s.max_kl)] {
                if !(v.is_finite() && v > 0.0) {
                    return bad(key, format!("{key} must be finite and > 0, got {v}"));
                }
            }
        }
        AlgoConfig::Random(_) => {}
    }
    Ok(None)
}
