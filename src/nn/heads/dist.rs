//! The action distributions of a batch ([`DistBatch`]): the masked categorical softmax and
//! the diagonal Gaussian; sampling, modes, log-probabilities, entropies and KL divergences.

use ndarray::{Array1, Array2, Array3};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

use super::actions::{Action, Actions};
use crate::nn::real::Real;
use crate::{Error, Result};

/// A batch of action distributions, one per (step, episode).
#[derive(Debug, Clone)]
pub enum DistBatch<F> {
    /// Illegal actions have probability exactly 0 and log-probability `-inf`.
    Categorical {
        probs: Array3<F>,
        log_probs: Array3<F>,
    },
    Gaussian {
        mean: Array3<F>,
        log_std: Array1<F>,
    },
}

/// Masked softmax over the last axis; padded steps get all-zero probabilities.
pub fn categorical<F: Real>(
    logits: Array3<F>,
    legal: Option<&Array3<bool>>,
    lengths: &[usize],
) -> Result<DistBatch<F>> {
    let (t_max, b, a) = logits.dim();
    if let Some(m) = legal {
        if m.dim() != logits.dim() {
            return Err(Error::invalid(format!(
                "legal-action mask has shape {:?}, expected {:?}",
                m.dim(),
                logits.dim()
            )));
        }
    }
    let mut probs = Array3::zeros((t_max, b, a));
    let mut logp = Array3::from_elem((t_max, b, a), F::neg_infinity());
    for e in 0..b {
        for t in 0..lengths[e] {
            let ok = |k: usize| legal.is_none_or(|m| m[[t, e, k]]);
            let mut mx = F::neg_infinity();
            for k in 0..a {
                if ok(k) {
                    mx = mx.max(logits[[t, e, k]]);
                }
            }
            if mx == F::neg_infinity() {
                return Err(Error::invalid(format!(
                    "episode {e} step {t}: no legal action"
                )));
            }
            if !mx.is_finite() {
                return Err(Error::invalid(format!(
                    "episode {e} step {t}: non-finite logits"
                )));
            }
            let mut z = F::zero();
            for k in 0..a {
                if ok(k) {
                    z += (logits[[t, e, k]] - mx).exp();
                }
            }
            let lz = z.ln() + mx;
            for k in 0..a {
                if ok(k) {
                    let lp = logits[[t, e, k]] - lz;
                    logp[[t, e, k]] = lp;
                    probs[[t, e, k]] = lp.exp();
                }
            }
        }
    }
    Ok(DistBatch::Categorical {
        probs,
        log_probs: logp,
    })
}

const LN_2PI: f64 = 1.837_877_066_409_345_5;

impl<F: Real> DistBatch<F> {
    /// `(T, B)`: number of steps and episodes.
    pub fn dims(&self) -> (usize, usize) {
        match self {
            DistBatch::Categorical { probs, .. } => (probs.dim().0, probs.dim().1),
            DistBatch::Gaussian { mean, .. } => (mean.dim().0, mean.dim().1),
        }
    }

    /// Samples the action of episode `b` at step `t`.
    pub fn sample<R: rand::Rng + ?Sized>(&self, t: usize, b: usize, rng: &mut R) -> Action<F> {
        match self {
            DistBatch::Categorical { probs, .. } => {
                let u: f64 = rng.random();
                let mut acc = 0.0;
                let row = probs.slice(ndarray::s![t, b, ..]);
                let mut last = 0;
                for (k, p) in row.iter().enumerate() {
                    if *p > F::zero() {
                        acc += p.f64();
                        last = k;
                        if u < acc {
                            return Action::Discrete(k);
                        }
                    }
                }
                Action::Discrete(last) // rounding left u above the total
            }
            DistBatch::Gaussian { mean, log_std } => Action::Continuous(
                (0..log_std.len())
                    .map(|d| {
                        let n: f64 = StandardNormal.sample(rng);
                        mean[[t, b, d]] + log_std[d].exp() * F::c(n)
                    })
                    .collect(),
            ),
        }
    }

    /// The most likely action of episode `b` at step `t` (lowest index on ties).
    pub fn mode(&self, t: usize, b: usize) -> Action<F> {
        match self {
            DistBatch::Categorical { probs, .. } => {
                let row = probs.slice(ndarray::s![t, b, ..]);
                let mut best = 0;
                for (k, p) in row.iter().enumerate() {
                    if *p > row[best] {
                        best = k;
                    }
                }
                Action::Discrete(best)
            }
            DistBatch::Gaussian { mean, .. } => {
                Action::Continuous(mean.slice(ndarray::s![t, b, ..]).to_vec())
            }
        }
    }

