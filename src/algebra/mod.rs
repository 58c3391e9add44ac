//! Handwritten algebra data: CROHME InkML + label graphs, the layout-tree -> dependency-tree
//! conversion, rasterisation + HoG + geometry features, the synthetic handwriting generator,
//! and prepared datasets (splits, on-disk format, loading).
//!
//! The path from ink to what a parser consumes:
//! [`crohme::read_crohme`] or [`synth::generate`] -> [`InkExpression`] (strokes per symbol in
//! x-min order + gold tree) -> [`dataset::featurize`](fn@dataset::featurize) (or
//! [`dataset::from_crohme`], [`synth::synthetic_dataset`]) -> [`dataset::Dataset`] of
//! [`dataset::Expression`]s (per symbol: class, class id, HoG + geometry features; gold labelled
//! `DepTree`, writer, split), saved and loaded with [`dataset::Dataset::save`] /
//! [`dataset::Dataset::open`].
//!
//! A parser reads `Dataset::open("synthetic")` (the committed default) or a directory written
//! by `aggrevated data import-crohme`, then iterates `dataset.split(Split::Train)`; position
//! `p` of an expression is `symbols[p - 1]` and `tree.head(p)` its gold head.
//!
//! The larger modules are folders, one file per part, their public items re-exported from the
//! module itself: [`dataset`] (the types in its `mod.rs`; the on-disk format, loading,
//! featurising, splits, benchmarks, nearest-neighbour diagnostics, stats), [`synth`] (the
//! options and entry points in its `mod.rs`; the grammar, the writers, the stroke primitives,
//! the seeded draws, and the allograph data table) and [`recognize`] (the symbol recognizer's
//! config, inputs, classifier and its training, temperature, extra training data).

pub mod baseline;
pub mod convert;
pub mod crohme;
pub mod crossval;
pub mod dataset;
pub mod experiment;
pub mod features;
pub mod ink;
pub mod inkml;
pub mod lg;
pub mod recognize;
pub mod render;
pub mod show;
pub mod synth;

use crate::parsing::tree::DepTree;
use convert::BBox;
use lg::Relation;

/// One symbol with its ink.
#[derive(Clone, Debug, PartialEq)]
pub struct InkSymbol {
    /// Class, as the label graphs spell it (`COMMA` for a comma).
    pub class: String,
    /// Object id in the source (the `.lg` id for CROHME).
    pub source_id: String,
    pub trace_ids: Vec<String>,
    /// Writing-order index of its first stroke (breaks x-min ties).
    pub first_stroke: usize,
    /// Points of each stroke, Y down.
    pub strokes: Vec<Vec<[f64; 2]>>,
    pub bbox: BBox,
}

/// One expression as ink: symbols in x-min order (position `p` is `symbols[p - 1]`) and the
/// gold dependency tree over those positions.
#[derive(Clone, Debug, PartialEq)]
pub struct InkExpression {
    /// `<collection>/<name>`, as in the reference file.
    pub id: String,
    pub writer: String,
    pub latex: String,
    pub symbols: Vec<InkSymbol>,
    pub tree: DepTree,
    /// Layout-tree head position of each position (0 for its root) and its relation.
    pub layout_heads: Vec<usize>,
    pub layout_labels: Vec<String>,
    /// The layout relations used, sorted, without duplicates.
    pub relations: Vec<Relation>,
}

impl InkExpression {
    /// The reference files' `projective` flag: no two arcs between symbols cross
    /// ([`DepTree::has_crossing_arcs`]), weaker than the strict `tree.is_projective()` that
    /// arc-eager needs (5 CROHME fractions differ: an arc spans the root word).
    pub fn reference_projective(&self) -> bool {
        !self.tree.has_crossing_arcs()
    }

    /// Projective, contains `=`, and only Right/Sup/Sub layout relations: the paper's
    /// "algebra equations".
    pub fn is_algebra_equation(&self) -> bool {
        self.is_algebra_expression() && self.symbols.iter().any(|s| s.class == "=")
    }

    /// Strictly projective with only Right/Sup/Sub relations: an equation's structure, with or
    /// without `=`.
    pub fn is_algebra_expression(&self) -> bool {
        self.tree.is_projective()
            && self
                .relations
                .iter()
                .all(|r| matches!(r, Relation::Right | Relation::Sup | Relation::Sub))
    }
}

/// A progress bar on stderr, hidden when `show` is false or stderr is not a terminal.
pub(crate) fn progress_bar(len: u64, msg: &'static str, show: bool) -> indicatif::ProgressBar {
    if !show {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({elapsed})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(msg);
    bar
}
