//! Defaults shared by several algorithms' settings (`algo` and `policy_improvement`).

use crate::nn::AdamConfig;

/// AggreVaTeD's Adam, which the aggregation and mixture learners share.
pub(super) fn aggrevated_adam() -> AdamConfig {
    AdamConfig {
        lr: 3e-3,
        clip_norm: Some(10.0),
        ..AdamConfig::default()
    }
}

/// Gradient steps per iteration of the learners that refit (DAgger, AggreVaTe, CPI, boosting).
pub(super) const AGGREGATE_STEPS: usize = 20;

/// The entropy bonus tau of the cost-sensitive objectives (AggreVaTeD's, AggreVaTe's, CPI's).
pub(super) const ENTROPY: f64 = 0.2;
