//! The paper's parsing policy (after Sutskever et al. 2014): an encoder LSTM reads the whole
//! input sequence, its final (h, c) initialises a decoder LSTM that reads one observation per
//! parser step and emits the action distribution pi(. | o_1..o_t, input).
//!
//! Beyond the paper, with `pointers > 0` (after Kiperwasser & Goldberg 2016): the first
//! `pointers` values of each observation are positions in the input sequence (-1: none), the
//! encoder is bidirectional, and the decoder reads the encoder's two states at each position in
//! place of those values. The paper's decoder sees each item alone; these states tell it what
//! surrounds the item in the whole input (the next operator, the matching bracket).
//!
//! With `attention` (after Luong et al. 2015), the decoder also attends over the encoder's
//! states at every step (the forward encoder's, or both with pointers; see
//! [`super::attention`]), and the output layer reads the decoder state and that context.
//!
//! With `embedding`, the first values of each input element are ids, looked up in learned
//! tables before the encoder(s) read the element (see [`super::embedding`]).
//!
//! The config, [`Seq2SeqConfig`], is defined in [`super::architecture`] and re-exported here;
//! the pointer encoder's caches are in `pointer.rs`, below the
//! [`Policy`] trait whose traces hold them.

use ndarray::{s, Array2, Array3, ArrayView2, ArrayView3, Axis};
use rand::rngs::StdRng;
use rand::SeedableRng;

use super::architecture::Architecture;
pub use super::architecture::Seq2SeqConfig;
use super::attention::Attention;
use super::common::{
    check_positive, check_step_obs, head_ops, masked_d_out, reduce, step_dist, OUT_GAIN,
};
use super::embedding::{Embedded, Embedding};
use super::gemm::gemm;
use super::heads::{DistBatch, Head};
use super::layers::Linear;
use super::lstm::{Lstm, LstmCache, LstmDeltas};
use super::params::Layout;
use super::pointer::{attended_memory, memory, reverse_within, Pointed, Reverse};
use super::policy::{
    check_backward, Cache, Channel, Context, EpisodeBatch, GradOut, Policy, StepState, Trace,
};
use super::real::Real;
use super::recurrent_policy::lstm_step;
use crate::{Error, Result};

impl Seq2SeqConfig {
    pub fn build(&self) -> Result<Seq2SeqPolicy> {
        check_positive(self.context_dim, "seq2seq context_dim")?;
        check_positive(self.obs_dim, "seq2seq obs_dim")?;
        check_positive(self.hidden, "seq2seq hidden")?;
        self.head.validate()?;
        if self.pointers > self.obs_dim {
            return Err(Error::invalid(format!(
                "seq2seq pointers ({}) exceed the observation width ({})",
                self.pointers, self.obs_dim
            )));
        }
        let enc_in = self.encoder_input_width()?;
        let mut layout = Layout::new();
        let encoder = Lstm::new(&mut layout, "enc", enc_in, self.hidden);
        let reverse =
            (self.pointers > 0).then(|| Lstm::new(&mut layout, "enc_rev", enc_in, self.hidden));
        let dec_in = self.obs_dim - self.pointers + self.pointers * 2 * self.hidden;
        let decoder = Lstm::new(&mut layout, "dec", dec_in, self.hidden);
        // The memory attended over: both encoders' states with pointers, else the forward's.
        let width = if self.pointers > 0 { 2 } else { 1 } * self.hidden;
        let out_in = self.hidden + if self.attention { width } else { 0 };
        let out = Linear::new(&mut layout, "out", out_in, self.head.out_dim());
        let head = Head::new(&mut layout, self.head.clone());
        let attention = self
            .attention
            .then(|| Attention::new(&mut layout, "att", self.hidden, width));
        // The tables last: a policy without them keeps the layout (and model files) of before.
        let embedding = self
            .embedding
            .as_ref()
            .map(|e| Embedding::new(&mut layout, e))
            .transpose()?;
        Ok(Seq2SeqPolicy {
            config: self.clone(),
            layout,
            encoder,
            reverse,
            decoder,
            out,
            head,
            attention,
            embedding,
        })
    }

    /// The encoders' input width: `context_dim`, or with an embedding its looked-up vectors
    /// in place of the id columns.
    fn encoder_input_width(&self) -> Result<usize> {
        let Some(e) = &self.embedding else {
            return Ok(self.context_dim);
        };
        e.validate()?;
        let k = e.tables.len();
        if k > self.context_dim {
            return Err(Error::invalid(format!(
                "seq2seq embedding has {k} tables, more than the context's {} values",
                self.context_dim
            )));
        }
        e.embedded_width()
            .checked_add(self.context_dim - k)
            .ok_or_else(|| Error::invalid("seq2seq embedding is too wide"))
    }
}

