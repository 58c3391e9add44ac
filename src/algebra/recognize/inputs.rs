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

/// Columns of [`context_rows`]: the symbol's own vertical position, then for its left and right
/// neighbours each a presence flag, their centre's height above it, their log height ratio and
/// the horizontal gap.
pub const CONTEXT_DIM: usize = 2 + 2 * 4;
const X_MIN: usize = 0;
const Y_MIN: usize = 1;
const Y_CENTRE: usize = 4;

/// Classifier inputs: HoG row followed by width, height, log aspect ratio, then the online
/// features `ink` (which may have no columns).
pub fn inputs(
    hog: ArrayView2<f32>,
    geometry: ArrayView2<f32>,
    ink: ArrayView2<f32>,
) -> Result<Array2<f32>> {
    inputs_with(hog, geometry, ink, false)
}

/// The neighbour geometry of one expression's symbols (rows of `geometry` in x-min order):
/// what tells a comma from a 1 or a c from a C is where and how large the symbol is beside the
/// symbols around it.
pub fn context_rows(geometry: ArrayView2<f32>) -> Array2<f32> {
    let n = geometry.nrows();
    let mut c = Array2::zeros((n, CONTEXT_DIM));
    for i in 0..n {
        let g = geometry.row(i);
        c[[i, 0]] = g[Y_MIN];
        c[[i, 1]] = g[Y_CENTRE];
        for (k, j) in [i.checked_sub(1), (i + 1 < n).then_some(i + 1)]
            .into_iter()
            .enumerate()
        {
            let Some(j) = j else { continue };
            let o = geometry.row(j);
            let at = 2 + 4 * k;
            c[[i, at]] = 1.0;
            c[[i, at + 1]] = g[Y_CENTRE] - o[Y_CENTRE];
            c[[i, at + 2]] = ((o[HEIGHT] + 1e-2) / (g[HEIGHT] + 1e-2)).ln();
            c[[i, at + 3]] = if k == 0 {
                g[X_MIN] - (o[X_MIN] + o[WIDTH])
            } else {
                o[X_MIN] - (g[X_MIN] + g[WIDTH])
            };
        }
    }
    c
}

/// [`inputs`], with the [`context_rows`] of `geometry` (one expression's) after the box shape
/// when `context`.
pub fn inputs_with(
    hog: ArrayView2<f32>,
    geometry: ArrayView2<f32>,
    ink: ArrayView2<f32>,
    context: bool,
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
    let ctx = if context { CONTEXT_DIM } else { 0 };
    let mut x = Array2::zeros((n, h + SHAPE_DIM + ctx + ink.ncols()));
    x.slice_mut(s![.., ..h]).assign(&hog);
    x.slice_mut(s![.., h + SHAPE_DIM + ctx..]).assign(&ink);
    if context {
        x.slice_mut(s![.., h + SHAPE_DIM..h + SHAPE_DIM + ctx])
            .assign(&context_rows(geometry));
    }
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
    symbol_rows_with(symbols, hog_dim, ink_dim, false)
}

/// [`symbol_rows`], with [`context_rows`] when `context` (the symbols must then be one
/// expression's, in order).
fn symbol_rows_with<'a>(
    symbols: impl IntoIterator<Item = &'a Symbol>,
    hog_dim: usize,
    ink_dim: usize,
    context: bool,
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
    Ok((inputs_with(hog.view(), geo.view(), ink.view(), context)?, y))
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
    /// [`context_rows`] after the box shape.
    pub context: bool,
}

