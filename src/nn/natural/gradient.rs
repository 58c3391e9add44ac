//! The configured natural gradient ([`NaturalConfig`] -> [`NaturalGradient`]): the solver,
//! the damping (the identity, or the Fisher's own diagonal) and the KL bound, and the step
//! for a gradient.

use ndarray::{s, ArrayView1, ArrayViewMut2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fisher::{check_g, Fisher, CHUNK};
use super::solve::{cg_gram, conjugate_gradient, woodbury_sx};
use super::step::{step_from, NaturalStep};
use crate::nn::real::Real;
use crate::{Error, Result};

/// How the damped Fisher system is solved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Solver {
    /// Conjugate gradient with a fixed number of iterations (the paper's method).
    Cg { iters: usize },
    /// CG's iterates computed in the span of g and the scores
    /// ([`conjugate_gradient_gram`](super::conjugate_gradient_gram)).
    CgGram { iters: usize },
    /// Exact solve by the Woodbury identity (cheaper when K is small).
    Woodbury,
}

/// Natural-gradient settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NaturalConfig {
    /// Damping lambda added to the Fisher estimate.
    pub lambda: f64,
    /// KL bound delta of the step size `eta = sqrt(delta / g^T x)`.
    pub max_kl: f64,
    pub solver: Solver,
    /// Beyond the paper: at most this many shorter steps while the KL measured on the batch
    /// exceeds `max_kl` ([`NaturalStep::apply_within`]; 0: the paper's step as it comes). The
    /// K-score Fisher is blind to every direction outside the scores' span, so the quadratic
    /// model's KL can be far below the one the step takes (on crohme-equations, by ~1000x).
    #[serde(default)]
    pub line_search: usize,
    /// With the line search: when the step it accepts has a measured KL below half the 0.7
    /// `max_kl` it aims at, one more trial aims there by the power law through the last two
    /// measurements, and is taken if it keeps the bound ([`NaturalStep::apply_within`]). The
    /// first retry shrinks by the quadratic model, and a long step's KL falls faster than
    /// eta^2 as it shortens (on crohme-equations, MLP[1000]: from ~500 to ~0.002, a tenth of
    /// the bound, for a 200x shorter step). There (the table's configurations, seeds 1-3)
    /// natural seq2seq gets validation / test UAS 0.873 / 0.864 against 0.868 / 0.851 without,
    /// MLP[1000] 0.913 / 0.895 against 0.910 / 0.897: within the seeds' spread, so off by
    /// default.
    #[serde(default, skip_serializing_if = "is_false")]
    pub expand: bool,
    /// What lambda multiplies: the identity (the paper) or the Fisher estimate's own diagonal.
    #[serde(default)]
    pub damping: Damping,
}

/// Left out of a serialized config at its default (stored runs read back unchanged).
fn is_false(v: &bool) -> bool {
    !*v
}

/// The damping term of the solve `(I + lambda D) x = g`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Damping {
    /// `D = 1`: outside the K scores' span the step is the plain gradient over lambda.
    #[default]
    Identity,
    /// Beyond the paper: `D = diag(I) + floor` with floor a thousandth of the mean diagonal
    /// entry (Levenberg-Marquardt's scaling): outside the span, each parameter's step is
    /// scaled by the inverse of its own score variance, as a diagonal Fisher would scale it.
    Diagonal,
}

/// Fraction of the mean diagonal Fisher entry added to every entry of the diagonal damping.
const DIAGONAL_FLOOR: f64 = 1e-3;

impl NaturalConfig {
    /// The first invalid setting, by its key, and what is wrong with it: a config's error
    /// names the key (`algo.natural.max_kl`).
    pub fn invalid_field(&self) -> Option<(&'static str, String)> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            let m = format!("lambda must be finite and >= 0, got {}", self.lambda);
            return Some(("lambda", m));
        }
        if !(self.max_kl.is_finite() && self.max_kl > 0.0) {
            let m = format!("max_kl must be finite and > 0, got {}", self.max_kl);
            return Some(("max_kl", m));
        }
        match self.solver {
            Solver::Cg { iters: 0 } | Solver::CgGram { iters: 0 } => {
                Some(("solver.iters", "CG needs at least one iteration".into()))
            }
            Solver::Woodbury if self.lambda == 0.0 => {
                Some(("lambda", "the Woodbury solve needs lambda > 0".into()))
            }
            _ => None,
        }
    }

    /// Validates into a [`NaturalGradient`].
    pub fn build(&self) -> Result<NaturalGradient> {
        if let Some((_, m)) = self.invalid_field() {
            return Err(Error::invalid(m));
        }
        Ok(NaturalGradient {
            config: self.clone(),
        })
    }
}

