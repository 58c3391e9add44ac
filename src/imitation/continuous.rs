//! The roll-out engine of a continuous task: the same roll-ins as the discrete engine
//! ([`RollIn`]), over real action vectors. The learner's Gaussian is stepped at every step
//! (also when the expert acts, so that a recurrent policy reads the whole history); a sampled
//! action is its mean plus its standard deviation times a normal draw from the episode's own
//! generator, so a batch is reproducible whatever the number of threads.

use super::parallel::episode_rng;
use super::task::{ActionSpace, Task};
use super::trajectory::{running_rows, Actor, Record, RollIn, Trajectory};
use crate::error::{Error, Result};
use ndarray::Array2;
use rand::rngs::StdRng;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

/// One episode's rows as they are recorded.
struct Rows {
    obs: Vec<f32>,
    actions: Vec<f32>,
    proposals: Vec<f32>,
    expert: Vec<f32>,
    costs: Vec<f64>,
}

/// One step-synchronous batch of a continuous task; `episodes[k]` is the index of its episode
/// `k` in the whole call (what keys its generator).
pub(crate) fn rollout_batch<T: Task, P: Actor>(
    task: &T,
    actor: Option<&P>,
    instances: &[usize],
    episodes: &[usize],
    roll_in: RollIn,
    record: Record,
    seed: u64,
) -> Result<Vec<Trajectory>> {
    let ActionSpace::Continuous { low, high } = task.action_space() else {
        return Err(Error::invalid("the continuous engine got a discrete task"));
    };
    if record.expert_q {
        return Err(Error::invalid(
            "Q* of every action needs a discrete task; a continuous task's Q* is estimated by \
             rolling the expert out (imitation::monte_carlo)",
        ));
    }
    let (d, od, b) = (low.len(), task.obs_dim(), instances.len());
    let mut rngs: Vec<StdRng> = episodes.iter().map(|&e| episode_rng(seed, e)).collect();
    let resets: Vec<u64> = rngs.iter_mut().map(|r| r.random()).collect();
    let mut states: Vec<T::State> = instances
        .iter()
        .zip(&resets)
        .map(|(&i, &r)| task.reset(i, r))
        .collect();
    let mut rows: Vec<Rows> = (0..b)
        .map(|_| Rows {
            obs: Vec::new(),
            actions: Vec::new(),
            proposals: Vec::new(),
            expert: Vec::new(),
            costs: Vec::new(),
        })
        .collect();
    let mut memory = match actor {
        Some(a) => Some(a.start(&states.iter().map(|s| task.context(s)).collect::<Vec<_>>())?),
        None => None,
    };
    // `live[i]`: the episode that row i of the actor's batch steps (see `running_rows`).
    let mut live: Vec<usize> = (0..b).collect();
    let mut expert = vec![0f32; d];
    let mut action = vec![0f32; d];
    let mut proposal = vec![0f32; d];
    let proposes = actor.is_some() && matches!(roll_in, RollIn::Mixture { .. });
    loop {
        let (running, _) = running_rows(actor, memory.as_mut(), &mut live, |k| {
            task.is_done(&states[k])
        })?;
        if running.is_empty() {
            break;
        }
        let mut obs = Array2::<f32>::zeros((live.len(), od));
        for &i in &running {
            let row = obs.row_mut(i).into_slice().expect("contiguous");
            task.observe(&states[live[i]], row);
        }
        let gaussian = match (actor, memory.as_mut()) {
            (Some(a), Some(m)) => Some(a.gaussian(m, obs.view())?),
            _ => None,
        };
        if let Some((mean, log_std)) = &gaussian {
            if mean.dim() != (live.len(), d) || log_std.len() != d {
                return Err(Error::invalid(format!(
                    "the policy gives {:?} means and {} log-stds for {} episodes of a \
                     {d}-dimensional action",
                    mean.dim(),
                    log_std.len(),
                    live.len()
                )));
            }
        }
        for &i in &running {
            let k = live[i];
            let wants_expert = record.expert_action || matches!(roll_in, RollIn::Mixture { .. });
            if wants_expert {
                task.expert_continuous(&states[k], &mut expert)?;
            }
            let rng = &mut rngs[k];
            match roll_in {
                RollIn::Uniform => {
                    for (a, (lo, hi)) in action.iter_mut().zip(low.iter().zip(&high)) {
                        *a = lo + (hi - lo) * rng.random::<f32>();
                    }
                }
                RollIn::Greedy => {
                    let (mean, _) = gaussian.as_ref().expect("an actor");
                    action.copy_from_slice(mean.row(i).as_slice().expect("contiguous"));
                }
                RollIn::Mixture { alpha } => {
                    // Draw the coin and the noise whoever acts, so the stream does not depend
                    // on alpha; the learner's sample is kept as the step's proposal.
                    let coin = rng.random::<f64>();
                    let noise: Vec<f64> = (0..d).map(|_| StandardNormal.sample(rng)).collect();
                    if let Some((mean, log_std)) = &gaussian {
                        for (j, a) in proposal.iter_mut().enumerate() {
                            *a = mean[[i, j]] + log_std[j].exp() * noise[j] as f32;
                        }
                        rows[k].proposals.extend_from_slice(&proposal);
                    }
                    if coin < alpha {
                        action.copy_from_slice(&expert);
                    } else {
                        action.copy_from_slice(&proposal);
                    }
                }
            }
            let r = &mut rows[k];
            r.obs
                .extend_from_slice(obs.row(i).as_slice().expect("contiguous"));
            if record.expert_action {
                r.expert.extend_from_slice(&expert);
            }
            let cost = task
                .step_continuous(&mut states[k], &action)
                .map_err(|e| Error::invalid(format!("instance {}: {e}", instances[k])))?;
            r.actions.extend_from_slice(&action);
            r.costs.push(cost);
        }
    }
    let shape = |v: Vec<f32>, t: usize, w: usize| {
        Array2::from_shape_vec((t, w), v).expect("rows of equal width")
    };
    Ok(rows
        .into_iter()
        .enumerate()
        .map(|(k, r)| {
            let t = r.costs.len();
            Trajectory {
                instance: instances[k],
                reset_seed: resets[k],
                context: task.context(&states[k]).map(|c| c.to_owned()),
                obs: shape(r.obs, t, od),
                legal: Array2::from_elem((t, 0), true),
                actions: Vec::new(),
                vectors: Some(shape(r.actions, t, d)),
                costs: r.costs,
                expert_q: None,
                expert_actions: None,
                expert_vectors: record.expert_action.then(|| shape(r.expert, t, d)),
                proposals: proposes.then(|| shape(r.proposals, t, d)),
                probs: None,
                outcome: task.outcome(&states[k]),
            }
        })
        .collect())
}
