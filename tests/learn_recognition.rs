//! The parser's symbol recognizer on the shipped synthetic set: the training split's posteriors
//! are out-of-fold (as wrong as on new writers), validation and test use the full recognizer.

use aggrevated::algebra::dataset::{Dataset, Split};
use aggrevated::algebra::experiment::{parsing_splits, Appearance, Recognition};
use aggrevated::algebra::recognize::{
    accuracy, split_rows, tempered_nll, Columns, RecognizerConfig, Temperature,
};
use aggrevated::parsing::{FeatureSet, ParsingTask};

fn argmax_accuracy(task: &ParsingTask, ds: &Dataset, split: Split) -> f64 {
    let gold: Vec<usize> = ds
        .split(split)
        .flat_map(|e| e.symbols.iter().map(|s| s.class_id))
        .collect();
    let mut right = 0;
    let mut k = 0;
    for inst in task.instances() {
        for row in inst.appearance.rows() {
            let best = (0..row.len())
                .max_by(|&a, &b| row[a].total_cmp(&row[b]))
                .unwrap();
            right += (best == gold[k]) as usize;
            k += 1;
        }
    }
    assert_eq!(k, gold.len());
    right as f64 / k as f64
}

#[test]
fn training_posteriors_are_out_of_fold() {
    let ds = Dataset::open("synthetic").unwrap();
    let rec = Recognition::fit(&ds, &RecognizerConfig::default(), 3).unwrap();
    let splits = parsing_splits(
        &ds,
        FeatureSet::paper_mlp(),
        Appearance::Posterior,
        Some(&rec),
    )
    .unwrap();
    let classes = ds.meta.classes.len();
    assert_eq!(splits.train.instances()[0].appearance.ncols(), classes);

    let ink = rec.classifier.ink_dim();
    assert_eq!(
        ink, 0,
        "the default recognizer reads HoG and box shape only"
    );
    let (x, y) = split_rows(&ds, Split::Train, Columns::ink(ink)).unwrap();
    let in_sample = accuracy(&rec.classifier, x.view(), &y).unwrap();
    let out_of_fold = argmax_accuracy(&splits.train, &ds, Split::Train);
    let validation = argmax_accuracy(&splits.validation, &ds, Split::Validation);
    let (xv, yv) = split_rows(&ds, Split::Validation, Columns::ink(ink)).unwrap();
    assert_eq!(
        validation,
        accuracy(&rec.classifier, xv.view(), &yv).unwrap(),
        "validation reads the full recognizer"
    );
    println!("recognizer accuracy: train in-sample {in_sample:.3}, out-of-fold {out_of_fold:.3}, validation {validation:.3}");
    assert!(
        out_of_fold < in_sample - 0.02,
        "out-of-fold {out_of_fold} vs in-sample {in_sample}"
    );
    assert!((out_of_fold - validation).abs() < 0.1);

    let both = parsing_splits(&ds, FeatureSet::paper_mlp(), Appearance::Both, Some(&rec)).unwrap();
    assert_eq!(
        both.test.instances()[0].appearance.ncols(),
        ds.meta.hog_dim + classes
    );
    assert!(parsing_splits(&ds, FeatureSet::paper_mlp(), Appearance::Posterior, None).is_err());
}

#[test]
fn online_features_are_optional_and_their_absence_is_named() {
    let ds = Dataset::open("synthetic").unwrap();
    let mut before = ds.clone();
    before.meta.ink_dim = 0;
    for s in before.expressions.iter_mut().flat_map(|e| &mut e.symbols) {
        s.ink.clear();
    }
    let quick = RecognizerConfig {
        hidden: vec![32],
        epochs: 3,
        ink: true,
        ..RecognizerConfig::default()
    };
    let e = Recognition::fit(&before, &quick, 1)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("no online pen features") && e.contains("ink = false"),
        "{e}"
    );
    let hog_only = RecognizerConfig {
        ink: false,
        ..quick.clone()
    };
    let rec = Recognition::fit(&before, &hog_only, 1).unwrap();
    assert_eq!(rec.classifier.ink_dim(), 0);
    assert_eq!(
        rec.classifier.input_dim(),
        Recognition::fit(&ds, &quick, 1)
            .unwrap()
            .classifier
            .input_dim()
            - ds.meta.ink_dim
    );
    // A recognizer without online features (as saved before them) reads data that has them
    // exactly as data that has not.
    let posteriors = |d: &Dataset| {
        parsing_splits(
            d,
            FeatureSet::paper_mlp(),
            Appearance::Posterior,
            Some(&rec),
        )
        .unwrap()
        .test
        .instances()
        .iter()
        .map(|i| i.appearance.clone())
        .collect::<Vec<_>>()
    };
    assert_eq!(posteriors(&ds), posteriors(&before));
    // One that reads them refuses data without them, naming why.
    let with_ink = Recognition::fit(&ds, &quick, 1).unwrap();
    let e = parsing_splits(
        &before,
        FeatureSet::paper_mlp(),
        Appearance::Posterior,
        Some(&with_ink),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("online features") && e.contains("import it again"),
        "{e}"
    );
}

