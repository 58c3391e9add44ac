//! Speed benchmark of the neural core at the paper's parsing sizes (`aggrevated bench nn`).
//!
//! Every figure is the median of `repeats` timed runs after one warm-up run. Inputs are
//! seeded random features of the right sizes; the parser itself is not involved.

use std::time::Instant;

use ndarray::{linalg::general_mat_mul, Array2, Array3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

use crate::nn::heads::{Action, Actions, HeadConfig};
use crate::nn::layers::Activation;
use crate::nn::lstm_policy::LstmPolicyConfig;
use crate::nn::mlp_policy::MlpPolicyConfig;
use crate::nn::natural::{
    conjugate_gradient, conjugate_gradient_gram, woodbury, Fisher, NaturalConfig, Solver,
};
use crate::nn::params::Reduce;
use crate::nn::policy::{Channel, Context, Episode, EpisodeBatch, GradOut, Objective, Policy};
use crate::nn::seq2seq::{Seq2SeqConfig, Seq2SeqPolicy};
use crate::{Error, Result};

/// Items the bilstm iteration points at: three each of stack, buffer and arcs, as the parser's.
const BILSTM_POINTERS: usize = 9;

/// Sizes and repetitions.
#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    /// HoG vector length of one symbol (324 for 32x32, 9 orientations, 8-px cells).
    pub hog_dim: usize,
    /// Seq2seq encoder input and decoder observation width: 3 x `hog_dim`.
    pub input_dim: usize,
    pub hidden: usize,
    pub actions: usize,
    pub mlp_hidden: usize,
    /// Encoder lengths; the decoder runs twice as many steps (arc-eager: 2n transitions).
    pub enc_lens: Vec<usize>,
    pub batches: Vec<usize>,
    /// K: trajectories per iteration (score vectors, Fisher).
    pub k: usize,
    /// Symbols per equation in the training-iteration benchmark.
    pub symbols: usize,
    pub cg_iters: usize,
    pub repeats: usize,
    pub seed: u64,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            hog_dim: 324,
            input_dim: 3 * 324,
            hidden: 128,
            actions: 4,
            mlp_hidden: 1000,
            enc_lens: vec![10, 20, 40],
            batches: vec![1, 50],
            k: 50,
            symbols: 10,
            cg_iters: 10,
            repeats: 5,
            seed: 7,
        }
    }
}

impl BenchConfig {
    /// A tiny configuration for tests of the benchmark code itself.
    pub fn smoke() -> Self {
        BenchConfig {
            hog_dim: 8,
            input_dim: 24,
            hidden: 8,
            actions: 4,
            mlp_hidden: 16,
            enc_lens: vec![3],
            batches: vec![1, 4],
            k: 4,
            symbols: 3,
            cg_iters: 3,
            repeats: 1,
            seed: 1,
        }
    }

    fn validate(&self) -> Result<()> {
        let all = [
            self.input_dim,
            self.hidden,
            self.actions,
            self.mlp_hidden,
            self.k,
            self.symbols,
            self.cg_iters,
            self.repeats,
        ];
        if all.contains(&0)
            || self.enc_lens.contains(&0)
            || self.batches.contains(&0)
            || self.enc_lens.is_empty()
            || self.batches.is_empty()
        {
            return Err(Error::invalid("bench sizes must all be positive"));
        }
        Ok(())
    }
}

/// One forward / forward+backward measurement.
#[derive(Debug, Clone, Serialize)]
pub struct PassTiming {
    pub model: String,
    pub enc_len: usize,
    pub steps: usize,
    pub batch: usize,
    pub forward_ms_per_traj: f64,
    pub forward_backward_ms_per_traj: f64,
    /// Matrix-product GFLOP/s over the whole forward+backward pass (elementwise work included
    /// in the time, not in the count).
    pub gflops: f64,
}

