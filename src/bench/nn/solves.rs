//! The K score vectors of a batch (forward + one per-episode backward, buffer reused) for the
//! seq2seq and the MLP policy, and the natural-gradient solves on them.

use ndarray::Array2;
use rand::rngs::StdRng;

use super::config::BenchConfig;
use super::harness::{seq2seq_episodes, time_ms};
use crate::nn::natural::{conjugate_gradient, conjugate_gradient_gram, woodbury, Fisher};
use crate::nn::{
    Action, Actions, Channel, Episode, EpisodeBatch, GradOut, MlpPolicy, Policy, Reduce,
    Seq2SeqPolicy,
};
use crate::Result;

/// One policy's score vectors and solves, in ms.
pub(super) struct ScoreTimes {
    pub scores: f64,
    /// Plain CG (`cg_iters` iterations).
    pub cg: f64,
    /// CG's iterates in the span of g and the scores.
    pub cg_gram: f64,
    pub woodbury: f64,
}

/// Times the score vectors of K seq2seq episodes of `symbols` input symbols (for the MLP, the
/// same episodes without their input sequences) and the solves on each: (seq2seq, MLP).
pub(super) fn scores_and_solves(
    cfg: &BenchConfig,
    (s2s, ps): (&Seq2SeqPolicy, &[f32]),
    (mlp, pm): (&MlpPolicy, &[f32]),
    rng: &mut StdRng,
) -> Result<(ScoreTimes, ScoreTimes)> {
    let k = cfg.k;
    let eps = seq2seq_episodes(rng, cfg, k, |_| cfg.symbols);
    let batch = EpisodeBatch::new(&eps)?;
    // Steady state: the K x d buffer is reused from one call to the next, as a learner would.
    let scores_of = |pol: &dyn Policy<f32>,
                     p: &[f32],
                     batch: &EpisodeBatch<f32>,
                     buf: &mut Option<Array2<f32>>|
     -> Result<()> {
        let tr = pol.forward(p, batch)?;
        let acts = Actions::Discrete(Array2::from_shape_fn(
            (batch.steps(), batch.episodes()),
            |(t, e)| match tr.dist.mode(t, e) {
                Action::Discrete(a) => a,
                Action::Continuous(_) => 0,
            },
        ));
        let (_, g) = tr.dist.score(&acts, &tr.lengths)?;
        let mut outs: Vec<GradOut<f32>> = buf.take().map(GradOut::PerEpisode).into_iter().collect();
        let ch = [Channel {
            grad: &g,
            reduce: Reduce::PerEpisode,
        }];
        pol.backward_into(p, batch, &tr, &ch, &mut outs)?;
        *buf = outs.into_iter().next().and_then(|o| o.into_rows());
        Ok(())
    };
    let mut s_s2s = None;
    let seq2seq_scores_ms = time_ms(cfg.repeats, || scores_of(s2s, ps, &batch, &mut s_s2s))?;
    let s_s2s = s_s2s.expect("scores computed");
    let mlp_eps: Vec<Episode<f32>> = eps
        .iter()
        .map(|e| Episode {
            context: None,
            ..e.clone()
        })
        .collect();
    let mlp_batch = EpisodeBatch::new(&mlp_eps)?;
    let mut s_mlp = None;
    let mlp_scores_ms = time_ms(cfg.repeats, || scores_of(mlp, pm, &mlp_batch, &mut s_mlp))?;
    let s_mlp = s_mlp.expect("scores computed");
    let solve_times = |s: &Array2<f32>| -> Result<(f64, f64, f64)> {
        let g: Vec<f32> = s.sum_axis(ndarray::Axis(0)).to_vec();
        let f = Fisher::new(s.view(), Fisher::<f32>::paper_scale(2 * cfg.symbols, k))?;
        let cg = time_ms(cfg.repeats, || {
            conjugate_gradient(&f, 1e-3, &g, cfg.cg_iters)
        })?;
        let cgg = time_ms(cfg.repeats, || {
            conjugate_gradient_gram(&f, 1e-3, &g, cfg.cg_iters)
        })?;
        let wb = time_ms(cfg.repeats, || woodbury(&f, 1e-3, &g))?;
        Ok((cg, cgg, wb))
    };
    let (seq2seq_cg_ms, seq2seq_cg_gram_ms, seq2seq_woodbury_ms) = solve_times(&s_s2s)?;
    let (mlp_cg_ms, mlp_cg_gram_ms, mlp_woodbury_ms) = solve_times(&s_mlp)?;
    drop((s_s2s, s_mlp));
    Ok((
        ScoreTimes {
            scores: seq2seq_scores_ms,
            cg: seq2seq_cg_ms,
            cg_gram: seq2seq_cg_gram_ms,
            woodbury: seq2seq_woodbury_ms,
        },
        ScoreTimes {
            scores: mlp_scores_ms,
            cg: mlp_cg_ms,
            cg_gram: mlp_cg_gram_ms,
            woodbury: mlp_woodbury_ms,
        },
    ))
}