#[test]
fn extra_data_lends_symbols_only_to_fits_that_train_on_their_writer() {
    use aggrevated::algebra::recognize::ExtraData;
    use std::collections::HashSet;
    let pool = Dataset::open("synthetic").unwrap();
    let train_writers: Vec<String> = {
        let mut w: Vec<String> = pool.split(Split::Train).map(|e| e.writer.clone()).collect();
        w.dedup();
        w
    };
    let (absent, half) = (train_writers[0].clone(), train_writers[1].clone());
    // The dataset lacks every expression of `absent` and every other one of `half`.
    let mut ds = pool.clone();
    let mut k = 0;
    ds.expressions.retain(|e| {
        k += (e.writer == half) as usize;
        e.writer != absent && !(e.writer == half && k % 2 == 0)
    });
    let quick = RecognizerConfig {
        hidden: vec![32],
        epochs: 3,
        extra_data: Some("synthetic".into()),
        ..RecognizerConfig::default()
    };
    let extra = ExtraData::open(&ds, &quick).unwrap().unwrap();
    let held: HashSet<&str> = ds.expressions.iter().map(|e| e.id.as_str()).collect();
    let lent: Vec<(&str, bool)> = extra
        .candidates()
        .map(|(e, in_ds)| (e.writer.as_str(), in_ds))
        .collect();
    let missing = pool.expressions.len() - ds.expressions.len();
    assert_eq!(lent.len(), missing, "every expression the dataset lacks");
    assert!(extra
        .candidates()
        .all(|(e, _)| !held.contains(e.id.as_str())));
    assert!(lent
        .iter()
        .all(|&(w, in_ds)| (w == absent && !in_ds) || (w == half && in_ds)));
    let n_absent = lent.iter().filter(|l| l.0 == absent).count();
    assert!(n_absent > 0 && n_absent < missing);
    // A fit training on `half`'s expressions may add its others; one that holds `half` out
    // (its fold, or a split it is scored on) adds only `absent`'s.
    let with_half: HashSet<&str> = [half.as_str()].into();
    let without: HashSet<&str> = ["someone else"].into();
    assert_eq!(extra.expressions(&with_half).count(), missing);
    assert!(extra.expressions(&without).all(|e| e.writer == absent));
    assert_eq!(extra.expressions(&without).count(), n_absent);

    // Labels follow the dataset's class list; classes it lacks are dropped.
    let mut relabelled = ds.clone();
    relabelled.meta.classes.reverse();
    let dropped = relabelled.meta.classes.remove(0);
    let extra = ExtraData::open(&relabelled, &quick).unwrap().unwrap();
    let (x, y) = extra.rows(&with_half, Columns::default()).unwrap();
    let expected: Vec<&str> = extra
        .expressions(&with_half)
        .flat_map(|e| &e.symbols)
        .map(|s| s.class.as_str())
        .filter(|&c| c != dropped)
        .collect();
    assert!(expected.len() < extra.expressions(&with_half).map(|e| e.len()).sum());
    assert_eq!(x.nrows(), expected.len());
    let got: Vec<&str> = y
        .iter()
        .map(|&c| relabelled.meta.classes[c].as_str())
        .collect();
    assert_eq!(got, expected);

    // Pools rendered otherwise are refused, naming what differs.
    let mut other = ds.clone();
    other.meta.image_size += 1;
    let e = ExtraData::open(&other, &quick).err().unwrap().to_string();
    assert!(
        e.contains("extra_data synthetic") && e.contains("rendering"),
        "{e}"
    );

    // The pool changes the fit and its cache key; the fit stays seeded.
    let plain = RecognizerConfig {
        extra_data: None,
        ..quick.clone()
    };
    let extra = ExtraData::open(&ds, &quick).unwrap();
    assert_ne!(
        Recognition::key(&ds, &quick, extra.as_ref(), 1),
        Recognition::key(&ds, &plain, None, 1)
    );
    let posteriors = |cfg: &RecognizerConfig| {
        let rec = Recognition::fit(&ds, cfg, 1).unwrap();
        let (x, _) = split_rows(&ds, Split::Validation, Columns::default()).unwrap();
        rec.classifier.posteriors(x.view()).unwrap()
    };
    let lent = posteriors(&quick);
    assert_eq!(lent, posteriors(&quick));
    assert_ne!(lent, posteriors(&plain));
}

