//! Multi-layer perceptron: hidden layers with one activation, then a linear output layer.

use ndarray::{Array3, ArrayView3};
use rand::rngs::StdRng;

use super::layers::{Activation, Linear};
use super::params::{GradOp, Layout};
use super::real::Real;

/// `in -> hidden[0] -> ... -> out`, activation after every hidden layer, none after the last.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub layers: Vec<Linear>,
    pub activation: Activation,
}

/// Post-activation outputs of the hidden layers, `(T, B, hidden[l])` each.
#[derive(Debug, Clone)]
pub struct MlpCache<F> {
    pub hidden: Vec<Array3<F>>,
}

impl Mlp {
    /// Adds blocks `{name}.{l}.w/b` to `layout`.
    pub fn new(
        layout: &mut Layout,
        name: &str,
        inputs: usize,
        hidden: &[usize],
        outputs: usize,
        activation: Activation,
    ) -> Self {
        let mut dims = vec![inputs];
        dims.extend_from_slice(hidden);
        dims.push(outputs);
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(l, w)| Linear::new(layout, &format!("{name}.{l}"), w[0], w[1]))
            .collect();
        Mlp { layers, activation }
    }

    /// He-style gain for ReLU hidden layers, Glorot for tanh; `out_gain` for the output layer.
    pub fn init<F: Real>(&self, flat: &mut [F], out_gain: f64, rng: &mut StdRng) {
        let hidden_gain = match self.activation {
            Activation::Relu => 2f64.sqrt(),
            Activation::Tanh => 1.0,
        };
        let n = self.layers.len();
        for (l, layer) in self.layers.iter().enumerate() {
            layer.init(flat, if l + 1 == n { out_gain } else { hidden_gain }, rng);
        }
    }

    /// Forward over `(T, B, in)`; returns the output and the cache for backward.
    pub fn forward<F: Real>(&self, flat: &[F], x: ArrayView3<F>) -> (Array3<F>, MlpCache<F>) {
        let mut hidden = Vec::with_capacity(self.layers.len().saturating_sub(1));
        let mut cur: Option<Array3<F>> = None;
        for (l, layer) in self.layers.iter().enumerate() {
            let input = cur.as_ref().map(|a| a.view()).unwrap_or(x.view());
            let mut y = layer.forward3(flat, input);
            if l + 1 < self.layers.len() {
                self.activation
                    .forward(y.as_slice_mut().expect("contiguous"));
                if let Some(prev) = cur.take() {
                    hidden.push(prev);
                }
                cur = Some(y);
            } else {
                if let Some(prev) = cur.take() {
                    hidden.push(prev);
                }
                return (y, MlpCache { hidden });
            }
        }
        unreachable!("an MLP has at least one layer")
    }

    /// Pre-activation gradients of every layer, first to last, for output gradient `dout`.
    pub fn backward_deltas<F: Real>(
        &self,
        flat: &[F],
        cache: &MlpCache<F>,
        dout: Array3<F>,
    ) -> Vec<Array3<F>> {
        let n = self.layers.len();
        let mut deltas = vec![dout];
        for l in (1..n).rev() {
            let mut dx = self.layers[l].backward_input(flat, deltas.last().expect("one").view());
            self.activation.backward(
                cache.hidden[l - 1].as_slice().expect("contiguous"),
                dx.as_slice_mut().expect("contiguous"),
            );
            deltas.push(dx);
        }
        deltas.reverse();
        deltas
    }

    /// Parameter-gradient ops from the deltas of [`Mlp::backward_deltas`].
    pub(crate) fn grad_ops<'a, F: Real>(
        &'a self,
        x: ArrayView3<'a, F>,
        cache: &'a MlpCache<F>,
        deltas: &'a [Array3<F>],
        lengths: &'a [usize],
        ops: &mut Vec<GradOp<'a, F>>,
    ) {
        for (l, layer) in self.layers.iter().enumerate() {
            let input = if l == 0 {
                x
            } else {
                cache.hidden[l - 1].view()
            };
            layer.grad_ops(input, deltas[l].view(), lengths, ops);
        }
    }
}

use ndarray::ArrayView2;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::common::{check_positive, check_step_obs, head_ops, masked_d_out, reduce, step_dist};
use super::heads::{DistBatch, Head, HeadConfig};
use super::model::Architecture;
use super::policy::{
    check_backward, Cache, Channel, Context, EpisodeBatch, GradOut, Policy, StepState, Trace,
};
use crate::{Error, Result};

/// Reactive policy: observation -> MLP -> action distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpPolicyConfig {
    pub obs_dim: usize,
    /// Hidden layer widths (the paper: `[1000]` for parsing, `[16]` CartPole/Acrobot, `[64]` Hopper/Walker).
    pub hidden: Vec<usize>,
    pub activation: Activation,
    pub head: HeadConfig,
}

