//! The task interface: what every learner sees of a problem, parsing or control.
//!
//! A task is a set of episodic decision problems (instances) with discrete actions, a legal-
//! action mask, per-step costs, and an expert that answers "what does each action cost from
//! here if I follow you afterwards?" (Q*). The learners are written against this trait only.

use ndarray::ArrayView2;

/// How an episode ended, in the task's own units: for parsing, wrong heads out of tokens.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outcome {
    /// Total cost of the episode.
    pub cost: f64,
    /// Size the cost is measured against (tokens for parsing, 1 for control).
    pub size: f64,
}

pub trait Task: Sync {
    type State: Clone + Send;

    /// Number of instances (sentences, start states) this task holds.
    fn len(&self) -> usize;

    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn num_actions(&self) -> usize;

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

    /// The start state of instance `i`; `seed` drives any randomness of the start.
    fn reset(&self, i: usize, seed: u64) -> Self::State;

    /// The input sequence of the episode (`len x context_dim`), if the task has one.
    fn context<'a>(&'a self, s: &'a Self::State) -> Option<ArrayView2<'a, f32>>;

    /// Writes the learner's observation of `s` into `out` (`obs_dim` values).
    fn observe(&self, s: &Self::State, out: &mut [f32]);

    /// Writes the legal-action mask of `s` into `out` (`num_actions` values).
    fn legal(&self, s: &Self::State, out: &mut [bool]);

    fn is_done(&self, s: &Self::State) -> bool;

    /// Takes a legal action and returns its cost.
    fn step(&self, s: &mut Self::State, action: usize) -> f64;

    /// The expert's action in `s`.
    fn expert_action(&self, s: &Self::State) -> usize;

    /// Q*(s, a) for every action: the cost-to-go of taking `a` and following the expert
    /// afterwards, counted from the start of the episode; `f32::INFINITY` for illegal actions.
    fn expert_q(&self, s: &Self::State, out: &mut [f32]);

    /// The outcome of a finished episode.
    fn outcome(&self, s: &Self::State) -> Outcome;

    /// Name of the score reported from outcomes (`uas`, `return`).
    fn metric_name(&self) -> &'static str;

    /// The score of a set of outcomes (higher is better).
    fn metric(&self, outcomes: &[Outcome]) -> f64;
}
