//! The learner interface: what a learning algorithm is given each iteration ([`Ctx`]), what
//! it reports ([`UpdateStats`]), and the pieces the learners share (seeded instance sampling,
//! the guarded optimizer step, checkpointed state).

use super::config::{CheckedConfig, StepScale};
use super::task::Task;
use crate::error::{Error, Result};
use crate::nn::{Adam, Policy, StepInfo};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

/// What one iteration's update saw and did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct UpdateStats {
    /// Mean episode cost of the iteration's own rollouts (NaN when it rolled none out).
    pub train_cost: f64,
    /// The objective that was minimised, per trajectory.
    pub loss: f64,
    pub grad_norm: f64,
    /// The natural step's KL: measured on the batch under its line search, else the quadratic
    /// model's prediction (NaN for other learners).
    pub kl: f64,
    /// Expert weight of the roll-in (NaN when not a mixture).
    pub alpha: f64,
    /// Why the update was skipped (non-finite loss or gradient); the parameters are unchanged.
    pub skipped: Option<String>,
}

/// What every learner shares in an iteration.
pub struct Ctx<'a, T: Task> {
    pub task: &'a T,
    pub policy: &'a dyn Policy<f32>,
    pub cfg: &'a CheckedConfig,
    pub iteration: usize,
    /// This iteration's seed (derived from the run's seed and the iteration).
    pub seed: u64,
}

impl<T: Task> Ctx<'_, T> {
    /// The seed of this iteration's `step`-th input-dropout mask.
    pub fn dropout_seed(&self, step: u64) -> u64 {
        self.seed ^ 0x6472_6f70_0000_0000 ^ step.wrapping_mul(0x9e37_79b9_7f4a_7c15)
    }

    /// `k` instance indices for this iteration: a seeded shuffle, cycled when `k` exceeds
    /// them.
    pub fn sample_instances(&self, k: usize, salt: u64) -> Vec<usize> {
        sample_indices(self.task.len(), k, self.seed ^ salt)
    }
}

/// `k` indices of `0..n`: a seeded permutation, repeated as needed.
pub fn sample_indices(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(k);
    while out.len() < k {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            perm.swap(i, rng.random_range(0..=i));
        }
        out.extend(perm.into_iter().take(k - out.len()));
    }
    out
}

/// One learning algorithm: improves `params` in place from one iteration of experience.
pub trait Learner<T: Task> {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats>;

    /// Everything the learner carries between iterations (optimizer moments, aggregated data),
    /// for checkpoints.
    fn state(&self) -> Result<serde_json::Value>;

    /// Restores [`state`](Self::state) output; `task` rebuilds what is stored by reference.
    fn restore(&mut self, state: serde_json::Value, task: &T) -> Result<()>;
}

/// `state` and `restore` of a learner whose only state is its optimizer, field `adam`.
macro_rules! optimizer_state {
    () => {
        fn state(&self) -> crate::error::Result<serde_json::Value> {
            crate::imitation::learner::encode(&self.adam)
        }

        fn restore(&mut self, state: serde_json::Value, _task: &T) -> crate::error::Result<()> {
            self.adam = crate::imitation::learner::decode(state, "optimizer")?;
            Ok(())
        }
    };
}
pub(crate) use optimizer_state;

/// Decodes a learner's checkpointed state.
pub(crate) fn decode<S: serde::de::DeserializeOwned>(
    v: serde_json::Value,
    what: &str,
) -> Result<S> {
    serde_json::from_value(v)
        .map_err(|e| Error::invalid(format!("checkpoint: bad {what} state: {e}")))
}

pub(crate) fn encode<S: Serialize>(s: &S) -> Result<serde_json::Value> {
    serde_json::to_value(s)
        .map_err(|e| Error::invalid(format!("checkpoint: cannot encode state: {e}")))
}

/// An Adam step unless the loss or gradient is non-finite; then the reason, and no change.
/// The step's learning rate is scaled by `scale.lr`; `scale.decay` > 0 then shrinks every
/// parameter by that fraction (decoupled weight decay, AdamW).
pub fn guarded_step(
    adam: &mut Adam,
    params: &mut [f32],
    grad: &[f32],
    loss: f64,
    scale: StepScale,
) -> Result<std::result::Result<StepInfo, String>> {
    if !loss.is_finite() {
        return Ok(Err(format!("loss is {loss}")));
    }
    if let Some(i) = grad.iter().position(|g| !g.is_finite()) {
        return Ok(Err(format!("gradient entry {i} is {}", grad[i])));
    }
    let info = adam.step_scaled(params, grad, scale.lr)?;
    if scale.decay > 0.0 {
        let keep = (1.0 - scale.decay) as f32;
        params.iter_mut().for_each(|p| *p *= keep);
    }
    Ok(Ok(info))
}
