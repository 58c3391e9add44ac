//! Cross-validation by writer: one parser per fold, every expression of the dataset tested
//! once by a parser that never saw its writer.
//!
//! Why: crohme-equations' test split is 40 expressions by 5 writers, so the draw of the split
//! alone moves a run's test UAS by more than most changes a session can try (docs/results.md).
//! Over k writer folds the pooled UAS is measured on all 410 expressions (67 writers).
//!
//! Fold `f` tests on writer fold `f`, selects on fold `f + 1` (cyclically) and trains on the
//! rest ([`Dataset::cross_validation_fold`]); each fold fits its own recognizer on its own
//! training split. A fold's result is stored with a fingerprint of everything it depends on,
//! so an interrupted cross-validation continues where it stopped: finished folds are read
//! back, a fold stopped in training resumes from its checkpoint.

use crate::algebra::dataset::{Dataset, Split};
use crate::algebra::experiment::recognition::hash_expression;
use crate::algebra::experiment::CheckedParserConfig;
use crate::algebra::experiment::{
    expression_heads, train_parser, Appearance, Features, ParsingEnsemble,
};
use crate::algebra::recognize::RecognizerConfig;
use crate::error::{Error, Result};
use crate::imitation::log::LogWriter;
use crate::imitation::train::{Checkpoint, TrainOptions};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// Which folds, and how many run at once.
#[derive(Clone, Copy, Debug)]
pub struct FoldPlan {
    pub folds: usize,
    /// Seed of the writer-to-fold assignment (the same for every run to be compared).
    pub fold_seed: u64,
    /// Folds trained at once (each with the config's rollout threads).
    pub jobs: usize,
}

/// Where fold `f`'s recognizer is cached: in `recognizers` when given, shared by runs that
/// differ only in the parser (named by the seed and the recognizer's fit settings, so that runs
/// with other settings do not overwrite it; the cache's own fingerprint keeps a mismatch from
/// being reused), else beside the fold's model.
pub fn recognizer_cache(
    dir: &Path,
    recognizers: Option<&Path>,
    f: usize,
    cfg: &RecognizerConfig,
    seed: u64,
) -> PathBuf {
    use sha2::{Digest, Sha256};
    match recognizers {
        Some(r) => {
            let h = Sha256::digest(serde_json::to_vec(&cfg.fit_settings()).expect("serialisable"));
            let tag: String = h[..4].iter().map(|b| format!("{b:02x}")).collect();
            r.join(format!("fold-{f}-s{seed}-{tag}.json"))
        }
        None => fold_path(dir, f, "recognizer.json"),
    }
}

/// Correct heads of one expression, and the fold that tested it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TestedExpression {
    pub id: String,
    pub fold: usize,
    pub correct: usize,
    pub symbols: usize,
}

/// One fold's parser.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FoldResult {
    pub fold: usize,
    /// Fingerprint of the data, the fold and the run's settings.
    pub key: String,
    pub test_writers: usize,
    pub test_expressions: usize,
    pub test_symbols: usize,
    pub best_iteration: usize,
    pub validation: f64,
    pub test: f64,
    /// The fold's test expressions, in dataset order.
    pub expressions: Vec<TestedExpression>,
}

/// A whole cross-validation of one configuration and seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrossValidation {
    pub dataset: String,
    pub folds: usize,
    pub fold_seed: u64,
    pub algo: String,
    pub policy: String,
    pub inputs: String,
    pub seed: u64,
    pub iterations: usize,
    /// Correct heads over every symbol of the dataset (each tested once).
    pub uas: f64,
    /// Mean over folds of the selected policy's validation UAS (optimistic: it chose it).
    pub validation: f64,
    pub symbols: usize,
    pub per_fold: Vec<FoldResult>,
}

impl CrossValidation {
    /// Every tested expression: fold by fold, each fold's in dataset order (the same order
    /// for every cross-validation with the same folds of the same data).
    pub fn expressions(&self) -> impl Iterator<Item = &TestedExpression> {
        self.per_fold.iter().flat_map(|f| &f.expressions)
    }

    pub fn load(path: &Path) -> Result<CrossValidation> {
        let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        serde_json::from_slice(&text).map_err(|e| {
            Error::parse(
                path.display(),
                e.line().max(1),
                format!("not a cross-validation summary: {e}"),
            )
        })
    }
}

