//! The symbol recognizer of a dataset, fitted on writer folds of its training split so that the
//! parser trains on out-of-fold posteriors, with its cache file.

use crate::algebra::dataset::{Dataset, Expression, Split};
use crate::algebra::recognize::{
    self, ExtraData, NeighbourStage, RecognizerConfig, SymbolClassifier, Temperature,
};
use crate::error::{Error, Result};
use crate::imitation::learner::sample_indices;
use ndarray::{Array2, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};

/// A symbol recognizer for a dataset, and the out-of-fold posteriors of its training split.
///
/// The parser trains on out-of-fold posteriors (each writer's from a recognizer that never saw
/// that writer), so that it learns how much to trust posteriors as wrong as the ones it will
/// get on new writers; in-sample posteriors of the training split are near-perfect.
#[derive(Serialize, Deserialize)]
pub struct Recognition {
    pub classifier: SymbolClassifier,
    pub(crate) train_posteriors: HashMap<String, Array2<f32>>,
}

/// Feeds what a fit or a parse of `e` depends on into a fingerprint: its id, writer, and each
/// symbol's class, features, geometry and online features.
pub(crate) fn hash_expression(h: &mut sha2::Sha256, e: &Expression) {
    use sha2::Digest;
    h.update(e.id.as_bytes());
    h.update(e.writer.as_bytes());
    for s in &e.symbols {
        h.update(s.class_id.to_le_bytes());
        for v in s.features.iter().chain(&s.geometry).chain(&s.ink) {
            h.update(v.to_le_bytes());
        }
    }
}

/// A [`Recognition`] on disk with the fingerprint of what it was fitted from.
#[derive(Serialize, Deserialize)]
struct RecognitionFile {
    key: String,
    recognition: Recognition,
}