/// Everything `aggrevated bench nn` reports.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    pub config: BenchConfig,
    pub threads: usize,
    pub seq2seq_params: usize,
    pub mlp_params: usize,
    pub passes: Vec<PassTiming>,
    /// STACK.md's reference LSTM (input 300, hidden 64, 20 steps, batch 16): forward+backward
    /// of the summed gradient, and of the 16 per-example gradients (rows of S) in one pass.
    pub reference_lstm_ms: f64,
    pub reference_lstm_per_example_ms: f64,
    /// Per-trajectory score vectors for K trajectories (forward + one per-episode backward).
    pub seq2seq_scores_ms: f64,
    pub mlp_scores_ms: f64,
    /// Plain CG (`cg_iters` iterations, two passes over S each).
    pub seq2seq_cg_ms: f64,
    /// CG's iterates in the span of g and the scores (one Gram product, then O(K^2) per iteration).
    pub seq2seq_cg_gram_ms: f64,
    pub seq2seq_woodbury_ms: f64,
    pub mlp_cg_ms: f64,
    pub mlp_cg_gram_ms: f64,
    pub mlp_woodbury_ms: f64,
    /// One parsing training iteration (K rollouts stepped synchronously, batched forward,
    /// one backward for the Eq. 7 gradient and the K score vectors, Woodbury natural step).
    pub seq2seq_iteration_ms: f64,
    /// Medians of its phases: rollouts (encoder + stepped decoder + sampling), one forward and
    /// one backward for the gradient and the score vectors, the natural-gradient solve.
    pub iteration_rollout_ms: f64,
    pub iteration_gradients_ms: f64,
    pub iteration_solve_ms: f64,
    /// The same iteration with the paper's plain CG solve (`cg_iters` iterations).
    pub seq2seq_iteration_cg_ms: f64,
    /// The same with CG in the span of the scores (same iterates as plain CG).
    pub seq2seq_iteration_cg_gram_ms: f64,
    /// The Woodbury iteration with the bilstm policy: the same seq2seq with a backward encoder,
    /// its decoder reading both encoders at `bilstm_pointers` positions per step.
    pub bilstm_iteration_ms: f64,
    pub bilstm_params: usize,
    pub bilstm_pointers: usize,
    /// LSTM matrix-product GFLOP/s in the seq2seq forward+backward at batch K.
    pub gflops: f64,
    /// Measured single-thread sgemm rate on 1024^3 (same kernel): the practical peak of one core.
    pub peak_gflops_measured: f64,
    /// cores x GHz x f32 FLOP/cycle (2 FMA units x SIMD lanes x 2), from /proc/cpuinfo.
    pub peak_gflops_theoretical: Option<f64>,
    pub peak_note: String,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite timings"));
    v[v.len() / 2]
}

/// Median milliseconds of `f` over `repeats` runs after a warm-up.
fn time_ms<T>(repeats: usize, mut f: impl FnMut() -> Result<T>) -> Result<f64> {
    f()?;
    let mut v = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        std::hint::black_box(f()?);
        v.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(median(v))
}

fn seq2seq_episodes(
    rng: &mut StdRng,
    cfg: &BenchConfig,
    k: usize,
    enc: impl Fn(&mut StdRng) -> usize,
) -> Vec<Episode<f32>> {
    (0..k)
        .map(|_| {
            let n = enc(rng);
            Episode {
                context: Some(Array2::from_shape_fn((n, cfg.input_dim), |_| {
                    rng.random_range(0.0..1.0f32)
                })),
                obs: Array2::from_shape_fn((2 * n, cfg.input_dim), |_| {
                    rng.random_range(0.0..1.0f32)
                }),
                legal: Some(legal_mask(rng, 2 * n, cfg.actions)),
            }
        })
        .collect()
}

fn legal_mask(rng: &mut StdRng, t: usize, a: usize) -> Array2<bool> {
    let mut m = Array2::from_shape_fn((t, a), |_| rng.random_range(0.0..1.0f32) < 0.7);
    for s in 0..t {
        let k = rng.random_range(0..a);
        m[[s, k]] = true;
    }
    m
}

fn advantages(rng: &mut StdRng, t: usize, b: usize, a: usize) -> Array3<f32> {
    Array3::from_shape_fn((t, b, a), |_| rng.random_range(0.0..2.0f32))
}

/// FLOPs of the LSTM matrix products of one seq2seq forward + summed backward.
fn seq2seq_flops(cfg: &BenchConfig, batch: &EpisodeBatch<f32>) -> f64 {
    let (i, h, b) = (
        cfg.input_dim as f64,
        cfg.hidden as f64,
        batch.episodes() as f64,
    );
    let te = batch.context.as_ref().map_or(0, |c| c.seq.dim().0) as f64;
    let td = batch.steps() as f64;
    let lstm = |t: f64| {
        let fwd = 2.0 * t * b * 4.0 * h * (i + h);
        // dh = dz Wh^T, dWx = x^T dz, dWh = h^T dz.
        let bwd = 2.0 * t * b * 4.0 * h * (h + i + h);
        fwd + bwd
    };
    lstm(te) + lstm(td)
}

