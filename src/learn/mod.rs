//! Learning by imitation: the task interface, the parsing task, rollouts and the learners.

pub mod parsing;
pub mod rollout;
pub mod task;

pub use parsing::{FeatureSet, ParseInstance, ParseState, ParsingTask};
pub use task::{Outcome, Task};
