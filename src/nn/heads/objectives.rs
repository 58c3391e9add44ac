//! Gradients w.r.t. the head ([`HeadGrad`]) of the AggreVaTeD objectives (Eq. 7, Eq. 8/9),
//! of the score `log rho(tau)`, and of an entropy bonus.

use ndarray::{Array2, Array3};

use super::actions::Actions;
use super::dist::{check_dims2, check_dims3, DistBatch};
use crate::nn::real::Real;
use crate::{Error, Result};

/// Gradient of a scalar objective w.r.t. the head's inputs: the network outputs `(T, B, out)`
/// and, for a Gaussian, the log-std per step `(T, B, D)` (summed into the shared parameter).
#[derive(Debug, Clone)]
pub struct HeadGrad<F> {
    pub d_out: Array3<F>,
    pub d_log_std: Option<Array3<F>>,
}

impl<F: Real> DistBatch<F> {
    /// The summed entropy (as [`DistBatch::entropy`]) and its gradient w.r.t. the head, for
    /// an entropy bonus: `dH/dl_k = -p_k (log p_k + H_t)` over legal actions; for a Gaussian
    /// `dH/dlog_std = 1` per dimension and step.
    pub fn entropy_grad(&self, lengths: &[usize]) -> (F, HeadGrad<F>) {
        let h = self.entropy(lengths);
        match self {
            DistBatch::Categorical { probs, log_probs } => {
                let mut d = Array3::zeros(probs.raw_dim());
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        let mut ht = F::zero();
                        for k in 0..probs.dim().2 {
                            if probs[[t, e, k]] > F::zero() {
                                ht -= probs[[t, e, k]] * log_probs[[t, e, k]];
                            }
                        }
                        for k in 0..probs.dim().2 {
                            let p = probs[[t, e, k]];
                            if p > F::zero() {
                                d[[t, e, k]] = -p * (log_probs[[t, e, k]] + ht);
                            }
                        }
                    }
                }
                (
                    h,
                    HeadGrad {
                        d_out: d,
                        d_log_std: None,
                    },
                )
            }
            DistBatch::Gaussian { mean, .. } => {
                let mut ds = Array3::zeros(mean.raw_dim());
                for (e, &len) in lengths.iter().enumerate() {
                    ds.slice_mut(ndarray::s![..len, e, ..]).fill(F::one());
                }
                (
                    h,
                    HeadGrad {
                        d_out: Array3::zeros(mean.raw_dim()),
                        d_log_std: Some(ds),
                    },
                )
            }
        }
    }

    /// Eq. 7 of the paper: `L = sum_t sum_a pi(a|s_t) A(s_t, a)` over legal actions (the
    /// advantages of illegal actions are ignored, so they may be infinite), and dL/dlogits.
    /// `advantages` is `(T, B, A)`. Categorical heads only.
    pub fn expected_advantage(
        &self,
        advantages: &Array3<F>,
        lengths: &[usize],
    ) -> Result<(F, HeadGrad<F>)> {
        let DistBatch::Categorical { probs, .. } = self else {
            return Err(Error::invalid(
                "the expected-advantage loss needs a categorical head",
            ));
        };
        check_dims3(advantages.dim(), probs.dim(), "advantages")?;
        let (t_max, b, a) = probs.dim();
        let mut d = Array3::zeros((t_max, b, a));
        let mut total = F::zero();
        for (e, &len) in lengths.iter().enumerate() {
            for t in 0..len {
                let mut mean = F::zero();
                for k in 0..a {
                    let p = probs[[t, e, k]];
                    if p > F::zero() {
                        let adv = advantages[[t, e, k]];
                        if !adv.is_finite() {
                            return Err(Error::invalid(format!(
                                "episode {e} step {t}: advantage of legal action {k} is not finite"
                            )));
                        }
                        mean += p * adv;
                    }
                }
                total += mean;
                for k in 0..a {
                    let p = probs[[t, e, k]];
                    if p > F::zero() {
                        d[[t, e, k]] = p * (advantages[[t, e, k]] - mean);
                    }
                }
            }
        }
        Ok((
            total,
            HeadGrad {
                d_out: d,
                d_log_std: None,
            },
        ))
    }

    /// Least squares of the head's logits on `targets` `(T, B, A)`, both centred over each
    /// state's legal actions: `L = 1/2 sum_t sum_a (z_a - mean z - (y_a - mean y))^2`. A
    /// softmax is unchanged by a constant per state, so this fits the logits as a regressor of
    /// `y` up to that constant (policy boosting's fit of -A). The centred logits are the
    /// log-probabilities centred, and since the residuals sum to 0 over the legal actions the
    /// gradient w.r.t. each legal logit is its residual.
    pub fn centered_squared_error(
        &self,
        targets: &Array3<F>,
        lengths: &[usize],
    ) -> Result<(F, HeadGrad<F>)> {
        let DistBatch::Categorical { log_probs, .. } = self else {
            return Err(Error::invalid(
                "a regression of the logits needs a categorical head",
            ));
        };
        check_dims3(targets.dim(), log_probs.dim(), "targets")?;
        let (t_max, b, a) = log_probs.dim();
        let mut d = Array3::zeros((t_max, b, a));
        let mut total = F::zero();
        for (e, &len) in lengths.iter().enumerate() {
            for t in 0..len {
                let legal: Vec<usize> = (0..a)
                    .filter(|&k| log_probs[[t, e, k]].is_finite())
                    .collect();
                if legal.is_empty() {
                    continue;
                }
                let n = F::c(legal.len() as f64);
                let mut mean_z = F::zero();
                let mut mean_y = F::zero();
                for &k in &legal {
                    let y = targets[[t, e, k]];
                    if !y.is_finite() {
                        return Err(Error::invalid(format!(
                            "episode {e} step {t}: target of legal action {k} is not finite"
                        )));
                    }
                    mean_z += log_probs[[t, e, k]] / n;
                    mean_y += y / n;
                }
                for &k in &legal {
                    let r = log_probs[[t, e, k]] - mean_z - (targets[[t, e, k]] - mean_y);
                    total += F::c(0.5) * r * r;
                    d[[t, e, k]] = r;
                }
            }
        }
        Ok((
            total,
            HeadGrad {
                d_out: d,
                d_log_std: None,
            },
        ))
    }

    /// Eq. 8/9 of the paper: `L = sum_t A_t log pi(a_t | history_t)` for sampled actions, and its
    /// gradient. `advantages` is `(T, B)`. With all advantages 1 this is `log rho(tau)`, whose
    /// per-episode gradients are the score vectors of the Fisher matrix.
    pub fn log_prob_advantage(
        &self,
        actions: &Actions<F>,
        advantages: &Array2<F>,
        lengths: &[usize],
    ) -> Result<(F, HeadGrad<F>)> {
        let (t_max, b) = self.dims();
        check_dims2(advantages.dim(), (t_max, b), "advantages")?;
        let lp = self.log_prob(actions, lengths)?;
        let mut total = F::zero();
        for (e, &len) in lengths.iter().enumerate() {
            for t in 0..len {
                total += advantages[[t, e]] * lp[[t, e]];
            }
        }
        match (self, actions) {
            (DistBatch::Categorical { probs, .. }, Actions::Discrete(act)) => {
                let mut d = Array3::zeros(probs.raw_dim());
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        let w = advantages[[t, e]];
                        for k in 0..probs.dim().2 {
                            let p = probs[[t, e, k]];
                            if p > F::zero() {
                                d[[t, e, k]] = -w * p;
                            }
                        }
                        d[[t, e, act[[t, e]]]] += w;
                    }
                }
                Ok((
                    total,
                    HeadGrad {
                        d_out: d,
                        d_log_std: None,
                    },
                ))
            }
            (DistBatch::Gaussian { mean, log_std }, Actions::Continuous(act)) => {
                let mut dm = Array3::zeros(mean.raw_dim());
                let mut ds = Array3::zeros(mean.raw_dim());
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        let w = advantages[[t, e]];
                        for (k, ls) in log_std.iter().enumerate() {
                            let sd = ls.exp();
                            let z = (act[[t, e, k]] - mean[[t, e, k]]) / sd;
                            dm[[t, e, k]] = w * z / sd;
                            ds[[t, e, k]] = w * (z * z - F::one());
                        }
                    }
                }
                Ok((
                    total,
                    HeadGrad {
                        d_out: dm,
                        d_log_std: Some(ds),
                    },
                ))
            }
            _ => Err(Error::invalid("action kind does not match the policy head")),
        }
    }

    /// Gradient of `log rho(tau) = sum_t log pi(a_t | history_t)` (the score), and its value.
    pub fn score(&self, actions: &Actions<F>, lengths: &[usize]) -> Result<(F, HeadGrad<F>)> {
        let (t_max, b) = self.dims();
        self.log_prob_advantage(actions, &Array2::from_elem((t_max, b), F::one()), lengths)
    }
}