fn mlp_flops(cfg: &BenchConfig, batch: &EpisodeBatch<f32>) -> f64 {
    let n = (batch.steps() * batch.episodes()) as f64;
    let (i, h, a) = (
        cfg.input_dim as f64,
        cfg.mlp_hidden as f64,
        cfg.actions as f64,
    );
    let fwd = 2.0 * n * (i * h + h * a);
    // Backward: both weight gradients (as many FLOPs as the forward) and the input gradient
    // of the output layer; none for the observations.
    fwd + fwd + 2.0 * n * h * a
}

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
    let mut passes = Vec::new();
    let mut gflops_k = 0.0;

    for &len in &cfg.enc_lens {
        for &b in &cfg.batches {
            let eps = seq2seq_episodes(&mut rng, cfg, b, |_| len);
            let batch = EpisodeBatch::new(&eps)?;
            let adv = advantages(&mut rng, batch.steps(), b, cfg.actions);
            let f = time_ms(cfg.repeats, || s2s.forward(&ps, &batch))?;
            let fb = time_ms(cfg.repeats, || {
                s2s.gradients(&ps, &batch, &Objective::ExpectedAdvantage(&adv), None)
            })?;
            let gf = seq2seq_flops(cfg, &batch) / (fb * 1e6);
            if b == *cfg.batches.iter().max().expect("non-empty") && len == cfg.enc_lens[0] {
                gflops_k = gf;
            }
            passes.push(PassTiming {
                model: "seq2seq".into(),
                enc_len: len,
                steps: 2 * len,
                batch: b,
                forward_ms_per_traj: f / b as f64,
                forward_backward_ms_per_traj: fb / b as f64,
                gflops: gf,
            });
        }
    }
    let (reference_lstm_ms, reference_lstm_per_example_ms) = reference_lstm(cfg, &mut rng)?;
    let mlp_steps = 2 * cfg.enc_lens[0];
    for &b in &cfg.batches {
        let eps: Vec<Episode<f32>> = (0..b)
            .map(|_| Episode {
                context: None,
                obs: Array2::from_shape_fn((mlp_steps, cfg.input_dim), |_| {
                    rng.random_range(0.0..1.0f32)
                }),
                legal: Some(legal_mask(&mut rng, mlp_steps, cfg.actions)),
            })
            .collect();
        let batch = EpisodeBatch::new(&eps)?;
        let adv = advantages(&mut rng, mlp_steps, b, cfg.actions);
        let f = time_ms(cfg.repeats, || mlp.forward(&pm, &batch))?;
        let fb = time_ms(cfg.repeats, || {
            mlp.gradients(&pm, &batch, &Objective::ExpectedAdvantage(&adv), None)
        })?;
        passes.push(PassTiming {
            model: "mlp".into(),
            enc_len: 0,
            steps: mlp_steps,
            batch: b,
            forward_ms_per_traj: f / b as f64,
            forward_backward_ms_per_traj: fb / b as f64,
            gflops: mlp_flops(cfg, &batch) / (fb * 1e6),
        });
    }

    // Score vectors for K trajectories, and the solves on them.
    let k = cfg.k;
    let eps = seq2seq_episodes(&mut rng, cfg, k, |_| cfg.symbols);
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
    let seq2seq_scores_ms = time_ms(cfg.repeats, || scores_of(&s2s, &ps, &batch, &mut s_s2s))?;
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
    let mlp_scores_ms = time_ms(cfg.repeats, || scores_of(&mlp, &pm, &mlp_batch, &mut s_mlp))?;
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

    // Full training iterations.
    let bilstm = Seq2SeqConfig {
        pointers: BILSTM_POINTERS.min(cfg.input_dim),
        ..s2s.config.clone()
    }
    .build()?;
    let iteration = |pol: &Seq2SeqPolicy, solver: Solver, seed: u64| -> Result<(f64, [f64; 3])> {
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
    };
    let (seq2seq_iteration_ms, phases) = iteration(&s2s, Solver::Woodbury, cfg.seed)?;
    let iters = cfg.cg_iters;
    let (seq2seq_iteration_cg_ms, _) = iteration(&s2s, Solver::Cg { iters }, cfg.seed)?;
    let (seq2seq_iteration_cg_gram_ms, _) = iteration(&s2s, Solver::CgGram { iters }, cfg.seed)?;
    let (bilstm_iteration_ms, _) = iteration(&bilstm, Solver::Woodbury, cfg.seed)?;

    let (peak_gflops_measured, peak_gflops_theoretical, peak_note) = peak(cfg.repeats)?;
    Ok(BenchReport {
        config: cfg.clone(),
        threads: rayon::current_num_threads(),
        seq2seq_params: Policy::<f32>::num_params(&s2s),
        mlp_params: Policy::<f32>::num_params(&mlp),
        passes,
        reference_lstm_ms,
        reference_lstm_per_example_ms,
        seq2seq_scores_ms,
        mlp_scores_ms,
        seq2seq_cg_ms,
        seq2seq_cg_gram_ms,
        seq2seq_woodbury_ms,
        mlp_cg_ms,
        mlp_cg_gram_ms,
        mlp_woodbury_ms,
        seq2seq_iteration_ms,
        iteration_rollout_ms: phases[0],
        iteration_gradients_ms: phases[1],
        iteration_solve_ms: phases[2],
        seq2seq_iteration_cg_ms,
        seq2seq_iteration_cg_gram_ms,
        bilstm_iteration_ms,
        bilstm_params: Policy::<f32>::num_params(&bilstm),
        bilstm_pointers: bilstm.config.pointers,
        gflops: gflops_k,
        peak_gflops_measured,
        peak_gflops_theoretical,
        peak_note,
    })
}

