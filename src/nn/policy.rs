//! The one policy trait that parsing and control learners use, and the batch types it reads.
//!
//! The trait sits above the building blocks (its [`Trace`] keeps their caches: MLP, LSTM,
//! attention, the pointer encoder) and above [`super::architecture`] (what
//! [`Policy::architecture`] returns); the policies implementing it are above it, in
//! [`super::mlp_policy`], [`super::recurrent_policy`] and [`super::seq2seq`].
//!
//! A learner records K episodes, pads them into an [`EpisodeBatch`] (time-major, per-episode
//! lengths), runs [`Policy::forward`] once, turns its objective into a [`HeadGrad`] per
//! gradient it wants, and calls [`Policy::backward`] once with one [`Channel`] per gradient:
//! e.g. the summed gradient of Eq. 7 and the K score vectors `grad log rho(tau_i)` as rows of
//! S. [`Policy::gradients`] does exactly that in one call:
//!
//! ```
//! use aggrevated::nn::*;
//! use ndarray::{Array2, Array3};
//!
//! // The paper's parsing policy, tiny: 2 episodes with 3- and 2-symbol inputs.
//! let pol = Seq2SeqConfig { context_dim: 4, obs_dim: 3, hidden: 8,
//!     head: HeadConfig::Categorical { actions: 4 }, pointers: 0, attention: false,
//!     embedding: None }.build()?;
//! let params: Vec<f32> = pol.init_params(42);
//! let episodes: Vec<Episode<f32>> = [3usize, 2].iter().map(|&n| Episode {
//!     context: Some(Array2::from_elem((n, 4), 0.5)),      // one vector per input symbol
//!     obs: Array2::from_elem((2 * n, 3), 0.1),            // one observation per parser step
//!     legal: Some(Array2::from_elem((2 * n, 4), true)),   // legal-action mask per step
//! }).collect();
//! let batch = EpisodeBatch::new(&episodes)?;
//!
//! // Rollouts step all episodes synchronously and sample with an explicit seed.
//! let mut rng = <rand::rngs::StdRng as rand::SeedableRng>::seed_from_u64(7);
//! let mut state = pol.start(&params, 2, batch.context.as_ref())?;
//! let mut taken = vec![Vec::new(), Vec::new()];
//! for t in 0..batch.steps() {
//!     let obs = batch.obs.index_axis(ndarray::Axis(0), t);
//!     let d = pol.step(&params, &mut state, obs, None)?;
//!     for e in 0..2 {
//!         if t < batch.lengths[e] { taken[e].push(d.sample(0, e, &mut rng)); }
//!     }
//! }
//! let actions = Actions::from_episodes(&taken, batch.steps())?;
//!
//! // Expert advantages A(s, a) for every action (Eq. 7); one forward, one backward pass.
//! let adv = Array3::<f32>::from_elem((batch.steps(), 2, 4), 1.0);
//! let g = pol.gradients(&params, &batch, &Objective::ExpectedAdvantage(&adv), Some(&actions))?;
//! let scores = g.scores.unwrap();                   // K x d, one contiguous row per episode
//! assert_eq!(scores.dim(), (2, pol.layout().len()));
//!
//! // Natural-gradient step with the paper's Fisher scaling and a KL bound.
//! let fisher = Fisher::new(scores.view(), Fisher::<f32>::paper_scale(batch.steps(), 2))?;
//! let ng = NaturalConfig {
//!     lambda: 1e-3,
//!     max_kl: 0.01,
//!     solver: Solver::Woodbury,
//!     line_search: 0,
//!     expand: false,
//!     damping: Damping::Identity,
//! }
//! .build()?;
//! let step = ng.step(&fisher, &g.grad)?;
//! let mut new_params = params.clone();
//! step.apply(&mut new_params);
//! let kl = pol.kl(&params, &new_params, &batch)?;  // the KL actually taken
//! assert!(kl >= 0.0);
//! # Ok::<(), aggrevated::Error>(())
//! ```

use ndarray::{s, Array2, Array3, ArrayView2};

