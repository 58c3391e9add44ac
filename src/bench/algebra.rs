//! `bench algebra`: rasterisation and HoG per symbol, and loading prepared datasets; `bench
//! baselines`: the symbol-recognition baselines (nearest centroid, 1-NN, logistic regression on
//! HoG) on prepared datasets' test splits, the floor a recognizer has to clear.

use crate::algebra::baseline::{logistic_regression_accuracy, LogRegOptions};
use crate::algebra::dataset::{
    nearest_centroid_accuracy, nearest_neighbour_accuracy, Dataset, Split,
};
use crate::algebra::features::Featurizer;
use crate::algebra::synth::{generate, SynthOptions};
use crate::error::{Error, Result};
use std::path::Path;
use std::time::Instant;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Lines of the timing report: render and HoG per symbol of the default synthetic writing,
/// then loading each of `dirs`, each the median of `repeats`.
pub fn timing(dirs: &[&Path], repeats: usize) -> Result<Vec<String>> {
    if repeats == 0 {
        return Err(Error::invalid("--repeats must be at least 1"));
    }
    let fz = Featurizer::default();
    let ink = generate(&SynthOptions::default(), false)?;
    let strokes: Vec<&Vec<Vec<[f64; 2]>>> = ink
        .iter()
        .flat_map(|e| e.symbols.iter().map(|s| &s.strokes))
        .collect();
    let (mut render, mut hog) = (Vec::new(), Vec::new());
    for _ in 0..repeats {
        let t = Instant::now();
        let imgs: Vec<_> = strokes.iter().map(|s| fz.render(s)).collect();
        render.push(t.elapsed().as_secs_f64() / strokes.len() as f64 * 1e6);
        let t = Instant::now();
        let mut total = 0usize;
        for im in &imgs {
            total += fz.hog(im)?.len();
        }
        hog.push(t.elapsed().as_secs_f64() / strokes.len() as f64 * 1e6);
        if total != imgs.len() * fz.hog_dim() {
            return Err(Error::invalid(format!(
                "HoG gave {total} values for {} images of {}",
                imgs.len(),
                fz.hog_dim()
            )));
        }
    }
    let mut out = vec![format!(
        "{} symbols: render {:.1} us, HoG ({} values) {:.1} us per symbol (median of {repeats})",
        strokes.len(),
        median(render),
        fz.hog_dim(),
        median(hog)
    )];
    for dir in dirs {
        let mut load = Vec::new();
        let mut n = 0;
        for _ in 0..repeats {
            let t = Instant::now();
            let ds = Dataset::load(dir)?;
            load.push(t.elapsed().as_secs_f64() * 1e3);
            n = ds.meta.symbols;
        }
        out.push(format!(
            "load {} ({n} symbols): {:.1} ms (median of {repeats})",
            dir.display(),
            median(load)
        ));
    }
    Ok(out)
}

/// One line per dataset: the three baselines' test accuracy from HoG alone.
pub fn baselines(dirs: &[&Path]) -> Result<Vec<String>> {
    dirs.iter()
        .map(|dir| {
            let ds = Dataset::load(dir)?;
            let (c, n) = nearest_centroid_accuracy(&ds, Split::Test, true);
            let (nn, _) = nearest_neighbour_accuracy(&ds, Split::Test);
            let (lr, _) = logistic_regression_accuracy(&ds, Split::Test, &LogRegOptions::default());
            Ok(format!(
                "{} ({} classes, {n} test symbols): nearest centroid {c:.3}, 1-NN {nn:.3}, \
                 logistic regression {lr:.3}",
                ds.meta.name,
                ds.meta.classes.len()
            ))
        })
        .collect()
}
