//! Perturbations of training episodes, beyond the paper: the geometry as another writer might
//! have laid it out, and each symbol's appearance read from another writing of its class.
//! Evaluation reads the data as it is.

use super::instance::{ParseInstance, HEIGHT, WIDTH, X_MIN, Y_CENTRE, Y_MIN};
use crate::error::{Error, Result};
use ndarray::Array2;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// Beyond the paper: each episode reads its sentence's geometry perturbed as another writer
/// might have laid it out: the whole expression stretched by `exp(u j)` horizontally and,
/// independently, vertically, and each symbol resized by `exp(u j / 2)` about its centre and
/// moved by `u j / 2` median symbol heights along each axis (every `u` uniform in [-1, 1],
/// drawn from the episode's seed). The appearance, the gold tree and the oracle are unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometryJitter {
    pub scale: f32,
}

impl GeometryJitter {
    /// `geometry` perturbed, from `seed`.
    pub fn apply(&self, geometry: &Array2<f32>, seed: u64) -> Array2<f32> {
        let j = self.scale;
        let mut rng = StdRng::seed_from_u64(seed);
        let mut u = move || rng.random_range(-1.0f32..=1.0);
        let (sx, sy) = ((u() * j).exp(), (u() * j).exp());
        let mut out = geometry.clone();
        for mut row in out.rows_mut() {
            let (r, dx, dy) = ((u() * j / 2.0).exp(), u() * j / 2.0, u() * j / 2.0);
            let cx = row[X_MIN] + row[WIDTH] / 2.0;
            let w = row[WIDTH] * sx * r;
            row[X_MIN] = sx * cx + dx - w / 2.0;
            row[WIDTH] = w;
            let yc = sy * row[Y_CENTRE] + dy;
            let above = (row[Y_CENTRE] - row[Y_MIN]) * sy * r;
            row[Y_MIN] = yc - above;
            row[Y_CENTRE] = yc;
            row[HEIGHT] *= sy * r;
        }
        out
    }
}

/// Beyond the paper: each episode reads each symbol's appearance, with probability `p`, from
/// a symbol of the same gold class drawn from all the task's sentences (from the episode's
/// seed), as the recognizer saw another writing of it. The parser fits the training split's
/// appearance closely (with HoG beside the posteriors it fits the training writers, and loses
/// on new ones); these episodes show it the recognition errors of other writings. Geometry, the
/// gold tree and the oracle are unchanged.
#[derive(Clone, Debug)]
pub struct AppearanceResample {
    p: f32,
    /// Each sentence's gold class per token.
    classes: Vec<Vec<usize>>,
    /// Each class's symbols: (sentence, token row).
    pool: Vec<Vec<(u32, u32)>>,
}

/// Keeps the resampling's draws apart from the geometry jitter's, which use the seed as it is.
const RESAMPLE_STREAM: u64 = 0x5EED_A99E_A4A4_CE01;

impl AppearanceResample {
    /// Sentence `i`'s appearance with its symbols resampled, from `seed`.
    pub(crate) fn apply(&self, instances: &[ParseInstance], i: usize, seed: u64) -> Array2<f32> {
        let mut rng = StdRng::seed_from_u64(seed ^ RESAMPLE_STREAM);
        let mut out = instances[i].appearance.clone();
        for (t, &c) in self.classes[i].iter().enumerate() {
            if rng.random::<f32>() < self.p {
                let pool = &self.pool[c];
                let (j, r) = pool[rng.random_range(0..pool.len())];
                out.row_mut(t)
                    .assign(&instances[j as usize].appearance.row(r as usize));
            }
        }
        out
    }
}

impl AppearanceResample {
    /// Resampling with probability `p` among `instances`, whose gold classes per token
    /// `classes` gives.
    pub fn new(p: f32, instances: &[ParseInstance], classes: Vec<Vec<usize>>) -> Result<Self> {
        if !(p > 0.0 && p <= 1.0) {
            return Err(Error::invalid(format!(
                "the appearance resampling probability must be in (0, 1], got {p}"
            )));
        }
        if classes.len() != instances.len() {
            return Err(Error::invalid(format!(
                "classes for {} sentences, the task has {}",
                classes.len(),
                instances.len()
            )));
        }
        let mut pool: Vec<Vec<(u32, u32)>> = Vec::new();
        for (i, (inst, cs)) in instances.iter().zip(&classes).enumerate() {
            if cs.len() != inst.len() {
                return Err(Error::invalid(format!(
                    "{}: classes for {} tokens, the sentence has {}",
                    inst.id,
                    cs.len(),
                    inst.len()
                )));
            }
            for (t, &c) in cs.iter().enumerate() {
                if pool.len() <= c {
                    pool.resize_with(c + 1, Vec::new);
                }
                pool[c].push((i as u32, t as u32));
            }
        }
        Ok(AppearanceResample { p, classes, pool })
    }
}

/// Word dropout (Kiperwasser & Goldberg 2016, after Iyyer et al. 2015): each episode reads
/// each token's word id (the first appearance column) replaced by the unknown id 0 with
/// probability `alpha / (alpha + count)`, `count` the word's training frequency, so that the
/// unknown vector is trained on the contexts rare words occur in. Other columns (affixes,
/// shape) stay, which is what lets the parser read a word it has not seen.
#[derive(Clone, Debug)]
pub struct WordDropout {
    alpha: f32,
    /// Training frequency per word id.
    counts: Vec<u32>,
}

/// Keeps the dropout's draws apart from the jitter's and the resampling's.
const DROPOUT_STREAM: u64 = 0xD70F_0A7D_1CE5_0002;

impl WordDropout {
    pub fn new(alpha: f32, counts: Vec<u32>) -> Result<Self> {
        if !(alpha.is_finite() && alpha > 0.0) {
            return Err(Error::invalid(format!(
                "the word dropout alpha must be finite and > 0, got {alpha}"
            )));
        }
        Ok(WordDropout { alpha, counts })
    }

    /// `appearance` with word ids dropped, from `seed`.
    pub(crate) fn apply(&self, appearance: &Array2<f32>, seed: u64) -> Array2<f32> {
        let mut rng = StdRng::seed_from_u64(seed ^ DROPOUT_STREAM);
        let mut out = appearance.clone();
        for mut row in out.rows_mut() {
            let id = row[0] as usize;
            let count = self.counts.get(id).copied().unwrap_or(0) as f32;
            if id != 0 && rng.random::<f32>() < self.alpha / (self.alpha + count) {
                row[0] = 0.0;
            }
        }
        out
    }
}