use super::architecture::Architecture;
use super::attention::Attended;
use super::embedding::Embedded;
use super::gru::GruCache;
use super::heads::{Actions, DistBatch, Head, HeadGrad};
use super::lstm::LstmCache;
use super::mlp::MlpCache;
use super::params::{Layout, Reduce};
use super::pointer::Pointed;
use super::real::Real;
use crate::{Error, Result};

/// One recorded episode before padding.
#[derive(Debug, Clone)]
pub struct Episode<F> {
    /// The whole input sequence read by a seq2seq encoder (`len x context_dim`), if any.
    pub context: Option<Array2<F>>,
    /// One observation per step (`steps x obs_dim`).
    pub obs: Array2<F>,
    /// Legal actions per step (`steps x actions`), for categorical heads; `None`: all legal.
    pub legal: Option<Array2<bool>>,
}

/// Encoder input sequences of a batch, padded time-major `(Te, B, context_dim)`.
#[derive(Debug, Clone)]
pub struct Context<F> {
    pub seq: Array3<F>,
    pub lengths: Vec<usize>,
}

impl<F: Real> Context<F> {
    /// Pads `seqs` (each `len x dim`, `len >= 1`).
    pub fn new(seqs: &[ArrayView2<F>]) -> Result<Self> {
        let (seq, lengths) = pad(seqs, "context")?;
        Ok(Context { seq, lengths })
    }
}

fn pad<F: Real>(seqs: &[ArrayView2<F>], what: &str) -> Result<(Array3<F>, Vec<usize>)> {
    if seqs.is_empty() {
        return Err(Error::invalid(format!("empty batch of {what} sequences")));
    }
    let dim = seqs[0].ncols();
    let t_max = seqs.iter().map(|s| s.nrows()).max().unwrap_or(0);
    let mut out = Array3::zeros((t_max, seqs.len(), dim));
    let mut lengths = Vec::with_capacity(seqs.len());
    for (b, sq) in seqs.iter().enumerate() {
        if sq.ncols() != dim {
            return Err(Error::invalid(format!(
                "{what} of episode {b} has width {}, episode 0 has {dim}",
                sq.ncols()
            )));
        }
        if sq.nrows() == 0 {
            return Err(Error::invalid(format!("{what} of episode {b} is empty")));
        }
        if sq.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "{what} of episode {b} has a non-finite value"
            )));
        }
        out.slice_mut(s![..sq.nrows(), b, ..]).assign(sq);
        lengths.push(sq.nrows());
    }
    Ok((out, lengths))
}

/// K episodes padded time-major; what [`Policy::forward`] reads.
#[derive(Debug, Clone)]
pub struct EpisodeBatch<F> {
    /// `(T, B, obs_dim)`, zero past each episode's end.
    pub obs: Array3<F>,
    /// Valid steps per episode, each in `1..=T`.
    pub lengths: Vec<usize>,
    /// `(T, B, actions)`; `false` past each episode's end.
    pub legal: Option<Array3<bool>>,
    pub context: Option<Context<F>>,
}

impl<F: Real> EpisodeBatch<F> {
    /// Pads and validates `episodes` (all with or all without context and mask).
    pub fn new(episodes: &[Episode<F>]) -> Result<Self> {
        let obs: Vec<_> = episodes.iter().map(|e| e.obs.view()).collect();
        let (obs, lengths) = pad(&obs, "observation")?;
        let t_max = obs.dim().0;
        let legal = match episodes[0].legal.as_ref() {
            None => {
                if episodes.iter().any(|e| e.legal.is_some()) {
                    return Err(Error::invalid(
                        "some episodes have a legal-action mask, episode 0 has none",
                    ));
                }
                None
            }
            Some(m0) => {
                let na = m0.ncols();
                let mut m = Array3::from_elem((t_max, episodes.len(), na), false);
                for (b, e) in episodes.iter().enumerate() {
                    let l = e.legal.as_ref().ok_or_else(|| {
                        Error::invalid(format!("episode {b} has no legal-action mask"))
                    })?;
                    if l.dim() != (lengths[b], na) {
                        return Err(Error::invalid(format!(
                            "episode {b}: mask has shape {:?}, expected {:?}",
                            l.dim(),
                            (lengths[b], na)
                        )));
                    }
                    m.slice_mut(s![..lengths[b], b, ..]).assign(l);
                }
                Some(m)
            }
        };
        let context = if episodes.iter().all(|e| e.context.is_none()) {
            None
        } else {
            let mut c = Vec::with_capacity(episodes.len());
            for (b, e) in episodes.iter().enumerate() {
                c.push(
                    e.context
                        .as_ref()
                        .ok_or_else(|| {
                            Error::invalid(format!("episode {b} has no context sequence"))
                        })?
                        .view(),
                );
            }
            Some(Context::new(&c)?)
        };
        Ok(EpisodeBatch {
            obs,
            lengths,
            legal,
            context,
        })
    }

