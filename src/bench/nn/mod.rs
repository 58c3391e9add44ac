//! Speed benchmark of the neural core at the paper's parsing sizes (`aggrevated bench nn`).
//!
//! Every figure is the median of `repeats` timed runs after one warm-up run. Inputs are
//! seeded random features of the right sizes; the parser itself is not involved.
//!
//! The harness is in `config.rs` ([`BenchConfig`]), `harness.rs` (timing, random inputs) and
//! `report.rs` ([`BenchReport`], [`PassTiming`], the text summary); each benchmark in its own
//! file: `passes.rs` (forward and backward passes, the reference LSTM), `solves.rs` (score
//! vectors and natural-gradient solves), `iteration.rs` (whole training iterations),
//! `peak.rs` (one core's peak), `conv.rs` (the convolutional recognizer's network). [`run`] runs them in that order from one seeded generator.

mod config;
mod conv;
pub(crate) mod harness;
mod iteration;
mod passes;
mod peak;
mod report;
mod solves;

pub use config::BenchConfig;
pub use conv::ConvTiming;
pub use report::{BenchReport, PassTiming};

use rand::rngs::StdRng;
use rand::SeedableRng;

use crate::nn::{Activation, HeadConfig, MlpPolicyConfig, Policy, Seq2SeqConfig};
use crate::Result;

/// Runs the whole benchmark.
pub fn run(cfg: &BenchConfig) -> Result<BenchReport> {
    cfg.validate()?;
    let mut rng = StdRng::seed_from_u64(cfg.seed);
    let s2s = Seq2SeqConfig {
        context_dim: cfg.input_dim,
        obs_dim: cfg.input_dim,
        hidden: cfg.hidden,
        head: HeadConfig::Categorical {
            actions: cfg.actions,
        },
        pointers: 0,
        attention: false,
        embedding: None,
    }
    .build()?;
    let mlp = MlpPolicyConfig {
        obs_dim: cfg.input_dim,
        hidden: vec![cfg.mlp_hidden],
        activation: Activation::Relu,
        head: HeadConfig::Categorical {
            actions: cfg.actions,
        },
    }
    .build()?;
    let ps: Vec<f32> = s2s.init_params(cfg.seed);
    let pm: Vec<f32> = mlp.init_params(cfg.seed);

    // The order fixes what each benchmark draws from `rng`.
    let (mut passes, gflops_k) = passes::seq2seq_passes(cfg, &s2s, &ps, &mut rng)?;
    let (reference_lstm_ms, reference_lstm_per_example_ms) = passes::reference_lstm(cfg, &mut rng)?;
    passes.extend(passes::mlp_passes(cfg, &mlp, &pm, &mut rng)?);
    let (s2s_solves, mlp_solves) =
        solves::scores_and_solves(cfg, (&s2s, &ps), (&mlp, &pm), &mut rng)?;
    let it = iteration::iterations(cfg, &s2s)?;
    let recognizer_conv = conv::conv_passes(cfg, &mut rng)?;
    let (peak_gflops_measured, peak_gflops_measured_threads, peak_gflops_theoretical, peak_note) =
        peak::peak(cfg.repeats)?;
    Ok(BenchReport {
        config: cfg.clone(),
        threads: rayon::current_num_threads(),
        seq2seq_params: Policy::<f32>::num_params(&s2s),
        mlp_params: Policy::<f32>::num_params(&mlp),
        passes,
        reference_lstm_ms,
        reference_lstm_per_example_ms,
        seq2seq_scores_ms: s2s_solves.scores,
        mlp_scores_ms: mlp_solves.scores,
        seq2seq_cg_ms: s2s_solves.cg,
        seq2seq_cg_gram_ms: s2s_solves.cg_gram,
        seq2seq_woodbury_ms: s2s_solves.woodbury,
        mlp_cg_ms: mlp_solves.cg,
        mlp_cg_gram_ms: mlp_solves.cg_gram,
        mlp_woodbury_ms: mlp_solves.woodbury,
        seq2seq_iteration_ms: it.woodbury,
        iteration_rollout_ms: it.phases[0],
        iteration_gradients_ms: it.phases[1],
        iteration_solve_ms: it.phases[2],
        seq2seq_iteration_cg_ms: it.cg,
        seq2seq_iteration_cg_gram_ms: it.cg_gram,
        bilstm_iteration_ms: it.bilstm,
        bilstm_params: it.bilstm_params,
        bilstm_pointers: it.bilstm_pointers,
        gflops: gflops_k,
        recognizer_conv,
        peak_gflops_measured,
        peak_gflops_measured_threads,
        peak_gflops_theoretical,
        peak_note,
    })
}