impl Columns {
    /// Online features only: the MLP recognizer's rows.
    pub fn ink(ink: usize) -> Columns {
        Columns {
            ink,
            ..Columns::default()
        }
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
        context: cfg.context,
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
    let (x, y) = if cols.context {
        // Neighbours are an expression's: its rows are built from all its symbols, and
        // those `keep` drops are dropped after.
        let width = ds.meta.hog_dim + SHAPE_DIM + CONTEXT_DIM + cols.ink;
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for e in expressions.clone() {
            let (x, ye) = symbol_rows_with(&e.symbols, ds.meta.hog_dim, cols.ink, true)?;
            for (k, s) in e.symbols.iter().enumerate() {
                if keep(s) {
                    rows.extend(x.row(k).iter().copied());
                    y.push(ye[k]);
                }
            }
        }
        let x = Array2::from_shape_vec((y.len(), width), rows)
            .map_err(|e| Error::invalid(format!("recognizer: {e}")))?;
        (x, y)
    } else {
        let symbols = expressions
            .clone()
            .into_iter()
            .flat_map(|e| &e.symbols)
            .filter(|s| keep(s));
        symbol_rows(symbols, ds.meta.hog_dim, cols.ink)?
    };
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

/// Each column's training mean and inverse spread (spreads below 1e-3 read as 1e-3): the
/// standardisation both recognizer stages fit on their training rows.
pub fn standardisation(x: ArrayView2<f32>) -> (Vec<f32>, Vec<f32>) {
    let mean = x
        .mean_axis(ndarray::Axis(0))
        .map_or_else(Vec::new, |m| m.to_vec());
    let scale = x
        .std_axis(ndarray::Axis(0), 0.0)
        .iter()
        .map(|&s| 1.0 / s.max(1e-3))
        .collect();
    (mean, scale)
}

/// `x` standardised by [`standardisation`]'s `mean` and `scale`, in row-major layout (the
/// networks read rows as contiguous slices).
pub fn standardised(x: ArrayView2<f32>, mean: &[f32], scale: &[f32]) -> Array2<f32> {
    let mut z = x.as_standard_layout().into_owned();
    for mut row in z.rows_mut() {
        for ((v, m), s) in row.iter_mut().zip(mean).zip(scale) {
            *v = (*v - m) * s;
        }
    }
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    /// "x , 1": a comma sits low and small beside its neighbours, a 1 as high as the x.
    #[test]
    fn context_rows_give_each_symbol_its_neighbours_place_and_size() {
        // x_min, y_min, width, height, y_centre (in median heights from the median centre).
        let g = ndarray::arr2(&[
            [0.0, -0.5, 1.0, 1.0, 0.0],
            [1.2, 0.3, 0.2, 0.3, 0.45],
            [1.6, -0.5, 0.3, 1.0, 0.0],
        ]);
        let c = context_rows(g.view());
        assert_eq!(c.dim(), (3, CONTEXT_DIM));
        let comma = c.row(1);
        assert_eq!((comma[0], comma[1]), (0.3, 0.45));
        // Left neighbour (the x): present, its centre 0.45 above, 1/0.3 as high, 0.2 away.
        assert_eq!(comma[2], 1.0);
        assert!((comma[3] - 0.45).abs() < 1e-6);
        assert!((comma[4] - (1.01f32 / 0.31).ln()).abs() < 1e-5);
        assert!((comma[5] - 0.2).abs() < 1e-6);
        // Right neighbour (the 1): 0.2 away.
        assert_eq!(comma[6], 1.0);
        assert!((comma[9] - 0.2).abs() < 1e-6);
        // The first symbol has no left neighbour, the last no right one.
        assert_eq!(&c.row(0).to_vec()[2..6], &[0.0; 4]);
        assert_eq!(&c.row(2).to_vec()[6..], &[0.0; 4]);
        // Inputs with context: HoG, shape, context, ink.
        let hog = Array2::from_elem((3, 2), 7.0);
        let ink = Array2::from_elem((3, 1), 9.0);
        let x = inputs_with(hog.view(), g.view(), ink.view(), true).unwrap();
        assert_eq!(x.ncols(), 2 + SHAPE_DIM + CONTEXT_DIM + 1);
        assert_eq!(
            x.row(1).to_vec()[2 + SHAPE_DIM..2 + SHAPE_DIM + CONTEXT_DIM],
            comma.to_vec()
        );
        assert_eq!(x[[1, x.ncols() - 1]], 9.0);
    }
}
