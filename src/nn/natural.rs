//! Natural gradient (paper, Eq. 10): the Fisher estimate `I = S S^T` from per-trajectory score
//! vectors, the damped solve `(S S^T + lambda I) x = g` by conjugate gradient (never forming
//! the d x d matrix) or exactly by the Woodbury identity, and the KL-bounded step size.
//!
//! Scores are stored as the rows of a `K x d` array (each contiguous), i.e. the transpose of
//! the paper's d x K matrix S; `scale` multiplies every score (the paper: `1 / (H sqrt K)`).

use ndarray::{linalg::general_mat_mul, s, Array1, Array2, ArrayView1, ArrayView2, ArrayViewMut1};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::real::Real;
use crate::{Error, Result};

/// Column chunk of the parallel Fisher products (fixed, so results do not depend on threads).
const CHUNK: usize = 1 << 14;

/// The Fisher estimate `scale^2 * sum_k s_k s_k^T` over the rows `s_k` of `scores`.
#[derive(Debug, Clone, Copy)]
pub struct Fisher<'a, F> {
    pub scores: ArrayView2<'a, F>,
    pub scale: F,
}

impl<'a, F: Real> Fisher<'a, F> {
    pub fn new(scores: ArrayView2<'a, F>, scale: F) -> Result<Self> {
        if !(scale.is_finite() && scale > F::zero()) {
            return Err(Error::invalid(format!(
                "Fisher scale must be finite and > 0, got {scale}"
            )));
        }
        if scores.nrows() == 0 {
            return Err(Error::invalid(
                "the Fisher estimate needs at least one score vector",
            ));
        }
        if scores.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("a score vector has a non-finite entry"));
        }
        Ok(Fisher { scores, scale })
    }

    /// The paper's scaling for K trajectories of horizon H: `1 / (H sqrt K)`.
    pub fn paper_scale(horizon: usize, k: usize) -> F {
        F::c(1.0 / (horizon.max(1) as f64 * (k.max(1) as f64).sqrt()))
    }

    pub fn dim(&self) -> usize {
        self.scores.ncols()
    }

    /// `I v` in O(K d), as `scale^2 * S^T (S v)`.
    pub fn apply(&self, v: ArrayView1<F>) -> Array1<F> {
        let sv = self.s_times(v);
        let mut out = self.st_times(sv.view());
        out *= self.scale * self.scale;
        out
    }

    /// `S v` (length K), rows in parallel.
    pub fn s_times(&self, v: ArrayView1<F>) -> Array1<F> {
        let s = &self.scores;
        let out: Vec<F> = (0..s.nrows())
            .into_par_iter()
            .map(|i| s.row(i).dot(&v))
            .collect();
        Array1::from(out)
    }

    /// `S^T u` (length d), in fixed column chunks in parallel; every entry is summed in the
    /// same order whatever the thread count.
    pub fn st_times(&self, u: ArrayView1<F>) -> Array1<F> {
        let s = &self.scores;
        let mut out = Array1::<F>::zeros(s.ncols());
        out.as_slice_mut()
            .expect("fresh array")
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(c, o)| {
                let lo = c * CHUNK;
                let hi = lo + o.len();
                let mut ov = ArrayViewMut1::from(o);
                for i in 0..s.nrows() {
                    ov.scaled_add(u[i], &s.slice(s![i, lo..hi]));
                }
            });
        out
    }

    /// The K x K Gram matrix `scale^2 S S^T`: partial products over fixed column chunks in
    /// parallel, summed in chunk order (deterministic).
    pub fn gram(&self) -> Array2<F> {
        let s = &self.scores;
        let (k, d) = s.dim();
        let chunks = d.div_ceil(CHUNK);
        let parts: Vec<Array2<F>> = (0..chunks)
            .into_par_iter()
            .map(|c| {
                let blk = s.slice(s![.., c * CHUNK..((c + 1) * CHUNK).min(d)]);
                let mut g = Array2::<F>::zeros((k, k));
                general_mat_mul(F::one(), &blk, &blk.t(), F::zero(), &mut g);
                g
            })
            .collect();
        let mut g = Array2::<F>::zeros((k, k));
        for p in &parts {
            g += p;
        }
        g *= self.scale * self.scale;
        g
    }
}

