//! The summary of a dataset that `aggrevated data stats` prints.

use std::collections::{BTreeMap, BTreeSet};

use serde::Serialize;

use super::nearest::nearest_centroid_accuracy;
use super::{Dataset, Split, SplitSizes};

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
    /// With a neighbour stage: the first stage's accuracy alone, (validation, test).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub first_stage: Option<(f64, f64)>,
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
