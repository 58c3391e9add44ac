//! Symbol-recognition baselines on prepared datasets (test split, HoG only):
//! `cargo bench --bench algebra_baselines -- DATASET...` (default: the synthetic set).

use std::path::PathBuf;

use aggrevated::algebra::baseline::{logistic_regression_accuracy, LogRegOptions};
use aggrevated::algebra::dataset::{
    nearest_centroid_accuracy, nearest_neighbour_accuracy, Dataset, Split,
};

fn main() -> aggrevated::Result<()> {
    let mut dirs: Vec<PathBuf> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--")) // `cargo bench` passes `--bench`
        .map(PathBuf::from)
        .collect();
    if dirs.is_empty() {
        dirs.push(PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/data/synthetic"
        )));
    }
    for dir in dirs {
        let ds = Dataset::load(&dir)?;
        let (c, n) = nearest_centroid_accuracy(&ds, Split::Test, true);
        let (nn, _) = nearest_neighbour_accuracy(&ds, Split::Test);
        let (lr, _) = logistic_regression_accuracy(&ds, Split::Test, &LogRegOptions::default());
        println!(
            "{} ({} classes, {n} test symbols): nearest centroid {c:.3}, 1-NN {nn:.3}, logistic regression {lr:.3}",
            ds.meta.name,
            ds.meta.classes.len()
        );
    }
    Ok(())
}
