//! Our side of the side-by-side benchmark against a PyTorch implementation of the same networks
//! (`aggrevated bench reference`, driven by `scripts/bench_reference.sh`).
//!
//! One fixed batch at the paper's parsing sizes (K episodes of about `symbols` symbols, the
//! seq2seq policy and MLP[1000]) is written to a directory with what our code computes on it
//! (`fixture.rs`): the Eq. 7 loss and gradient, the K per-episode score vectors (as their Gram
//! matrix, `S g` and two whole rows, since all K rows are hundreds of MB), and the natural
//! direction. The reference reads the same parameters and inputs, must reproduce those numbers,
//! and then times the same iterations (`scripts/reference/torch_reference.py`).
//!
//! The iterations timed (`ours.rs`), each on the fixed batch from the same parameters:
//! - *regular*: the roll-out (encoder, then `2n` decoder steps of all K rows, sampling), one
//!   forward and backward for the gradient, an SGD step;
//! - *natural*: the same roll-out, one forward and backward giving the gradient and the K score
//!   vectors, the Woodbury solve, the KL-bounded step.

mod fixture;
mod ours;

use std::path::Path;

use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::Serialize;

use crate::nn::{Activation, HeadConfig, MlpPolicyConfig, Seq2SeqConfig};
use crate::{Error, Result};

pub use ours::IterationTimes;

/// Sizes, repetitions and the solve's settings, shared with the reference through the fixture.
#[derive(Debug, Clone, Serialize)]
pub struct ReferenceConfig {
    /// Seq2seq encoder input and decoder observation width (3 x 324 HoG values).
    pub input_dim: usize,
    pub hidden: usize,
    pub actions: usize,
    pub mlp_hidden: usize,
    /// K: episodes per iteration.
    pub k: usize,
    /// Input lengths are drawn from `symbols - 2 ..= symbols + 2`; decoders run twice as long.
    pub symbols: usize,
    /// Natural gradient: damping, KL bound (the Fisher's scale is the paper's).
    pub lambda: f64,
    pub max_kl: f64,
    /// Regular gradient: the SGD step's learning rate.
    pub lr: f64,
    pub repeats: usize,
    pub seed: u64,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        ReferenceConfig {
            input_dim: 3 * 324,
            hidden: 128,
            actions: 4,
            mlp_hidden: 1000,
            k: 50,
            symbols: 10,
            lambda: 1e-3,
            max_kl: 0.01,
            lr: 1e-3,
            repeats: 5,
            seed: 11,
        }
    }
}

impl ReferenceConfig {
    /// Tiny sizes, for tests of the benchmark and of the reference's agreement.
    pub fn smoke() -> Self {
        ReferenceConfig {
            input_dim: 12,
            hidden: 6,
            actions: 4,
            mlp_hidden: 10,
            k: 5,
            symbols: 4,
            repeats: 1,
            ..Self::default()
        }
    }

    fn validate(&self) -> Result<()> {
        let sizes = [
            self.input_dim,
            self.hidden,
            self.actions,
            self.mlp_hidden,
            self.k,
            self.symbols,
            self.repeats,
        ];
        if sizes.contains(&0) {
            return Err(Error::invalid("bench reference sizes must all be positive"));
        }
        if !(self.lambda > 0.0 && self.max_kl > 0.0 && self.lr > 0.0) {
            return Err(Error::invalid(
                "bench reference: lambda, max_kl and lr must be positive",
            ));
        }
        Ok(())
    }

    pub fn seq2seq(&self) -> Seq2SeqConfig {
        Seq2SeqConfig {
            context_dim: self.input_dim,
            obs_dim: self.input_dim,
            hidden: self.hidden,
            head: HeadConfig::Categorical {
                actions: self.actions,
            },
            pointers: 0,
            attention: false,
            embedding: None,
        }
    }

    pub fn mlp(&self) -> MlpPolicyConfig {
        MlpPolicyConfig {
            obs_dim: self.input_dim,
            hidden: vec![self.mlp_hidden],
            activation: Activation::Relu,
            head: HeadConfig::Categorical {
                actions: self.actions,
            },
        }
    }
}

/// What `bench reference` reports: our iterations' medians at this process's thread count.
#[derive(Debug, Clone, Serialize)]
pub struct ReferenceReport {
    pub config: ReferenceConfig,
    pub threads: usize,
    pub seq2seq_params: usize,
    pub mlp_params: usize,
    /// Total decoder steps of the batch (the sum of the episodes' lengths).
    pub steps: usize,
    pub seq2seq: IterationTimes,
    pub mlp: IterationTimes,
}

/// Writes the fixture into `dir` (created if missing) and times our iterations on it.
pub fn run(cfg: &ReferenceConfig, dir: &Path) -> Result<ReferenceReport> {
    cfg.validate()?;
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let s2s = cfg.seq2seq().build()?;
    let mlp = cfg.mlp().build()?;
    let data = fixture::Batch::draw(cfg, &s2s, &mut rng)?;
    let seq2seq_params = fixture::write(cfg, dir, &data, &s2s, &mlp)?;
    let seq2seq = ours::iterations(cfg, &s2s, &data, &mut rng)?;
    let mlp_times = ours::iterations(cfg, &mlp, &data.without_context()?, &mut rng)?;
    Ok(ReferenceReport {
        config: cfg.clone(),
        threads: rayon::current_num_threads(),
        seq2seq_params: seq2seq_params.0,
        mlp_params: seq2seq_params.1,
        steps: data.batch.lengths.iter().sum(),
        seq2seq,
        mlp: mlp_times,
    })
}

impl ReferenceReport {
    /// A human-readable summary: each iteration's median and its phases.
    pub fn text(&self) -> String {
        let mut s = format!(
            "threads {}; seq2seq {} parameters, MLP {}; {} episodes, {} steps\n",
            self.threads, self.seq2seq_params, self.mlp_params, self.config.k, self.steps
        );
        for (name, t) in [("seq2seq", &self.seq2seq), ("mlp", &self.mlp)] {
            let [a, b, c] = t.regular_phases_ms;
            let [d, e, f] = t.natural_phases_ms;
            s += &format!(
                "{name:<8} regular {:>8.1} ms (roll-out {a:.1}, gradient {b:.1}, update {c:.1})\n",
                t.regular_ms
            );
            s += &format!(
                "{name:<8} natural {:>8.1} ms (roll-out {d:.1}, gradient + scores {e:.1}, solve {f:.1})\n",
                t.natural_ms
            );
        }
        s
    }
}
