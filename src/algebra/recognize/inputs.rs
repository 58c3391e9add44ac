//! The classifier's input rows: HoG, box shape and optionally online features per symbol,
//! from arrays or from a dataset's symbols.

use ndarray::{s, Array2, ArrayView2};

use super::config::RecognizerConfig;
use crate::algebra::dataset::{Dataset, Split, Symbol};
use crate::algebra::features::GEOMETRY_DIM;
use crate::error::{Error, Result};

/// Width, height, log aspect ratio.
pub const SHAPE_DIM: usize = 3;
/// Columns of the geometry rows the classifier reads (see `dataset::GEOMETRY_NAMES`).
const WIDTH: usize = 2;
const HEIGHT: usize = 3;

/// Classifier inputs: HoG row followed by width, height, log aspect ratio, then the online
/// features `ink` (which may have no columns).
pub fn inputs(
    hog: ArrayView2<f32>,
    geometry: ArrayView2<f32>,
    ink: ArrayView2<f32>,
) -> Result<Array2<f32>> {
    if hog.nrows() != geometry.nrows() || geometry.ncols() <= HEIGHT || ink.nrows() != hog.nrows() {
        return Err(Error::invalid(format!(
            "recognizer: {} HoG rows against a geometry of shape {:?} and {} online feature rows",
            hog.nrows(),
            geometry.dim(),
            ink.nrows()
        )));
    }
    let (n, h) = hog.dim();
    let mut x = Array2::zeros((n, h + SHAPE_DIM + ink.ncols()));
    x.slice_mut(s![.., ..h]).assign(&hog);
    x.slice_mut(s![.., h + SHAPE_DIM..]).assign(&ink);
    for i in 0..n {
        let (w, ht) = (geometry[[i, WIDTH]], geometry[[i, HEIGHT]]);
        x[[i, h]] = w;
        x[[i, h + 1]] = ht;
        x[[i, h + 2]] = ((w + 1e-2) / (ht + 1e-2)).ln();
    }
    Ok(x)
}

/// Classifier inputs and class ids of `symbols`, in order, with their `ink_dim` online
/// features (0: none).
pub fn symbol_rows<'a>(
    symbols: impl IntoIterator<Item = &'a Symbol>,
    hog_dim: usize,
    ink_dim: usize,
) -> Result<(Array2<f32>, Vec<usize>)> {
    let symbols: Vec<&Symbol> = symbols.into_iter().collect();
    let mut hog = Array2::zeros((symbols.len(), hog_dim));
    let mut geo = Array2::zeros((symbols.len(), GEOMETRY_DIM));
    let mut ink = Array2::zeros((symbols.len(), ink_dim));
    for (i, s) in symbols.iter().enumerate() {
        hog.row_mut(i)
            .assign(&ndarray::ArrayView1::from(&s.features[..hog_dim]));
        geo.row_mut(i)
            .assign(&ndarray::ArrayView1::from(&s.geometry[..]));
        if ink_dim > 0 {
            if s.ink.len() != ink_dim {
                return Err(Error::invalid(format!(
                    "recognizer: symbol {} has {} online features, expected {ink_dim}",
                    s.source_id,
                    s.ink.len()
                )));
            }
            ink.row_mut(i)
                .assign(&ndarray::ArrayView1::from(&s.ink[..]));
        }
    }
    let y = symbols.iter().map(|s| s.class_id).collect();
    Ok((inputs(hog.view(), geo.view(), ink.view())?, y))
}

/// The online feature columns a recognizer with `cfg` reads on `ds`: an error when it asks
/// for them and the dataset has none.
pub fn ink_dim_for(ds: &Dataset, cfg: &RecognizerConfig) -> Result<usize> {
    match (cfg.ink, ds.meta.ink_dim) {
        (false, _) => Ok(0),
        (true, 0) => Err(Error::invalid(format!(
            "dataset {} has no online pen features (prepared before them): import it again, \
             or set the recognizer's `ink = false`",
            ds.meta.name
        ))),
        (true, d) => Ok(d),
    }
}

/// [`symbol_rows`] of every symbol of `split`.
pub fn split_rows(ds: &Dataset, split: Split, ink_dim: usize) -> Result<(Array2<f32>, Vec<usize>)> {
    symbol_rows(
        ds.split(split).flat_map(|e| &e.symbols),
        ds.meta.hog_dim,
        ink_dim,
    )
}
