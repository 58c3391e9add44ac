//! Prepared datasets: featurised expressions with gold trees, writer-disjoint splits, named
//! benchmarks, and the on-disk format.
//!
//! # On-disk format (version 1), one directory
//! - `dataset.json`: [`DatasetMeta`] (format version, name, source, split seed, render and HoG
//!   settings, feature dimension and names, class list, label list, counts).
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

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use image::GrayImage;
use rand::rngs::Xoshiro256PlusPlus;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::convert::DEP_LABELS;
use super::features::{geometry, Featurizer, HogConfig, GEOMETRY_DIM, GEOMETRY_NAMES};
use super::ink::{self, ink_features, INK_DIM};
use super::render::RenderOptions;
use super::InkExpression;
use crate::parsing::tree::DepTree;
use crate::{Error, Result};

pub const FORMAT_VERSION: u32 = 1;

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
const FEATURE_MAGIC: &[u8; 8] = b"AGVFEAT1";
const INK_MAGIC: &[u8; 8] = b"AGVINK01";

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
    /// Normalised box: see [`GEOMETRY_NAMES`].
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
    /// Gold tree over positions `1..=n`, labelled with [`DEP_LABELS`].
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

/// Named benchmarks over a CROHME import.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Benchmark {
    /// Every expression that was read.
    CrohmeAll,
    /// Strictly projective, contains `=`, only Right/Sup/Sub (the paper's algebra equations).
    CrohmeEquations,
    /// Projective as the reference files count it (no crossing arcs): 1578 expressions. The 5
    /// whose tree is not strictly projective are lifted for the oracle by the parsing task and
    /// scored against their original trees.
    CrohmeProjective,
    /// crohme-equations with more training data: its validation and test splits unchanged
    /// (same writers, same expressions), its training split plus every other strictly
    /// projective Right/Sup/Sub expression (no `=`) whose writer is not in validation or test.
    CrohmeAlgebra,
}

impl Benchmark {
    pub const ALL: [Benchmark; 4] = [
        Benchmark::CrohmeAll,
        Benchmark::CrohmeEquations,
        Benchmark::CrohmeProjective,
        Benchmark::CrohmeAlgebra,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Benchmark::CrohmeAll => "crohme-all",
            Benchmark::CrohmeEquations => "crohme-equations",
            Benchmark::CrohmeProjective => "crohme-projective",
            Benchmark::CrohmeAlgebra => "crohme-algebra",
        }
    }

    pub fn from_name(s: &str) -> Result<Benchmark> {
        Benchmark::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| {
                Error::invalid(format!(
                "unknown benchmark {s:?}; known: crohme-all, crohme-equations, crohme-projective, \
                 crohme-algebra"
            ))
            })
    }

    pub fn selects(self, e: &InkExpression) -> bool {
        match self {
            Benchmark::CrohmeAll => true,
            Benchmark::CrohmeEquations => e.is_algebra_equation(),
            Benchmark::CrohmeProjective => e.reference_projective(),
            Benchmark::CrohmeAlgebra => e.is_algebra_expression(),
        }
    }
}

/// The items of each writer (indices into `writers`), the writers in a seeded shuffle of
/// their sorted order.
fn shuffled_writer_groups(writers: &[&str], seed: u64) -> Vec<Vec<usize>> {
    let mut by_writer: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, w) in writers.iter().enumerate() {
        by_writer.entry(w).or_default().push(i);
    }
    let mut groups: Vec<Vec<usize>> = by_writer.into_values().collect();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    groups.shuffle(&mut rng);
    groups
}

/// Writer-disjoint split of items with these writers, about 80/10/10 of the items.
/// Writers are shuffled with the seed; each in turn joins the split furthest below its target
/// share (relative to the target; ties to train, then validation).
pub fn split_by_writer(writers: &[&str], seed: u64) -> Vec<Split> {
    let groups = shuffled_writer_groups(writers, seed);
    let n = writers.len() as f64;
    let target = [0.8 * n, 0.1 * n, 0.1 * n];
    let mut have = [0usize; 3];
    let mut out = vec![Split::Train; writers.len()];
    for g in groups {
        let k = (0..3)
            .max_by(|&a, &b| {
                let da = (target[a] - have[a] as f64) / target[a];
                let db = (target[b] - have[b] as f64) / target[b];
                da.total_cmp(&db).then(b.cmp(&a))
            })
            .unwrap();
        have[k] += g.len();
        for i in g {
            out[i] = Split::ALL[k];
        }
    }
    out
}

/// Writer-disjoint folds for cross-validation: the fold (`0..k`) of each item, folds about
/// equal in items. Writers are shuffled with the seed, then taken largest first (a stable
/// sort, so the shuffle breaks ties); each joins the fold with the fewest items so far (ties to
/// the lower fold).
pub fn writer_folds(writers: &[&str], k: usize, seed: u64) -> Vec<usize> {
    let mut groups = shuffled_writer_groups(writers, seed);
    groups.sort_by_key(|g| std::cmp::Reverse(g.len()));
    let mut have = vec![0usize; k];
    let mut out = vec![0; writers.len()];
    for g in groups {
        let f = (0..k).min_by_key(|&f| (have[f], f)).expect("k > 0");
        have[f] += g.len();
        for i in g {
            out[i] = f;
        }
    }
    out
}

