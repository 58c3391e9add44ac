//! Tempering posteriors (p^(1/T), renormalised) and fitting the temperature T of least
//! negative log-likelihood on held-out posteriors.

use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result};

/// Bounds of the temperatures [`fit_temperature`] searches.
pub const TEMPERATURE_RANGE: (f64, f64) = (0.25, 32.0);

/// Mean negative log-likelihood of labels `y` under rows `p` tempered by `t`. A zero
/// probability counts as 1e-30, so one underflowed row cannot make it infinite.
pub fn tempered_nll(p: ArrayView2<f32>, y: &[usize], t: f64) -> f64 {
    const FLOOR: f64 = 1e-30;
    let beta = 1.0 / t;
    let mut total = 0.0;
    for (row, &c) in p.rows().into_iter().zip(y) {
        let logs = row.iter().map(|&v| (v as f64).max(FLOOR).ln() * beta);
        let max = logs.clone().fold(f64::NEG_INFINITY, f64::max);
        let lse = max + logs.map(|l| (l - max).exp()).sum::<f64>().ln();
        total += lse - (row[c] as f64).max(FLOOR).ln() * beta;
    }
    total / y.len().max(1) as f64
}

/// The temperature in [`TEMPERATURE_RANGE`] of least [`tempered_nll`] on `p` and `y`. The NLL
/// is convex in 1/T (a log-sum-exp of functions linear in it, less one), so a golden-section
/// search on 1/T finds the minimum.
pub fn fit_temperature(p: ArrayView2<f32>, y: &[usize]) -> Result<f64> {
    if p.nrows() != y.len() || y.is_empty() {
        return Err(Error::invalid(format!(
            "temperature: {} posterior rows for {} labels",
            p.nrows(),
            y.len()
        )));
    }
    if let Some(&bad) = y.iter().find(|&&c| c >= p.ncols()) {
        return Err(Error::invalid(format!(
            "temperature: label {bad} of {} classes",
            p.ncols()
        )));
    }
    let f = |beta: f64| tempered_nll(p, y, 1.0 / beta);
    let (mut lo, mut hi) = (1.0 / TEMPERATURE_RANGE.1, 1.0 / TEMPERATURE_RANGE.0);
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (hi - g * (hi - lo), lo + g * (hi - lo));
    let (mut fa, mut fb) = (f(a), f(b));
    for _ in 0..60 {
        if fa <= fb {
            hi = b;
            (b, fb) = (a, fa);
            a = hi - g * (hi - lo);
            fa = f(a);
        } else {
            lo = a;
            (a, fa) = (b, fb);
            b = lo + g * (hi - lo);
            fb = f(b);
        }
    }
    let beta = (lo + hi) / 2.0;
    if !f(beta).is_finite() {
        return Err(Error::invalid(
            "temperature: the posteriors' log-likelihood is not finite",
        ));
    }
    Ok(1.0 / beta)
}

/// Rows of probabilities raised to 1/`t` and renormalised; `t` = 1 leaves them as they are.
pub fn temper(p: &mut Array2<f32>, t: f64) {
    if t == 1.0 {
        return;
    }
    let e = (1.0 / t) as f32;
    for mut row in p.rows_mut() {
        row.mapv_inplace(|v| v.powf(e));
        let sum = row.sum();
        if sum > 0.0 {
            row /= sum;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Rows `softmax(sharpness * z)` for random logits `z`, and labels drawn from
    /// `softmax(z)`: posteriors overconfident by exactly `sharpness`.
    fn overconfident(n: usize, sharpness: f32, seed: u64) -> (Array2<f32>, Vec<usize>) {
        use rand::RngExt;
        let mut rng = StdRng::seed_from_u64(seed);
        let logit = Normal::new(0.0f32, 1.5).unwrap();
        let k = 6;
        let mut p = Array2::zeros((n, k));
        let mut y = Vec::new();
        for i in 0..n {
            let z: Vec<f32> = (0..k).map(|_| logit.sample(&mut rng)).collect();
            let softmax = |a: f32| {
                let e: Vec<f32> = z.iter().map(|&v| (a * v).exp()).collect();
                let sum: f32 = e.iter().sum();
                e.into_iter().map(move |v| v / sum)
            };
            let u: f32 = rng.random();
            let mut acc = 0.0;
            let label = softmax(1.0)
                .position(|q| {
                    acc += q;
                    u < acc
                })
                .unwrap_or(k - 1);
            y.push(label);
            for (j, v) in softmax(sharpness).enumerate() {
                p[[i, j]] = v;
            }
        }
        (p, y)
    }

    #[test]
    fn fitted_temperature_undoes_a_known_overconfidence() {
        for (sharpness, seed) in [(3.0f32, 1), (1.0, 2), (0.5, 3)] {
            let (p, y) = overconfident(4000, sharpness, seed);
            let t = fit_temperature(p.view(), &y).unwrap();
            assert!(
                (t / sharpness as f64 - 1.0).abs() < 0.1,
                "posteriors sharpened {sharpness}x give T = {t}"
            );
            let best = tempered_nll(p.view(), &y, t);
            for other in [t * 0.8, t * 1.25, 1.0] {
                assert!(best <= tempered_nll(p.view(), &y, other) + 1e-12);
            }
            // The NLL is that of the tempered rows, computed by hand.
            let mut q = p.clone();
            temper(&mut q, t);
            let by_hand: f64 = y
                .iter()
                .enumerate()
                .map(|(i, &c)| -(q[[i, c]] as f64).ln())
                .sum::<f64>()
                / y.len() as f64;
            assert!((best - by_hand).abs() < 1e-4, "{best} against {by_hand}");
        }
        // A zero probability on the label costs 1e-30, not infinity.
        let p = ndarray::array![[1.0f32, 0.0], [0.5, 0.5]];
        let nll = tempered_nll(p.view(), &[1, 0], 1.0);
        assert!(nll.is_finite() && nll > 30.0);
        let t = fit_temperature(p.view(), &[1, 0]).unwrap();
        assert!(
            (t / TEMPERATURE_RANGE.1 - 1.0).abs() < 1e-6,
            "one sure miss pushes T to the bound, got {t}"
        );
        assert!(fit_temperature(p.view(), &[1]).is_err());
        assert!(fit_temperature(p.view(), &[1, 2]).is_err());
    }
}