/// The files of fold `f` under `dir`.
pub fn fold_path(dir: &Path, f: usize, ext: &str) -> PathBuf {
    dir.join(format!("fold-{f}.{ext}"))
}

/// Wall-clock seconds of fold `f`'s training (summed over resumed parts), from its timings
/// sidecar: times stay out of `fold-f.json` and `cv.json`, so that the same settings and
/// seeds write the same bytes.
pub fn fold_seconds(dir: &Path, f: usize) -> Result<Option<f64>> {
    let rows = crate::imitation::timings::read_timings(&fold_path(dir, f, "timings.csv"))?;
    Ok(rows.and_then(|r| r.last().map(|t| t.elapsed)))
}

/// What a fold's result depends on: the settings, the dataset's description, and every
/// expression ([`hash_expression`]) with its split in this fold.
fn fold_key(
    ds: &Dataset,
    cfg: &CheckedParserConfig,
    features: Features,
    appearance: Appearance,
    plan: &FoldPlan,
    fold: usize,
) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    h.update(
        serde_json::to_vec(&(
            cfg.unchecked(),
            features,
            appearance,
            plan.folds,
            plan.fold_seed,
            fold,
            &ds.meta,
        ))
        .expect("serialisable"),
    );
    for e in &ds.expressions {
        hash_expression(&mut h, e);
        h.update([e.split as u8]);
    }
    format!("{:x}", h.finalize())
}

/// Trains and tests fold `f`, or reads its stored result when the fingerprint matches.
#[allow(clippy::too_many_arguments)]
fn run_fold(
    ds: &Dataset,
    cfg: &CheckedParserConfig,
    features: Features,
    appearance: Appearance,
    plan: &FoldPlan,
    f: usize,
    dir: &Path,
    recognizers: Option<&Path>,
) -> Result<FoldResult> {
    let fold_ds = ds.cross_validation_fold(plan.folds, f, plan.fold_seed)?;
    let key = fold_key(&fold_ds, cfg, features, appearance, plan, f);
    let summary = fold_path(dir, f, "json");
    if summary.exists() {
        let text = std::fs::read(&summary).map_err(|e| Error::io(&summary, e))?;
        if let Ok(r) = serde_json::from_slice::<FoldResult>(&text) {
            if r.key == key {
                return Ok(r);
            }
        }
    }
    let model_path = fold_path(dir, f, "model");
    // A fold interrupted in training continues from its checkpoint, when the checkpoint is of
    // this fold's data and settings: `fold-f.key` names what the checkpoint beside it belongs
    // to, and a checkpoint of anything else is removed before training starts afresh.
    let ckpt = fold_path(dir, f, "ckpt");
    let key_path = fold_path(dir, f, "key");
    let resume = match std::fs::read_to_string(&key_path) {
        Ok(k) if k == key && ckpt.exists() => Some(Checkpoint::load(&ckpt)?),
        _ => {
            if ckpt.exists() {
                std::fs::remove_file(&ckpt).map_err(|e| Error::io(&ckpt, e))?;
            }
            crate::io::write_atomic(&key_path, key.as_bytes())?;
            None
        }
    };
    let mut log = LogWriter::new(&fold_path(dir, f, "csv"));
    let mut log_error = None;
    let options = TrainOptions {
        checkpoint: Some(ckpt),
        checkpoint_every: crate::imitation::train::DEFAULT_CHECKPOINT_EVERY,
        resume,
        timings: Some(fold_path(dir, f, "timings.csv")),
        inputs: Some(serde_json::json!({ "classes": fold_ds.meta.classes })),
    };
    let (outcome, model) = train_parser(
        &fold_ds,
        cfg,
        features,
        appearance,
        Some(&recognizer_cache(
            dir,
            recognizers,
            f,
            &cfg.recognizer,
            cfg.train.seed,
        )),
        &options,
        |r| {
            if let Err(e) = log.write(r) {
                log_error.get_or_insert(e);
            }
        },
    )
    .map_err(|e| Error::invalid(format!("cross-validation fold {f}: {e}")))?;
    if let Some(e) = log_error {
        return Err(e);
    }
    model.save(&model_path)?;
    // The saved model on the fold's test split, per expression: what pooling needs, and a
    // check that the file holds the policy the run chose.
    let ensemble = ParsingEnsemble::load(std::slice::from_ref(&model_path))?;
    let task = ensemble.task(&fold_ds, Split::Test)?;
    let parses = ensemble.parse(&task, cfg.train.threads, 1)?;
    let heads = expression_heads(&fold_ds, Split::Test, &parses, None).per_expression;
    let (right, all) = heads
        .iter()
        .fold((0, 0), |(r, a), h| (r + h.correct, a + h.symbols));
    if (right as f64 / all as f64 - outcome.test).abs() > 1e-9 {
        return Err(Error::invalid(format!(
            "cross-validation fold {f}: {} parses the test split to UAS {:.6}, but training chose a policy of test UAS {:.6}",
            model_path.display(),
            right as f64 / all as f64,
            outcome.test
        )));
    }
    let mut writers: Vec<&str> = fold_ds
        .split(Split::Test)
        .map(|e| e.writer.as_str())
        .collect();
    writers.sort();
    writers.dedup();
    let result = FoldResult {
        fold: f,
        key,
        test_writers: writers.len(),
        test_expressions: heads.len(),
        test_symbols: all,
        best_iteration: outcome.best_iteration,
        validation: outcome.validation,
        test: outcome.test,
        expressions: heads
            .into_iter()
            .map(|h| TestedExpression {
                id: h.id,
                fold: f,
                correct: h.correct,
                symbols: h.symbols,
            })
            .collect(),
    };
    let bytes = serde_json::to_vec_pretty(&result).map_err(|e| Error::invalid(e.to_string()))?;
    crate::io::write_atomic(&summary, &bytes)?;
    Ok(result)
}

