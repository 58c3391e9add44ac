//! The fixed batch both implementations compute on, and the numbers ours gets on it, written as
//! raw little-endian arrays beside `fixture.json` (their shapes, the parameter layouts, the
//! scalars). Arrays are time-major and padded, as [`EpisodeBatch`] holds them.

use std::path::Path;

use ndarray::{Array2, Array3, Axis};
use rand::rngs::StdRng;
use rand::RngExt;
use serde_json::{json, Value};

use super::ReferenceConfig;
use crate::bench::nn::harness::advantages;
use crate::io::write_atomic;
use crate::nn::{
    Action, Actions, Episode, EpisodeBatch, Fisher, MlpPolicy, NaturalConfig, NaturalGradient,
    Objective, Policy, Seq2SeqPolicy, Solver,
};
use crate::{Error, Result};

/// K episodes of random inputs, their advantages and the actions taken.
pub(super) struct Batch {
    pub episodes: Vec<Episode<f32>>,
    pub batch: EpisodeBatch<f32>,
    /// `(T, K, A)`.
    pub advantages: Array3<f32>,
    /// Sampled from the seq2seq policy at its initial parameters.
    pub actions: Actions<f32>,
}

impl Batch {
    /// Inputs uniform in [0, 1), each action legal with probability 0.7 (at least one per
    /// step), advantages uniform in [0, 2).
    pub fn draw(cfg: &ReferenceConfig, s2s: &Seq2SeqPolicy, rng: &mut StdRng) -> Result<Self> {
        let (d, a) = (cfg.input_dim, cfg.actions);
        let lo = cfg.symbols.saturating_sub(2).max(1);
        let episodes: Vec<Episode<f32>> = (0..cfg.k)
            .map(|_| {
                let n = rng.random_range(lo..=cfg.symbols + 2);
                let mut legal = Array2::from_shape_fn((2 * n, a), |_| rng.random::<f32>() < 0.7);
                for mut row in legal.rows_mut() {
                    row[rng.random_range(0..a)] = true;
                }
                Episode {
                    context: Some(Array2::from_shape_fn((n, d), |_| rng.random::<f32>())),
                    obs: Array2::from_shape_fn((2 * n, d), |_| rng.random::<f32>()),
                    legal: Some(legal),
                }
            })
            .collect();
        let batch = EpisodeBatch::new(&episodes)?;
        let (t_max, k) = (batch.steps(), batch.episodes());
        let advantages = advantages(rng, t_max, k, a);
        let params: Vec<f32> = s2s.init_params(cfg.seed);
        let trace = s2s.forward(&params, &batch)?;
        let acts: Vec<Vec<Action<f32>>> = (0..k)
            .map(|e| {
                (0..batch.lengths[e])
                    .map(|t| trace.dist.sample(t, e, rng))
                    .collect()
            })
            .collect();
        let actions = Actions::from_episodes(&acts, t_max)?;
        Ok(Batch {
            episodes,
            batch,
            advantages,
            actions,
        })
    }

    /// The same episodes for a reactive policy (no input sequences).
    pub fn without_context(&self) -> Result<Self> {
        let episodes: Vec<Episode<f32>> = self
            .episodes
            .iter()
            .map(|e| Episode {
                context: None,
                ..e.clone()
            })
            .collect();
        Ok(Batch {
            batch: EpisodeBatch::new(&episodes)?,
            episodes,
            advantages: self.advantages.clone(),
            actions: self.actions.clone(),
        })
    }
}

/// The natural gradient both sides take: Woodbury, the paper's Fisher scale, no line search.
pub(super) fn natural(cfg: &ReferenceConfig) -> Result<NaturalGradient> {
    NaturalConfig {
        lambda: cfg.lambda,
        max_kl: cfg.max_kl,
        solver: Solver::Woodbury,
        line_search: 0,
        expand: false,
        damping: Default::default(),
    }
    .build()
}

pub(super) fn fisher_scale(batch: &EpisodeBatch<f32>) -> f32 {
    Fisher::<f32>::paper_scale(batch.steps(), batch.episodes())
}

