//! Action distributions: a categorical softmax with a legal-action mask and a diagonal
//! Gaussian with a learned state-independent log-std; their log-probabilities, entropies, KL
//! divergences, and the gradients of the AggreVaTeD objectives w.r.t. the network outputs.
//!
//! All batch arrays are time-major and padded: `(T, B, ..)` with `lengths[b]` valid steps.
//! Sums run over valid steps only; padded steps get zero gradient.

use ndarray::{Array1, Array2, Array3, ArrayView1};
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::params::{Block, Layout};
use super::real::Real;
use crate::{Error, Result};

/// Which distribution a policy emits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum HeadConfig {
    /// Softmax over `actions` discrete actions (optionally masked per step).
    Categorical { actions: usize },
    /// Diagonal Gaussian over `dim` continuous actions; the log-std is a parameter vector
    /// initialised to `init_log_std`.
    Gaussian { dim: usize, init_log_std: f64 },
}

impl HeadConfig {
    pub fn validate(&self) -> Result<()> {
        match *self {
            HeadConfig::Categorical { actions: 0 } => {
                Err(Error::invalid("categorical head needs at least one action"))
            }
            HeadConfig::Gaussian { dim: 0, .. } => Err(Error::invalid(
                "Gaussian head needs at least one action dimension",
            )),
            HeadConfig::Gaussian { init_log_std, .. } if !init_log_std.is_finite() => {
                Err(Error::invalid("Gaussian head: init_log_std must be finite"))
            }
            _ => Ok(()),
        }
    }

    /// Width of the network output feeding the head (logits or means).
    pub fn out_dim(&self) -> usize {
        match *self {
            HeadConfig::Categorical { actions } => actions,
            HeadConfig::Gaussian { dim, .. } => dim,
        }
    }
}

/// The head of a policy: its config and, for a Gaussian, the log-std block.
#[derive(Debug, Clone, PartialEq)]
pub struct Head {
    pub config: HeadConfig,
    pub log_std: Option<Block>,
}

impl Head {
    /// Adds the head's own parameters (a Gaussian's `head.log_std`) to `layout`.
    pub fn new(layout: &mut Layout, config: HeadConfig) -> Self {
        let log_std = match config {
            HeadConfig::Gaussian { dim, .. } => Some(layout.add("head.log_std", 1, dim)),
            HeadConfig::Categorical { .. } => None,
        };
        Head { config, log_std }
    }

    pub fn init<F: Real>(&self, flat: &mut [F]) {
        if let (Some(b), HeadConfig::Gaussian { init_log_std, .. }) = (&self.log_std, &self.config)
        {
            b.slice_mut(flat)
                .iter_mut()
                .for_each(|v| *v = F::c(*init_log_std));
        }
    }

    /// The distribution given the network outputs `(T, B, out_dim)`.
    pub fn dist<F: Real>(
        &self,
        flat: &[F],
        out: Array3<F>,
        legal: Option<&Array3<bool>>,
        lengths: &[usize],
    ) -> Result<DistBatch<F>> {
        match &self.config {
            HeadConfig::Categorical { .. } => categorical(out, legal, lengths),
            HeadConfig::Gaussian { .. } => {
                if legal.is_some() {
                    return Err(Error::invalid(
                        "a legal-action mask needs a categorical head",
                    ));
                }
                let ls = self
                    .log_std
                    .as_ref()
                    .expect("Gaussian head has log_std")
                    .vector(flat)
                    .to_owned();
                Ok(DistBatch::Gaussian {
                    mean: out,
                    log_std: ls,
                })
            }
        }
    }
}

/// One action: an index for a categorical head, a vector for a Gaussian.
#[derive(Debug, Clone, PartialEq)]
pub enum Action<F> {
    Discrete(usize),
    Continuous(Vec<F>),
}

/// The actions of a batch, padded time-major.
#[derive(Debug, Clone, PartialEq)]
pub enum Actions<F> {
    /// `(T, B)` action indices.
    Discrete(Array2<usize>),
    /// `(T, B, D)` action vectors.
    Continuous(Array3<F>),
}

impl<F: Real> Actions<F> {
    /// Pads per-episode action sequences (episode `b` has `lengths[b]` actions) to `t_max`.
    pub fn from_episodes(episodes: &[Vec<Action<F>>], t_max: usize) -> Result<Self> {
        let b = episodes.len();
        let first = episodes
            .iter()
            .flat_map(|e| e.first())
            .next()
            .ok_or_else(|| Error::invalid("no actions"))?;
        match first {
            Action::Discrete(_) => {
                let mut a = Array2::zeros((t_max, b));
                for (e, ep) in episodes.iter().enumerate() {
                    if ep.len() > t_max {
                        return Err(Error::invalid(format!(
                            "episode {e} has more than {t_max} actions"
                        )));
                    }
                    for (t, act) in ep.iter().enumerate() {
                        match act {
                            Action::Discrete(i) => a[[t, e]] = *i,
                            Action::Continuous(_) => {
                                return Err(Error::invalid("mixed discrete and continuous actions"))
                            }
                        }
                    }
                }
                Ok(Actions::Discrete(a))
            }
            Action::Continuous(v) => {
                let d = v.len();
                let mut a = Array3::zeros((t_max, b, d));
                for (e, ep) in episodes.iter().enumerate() {
                    if ep.len() > t_max {
                        return Err(Error::invalid(format!(
                            "episode {e} has more than {t_max} actions"
                        )));
                    }
                    for (t, act) in ep.iter().enumerate() {
                        match act {
                            Action::Continuous(v) if v.len() == d => a
                                .slice_mut(ndarray::s![t, e, ..])
                                .assign(&ArrayView1::from(&v[..])),
                            Action::Continuous(v) => {
                                return Err(Error::invalid(format!(
                                    "episode {e} step {t}: action has {} dimensions, expected {d}",
                                    v.len()
                                )))
                            }
                            Action::Discrete(_) => {
                                return Err(Error::invalid("mixed discrete and continuous actions"))
                            }
                        }
                    }
                }
                Ok(Actions::Continuous(a))
            }
        }
    }
}

/// Gradient of a scalar objective w.r.t. the head's inputs: the network outputs `(T, B, out)`
/// and, for a Gaussian, the log-std per step `(T, B, D)` (summed into the shared parameter).
#[derive(Debug, Clone)]
pub struct HeadGrad<F> {
    pub d_out: Array3<F>,
    pub d_log_std: Option<Array3<F>>,
}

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

fn check_dims2(got: (usize, usize), want: (usize, usize), what: &str) -> Result<()> {
    if got != want {
        return Err(Error::invalid(format!(
            "{what} have shape {got:?}, expected {want:?}"
        )));
    }
    Ok(())
}

fn check_dims3(got: (usize, usize, usize), want: (usize, usize, usize), what: &str) -> Result<()> {
    if got != want {
        return Err(Error::invalid(format!(
            "{what} have shape {got:?}, expected {want:?}"
        )));
    }
    Ok(())
}
