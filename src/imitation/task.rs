//! The task interface: what every learner sees of a problem, parsing or control, split by role.
//!
//! A task is a set of episodic decision problems (instances) with a legal-action mask, per-step
//! costs, and an expert that answers "what does each action cost from here if I follow you
//! afterwards?" (Q*). Each role is a trait of its own, so that a learner states what it reads
//! and a new kind of task implements each part where it belongs:
//!
//! - [`Episodes`]: the dynamics: instances, start states, the legal actions, steps and costs.
//! - [`Observation`]: what the learner's policy reads: a per-step observation, and optionally
//!   a per-episode input sequence for an encoder and the positions in it the observation names.
//! - [`Expert`]: the expert's action and its cost-to-go Q* for every action.
//! - [`Score`]: an episode's outcome and the metric reported over outcomes.
//!
//! [`Task`] is all four; the learners are written against it. A task's [`ActionSpace`] is
//! discrete (indices into an action table with a legal mask: parsing, CartPole) or continuous
//! (real vectors: Hopper's torques). A discrete task steps by [`Episodes::step`] and its expert
//! answers Q* for every action; a continuous one steps by [`Episodes::step_continuous`] and its
//! expert gives its action vector, from which the core estimates Q* by rolling the expert out
//! ([`super::monte_carlo`]). The roles are the same for both.

use crate::error::Result;
use ndarray::ArrayView2;

/// How an episode ended, in the task's own units: for parsing, wrong heads out of tokens.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Total cost of the episode.
    pub cost: f64,
    /// Size the cost is measured against (tokens for parsing, 1 for control).
    pub size: f64,
}

/// The actions a task takes.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSpace {
    /// Indices `0..n` with a legal mask per state.
    Discrete(usize),
    /// Real vectors of `low.len()` components; `low` and `high` bound what a uniform policy
    /// draws (the dynamics decide what happens outside them).
    Continuous { low: Vec<f32>, high: Vec<f32> },
}

impl ActionSpace {
    /// The number of discrete actions or the dimension of a continuous action.
    pub fn dim(&self) -> usize {
        match self {
            ActionSpace::Discrete(n) => *n,
            ActionSpace::Continuous { low, .. } => low.len(),
        }
    }

    pub fn is_continuous(&self) -> bool {
        matches!(self, ActionSpace::Continuous { .. })
    }
}

/// The episode dynamics of a task.
pub trait Episodes: Sync {
    type State: Clone + Send;

    /// Number of instances (sentences, start states) this task holds.
    fn len(&self) -> usize;

    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Size of the discrete action table (the width of the legal mask); 0 for a continuous
    /// task.
    fn num_actions(&self) -> usize;

    /// The actions the task takes; discrete over [`num_actions`](Self::num_actions) unless a
    /// continuous task says otherwise.
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(self.num_actions())
    }

    /// The start state of instance `i`; `seed` drives any randomness of the start.
    fn reset(&self, i: usize, seed: u64) -> Self::State;

    /// Writes the legal-action mask of `s` into `out` (`num_actions` values).
    fn legal(&self, s: &Self::State, out: &mut [bool]);

    fn is_done(&self, s: &Self::State) -> bool;

    /// Takes `action` and returns its cost. An action outside the table, one the mask forbids,
    /// or a step after the end is an error, and leaves `s` as it was.
    fn step(&self, s: &mut Self::State, action: usize) -> Result<f64>;

    /// Takes the continuous `action` and returns its cost (a continuous task's step); errors
    /// and leaves `s` as it was for a discrete task, a vector of the wrong width, a non-finite
    /// component or a step after the end.
    fn step_continuous(&self, _s: &mut Self::State, _action: &[f32]) -> Result<f64> {
        Err(crate::error::Error::invalid(
            "this task's actions are discrete: a continuous action cannot be taken",
        ))
    }
}

/// What the learner observes of an episode.
pub trait Observation: Episodes {
    /// Width of the per-step observation.
    fn obs_dim(&self) -> usize;

    /// How many leading observation values are positions in the episode's input sequence
    /// (0-based, -1: none), for a policy that reads its encoder's states there; 0 for none.
    fn pointers(&self) -> usize {
        0
    }

    /// Width of the rows of the per-episode input sequence (what a seq2seq encoder reads);
    /// 0 when the task has none.
    fn context_dim(&self) -> usize;

    /// The input sequence of the episode (`len x context_dim`), if the task has one.
    fn context<'a>(&'a self, s: &'a Self::State) -> Option<ArrayView2<'a, f32>>;

    /// Writes the learner's observation of `s` into `out` (`obs_dim` values).
    fn observe(&self, s: &Self::State, out: &mut [f32]);
}

/// The expert's answers at a state.
pub trait Expert: Episodes {
    /// The expert's action in `s`.
    fn expert_action(&self, s: &Self::State) -> usize;

    /// Q*(s, a) for every action: the cost-to-go of taking `a` and following the expert
    /// afterwards, counted from the start of the episode; `f32::INFINITY` for illegal actions.
    fn expert_q(&self, s: &Self::State, out: &mut [f32]);

    /// The expert's action vector in `s` (a continuous task's expert), written into `out`
    /// (`action_space().dim()` values). Q* of a continuous action is estimated by rolling this
    /// expert out from the state ([`super::monte_carlo`]).
    fn expert_continuous(&self, _s: &Self::State, _out: &mut [f32]) -> Result<()> {
        Err(crate::error::Error::invalid(
            "this task's expert answers discrete actions only",
        ))
    }
}

/// How finished episodes are scored.
pub trait Score: Episodes {
    /// The outcome of a finished episode.
    fn outcome(&self, s: &Self::State) -> Outcome;

    /// Name of the score reported from outcomes (`uas`, `return`).
    fn metric_name(&self) -> &'static str;

    /// The score of a set of outcomes (higher is better).
    fn metric(&self, outcomes: &[Outcome]) -> f64;
}

/// A task the learners train on: its dynamics, observation, expert and score.
pub trait Task: Episodes + Observation + Expert + Score {}

impl<T: Episodes + Observation + Expert + Score> Task for T {}

/// The four roles and [`Task`], for code that calls a concrete task's methods:
/// `use aggrevated::imitation::task::prelude::*;`.
pub mod prelude {
    pub use super::{ActionSpace, Episodes, Expert, Observation, Outcome, Score, Task};
}
