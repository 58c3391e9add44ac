//! The timing harness (median of timed runs after a warm-up) and the seeded random inputs
//! of the right sizes: episodes, legal-action masks, advantages.

use std::time::Instant;

use ndarray::{Array2, Array3};
use rand::rngs::StdRng;
use rand::RngExt;

use super::config::BenchConfig;
use crate::nn::Episode;
use crate::Result;

/// The median of `v` (the upper one of an even count).
pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.partial_cmp(b).expect("finite timings"));
    v[v.len() / 2]
}

/// Median milliseconds of `f` over `repeats` runs after a warm-up.
pub(super) fn time_ms<T>(repeats: usize, mut f: impl FnMut() -> Result<T>) -> Result<f64> {
    f()?;
    let mut v = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let t = Instant::now();
        std::hint::black_box(f()?);
        v.push(t.elapsed().as_secs_f64() * 1e3);
    }
    Ok(median(v))
}

/// `k` seq2seq episodes: random input sequences of length `enc(rng)`, twice as many decoder
/// steps (arc-eager: 2n transitions), random legal-action masks.
pub(super) fn seq2seq_episodes(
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

/// A random `(t, a)` legal-action mask, each action legal with probability 0.7 and at least
/// one per step.
pub(super) fn legal_mask(rng: &mut StdRng, t: usize, a: usize) -> Array2<bool> {
    let mut m = Array2::from_shape_fn((t, a), |_| rng.random_range(0.0..1.0f32) < 0.7);
    for s in 0..t {
        let k = rng.random_range(0..a);
        m[[s, k]] = true;
    }
    m
}

/// Random advantages in `[0, 2)`, `(t, b, a)`.
pub(crate) fn advantages(rng: &mut StdRng, t: usize, b: usize, a: usize) -> Array3<f32> {
    Array3::from_shape_fn((t, b, a), |_| rng.random_range(0.0..2.0f32))
}
