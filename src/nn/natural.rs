//! Natural gradient (paper, Eq. 10): the Fisher estimate `I = S S^T` from per-trajectory score
//! vectors, the damped solve `(S S^T + lambda I) x = g` by conjugate gradient (never forming
//! the d x d matrix) or exactly by the Woodbury identity, and the KL-bounded step size.
//!
//! Scores are stored as the rows of a `K x d` array (each contiguous), i.e. the transpose of
//! the paper's d x K matrix S; `scale` multiplies every score (the paper: `1 / (H sqrt K)`).

// `!(x > 0)` on purpose: NaN must fail these positivity checks.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use ndarray::{
    linalg::general_mat_mul, s, Array1, Array2, ArrayView1, ArrayView2, ArrayViewMut1,
    ArrayViewMut2,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::policy::{EpisodeBatch, Policy, Trace};
use super::real::Real;
use crate::{Error, Result};

/// Column chunk of the parallel Fisher products (fixed, so results do not depend on threads).
const CHUNK: usize = 1 << 12;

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
        // Non-finite scores are caught by the solvers (Gram diagonal, or the CG result), which
        // saves a pass over the K x d matrix here.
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

    /// The unscaled Gram matrix `S S^T` and `S g` in one pass over S: per fixed column chunk
    /// (in parallel, while the chunk is in cache), summed in chunk order (deterministic).
    /// Errors if S has a non-finite entry (it shows on the Gram diagonal).
    pub fn gram_and_project(&self, g: ArrayView1<F>) -> Result<(Array2<F>, Array1<F>)> {
        let s = &self.scores;
        let (k, d) = s.dim();
        let parts: Vec<(Array2<F>, Array1<F>)> = (0..d.div_ceil(CHUNK))
            .into_par_iter()
            .map(|c| {
                let r = c * CHUNK..((c + 1) * CHUNK).min(d);
                let blk = s.slice(s![.., r.clone()]);
                let mut gm = Array2::<F>::zeros((k, k));
                general_mat_mul(F::one(), &blk, &blk.t(), F::zero(), &mut gm);
                (gm, blk.dot(&g.slice(s![r])))
            })
            .collect();
        let mut gm = Array2::<F>::zeros((k, k));
        let mut h = Array1::<F>::zeros(k);
        for (pg, ph) in &parts {
            gm += pg;
            h += ph;
        }
        if gm.diag().iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("a score vector has a non-finite entry"));
        }
        Ok((gm, h))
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

/// Result of a CG solve.
#[derive(Debug, Clone)]
pub struct CgSolution<F> {
    pub x: Vec<F>,
    /// `||g - (I + lambda) x||` at the end.
    pub residual_norm: F,
    pub iterations: usize,
}

/// Solves `(I + lambda) x = g` with `iters` conjugate-gradient iterations from `x = 0`
/// (stopping early only once the residual is below `eps |g|`). O(K d) per iteration: two
/// passes over S. The paper's method.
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
    // Residuals below eps |g| are rounding noise: stop there.
    let floor = rr * F::epsilon() * F::epsilon();
    let mut done = 0;
    for _ in 0..iters {
        if rr <= floor {
            break;
        }
        let mut ap = fisher.apply(p.view());
        ap.scaled_add(lambda, &p);
        let pap = p.dot(&ap);
        if !(pap > F::zero()) {
            if rr <= floor / F::epsilon() {
                break; // converged to rounding; the curvature estimate is noise
            }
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
    if x.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "conjugate gradient: non-finite result (non-finite score vectors?)",
        ));
    }
    Ok(CgSolution {
        x: x.to_vec(),
        residual_norm: rr.sqrt(),
        iterations: done,
    })
}

/// The same iterates as [`conjugate_gradient`] (in exact arithmetic), computed in the
/// (K+1)-dimensional space `span{g, rows of S}` that holds every CG vector: each vector is
/// `a g + S^T b`, so after one fused pass for the K x K Gram matrix and `S g` (O(K^2 d)) an
/// iteration costs O(K^2) instead of two passes over S, and one final pass forms x. Never
/// forms the d x d Fisher.
pub fn conjugate_gradient_gram<F: Real>(
    fisher: &Fisher<F>,
    lambda: F,
    g: &[F],
    iters: usize,
) -> Result<CgSolution<F>> {
    Ok(cg_gram(fisher, lambda, g, iters)?.0)
}

