//! What a roll-out records and who acts in it: the [`Actor`] a learner's policy becomes, the
//! roll-in ([`RollIn`]), what to ask the expert ([`Record`]) and the recorded [`Trajectory`].

use super::task::Outcome;
use crate::error::{Error, Result};
use ndarray::{Array2, ArrayView2};

/// A stochastic policy stepped over a batch of episodes at once (what an `nn` policy offers
/// once wrapped): one call per time step for the whole batch.
pub trait Actor: Sync {
    /// Per-batch memory (recurrent state); `()` for reactive policies.
    type Memory;

    /// Starts a batch whose episodes have these input sequences (`None`: the task has none).
    fn start(&self, contexts: &[Option<ArrayView2<'_, f32>>]) -> Result<Self::Memory>;

    /// Action probabilities `(B, A)` for observations `(B, obs_dim)` and masks `(B, A)`; rows
    /// of finished episodes are fed zeros and an all-legal mask, and ignored. Illegal actions
    /// must get probability 0.
    fn probs(
        &self,
        memory: &mut Self::Memory,
        obs: ArrayView2<'_, f32>,
        legal: ArrayView2<'_, bool>,
    ) -> Result<Array2<f32>>;

    /// The memory of a batch whose row `i` continues row `rows[i]` of `memory` (rows may
    /// repeat): how a beam search follows its surviving hypotheses, and how a rollout drops
    /// its finished episodes. A row's probabilities must not depend on the other rows.
    fn select(&self, memory: &Self::Memory, rows: &[usize]) -> Result<Self::Memory>;

    /// For a continuous task: the Gaussian's means `(B, D)` and log-standard deviations `(D)`
    /// for observations `(B, obs_dim)`; rows of finished episodes are fed zeros and ignored.
    fn gaussian(
        &self,
        _memory: &mut Self::Memory,
        _obs: ArrayView2<'_, f32>,
    ) -> Result<(Array2<f32>, Vec<f32>)> {
        Err(Error::invalid(
            "this policy gives discrete actions: a continuous task needs a Gaussian policy",
        ))
    }
}

/// The rows of a step-synchronous batch whose episodes still run (`done(k)`: episode `k`
/// has ended; `rows[i]`: the episode row i steps). Once a fifth of the rows are finished they
/// leave the batch: `rows` and the actor's memory shrink to the running ones, renumbered, and
/// the second value is `true`. Rows never mix, so each row's arithmetic stays the same.
pub(crate) fn running_rows<P: Actor>(
    actor: Option<&P>,
    memory: Option<&mut P::Memory>,
    rows: &mut Vec<usize>,
    done: impl Fn(usize) -> bool,
) -> Result<(Vec<usize>, bool)> {
    let running: Vec<usize> = (0..rows.len()).filter(|&i| !done(rows[i])).collect();
    if running.is_empty() || running.len() * 5 > rows.len() * 4 {
        return Ok((running, false));
    }
    if let (Some(a), Some(m)) = (actor, memory) {
        *m = a.select(m, &running)?;
    }
    *rows = running.iter().map(|&i| rows[i]).collect();
    Ok(((0..rows.len()).collect(), true))
}

/// Who chooses the action at a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RollIn {
    /// The expert with probability `alpha`, else a sample from the learner.
    Mixture { alpha: f64 },
    /// The learner's most probable legal action, or its Gaussian's mean (evaluation).
    Greedy,
    /// Uniform over legal actions, or over a continuous space's box (the random baseline).
    Uniform,
}

/// Which expert information to record.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Record {
    /// Q*(s, a) for every action at every step (AggreVaTeD's full-information gradient);
    /// discrete tasks only (a continuous task's Q* comes from [`super::monte_carlo`]).
    pub expert_q: bool,
    /// The expert's action at every step (SL, DAgger).
    pub expert_action: bool,
}

/// One recorded episode.
#[derive(Clone, Debug)]
pub struct Trajectory {
    pub instance: usize,
    /// The seed the episode was reset with.
    pub reset_seed: u64,
    pub context: Option<Array2<f32>>,
    /// `T x obs_dim`.
    pub obs: Array2<f32>,
    /// `T x A`.
    pub legal: Array2<bool>,
    /// The discrete actions taken (empty for a continuous task).
    pub actions: Vec<usize>,
    /// `T x D`: the continuous actions taken (a continuous task's).
    pub vectors: Option<Array2<f32>>,
    /// Cost of each action taken.
    pub costs: Vec<f64>,
    /// `T x A`, when recorded; infinite for illegal actions.
    pub expert_q: Option<Array2<f32>>,
    pub expert_actions: Option<Vec<usize>>,
    /// `T x D`: the expert's continuous action at every step, when recorded.
    pub expert_vectors: Option<Array2<f32>>,
    /// `T x D`: the learner's sampled action at every step of a continuous mixture roll-in,
    /// taken or not (where the expert acted, what the learner would have done): the actions
    /// whose Q* a switch to the expert scores, so that they are samples of the learner's
    /// policy whatever the roll-in.
    pub proposals: Option<Array2<f32>>,
    /// `T x A`: the learner's action probabilities at each visited state, when it was rolled
    /// out (whoever acted).
    pub probs: Option<Array2<f32>>,
    pub outcome: Outcome,
}

impl Trajectory {
    pub fn len(&self) -> usize {
        self.costs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.costs.is_empty()
    }

    /// Whether the actions are continuous vectors.
    pub fn is_continuous(&self) -> bool {
        self.vectors.is_some()
    }

    /// Advantages A*(s, a) = Q*(s, a) - min_a Q*(s, a), 0 for illegal actions (they get no
    /// probability, hence no gradient).
    pub fn advantages(&self) -> Option<Array2<f32>> {
        let q = self.expert_q.as_ref()?;
        let mut a = q.clone();
        for mut row in a.rows_mut() {
            let min = row.iter().cloned().fold(f32::INFINITY, f32::min);
            row.mapv_inplace(|v| if v.is_finite() { v - min } else { 0.0 });
        }
        Some(a)
    }
}
