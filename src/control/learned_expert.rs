//! A trained learner as the expert: iterated policy improvement without an optimal expert
//! (issue 32). A `train --env` model file of a reactive policy (MLP or linear) acts greedily
//! on the expert observation, and its Q(s, a) is measured, not estimated: take `a`, then roll
//! the greedy policy out to the end of the episode. The environments are deterministic from a
//! state, so that roll-out is the policy's exact cost-to-go.

use super::task::{ControlState, ControlTask};
use super::Env;
use crate::error::{Error, Result};
use crate::imitation::task::Episodes;
use crate::nn::{Architecture, DistBatch, HeadConfig, Model, Policy};
use ndarray::ArrayView2;
use std::path::Path;

/// What `train --env` writes as a model's task: `control-` and the environment's name.
const TASK_PREFIX: &str = "control-";

pub struct LearnedExpert {
    /// The environment it was trained on (`EnvId::name`).
    pub env: String,
    policy: Box<dyn Policy<f32>>,
    params: Vec<f32>,
    obs_dim: usize,
    actions: usize,
}

impl LearnedExpert {
    /// Reads a `train --env` model file; errors name the file and what does not fit.
    pub fn load(path: &Path) -> Result<LearnedExpert> {
        let model = Model::load(path)?;
        let bad = |m: String| Error::invalid(format!("{}: {m}", path.display()));
        let env = model
            .header
            .task
            .strip_prefix(TASK_PREFIX)
            .ok_or_else(|| {
                bad(format!(
                    "header: task: {:?} is not a control task's model (train --env writes \
                     \"control-ENV\")",
                    model.header.task
                ))
            })?
            .to_string();
        let (obs_dim, actions) =
            match &model.header.architecture {
                Architecture::Mlp(c) => {
                    match c.head {
                        HeadConfig::Categorical { actions } => (c.obs_dim, actions),
                        HeadConfig::Gaussian { .. } => return Err(bad(
                            "header: architecture: a Gaussian policy is a continuous task's; a \
                         learned expert serves discrete actions"
                                .into(),
                        )),
                    }
                }
                _ => return Err(bad(
                    "header: architecture: a recurrent policy's action depends on its history, \
                     which a roll-out from a state cannot give it: the expert must be an mlp \
                     or linear policy"
                        .into(),
                )),
            };
        let policy = model.policy().map_err(|e| bad(e.to_string()))?;
        Ok(LearnedExpert {
            env,
            actions,
            policy,
            params: model.params,
            obs_dim,
        })
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn actions(&self) -> usize {
        self.actions
    }

    /// The most probable action for an expert observation (the lowest of tied ones).
    pub fn act(&self, obs: &[f64]) -> Result<usize> {
        let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
        let view = ArrayView2::from_shape((1, x.len()), &x)
            .map_err(|e| Error::invalid(format!("expert observation: {e}")))?;
        let mut state = self.policy.start(&self.params, 1, None)?;
        let DistBatch::Categorical { probs, .. } =
            self.policy.step(&self.params, &mut state, view, None)?
        else {
            return Err(Error::invalid(
                "a learned expert needs a categorical policy",
            ));
        };
        let mut best = 0;
        for a in 1..self.actions {
            if probs[[0, 0, a]] > probs[[0, 0, best]] {
                best = a;
            }
        }
        Ok(best)
    }
}

/// Q(s, a) of `expert` on `task`, counted from the start of the episode as Q* is: the cost so
/// far, `a`'s, and the expert's greedy roll-out's to the end.
pub fn cost_to_go<E: Env + Clone + Sync>(
    task: &ControlTask<E>,
    expert: &LearnedExpert,
    s: &ControlState<E>,
    a: usize,
) -> Result<f64> {
    let mut state = s.clone();
    let mut total = s.cost() + Episodes::step(task, &mut state, a)?;
    while !task.is_done(&state) {
        let b = expert.act(&state.env().expert_observation())?;
        total += Episodes::step(task, &mut state, b)?;
    }
    Ok(total)
}
