//! The recurrent policy: one [`Lstm`] over the observation history, a linear head on its
//! state. Its config, [`LstmPolicyConfig`], is defined in [`super::architecture`] and
//! re-exported here.

use ndarray::{Array2, ArrayView2};
use rand::rngs::StdRng;
use rand::SeedableRng;

use super::architecture::Architecture;
pub use super::architecture::LstmPolicyConfig;
use super::common::{
    check_positive, check_step_obs, head_ops, masked_d_out, reduce, step_dist, OUT_GAIN,
};
use super::heads::{DistBatch, Head};
use super::layers::Linear;
use super::lstm::Lstm;
use super::params::Layout;
use super::policy::{
    check_backward, Cache, Channel, Context, EpisodeBatch, GradOut, Policy, StepState, Trace,
};
use super::real::Real;
use crate::{Error, Result};

impl LstmPolicyConfig {
    pub fn build(&self) -> Result<LstmPolicy> {
        check_positive(self.obs_dim, "LSTM obs_dim")?;
        check_positive(self.hidden, "LSTM hidden")?;
        self.head.validate()?;
        let mut layout = Layout::new();
        let lstm = Lstm::new(&mut layout, "lstm", self.obs_dim, self.hidden);
        let out = Linear::new(&mut layout, "out", self.hidden, self.head.out_dim());
        let head = Head::new(&mut layout, self.head.clone());
        Ok(LstmPolicy {
            config: self.clone(),
            layout,
            lstm,
            out,
            head,
        })
    }
}

/// See [`LstmPolicyConfig`].
#[derive(Debug, Clone)]
pub struct LstmPolicy {
    pub config: LstmPolicyConfig,
    layout: Layout,
    pub lstm: Lstm,
    pub out: Linear,
    head: Head,
}

impl LstmPolicy {
    /// The parameter layout (same as [`Policy::layout`], without naming the float type).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
}

impl<F: Real> Policy<F> for LstmPolicy {
    fn architecture(&self) -> Architecture {
        Architecture::Lstm(self.config.clone())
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
        self.lstm.init(&mut p, &mut rng);
        self.out.init(&mut p, OUT_GAIN, &mut rng);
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
            return Err(Error::invalid("an LSTM policy reads no context sequence"));
        }
        let h = self.config.hidden;
        Ok(StepState {
            batch,
            hc: Some((Array2::zeros((batch, h)), Array2::zeros((batch, h)))),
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
        let (h, c) = state
            .hc
            .as_mut()
            .ok_or_else(|| Error::invalid("step state has no recurrent state"))?;
        lstm_step(&self.lstm, &self.out, &self.head, params, h, c, obs, legal)
    }

    fn forward(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<Trace<F>> {
        self.layout.check(params.len(), "parameter vector")?;
        batch.check(self.config.obs_dim, None, &self.head)?;
        let cache = self
            .lstm
            .forward(params, batch.obs.view(), &batch.lengths, None);
        let out = self.out.forward3(params, cache.outputs());
        let dist = self
            .head
            .dist(params, out, batch.legal.as_ref(), &batch.lengths)?;
        Ok(Trace {
            dist,
            lengths: batch.lengths.clone(),
            cache: Cache::Lstm(cache),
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
        let Cache::Lstm(cache) = &trace.cache else {
            return Err(Error::invalid("trace is not from an LSTM policy"));
        };
        let lengths = &batch.lengths;
        for (i, ch) in channels.iter().enumerate() {
            let d_out = masked_d_out(ch.grad, lengths);
            let dh = self.out.backward_input(params, d_out.view());
            let deltas = self
                .lstm
                .backward(params, cache, lengths, Some(dh.view()), None);
            let mut ops = Vec::new();
            self.out
                .grad_ops(cache.outputs(), d_out.view(), lengths, &mut ops);
            self.lstm
                .grad_ops(batch.obs.view(), cache, &deltas, lengths, &mut ops);
            head_ops(&self.head, ch.grad, lengths, &mut ops)?;
            reduce(&self.layout, lengths.len(), ch.reduce, &ops, outs, i);
        }
        outs.truncate(channels.len());
        Ok(())
    }
}

/// One rollout step of an LSTM core followed by a linear head.
#[allow(clippy::too_many_arguments)]
pub(crate) fn lstm_step<F: Real>(
    lstm: &Lstm,
    out: &Linear,
    head: &Head,
    params: &[F],
    h: &mut Array2<F>,
    c: &mut Array2<F>,
    obs: ArrayView2<F>,
    legal: Option<ArrayView2<bool>>,
) -> Result<DistBatch<F>> {
    lstm.advance(params, h, c, obs);
    let o = out.forward(params, h.view());
    step_dist(head, params, o, legal)
}