fn check_g<F: Real>(fisher: &Fisher<F>, g: &[F], lambda: F) -> Result<()> {
    if g.len() != fisher.dim() {
        return Err(Error::invalid(format!(
            "gradient has {} entries, the scores {}",
            g.len(),
            fisher.dim()
        )));
    }
    if g.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("gradient has a non-finite entry"));
    }
    if !(lambda.is_finite() && lambda >= F::zero()) {
        return Err(Error::invalid(format!(
            "damping lambda must be finite and >= 0, got {lambda}"
        )));
    }
    Ok(())
}

/// Result of [`conjugate_gradient`].
#[derive(Debug, Clone)]
pub struct CgSolution<F> {
    pub x: Vec<F>,
    /// `||g - (I + lambda) x||` at the end.
    pub residual_norm: F,
    pub iterations: usize,
}

/// Solves `(I + lambda) x = g` with `iters` conjugate-gradient iterations from `x = 0`
/// (stopping early only at an exact zero residual). O(K d) per iteration.
pub fn conjugate_gradient<F: Real>(
    fisher: &Fisher<F>,
    lambda: F,
    g: &[F],
    iters: usize,
) -> Result<CgSolution<F>> {
    check_g(fisher, g, lambda)?;
    let b = ArrayView1::from(g);
    let mut x = Array1::<F>::zeros(g.len());
    let mut r = b.to_owned();
    let mut p = r.clone();
    let mut rr = r.dot(&r);
    let mut done = 0;
    for _ in 0..iters {
        if rr == F::zero() {
            break;
        }
        let mut ap = fisher.apply(p.view());
        ap.scaled_add(lambda, &p);
        let pap = p.dot(&ap);
        if !(pap > F::zero()) {
            return Err(Error::invalid(
                "conjugate gradient: the damped Fisher is not positive definite (use lambda > 0)",
            ));
        }
        let alpha = rr / pap;
        x.scaled_add(alpha, &p);
        r.scaled_add(-alpha, &ap);
        let rr_new = r.dot(&r);
        let beta = rr_new / rr;
        p *= beta;
        p += &r;
        rr = rr_new;
        done += 1;
    }
    Ok(CgSolution {
        x: x.to_vec(),
        residual_norm: rr.sqrt(),
        iterations: done,
    })
}

/// Solves `(I + lambda) x = g` exactly with the Woodbury identity:
/// `x = (g - U (lambda I_K + U^T U)^{-1} U^T g) / lambda` with `U = scale S^T`; a K x K
/// Cholesky solve, O(K^2 d + K^3). Needs `lambda > 0`.
pub fn woodbury<F: Real>(fisher: &Fisher<F>, lambda: F, g: &[F]) -> Result<Vec<F>> {
    check_g(fisher, g, lambda)?;
    if lambda <= F::zero() {
        return Err(Error::invalid("the Woodbury solve needs lambda > 0"));
    }
    let s = &fisher.scores;
    let k = s.nrows();
    let sc = fisher.scale;
    let mut gram = Array2::<F>::zeros((k, k));
    general_mat_mul(sc * sc, s, &s.t(), F::zero(), &mut gram);
    let lam = lambda.f64();
    let a = Array2::from_shape_fn((k, k), |(i, j)| {
        gram[[i, j]].f64() + if i == j { lam } else { 0.0 }
    });
    let ug: Vec<f64> = s
        .dot(&ArrayView1::from(g))
        .iter()
        .map(|v| v.f64() * sc.f64())
        .collect();
    let y = cholesky_solve(&a, &ug)?;
    let yf = Array1::from_iter(y.iter().map(|v| F::c(*v)));
    let uy = s.t().dot(&yf);
    let inv = F::one() / lambda;
    Ok(g.iter()
        .zip(uy.iter())
        .map(|(gi, u)| (*gi - sc * *u) * inv)
        .collect())
}

