//! A natural-gradient step: its KL-bounded size `eta = sqrt(delta / g^T x)` and predicted KL,
//! and the line search on the KL the step actually takes on a batch.

use ndarray::{Array1, ArrayView1};

use super::fisher::Fisher;
use crate::nn::policy::{EpisodeBatch, Policy, Trace};
use crate::nn::real::Real;
use crate::{Error, Result};

/// A natural-gradient step for minimisation: `params -= eta * direction`.
#[derive(Debug, Clone)]
pub struct NaturalStep<F> {
    /// `x = (I + lambda)^{-1} g`.
    pub direction: Vec<F>,
    pub eta: F,
    /// `0.5 eta^2 x^T I x`: the KL the quadratic model predicts for the step.
    pub predicted_kl: F,
}

impl<F: Real> NaturalStep<F> {
    /// Applies the step in place.
    pub fn apply(&self, params: &mut [F]) {
        for (p, x) in params.iter_mut().zip(&self.direction) {
            *p -= self.eta * *x;
        }
    }

    /// Backtracks on the KL the step actually takes on `batch` until the measured
    /// KL(pi_old || pi_new) is finite and at most `max_kl`, with at most `retries` shorter
    /// steps, then applies it. Returns the measured KL, or an error (and leaves `params` as
    /// they were) when none of the steps keeps the bound.
    ///
    /// Each retry aims at 0.7 max_kl, at least halving eta: the first by the quadratic model
    /// (KL ~ eta^2), later ones by the power law KL ~ eta^p through the last two measurements
    /// (p in [0.5, 2]); long steps' KL grows far more slowly than eta^2, so the quadratic
    /// model alone needs many retries.
    ///
    /// With `expand`, an accepted step whose KL is below half that aim after a retry gets one
    /// longer trial, aimed by the power law through the two measurements (p in [0.5, 4]),
    /// taken if it keeps the bound.
    ///
    /// `before` is the policy's trace on `batch` at `params` (the gradients' own).
    #[allow(clippy::too_many_arguments)]
    pub fn apply_within(
        &mut self,
        policy: &dyn Policy<F>,
        params: &mut [F],
        batch: &EpisodeBatch<F>,
        before: &Trace<F>,
        max_kl: F,
        retries: usize,
        expand: bool,
    ) -> Result<F> {
        if before.lengths != batch.lengths {
            return Err(Error::invalid("the trace was computed on another batch"));
        }
        let mut trial = params.to_vec();
        let steps: usize = before.lengths.iter().sum();
        let target = F::c(0.7) * max_kl;
        let mut last: Option<(F, F)> = None;
        let measure = |eta: F, trial: &mut [F]| -> Result<F> {
            for ((t, p), x) in trial.iter_mut().zip(params.iter()).zip(&self.direction) {
                *t = *p - eta * *x;
            }
            let after = policy.forward(trial, batch)?;
            Ok(before.dist.kl(&after.dist, &before.lengths)? / F::c(steps.max(1) as f64))
        };
        for _ in 0..=retries {
            let kl = measure(self.eta, &mut trial)?;
            if kl.is_finite() && kl <= max_kl {
                if let Some((eta0, kl0)) = last.filter(|_| expand && kl < F::c(0.5) * target) {
                    if kl0.is_finite() && kl0 > kl && kl > F::zero() {
                        let p = ((kl0 / kl).ln() / (eta0 / self.eta).ln())
                            .max(F::c(0.5))
                            .min(F::c(4.0));
                        let longer = self.eta * (target / kl).powf(F::one() / p);
                        let mut wider = vec![F::zero(); trial.len()];
                        let kl1 = measure(longer, &mut wider)?;
                        if kl1.is_finite() && kl1 <= max_kl {
                            self.eta = longer;
                            params.copy_from_slice(&wider);
                            return Ok(kl1);
                        }
                    }
                }
                params.copy_from_slice(&trial);
                return Ok(kl);
            }
            let shrink = if !kl.is_finite() {
                F::c(0.5)
            } else {
                let p = match last {
                    Some((eta0, kl0)) if kl0.is_finite() && kl < kl0 => ((kl / kl0).ln()
                        / (self.eta / eta0).ln())
                    .max(F::c(0.5))
                    .min(F::c(2.0)),
                    _ => F::c(2.0),
                };
                (target / kl).powf(F::one() / p).min(F::c(0.5))
            };
            last = Some((self.eta, kl));
            self.eta *= shrink;
        }
        Err(Error::invalid(format!(
            "no step within {retries} retries keeps the measured KL below {max_kl}"
        )))
    }
}

/// `eta = sqrt(delta / g^T x)` and the predicted KL `0.5 eta^2 x^T I x` (one pass for `S x`).
pub fn kl_step_size<F: Real>(fisher: &Fisher<F>, g: &[F], x: &[F], delta: F) -> Result<(F, F)> {
    let sx = fisher.s_times(ArrayView1::from(x));
    step_from(fisher, g, x, &sx, delta)
}

/// [`kl_step_size`] with `S x` already computed.
pub(super) fn step_from<F: Real>(
    fisher: &Fisher<F>,
    g: &[F],
    x: &[F],
    sx: &Array1<F>,
    delta: F,
) -> Result<(F, F)> {
    let gx: F = g.iter().zip(x).map(|(a, b)| *a * *b).sum();
    if !(gx > F::zero() && gx.is_finite()) {
        return Err(Error::invalid(format!(
            "g^T x = {gx} is not positive: no descent step (zero gradient?)"
        )));
    }
    let eta = (delta / gx).sqrt();
    // x^T I x = scale^2 |S x|^2.
    let c = fisher.scale;
    let xfx = c * c * sx.dot(sx);
    Ok((eta, F::c(0.5) * eta * eta * xfx))
}