    pub fn episodes(&self) -> usize {
        self.lengths.len()
    }

    pub fn steps(&self) -> usize {
        self.obs.dim().0
    }

    /// Checks this batch against a policy's dimensions.
    pub fn check(&self, obs_dim: usize, context_dim: Option<usize>, head: &Head) -> Result<()> {
        let (t, b, d) = self.obs.dim();
        if d != obs_dim {
            return Err(Error::invalid(format!(
                "observations have width {d}, the policy reads {obs_dim}"
            )));
        }
        if self.lengths.len() != b || self.lengths.iter().any(|&l| l == 0 || l > t) {
            return Err(Error::invalid(format!(
                "episode lengths must be in 1..={t}, one per episode"
            )));
        }
        if let Some(m) = &self.legal {
            let na = head.config.out_dim();
            if m.dim() != (t, b, na) {
                return Err(Error::invalid(format!(
                    "mask has shape {:?}, expected {:?}",
                    m.dim(),
                    (t, b, na)
                )));
            }
        }
        match (context_dim, &self.context) {
            (None, None) => Ok(()),
            (Some(cd), Some(c)) => {
                let (te, cb, w) = c.seq.dim();
                if c.lengths.iter().any(|&l| l == 0 || l > te) {
                    return Err(Error::invalid(format!(
                        "context lengths must be in 1..={te}"
                    )));
                }
                if cb != b || w != cd || c.lengths.len() != b {
                    return Err(Error::invalid(format!(
                        "context has {cb} sequences of width {w}, expected {b} of width {cd}"
                    )));
                }
                Ok(())
            }
            (Some(_), None) => Err(Error::invalid(
                "this policy needs an input (context) sequence per episode",
            )),
            (None, Some(_)) => Err(Error::invalid("this policy reads no context sequence")),
        }
    }
}

/// The forward pass of a batch: its distributions and what backward needs.
#[derive(Debug, Clone)]
pub struct Trace<F> {
    pub dist: DistBatch<F>,
    pub lengths: Vec<usize>,
    pub(crate) cache: Cache<F>,
}

// Boxing would add an indirection per trace for no gain: traces are few and short-lived.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub(crate) enum Cache<F> {
    Mlp(MlpCache<F>),
    Lstm(LstmCache<F>),
    Gru(GruCache<F>),
    Seq2Seq {
        enc: LstmCache<F>,
        dec: LstmCache<F>,
        pointed: Option<Box<Pointed<F>>>,
        attended: Option<Box<Attended<F>>>,
        /// The looked-up encoder input and its ids, with an embedding.
        embedded: Option<Box<Embedded<F>>>,
    },
    /// A mixture's: it has no backward pass, so nothing is kept.
    Mixture,
}

/// One gradient to compute in a backward pass: the objective's gradient w.r.t. the head, and
/// how to reduce it over episodes.
#[derive(Debug, Clone, Copy)]
pub struct Channel<'a, F> {
    pub grad: &'a HeadGrad<F>,
    pub reduce: Reduce,
}

/// The result of one channel.
#[derive(Debug, Clone)]
pub enum GradOut<F> {
    /// Summed over episodes, length d.
    Sum(Vec<F>),
    /// One contiguous row per episode, `K x d`.
    PerEpisode(Array2<F>),
}

impl<F> GradOut<F> {
    pub fn into_sum(self) -> Option<Vec<F>> {
        match self {
            GradOut::Sum(v) => Some(v),
            GradOut::PerEpisode(_) => None,
        }
    }

