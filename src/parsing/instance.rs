//! One sentence to parse: per-token appearance features, optional geometry and online pen
//! features, and the gold tree; with the matrices they are read from.

use crate::error::{Error, Result};
use crate::parsing::tree::DepTree;
use ndarray::{Array2, ArrayView1};

/// Columns of a token's geometry row, as the algebra data provides it: x-min, y-min, width,
/// height, vertical centre, in units of the expression's median symbol height.
pub const GEOMETRY_DIM: usize = 5;
pub(crate) const X_MIN: usize = 0;
pub(crate) const Y_MIN: usize = 1;
pub(crate) const WIDTH: usize = 2;
pub(crate) const HEIGHT: usize = 3;
pub(crate) const Y_CENTRE: usize = 4;

/// One sentence: per-token appearance features, optional geometry, and the gold tree.
#[derive(Clone, Debug)]
pub struct ParseInstance {
    pub id: String,
    /// `n x appearance_dim` (HoG for handwriting).
    pub appearance: Array2<f32>,
    /// `n x GEOMETRY_DIM`, or `0 x GEOMETRY_DIM` when the data has none.
    pub geometry: Array2<f32>,
    /// `n x ink_dim` online pen features for the symbol recognizer, or `n x 0` without them.
    /// The parser's observations never read them.
    pub ink: Array2<f32>,
    /// `n x (size * size)` symbol rasters (ink 1, paper 0) for a convolutional recognizer, or
    /// `n x 0` without them. The parser's observations never read them.
    pub raster: Array2<f32>,
    pub gold: DepTree,
}

impl ParseInstance {
    pub fn new(
        id: impl Into<String>,
        appearance: Array2<f32>,
        geometry: Option<Array2<f32>>,
        gold: DepTree,
    ) -> Result<Self> {
        let id = id.into();
        let n = gold.len();
        if appearance.nrows() != n {
            return Err(Error::invalid(format!(
                "{id}: {} feature rows for {n} tokens",
                appearance.nrows()
            )));
        }
        let geometry = geometry.unwrap_or_else(|| Array2::zeros((0, GEOMETRY_DIM)));
        if geometry.nrows() != 0 && geometry.dim() != (n, GEOMETRY_DIM) {
            return Err(Error::invalid(format!(
                "{id}: geometry has shape {:?}, expected ({n}, {GEOMETRY_DIM})",
                geometry.dim()
            )));
        }
        if appearance
            .iter()
            .chain(geometry.iter())
            .any(|v| !v.is_finite())
        {
            return Err(Error::invalid(format!(
                "{id}: a feature is NaN or infinite"
            )));
        }
        Ok(ParseInstance {
            id,
            appearance,
            geometry,
            ink: Array2::zeros((n, 0)),
            raster: Array2::zeros((n, 0)),
            gold,
        })
    }

    /// The instance with online features `ink` (one row per token) for its recognizer.
    pub fn with_ink(mut self, ink: Array2<f32>) -> Result<Self> {
        if ink.nrows() != self.len() {
            return Err(Error::invalid(format!(
                "{}: {} online feature rows for {} tokens",
                self.id,
                ink.nrows(),
                self.len()
            )));
        }
        if ink.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "{}: an online feature is NaN or infinite",
                self.id
            )));
        }
        self.ink = ink;
        Ok(self)
    }

    /// The instance with symbol rasters `raster` (one row per token) for its recognizer.
    pub fn with_raster(mut self, raster: Array2<f32>) -> Result<Self> {
        if raster.nrows() != self.len() {
            return Err(Error::invalid(format!(
                "{}: {} rasters for {} tokens",
                self.id,
                raster.nrows(),
                self.len()
            )));
        }
        self.raster = raster;
        Ok(self)
    }

    pub fn len(&self) -> usize {
        self.gold.len()
    }

    pub fn is_empty(&self) -> bool {
        self.gold.is_empty()
    }

    /// A sentence to parse that has no gold tree. The task needs one for its expert, so a
    /// chain (each token headed by the one before) stands in: parses of it are real, its
    /// costs and scores are meaningless.
    pub fn to_parse(
        id: impl Into<String>,
        appearance: Array2<f32>,
        geometry: Option<Array2<f32>>,
    ) -> Result<Self> {
        let n = appearance.nrows();
        if n == 0 {
            return Err(Error::invalid(format!("{}: nothing to parse", id.into())));
        }
        let chain = DepTree::new((0..n).collect(), None).expect("a chain is a tree");
        ParseInstance::new(id, appearance, geometry, chain)
    }
}

/// Appearance (the first `hog_dim` stored features) and geometry matrices from per-symbol
/// rows, as both prepared datasets and raw ink provide them.
pub fn feature_arrays<'a>(
    id: &str,
    rows: impl ExactSizeIterator<Item = (&'a [f32], &'a [f32; GEOMETRY_DIM])>,
    hog_dim: usize,
) -> Result<(Array2<f32>, Array2<f32>)> {
    let n = rows.len();
    let mut appearance = Array2::zeros((n, hog_dim));
    let mut geometry = Array2::zeros((n, GEOMETRY_DIM));
    for (i, (features, geo)) in rows.enumerate() {
        if features.len() < hog_dim {
            return Err(Error::invalid(format!(
                "{id}: symbol {} has {} features, fewer than the {hog_dim} HoG values",
                i + 1,
                features.len()
            )));
        }
        appearance
            .row_mut(i)
            .assign(&ArrayView1::from(&features[..hog_dim]));
        geometry.row_mut(i).assign(&ArrayView1::from(&geo[..]));
    }
    Ok((appearance, geometry))
}

/// Per-symbol online feature rows as a matrix (zero columns when the rows are empty).
pub fn ink_array<'a>(
    id: &str,
    rows: impl ExactSizeIterator<Item = &'a [f32]>,
) -> Result<Array2<f32>> {
    let n = rows.len();
    let mut values = Vec::new();
    let mut width = None;
    for (i, r) in rows.enumerate() {
        if *width.get_or_insert(r.len()) != r.len() {
            return Err(Error::invalid(format!(
                "{id}: symbol {} has {} online features, symbol 1 has {}",
                i + 1,
                r.len(),
                width.unwrap_or(0)
            )));
        }
        values.extend_from_slice(r);
    }
    Array2::from_shape_vec((n, width.unwrap_or(0)), values)
        .map_err(|e| Error::invalid(format!("{id}: {e}")))
}
