//! The parser's symbol recognizer on the shipped synthetic set: the training split's posteriors
//! are out-of-fold (as wrong as on new writers), validation and test use the full recognizer.

use aggrevated::algebra::dataset::{Dataset, Split};
use aggrevated::algebra::recognize::{accuracy, split_rows, RecognizerConfig};
use aggrevated::learn::experiment::{parsing_splits, Appearance, Recognition};
use aggrevated::learn::{FeatureSet, ParsingTask};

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

    let (x, y) = split_rows(&ds, Split::Train).unwrap();
    let in_sample = accuracy(&rec.classifier, x.view(), &y).unwrap();
    let out_of_fold = argmax_accuracy(&splits.train, &ds, Split::Train);
    let validation = argmax_accuracy(&splits.validation, &ds, Split::Validation);
    let (xv, yv) = split_rows(&ds, Split::Validation).unwrap();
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