/// See [`Seq2SeqConfig`].
#[derive(Debug, Clone)]
pub struct Seq2SeqPolicy {
    pub config: Seq2SeqConfig,
    layout: Layout,
    pub encoder: Lstm,
    /// The backward-direction encoder, with pointers.
    pub reverse: Option<Lstm>,
    pub decoder: Lstm,
    pub out: Linear,
    head: Head,
    pub attention: Option<Attention>,
    /// The id tables in front of the encoder(s), when the config has them.
    pub embedding: Option<Embedding>,
}

impl Seq2SeqPolicy {
    /// The parameter layout (same as [`Policy::layout`], without naming the float type).
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Runs the encoder(s) over the input sequences (looked up first, with an embedding).
    fn encode<F: Real>(&self, params: &[F], ctx: &Context<F>) -> Result<Encoding<F>> {
        let embedded = match &self.embedding {
            Some(e) => Some(e.embed(params, ctx.seq.view(), &ctx.lengths)?),
            None => None,
        };
        let x = embedded.as_ref().map_or(ctx.seq.view(), |e| e.input.view());
        let forward = self.encoder.forward(params, x, &ctx.lengths, None);
        let reverse = self.reverse.as_ref().map(|r| {
            let seq = reverse_within(x, &ctx.lengths);
            let cache = r.forward(params, seq.view(), &ctx.lengths, None);
            let memory = memory(forward.outputs(), cache.outputs(), &ctx.lengths);
            Reverse { seq, cache, memory }
        });
        Ok(Encoding {
            forward,
            reverse,
            embedded,
        })
    }

    /// The decoder's input: the memory at each pointed position, then the observation's other
    /// values; and the positions (-1: none). Steps past an episode's end point nowhere.
    fn decoder_input<F: Real>(
        &self,
        obs: ArrayView3<F>,
        lengths: &[usize],
        memory: ArrayView3<F>,
        mem_lengths: &[usize],
    ) -> Result<(Array3<F>, Array3<isize>)> {
        let p = self.config.pointers;
        let w = 2 * self.config.hidden;
        let (t_max, b, d) = obs.dim();
        let mut x = Array3::zeros((t_max, b, p * w + d - p));
        let mut at = Array3::from_elem((t_max, b, p), -1isize);
        for t in 0..t_max {
            for r in 0..b {
                let o = obs.slice(s![t, r, ..]);
                x.slice_mut(s![t, r, p * w..]).assign(&o.slice(s![p..]));
                if t >= lengths[r] {
                    continue;
                }
                for j in 0..p {
                    let v = o[j].f64();
                    if v < 0.0 {
                        continue;
                    }
                    if v.fract() != 0.0 || v >= mem_lengths[r] as f64 {
                        return Err(Error::invalid(format!(
                            "observation value {j} of episode {r} at step {t} is {v}: not a \
                             position in its input sequence of length {}",
                            mem_lengths[r]
                        )));
                    }
                    let pos = v as usize;
                    at[[t, r, j]] = pos as isize;
                    x.slice_mut(s![t, r, j * w..(j + 1) * w])
                        .assign(&memory.slice(s![pos, r, ..]));
                }
            }
        }
        Ok((x, at))
    }
}

