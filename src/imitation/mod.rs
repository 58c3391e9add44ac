//! The task-agnostic imitation core: the task interface, roll-outs with the roll-in mixture,
//! the learners (one file each under [`learners`]) behind one training loop, checkpoints, the
//! training log, ensembles and beam decoding. It imports no application (parsing, algebra,
//! control) and no report: those build on it.

pub mod baseline;
pub mod beam;
pub mod checkpoint;
pub mod config;
pub mod continuous;
pub mod ensemble;
pub mod learner;
pub mod learners;
pub mod log;
pub mod memory;
pub mod monte_carlo;
pub mod parallel;
pub mod policy;
pub mod policy_q;
pub mod rollout;
pub mod task;
pub mod timings;
pub mod train;
pub mod trajectory;

pub use config::{
    Algo, AlgoConfig, AlphaSchedule, CheckedConfig, ConfigFile, ConfigSource, KeyError, TrainConfig,
};
pub use policy::PolicyKind;
pub use task::{Outcome, Task};
pub use train::{train, IterationRecord, TrainOutcome};
