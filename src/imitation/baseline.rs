//! A task-agnostic linear baseline `b(s, t) = w^T phi(s, t)`, rllab's `LinearFeatureBaseline`:
//! `phi = [obs, obs^2, t/100, (t/100)^2, (t/100)^3, 1]` with the observation clipped to
//! [-10, 10], fitted by ridge least squares on discounted returns. Policy-gradient learners
//! subtract it from returns (or build GAE advantages on it); it predicts 0 until fitted.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::nn::natural::cholesky_solve;

/// Observations are clipped to `[-CLIP, CLIP]` before they become features.
const CLIP: f64 = 10.0;
/// The time features read `t / TIME_SCALE`.
const TIME_SCALE: f64 = 100.0;
/// How many times the ridge is raised tenfold when the normal equations are not positive
/// definite (rllab: 5).
const RIDGE_RETRIES: usize = 5;

/// `b(s, t) = w^T phi(s, t)`; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearBaseline {
    obs_dim: usize,
    /// Ridge added to the diagonal of the normal equations (rllab: 1e-5).
    ridge: f64,
    /// `2 obs_dim + 4` weights once fitted; empty before.
    weights: Vec<f64>,
    /// The ridge the last fit needed (`ridge` times a power of 10).
    ridge_used: f64,
}

impl LinearBaseline {
    /// A baseline over observations of width `obs_dim`; predicts 0 until fitted.
    pub fn new(obs_dim: usize, ridge: f64) -> Self {
        LinearBaseline {
            obs_dim,
            ridge,
            weights: Vec::new(),
            ridge_used: ridge,
        }
    }