/// 8-bit HoG storage: the value a HoG entry has in memory and on disk.
fn quantize(v: f32) -> u8 {
    (v.clamp(0.0, 1.0) * 255.0).round() as u8
}

fn dequantize(q: u8) -> f32 {
    q as f32 / 255.0
}

/// Featurises ink expressions (in the given order) into a dataset; `splits[i]` is the split of
/// `expressions[i]`.
/// One symbol's features as a prepared dataset stores them.
pub struct SymbolFeatures {
    /// HoG (at the stored 8-bit precision) followed by the geometry.
    pub features: Vec<f32>,
    pub geometry: [f32; GEOMETRY_DIM],
    /// Online features, at their stored 8-bit precision.
    pub ink: Vec<f32>,
    pub image: GrayImage,
}

/// The features of one expression's symbols, from their strokes and boxes.
pub fn symbol_features(
    fz: &Featurizer,
    strokes: &[&[Vec<[f64; 2]>]],
    boxes: &[super::convert::BBox],
) -> Result<Vec<SymbolFeatures>> {
    let geo = geometry(boxes);
    strokes
        .iter()
        .zip(geo)
        .map(|(s, g)| {
            let img = fz.render(s);
            let mut features: Vec<f32> = fz
                .hog(&img)?
                .into_iter()
                .map(|v| dequantize(quantize(v)))
                .collect();
            features.extend_from_slice(&g);
            let ink = ink_features(s)
                .into_iter()
                .map(|v| ink::dequantize(ink::quantize(v)))
                .collect();
            Ok(SymbolFeatures {
                features,
                geometry: g,
                ink,
                image: img,
            })
        })
        .collect()
}

