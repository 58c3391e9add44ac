// Shared helpers for the nn integration tests (included with `mod nn_common;`).
#![allow(dead_code)]

use aggrevated::nn::*;
use ndarray::{Array2, Array3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// Random episodes: lengths given, optional context lengths, optional masks with >= 1 legal.
pub fn episodes(
    seed: u64,
    obs_dim: usize,
    lengths: &[usize],
    ctx: Option<(usize, &[usize])>,
    mask_actions: Option<usize>,
) -> Vec<Episode<f64>> {
    let mut rng = StdRng::seed_from_u64(seed);
    lengths
        .iter()
        .enumerate()
        .map(|(b, &t)| {
            let obs = Array2::from_shape_fn((t, obs_dim), |_| rng.random_range(-1.0..1.0));
            let context = ctx.map(|(w, lens)| {
                Array2::from_shape_fn((lens[b], w), |_| rng.random_range(-1.0..1.0))
            });
            let legal = mask_actions.map(|a| {
                let mut m = Array2::from_shape_fn((t, a), |_| rng.random_range(0.0..1.0) < 0.6);
                for s in 0..t {
                    let k = rng.random_range(0..a);
                    m[[s, k]] = true;
                }
                m
            });
            Episode {
                context,
                obs,
                legal,
            }
        })
        .collect()
}

/// Random advantages `(T, B, A)`; infinite at illegal actions to prove they are ignored.
pub fn advantages3(seed: u64, batch: &EpisodeBatch<f64>, a: usize) -> Array3<f64> {
    let mut rng = StdRng::seed_from_u64(seed);
    let (t, b, _) = batch.obs.dim();
    Array3::from_shape_fn((t, b, a), |(s, e, k)| match &batch.legal {
        Some(m) if !m[[s, e, k]] => f64::INFINITY,
        _ => rng.random_range(-1.0..1.0),
    })
}

/// Samples one legal discrete action per valid step from `dist`.
pub fn sample_actions(
    seed: u64,
    dist: &DistBatch<f64>,
    lengths: &[usize],
) -> Vec<Vec<Action<f64>>> {
    let mut rng = StdRng::seed_from_u64(seed);
    lengths
        .iter()
        .enumerate()
        .map(|(b, &len)| (0..len).map(|t| dist.sample(t, b, &mut rng)).collect())
        .collect()
}

/// Entries below this magnitude are compared absolutely: the rounding error of a central
/// difference is ~eps |f| / h = 2.2e-16 * 10 / 1e-5 ~ 2e-10, so an entry of 1e-7 cannot be
/// checked to 1e-6 relative; against FLOOR it is held to 1e-9 absolute.
pub const FLOOR: f64 = 1e-3;

/// Checks `grad` against central differences of `loss` on every parameter; returns the max
/// relative error (see [`FLOOR`]).
pub fn check_all(loss: &mut dyn FnMut(&[f64]) -> f64, params: &[f64], grad: &[f64], h: f64) -> f64 {
    let idx: Vec<usize> = (0..params.len()).collect();
    let num = aggrevated::nn::gradcheck::numeric_grad(loss, params, h, &idx);
    aggrevated::nn::gradcheck::max_rel_error(grad, &num, FLOOR)
}

/// A softmax head over `actions` (masked where the batch has legal masks).
pub fn categorical(actions: usize) -> HeadConfig {
    HeadConfig::Categorical { actions }
}

/// A diagonal Gaussian head.
pub fn gaussian(dim: usize, init_log_std: f64) -> HeadConfig {
    HeadConfig::Gaussian { dim, init_log_std }
}

pub fn mlp(
    obs_dim: usize,
    hidden: &[usize],
    activation: Activation,
    head: HeadConfig,
) -> MlpPolicy {
    MlpPolicyConfig {
        obs_dim,
        hidden: hidden.to_vec(),
        activation,
        head,
    }
    .build()
    .unwrap()
}

pub fn lstm(obs_dim: usize, hidden: usize, head: HeadConfig) -> RecurrentPolicy {
    recurrent(Cell::Lstm, obs_dim, hidden, head)
}

pub fn gru(obs_dim: usize, hidden: usize, head: HeadConfig) -> RecurrentPolicy {
    recurrent(Cell::Gru, obs_dim, hidden, head)
}

fn recurrent(cell: Cell, obs_dim: usize, hidden: usize, head: HeadConfig) -> RecurrentPolicy {
    RecurrentPolicyConfig {
        obs_dim,
        hidden,
        head,
    }
    .build(cell)
    .unwrap()
}

pub fn seq2seq(
    context_dim: usize,
    obs_dim: usize,
    hidden: usize,
    head: HeadConfig,
) -> Seq2SeqPolicy {
    pointer_seq2seq(context_dim, obs_dim, hidden, 0, head)
}

/// A seq2seq policy whose first `pointers` observation values are input positions.
pub fn pointer_seq2seq(
    context_dim: usize,
    obs_dim: usize,
    hidden: usize,
    pointers: usize,
    head: HeadConfig,
) -> Seq2SeqPolicy {
    attention_seq2seq(context_dim, obs_dim, hidden, pointers, false, head)
}

/// A seq2seq policy with `pointers` pointed values, attending over the encoder when `attention`.
pub fn attention_seq2seq(
    context_dim: usize,
    obs_dim: usize,
    hidden: usize,
    pointers: usize,
    attention: bool,
    head: HeadConfig,
) -> Seq2SeqPolicy {
    Seq2SeqConfig {
        context_dim,
        obs_dim,
        hidden,
        head,
        pointers,
        attention,
        embedding: None,
    }
    .build()
    .unwrap()
}

/// [`episodes`] whose first `pointers` observation values are positions in the episode's
/// input sequence, or -1 (none) about one time in four.
pub fn pointer_episodes(
    seed: u64,
    obs_dim: usize,
    lengths: &[usize],
    ctx: (usize, &[usize]),
    mask_actions: Option<usize>,
    pointers: usize,
) -> Vec<Episode<f64>> {
    let mut eps = episodes(seed, obs_dim, lengths, Some(ctx), mask_actions);
    let mut rng = StdRng::seed_from_u64(seed + 1000);
    for (b, e) in eps.iter_mut().enumerate() {
        let n = ctx.1[b];
        for mut row in e.obs.rows_mut() {
            for j in 0..pointers {
                row[j] = if rng.random_range(0.0..1.0) < 0.25 {
                    -1.0
                } else {
                    rng.random_range(0..n) as f64
                };
            }
        }
    }
    eps
}

/// An embedding of tables `t0, t1, ..` of `(rows, dim)` each.
pub fn embedding_config(tables: &[(usize, usize)]) -> EmbeddingConfig {
    EmbeddingConfig {
        tables: tables
            .iter()
            .enumerate()
            .map(|(i, &(rows, dim))| TableConfig {
                name: format!("t{i}"),
                rows,
                dim,
            })
            .collect(),
    }
}

/// [`attention_seq2seq`] whose first `tables.len()` context values are ids into `tables`.
pub fn embedding_seq2seq(
    context_dim: usize,
    obs_dim: usize,
    hidden: usize,
    pointers: usize,
    attention: bool,
    head: HeadConfig,
    tables: &[(usize, usize)],
) -> Seq2SeqPolicy {
    Seq2SeqConfig {
        context_dim,
        obs_dim,
        hidden,
        head,
        pointers,
        attention,
        embedding: Some(embedding_config(tables)),
    }
    .build()
    .unwrap()
}

/// Sets the first `rows.len()` context values of every element to random ids in
/// `0..rows[j]` (each table sees repeated ids, so that row gradients accumulate).
pub fn with_ids<F: Real>(seed: u64, eps: &mut [Episode<F>], rows: &[usize]) {
    let mut rng = StdRng::seed_from_u64(seed);
    for e in eps.iter_mut() {
        for mut el in e.context.as_mut().expect("context").rows_mut() {
            for (j, &n) in rows.iter().enumerate() {
                el[j] = F::c(rng.random_range(0..n) as f64);
            }
        }
    }
}