/// Cross-validates one configuration: every fold's parser (up to `plan.jobs` at once) under
/// `dir`, then the pooled result, written to `dir/cv.json`. `on_fold` sees each fold as it
/// finishes. `recognizers`: see [`recognizer_cache`].
#[allow(clippy::too_many_arguments)]
pub fn cross_validate(
    ds: &Dataset,
    cfg: &CheckedParserConfig,
    features: Features,
    appearance: Appearance,
    plan: &FoldPlan,
    dir: &Path,
    recognizers: Option<&Path>,
    on_fold: impl Fn(&FoldResult) + Sync,
) -> Result<CrossValidation> {
    // Validates the plan before any training starts.
    ds.cross_validation_fold(plan.folds, 0, plan.fold_seed)?;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    if let Some(r) = recognizers {
        std::fs::create_dir_all(r).map_err(|e| Error::io(r, e))?;
    }
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Result<FoldResult>>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..plan.jobs.clamp(1, plan.folds) {
            scope.spawn(|| loop {
                let f = next.fetch_add(1, Ordering::SeqCst);
                if f >= plan.folds {
                    break;
                }
                let r = run_fold(ds, cfg, features, appearance, plan, f, dir, recognizers);
                let failed = r.is_err();
                if let Ok(fr) = &r {
                    on_fold(fr);
                }
                results.lock().expect("no panics while held").push(r);
                if failed {
                    // Stop handing out folds; the ones running finish.
                    next.store(plan.folds, Ordering::SeqCst);
                }
            });
        }
    });
    let mut per_fold = Vec::new();
    for r in results.into_inner().expect("no panics while held") {
        per_fold.push(r?);
    }
    per_fold.sort_by_key(|r| r.fold);
    let (right, all) = per_fold
        .iter()
        .flat_map(|f| &f.expressions)
        .fold((0, 0), |(r, a), e| (r + e.correct, a + e.symbols));
    let total: usize = ds.expressions.iter().map(|e| e.len()).sum();
    if all != total {
        return Err(Error::invalid(format!(
            "cross-validation: the folds tested {all} symbols of {total}"
        )));
    }
    let cv = CrossValidation {
        dataset: ds.meta.name.clone(),
        folds: plan.folds,
        fold_seed: plan.fold_seed,
        algo: cfg.train.algo().name().to_string(),
        policy: cfg.train.policy.name().to_string(),
        inputs: crate::algebra::experiment::Inputs {
            features,
            appearance,
        }
        .name(),
        seed: cfg.train.seed,
        iterations: cfg.train.iterations,
        uas: right as f64 / all as f64,
        validation: per_fold.iter().map(|f| f.validation).sum::<f64>() / per_fold.len() as f64,
        symbols: all,
        per_fold,
    };
    let bytes = serde_json::to_vec_pretty(&cv).map_err(|e| Error::invalid(e.to_string()))?;
    crate::io::write_atomic(&dir.join("cv.json"), &bytes)?;
    Ok(cv)
}