    /// Number of features (and weights): `2 obs_dim + 4`.
    pub fn features(&self) -> usize {
        2 * self.obs_dim + 4
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn is_fitted(&self) -> bool {
        self.weights.len() == self.features()
    }

    /// The fitted weights (empty before the first fit).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// The ridge the last fit used: the configured one, raised tenfold per retry when the
    /// normal equations were not positive definite.
    pub fn ridge_used(&self) -> f64 {
        self.ridge_used
    }

    fn phi(&self, obs: &[f32], t: usize, out: &mut Vec<f64>) {
        out.clear();
        out.extend(obs.iter().map(|&v| (v as f64).clamp(-CLIP, CLIP)));
        for i in 0..obs.len() {
            let v = out[i];
            out.push(v * v);
        }
        let s = t as f64 / TIME_SCALE;
        out.extend_from_slice(&[s, s * s, s * s * s, 1.0]);
    }

    /// `w^T phi(obs, t)`; 0 before the first fit, NaN when `obs` does not have `obs_dim`
    /// values (a caller checking its predictions for finiteness sees the mistake).
    pub fn predict(&self, obs: &[f32], t: usize) -> f64 {
        if obs.len() != self.obs_dim {
            return f64::NAN;
        }
        if !self.is_fitted() {
            return 0.0;
        }
        let mut phi = Vec::with_capacity(self.features());
        self.phi(obs, t, &mut phi);
        phi.iter().zip(&self.weights).map(|(a, b)| a * b).sum()
    }

    /// Least squares with ridge on these rows (replaces the previous fit); rows are
    /// `(obs, t, target)`. Solves the normal equations `(Phi^T Phi + ridge I) w = Phi^T y` in
    /// f64 by Cholesky, raising the ridge tenfold up to 5 times when they are not positive
    /// definite. On error the previous fit is kept.
    pub fn fit(&mut self, rows: &[(&[f32], usize, f64)]) -> Result<()> {
        if rows.is_empty() {
            return Err(Error::invalid("linear baseline: no rows to fit"));
        }
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::invalid(format!(
                "linear baseline: ridge must be finite and >= 0, got {}",
                self.ridge
            )));
        }
        let k = self.features();
        let mut a = ndarray::Array2::<f64>::zeros((k, k));
        let mut b = vec![0.0; k];
        let mut phi = Vec::with_capacity(k);
        for (i, &(obs, t, y)) in rows.iter().enumerate() {
            if obs.len() != self.obs_dim {
                return Err(Error::invalid(format!(
                    "linear baseline: row {i} has an observation of width {}, expected {}",
                    obs.len(),
                    self.obs_dim
                )));
            }
            if let Some(j) = obs.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(format!(
                    "linear baseline: row {i}: observation value {j} is not finite ({})",
                    obs[j]
                )));
            }
            if !y.is_finite() {
                return Err(Error::invalid(format!(
                    "linear baseline: row {i}: target is not finite ({y})"
                )));
            }
            self.phi(obs, t, &mut phi);
            for (r, &p) in phi.iter().enumerate() {
                b[r] += p * y;
                // The upper triangle; mirrored below.
                for (c, &q) in phi.iter().enumerate().skip(r) {
                    a[[r, c]] += p * q;
                }
            }
        }
        for r in 0..k {
            for c in 0..r {
                a[[r, c]] = a[[c, r]];
            }
        }
        let mut ridge = self.ridge;
        for attempt in 0..=RIDGE_RETRIES {
            let mut m = a.clone();
            for d in 0..k {
                m[[d, d]] += ridge;
            }
            if let Ok(w) = cholesky_solve(&m, &b) {
                if w.iter().all(|v| v.is_finite()) {
                    self.weights = w;
                    self.ridge_used = ridge;
                    return Ok(());
                }
            }
            if attempt < RIDGE_RETRIES {
                ridge = if ridge > 0.0 { ridge * 10.0 } else { 1e-8 };
            }
        }
        Err(Error::invalid(format!(
            "linear baseline: the normal equations of {} rows are not positive definite even \
             with ridge {ridge}",
            rows.len()
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn predicts_zero_before_fit() {
        let b = LinearBaseline::new(3, 1e-5);
        assert!(!b.is_fitted());
        assert_eq!(b.predict(&[1.0, -2.0, 0.5], 7), 0.0);
        assert!(b.predict(&[1.0], 7).is_nan());
    }

    #[test]
    fn recovers_a_linear_function_of_the_features() {
        let mut rng = StdRng::seed_from_u64(3);
        // Observation 2 exceeds the clip: its feature is 10 whatever the value.
        let w_true = [0.5, -1.5, 2.0, 0.25, 0.1, -0.3, 3.0, -2.0, 0.7, 4.0];
        let truth = |o: &[f32], t: usize| {
            let c: Vec<f64> = o.iter().map(|&v| (v as f64).clamp(-10.0, 10.0)).collect();
            let s = t as f64 / 100.0;
            let phi = [
                c[0],
                c[1],
                c[2],
                c[0] * c[0],
                c[1] * c[1],
                c[2] * c[2],
                s,
                s * s,
                s * s * s,
                1.0,
            ];
            phi.iter().zip(&w_true).map(|(a, b)| a * b).sum::<f64>()
        };
        let obs: Vec<[f32; 3]> = (0..400)
            .map(|_| {
                [
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-20.0..20.0),
                ]
            })
            .collect();
        let rows: Vec<(&[f32], usize, f64)> = obs
            .iter()
            .enumerate()
            .map(|(i, o)| (&o[..], (i * 7) % 300, truth(o, (i * 7) % 300)))
            .collect();
        let mut b = LinearBaseline::new(3, 1e-9);
        b.fit(&rows).unwrap();
        assert!(b.is_fitted());
        for (o, t, y) in &rows[..50] {
            assert!(
                (b.predict(o, *t) - y).abs() < 1e-5,
                "{} vs {y}",
                b.predict(o, *t)
            );
        }
        let fresh = [1.0f32, 0.5, -30.0];
        assert!((b.predict(&fresh, 123) - truth(&fresh, 123)).abs() < 1e-5);
        // A second fit replaces the first.
        let zero: Vec<(&[f32], usize, f64)> = rows.iter().map(|&(o, t, _)| (o, t, 0.0)).collect();
        b.fit(&zero).unwrap();
        assert!(b.predict(&fresh, 123).abs() < 1e-9);
    }

    #[test]
    fn singular_features_raise_the_ridge() {
        // Constant observations: the features are collinear with the bias, so without a
        // ridge the normal equations are singular.
        let obs = [[1.0f32, 1.0]; 20];
        let rows: Vec<(&[f32], usize, f64)> = obs.iter().map(|o| (&o[..], 0, 2.0)).collect();
        let mut b = LinearBaseline::new(2, 0.0);
        b.fit(&rows).unwrap();
        assert!(b.ridge_used() > 0.0);
        assert!((b.predict(&[1.0, 1.0], 0) - 2.0).abs() < 1e-3);
    }

    #[test]
    fn bad_rows_are_errors_that_say_what_is_wrong() {
        let mut b = LinearBaseline::new(2, 1e-5);
        let e = b.fit(&[]).unwrap_err().to_string();
        assert!(e.contains("no rows"), "{e}");
        let o = [1.0f32, 2.0, 3.0];
        let e = b.fit(&[(&o[..], 0, 1.0)]).unwrap_err().to_string();
        assert!(
            e.contains("row 0") && e.contains("width 3, expected 2"),
            "{e}"
        );
        let o = [1.0f32, 2.0];
        let e = b
            .fit(&[(&o[..], 0, 1.0), (&o[..], 1, f64::NAN)])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("row 1") && e.contains("target is not finite"),
            "{e}"
        );
        let o2 = [1.0f32, f32::INFINITY];
        let e = b.fit(&[(&o2[..], 0, 1.0)]).unwrap_err().to_string();
        assert!(e.contains("observation value 1"), "{e}");
        assert!(!b.is_fitted());
    }
}
