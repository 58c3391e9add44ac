//! Cross-validation by writer: the folds, a short cross-validation of the shipped synthetic set
//! end to end (pooling, the saved fold models, continuing), and the comparison of rows.

use aggrevated::algebra::crossval::{
    cross_validate, fold_path, fold_seconds, recognizer_cache, CrossValidation, FoldPlan,
    FoldResult, TestedExpression,
};
use aggrevated::algebra::dataset::{writer_folds, Dataset, Split};
use aggrevated::algebra::experiment::{Appearance, CheckedParserConfig, Features, ParserConfig};
use aggrevated::algebra::recognize::RecognizerConfig;
use aggrevated::imitation::{Algo, TrainConfig};
use aggrevated::report::crossval::{compare, CvRow};
use std::collections::{BTreeMap, BTreeSet};

#[test]
fn writer_folds_keep_writers_whole_and_balance_items() {
    // 12 writers with 1..=12 items each: 78 items.
    let names: Vec<String> = (1..=12).map(|w| format!("w{w}")).collect();
    let writers: Vec<&str> = names
        .iter()
        .enumerate()
        .flat_map(|(i, w)| std::iter::repeat_n(w.as_str(), i + 1))
        .collect();
    for seed in [1, 2, 3] {
        let folds = writer_folds(&writers, 4, seed);
        assert_eq!(
            folds,
            writer_folds(&writers, 4, 1),
            "sizes alone decide here"
        );
        let mut of_writer: BTreeMap<&str, BTreeSet<usize>> = BTreeMap::new();
        for (w, &f) in writers.iter().zip(&folds) {
            of_writer.entry(w).or_default().insert(f);
        }
        assert!(
            of_writer.values().all(|f| f.len() == 1),
            "a writer in two folds"
        );
        let mut sizes = [0usize; 4];
        for &f in &folds {
            sizes[f] += 1;
        }
        // Largest first into the emptiest fold: 12..9 open the folds, 8..5 bring each to 17,
        // then 4, 3, 2, 1 land on folds 0..3 in turn (all sizes differ: no seed changes it).
        assert_eq!(sizes, [21, 20, 19, 18]);
    }
}

#[test]
fn every_expression_is_tested_once_and_validates_once() {
    let ds = Dataset::open("synthetic").unwrap();
    let k = 5;
    let mut tested: BTreeMap<String, usize> = BTreeMap::new();
    let mut validated: BTreeMap<String, usize> = BTreeMap::new();
    for f in 0..k {
        let fold = ds.cross_validation_fold(k, f, 7).unwrap();
        assert_eq!(fold.expressions.len(), ds.expressions.len());
        let writers =
            |s: Split| -> BTreeSet<&str> { fold.split(s).map(|e| e.writer.as_str()).collect() };
        let (tr, va, te) = (
            writers(Split::Train),
            writers(Split::Validation),
            writers(Split::Test),
        );
        assert!(tr.is_disjoint(&va) && tr.is_disjoint(&te) && va.is_disjoint(&te));
        for e in fold.split(Split::Test) {
            *tested.entry(e.id.clone()).or_default() += 1;
        }
        for e in fold.split(Split::Validation) {
            *validated.entry(e.id.clone()).or_default() += 1;
        }
        // Only the splits change.
        for (a, b) in ds.expressions.iter().zip(&fold.expressions) {
            assert_eq!((&a.id, &a.symbols, &a.tree), (&b.id, &b.symbols, &b.tree));
        }
    }
    assert_eq!(tested.len(), ds.expressions.len());
    assert!(tested.values().all(|&n| n == 1));
    assert_eq!(validated.len(), ds.expressions.len());
    assert!(validated.values().all(|&n| n == 1));

    let writers = ds
        .expressions
        .iter()
        .map(|e| e.writer.as_str())
        .collect::<BTreeSet<_>>()
        .len();
    for (folds, fold) in [(2, 0), (writers + 1, 0), (5, 5)] {
        let e = ds.cross_validation_fold(folds, fold, 7).unwrap_err();
        assert!(e.to_string().contains("fold"), "{e}");
    }
}