/// Checked natural-gradient solver; see [`NaturalConfig`].
#[derive(Debug, Clone)]
pub struct NaturalGradient {
    pub config: NaturalConfig,
}

impl NaturalGradient {
    /// The natural direction for gradient `g` and its KL-bounded step size.
    pub fn step<F: Real>(&self, fisher: &Fisher<F>, g: &[F]) -> Result<NaturalStep<F>> {
        match self.config.damping {
            Damping::Identity => self.identity_step(fisher, g),
            Damping::Diagonal => {
                let mut scaled = fisher.scores.to_owned();
                self.diagonal_step(scaled.view_mut(), fisher.scale, g)
            }
        }
    }

    /// [`Self::step`] for scores the caller no longer needs: the diagonal damping rescales
    /// them in place (to `S D^{-1/2}`) where `step` copies them. A K = 50 seq2seq score matrix
    /// is about 260 MB, and its copy cost as much as the rest of the solve.
    pub fn step_overwriting<F: Real>(
        &self,
        scores: ArrayViewMut2<F>,
        scale: F,
        g: &[F],
    ) -> Result<NaturalStep<F>> {
        match self.config.damping {
            Damping::Identity => self.identity_step(&Fisher::new(scores.view(), scale)?, g),
            Damping::Diagonal => self.diagonal_step(scores, scale, g),
        }
    }

    /// With D^{1/2} x = x', the system is (I' + lambda) x' = D^{-1/2} g for the Fisher I' of
    /// the scores S D^{-1/2} (written over `scores`); g^T x and S x are unchanged.
    fn diagonal_step<F: Real>(
        &self,
        mut scores: ArrayViewMut2<F>,
        scale: F,
        g: &[F],
    ) -> Result<NaturalStep<F>> {
        let d = {
            let fisher = Fisher::new(scores.view(), scale)?;
            check_g(&fisher, g, F::c(self.config.lambda))?;
            fisher.dim()
        };
        let c = scale.f64();
        let mut diag = vec![0f64; d];
        // Fixed column chunks in parallel, rows summed in order: thread-independent.
        diag.par_chunks_mut(CHUNK).enumerate().for_each(|(i, out)| {
            let lo = i * CHUNK;
            let blk = scores.slice(s![.., lo..lo + out.len()]);
            for row in blk.rows() {
                for (d, v) in out.iter_mut().zip(row) {
                    *d += c * c * v.f64() * v.f64();
                }
            }
        });
        let mean = diag.iter().sum::<f64>() / diag.len().max(1) as f64;
        if !(mean.is_finite() && mean > 0.0) {
            return Err(Error::invalid(format!(
                "the Fisher diagonal has mean {mean}: no diagonal damping"
            )));
        }
        let inv_sqrt: Vec<F> = diag
            .iter()
            .map(|d| F::c(1.0 / (d + DIAGONAL_FLOOR * mean).sqrt()))
            .collect();
        scores.rows_mut().into_iter().for_each(|mut row| {
            row.as_slice_mut()
                .expect("score rows are contiguous")
                .par_chunks_mut(CHUNK)
                .zip(inv_sqrt.par_chunks(CHUNK))
                .for_each(|(r, w)| {
                    for (v, w) in r.iter_mut().zip(w) {
                        *v *= *w;
                    }
                });
        });
        let g2: Vec<F> = g.iter().zip(&inv_sqrt).map(|(a, w)| *a * *w).collect();
        let inner = Fisher::new(scores.view(), scale)?;
        let mut step = self.identity_step(&inner, &g2)?;
        for (x, w) in step.direction.iter_mut().zip(&inv_sqrt) {
            *x *= *w;
        }
        Ok(step)
    }

    fn identity_step<F: Real>(&self, fisher: &Fisher<F>, g: &[F]) -> Result<NaturalStep<F>> {
        let lambda = F::c(self.config.lambda);
        let (x, sx) = match self.config.solver {
            Solver::Cg { iters } => {
                let x = conjugate_gradient(fisher, lambda, g, iters)?.x;
                let sx = fisher.s_times(ArrayView1::from(&x[..]));
                (x, sx)
            }
            Solver::CgGram { iters } => {
                let (sol, sx) = cg_gram(fisher, lambda, g, iters)?;
                (sol.x, sx)
            }
            Solver::Woodbury => woodbury_sx(fisher, lambda, g)?,
        };
        let (eta, predicted_kl) = step_from(fisher, g, &x, &sx, F::c(self.config.max_kl))?;
        Ok(NaturalStep {
            direction: x,
            eta,
            predicted_kl,
        })
    }
}