/// [`conjugate_gradient_gram`] and `S x`.
fn cg_gram<F: Real>(
    fisher: &Fisher<F>,
    lambda: F,
    g: &[F],
    iters: usize,
) -> Result<(CgSolution<F>, Array1<F>)> {
    check_g(fisher, g, lambda)?;
    let k = fisher.scores.nrows();
    let c2 = (fisher.scale * fisher.scale).f64();
    let lam = lambda.f64();
    let (gram, hf) = fisher.gram_and_project(ArrayView1::from(g))?;
    let gm = gram.mapv(|v| v.f64());
    let h: Array1<f64> = hf.mapv(|v| v.f64());
    let gg: f64 = g.iter().map(|v| v.f64() * v.f64()).sum();
    // <a1 g + S^T b1, a2 g + S^T b2>
    let dot = |a1: f64, b1: &Array1<f64>, a2: f64, b2: &Array1<f64>| -> f64 {
        a1 * a2 * gg + a1 * h.dot(b2) + a2 * h.dot(b1) + b1.dot(&gm.dot(b2))
    };
    // (lambda + c^2 S^T S)(a g + S^T b) = (lambda a) g + S^T (lambda b + c^2 (a h + G b)).
    let apply = |a: f64, b: &Array1<f64>| -> (f64, Array1<f64>) {
        let sv = &h * a + gm.dot(b);
        (lam * a, b * lam + sv * c2)
    };
    let (mut xa, mut xb) = (0.0, Array1::<f64>::zeros(k));
    let (mut ra, mut rb) = (1.0, Array1::<f64>::zeros(k));
    let (mut pa, mut pb) = (ra, rb.clone());
    let mut rr = gg;
    let eps = F::epsilon().f64();
    let floor = gg * eps * eps;
    let mut done = 0;
    for _ in 0..iters {
        if rr <= floor {
            break;
        }
        let (qa, qb) = apply(pa, &pb);
        let pap = dot(pa, &pb, qa, &qb);
        if !(pap > 0.0) {
            if rr <= gg * eps {
                break; // converged to the rounding of the representation
            }
            return Err(Error::invalid(
                "conjugate gradient: the damped Fisher is not positive definite (use lambda > 0)",
            ));
        }
        let alpha = rr / pap;
        xa += alpha * pa;
        xb.scaled_add(alpha, &pb);
        ra -= alpha * qa;
        rb.scaled_add(-alpha, &qb);
        let rr_new = dot(ra, &rb, ra, &rb).max(0.0);
        let beta = rr_new / rr;
        pa = ra + beta * pa;
        pb = &rb + &(pb * beta);
        rr = rr_new;
        done += 1;
    }
    let xbf = xb.mapv(F::c);
    let stx = fisher.st_times(xbf.view());
    let xaf = F::c(xa);
    let x: Vec<F> = g
        .iter()
        .zip(stx.iter())
        .map(|(gi, s)| xaf * *gi + *s)
        .collect();
    // S x = a S g + G b: the step's predicted KL needs no further pass.
    let sx = (&h * xa + gm.dot(&xb)).mapv(F::c);
    Ok((
        CgSolution {
            x,
            residual_norm: F::c(rr.sqrt()),
            iterations: done,
        },
        sx,
    ))
}

/// Solves `(I + lambda) x = g` exactly with the Woodbury identity:
/// `x = (g - U (lambda I_K + U^T U)^{-1} U^T g) / lambda` with `U = scale S^T`; one fused
/// pass for the Gram matrix and `S g`, a K x K Cholesky solve, one pass for `S^T y`:
/// O(K^2 d + K^3). Needs `lambda > 0`.
pub fn woodbury<F: Real>(fisher: &Fisher<F>, lambda: F, g: &[F]) -> Result<Vec<F>> {
    Ok(woodbury_sx(fisher, lambda, g)?.0)
}

/// [`woodbury`] and `S x`.
fn woodbury_sx<F: Real>(fisher: &Fisher<F>, lambda: F, g: &[F]) -> Result<(Vec<F>, Array1<F>)> {
    check_g(fisher, g, lambda)?;
    if lambda <= F::zero() {
        return Err(Error::invalid("the Woodbury solve needs lambda > 0"));
    }
    let k = fisher.scores.nrows();
    let c = fisher.scale.f64();
    let (gram, h) = fisher.gram_and_project(ArrayView1::from(g))?;
    let lam = lambda.f64();
    let gm = gram.mapv(|v| v.f64());
    let a = Array2::from_shape_fn((k, k), |(i, j)| {
        c * c * gm[[i, j]] + if i == j { lam } else { 0.0 }
    });
    let ug: Vec<f64> = h.iter().map(|v| v.f64() * c).collect();
    let y = Array1::from(cholesky_solve(&a, &ug)?);
    let uy = fisher.st_times(y.mapv(F::c).view());
    let (sc, inv) = (fisher.scale, F::one() / lambda);
    let x = g
        .iter()
        .zip(uy.iter())
        .map(|(gi, u)| (*gi - sc * *u) * inv)
        .collect();
    // S x = (S g - c G y) / lambda.
    let sx = ((h.mapv(|v| v.f64()) - gm.dot(&y) * c) / lam).mapv(F::c);
    Ok((x, sx))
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
    /// CG's iterates computed in the span of g and the scores ([`conjugate_gradient_gram`]).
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
            Solver::Cg { iters: 0 } | Solver::CgGram { iters: 0 } => {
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

/// `eta = sqrt(delta / g^T x)` and the predicted KL `0.5 eta^2 x^T I x` (one pass for `S x`).
pub fn kl_step_size<F: Real>(fisher: &Fisher<F>, g: &[F], x: &[F], delta: F) -> Result<(F, F)> {
    let sx = fisher.s_times(ArrayView1::from(x));
    step_from(fisher, g, x, &sx, delta)
}

fn step_from<F: Real>(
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