/// What the encoders computed for a batch.
struct Encoding<F> {
    forward: LstmCache<F>,
    reverse: Option<Reverse<F>>,
    embedded: Option<Embedded<F>>,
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
        if let Some(r) = &self.reverse {
            r.init(&mut p, &mut rng);
        }
        // Last, so that a policy without tables draws the parameters of before.
        if let Some(e) = &self.embedding {
            e.init(&mut p, &mut rng);
        }
        // The attention query starts at zero: uniform weights, the memory's mean as context.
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
        let enc = self.encode(params, ctx)?;
        let (h, c) = enc.forward.final_state();
        let memory = match enc.reverse {
            Some(r) => Some(r.memory),
            None if self.attention.is_some() => Some(enc.forward.outputs().to_owned()),
            None => None,
        };
        Ok(StepState {
            batch,
            hc: Some((h.to_owned(), c.to_owned())),
            memory: memory.map(|m| (m, ctx.lengths.clone())),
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
        let input;
        let obs = match (&state.memory, self.config.pointers) {
            (_, 0) => obs,
            (Some((memory, mem_lengths)), _) => {
                let steps = vec![1; state.batch];
                let o3 = obs.insert_axis(Axis(0));
                input = self
                    .decoder_input(o3, &steps, memory.view(), mem_lengths)?
                    .0;
                input.index_axis(Axis(0), 0)
            }
            (None, _) => return Err(Error::invalid("step state has no encoder memory")),
        };
        let Some(att) = &self.attention else {
            return lstm_step(
                &self.decoder,
                &self.out,
                &self.head,
                params,
                h,
                c,
                obs,
                legal,
            );
        };
        let Some((memory, mem_lengths)) = &state.memory else {
            return Err(Error::invalid("step state has no encoder memory"));
        };
        self.decoder.advance(params, h, c, obs);
        let attended = att.forward(
            params,
            h.view().insert_axis(Axis(0)),
            memory.view(),
            mem_lengths,
        );
        let o = self
            .out
            .forward(params, attended.joined.index_axis(Axis(0), 0));
        step_dist(&self.head, params, o, legal)
    }

    fn forward(&self, params: &[F], batch: &EpisodeBatch<F>) -> Result<Trace<F>> {
        self.layout.check(params.len(), "parameter vector")?;
        batch.check(
            self.config.obs_dim,
            Some(self.config.context_dim),
            &self.head,
        )?;
        let ctx = batch.context.as_ref().expect("checked");
        let Encoding {
            forward: enc,
            reverse,
            embedded,
        } = self.encode(params, ctx)?;
        let pointed = match reverse {
            None => None,
            Some(reverse) => {
                let (input, at) = self.decoder_input(
                    batch.obs.view(),
                    &batch.lengths,
                    reverse.memory.view(),
                    &ctx.lengths,
                )?;
                Some(Box::new(Pointed { reverse, input, at }))
            }
        };
        let dec = {
            let (h, c) = enc.final_state();
            let x = pointed
                .as_ref()
                .map_or(batch.obs.view(), |p| p.input.view());
            self.decoder
                .forward(params, x, &batch.lengths, Some((h, c)))
        };
        let attended = self.attention.as_ref().map(|a| {
            let memory = attended_memory(&enc, pointed.as_deref());
            Box::new(a.forward(params, dec.outputs(), memory, &ctx.lengths))
        });
        let out_in = attended.as_ref().map_or(dec.outputs(), |a| a.joined.view());
        let out = self.out.forward3(params, out_in);
        let dist = self
            .head
            .dist(params, out, batch.legal.as_ref(), &batch.lengths)?;
        Ok(Trace {
            dist,
            lengths: batch.lengths.clone(),
            cache: Cache::Seq2Seq {
                enc,
                dec,
                pointed,
                attended,
                embedded: embedded.map(Box::new),
            },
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
        let Cache::Seq2Seq {
            enc,
            dec,
            pointed,
            attended,
            embedded,
        } = &trace.cache
        else {
            return Err(Error::invalid("trace is not from a seq2seq policy"));
        };
        if embedded.is_some() != self.embedding.is_some() {
            return Err(Error::invalid(
                "trace is from a seq2seq policy with other embedding tables",
            ));
        }
        let ctx = batch
            .context
            .as_ref()
            .ok_or_else(|| Error::invalid("a seq2seq backward pass needs the batch's context"))?;
        let lengths = &batch.lengths;
        // A pointer trace and the backward encoder come together (see `build`).
        let pointer = pointed.as_deref().zip(self.reverse.as_ref());
        let h = self.config.hidden;
        let attention = self.attention.as_ref().zip(attended.as_deref());
        for (i, ch) in channels.iter().enumerate() {
            let d_out = masked_d_out(ch.grad, lengths);
            let d_in = self.out.backward_input(params, d_out.view());
            // With attention, the output layer's input is [state | context]: the context's
            // gradient goes to the queries (and so the states) and to the memory.
            let (dh, dq, att_dmem) = match attention {
                None => (d_in, None, None),
                Some((a, at)) => {
                    let memory = attended_memory(enc, pointed.as_deref());
                    let mut dmem = Array3::zeros(memory.raw_dim());
                    let dctx = d_in.slice(s![.., .., h..]);
                    let dq = a.backward(at, dctx, memory, &ctx.lengths, &mut dmem);
                    let mut dh = d_in.slice(s![.., .., ..h]).to_owned();
                    dh += &a.query.backward_input(params, dq.view());
                    (dh, Some(dq), Some(dmem))
                }
            };
            let ddec = self
                .decoder
                .backward(params, dec, lengths, Some(dh.view()), None);
            // With pointers, the memory's gradient: the decoder input's, scattered back.
            let dmem = pointer.map(|(p, _)| self.memory_grad(params, &ddec.dz, p));
            let dmem = match (dmem, att_dmem) {
                (Some(mut d), Some(a)) => {
                    d += &a;
                    Some(d)
                }
                (d, a) => d.or(a),
            };
            let denc = self.encoder.backward(
                params,
                enc,
                &ctx.lengths,
                dmem.as_ref().map(|d| d.slice(s![.., .., ..h])),
                Some((ddec.dh0.view(), ddec.dc0.view())),
            );
            let drev = pointer.zip(dmem.as_ref()).map(|((p, r), d)| {
                let dout = reverse_within(d.slice(s![.., .., h..]), &ctx.lengths);
                r.backward(
                    params,
                    &p.reverse.cache,
                    &ctx.lengths,
                    Some(dout.view()),
                    None,
                )
            });
            // With an embedding, the gradient of the encoder input's looked-up columns.
            let demb = self
                .embedding
                .as_ref()
                .map(|e| self.embedded_grad(params, e, &denc, drev.as_ref(), &ctx.lengths));
            let mut ops = Vec::new();
            let out_in = attended.as_ref().map_or(dec.outputs(), |a| a.joined.view());
            self.out.grad_ops(out_in, d_out.view(), lengths, &mut ops);
            if let (Some((a, _)), Some(dq)) = (attention, &dq) {
                a.query
                    .grad_ops(dec.outputs(), dq.view(), lengths, &mut ops);
            }
            let dec_x = pointed
                .as_ref()
                .map_or(batch.obs.view(), |p| p.input.view());
            self.decoder.grad_ops(dec_x, dec, &ddec, lengths, &mut ops);
            let enc_x = embedded.as_ref().map_or(ctx.seq.view(), |e| e.input.view());
            self.encoder
                .grad_ops(enc_x, enc, &denc, &ctx.lengths, &mut ops);
            if let (Some((p, r)), Some(d)) = (pointer, &drev) {
                r.grad_ops(
                    p.reverse.seq.view(),
                    &p.reverse.cache,
                    d,
                    &ctx.lengths,
                    &mut ops,
                );
            }
            if let (Some(e), Some(emb), Some(d)) = (&self.embedding, embedded, &demb) {
                e.grad_ops(emb, d.view(), &ctx.lengths, &mut ops);
            }
            head_ops(&self.head, ch.grad, lengths, &mut ops)?;
            reduce(&self.layout, lengths.len(), ch.reduce, &ops, outs, i);
        }
        outs.truncate(channels.len());
        Ok(())
    }
}

impl Seq2SeqPolicy {
    /// d loss / d (the looked-up columns of the encoder input) `(Te, B, E)`: `dz Wx[..E]^T`
    /// of the forward encoder, plus the backward encoder's, un-reversed within the lengths.
    fn embedded_grad<F: Real>(
        &self,
        params: &[F],
        emb: &Embedding,
        denc: &LstmDeltas<F>,
        drev: Option<&LstmDeltas<F>>,
        lengths: &[usize],
    ) -> Array3<F> {
        let e = emb.embedded_width();
        let input_grad = |lstm: &Lstm, dz: &Array3<F>| {
            let (t_max, b, g) = dz.dim();
            let dz2 = dz
                .view()
                .into_shape_with_order((t_max * b, g))
                .expect("contiguous");
            let wx = lstm.wx.view(params);
            let mut dx = Array2::zeros((t_max * b, e));
            gemm(
                F::one(),
                &dz2,
                &wx.slice(s![..e, ..]).t(),
                F::zero(),
                &mut dx,
            );
            dx.into_shape_with_order((t_max, b, e)).expect("contiguous")
        };
        let mut dx = input_grad(&self.encoder, &denc.dz);
        if let (Some(r), Some(d)) = (&self.reverse, drev) {
            dx += &reverse_within(input_grad(r, &d.dz).view(), lengths);
        }
        dx
    }

    /// d loss / d memory `(Te, B, 2H)` from the decoder's gate gradients `dz` `(T, B, 4H)`:
    /// only the pointed columns of the decoder input, `dz Wx[..P*2H]^T`, scattered to their
    /// positions.
    fn memory_grad<F: Real>(&self, params: &[F], dz: &Array3<F>, p: &Pointed<F>) -> Array3<F> {
        let w = 2 * self.config.hidden;
        let np = self.config.pointers;
        let (t_max, b, g) = dz.dim();
        let dz2 = dz
            .view()
            .into_shape_with_order((t_max * b, g))
            .expect("contiguous");
        let wx = self.decoder.wx.view(params);
        let wp = wx.slice(s![..np * w, ..]);
        let mut dx = Array2::zeros((t_max * b, np * w));
        gemm(F::one(), &dz2, &wp.t(), F::zero(), &mut dx);
        let mut dm = Array3::zeros(p.reverse.memory.raw_dim());
        for t in 0..t_max {
            for r in 0..b {
                for j in 0..np {
                    let pos = p.at[[t, r, j]];
                    if pos < 0 {
                        continue;
                    }
                    let src = dx.slice(s![t * b + r, j * w..(j + 1) * w]);
                    let mut dst = dm.slice_mut(s![pos as usize, r, ..]);
                    dst += &src;
                }
            }
        }
        dm
    }
}