pub fn featurize(
    name: &str,
    source: &str,
    seed: u64,
    expressions: &[InkExpression],
    splits: &[Split],
    fz: &Featurizer,
    progress: bool,
) -> Result<Dataset> {
    assert_eq!(expressions.len(), splits.len(), "one split per expression");
    let classes: Vec<String> = expressions
        .iter()
        .flat_map(|e| e.symbols.iter().map(|s| s.class.clone()))
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let class_index: HashMap<&str, usize> = classes
        .iter()
        .enumerate()
        .map(|(i, c)| (c.as_str(), i))
        .collect();
    let bar = super::progress_bar(expressions.len() as u64, "rendering + HoG", progress);
    let mut out = Vec::with_capacity(expressions.len());
    let mut images = Vec::with_capacity(expressions.len());
    for (e, &split) in expressions.iter().zip(splits) {
        let strokes: Vec<&[Vec<[f64; 2]>]> =
            e.symbols.iter().map(|s| s.strokes.as_slice()).collect();
        let boxes: Vec<_> = e.symbols.iter().map(|s| s.bbox).collect();
        let featured = symbol_features(fz, &strokes, &boxes)?;
        let mut symbols = Vec::with_capacity(e.symbols.len());
        let mut imgs = Vec::with_capacity(e.symbols.len());
        for (s, f) in e.symbols.iter().zip(featured) {
            symbols.push(Symbol {
                class: s.class.clone(),
                class_id: class_index[s.class.as_str()],
                source_id: s.source_id.clone(),
                geometry: f.geometry,
                features: f.features,
                ink: f.ink,
            });
            imgs.push(f.image);
        }
        out.push(Expression {
            id: e.id.clone(),
            writer: e.writer.clone(),
            split,
            latex: e.latex.clone(),
            symbols,
            tree: e.tree.clone(),
        });
        images.push(imgs);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let mut feature_names: Vec<String> = (0..fz.hog_dim()).map(|i| format!("hog{i}")).collect();
    feature_names.extend(GEOMETRY_NAMES.iter().map(|s| s.to_string()));
    let meta = DatasetMeta {
        format_version: FORMAT_VERSION,
        name: name.to_string(),
        source: source.to_string(),
        seed,
        image_size: fz.render.size,
        margin: fz.render.margin,
        stroke_width: fz.render.stroke_width,
        hog: fz.hog,
        hog_dim: fz.hog_dim(),
        feature_dim: fz.dim(),
        feature_names,
        ink_dim: INK_DIM,
        classes,
        labels: DEP_LABELS.iter().map(|s| s.to_string()).collect(),
        expressions: out.len(),
        symbols: out.iter().map(|e| e.symbols.len()).sum(),
    };
    Ok(Dataset {
        meta,
        expressions: out,
        images: Some(images),
        dir: None,
    })
}

/// A named benchmark over a CROHME import, split by writer with `seed`.
pub fn from_crohme(
    imp: &super::crohme::CrohmeImport,
    benchmark: Benchmark,
    source: &str,
    seed: u64,
    fz: &Featurizer,
    progress: bool,
) -> Result<Dataset> {
    let chosen: Vec<InkExpression> = imp
        .expressions
        .iter()
        .filter(|e| benchmark.selects(e))
        .cloned()
        .collect();
    if chosen.is_empty() {
        return Err(Error::invalid(format!(
            "benchmark {} selects no expression",
            benchmark.name()
        )));
    }
    let (chosen, splits) = match benchmark {
        Benchmark::CrohmeAlgebra => equations_split_plus_training(chosen, seed),
        _ => {
            let writers: Vec<&str> = chosen.iter().map(|e| e.writer.as_str()).collect();
            let splits = split_by_writer(&writers, seed);
            (chosen, splits)
        }
    };
    featurize(
        benchmark.name(),
        source,
        seed,
        &chosen,
        &splits,
        fz,
        progress,
    )
}

/// crohme-algebra's split: the equations split exactly as crohme-equations splits them, the
/// other expressions into training unless their writer has validation or test equations (those
/// are dropped, so that validation and test stay writer-disjoint from training).
fn equations_split_plus_training(
    chosen: Vec<InkExpression>,
    seed: u64,
) -> (Vec<InkExpression>, Vec<Split>) {
    let (equations, others): (Vec<_>, Vec<_>) =
        chosen.into_iter().partition(|e| e.is_algebra_equation());
    let writers: Vec<&str> = equations.iter().map(|e| e.writer.as_str()).collect();
    let mut splits = split_by_writer(&writers, seed);
    let held_out: BTreeSet<String> = equations
        .iter()
        .zip(&splits)
        .filter(|(_, s)| **s != Split::Train)
        .map(|(e, _)| e.writer.clone())
        .collect();
    let mut out = equations;
    for e in others {
        if !held_out.contains(&e.writer) {
            out.push(e);
            splits.push(Split::Train);
        }
    }
    (out, splits)
}

/// The `N` u64 LE words after `magic` at the start of a binary matrix file, `None` when the
/// magic differs or the file is shorter.
fn header<const N: usize>(bytes: &[u8], magic: &[u8; 8]) -> Option<[usize; N]> {
    if bytes.len() < 8 + 8 * N || &bytes[..8] != magic {
        return None;
    }
    Some(std::array::from_fn(|k| {
        u64::from_le_bytes(bytes[8 + 8 * k..16 + 8 * k].try_into().unwrap()) as usize
    }))
}

/// The online feature rows of `ink.bin`, dequantised (none when `meta.ink_dim` is 0).
fn read_ink(dir: &Path, meta: &DatasetMeta) -> Result<Vec<f32>> {
    if meta.ink_dim == 0 {
        return Ok(Vec::new());
    }
    let path = dir.join("ink.bin");
    let bytes = std::fs::read(&path).map_err(write_err(&path))?;
    let Some([rows, cols]) = header::<2>(&bytes, INK_MAGIC) else {
        return Err(Error::parse(
            path.display(),
            0,
            "not an online feature matrix (bad magic)",
        ));
    };
    if rows != meta.symbols
        || cols != meta.ink_dim
        || Some(bytes.len()) != rows.checked_mul(cols).map(|b| b + 24)
    {
        return Err(Error::parse(
            path.display(),
            0,
            format!(
                "{rows} rows of {cols} values in {} bytes; dataset.json says {} rows of {}",
                bytes.len(),
                meta.symbols,
                meta.ink_dim
            ),
        ));
    }
    Ok(bytes[24..].iter().map(|&q| ink::dequantize(q)).collect())
}

/// Nearest-centroid symbol classification: centroids of each class over the train split,
/// accuracy on `eval`. `hog_only` leaves the geometry columns out. Returns (accuracy, symbols
/// evaluated); a diagnostic of how hard recognition is on a dataset.
pub fn nearest_centroid_accuracy(ds: &Dataset, eval: Split, hog_only: bool) -> (f64, usize) {
    let dim = if hog_only {
        ds.meta.hog_dim
    } else {
        ds.meta.feature_dim
    };
    let k = ds.meta.classes.len();
    let mut sum = vec![0f64; k * dim];
    let mut count = vec![0usize; k];
    for s in ds.split(Split::Train).flat_map(|e| &e.symbols) {
        count[s.class_id] += 1;
        for (a, &v) in sum[s.class_id * dim..(s.class_id + 1) * dim]
            .iter_mut()
            .zip(&s.features[..dim])
        {
            *a += v as f64;
        }
    }
    for c in 0..k {
        if count[c] > 0 {
            sum[c * dim..(c + 1) * dim]
                .iter_mut()
                .for_each(|a| *a /= count[c] as f64);
        }
    }
    let (mut right, mut n) = (0usize, 0usize);
    for s in ds.split(eval).flat_map(|e| &e.symbols) {
        let best = (0..k)
            .filter(|&c| count[c] > 0)
            .map(|c| {
                let d: f64 = sum[c * dim..(c + 1) * dim]
                    .iter()
                    .zip(&s.features[..dim])
                    .map(|(m, &v)| (m - v as f64).powi(2))
                    .sum();
                (d, c)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        n += 1;
        right += usize::from(best.map(|b| b.1) == Some(s.class_id));
    }
    (if n == 0 { 0.0 } else { right as f64 / n as f64 }, n)
}

/// The symbol trees as CoNLL-U: FORM = symbol class, HEAD, DEPREL; comments `# sent_id` (the
/// CoNLL-U key, as `parse` writes it), `# latex`, `# writer`, `# split` per expression.
pub fn to_conllu(ds: &Dataset) -> String {
    let mut s = String::new();
    for e in &ds.expressions {
        s.push_str(&format!("# sent_id = {}\n", e.id));
        s.push_str(&format!("# latex = {}\n", e.latex.replace('\n', " ")));
        s.push_str(&format!(
            "# writer = {}\n# split = {}\n",
            e.writer,
            e.split.as_str()
        ));
        for (k, sym) in e.symbols.iter().enumerate() {
            let d = k + 1;
            s.push_str(&format!(
                "{d}\t{}\t_\t_\t_\t_\t{}\t{}\t_\t_\n",
                sym.class,
                e.tree.head(d),
                e.tree.label(d).unwrap_or("_")
            ));
        }
        s.push('\n');
    }
    s
}

/// Summary of a dataset (`aggrevated data stats`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Stats {
    pub name: String,
    pub expressions: usize,
    pub symbols: usize,
    pub classes: usize,
    pub projective: usize,
    pub splits: SplitSizes,
    pub symbols_per_expression: SizeSummary,
    pub feature_dim: usize,
    /// Gold arcs per dependency label.
    pub labels: BTreeMap<String, usize>,
    /// Nearest-centroid symbol classification on HoG, train centroids, test accuracy.
    pub nearest_centroid_test_accuracy: f64,
    /// The parser's symbol recognizer trained on the training split, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recognizer: Option<RecognizerStats>,
}

/// Accuracy of `recognize::SymbolClassifier` (default settings) trained on the training split.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RecognizerStats {
    pub validation: f64,
    pub test: f64,
    pub seconds: f64,
    /// The most frequent (gold class, predicted class, count) errors on validation.
    pub confusions: Vec<(String, String, usize)>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SizeSummary {
    pub min: usize,
    pub median: usize,
    pub mean: f64,
    pub max: usize,
}

pub fn stats(ds: &Dataset) -> Stats {
    let mut sizes: Vec<usize> = ds.expressions.iter().map(|e| e.len()).collect();
    sizes.sort();
    let n = sizes.len();
    let classes: BTreeSet<&str> = ds
        .expressions
        .iter()
        .flat_map(|e| e.symbols.iter().map(|s| s.class.as_str()))
        .collect();
    Stats {
        name: ds.meta.name.clone(),
        expressions: n,
        symbols: sizes.iter().sum(),
        classes: classes.len(),
        projective: ds.expressions.iter().filter(|e| e.is_projective()).count(),
        splits: ds.split_sizes(),
        symbols_per_expression: SizeSummary {
            min: sizes.first().copied().unwrap_or(0),
            median: if n == 0 { 0 } else { sizes[n / 2] },
            mean: if n == 0 {
                0.0
            } else {
                sizes.iter().sum::<usize>() as f64 / n as f64
            },
            max: sizes.last().copied().unwrap_or(0),
        },
        feature_dim: ds.meta.feature_dim,
        labels: {
            let mut m = BTreeMap::new();
            for e in &ds.expressions {
                for l in e.tree.labels().unwrap_or(&[]) {
                    *m.entry(l.clone()).or_insert(0) += 1;
                }
            }
            m
        },
        nearest_centroid_test_accuracy: nearest_centroid_accuracy(ds, Split::Test, true).0,
        recognizer: None,
    }
}

/// SHA-256 over every file under `dir` (relative path, NUL, length, contents; sorted by path):
/// the identity of a prepared dataset on disk.
pub fn digest(dir: &Path) -> Result<String> {
    use sha2::{Digest, Sha256};
    fn walk(root: &Path, d: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        for e in std::fs::read_dir(d).map_err(|e| Error::io(d, e))? {
            let p = e.map_err(|e| Error::io(d, e))?.path();
            if p.is_dir() {
                walk(root, &p, out)?;
            } else {
                out.push(p.strip_prefix(root).unwrap().to_path_buf());
            }
        }
        Ok(())
    }
    let mut files = Vec::new();
    walk(dir, dir, &mut files)?;
    files.sort();
    let mut h = Sha256::new();
    for f in files {
        let bytes = std::fs::read(dir.join(&f)).map_err(|e| Error::io(&dir.join(&f), e))?;
        h.update(f.to_string_lossy().replace('\\', "/").as_bytes());
        h.update([0u8]);
        h.update((bytes.len() as u64).to_le_bytes());
        h.update(&bytes);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// 1-nearest-neighbour symbol classification (squared Euclidean on HoG, train split as the
/// memory), accuracy on `eval`; a stronger companion of [`nearest_centroid_accuracy`].
pub fn nearest_neighbour_accuracy(ds: &Dataset, eval: Split) -> (f64, usize) {
    let dim = ds.meta.hog_dim;
    let train: Vec<&Symbol> = ds.split(Split::Train).flat_map(|e| &e.symbols).collect();
    let (mut right, mut n) = (0usize, 0usize);
    for s in ds.split(eval).flat_map(|e| &e.symbols) {
        let best = train
            .iter()
            .map(|t| {
                let d: f32 = t.features[..dim]
                    .iter()
                    .zip(&s.features[..dim])
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                (d, t.class_id)
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        n += 1;
        right += usize::from(best.map(|b| b.1) == Some(s.class_id));
    }
    (if n == 0 { 0.0 } else { right as f64 / n as f64 }, n)
}

/// Split sizes in expressions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SplitSizes {
    pub train: usize,
    pub validation: usize,
    pub test: usize,
}

fn write_png(img: &GrayImage, path: &Path) -> Result<()> {
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    use image::ImageEncoder;
    let mut buf = Vec::new();
    PngEncoder::new_with_quality(&mut buf, CompressionType::Best, FilterType::Adaptive)
        .write_image(
            img.as_raw(),
            img.width(),
            img.height(),
            image::ExtendedColorType::L8,
        )
        .map_err(|e| Error::invalid(format!("{}: {e}", path.display())))?;
    std::fs::write(path, buf).map_err(|e| Error::io(path, e))
}

fn write_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |e| Error::io(path, e)
}

fn csv_err(path: &Path, e: csv::Error) -> Error {
    let line = e.position().map_or(0, |p| p.line() as usize);
    Error::parse(path.display(), line, e.to_string())
}

impl Dataset {
    pub fn split(&self, s: Split) -> impl Iterator<Item = &Expression> {
        self.expressions.iter().filter(move |e| e.split == s)
    }

    /// The dataset re-split for fold `fold` of a `folds`-fold writer cross-validation
    /// ([`writer_folds`] over every expression, from `seed`): that fold is the test split, the
    /// next one (cyclically) validation, the rest train. Over the folds every expression is
    /// tested once, by a parser that never saw its writer.
    pub fn cross_validation_fold(&self, folds: usize, fold: usize, seed: u64) -> Result<Dataset> {
        let writers: Vec<&str> = self.expressions.iter().map(|e| e.writer.as_str()).collect();
        let distinct = writers.iter().collect::<BTreeSet<_>>().len();
        if folds < 3 || folds > distinct {
            return Err(Error::invalid(format!(
                "dataset {}: {folds} cross-validation folds: need at least 3 and at most its {distinct} writers",
                self.meta.name
            )));
        }
        if fold >= folds {
            return Err(Error::invalid(format!(
                "fold {fold} of {folds}: folds are numbered 0 to {}",
                folds - 1
            )));
        }
        let of = writer_folds(&writers, folds, seed);
        let mut ds = self.clone();
        for (e, f) in ds.expressions.iter_mut().zip(of) {
            e.split = if f == fold {
                Split::Test
            } else if f == (fold + 1) % folds {
                Split::Validation
            } else {
                Split::Train
            };
        }
        Ok(ds)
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
        let dir = self
            .dir
            .as_ref()
            .ok_or_else(|| Error::invalid("dataset has no images"))?;
        let e = &self.expressions[i];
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

    /// Writes the dataset into `dir` (created if needed) in the format of the module docs.
    pub fn save(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(write_err(dir))?;
        let meta_path = dir.join("dataset.json");
        let json =
            serde_json::to_string_pretty(&self.meta).map_err(|e| Error::invalid(e.to_string()))?;
        std::fs::write(&meta_path, json + "\n").map_err(write_err(&meta_path))?;

        let sym_path = dir.join("symbols.csv");
        let mut w = csv::Writer::from_path(&sym_path).map_err(|e| csv_err(&sym_path, e))?;
        let mut header = vec![
            "expression",
            "position",
            "class",
            "head",
            "label",
            "split",
            "writer",
        ];
        header.extend(GEOMETRY_NAMES);
        header.push("source_id");
        w.write_record(&header).map_err(|e| csv_err(&sym_path, e))?;
        for e in &self.expressions {
            for (k, s) in e.symbols.iter().enumerate() {
                let d = k + 1;
                let mut rec = vec![
                    e.id.clone(),
                    d.to_string(),
                    s.class.clone(),
                    e.tree.head(d).to_string(),
                    e.tree.label(d).unwrap_or("").to_string(),
                    e.split.as_str().to_string(),
                    e.writer.clone(),
                ];
                rec.extend(s.geometry.iter().map(|g| g.to_string()));
                rec.push(s.source_id.clone());
                w.write_record(&rec).map_err(|e| csv_err(&sym_path, e))?;
            }
        }
        w.flush().map_err(write_err(&sym_path))?;

        let ex_path = dir.join("expressions.csv");
        let mut w = csv::Writer::from_path(&ex_path).map_err(|e| csv_err(&ex_path, e))?;
        w.write_record([
            "expression",
            "writer",
            "split",
            "symbols",
            "projective",
            "latex",
        ])
        .map_err(|e| csv_err(&ex_path, e))?;
        for e in &self.expressions {
            w.write_record([
                e.id.as_str(),
                e.writer.as_str(),
                e.split.as_str(),
                &e.symbols.len().to_string(),
                if e.is_projective() { "1" } else { "0" },
                e.latex.as_str(),
            ])
            .map_err(|e| csv_err(&ex_path, e))?;
        }
        w.flush().map_err(write_err(&ex_path))?;

        let f_path = dir.join("features.bin");
        let (hd, gd) = (self.meta.hog_dim, self.meta.feature_dim - self.meta.hog_dim);
        let mut buf = Vec::with_capacity(32 + self.meta.symbols * (hd + 4 * gd));
        buf.extend_from_slice(FEATURE_MAGIC);
        for v in [self.meta.symbols, hd, gd] {
            buf.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for s in self.expressions.iter().flat_map(|e| &e.symbols) {
            buf.extend(s.features[..hd].iter().map(|&v| quantize(v)));
            for &v in &s.features[hd..] {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
        let mut f = std::fs::File::create(&f_path).map_err(write_err(&f_path))?;
        f.write_all(&buf).map_err(write_err(&f_path))?;

        if self.meta.ink_dim > 0 {
            let path = dir.join("ink.bin");
            let mut buf = Vec::with_capacity(24 + self.meta.symbols * self.meta.ink_dim);
            buf.extend_from_slice(INK_MAGIC);
            for v in [self.meta.symbols, self.meta.ink_dim] {
                buf.extend_from_slice(&(v as u64).to_le_bytes());
            }
            for s in self.expressions.iter().flat_map(|e| &e.symbols) {
                if s.ink.len() != self.meta.ink_dim {
                    return Err(Error::invalid(format!(
                        "{}: a symbol has {} online features, the dataset {}",
                        path.display(),
                        s.ink.len(),
                        self.meta.ink_dim
                    )));
                }
                buf.extend(s.ink.iter().map(|&v| ink::quantize(v)));
            }
            std::fs::write(&path, &buf).map_err(write_err(&path))?;
        }

        let size = self.meta.image_size;
        for i in 0..self.expressions.len() {
            let imgs = self.images(i)?;
            let mut strip = GrayImage::new(size * imgs.len() as u32, size);
            for (k, im) in imgs.iter().enumerate() {
                image::imageops::replace(&mut strip, im, (k as u32 * size) as i64, 0);
            }
            let path = dir
                .join("images")
                .join(format!("{}.png", self.expressions[i].id));
            let parent = path.parent().unwrap();
            std::fs::create_dir_all(parent).map_err(write_err(parent))?;
            write_png(&strip, &path)?;
        }
        Ok(())
    }

    /// Loads the dataset named by [`resolve`].
    pub fn open(name_or_dir: &str) -> Result<Dataset> {
        Dataset::load(&resolve(name_or_dir))
    }

    /// Loads a dataset saved by [`Dataset::save`]. Images stay on disk until [`Dataset::images`].
    pub fn load(dir: &Path) -> Result<Dataset> {
        let meta_path = dir.join("dataset.json");
        let text = std::fs::read_to_string(&meta_path).map_err(write_err(&meta_path))?;
        let meta: DatasetMeta = serde_json::from_str(&text)
            .map_err(|e| Error::parse(meta_path.display(), e.line(), e.to_string()))?;
        if meta.format_version != FORMAT_VERSION {
            return Err(Error::parse(
                meta_path.display(),
                1,
                format!(
                    "format version {}, this build reads {FORMAT_VERSION}",
                    meta.format_version
                ),
            ));
        }
        let class_index: HashMap<&str, usize> = meta
            .classes
            .iter()
            .enumerate()
            .map(|(i, c)| (c.as_str(), i))
            .collect();

        // Expressions.
        let ex_path = dir.join("expressions.csv");
        let mut r = csv::Reader::from_path(&ex_path).map_err(|e| csv_err(&ex_path, e))?;
        let mut heads_of: Vec<(Vec<usize>, Vec<String>, usize)> = Vec::new();
        let mut expressions: Vec<Expression> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for rec in r.records() {
            let rec = rec.map_err(|e| csv_err(&ex_path, e))?;
            let line = rec.position().map_or(0, |p| p.line() as usize);
            if rec.len() != 6 {
                return Err(Error::parse(
                    ex_path.display(),
                    line,
                    format!("{} fields, expected 6", rec.len()),
                ));
            }
            let split = Split::from_name(&rec[2]).ok_or_else(|| {
                Error::parse(
                    ex_path.display(),
                    line,
                    format!("unknown split {:?}", &rec[2]),
                )
            })?;
            index.insert(rec[0].to_string(), expressions.len());
            expressions.push(Expression {
                id: rec[0].to_string(),
                writer: rec[1].to_string(),
                split,
                latex: rec[5].to_string(),
                symbols: Vec::new(),
                tree: DepTree::new(vec![0], None).expect("placeholder tree of one token"),
            });
            heads_of.push((Vec::new(), Vec::new(), 0));
        }

        // Features.
        let f_path = dir.join("features.bin");
        let mut bytes = Vec::new();
        std::fs::File::open(&f_path)
            .and_then(|mut f| f.read_to_end(&mut bytes))
            .map_err(write_err(&f_path))?;
        let Some([rows, hd, gd]) = header::<3>(&bytes, FEATURE_MAGIC) else {
            return Err(Error::parse(
                f_path.display(),
                0,
                "not a feature matrix (bad magic)",
            ));
        };
        let row_bytes = hd.saturating_add(gd.saturating_mul(4));
        if rows != meta.symbols
            || hd != meta.hog_dim
            || hd + gd != meta.feature_dim
            || Some(bytes.len()) != rows.checked_mul(row_bytes).map(|b| b + 32)
        {
            return Err(Error::parse(
                f_path.display(),
                0,
                format!(
                    "{rows} rows of {hd} HoG + {gd} geometry values in {} bytes; dataset.json says {} rows of {} + {}",
                    bytes.len(),
                    meta.symbols,
                    meta.hog_dim,
                    meta.feature_dim - meta.hog_dim
                ),
            ));
        }
        let cols = hd + gd;
        let mut values: Vec<f32> = Vec::with_capacity(rows * cols);
        for row in bytes[32..].chunks_exact(row_bytes) {
            values.extend(row[..hd].iter().map(|&q| dequantize(q)));
            values.extend(
                row[hd..]
                    .chunks_exact(4)
                    .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])),
            );
        }

        let ink_values = read_ink(dir, &meta)?;
        let ink_dim = meta.ink_dim;

        // Symbols.
        let sym_path = dir.join("symbols.csv");
        let mut r = csv::Reader::from_path(&sym_path).map_err(|e| csv_err(&sym_path, e))?;
        let mut row = 0usize;
        let perr = |line: usize, m: String| Error::parse(sym_path.display(), line, m);
        for rec in r.records() {
            let rec = rec.map_err(|e| csv_err(&sym_path, e))?;
            let line = rec.position().map_or(0, |p| p.line() as usize);
            if rec.len() != 8 + GEOMETRY_DIM {
                return Err(perr(
                    line,
                    format!("{} fields, expected {}", rec.len(), 8 + GEOMETRY_DIM),
                ));
            }
            let &ei = index.get(&rec[0]).ok_or_else(|| {
                perr(
                    line,
                    format!("expression {:?} is not in expressions.csv", &rec[0]),
                )
            })?;
            let e = &mut expressions[ei];
            let num = |k: usize| -> Result<usize> {
                rec[k].parse().map_err(|_| {
                    perr(
                        line,
                        format!("column {}: {:?} is not a number", k + 1, &rec[k]),
                    )
                })
            };
            if num(1)? != e.symbols.len() + 1 {
                return Err(perr(line, format!("position {} out of order", &rec[1])));
            }
            let class_id = *class_index
                .get(&rec[2])
                .ok_or_else(|| perr(line, format!("class {:?} not in dataset.json", &rec[2])))?;
            if row >= rows {
                return Err(perr(line, "more symbols than feature rows".into()));
            }
            let mut geometry = [0f32; GEOMETRY_DIM];
            for (k, g) in geometry.iter_mut().enumerate() {
                *g = rec[7 + k].parse().map_err(|_| {
                    perr(line, format!("geometry {:?} is not a number", &rec[7 + k]))
                })?;
            }
            if heads_of[ei].2 == 0 {
                heads_of[ei].2 = line;
            }
            heads_of[ei].0.push(num(3)?);
            heads_of[ei].1.push(rec[4].to_string());
            e.symbols.push(Symbol {
                class: rec[2].to_string(),
                class_id,
                source_id: rec[7 + GEOMETRY_DIM].to_string(),
                geometry,
                features: values[row * cols..(row + 1) * cols].to_vec(),
                ink: ink_values[row * ink_dim..(row + 1) * ink_dim].to_vec(),
            });
            row += 1;
        }
        if row != rows {
            return Err(perr(
                0,
                format!("{row} symbols, feature matrix has {rows} rows"),
            ));
        }
        for (e, (heads, labels, line)) in expressions.iter_mut().zip(heads_of) {
            if heads.is_empty() {
                return Err(Error::parse(
                    ex_path.display(),
                    0,
                    format!("expression {} has no symbols in symbols.csv", e.id),
                ));
            }
            e.tree = DepTree::new(heads, Some(labels)).map_err(|t| {
                Error::parse(
                    sym_path.display(),
                    line,
                    format!("expression {}: {t}", e.id),
                )
            })?;
        }
        Ok(Dataset {
            meta,
            expressions,
            images: None,
            dir: Some(dir.to_path_buf()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small(dir: &Path) -> Dataset {
        let opts = super::super::synth::SynthOptions {
            equations: 6,
            seed: 4,
            per_writer: 2,
            ..Default::default()
        };
        let ds =
            super::super::synth::synthetic_dataset(&opts, &Featurizer::default(), false).unwrap();
        ds.save(dir).unwrap();
        ds
    }

    #[test]
    fn corrupt_files_give_clear_errors() {
        let dir = std::env::temp_dir().join(format!("aggrevated-corrupt-{}", std::process::id()));
        let ds = small(&dir);
        let back = Dataset::load(&dir).unwrap();
        assert_eq!(back.expressions, ds.expressions);
        assert_eq!(back.images(1).unwrap(), ds.images(1).unwrap());
        let sym = std::fs::read_to_string(dir.join("symbols.csv")).unwrap();
        let feats = std::fs::read(dir.join("features.bin")).unwrap();

        // A head that makes a cycle: symbols.csv line of the expression.
        let mut lines: Vec<String> = sym.lines().map(str::to_string).collect();
        let f: Vec<&str> = lines[1].split(',').collect();
        let mut g: Vec<String> = f.iter().map(|s| s.to_string()).collect();
        g[3] = "1".into();
        lines[1] = g.join(",");
        std::fs::write(dir.join("symbols.csv"), lines.join("\n") + "\n").unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains("symbols.csv:2:") && e.contains("synthetic/eq0001"),
            "{e}"
        );

        // A non-numeric head.
        std::fs::write(
            dir.join("symbols.csv"),
            sym.replacen(",0,ROOT,", ",x,ROOT,", 1),
        )
        .unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains("symbols.csv:") && e.contains("\"x\" is not a number"),
            "{e}"
        );
        std::fs::write(dir.join("symbols.csv"), &sym).unwrap();

        // Truncated and mislabelled feature matrices.
        std::fs::write(dir.join("features.bin"), &feats[..feats.len() - 3]).unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(e.contains("features.bin") && e.contains("bytes"), "{e}");
        std::fs::write(dir.join("features.bin"), b"PNG....").unwrap();
        assert!(Dataset::load(&dir)
            .unwrap_err()
            .to_string()
            .contains("bad magic"));
        std::fs::write(dir.join("features.bin"), &feats).unwrap();

        // Online features: stored at their computed precision, a truncated file is an error.
        assert_eq!(back.meta.ink_dim, INK_DIM);
        assert!(back.expressions[0]
            .symbols
            .iter()
            .all(|s| s.ink.len() == INK_DIM));
        let ink = std::fs::read(dir.join("ink.bin")).unwrap();
        std::fs::write(dir.join("ink.bin"), &ink[..ink.len() - 1]).unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(e.contains("ink.bin") && e.contains("bytes"), "{e}");
        std::fs::remove_file(dir.join("ink.bin")).unwrap();
        let e = Dataset::load(&dir).unwrap_err().to_string();
        assert!(e.contains("ink.bin"), "{e}");
        // A dataset prepared before online features (no ink_dim, no ink.bin) still loads.
        let meta = std::fs::read_to_string(dir.join("dataset.json")).unwrap();
        let old = meta.replace(&format!("  \"ink_dim\": {INK_DIM},\n"), "");
        assert_ne!(old, meta);
        std::fs::write(dir.join("dataset.json"), &old).unwrap();
        let before = Dataset::load(&dir).unwrap();
        assert_eq!(before.meta.ink_dim, 0);
        assert!(before
            .expressions
            .iter()
            .flat_map(|e| &e.symbols)
            .all(|s| s.ink.is_empty()));
        std::fs::write(dir.join("dataset.json"), &meta).unwrap();
        std::fs::write(dir.join("ink.bin"), &ink).unwrap();

        // A newer format version.
        let meta = std::fs::read_to_string(dir.join("dataset.json")).unwrap();
        std::fs::write(
            dir.join("dataset.json"),
            meta.replace("\"format_version\": 1", "\"format_version\": 9"),
        )
        .unwrap();
        assert!(Dataset::load(&dir)
            .unwrap_err()
            .to_string()
            .contains("format version 9"));
        std::fs::write(dir.join("dataset.json"), &meta).unwrap();
        assert!(Dataset::load(&dir).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn writer_disjoint_seeded_split() {
        let writers: Vec<String> = (0..400).map(|i| format!("w{}", (i * 7) % 37)).collect();
        let w: Vec<&str> = writers.iter().map(String::as_str).collect();
        let a = split_by_writer(&w, 5);
        assert_eq!(a, split_by_writer(&w, 5));
        assert_ne!(a, split_by_writer(&w, 6));
        let mut of: HashMap<&str, Split> = HashMap::new();
        for (wr, s) in w.iter().zip(&a) {
            assert_eq!(*of.entry(wr).or_insert(*s), *s, "writer {wr} in two splits");
        }
        let count = |s| a.iter().filter(|&&x| x == s).count();
        let (tr, va, te) = (
            count(Split::Train),
            count(Split::Validation),
            count(Split::Test),
        );
        assert!(
            (300..=340).contains(&tr) && (25..=55).contains(&va) && (25..=55).contains(&te),
            "{tr} {va} {te}"
        );
    }
}
