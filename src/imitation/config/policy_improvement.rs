//! The settings of the approximate-policy-improvement members that train a mixture or fit
//! advantages beside AggreVaTe (conservative policy iteration, policy boosting, the
//! compatible-feature natural gradient): the config's `[algo]` section for each, with their
//! defaults (validated by `algo_check`).

use super::defaults::{aggrevated_adam, AGGREGATE_STEPS, ENTROPY};
use crate::nn::AdamConfig;
use serde::{Deserialize, Serialize};

/// Where conservative policy iteration's advantages come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AdvantageSource {
    /// The current mixture's own, measured by rolling it out from the visited state after each
    /// action (Kakade & Langford 2002); needs a reactive base policy.
    Current,
    /// The expert's Q* at every visited state (exact for parsing).
    Expert,
}

/// Conservative policy iteration: the policy is a mixture of the iterations' classifiers;
/// each iteration fits a new one to the current advantages on the mixture's own roll-ins and
/// moves the mixture toward it, pi <- (1 - eta) pi + eta pi' (a Frank-Wolfe step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CpiSettings {
    pub episodes: usize,
    pub advantage: AdvantageSource,
    /// States per roll-in trajectory at which the current policy's advantages are measured
    /// (the expert's are read at every state).
    pub states: usize,
    /// Roll-outs of the current policy per state and action, averaged.
    pub rollouts: usize,
    /// The mixture step: 0 for eta_n = 1 / (n + 1), which weighs every classifier equally;
    /// else this fixed eta in (0, 1].
    pub eta: f64,
    /// Adam steps fitting each new classifier (warm-started from the previous one).
    pub steps: usize,
    pub adam: AdamConfig,
    /// The entropy bonus of the fit, as AggreVaTe's.
    pub entropy: f64,
}

impl Default for CpiSettings {
    fn default() -> Self {
        CpiSettings {
            episodes: 50,
            advantage: AdvantageSource::Current,
            states: 5,
            rollouts: 1,
            eta: 0.0,
            steps: AGGREGATE_STEPS,
            adam: aggrevated_adam(),
            entropy: ENTROPY,
        }
    }
}

/// Policy boosting: the policy is the softmax of the initial policy's logits plus eta times
/// the sum of regressors of -A*, one fitted per iteration on the expert's advantages at the
/// states the current policy visits: pi ∝ exp(-eta sum_i A_i).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BoostingSettings {
    pub episodes: usize,
    /// Each regressor's weight in the logits.
    pub eta: f64,
    /// Adam steps fitting each regressor (from the previous one).
    pub steps: usize,
    pub adam: AdamConfig,
}

impl Default for BoostingSettings {
    fn default() -> Self {
        BoostingSettings {
            episodes: 50,
            eta: 1.0,
            steps: AGGREGATE_STEPS,
            adam: aggrevated_adam(),
        }
    }
}

/// The natural policy gradient with compatible features (Kakade 2001): the advantages at the
/// roll-in's states are fitted by ridge regression on the policy's score vectors
/// psi(s, a) = grad log pi(a|s), every legal action weighted by pi(a|s); the fit w is the
/// natural gradient, and the policy takes the KL-bounded step against it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NpgSettings {
    pub episodes: usize,
    pub advantage: AdvantageSource,
    /// States per roll-in trajectory at which the current policy's advantages are measured.
    pub states: usize,
    /// Roll-outs of the current policy per state and action, averaged.
    pub rollouts: usize,
    /// The ridge of the fit (docs/results.md has how 0.1 was chosen).
    pub lambda: f64,
    /// The step's KL bound, 1/2 eta^2 w^T F w = max_kl, F the weighted scores' second moment.
    pub max_kl: f64,
}

impl Default for NpgSettings {
    fn default() -> Self {
        NpgSettings {
            episodes: 50,
            advantage: AdvantageSource::Current,
            states: 5,
            rollouts: 1,
            lambda: 0.1,
            max_kl: 0.01,
        }
    }
}
