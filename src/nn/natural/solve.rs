//! Solves of the damped Fisher system `(I + lambda) x = g`: conjugate gradient (the paper's,
//! never forming the d x d matrix), the same iterates in the span of the scores, and the exact
//! Woodbury solve with its K x K Cholesky factorisation.

// `!(x > 0)` on purpose: NaN must fail these positivity checks.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use ndarray::{Array1, Array2, ArrayView1};

use super::fisher::{check_g, Fisher};
use crate::nn::real::Real;
use crate::{Error, Result};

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
pub(super) fn cg_gram<F: Real>(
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
pub(super) fn woodbury_sx<F: Real>(
    fisher: &Fisher<F>,
    lambda: F,
    g: &[F],
) -> Result<(Vec<F>, Array1<F>)> {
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