impl Recognition {
    /// Fingerprint of everything a fit depends on: the training split (ids, writers, classes,
    /// features, online features), the class list, the settings and the seed.
    /// With `extra_data`, also the pool's expressions it may lend (`extra`, opened for `ds`).
    pub fn key(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        extra: Option<&ExtraData>,
        seed: u64,
    ) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        let cfg = cfg.fit_settings();
        h.update(serde_json::to_vec(&(&cfg, seed, &ds.meta.classes)).expect("serialisable"));
        for e in ds.split(Split::Train) {
            hash_expression(&mut h, e);
        }
        if let Some(extra) = extra {
            for (e, in_ds) in extra.candidates() {
                hash_expression(&mut h, e);
                h.update([in_ds as u8]);
            }
        }
        format!("{:x}", h.finalize())
    }

    /// [`Recognition::fit`], reusing `cache` when it holds a fit of the same data, settings
    /// and seed, and writing it (atomically) otherwise. Runs that differ only in the learner
    /// share one recognizer this way.
    pub fn fit_cached(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        seed: u64,
        cache: Option<&std::path::Path>,
    ) -> Result<Recognition> {
        let extra = ExtraData::open(ds, cfg)?;
        let untempered = match cache {
            None => Recognition::fit_with(ds, cfg, extra.as_ref(), seed)?,
            Some(path) => Recognition::cached(ds, cfg, extra.as_ref(), seed, path)?,
        };
        let t = match cfg.temperature {
            Temperature::Fixed(t) => t,
            Temperature::Auto => untempered.fit_temperature(ds)?,
        };
        Ok(untempered.tempered(t))
    }

    /// The temperature of least negative log-likelihood on the training split's out-of-fold
    /// posteriors (see [`recognize::fit_temperature`]).
    pub fn fit_temperature(&self, ds: &Dataset) -> Result<f64> {
        let (p, y) = self.out_of_fold(ds)?;
        recognize::fit_temperature(p.view(), &y)
    }

    /// The training split's out-of-fold posteriors, stacked in split order, and their classes.
    pub fn out_of_fold(&self, ds: &Dataset) -> Result<(Array2<f32>, Vec<usize>)> {
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for e in ds.split(Split::Train) {
            let p = self.train_posteriors.get(&e.id).ok_or_else(|| {
                Error::invalid(format!(
                    "recognizer: no out-of-fold posteriors for training expression {}",
                    e.id
                ))
            })?;
            rows.push(p.view());
            y.extend(e.symbols.iter().map(|s| s.class_id));
        }
        let p = ndarray::concatenate(Axis(0), &rows).map_err(|e| Error::invalid(e.to_string()))?;
        if p.nrows() != y.len() {
            return Err(Error::invalid(format!(
                "recognizer: {} out-of-fold posterior rows for {} training symbols",
                p.nrows(),
                y.len()
            )));
        }
        Ok((p, y))
    }

    /// The untempered fit in `path` when its key matches, else a new one written there.
    fn cached(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        extra: Option<&ExtraData>,
        seed: u64,
        path: &std::path::Path,
    ) -> Result<Recognition> {
        let key = Recognition::key(ds, cfg, extra, seed);
        if path.exists() {
            let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            let file: RecognitionFile = serde_json::from_slice(&text).map_err(|e| {
                Error::parse(
                    path.display(),
                    e.line().max(1),
                    format!("not a recognizer cache: {e}"),
                )
            })?;
            if file.key == key {
                return Ok(file.recognition);
            }
        }
        let recognition = Recognition::fit_with(ds, cfg, extra, seed)?;
        let file = RecognitionFile { key, recognition };
        let bytes = serde_json::to_vec(&file).map_err(|e| Error::invalid(e.to_string()))?;
        crate::io::write_atomic(path, &bytes)?;
        Ok(file.recognition)
    }

    /// Posteriors of the classifier and of the training split tempered by `t` (see
    /// [`recognize::temper`]); a cache holds them untempered.
    fn tempered(mut self, t: f64) -> Recognition {
        for p in self.train_posteriors.values_mut() {
            recognize::temper(p, t);
        }
        self.classifier = self.classifier.with_temperature(t);
        self
    }

    /// Fits `cfg.folds` recognizers on writer folds of the training split, and one on all of it.
    /// With `extra_data`, each fit adds the pool's symbols by its own training writers (and by
    /// writers `ds` does not hold).
    pub fn fit(ds: &Dataset, cfg: &RecognizerConfig, seed: u64) -> Result<Recognition> {
        Recognition::fit_cached(ds, cfg, seed, None)
    }

    fn fit_with(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        extra: Option<&ExtraData>,
        seed: u64,
    ) -> Result<Recognition> {
        cfg.validate()?;
        let train: Vec<&Expression> = ds.split(Split::Train).collect();
        let mut writers: Vec<&str> = train.iter().map(|e| e.writer.as_str()).collect();
        writers.sort();
        writers.dedup();
        if writers.len() < cfg.folds {
            return Err(Error::invalid(format!(
                "recognizer: {} training writers for {} folds",
                writers.len(),
                cfg.folds
            )));
        }
        let order = sample_indices(writers.len(), writers.len(), seed ^ 0xf01d);
        let fold: HashMap<&str, usize> = order
            .iter()
            .enumerate()
            .map(|(k, &w)| (writers[w], k % cfg.folds))
            .collect();
        let cols = recognize::columns_for(ds, cfg)?;
        let rows =
            |es: &[&Expression]| recognize::expression_rows(ds, es.iter().copied(), |_| true, cols);
        let classes = ds.meta.classes.clone();
        let fit = |es: &[&Expression], salt: u64| -> Result<SymbolClassifier> {
            let (mut x, mut y) = rows(es)?;
            if let Some(extra) = extra {
                let writers: HashSet<&str> = es.iter().map(|e| e.writer.as_str()).collect();
                (x, y) = extra.extend(x, y, &writers, cols)?;
            }
            SymbolClassifier::fit(x.view(), &y, classes.clone(), cols, cfg, seed ^ salt)
        };
        // The folds' recognizers and the full one are independent: fit them in parallel.
        let fitted: Vec<(SymbolClassifier, Vec<&Expression>)> = (0..=cfg.folds)
            .into_par_iter()
            .map(|f| {
                if f == cfg.folds {
                    return Ok((fit(&train, 0)?, Vec::new()));
                }
                let (inside, outside): (Vec<&Expression>, Vec<&Expression>) =
                    train.iter().partition(|e| fold[e.writer.as_str()] == f);
                Ok((fit(&outside, 1 + f as u64)?, inside))
            })
            .collect::<Result<_>>()?;
        let mut train_posteriors = HashMap::new();
        for (clf, inside) in &fitted {
            for e in inside {
                let (x, _) = rows(&[e])?;
                train_posteriors.insert(e.id.clone(), clf.posteriors(x.view())?);
            }
        }
        let mut classifier = fitted.into_iter().next_back().expect("the full fit").0;
        if cfg.neighbours {
            // Fitted on the first stage's out-of-fold posteriors; the parser's training
            // posteriors then go through it as every other posterior does.
            let (posteriors, labels): (Vec<_>, Vec<Vec<usize>>) = train
                .iter()
                .map(|e| {
                    let p = train_posteriors[&e.id].view();
                    (p, e.symbols.iter().map(|s| s.class_id).collect())
                })
                .unzip();
            let stage = NeighbourStage::fit(&posteriors, &labels, cfg, seed)?;
            for p in train_posteriors.values_mut() {
                *p = stage.apply(p.view())?;
            }
            classifier = classifier.with_neighbours(stage);
        }
        Ok(Recognition {
            classifier,
            train_posteriors,
        })
    }
}
