//! The policy-gradient signal of REINFORCE and TNPG: each step's cost-to-go G_t minus a
//! baseline b_t, the batch's mean at step t or a linear b(s) fitted on the iteration before.

use crate::error::{Error, Result};
use crate::imitation::baseline::LinearBaseline;
use crate::imitation::config::RlBaseline;
use crate::imitation::learner::Ctx;
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout, Record, RollIn};
use crate::imitation::task::Task;
use crate::imitation::trajectory::Trajectory;
use serde::{Deserialize, Serialize};

/// `episodes` of the learner's own (alpha = 0) on the iteration's sampled instances: what a
/// policy-gradient learner reads.
pub fn learner_episodes<T: Task>(
    ctx: &Ctx<'_, T>,
    params: &[f32],
    episodes: usize,
) -> Result<Vec<Trajectory>> {
    let actor = NnActor {
        policy: ctx.policy,
        params,
    };
    rollout(
        ctx.task,
        Some(&actor),
        &ctx.sample_instances(episodes, 0),
        RollIn::Mixture { alpha: 0.0 },
        Record::default(),
        ctx.seed,
        ctx.cfg.threads,
    )
}

/// The baseline's state between iterations (what a checkpoint keeps).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Returns {
    linear: Option<LinearBaseline>,
}

/// The linear baseline's ridge (rllab's).
const RIDGE: f64 = 1e-5;

impl Returns {
    /// G_t - b_t for every step of every trajectory; with the linear baseline, refits it on
    /// this batch's returns for the next iteration (the batch mean stands in before the first
    /// fit).
    pub fn advantages(
        &mut self,
        kind: RlBaseline,
        trajectories: &[&Trajectory],
        iteration: usize,
    ) -> Result<Vec<Vec<f64>>> {
        let to_go: Vec<Vec<f64>> = trajectories
            .iter()
            .map(|t| {
                let mut g = t.costs.clone();
                for i in (0..g.len().saturating_sub(1)).rev() {
                    g[i] += g[i + 1];
                }
                g
            })
            .collect();
        if let Some((b, t)) = to_go
            .iter()
            .enumerate()
            .find_map(|(b, g)| g.iter().position(|v| !v.is_finite()).map(|t| (b, t)))
        {
            return Err(Error::invalid(format!(
                "iteration {iteration}: the cost-to-go of episode {b} at step {t} is not finite"
            )));
        }
        let fitted = self.linear.as_ref().filter(|l| l.is_fitted());
        let out = match (kind, fitted) {
            (RlBaseline::Linear, Some(l)) => trajectories
                .iter()
                .zip(&to_go)
                .map(|(tr, g)| {
                    g.iter()
                        .enumerate()
                        .map(|(t, &v)| {
                            let obs = tr.obs.row(t).to_slice().expect("contiguous rows");
                            v - l.predict(obs, t)
                        })
                        .collect()
                })
                .collect(),
            _ => {
                let t_max = to_go.iter().map(|g| g.len()).max().unwrap_or(0);
                let mean: Vec<f64> = (0..t_max)
                    .map(|t| {
                        let (s, n) = to_go
                            .iter()
                            .filter(|g| g.len() > t)
                            .fold((0.0, 0.0), |(s, n), g| (s + g[t], n + 1.0));
                        s / n
                    })
                    .collect();
                to_go
                    .iter()
                    .map(|g| g.iter().enumerate().map(|(t, &v)| v - mean[t]).collect())
                    .collect()
            }
        };
        if kind == RlBaseline::Linear {
            let obs_dim = trajectories.first().map_or(0, |t| t.obs.ncols());
            let mut rows = Vec::new();
            for (tr, g) in trajectories.iter().zip(&to_go) {
                for (t, &v) in g.iter().enumerate() {
                    rows.push((tr.obs.row(t).to_slice().expect("contiguous rows"), t, v));
                }
            }
            let mut l = self
                .linear
                .take()
                .unwrap_or_else(|| LinearBaseline::new(obs_dim, RIDGE));
            l.fit(&rows)?;
            self.linear = Some(l);
        }
        Ok(out)
    }
}
