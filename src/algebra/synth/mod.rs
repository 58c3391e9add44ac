//! Synthetic handwritten algebra equations: a grammar of equations in the style of the
//! AggreVaTeD paper's data, laid out as symbol layout trees (Right/Sup/Sub only), written by
//! procedural writers, and converted with the same rules as CROHME.
//!
//! Every symbol class has several allographs (stroke models in a unit box, y down). A writer
//! has a slant, a size, a pen width (drawn as a doubled stroke, so it survives the rasteriser's
//! fixed pixel width), jitter, elastic distortion, spacing, baseline drift and preferred
//! allographs; each symbol adds its own noise (aspect, scale, rotation, offset). Confusable
//! pairs share allographs on purpose: `1`/`l` (a plain bar), `0`/`o` (an ellipse; only the
//! aspect ratio differs, and noise overlaps it), `x`/`\times` (a cross; size and height differ),
//! `5`/`s`, `2`/`z` (each has an allograph drawn like the other). `-` and a fraction bar are one
//! class in CROHME and there are no fractions here, so that pair is not modelled.
//!
//! Coordinates are in x-height units times the writer's size, with a random origin, so the
//! featuriser's scale independence is exercised too. Everything is drawn from one seeded
//! xoshiro256++ stream: the same options give the same ink, bit for bit.
//!
//! The generator, one file per part: `grammar` (the equations, as layout trees of atoms),
//! `strokes` (the stroke primitives) and `allographs` (the data table of every class's stroke
//! models and box metrics), `writer` (the procedural writers and how they lay out and draw an
//! equation), `random` (the seeded draws). This file holds the options and the entry points.

mod allographs;
mod grammar;
mod random;
mod strokes;
mod writer;

pub use allographs::CLASSES;

use rand::SeedableRng;

use super::dataset::{featurize, split_by_writer, Dataset};
use super::features::Featurizer;
use super::InkExpression;
use crate::{Error, Result};
use grammar::{count, equation};
use random::Rng;
use writer::{draw, new_writer, write_equation, Writer};

/// What to generate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SynthOptions {
    pub equations: usize,
    pub seed: u64,
    /// Equations per writer (writers = ceil(equations / this)).
    pub per_writer: usize,
    pub min_symbols: usize,
    pub max_symbols: usize,
}

impl Default for SynthOptions {
    fn default() -> Self {
        SynthOptions {
            equations: 400,
            seed: 2017,
            per_writer: 10,
            min_symbols: 4,
            max_symbols: 22,
        }
    }
}

/// `count` drawings of one class, each by a fresh writer of the given seed stream, standing
/// alone on a baseline at scale 1: for studying how confusable the stroke models are.
pub fn sample_symbols(class: &str, count: usize, seed: u64) -> Result<Vec<Vec<Vec<[f64; 2]>>>> {
    let class: &'static str = CLASSES
        .iter()
        .find(|c| **c == class)
        .ok_or_else(|| Error::invalid(format!("the generator has no class {class:?}")))?;
    let mut rng = Rng::seed_from_u64(seed);
    Ok((0..count)
        .map(|k| {
            let w = new_writer(&mut rng, k);
            draw(&mut rng, &w, class, 0.0, 0.0, 1.0).0
        })
        .collect())
}

/// Generates `opts.equations` projective equations (`synthetic/eq0001`, ...), writer `k` writing
/// equations `k, k + W, ...`.
pub fn generate(opts: &SynthOptions, progress: bool) -> Result<Vec<InkExpression>> {
    if opts.equations == 0
        || opts.per_writer == 0
        || opts.min_symbols == 0
        || opts.min_symbols > opts.max_symbols
    {
        return Err(Error::invalid(format!(
            "invalid synthetic options {opts:?}"
        )));
    }
    let mut rng = Rng::seed_from_u64(opts.seed);
    let n_writers = opts.equations.div_ceil(opts.per_writer);
    let writers: Vec<Writer> = (0..n_writers)
        .map(|k| new_writer(&mut rng, k + 1))
        .collect();
    let bar = super::progress_bar(opts.equations as u64, "generating", progress);
    let mut out = Vec::with_capacity(opts.equations);
    for i in 0..opts.equations {
        let w = &writers[i % n_writers];
        let id = format!("synthetic/eq{:04}", i + 1);
        let e = loop {
            let eq = equation(&mut rng);
            let n = count(&eq);
            if n < opts.min_symbols || n > opts.max_symbols {
                continue;
            }
            if let Some(e) = write_equation(&mut rng, w, &eq, id.clone()) {
                break e;
            }
        };
        out.push(e);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// Generates and featurises a synthetic dataset, split by writer with the same seed.
pub fn synthetic_dataset(opts: &SynthOptions, fz: &Featurizer, progress: bool) -> Result<Dataset> {
    let ink = generate(opts, progress)?;
    let writers: Vec<&str> = ink.iter().map(|e| e.writer.as_str()).collect();
    let splits = split_by_writer(&writers, opts.seed);
    featurize(
        "synthetic",
        "synthetic",
        opts.seed,
        &ink,
        &splits,
        fz,
        progress,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equations_are_projective_algebra() {
        let opts = SynthOptions {
            equations: 60,
            seed: 7,
            ..Default::default()
        };
        let a = generate(&opts, false).unwrap();
        assert_eq!(a.len(), 60);
        for e in &a {
            assert!(
                e.is_algebra_equation() || !e.symbols.iter().any(|s| s.class == "="),
                "{}",
                e.id
            );
            assert!(e.tree.is_projective());
            assert!((4..=22).contains(&e.symbols.len()));
        }
        let b = generate(&opts, false).unwrap();
        assert_eq!(a, b);
        let c = generate(&SynthOptions { seed: 8, ..opts }, false).unwrap();
        assert_ne!(a, c);
        // Sup, Sub and brackets all occur.
        let labels: std::collections::BTreeSet<&str> = a
            .iter()
            .flat_map(|e| e.tree.labels().unwrap().iter().map(String::as_str))
            .collect();
        for l in ["Sup", "Sub", "open", "close", "arg", "juxt", "ROOT"] {
            assert!(labels.contains(l), "{l} missing from {labels:?}");
        }
    }
}