    pub fn into_rows(self) -> Option<Array2<F>> {
        match self {
            GradOut::PerEpisode(a) => Some(a),
            GradOut::Sum(_) => None,
        }
    }
}

/// Recurrent state while rolling out B episodes step-synchronously.
#[derive(Debug, Clone)]
pub struct StepState<F> {
    pub batch: usize,
    /// `(h, c)` of the recurrent core, `(B, H)` each (`c` is `(B, 0)` for a GRU, which has
    /// no cell state); `None` for reactive policies.
    pub hc: Option<(Array2<F>, Array2<F>)>,
    /// A pointer seq2seq's encoder memory `(Te, B, 2H)` and the input lengths.
    pub memory: Option<(Array3<F>, Vec<usize>)>,
}

/// What a learner minimises, summed over valid steps and episodes.
#[derive(Debug, Clone, Copy)]
pub enum Objective<'a, F> {
    /// Eq. 7: `sum_t sum_a pi(a|s_t) A(s_t, a)`, advantages `(T, B, A)`.
    ExpectedAdvantage(&'a Array3<F>),
    /// Eq. 8/9: `sum_t A_t log pi(a_t|s_t)`, advantages `(T, B)`.
    LogProbAdvantage {
        actions: &'a Actions<F>,
        advantages: &'a Array2<F>,
    },
    /// Least squares of the logits on targets `(T, B, A)`, both centred per state (a
    /// regressor up to a constant per state; policy boosting's fit).
    CenteredRegression(&'a Array3<F>),
}

impl<F: Real> Objective<'_, F> {
    /// The objective's value and gradient w.r.t. the head.
    pub fn eval(&self, dist: &DistBatch<F>, lengths: &[usize]) -> Result<(F, HeadGrad<F>)> {
        match self {
            Objective::ExpectedAdvantage(a) => dist.expected_advantage(a, lengths),
            Objective::LogProbAdvantage {
                actions,
                advantages,
            } => dist.log_prob_advantage(actions, advantages, lengths),
            Objective::CenteredRegression(y) => dist.centered_squared_error(y, lengths),
        }
    }
}

/// Everything one training iteration needs from one forward and one backward pass.
#[derive(Debug, Clone)]
pub struct Gradients<F> {
    pub loss: F,
    /// d loss / d params, summed over the batch.
    pub grad: Vec<F>,
    /// `K x d` score vectors `grad log rho(tau_i)`, when actions were given.
    pub scores: Option<Array2<F>>,
    pub trace: Trace<F>,
}

/// A stochastic policy over a flat parameter vector.
pub trait Policy<F: Real>: Send + Sync {
    /// The architecture (for model files and rebuilding).
    fn architecture(&self) -> Architecture;
    /// The parameter layout; every parameter, gradient and score vector has its length.
    fn layout(&self) -> &Layout;
    fn head(&self) -> &Head;
    fn obs_dim(&self) -> usize;
    /// Width of the encoder input sequence; `None` for policies without one.
    fn context_dim(&self) -> Option<usize> {
        None
    }
    /// Fresh parameters from `seed`.
    fn init_params(&self, seed: u64) -> Vec<F>;

    /// Starts `batch` step-synchronous rollouts (runs the encoder on `context`).
    fn start(
        &self,
        params: &[F],
        batch: usize,
        context: Option<&Context<F>>,
    ) -> Result<StepState<F>>;
    /// One step for all rollouts: `obs` is `(B, obs_dim)`, `legal` `(B, actions)`. Returns the
    /// distributions with `T = 1`. Rollouts that ended may be fed anything; ignore their output.
    fn step(
        &self,
        params: &[F],
        state: &mut StepState<F>,
        obs: ArrayView2<F>,
        legal: Option<ArrayView2<bool>>,
    ) -> Result<DistBatch<F>>;