fn f32_bytes<'a>(v: impl IntoIterator<Item = &'a f32>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f64_bytes<'a>(v: impl IntoIterator<Item = &'a f64>) -> Vec<u8> {
    v.into_iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// Writes the inputs, then each policy's parameters and results; returns the two policies'
/// parameter counts (seq2seq, MLP).
pub(super) fn write(
    cfg: &ReferenceConfig,
    dir: &Path,
    data: &Batch,
    s2s: &Seq2SeqPolicy,
    mlp: &MlpPolicy,
) -> Result<(usize, usize)> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let put = |name: &str, bytes: Vec<u8>| write_atomic(&dir.join(name), &bytes);
    let b = &data.batch;
    let ctx = b.context.as_ref().expect("seq2seq episodes have contexts");
    put("context.f32", f32_bytes(ctx.seq.iter()))?;
    put("obs.f32", f32_bytes(b.obs.iter()))?;
    let legal = b.legal.as_ref().expect("episodes have masks");
    put("legal.u8", legal.iter().map(|&l| l as u8).collect())?;
    put("advantages.f32", f32_bytes(data.advantages.iter()))?;
    let Actions::Discrete(acts) = &data.actions else {
        return Err(Error::invalid("the reference batch has discrete actions"));
    };
    put(
        "actions.i32",
        acts.iter()
            .flat_map(|&a| (a as i32).to_le_bytes())
            .collect(),
    )?;
    let ng = natural(cfg)?;
    let seq2seq = results(cfg, dir, "seq2seq", s2s, data, &ng)?;
    let mlp_data = data.without_context()?;
    let mlp_results = results(cfg, dir, "mlp", mlp, &mlp_data, &ng)?;
    let header = json!({
        "format": "aggrevated-reference-fixture",
        "config": cfg,
        "episodes": b.episodes(),
        "steps": b.steps(),
        "context_steps": ctx.seq.dim().0,
        "lengths": b.lengths,
        "context_lengths": ctx.lengths,
        "fisher_scale": fisher_scale(b),
        "seq2seq": seq2seq,
        "mlp": mlp_results,
    });
    let text = serde_json::to_string_pretty(&header).map_err(|e| Error::invalid(e.to_string()))?;
    put("fixture.json", text.into_bytes())?;
    Ok((
        Policy::<f32>::num_params(s2s),
        Policy::<f32>::num_params(mlp),
    ))
}

/// One policy's parameters, gradient, score summaries and natural step, written as
/// `{name}_*.f32|f64`; returns the header's entry for it.
fn results(
    cfg: &ReferenceConfig,
    dir: &Path,
    name: &str,
    pol: &dyn Policy<f32>,
    data: &Batch,
    ng: &NaturalGradient,
) -> Result<Value> {
    let put =
        |part: &str, bytes: Vec<u8>| write_atomic(&dir.join(format!("{name}_{part}")), &bytes);
    let params: Vec<f32> = pol.init_params(cfg.seed);
    let g = pol.gradients(
        &params,
        &data.batch,
        &Objective::ExpectedAdvantage(&data.advantages),
        Some(&data.actions),
    )?;
    let scores = g.scores.as_ref().expect("actions given");
    let s64 = scores.mapv(f64::from);
    let gram = s64.dot(&s64.t());
    let g64: ndarray::Array1<f64> = g.grad.iter().map(|&v| f64::from(v)).collect();
    let sg = s64.dot(&g64);
    let last = scores.nrows() - 1;
    let rows = ndarray::concatenate(
        Axis(0),
        &[
            scores.slice(ndarray::s![0..1, ..]),
            scores.slice(ndarray::s![last.., ..]),
        ],
    )
    .map_err(|e| Error::invalid(e.to_string()))?;
    let fisher = Fisher::new(scores.view(), fisher_scale(&data.batch))?;
    let step = ng.step(&fisher, &g.grad)?;
    put("params.f32", f32_bytes(&params))?;
    put("grad.f32", f32_bytes(&g.grad))?;
    put("gram.f64", f64_bytes(gram.iter()))?;
    put("scores_g.f64", f64_bytes(sg.iter()))?;
    put("score_rows.f32", f32_bytes(rows.iter()))?;
    put("direction.f32", f32_bytes(&step.direction))?;
    let blocks: Vec<Value> = pol
        .layout()
        .blocks()
        .iter()
        .map(|b| json!({"name": b.name, "offset": b.offset, "rows": b.rows, "cols": b.cols}))
        .collect();
    Ok(json!({
        "params": pol.layout().len(),
        "blocks": blocks,
        "loss": g.loss,
        "eta": step.eta,
        "predicted_kl": step.predicted_kl,
        "score_rows": [0, last],
    }))
}
