//! Learning by imitation: the task interface, the parsing task, rollouts, and the learners
//! (one module each) behind one training loop.

pub mod aggrevated;
pub mod beam;
pub mod config;
pub mod control;
pub mod crossval;
pub mod dagger;
pub mod ensemble;
pub mod experiment;
pub mod parsing;
pub mod policy;
pub mod reinforce;
pub mod rollout;
pub mod sl;
pub mod task;
pub mod train;

pub use config::{Algo, AlphaSchedule, CheckedConfig, TrainConfig};
pub use parsing::{
    FeatureOverrides, FeatureSet, GeometryJitter, ParseInstance, ParseState, ParsingTask,
};
pub use policy::PolicyKind;
pub use task::{Outcome, Task};
pub use train::{train, IterationRecord, TrainOutcome};