    /// Batched forward over recorded episodes, keeping what backward needs.
    fn forward(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<Trace<F>>;
    /// One backward pass computing every channel's parameter gradient into `outs[i]`,
    /// reusing the buffers already there when their kind and shape fit (a `K x d` score matrix
    /// is large: reusing it saves the page faults of a fresh allocation every iteration).
    fn backward_into(
        &self,
        params: &[F],
        batch: &EpisodeBatch<F>,
        trace: &Trace<F>,
        channels: &[Channel<F>],
        outs: &mut Vec<GradOut<F>>,
    ) -> Result<()>;

    /// [`Policy::backward_into`] with fresh buffers.
    fn backward(
        &self,
        params: &[F],
        batch: &EpisodeBatch<F>,
        trace: &Trace<F>,
        channels: &[Channel<F>],
    ) -> Result<Vec<GradOut<F>>> {
        let mut outs = Vec::with_capacity(channels.len());
        self.backward_into(params, batch, trace, channels, &mut outs)?;
        Ok(outs)
    }

    fn num_params(&self) -> usize {
        self.layout().len()
    }

    /// Loss, its summed gradient and (if `score_actions` is given) the K score vectors, from
    /// one forward and one backward pass.
    fn gradients(
        &self,
        params: &[F],
        batch: &EpisodeBatch<F>,
        objective: &Objective<F>,
        score_actions: Option<&Actions<F>>,
    ) -> Result<Gradients<F>> {
        self.gradients_reusing(params, batch, objective, score_actions, None)
    }

    /// [`Policy::gradients`], writing the score vectors into `scores_buffer` (e.g. the
    /// previous iteration's `scores`) when its shape fits.
    fn gradients_reusing(
        &self,
        params: &[F],
        batch: &EpisodeBatch<F>,
        objective: &Objective<F>,
        score_actions: Option<&Actions<F>>,
        scores_buffer: Option<Array2<F>>,
    ) -> Result<Gradients<F>> {
        let trace = self.forward(params, batch)?;
        let (loss, g) = objective.eval(&trace.dist, &trace.lengths)?;
        let sg = match score_actions {
            Some(a) => Some(trace.dist.score(a, &trace.lengths)?.1),
            None => None,
        };
        let mut channels = vec![Channel {
            grad: &g,
            reduce: Reduce::Sum,
        }];
        if let Some(sg) = &sg {
            channels.push(Channel {
                grad: sg,
                reduce: Reduce::PerEpisode,
            });
        }
        let mut outs = vec![GradOut::Sum(Vec::new())];
        if let Some(buf) = scores_buffer {
            outs.push(GradOut::PerEpisode(buf));
        }
        self.backward_into(params, batch, &trace, &channels, &mut outs)?;
        let mut out = outs.into_iter();
        let grad = out.next().and_then(GradOut::into_sum).expect("sum channel");
        let scores = out.next().and_then(GradOut::into_rows);
        Ok(Gradients {
            loss,
            grad,
            scores,
            trace,
        })
    }

    /// Sum over the batch's valid steps of the policy's entropy.
    fn entropy(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<F> {
        let t = self.forward(params, batch)?;
        Ok(t.dist.entropy(&t.lengths))
    }

    /// Mean over the batch's valid steps of KL(pi_p || pi_q).
    fn kl(&self, p: &[F], q: &[F], batch: &EpisodeBatch<F>) -> Result<F> {
        let tp = self.forward(p, batch)?;
        let tq = self.forward(q, batch)?;
        let n: usize = tp.lengths.iter().sum();
        Ok(tp.dist.kl(&tq.dist, &tp.lengths)? / F::c(n as f64))
    }
}

/// Checks a parameter vector and a channel list against a trace; shared by the policies.
pub(crate) fn check_backward<F: Real>(
    layout: &Layout,
    head: &Head,
    params: &[F],
    batch: &EpisodeBatch<F>,
    trace: &Trace<F>,
    channels: &[Channel<F>],
) -> Result<()> {
    layout.check(params.len(), "parameter vector")?;
    if batch.lengths != trace.lengths {
        return Err(Error::invalid("the trace was computed on another batch"));
    }
    let (t, b) = trace.dist.dims();
    let out = head.config.out_dim();
    for (i, c) in channels.iter().enumerate() {
        if c.grad.d_out.dim() != (t, b, out) {
            return Err(Error::invalid(format!(
                "channel {i}: head gradient has shape {:?}, expected {:?}",
                c.grad.d_out.dim(),
                (t, b, out)
            )));
        }
    }
    Ok(())
}
