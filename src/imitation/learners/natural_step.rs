//! One KL-bounded natural-gradient step from a policy gradient and the K trajectories' score
//! vectors: the step natural AggreVaTeD and TNPG share.

use crate::error::Result;
use crate::nn::{EpisodeBatch, Fisher, Gradients, NaturalGradient, Policy};
use ndarray::Array2;

/// What one natural step did.
pub(crate) enum NaturalOutcome {
    /// Applied, with this KL (measured on the batch, or the quadratic model's without the line
    /// search).
    Stepped(f64),
    /// The gradient is zero (for AggreVaTeD: every advantage is, the policy agrees with the
    /// expert here).
    AtOptimum,
    Skipped(String),
}

/// One natural step: the norm of the gradient it started from, and what it did.
pub(crate) struct NaturalTaken {
    pub grad_norm: f64,
    pub outcome: NaturalOutcome,
}

/// One KL-bounded natural step by `solver` from the gradients `g` (with scores) at `params`
/// for `batch` of K = `k` trajectories of mean length `horizon`; leaves the score matrix in
/// `scores` for the next solve to write over.
#[allow(clippy::too_many_arguments)]
pub(crate) fn natural_step(
    solver: &NaturalGradient,
    policy: &dyn Policy<f32>,
    params: &mut [f32],
    batch: &EpisodeBatch<f32>,
    g: Gradients<f32>,
    horizon: f32,
    k: f32,
    scores: &mut Option<Array2<f32>>,
) -> Result<NaturalTaken> {
    // The gradient per step and trajectory, as the Fisher's 1 / (H sqrt K) scaling.
    let grad: Vec<f32> = g.grad.iter().map(|v| v / (k * horizon)).collect();
    let mut score_rows = g.scores.expect("scores were requested");
    let grad_norm = grad.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
    let loss = g.loss as f64 / k as f64;
    let outcome = if !loss.is_finite() || !grad_norm.is_finite() {
        NaturalOutcome::Skipped(format!(
            "loss {loss} / gradient norm {grad_norm} not finite"
        ))
    } else if grad_norm == 0.0 {
        NaturalOutcome::AtOptimum
    } else {
        // The scores are written over (the next gradient refills the buffer anyway).
        let scale = Fisher::paper_scale(horizon.round() as usize, batch.lengths.len());
        let natural = &solver.config;
        let step = solver
            .step_overwriting(score_rows.view_mut(), scale, &grad)
            .and_then(|mut step| {
                if natural.line_search == 0 {
                    step.apply(params);
                    Ok(step.predicted_kl as f64)
                } else {
                    let kl = step.apply_within(
                        policy,
                        params,
                        batch,
                        &g.trace,
                        natural.max_kl as f32,
                        natural.line_search,
                        natural.expand,
                    )?;
                    Ok(kl as f64)
                }
            });
        match step {
            Ok(kl) => NaturalOutcome::Stepped(kl),
            Err(e) => NaturalOutcome::Skipped(format!("natural step: {e}")),
        }
    };
    *scores = Some(score_rows);
    Ok(NaturalTaken { grad_norm, outcome })
}
