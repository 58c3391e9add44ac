//! The reactive policy: observation -> [`Mlp`] -> action distribution. Its config,
//! [`MlpPolicyConfig`], is defined in [`super::architecture`] and re-exported here.

use ndarray::ArrayView2;
use rand::rngs::StdRng;
use rand::SeedableRng;

use super::architecture::Architecture;
pub use super::architecture::MlpPolicyConfig;
use super::common::{
    check_positive, check_step_obs, head_ops, masked_d_out, reduce, step_dist, OUT_GAIN,
};
use super::heads::{DistBatch, Head};
use super::mlp::Mlp;
use super::params::Layout;
use super::policy::{
    check_backward, Cache, Channel, Context, EpisodeBatch, GradOut, Policy, StepState, Trace,
};
use super::real::Real;
use crate::{Error, Result};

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
        let (out, cache) = self
            .mlp
            .forward_valid(params, batch.obs.view(), &batch.lengths);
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
