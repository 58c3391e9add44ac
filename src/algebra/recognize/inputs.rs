//! The classifier's input rows: HoG, box shape and optionally online features per symbol,
//! from arrays or from a dataset's symbols.

use ndarray::{s, Array2, ArrayView2};

use super::config::RecognizerConfig;
use crate::algebra::dataset::{Dataset, Expression, Split, Symbol};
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

/// The column groups a recognizer's rows end with: `ink` online features, then the pixels
/// of a `raster x raster` image (0: none, for the MLP recognizer).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Columns {
    pub ink: usize,
    pub raster: usize,
}

impl Columns {
    /// Online features only: the MLP recognizer's rows.
    pub fn ink(ink: usize) -> Columns {
        Columns { ink, raster: 0 }
    }
}

/// The columns a recognizer with `cfg` reads on `ds` (see [`ink_dim_for`]); its raster is
/// the dataset's symbol image.
pub fn columns_for(ds: &Dataset, cfg: &RecognizerConfig) -> Result<Columns> {
    Ok(Columns {
        ink: ink_dim_for(ds, cfg)?,
        raster: if cfg.conv.is_some() {
            ds.meta.image_size as usize
        } else {
            0
        },
    })
}

/// [`symbol_rows`] of the symbols of `expressions` that `keep` keeps, followed by their
/// rasters when `cols` has them.
pub fn expression_rows<'a>(
    ds: &Dataset,
    expressions: impl IntoIterator<Item = &'a Expression> + Clone,
    keep: impl Fn(&Symbol) -> bool + Copy,
    cols: Columns,
) -> Result<(Array2<f32>, Vec<usize>)> {
    let symbols = expressions
        .clone()
        .into_iter()
        .flat_map(|e| &e.symbols)
        .filter(|s| keep(s));
    let (x, y) = symbol_rows(symbols, ds.meta.hog_dim, cols.ink)?;
    if cols.raster == 0 {
        return Ok((x, y));
    }
    if cols.raster != ds.meta.image_size as usize {
        return Err(Error::invalid(format!(
            "recognizer: {}-pixel rasters, dataset {} has {}-pixel images",
            cols.raster, ds.meta.name, ds.meta.image_size
        )));
    }
    let px = super::conv::raster_rows(ds, expressions, keep)?;
    let x = ndarray::concatenate(ndarray::Axis(1), &[x.view(), px.view()])
        .map_err(|e| Error::invalid(format!("recognizer: {e}")))?;
    Ok((x, y))
}

/// [`expression_rows`] of every symbol of `split`.
pub fn split_rows(ds: &Dataset, split: Split, cols: Columns) -> Result<(Array2<f32>, Vec<usize>)> {
    let es: Vec<&Expression> = ds.split(split).collect();
    expression_rows(ds, es.iter().copied(), |_| true, cols)
}