#[test]
fn a_short_cross_validation_pools_every_expression_and_continues() {
    let ds = Dataset::open("synthetic").unwrap();
    let dir = std::env::temp_dir().join(format!("aggrevated-cv-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut train = TrainConfig {
        iterations: 2,
        threads: 1,
        ..TrainConfig::for_algo(Algo::Aggrevated)
    };
    train.algo.set_episodes(8).unwrap();
    let cfg = ParserConfig {
        train,
        ..ParserConfig::default()
    }
    .check()
    .unwrap();
    let plan = FoldPlan {
        folds: 3,
        fold_seed: 11,
        jobs: 2,
    };
    let run_with = |cfg: &CheckedParserConfig| {
        cross_validate(
            &ds,
            cfg,
            Features::Geometry,
            Appearance::Posterior,
            &plan,
            &dir,
            None,
            |_| {},
        )
        .unwrap()
    };
    let run = || run_with(&cfg);
    let cv = run();
    assert_eq!(cv.per_fold.len(), 3);
    let ids: BTreeSet<&str> = cv.expressions().map(|e| e.id.as_str()).collect();
    assert_eq!(ids.len(), ds.expressions.len());
    let (right, all) = cv
        .expressions()
        .fold((0, 0), |(r, a), e| (r + e.correct, a + e.symbols));
    assert_eq!(all, ds.meta.symbols);
    assert!((cv.uas - right as f64 / all as f64).abs() < 1e-12);
    for f in &cv.per_fold {
        // Each fold's test UAS is its expressions' (the saved model parsed them).
        let (r, a) = f
            .expressions
            .iter()
            .fold((0, 0), |(r, a), e| (r + e.correct, a + e.symbols));
        assert!((f.test - r as f64 / a as f64).abs() < 1e-12);
        assert!(fold_path(&dir, f.fold, "model").exists());
        assert!(fold_path(&dir, f.fold, "csv").exists());
    }
    assert_eq!(CrossValidation::load(&dir.join("cv.json")).unwrap(), cv);

    // Continuing: finished folds are read back, not retrained; a fold without its result
    // resumes from its checkpoint (replaying its log), and one without a checkpoint either
    // is retrained, both to the same result (a run is reproducible from its config and seed).
    let model = fold_path(&dir, 0, "model");
    let stamp = std::fs::metadata(&model).unwrap().modified().unwrap();
    let log = std::fs::read_to_string(fold_path(&dir, 1, "csv")).unwrap();
    let written = std::fs::read(dir.join("cv.json")).unwrap();
    let fold_1 = std::fs::read(fold_path(&dir, 1, "json")).unwrap();
    std::fs::remove_file(fold_path(&dir, 1, "json")).unwrap();
    std::fs::remove_file(fold_path(&dir, 2, "json")).unwrap();
    std::fs::remove_file(fold_path(&dir, 2, "ckpt")).unwrap();
    let again = run();
    assert_eq!(again.per_fold[0], cv.per_fold[0]);
    assert_eq!(
        std::fs::read_to_string(fold_path(&dir, 1, "csv")).unwrap(),
        log
    );
    for f in [1, 2] {
        let (a, b) = (&again.per_fold[f], &cv.per_fold[f]);
        assert_eq!(
            (&a.key, &a.expressions, a.test, a.best_iteration),
            (&b.key, &b.expressions, b.test, b.best_iteration)
        );
    }
    assert_eq!(again.uas, cv.uas);
    // Byte for byte: times are only in the folds' timings sidecars.
    assert!(std::fs::read(dir.join("cv.json")).unwrap() == written);
    assert!(std::fs::read(fold_path(&dir, 1, "json")).unwrap() == fold_1);
    assert!(fold_seconds(&dir, 1).unwrap().is_some_and(|s| s > 0.0));
    assert_eq!(
        std::fs::metadata(&model).unwrap().modified().unwrap(),
        stamp
    );

    // Other settings do not reuse a fold's result.
    let mut other = cfg.unchecked();
    other.train.iterations = 1;
    let other = other.check().unwrap();
    let changed = run_with(&other);
    assert_eq!(changed.iterations, 1);
    assert!(changed
        .per_fold
        .iter()
        .zip(&cv.per_fold)
        .all(|(a, b)| a.key != b.key));
    assert_ne!(
        std::fs::metadata(&model).unwrap().modified().unwrap(),
        stamp
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A cross-validation of two one-expression folds: `counts[f]` = (correct, symbols).
fn fixture(seed: u64, counts: [(usize, usize); 2], fold_seed: u64) -> CrossValidation {
    let per_fold: Vec<FoldResult> = counts
        .iter()
        .enumerate()
        .map(|(f, &(c, s))| FoldResult {
            fold: f,
            key: String::new(),
            test_writers: 1,
            test_expressions: 1,
            test_symbols: s,
            best_iteration: 0,
            validation: 0.5,
            test: c as f64 / s as f64,
            expressions: vec![TestedExpression {
                id: format!("e{f}"),
                fold: f,
                correct: c,
                symbols: s,
            }],
        })
        .collect();
    let (r, a) = counts.iter().fold((0, 0), |(r, a), &(c, s)| (r + c, a + s));
    CrossValidation {
        dataset: "d".into(),
        folds: 2,
        fold_seed,
        algo: "aggrevated".into(),
        policy: "seq2seq".into(),
        inputs: "geometry+posterior".into(),
        seed,
        iterations: 1,
        uas: r as f64 / a as f64,
        validation: 0.5,
        symbols: a,
        per_fold,
    }
}

#[test]
fn comparison_shares_come_from_the_same_draws() {
    // Reference: expression 0 all right (4/4), expression 1 all wrong (0/4).
    // Other: expression 0 all right, expression 1 half right. A draw of {0, 0} ties, any draw
    // with expression 1 favours the other: it is above in 3/4 of the draws in the limit.
    let a = CvRow {
        name: "a".into(),
        runs: vec![fixture(1, [(4, 4), (0, 4)], 5)],
    };
    let b = CvRow {
        name: "b".into(),
        runs: vec![
            fixture(1, [(4, 4), (2, 4)], 5),
            fixture(2, [(4, 4), (2, 4)], 5),
        ],
    };
    let c = compare(&[a, b], Some(0.75), 20_000, 3).unwrap();
    assert_eq!(c.expressions, 2);
    let (ra, rb) = (&c.rows[0], &c.rows[1]);
    assert!((ra.uas - 0.5).abs() < 1e-12 && (rb.uas - 0.75).abs() < 1e-12);
    assert!((rb.lead - 0.25).abs() < 1e-12 && rb.std == 0.0);
    assert!(
        (rb.share_above_first - 0.75).abs() < 0.02,
        "{}",
        rb.share_above_first
    );
    // b reaches 0.75 unless both picks are expression 1 (0.5): 3/4 of the draws.
    assert!((rb.share_at_target.unwrap() - 0.75).abs() < 0.02);
    // a reaches 0.75 only on {0, 0}: 1/4.
    assert!((ra.share_at_target.unwrap() - 0.25).abs() < 0.02);
    assert_eq!(rb.per_fold, vec![1.0, 0.5]);
    assert!(c.markdown().contains("| b | 1 2 | 0.750 ± 0.000 |"));

    // Cross-validations on other folds do not compare.
    let x = CvRow {
        name: "x".into(),
        runs: vec![fixture(1, [(4, 4), (0, 4)], 5)],
    };
    let y = CvRow {
        name: "y".into(),
        runs: vec![fixture(1, [(4, 4), (0, 4)], 6)],
    };
    let e = compare(&[x, y], None, 10, 3).unwrap_err();
    assert!(e.to_string().contains("not on the folds"), "{e}");
}

#[test]
fn the_seed_breaks_ties_between_writers_of_one_size() {
    let names: Vec<String> = (0..20).map(|w| format!("w{w}")).collect();
    let writers: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    let a = writer_folds(&writers, 4, 1);
    assert_eq!(a, writer_folds(&writers, 4, 1));
    let b = writer_folds(&writers, 4, 2);
    assert_ne!(a, b);
    for f in [a, b] {
        let mut sizes = [0; 4];
        for k in f {
            sizes[k] += 1;
        }
        assert_eq!(sizes, [5; 4]);
    }
}

#[test]
fn the_cv_commands_run_compare_and_name_bad_input() {
    let bin = || std::process::Command::new(env!("CARGO_BIN_EXE_aggrevated"));
    let dir = std::env::temp_dir().join(format!("aggrevated-cv-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("a");
    let o = bin()
        .args([
            "cv",
            "run",
            "--iterations",
            "1",
            "--episodes",
            "4",
            "--threads",
            "1",
        ])
        .args(["--folds", "3", "--jobs", "2", "--json", "--recognizers"])
        .arg(dir.join("recognizers"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let cv: CrossValidation = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!((cv.folds, cv.fold_seed, cv.iterations), (3, 2017, 1));
    assert_eq!(CrossValidation::load(&out.join("cv.json")).unwrap(), cv);
    for f in 0..3 {
        let cache = recognizer_cache(
            &out,
            Some(&dir.join("recognizers")),
            f,
            &RecognizerConfig::default(),
            1,
        );
        assert!(cache.exists(), "{}", cache.display());
    }
    let ink = RecognizerConfig {
        ink: true,
        ..RecognizerConfig::default()
    };
    assert_ne!(
        recognizer_cache(&out, Some(&dir), 0, &ink, 1),
        recognizer_cache(&out, Some(&dir), 0, &RecognizerConfig::default(), 1)
    );

    let o = bin()
        .args(["cv", "compare", "--target", "0.9"])
        .arg(format!("first={}", out.display()))
        .arg(format!("again={},{}", out.display(), out.display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("3-fold cross-validation by writer (fold seed 2017)"),
        "{text}"
    );
    assert!(
        text.contains(&format!("| again | 1 1 | {:.3} ± 0.000 |", cv.uas)),
        "{text}"
    );
    assert!(text.contains("| +0.000 | 0.0% |"), "{text}");

    // Bad input: a missing summary is named; impossible plans fail before any training.
    let missing = dir.join("nowhere");
    let o = bin()
        .args(["cv", "compare"])
        .arg(&missing)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("nowhere/cv.json"));
    for (flag, value, says) in [("--folds", "2", "at least 3"), ("--jobs", "0", "--jobs")] {
        let o = bin()
            .args(["cv", "run", flag, value, "--out"])
            .arg(dir.join("bad"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
        assert!(!dir.join("bad/fold-0.model").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