/// One AggreVaTeD parsing iteration at the paper's scale: K equations of about `symbols`
/// symbols, rolled out step-synchronously with sampled actions, then one batched forward,
/// one backward (Eq. 7 gradient + K score vectors), and the natural-gradient step. Pushes
/// the phase times (rollout, gradients, solve) in ms onto `phases`.
fn training_iteration(
    cfg: &BenchConfig,
    pol: &Seq2SeqPolicy,
    params: &mut [f32],
    ng: &crate::nn::natural::NaturalGradient,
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

/// The LSTM of STACK.md's measurement (sizes scaled down for the smoke configuration).
fn reference_lstm(cfg: &BenchConfig, rng: &mut StdRng) -> Result<(f64, f64)> {
    let small = cfg.input_dim < 300;
    let (inp, hid, steps, b) = if small {
        (cfg.input_dim, cfg.hidden, 4, 3)
    } else {
        (300, 64, 20, 16)
    };
    let pol = LstmPolicyConfig {
        obs_dim: inp,
        hidden: hid,
        head: HeadConfig::Categorical {
            actions: cfg.actions,
        },
    }
    .build()?;
    let p: Vec<f32> = pol.init_params(cfg.seed);
    let eps: Vec<Episode<f32>> = (0..b)
        .map(|_| Episode {
            context: None,
            obs: Array2::from_shape_fn((steps, inp), |_| rng.random_range(0.0..1.0f32)),
            legal: None,
        })
        .collect();
    let batch = EpisodeBatch::new(&eps)?;
    let tr = pol.forward(&p, &batch)?;
    let acts = Actions::Discrete(Array2::from_shape_fn((steps, b), |(t, e)| {
        (t + e) % cfg.actions
    }));
    let (_, g) = tr.dist.score(&acts, &tr.lengths)?;
    let run = |reduce: Reduce, outs: &mut Vec<GradOut<f32>>| -> Result<()> {
        let tr = pol.forward(&p, &batch)?;
        pol.backward_into(&p, &batch, &tr, &[Channel { grad: &g, reduce }], outs)
    };
    let mut o1 = Vec::new();
    let sum = time_ms(cfg.repeats, || run(Reduce::Sum, &mut o1))?;
    let mut o2 = Vec::new();
    let rows = time_ms(cfg.repeats, || run(Reduce::PerEpisode, &mut o2))?;
    Ok((sum, rows))
}

/// Measured and theoretical f32 peak of one core.
fn peak(repeats: usize) -> Result<(f64, Option<f64>, String)> {
    let n = 1024;
    let a = Array2::<f32>::from_elem((n, n), 0.5);
    let b = Array2::<f32>::from_elem((n, n), 0.25);
    let mut c = Array2::<f32>::zeros((n, n));
    let ms = time_ms(repeats.max(3), || {
        general_mat_mul(1.0, &a, &b, 0.0, &mut c);
        Ok(c[[0, 0]])
    })?;
    let measured = 2.0 * (n as f64).powi(3) / (ms * 1e6);
    let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let mhz = info
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1))
        .and_then(|v| v.trim().parse::<f64>().ok());
    let flags = info.lines().find(|l| l.starts_with("flags")).unwrap_or("");
    let lanes = if flags.split_whitespace().any(|f| f == "avx512f") {
        16.0
    } else if flags.split_whitespace().any(|f| f == "fma") {
        8.0
    } else {
        4.0
    };
    let theoretical = mhz.map(|m| m / 1e3 * lanes * 2.0 * 2.0);
    let note = format!(
        "measured: one thread, 1024^3 sgemm through ndarray/matrixmultiply; theoretical: one core at the \
         /proc/cpuinfo clock ({} MHz) x {lanes} f32 lanes x 2 (FMA) x 2 FMA units (assumed); the machine has {} logical CPUs",
        mhz.map_or("?".to_string(), |m| format!("{m:.0}")),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    Ok((measured, theoretical, note))
}

