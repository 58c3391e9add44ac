//! A policy that is a weighted mixture of copies of one base policy, combined one of two ways
//! ([`Combine`]):
//! - probabilities, pi(a|s) = sum_i w_i pi_i(a|s): conservative policy iteration's policies
//!   (Kakade & Langford 2002), where each iteration moves the mixture toward a new classifier,
//!   pi <- (1 - eta) pi + eta pi';
//! - logits, pi(a|s) ∝ exp(sum_i w_i log pi_i(a|s)), the softmax of the weighted sum of the
//!   slots' logits (log-probabilities differ from logits by a constant per state, which the
//!   softmax ignores): policy boosting's pi ∝ exp(-sum_i eta A_i), each slot a regressor.
//!
//! The flat parameter vector is the `slots` weights (block `mixture.weights`), then each slot's
//! copy of the base policy's parameters (blocks `slot{i}.{name}`). The weights are parameters in
//! the file, but not trained by gradient: a learner writes them ([`MixtureConfig::weights_mut`])
//! and trains one slot at a time through the base policy ([`MixtureConfig::slot_mut`]). So
//! there is no backward pass here: a mixture has no logits for a head gradient to be taken
//! against. Slots of weight 0 are never evaluated, so an unfilled slot costs no time.
//!
//! Recurrent bases work: each evaluated slot keeps its own recurrent state, laid side by side
//! along the last axis of [`StepState`]'s arrays.

use ndarray::{concatenate, Array2, Array3, ArrayView2, Axis};

use super::architecture::{Architecture, Combine, MixtureConfig};
use super::heads::{categorical, DistBatch, Head, HeadConfig};
use super::params::Layout;
use super::policy::{Cache, Channel, Context, EpisodeBatch, GradOut, Policy, StepState, Trace};
use super::real::Real;
use crate::{Error, Result};

/// The most slots a mixture may have (one per training iteration, plus the initial policy).
pub const MAX_SLOTS: usize = 100_000;

impl MixtureConfig {
    /// Validates and builds the mixture.
    pub fn build<F: Real>(&self) -> Result<MixturePolicy<F>> {
        if self.slots == 0 || self.slots > MAX_SLOTS {
            return Err(Error::invalid(format!(
                "a mixture needs 1 to {MAX_SLOTS} slots, got {}",
                self.slots
            )));
        }
        if matches!(*self.base, Architecture::Mixture(_)) {
            return Err(Error::invalid(
                "a mixture's base cannot itself be a mixture",
            ));
        }
        let base = self.base.build::<F>()?;
        if !matches!(base.head().config, HeadConfig::Categorical { .. }) {
            return Err(Error::invalid(
                "a mixture of Gaussian policies is not a Gaussian: a mixture needs a \
                 categorical (discrete-action) base policy",
            ));
        }
        let d = base.num_params();
        let mut layout = Layout::new();
        layout.add("mixture.weights", 1, self.slots);
        for i in 0..self.slots {
            for b in base.layout().blocks() {
                layout.add(format!("slot{i}.{}", b.name), b.rows, b.cols);
            }
        }
        let head = Head {
            config: base.head().config.clone(),
            log_std: None,
        };
        Ok(MixturePolicy {
            config: self.clone(),
            base,
            layout,
            head,
            d,
        })
    }

    /// Where slot `i` lies in the flat vector, for a base policy of `d` parameters.
    fn range(&self, d: usize, i: usize) -> std::ops::Range<usize> {
        let start = self.slots + i * d;
        start..start + d
    }

    /// The weights of a mixture's flat parameter vector.
    pub fn weights<'a, F>(&self, params: &'a [F]) -> &'a [F] {
        &params[..self.slots]
    }

    pub fn weights_mut<'a, F>(&self, params: &'a mut [F]) -> &'a mut [F] {
        &mut params[..self.slots]
    }

    /// Slot `i`'s parameters, for a base policy of `d` parameters.
    pub fn slot<'a, F>(&self, params: &'a [F], d: usize, i: usize) -> &'a [F] {
        &params[self.range(d, i)]
    }

    pub fn slot_mut<'a, F>(&self, params: &'a mut [F], d: usize, i: usize) -> &'a mut [F] {
        &mut params[self.range(d, i)]
    }
}