/// Solves the symmetric positive definite system `a x = b` by Cholesky factorisation.
pub fn cholesky_solve(a: &Array2<f64>, b: &[f64]) -> Result<Vec<f64>> {
    let n = a.nrows();
    if a.ncols() != n || b.len() != n {
        return Err(Error::invalid("cholesky_solve: shape mismatch"));
    }
    let mut l = Array2::<f64>::zeros((n, n));
    for j in 0..n {
        let mut d = a[[j, j]];
        for k in 0..j {
            d -= l[[j, k]] * l[[j, k]];
        }
        if !(d > 0.0) {
            return Err(Error::invalid(
                "cholesky_solve: matrix is not positive definite",
            ));
        }
        let d = d.sqrt();
        l[[j, j]] = d;
        for i in j + 1..n {
            let mut v = a[[i, j]];
            for k in 0..j {
                v -= l[[i, k]] * l[[j, k]];
            }
            l[[i, j]] = v / d;
        }
    }
    let mut y = b.to_vec();
    for i in 0..n {
        for k in 0..i {
            y[i] -= l[[i, k]] * y[k];
        }
        y[i] /= l[[i, i]];
    }
    for i in (0..n).rev() {
        for k in i + 1..n {
            y[i] -= l[[k, i]] * y[k];
        }
        y[i] /= l[[i, i]];
    }
    Ok(y)
}

/// How the damped Fisher system is solved.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Solver {
    /// Conjugate gradient with a fixed number of iterations (the paper's method).
    Cg { iters: usize },
    /// Exact solve by the Woodbury identity (cheaper when K is small).
    Woodbury,
}

/// Natural-gradient settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NaturalConfig {
    /// Damping lambda added to the Fisher estimate.
    pub lambda: f64,
    /// KL bound delta of the step size `eta = sqrt(delta / g^T x)`.
    pub max_kl: f64,
    pub solver: Solver,
}

impl NaturalConfig {
    /// Validates into a [`NaturalGradient`].
    pub fn build(&self) -> Result<NaturalGradient> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(Error::invalid(format!(
                "lambda must be finite and >= 0, got {}",
                self.lambda
            )));
        }
        if !(self.max_kl.is_finite() && self.max_kl > 0.0) {
            return Err(Error::invalid(format!(
                "max_kl must be finite and > 0, got {}",
                self.max_kl
            )));
        }
        match self.solver {
            Solver::Cg { iters: 0 } => {
                return Err(Error::invalid("CG needs at least one iteration"))
            }
            Solver::Woodbury if self.lambda == 0.0 => {
                return Err(Error::invalid("the Woodbury solve needs lambda > 0"))
            }
            _ => {}
        }
        Ok(NaturalGradient {
            config: self.clone(),
        })
    }
}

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
}

/// Checked natural-gradient solver; see [`NaturalConfig`].
#[derive(Debug, Clone)]
pub struct NaturalGradient {
    pub config: NaturalConfig,
}

impl NaturalGradient {
    /// The natural direction for gradient `g` and its KL-bounded step size.
    pub fn step<F: Real>(&self, fisher: &Fisher<F>, g: &[F]) -> Result<NaturalStep<F>> {
        let lambda = F::c(self.config.lambda);
        let x = match self.config.solver {
            Solver::Cg { iters } => conjugate_gradient(fisher, lambda, g, iters)?.x,
            Solver::Woodbury => woodbury(fisher, lambda, g)?,
        };
        let (eta, predicted_kl) = kl_step_size(fisher, g, &x, F::c(self.config.max_kl))?;
        Ok(NaturalStep {
            direction: x,
            eta,
            predicted_kl,
        })
    }
}

/// `eta = sqrt(delta / g^T x)` and the predicted KL `0.5 eta^2 x^T I x`.
pub fn kl_step_size<F: Real>(fisher: &Fisher<F>, g: &[F], x: &[F], delta: F) -> Result<(F, F)> {
    let gx: F = g.iter().zip(x).map(|(a, b)| *a * *b).sum();
    if !(gx > F::zero() && gx.is_finite()) {
        return Err(Error::invalid(format!(
            "g^T x = {gx} is not positive: no descent step (zero gradient?)"
        )));
    }
    let eta = (delta / gx).sqrt();
    let xv = ArrayView1::from(x);
    let xfx = xv.dot(&fisher.apply(xv));
    Ok((eta, F::c(0.5) * eta * eta * xfx))
}
