//! The expert of a control task: a DQN's Q-values, a continuous environment's policy, or a
//! trained learner's greedy policy.

use crate::control::dqn::DqnExpert;
use crate::control::learned_expert::LearnedExpert;
use std::sync::Arc;

/// A continuous environment's expert: a deterministic policy over the expert observation.
pub trait ContinuousExpert: Send + Sync {
    /// The environment it was trained on (`EnvId::name`).
    fn env_name(&self) -> &str;
    fn obs_dim(&self) -> usize;
    fn action_dim(&self) -> usize;
    /// Its action for an expert observation.
    fn act(&self, obs: &[f64]) -> Vec<f64>;
}

/// The expert of a control task.
#[derive(Clone)]
pub enum ControlExpert {
    /// A discrete environment's: Q-values and their greedy action.
    Dqn(Arc<DqnExpert>),
    /// A continuous environment's: an action vector.
    Continuous(Arc<dyn ContinuousExpert>),
    /// A trained learner's greedy policy, its Q by rolling it out (a discrete environment's).
    Learned(Arc<LearnedExpert>),
}

impl From<Arc<LearnedExpert>> for ControlExpert {
    fn from(e: Arc<LearnedExpert>) -> Self {
        ControlExpert::Learned(e)
    }
}

impl From<Arc<DqnExpert>> for ControlExpert {
    fn from(e: Arc<DqnExpert>) -> Self {
        ControlExpert::Dqn(e)
    }
}

impl From<Arc<dyn ContinuousExpert>> for ControlExpert {
    fn from(e: Arc<dyn ContinuousExpert>) -> Self {
        ControlExpert::Continuous(e)
    }
}

impl ControlExpert {
    pub(super) fn env_name(&self) -> &str {
        match self {
            ControlExpert::Dqn(e) => &e.env,
            ControlExpert::Continuous(e) => e.env_name(),
            ControlExpert::Learned(e) => &e.env,
        }
    }

    pub(super) fn obs_dim(&self) -> usize {
        match self {
            ControlExpert::Dqn(e) => e.obs_dim,
            ControlExpert::Continuous(e) => e.obs_dim(),
            ControlExpert::Learned(e) => e.obs_dim(),
        }
    }
}