impl BenchReport {
    /// A human-readable summary.
    pub fn text(&self) -> String {
        let mut s = format!(
            "nn benchmark (medians of {} runs, {} rayon threads)\nseq2seq: {} parameters (input {}, hidden {}); mlp: {} parameters (hidden {})\n\n",
            self.config.repeats, self.threads, self.seq2seq_params, self.config.input_dim, self.config.hidden, self.mlp_params, self.config.mlp_hidden
        );
        s += "model    enc  steps batch  fwd ms/traj  fwd+bwd ms/traj  GFLOP/s\n";
        for p in &self.passes {
            s += &format!(
                "{:<8} {:>4} {:>6} {:>5} {:>12.3} {:>16.3} {:>8.1}\n",
                p.model,
                p.enc_len,
                p.steps,
                p.batch,
                p.forward_ms_per_traj,
                p.forward_backward_ms_per_traj,
                p.gflops
            );
        }
        s += &format!(
            "\nreference LSTM (input 300, hidden 64, 20 steps, batch 16): fwd+bwd {:.2} ms, with the 16 per-example gradients {:.2} ms\n",
            self.reference_lstm_ms, self.reference_lstm_per_example_ms
        );
        s += &format!(
            "K = {} score vectors: seq2seq {:.1} ms, mlp {:.1} ms\n\
             solves, seq2seq / mlp: CG ({} it) {:.1} / {:.1} ms, CG in the score span {:.1} / {:.1} ms, Woodbury {:.1} / {:.1} ms\n",
            self.config.k,
            self.seq2seq_scores_ms,
            self.mlp_scores_ms,
            self.config.cg_iters,
            self.seq2seq_cg_ms,
            self.mlp_cg_ms,
            self.seq2seq_cg_gram_ms,
            self.mlp_cg_gram_ms,
            self.seq2seq_woodbury_ms,
            self.mlp_woodbury_ms
        );
        s += &format!(
            "training iteration (K = {}, ~{} symbols): {:.1} ms with Woodbury \
             (rollouts {:.1}, gradients + scores {:.1}, solve {:.1}); {:.1} ms with plain CG, {:.1} ms with CG in the score span\n",
            self.config.k,
            self.config.symbols,
            self.seq2seq_iteration_ms,
            self.iteration_rollout_ms,
            self.iteration_gradients_ms,
            self.iteration_solve_ms,
            self.seq2seq_iteration_cg_ms,
            self.seq2seq_iteration_cg_gram_ms
        );
        s += &format!(
            "bilstm training iteration ({} parameters, {} pointed items): {:.1} ms with Woodbury\n",
            self.bilstm_params, self.bilstm_pointers, self.bilstm_iteration_ms
        );
        s += &format!(
            "LSTM products: {:.1} GFLOP/s; peak of one core: {:.1} GFLOP/s measured, {} theoretical\n({})\n",
            self.gflops,
            self.peak_gflops_measured,
            self.peak_gflops_theoretical.map_or("?".into(), |v| format!("{v:.0}")),
            self.peak_note
        );
        s
    }
}
