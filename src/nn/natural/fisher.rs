//! The Fisher estimate `I = scale^2 S S^T` from per-trajectory score vectors: its products
//! with a vector and its Gram matrix, in fixed column chunks in parallel (results do not
//! depend on the thread count); and the checks every solve makes of its inputs.

use ndarray::{linalg::general_mat_mul, s, Array1, Array2, ArrayView1, ArrayView2, ArrayViewMut1};
use rayon::prelude::*;

use crate::nn::real::Real;
use crate::{Error, Result};

/// Column chunk of the parallel Fisher products (fixed, so results do not depend on threads).
pub(super) const CHUNK: usize = 1 << 12;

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
                (gram_of(blk), blk.dot(&g.slice(s![r])))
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
            .map(|c| gram_of(s.slice(s![.., c * CHUNK..((c + 1) * CHUNK).min(d)])))
            .collect();
        let mut g = Array2::<F>::zeros((k, k));
        for p in &parts {
            g += p;
        }
        g *= self.scale * self.scale;
        g
    }
}

/// `b b^T` from three products of its row halves (top-left, bottom-left, bottom-right) and
/// the mirror of the bottom-left: 3/4 of one product's work. `fma(a, b, c) = fma(b, a, c)`, so
/// one whole product is exactly symmetric and the mirror is bit-identical to it.
pub(super) fn gram_of<F: Real>(b: ArrayView2<F>) -> Array2<F> {
    let k = b.nrows();
    let mut g = Array2::<F>::zeros((k, k));
    let h = k / 2;
    if h < 8 {
        general_mat_mul(F::one(), &b, &b.t(), F::zero(), &mut g);
        return g;
    }
    let (top, bottom) = (b.slice(s![..h, ..]), b.slice(s![h.., ..]));
    general_mat_mul(
        F::one(),
        &top,
        &top.t(),
        F::zero(),
        &mut g.slice_mut(s![..h, ..h]),
    );
    general_mat_mul(
        F::one(),
        &bottom,
        &top.t(),
        F::zero(),
        &mut g.slice_mut(s![h.., ..h]),
    );
    general_mat_mul(
        F::one(),
        &bottom,
        &bottom.t(),
        F::zero(),
        &mut g.slice_mut(s![h.., h..]),
    );
    for i in 0..h {
        for j in h..k {
            g[[i, j]] = g[[j, i]];
        }
    }
    g
}

/// Error unless `g` fits the scores and is finite, and `lambda` is finite and >= 0.
pub(super) fn check_g<F: Real>(fisher: &Fisher<F>, g: &[F], lambda: F) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn the_gram_from_row_halves_is_bit_identical_to_one_product() {
        let mut rng = StdRng::seed_from_u64(5);
        for &(k, d) in &[(50, 4096), (17, 300), (16, 33), (7, 100), (1, 5)] {
            let b = Array2::from_shape_fn((k, d), |_| rng.random_range(-1.0..1.0f32));
            let mut want = Array2::zeros((k, k));
            general_mat_mul(1.0, &b, &b.t(), 0.0, &mut want);
            let got = gram_of(b.view());
            assert!(
                want.iter()
                    .zip(&got)
                    .all(|(x, y)| x.to_bits() == y.to_bits()),
                "K = {k}, d = {d}"
            );
        }
    }
}
