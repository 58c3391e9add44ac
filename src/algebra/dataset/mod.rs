//! Prepared datasets: featurised expressions with gold trees, writer-disjoint splits, named
//! benchmarks, and the on-disk format.
//!
//! # On-disk format (version 1), one directory
//! - `dataset.json`: [`DatasetMeta`] (format version, name, source, split seed, render and HoG
//!   settings, feature dimension and names, class list, label list, counts) and `sha256`:
//!   the checksums of the other files below (not the images) and of the metadata itself,
//!   verified by [`Dataset::load`]; a dataset without them (prepared before) loads unchecked.
//! - `symbols.csv`: one row per symbol, expressions in order, positions 1..n in x-min order:
//!   `expression,position,class,head,label,split,writer,x_min,y_min,width,height,y_centre,source_id`
//!   (head 0 = root; the geometry columns are the features of [`super::features::geometry`]).
//! - `expressions.csv`: `expression,writer,split,symbols,projective,latex`.
//! - `features.bin`: the feature matrix, one row per symbol in `symbols.csv` order: the 8 bytes
//!   `AGVFEAT1`, rows, HoG columns and geometry columns (three u64 LE), then per row the HoG
//!   values as u8 (`q / 255`) followed by the geometry as f32 LE. HoG values lie in [0, 1]
//!   (imageproc L2-normalises each block) and are quantised to 8 bits when computed, so a
//!   loaded dataset equals the saved one bit for bit at a quarter of the size of f32.
//! - `ink.bin` (when `ink_dim` > 0): the online features of [`super::ink`], one row per
//!   symbol in the same order: the 8 bytes `AGVINK01`, rows and columns (two u64 LE), then the
//!   values as u8 (`(q - 128) / 127`, quantised when computed like HoG). Datasets prepared
//!   before these features have no file and `ink_dim` 0; they load with empty rows.
//! - `images/<expression id>.png`: the expression's symbol images side by side, grey, each
//!   `size` x `size` (ink black on white), read on demand by [`Dataset::images`].
//!
//! # Modules
//! - [`format`](mod@format): the format's version, magic numbers and 8-bit quantisation,
//!   [`Dataset::save`], the directory [`digest`] and the CoNLL-U export [`to_conllu`].
//! - [`load`]: [`Dataset::open`] and [`Dataset::load`], with their checks.
//! - [`featurize`](mod@featurize): ink expressions to a [`Dataset`] ([`featurize()`],
//!   [`symbol_features`]).
//! - [`splits`]: writer-disjoint splits and cross-validation folds.
//! - [`benchmarks`]: the named CROHME benchmarks ([`Benchmark`], [`from_crohme`]).
//! - [`nearest`]: nearest-centroid and nearest-neighbour symbol classification.
//! - [`stats`](mod@stats): the summary of `aggrevated data stats`.
//!
//! Everything public is re-exported here, so `dataset::X` names every item.

pub mod benchmarks;
pub mod featurize;
pub mod format;
pub mod load;
pub mod nearest;
pub mod splits;
pub mod stats;

pub use benchmarks::{from_crohme, Benchmark};
pub use featurize::{featurize, symbol_features, SymbolFeatures};
pub use format::{digest, to_conllu, FORMAT_VERSION};
pub use nearest::{nearest_centroid_accuracy, nearest_neighbour_accuracy};
pub use splits::{split_by_writer, writer_folds, SplitScheme};
pub use stats::{stats, RecognizerStats, SizeSummary, Stats};

use std::path::PathBuf;

use image::GrayImage;
use serde::{Deserialize, Serialize};

use super::features::{HogConfig, GEOMETRY_DIM};
use super::render::RenderOptions;
use crate::parsing::tree::DepTree;
use crate::{Error, Result};

/// The embedded default dataset (400 synthetic equations, see `data/README.md`).
pub const SYNTHETIC_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic");

/// A dataset directory, or the name `synthetic` (when no such directory exists) for the
/// embedded one.
pub fn resolve(name_or_dir: &str) -> PathBuf {
    let p = PathBuf::from(name_or_dir);
    if !p.exists() && name_or_dir == "synthetic" {
        PathBuf::from(SYNTHETIC_DIR)
    } else {
        p
    }
}

/// Which part of the data an expression belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    Train,
    Validation,
    Test,
}

impl Split {
    pub const ALL: [Split; 3] = [Split::Train, Split::Validation, Split::Test];

    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Validation => "validation",
            Split::Test => "test",
        }
    }

    pub fn from_name(s: &str) -> Option<Split> {
        Split::ALL.into_iter().find(|x| x.as_str() == s)
    }
}

/// One symbol as a parser sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Symbol {
    pub class: String,
    /// Index into [`DatasetMeta::classes`].
    pub class_id: usize,
    /// Object id in the source (the `.lg` id for CROHME).
    pub source_id: String,
    /// Normalised box: see [`GEOMETRY_NAMES`](super::features::GEOMETRY_NAMES).
    pub geometry: [f32; GEOMETRY_DIM],
    /// HoG followed by the geometry, length [`DatasetMeta::feature_dim`].
    pub features: Vec<f32>,
    /// Online pen-trajectory features ([`super::ink`]), length [`DatasetMeta::ink_dim`]: empty
    /// in datasets prepared before they existed.
    pub ink: Vec<f32>,
}

