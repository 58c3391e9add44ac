//! Whole training iterations: the seq2seq policy with each solver, and the bilstm (pointer)
//! policy with Woodbury; each rolls out K episodes, computes the Eq. 7 gradient and the K
//! score vectors, and takes the natural-gradient step.

use std::time::Instant;

use ndarray::Array2;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::config::BenchConfig;
use super::harness::{advantages, legal_mask, median, time_ms};
use crate::nn::{
    Actions, Context, Episode, EpisodeBatch, Fisher, NaturalConfig, NaturalGradient, Objective,
    Policy, Seq2SeqConfig, Seq2SeqPolicy, Solver,
};
use crate::Result;

/// Items the bilstm iteration points at: three each of stack, buffer and arcs, as the parser's.
const BILSTM_POINTERS: usize = 9;

/// The iterations' medians in ms, and the bilstm policy's size.
pub(super) struct IterationTimes {
    /// With Woodbury, and its phases: rollouts, gradients + scores, solve.
    pub woodbury: f64,
    pub phases: [f64; 3],
    pub cg: f64,
    pub cg_gram: f64,
    pub bilstm: f64,
    pub bilstm_params: usize,
    pub bilstm_pointers: usize,
}

/// The seq2seq policy `s2s` with each solver, then its bilstm variant with Woodbury.
pub(super) fn iterations(cfg: &BenchConfig, s2s: &Seq2SeqPolicy) -> Result<IterationTimes> {
    let bilstm = Seq2SeqConfig {
        pointers: BILSTM_POINTERS.min(cfg.input_dim),
        ..s2s.config.clone()
    }
    .build()?;
    let (woodbury, phases) = iteration(cfg, s2s, Solver::Woodbury, cfg.seed)?;
    let iters = cfg.cg_iters;
    let (cg, _) = iteration(cfg, s2s, Solver::Cg { iters }, cfg.seed)?;
    let (cg_gram, _) = iteration(cfg, s2s, Solver::CgGram { iters }, cfg.seed)?;
    let (bilstm_ms, _) = iteration(cfg, &bilstm, Solver::Woodbury, cfg.seed)?;
    Ok(IterationTimes {
        woodbury,
        phases,
        cg,
        cg_gram,
        bilstm: bilstm_ms,
        bilstm_params: Policy::<f32>::num_params(&bilstm),
        bilstm_pointers: bilstm.config.pointers,
    })
}

/// Median ms of [`training_iteration`] from fresh parameters, and the medians of its phases
/// (the warm-up's left out).
fn iteration(
    cfg: &BenchConfig,
    pol: &Seq2SeqPolicy,
    solver: Solver,
    seed: u64,
) -> Result<(f64, [f64; 3])> {
    let mut params = Policy::<f32>::init_params(pol, cfg.seed);
    let ng = NaturalConfig {
        lambda: 1e-3,
        max_kl: 0.01,
        solver,
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()?;
    let mut rng = StdRng::seed_from_u64(seed);
    let mut buf = None;
    let mut phases = Vec::new();
    let total = time_ms(cfg.repeats, || {
        training_iteration(cfg, pol, &mut params, &ng, &mut rng, &mut buf, &mut phases)
    })?;
    let ph = |i: usize| median(phases[1..].iter().map(|p: &[f64; 3]| p[i]).collect());
    Ok((total, [ph(0), ph(1), ph(2)]))
}

/// One AggreVaTeD parsing iteration at the paper's scale: K equations of about `symbols`
/// symbols, rolled out step-synchronously with sampled actions, then one batched forward,
/// one backward (Eq. 7 gradient + K score vectors), and the natural-gradient step. Pushes
/// the phase times (rollout, gradients, solve) in ms onto `phases`.
fn training_iteration(
    cfg: &BenchConfig,
    pol: &Seq2SeqPolicy,
    params: &mut [f32],
    ng: &NaturalGradient,
    rng: &mut StdRng,
    scores_buf: &mut Option<Array2<f32>>,
    phases: &mut Vec<[f64; 3]>,
) -> Result<f32> {
    let t0 = Instant::now();
    let k = cfg.k;
    let lens: Vec<usize> = (0..k)
        .map(|_| rng.random_range(cfg.symbols.saturating_sub(2).max(1)..=cfg.symbols + 2))
        .collect();
    let ctx: Vec<Array2<f32>> = lens
        .iter()
        .map(|&n| Array2::from_shape_fn((n, cfg.input_dim), |_| rng.random_range(0.0..1.0f32)))
        .collect();
    let ctx_views: Vec<_> = ctx.iter().map(|c| c.view()).collect();
    let context = Context::new(&ctx_views)?;
    let steps: Vec<usize> = lens.iter().map(|n| 2 * n).collect();
    let t_max = *steps.iter().max().expect("k > 0");
    // Rollouts: observations would come from the parser; here they are random features.
    let mut state = pol.start(params, k, Some(&context))?;
    let mut obs_hist = vec![Vec::new(); k];
    let mut legal_hist = vec![Vec::new(); k];
    let mut acts = vec![Vec::new(); k];
    for t in 0..t_max {
        let mut obs = Array2::from_shape_fn((k, cfg.input_dim), |_| rng.random_range(0.0..1.0f32));
        // A pointer policy's leading values are positions in each episode's input.
        for e in 0..k {
            for j in 0..pol.config.pointers {
                obs[[e, j]] = rng.random_range(0..lens[e]) as f32;
            }
        }
        let legal = legal_mask(rng, k, cfg.actions);
        let d = pol.step(params, &mut state, obs.view(), Some(legal.view()))?;
        for e in 0..k {
            if t < steps[e] {
                obs_hist[e].push(obs.row(e).to_owned());
                legal_hist[e].push(legal.row(e).to_owned());
                acts[e].push(d.sample(0, e, rng));
            }
        }
    }
    let eps: Vec<Episode<f32>> = (0..k)
        .map(|e| {
            let n = steps[e];
            Episode {
                context: Some(ctx[e].clone()),
                obs: Array2::from_shape_fn((n, cfg.input_dim), |(t, j)| obs_hist[e][t][j]),
                legal: Some(Array2::from_shape_fn((n, cfg.actions), |(t, j)| {
                    legal_hist[e][t][j]
                })),
            }
        })
        .collect();
    let batch = EpisodeBatch::new(&eps)?;
    let actions = Actions::from_episodes(&acts, t_max)?;
    let adv = advantages(rng, t_max, k, cfg.actions);
    let t1 = Instant::now();
    let g = pol.gradients_reusing(
        params,
        &batch,
        &Objective::ExpectedAdvantage(&adv),
        Some(&actions),
        scores_buf.take(),
    )?;
    let scores = g.scores.expect("scores requested");
    let t2 = Instant::now();
    let fisher = Fisher::new(scores.view(), Fisher::<f32>::paper_scale(t_max, k))?;
    let step = ng.step(&fisher, &g.grad)?;
    step.apply(params);
    let t3 = Instant::now();
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    phases.push([ms(t0, t1), ms(t1, t2), ms(t2, t3)]);
    *scores_buf = Some(scores);
    Ok(step.predicted_kl)
}
