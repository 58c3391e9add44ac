//! The paper's parsing policy (after Sutskever et al. 2014): an encoder LSTM reads the whole
//! input sequence, its final (h, c) initialises a decoder LSTM that reads one observation per
//! parser step and emits the action distribution pi(. | o_1..o_t, input).

use ndarray::{Array2, ArrayView2};
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::common::{check_positive, check_step_obs, head_ops, masked_d_out, reduce};
use super::heads::{DistBatch, Head, HeadConfig};
use super::layers::Linear;
use super::lstm::{lstm_step, Lstm};
use super::mlp::OUT_GAIN;
use super::model::Architecture;
use super::params::Layout;
use super::policy::{
    check_backward, Cache, Channel, Context, EpisodeBatch, GradOut, Policy, StepState, Trace,
};
use super::real::Real;
use crate::{Error, Result};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Seq2SeqConfig {
    /// Width of one input-sequence element (e.g. one HoG vector per symbol).
    pub context_dim: usize,
    /// Width of the per-step observation.
    pub obs_dim: usize,
    /// Hidden units of both LSTMs.
    pub hidden: usize,
    pub head: HeadConfig,
}

impl Seq2SeqConfig {
    pub fn build(&self) -> Result<Seq2SeqPolicy> {
        check_positive(self.context_dim, "seq2seq context_dim")?;
        check_positive(self.obs_dim, "seq2seq obs_dim")?;
        check_positive(self.hidden, "seq2seq hidden")?;
        self.head.validate()?;
        let mut layout = Layout::new();
        let encoder = Lstm::new(&mut layout, "enc", self.context_dim, self.hidden);
        let decoder = Lstm::new(&mut layout, "dec", self.obs_dim, self.hidden);
        let out = Linear::new(&mut layout, "out", self.hidden, self.head.out_dim());
        let head = Head::new(&mut layout, self.head.clone());
        Ok(Seq2SeqPolicy {
            config: self.clone(),
            layout,
            encoder,
            decoder,
            out,
            head,
        })
    }
}

/// See [`Seq2SeqConfig`].
#[derive(Debug, Clone)]
pub struct Seq2SeqPolicy {
    pub config: Seq2SeqConfig,
    layout: Layout,
    pub encoder: Lstm,
    pub decoder: Lstm,
    pub out: Linear,
    head: Head,
}

impl Seq2SeqPolicy {
    /// The parameter layout (same as [`Policy::layout`], without naming the float type).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }
}

impl<F: Real> Policy<F> for Seq2SeqPolicy {
    fn architecture(&self) -> Architecture {
        Architecture::Seq2Seq(self.config.clone())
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
    fn context_dim(&self) -> Option<usize> {
        Some(self.config.context_dim)
    }
    fn init_params(&self, seed: u64) -> Vec<F> {
        let mut p = vec![F::zero(); self.layout.len()];
        let mut rng = StdRng::seed_from_u64(seed);
        self.encoder.init(&mut p, &mut rng);
        self.decoder.init(&mut p, &mut rng);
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
        let ctx = context
            .ok_or_else(|| Error::invalid("a seq2seq policy needs the input sequences to start"))?;
        let (te, b, w) = ctx.seq.dim();
        if b != batch || w != self.config.context_dim || ctx.lengths.len() != b {
            return Err(Error::invalid(format!(
                "context has {b} sequences of width {w}, expected {batch} of width {}",
                self.config.context_dim
            )));
        }
        if ctx.lengths.iter().any(|&l| l == 0 || l > te) {
            return Err(Error::invalid(format!(
                "context lengths must be in 1..={te}"
            )));
        }
        let enc = self
            .encoder
            .forward(params, ctx.seq.view(), &ctx.lengths, None);
        let (h, c) = enc.final_state();
        Ok(StepState {
            batch,
            hc: Some((h.to_owned(), c.to_owned())),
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
        let (h, c): (&mut Array2<F>, &mut Array2<F>) = match state.hc.as_mut() {
            Some((h, c)) => (h, c),
            None => return Err(Error::invalid("step state has no recurrent state")),
        };
        lstm_step(
            &self.decoder,
            &self.out,
            &self.head,
            params,
            h,
            c,
            obs,
            legal,
        )
    }

    fn forward(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<Trace<F>> {
        self.layout.check(params.len(), "parameter vector")?;
        batch.check(
            self.config.obs_dim,
            Some(self.config.context_dim),
            &self.head,
        )?;
        let ctx = batch.context.as_ref().expect("checked");
        let enc = self
            .encoder
            .forward(params, ctx.seq.view(), &ctx.lengths, None);
        let dec = {
            let (h, c) = enc.final_state();
            self.decoder
                .forward(params, batch.obs.view(), &batch.lengths, Some((h, c)))
        };
        let out = self.out.forward3(params, dec.outputs());
        let dist = self
            .head
            .dist(params, out, batch.legal.as_ref(), &batch.lengths)?;
        Ok(Trace {
            dist,
            lengths: batch.lengths.clone(),
            cache: Cache::Seq2Seq { enc, dec },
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
        let Cache::Seq2Seq { enc, dec } = &trace.cache else {
            return Err(Error::invalid("trace is not from a seq2seq policy"));
        };
        let ctx = batch
            .context
            .as_ref()
            .ok_or_else(|| Error::invalid("a seq2seq backward pass needs the batch's context"))?;
        let lengths = &batch.lengths;
        for (i, ch) in channels.iter().enumerate() {
            let d_out = masked_d_out(ch.grad, lengths);
            let dh = self.out.backward_input(params, d_out.view());
            let ddec = self
                .decoder
                .backward(params, dec, lengths, Some(dh.view()), None);
            let denc = self.encoder.backward(
                params,
                enc,
                &ctx.lengths,
                None,
                Some((ddec.dh0.view(), ddec.dc0.view())),
            );
            let mut ops = Vec::new();
            self.out
                .grad_ops(dec.outputs(), d_out.view(), lengths, &mut ops);
            self.decoder
                .grad_ops(batch.obs.view(), dec, &ddec, lengths, &mut ops);
            self.encoder
                .grad_ops(ctx.seq.view(), enc, &denc, &ctx.lengths, &mut ops);
            head_ops(&self.head, ch.grad, lengths, &mut ops)?;
            reduce(&self.layout, lengths.len(), ch.reduce, &ops, outs, i);
        }
        outs.truncate(channels.len());
        Ok(())
    }
}