/// One expression: symbols in x-min order (position `p` is `symbols[p - 1]`), gold tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Expression {
    pub id: String,
    pub writer: String,
    pub split: Split,
    pub latex: String,
    pub symbols: Vec<Symbol>,
    /// Gold tree over positions `1..=n`, labelled with
    /// [`DEP_LABELS`](super::convert::DEP_LABELS).
    pub tree: DepTree,
}

impl Expression {
    pub fn len(&self) -> usize {
        self.symbols.len()
    }

    pub fn is_empty(&self) -> bool {
        self.symbols.is_empty()
    }

    /// Strictly projective (what arc-eager can build).
    pub fn is_projective(&self) -> bool {
        self.tree.is_projective()
    }
}

/// Everything about a dataset except the per-symbol rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetMeta {
    pub format_version: u32,
    pub name: String,
    /// Where it came from (a CROHME directory, or `synthetic`).
    pub source: String,
    /// Seed of the writer-disjoint split (and of generation, for synthetic data).
    pub seed: u64,
    /// How the splits were drawn with `seed` (absent: by writer over all expressions).
    #[serde(default, skip_serializing_if = "SplitScheme::is_default")]
    pub split_scheme: SplitScheme,
    pub image_size: u32,
    pub margin: f32,
    pub stroke_width: f32,
    pub hog: HogConfig,
    pub hog_dim: usize,
    pub feature_dim: usize,
    pub feature_names: Vec<String>,
    /// Online features per symbol, stored in `ink.bin`; 0 in datasets prepared before them.
    #[serde(default)]
    pub ink_dim: usize,
    /// Every class, sorted; `Symbol::class_id` indexes this.
    pub classes: Vec<String>,
    /// Every dependency label.
    pub labels: Vec<String>,
    pub expressions: usize,
    pub symbols: usize,
}

impl DatasetMeta {
    pub fn render_options(&self) -> RenderOptions {
        RenderOptions {
            size: self.image_size,
            margin: self.margin,
            stroke_width: self.stroke_width,
        }
    }
}

/// A prepared dataset, in memory.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub meta: DatasetMeta,
    pub expressions: Vec<Expression>,
    /// Symbol images per expression, when the dataset was built in memory.
    images: Option<Vec<Vec<GrayImage>>>,
    /// The directory it was loaded from.
    dir: Option<PathBuf>,
}

/// Split sizes in expressions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SplitSizes {
    pub train: usize,
    pub validation: usize,
    pub test: usize,
}

impl Dataset {
    pub fn split(&self, s: Split) -> impl Iterator<Item = &Expression> {
        self.expressions.iter().filter(move |e| e.split == s)
    }

    pub fn split_sizes(&self) -> SplitSizes {
        let c = |s| self.split(s).count();
        SplitSizes {
            train: c(Split::Train),
            validation: c(Split::Validation),
            test: c(Split::Test),
        }
    }

    pub fn class_id(&self, class: &str) -> Option<usize> {
        self.meta
            .classes
            .binary_search_by(|c| c.as_str().cmp(class))
            .ok()
    }

    pub fn find(&self, id: &str) -> Option<usize> {
        self.expressions.iter().position(|e| e.id == id)
    }

    /// The symbol images of expression `i`: from memory, or from the PNG of a loaded dataset.
    pub fn images(&self, i: usize) -> Result<Vec<GrayImage>> {
        if let Some(im) = &self.images {
            return Ok(im[i].clone());
        }
        self.images_of(&self.expressions[i])
    }

    /// The symbol images of `e`, one of this dataset's expressions (by identity when the
    /// images are in memory, by its id's PNG otherwise).
    pub fn images_of(&self, e: &Expression) -> Result<Vec<GrayImage>> {
        if let Some(im) = &self.images {
            let i = self
                .expressions
                .iter()
                .position(|x| std::ptr::eq(x, e))
                .ok_or_else(|| {
                    Error::invalid(format!("{}: not in dataset {}", e.id, self.meta.name))
                })?;
            return Ok(im[i].clone());
        }
        let dir = self
            .dir
            .as_ref()
            .ok_or_else(|| Error::invalid("dataset has no images"))?;
        let path = dir.join("images").join(format!("{}.png", e.id));
        let strip = image::open(&path)
            .map_err(|err| Error::invalid(format!("{}: {err}", path.display())))?
            .into_luma8();
        let s = self.meta.image_size;
        if strip.height() != s || strip.width() != s * e.symbols.len() as u32 {
            return Err(Error::invalid(format!(
                "{}: {}x{} pixels, expected {}x{s} for {} symbols",
                path.display(),
                strip.width(),
                strip.height(),
                s * e.symbols.len() as u32,
                e.symbols.len()
            )));
        }
        Ok((0..e.symbols.len() as u32)
            .map(|k| image::imageops::crop_imm(&strip, k * s, 0, s, s).to_image())
            .collect())
    }
}