    /// `log pi(a_t | history)` for every valid step, `(T, B)` with 0 at padded steps.
    pub fn log_prob(&self, actions: &Actions<F>, lengths: &[usize]) -> Result<Array2<F>> {
        let (t_max, b) = self.dims();
        let mut out = Array2::zeros((t_max, b));
        match (self, actions) {
            (DistBatch::Categorical { log_probs, .. }, Actions::Discrete(a)) => {
                check_dims2(a.dim(), (t_max, b), "actions")?;
                let na = log_probs.dim().2;
                for e in 0..b {
                    for t in 0..lengths[e] {
                        let k = a[[t, e]];
                        if k >= na || log_probs[[t, e, k]] == F::neg_infinity() {
                            return Err(Error::invalid(format!(
                                "episode {e} step {t}: action {k} is not legal"
                            )));
                        }
                        out[[t, e]] = log_probs[[t, e, k]];
                    }
                }
            }
            (DistBatch::Gaussian { mean, log_std }, Actions::Continuous(a)) => {
                check_dims3(a.dim(), mean.dim(), "actions")?;
                for e in 0..b {
                    for t in 0..lengths[e] {
                        let mut s = F::zero();
                        for (d, ls) in log_std.iter().enumerate() {
                            let z = (a[[t, e, d]] - mean[[t, e, d]]) / ls.exp();
                            s += F::c(-0.5) * z * z - *ls - F::c(0.5 * LN_2PI);
                        }
                        out[[t, e]] = s;
                    }
                }
            }
            _ => return Err(Error::invalid("action kind does not match the policy head")),
        }
        Ok(out)
    }

    /// Sum over valid steps of the entropy.
    pub fn entropy(&self, lengths: &[usize]) -> F {
        let mut s = F::zero();
        match self {
            DistBatch::Categorical { probs, log_probs } => {
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        for k in 0..probs.dim().2 {
                            let p = probs[[t, e, k]];
                            if p > F::zero() {
                                s -= p * log_probs[[t, e, k]];
                            }
                        }
                    }
                }
            }
            DistBatch::Gaussian { log_std, .. } => {
                let per = log_std.sum() + F::c(0.5 * (1.0 + LN_2PI) * log_std.len() as f64);
                let n: usize = lengths.iter().sum();
                s = per * F::c(n as f64);
            }
        }
        s
    }

    /// Sum over valid steps of KL(self || other); both must come from the same batch.
    pub fn kl(&self, other: &DistBatch<F>, lengths: &[usize]) -> Result<F> {
        let mut s = F::zero();
        match (self, other) {
            (
                DistBatch::Categorical { probs, log_probs },
                DistBatch::Categorical { log_probs: lq, .. },
            ) => {
                check_dims3(lq.dim(), probs.dim(), "other distribution")?;
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        for k in 0..probs.dim().2 {
                            let p = probs[[t, e, k]];
                            if p > F::zero() {
                                s += p * (log_probs[[t, e, k]] - lq[[t, e, k]]);
                            }
                        }
                    }
                }
            }
            (
                DistBatch::Gaussian {
                    mean: mp,
                    log_std: sp,
                },
                DistBatch::Gaussian {
                    mean: mq,
                    log_std: sq,
                },
            ) => {
                check_dims3(mq.dim(), mp.dim(), "other distribution")?;
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        for d in 0..sp.len() {
                            let vq = (sq[d] * F::c(2.0)).exp();
                            let dm = mp[[t, e, d]] - mq[[t, e, d]];
                            s += sq[d] - sp[d]
                                + ((sp[d] * F::c(2.0)).exp() + dm * dm) / (F::c(2.0) * vq)
                                - F::c(0.5);
                        }
                    }
                }
            }
            _ => return Err(Error::invalid("KL between different distribution kinds")),
        }
        Ok(s)
    }
}

pub(super) fn check_dims2(got: (usize, usize), want: (usize, usize), what: &str) -> Result<()> {
    if got != want {
        return Err(Error::invalid(format!(
            "{what} have shape {got:?}, expected {want:?}"
        )));
    }
    Ok(())
}

pub(super) fn check_dims3(
    got: (usize, usize, usize),
    want: (usize, usize, usize),
    what: &str,
) -> Result<()> {
    if got != want {
        return Err(Error::invalid(format!(
            "{what} have shape {got:?}, expected {want:?}"
        )));
    }
    Ok(())
}