/// See [`MixtureConfig`] and the module notes.
pub struct MixturePolicy<F> {
    config: MixtureConfig,
    base: Box<dyn Policy<F>>,
    layout: Layout,
    head: Head,
    /// Parameters of one slot.
    d: usize,
}

impl<F: Real> MixturePolicy<F> {
    /// The policy every slot is a copy of.
    pub fn base(&self) -> &dyn Policy<F> {
        self.base.as_ref()
    }

    /// The slots of positive weight and their weights; an error for a negative or non-finite
    /// weight, or for probability weights that do not sum to 1.
    fn active(&self, params: &[F]) -> Result<Vec<(usize, F)>> {
        self.layout.check(params.len(), "parameter vector")?;
        let w = self.config.weights(params);
        if let Some(i) = w.iter().position(|v| !v.is_finite() || *v < F::zero()) {
            return Err(Error::invalid(format!(
                "mixture weight {i} is {}, not a probability",
                w[i].f64()
            )));
        }
        let total: f64 = w.iter().map(|v| v.f64()).sum();
        if self.config.combine == Combine::Probabilities && (total - 1.0).abs() > 1e-3 {
            return Err(Error::invalid(format!(
                "the mixture's weights sum to {total}, not 1"
            )));
        }
        Ok(w.iter()
            .enumerate()
            .filter(|(_, v)| **v > F::zero())
            .map(|(i, v)| (i, *v))
            .collect())
    }

    fn slot<'a>(&self, params: &'a [F], i: usize) -> &'a [F] {
        self.config.slot(params, self.d, i)
    }
}

/// The slots' distributions combined by `combine` (see [`Combine`]) over episodes of
/// `lengths` steps; illegal actions and padded steps keep probability 0 and log-probability
/// `-inf`.
fn mix<F: Real>(
    combine: Combine,
    parts: &[(F, DistBatch<F>)],
    lengths: &[usize],
) -> Result<DistBatch<F>> {
    let mut total: Option<Array3<F>> = None;
    for (w, d) in parts {
        let DistBatch::Categorical { probs, log_probs } = d else {
            return Err(Error::invalid("a mixture's slots must be categorical"));
        };
        // Log-probabilities are -inf where illegal: those entries stay -inf in the sum.
        let x = match combine {
            Combine::Probabilities => probs,
            Combine::Logits => log_probs,
        };
        match total.as_mut() {
            None => total = Some(x.mapv(|v| if v.is_finite() { v * *w } else { v })),
            Some(t) => t.zip_mut_with(x, |t, &v| if v.is_finite() { *t += v * *w } else { *t = v }),
        }
    }
    let total = total.ok_or_else(|| Error::invalid("a mixture with no slot of positive weight"))?;
    match combine {
        Combine::Probabilities => {
            let log_probs = total.mapv(|p| {
                if p > F::zero() {
                    p.ln()
                } else {
                    F::neg_infinity()
                }
            });
            Ok(DistBatch::Categorical {
                probs: total,
                log_probs,
            })
        }
        Combine::Logits => {
            // The weighted sum of log-probabilities is a logit per legal action (each differs
            // from the slot's logits by a constant per state): the masked softmax of it.
            let legal = total.mapv(|v| v.is_finite());
            let logits = total.mapv(|v| if v.is_finite() { v } else { F::zero() });
            categorical(logits, Some(&legal), lengths)
        }
    }
}

/// Splits `a` into `n` equal blocks along `axis`.
fn chunks<F: Clone, D: ndarray::RemoveAxis>(
    a: &ndarray::Array<F, D>,
    axis: usize,
    n: usize,
) -> Vec<ndarray::Array<F, D>> {
    let w = a.len_of(Axis(axis)) / n;
    (0..n)
        .map(|i| {
            a.slice_axis(Axis(axis), (i * w..(i + 1) * w).into())
                .to_owned()
        })
        .collect()
}

fn join2<F: Clone>(parts: &[Array2<F>]) -> Array2<F> {
    let views: Vec<_> = parts.iter().map(|p| p.view()).collect();
    concatenate(Axis(1), &views).expect("equal rows")
}