#[test]
fn temperature_tempers_every_split_and_shares_the_fit() {
    use aggrevated::algebra::recognize::temper;
    let ds = Dataset::open("synthetic").unwrap();
    let quick = RecognizerConfig {
        hidden: vec![32],
        epochs: 3,
        temperature: Temperature::UNTEMPERED,
        ..RecognizerConfig::default()
    };
    let warm = RecognizerConfig {
        temperature: Temperature::Fixed(3.0),
        ..quick.clone()
    };
    assert_eq!(
        Recognition::key(&ds, &quick, None, 1),
        Recognition::key(&ds, &warm, None, 1),
        "the temperature applies after the fit"
    );
    let cache = std::env::temp_dir().join(format!("aggrevated-temper-{}.json", std::process::id()));
    std::fs::remove_file(&cache).ok();
    let sharp = Recognition::fit_cached(&ds, &quick, 1, Some(&cache)).unwrap();
    // Read back from the cache, tempered: training (out-of-fold) and test posteriors alike.
    let soft = Recognition::fit_cached(&ds, &warm, 1, Some(&cache)).unwrap();
    assert_eq!(soft.classifier.temperature(), 3.0);
    let fresh = Recognition::fit(&ds, &warm, 1).unwrap();
    let appearance = |rec: &Recognition| {
        let s = parsing_splits(
            &ds,
            FeatureSet::paper_mlp(),
            Appearance::Posterior,
            Some(rec),
        )
        .unwrap();
        [s.train, s.test].map(|t| {
            t.instances()
                .iter()
                .map(|i| i.appearance.clone())
                .collect::<Vec<_>>()
        })
    };
    let (a, b) = (appearance(&sharp), appearance(&soft));
    assert_eq!(b, appearance(&fresh), "cached and fresh fits temper alike");
    for (split_a, split_b) in a.iter().zip(&b) {
        for (x, y) in split_a.iter().zip(split_b) {
            let mut t = x.clone();
            temper(&mut t, 3.0);
            assert_eq!(&t, y);
        }
    }
    assert_ne!(a, b);
    // "auto": the temperature of least out-of-fold NLL, from the same cached fit.
    let auto_cfg = RecognizerConfig {
        temperature: Temperature::Auto,
        ..quick.clone()
    };
    let auto = Recognition::fit_cached(&ds, &auto_cfg, 1, Some(&cache)).unwrap();
    let t = auto.classifier.temperature();
    assert_eq!(t, sharp.fit_temperature(&ds).unwrap());
    let (p, y) = sharp.out_of_fold(&ds).unwrap();
    let symbols: usize = ds.split(Split::Train).map(|e| e.symbols.len()).sum();
    assert_eq!((p.nrows(), y.len()), (symbols, symbols));
    let nll = |t: f64| tempered_nll(p.view(), &y, t);
    assert!(
        t != 1.0 && nll(t) < nll(1.0),
        "T = {t}: {} against {}",
        nll(t),
        nll(1.0)
    );
    assert!(nll(t) <= nll(t * 1.2) && nll(t) <= nll(t / 1.2));
    let (_, tempered_y) = auto.out_of_fold(&ds).unwrap();
    assert_eq!(tempered_y, y);
    std::fs::remove_file(&cache).ok();
}