impl MlpPolicyConfig {
    /// Validates and builds the policy.
    pub fn build(&self) -> Result<MlpPolicy> {
        check_positive(self.obs_dim, "MLP obs_dim")?;
        for (i, h) in self.hidden.iter().enumerate() {
            check_positive(*h, &format!("MLP hidden layer {i} width"))?;
        }
        self.head.validate()?;
        let mut layout = Layout::new();
        let mlp = Mlp::new(
            &mut layout,
            "mlp",
            self.obs_dim,
            &self.hidden,
            self.head.out_dim(),
            self.activation,
        );
        let head = Head::new(&mut layout, self.head.clone());
        Ok(MlpPolicy {
            config: self.clone(),
            layout,
            mlp,
            head,
        })
    }
}

/// See [`MlpPolicyConfig`].
#[derive(Debug, Clone)]
pub struct MlpPolicy {
    pub config: MlpPolicyConfig,
    layout: Layout,
    pub mlp: Mlp,
    head: Head,
}

/// Gain of the output layer: small, so that a fresh policy is close to uniform / zero-mean.
pub(crate) const OUT_GAIN: f64 = 0.1;

impl MlpPolicy {
    /// The parameter layout (same as [`Policy::layout`], without naming the float type).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
}

impl<F: Real> Policy<F> for MlpPolicy {
    fn architecture(&self) -> Architecture {
        Architecture::Mlp(self.config.clone())
    }
    fn layout(&self) -> &Layout {
        &self.layout
    }
    fn head(&self) -> &Head {
        &self.head
    }
    fn obs_dim(&self) -> usize {
        self.config.obs_dim
    }
    fn init_params(&self, seed: u64) -> Vec<F> {
        let mut p = vec![F::zero(); self.layout.len()];
        let mut rng = StdRng::seed_from_u64(seed);
        self.mlp.init(&mut p, OUT_GAIN, &mut rng);
        self.head.init(&mut p);
        p
    }

    fn start(
        &self,
        params: &[F],
        batch: usize,
        context: Option<&Context<F>>,
    ) -> Result<StepState<F>> {
        self.layout.check(params.len(), "parameter vector")?;
        if context.is_some() {
            return Err(Error::invalid("an MLP policy reads no context sequence"));
        }
        Ok(StepState {
            batch,
            hc: None,
            memory: None,
        })
    }

    fn step(
        &self,
        params: &[F],
        state: &mut StepState<F>,
        obs: ArrayView2<F>,
        legal: Option<ArrayView2<bool>>,
    ) -> Result<DistBatch<F>> {
        self.layout.check(params.len(), "parameter vector")?;
        check_step_obs(&obs, state.batch, self.config.obs_dim)?;
        let x = obs.to_owned().insert_axis(ndarray::Axis(0));
        let (out, _) = self.mlp.forward(params, x.view());
        step_dist(
            &self.head,
            params,
            out.index_axis_move(ndarray::Axis(0), 0),
            legal,
        )
    }

    fn forward(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<Trace<F>> {
        self.layout.check(params.len(), "parameter vector")?;
        batch.check(self.config.obs_dim, None, &self.head)?;
        let (out, cache) = self.mlp.forward(params, batch.obs.view());
        let dist = self
            .head
            .dist(params, out, batch.legal.as_ref(), &batch.lengths)?;
        Ok(Trace {
            dist,
            lengths: batch.lengths.clone(),
            cache: Cache::Mlp(cache),
        })
    }

    fn backward_into(
        &self,
        params: &[F],
        batch: &EpisodeBatch<F>,
        trace: &Trace<F>,
        channels: &[Channel<F>],
        outs: &mut Vec<GradOut<F>>,
    ) -> Result<()> {
        check_backward(&self.layout, &self.head, params, batch, trace, channels)?;
        let Cache::Mlp(cache) = &trace.cache else {
            return Err(Error::invalid("trace is not from an MLP policy"));
        };
        let lengths = &batch.lengths;
        for (i, ch) in channels.iter().enumerate() {
            let deltas = self
                .mlp
                .backward_deltas(params, cache, masked_d_out(ch.grad, lengths));
            let mut ops = Vec::new();
            self.mlp
                .grad_ops(batch.obs.view(), cache, &deltas, lengths, &mut ops);
            head_ops(&self.head, ch.grad, lengths, &mut ops)?;
            reduce(&self.layout, lengths.len(), ch.reduce, &ops, outs, i);
        }
        outs.truncate(channels.len());
        Ok(())
    }
}