/// The slots' step states side by side along their last axis.
fn join<F: Real>(states: Vec<StepState<F>>) -> StepState<F> {
    let batch = states[0].batch;
    let hc = states[0].hc.is_some().then(|| {
        let h: Vec<_> = states
            .iter()
            .map(|s| s.hc.as_ref().unwrap().0.clone())
            .collect();
        let c: Vec<_> = states
            .iter()
            .map(|s| s.hc.as_ref().unwrap().1.clone())
            .collect();
        (join2(&h), join2(&c))
    });
    let memory = states[0].memory.as_ref().map(|(_, lengths)| {
        let m: Vec<_> = states
            .iter()
            .map(|s| s.memory.as_ref().unwrap().0.view())
            .collect();
        (
            concatenate(Axis(2), &m).expect("equal memory shapes"),
            lengths.clone(),
        )
    });
    StepState { batch, hc, memory }
}

/// The inverse of [`join`] for `n` slots.
fn split<F: Real>(state: &StepState<F>, n: usize) -> Vec<StepState<F>> {
    let hs = state
        .hc
        .as_ref()
        .map(|(h, c)| (chunks(h, 1, n), chunks(c, 1, n)));
    let ms = state
        .memory
        .as_ref()
        .map(|(m, l)| (chunks(m, 2, n), l.clone()));
    (0..n)
        .map(|i| StepState {
            batch: state.batch,
            hc: hs.as_ref().map(|(h, c)| (h[i].clone(), c[i].clone())),
            memory: ms.as_ref().map(|(m, l)| (m[i].clone(), l.clone())),
        })
        .collect()
}

impl<F: Real> Policy<F> for MixturePolicy<F> {
    fn architecture(&self) -> Architecture {
        Architecture::Mixture(self.config.clone())
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn head(&self) -> &Head {
        &self.head
    }
    fn obs_dim(&self) -> usize {
        self.base.obs_dim()
    }
    fn context_dim(&self) -> Option<usize> {
        self.base.context_dim()
    }

    /// All the weight on slot 0, which holds the base policy's fresh parameters; the other
    /// slots are zeros until a learner fills them.
    fn init_params(&self, seed: u64) -> Vec<F> {
        let mut p = vec![F::zero(); self.layout.len()];
        p[0] = F::one();
        self.config
            .slot_mut(&mut p, self.d, 0)
            .copy_from_slice(&self.base.init_params(seed));
        p
    }

    fn start(
        &self,
        params: &[F],
        batch: usize,
        context: Option<&Context<F>>,
    ) -> Result<StepState<F>> {
        let states = self
            .active(params)?
            .iter()
            .map(|&(i, _)| self.base.start(self.slot(params, i), batch, context))
            .collect::<Result<Vec<_>>>()?;
        Ok(join(states))
    }

    fn step(
        &self,
        params: &[F],
        state: &mut StepState<F>,
        obs: ArrayView2<F>,
        legal: Option<ArrayView2<bool>>,
    ) -> Result<DistBatch<F>> {
        let active = self.active(params)?;
        let mut states = split(state, active.len());
        let mut parts = Vec::with_capacity(active.len());
        for (&(i, w), st) in active.iter().zip(states.iter_mut()) {
            parts.push((w, self.base.step(self.slot(params, i), st, obs, legal)?));
        }
        *state = join(states);
        mix(self.config.combine, &parts, &vec![1; state.batch])
    }

    fn forward(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<Trace<F>> {
        let mut parts = Vec::new();
        for (i, w) in self.active(params)? {
            parts.push((w, self.base.forward(self.slot(params, i), batch)?.dist));
        }
        Ok(Trace {
            dist: mix(self.config.combine, &parts, &batch.lengths)?,
            lengths: batch.lengths.clone(),
            cache: Cache::Mixture,
        })
    }

    fn backward_into(
        &self,
        _params: &[F],
        _batch: &EpisodeBatch<F>,
        _trace: &Trace<F>,
        _channels: &[Channel<F>],
        _outs: &mut Vec<GradOut<F>>,
    ) -> Result<()> {
        Err(Error::invalid(
            "a mixture policy is trained one slot at a time through its base policy (cpi, \
             boosting), not by a gradient of the mixture",
        ))
    }
}
