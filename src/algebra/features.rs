//! Per-symbol features: HoG of the rendered image (imageproc) and the symbol's geometry.
//!
//! HoG defaults for a 32x32 image: 9 unsigned orientations, 8-pixel cells (a 4x4 grid),
//! blocks of 2x2 cells with stride 1 (3x3 = 9 blocks), each block L2-normalised by imageproc:
//! 9 * 4 * 9 = **324** values. With the 5 geometry values a symbol has **329** features.
//! imageproc returns an empty vector in release builds when blocks do not fit the cell grid,
//! so [`Featurizer::new`] validates the options and the output length once.

use image::GrayImage;
use imageproc::hog::{hog, HogOptions, HogSpec};
use serde::{Deserialize, Serialize};

use super::convert::BBox;
use super::render::{render_symbol, RenderOptions};
use crate::{Error, Result};

/// Geometry features of a symbol, in this order.
pub const GEOMETRY_NAMES: [&str; 5] = ["x_min", "y_min", "width", "height", "y_centre"];
pub const GEOMETRY_DIM: usize = 5;

/// HoG settings (imageproc's `HogOptions`, serialisable).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HogConfig {
    pub orientations: usize,
    pub signed: bool,
    pub cell_side: usize,
    pub block_side: usize,
    pub block_stride: usize,
}

impl Default for HogConfig {
    fn default() -> Self {
        HogConfig {
            orientations: 9,
            signed: false,
            cell_side: 8,
            block_side: 2,
            block_stride: 1,
        }
    }
}

impl HogConfig {
    fn options(&self) -> HogOptions {
        HogOptions::new(
            self.orientations,
            self.signed,
            self.cell_side,
            self.block_side,
            self.block_stride,
        )
    }
}

/// Rasteriser + HoG with validated settings.
#[derive(Clone, Debug)]
pub struct Featurizer {
    pub render: RenderOptions,
    pub hog: HogConfig,
    hog_dim: usize,
}

impl Featurizer {
    /// Validates the settings and checks that HoG really returns the expected length.
    pub fn new(render: RenderOptions, hog_cfg: HogConfig) -> Result<Self> {
        render.validate()?;
        if hog_cfg.orientations < 2
            || hog_cfg.cell_side == 0
            || hog_cfg.block_side == 0
            || hog_cfg.block_stride == 0
        {
            return Err(Error::invalid(format!("invalid HoG options {hog_cfg:?}")));
        }
        let spec =
            HogSpec::from_options(render.size, render.size, hog_cfg.options()).map_err(|e| {
                Error::invalid(format!(
                    "HoG options {hog_cfg:?} on {}x{} images: {e}",
                    render.size, render.size
                ))
            })?;
        let hog_dim = spec.descriptor_length();
        let probe = render_symbol(&[vec![[0.0, 0.0], [1.0, 1.0]]], &render);
        let got =
            hog(&probe, hog_cfg.options()).map_err(|e| Error::invalid(format!("HoG: {e}")))?;
        if hog_dim == 0 || got.len() != hog_dim {
            return Err(Error::invalid(format!(
                "HoG options {hog_cfg:?} give {} values on {}x{} images, expected {hog_dim}",
                got.len(),
                render.size,
                render.size
            )));
        }
        Ok(Featurizer {
            render,
            hog: hog_cfg,
            hog_dim,
        })
    }

    pub fn hog_dim(&self) -> usize {
        self.hog_dim
    }

    /// HoG + geometry.
    pub fn dim(&self) -> usize {
        self.hog_dim + GEOMETRY_DIM
    }

    pub fn render(&self, strokes: &[Vec<[f64; 2]>]) -> GrayImage {
        render_symbol(strokes, &self.render)
    }

    /// HoG of an image of the configured size.
    pub fn hog(&self, img: &GrayImage) -> Result<Vec<f32>> {
        if img.dimensions() != (self.render.size, self.render.size) {
            return Err(Error::invalid(format!(
                "image is {}x{}, HoG is set up for {}x{}",
                img.width(),
                img.height(),
                self.render.size,
                self.render.size
            )));
        }
        let v = hog(img, self.hog.options()).map_err(|e| Error::invalid(format!("HoG: {e}")))?;
        debug_assert_eq!(v.len(), self.hog_dim);
        Ok(v)
    }
}

impl Default for Featurizer {
    fn default() -> Self {
        Featurizer::new(RenderOptions::default(), HogConfig::default())
            .expect("default settings are valid")
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Geometry of each symbol of an expression, from the boxes alone (never from the layout,
/// which a parser must not see): x-min relative to the expression's left edge, y-min and
/// vertical centre relative to the expression's baseline (the median of the symbols'
/// vertical centres; positive is lower, Y points down), width and height, all divided by the
/// expression's median symbol height (by the median of max(width, height) where that is 0).
pub fn geometry(boxes: &[BBox]) -> Vec<[f32; GEOMETRY_DIM]> {
    if boxes.is_empty() {
        return Vec::new();
    }
    let mut h: Vec<f64> = boxes.iter().map(|b| b.height()).collect();
    let mut unit = median(&mut h);
    if unit <= 0.0 {
        let mut e: Vec<f64> = boxes.iter().map(|b| b.width().max(b.height())).collect();
        unit = median(&mut e);
    }
    if unit <= 0.0 {
        unit = 1.0;
    }
    let left = boxes.iter().map(|b| b.x_min).fold(f64::MAX, f64::min);
    let mut yc: Vec<f64> = boxes.iter().map(|b| (b.y_min + b.y_max) / 2.0).collect();
    let base = median(&mut yc);
    boxes
        .iter()
        .map(|b| {
            [
                ((b.x_min - left) / unit) as f32,
                ((b.y_min - base) / unit) as f32,
                (b.width() / unit) as f32,
                (b.height() / unit) as f32,
                (((b.y_min + b.y_max) / 2.0 - base) / unit) as f32,
            ]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_dimension_and_determinism() {
        let f = Featurizer::default();
        assert_eq!((f.hog_dim(), f.dim()), (324, 329));
        let img = f.render(&[vec![[0.0, 0.0], [3.0, 9.0], [6.0, 0.0]]]);
        let (a, b) = (f.hog(&img).unwrap(), f.hog(&img).unwrap());
        assert_eq!(a, b);
        assert!(a.iter().any(|&v| v > 0.0) && a.iter().all(|v| v.is_finite()));
        assert!(f.hog(&GrayImage::new(16, 16)).is_err());
    }

    #[test]
    fn invalid_hog_options_are_refused() {
        let r = RenderOptions::default();
        let bad = HogConfig {
            cell_side: 6,
            ..Default::default()
        };
        assert!(Featurizer::new(r, bad).is_err());
        let bad = HogConfig {
            block_side: 5,
            ..Default::default()
        };
        assert!(Featurizer::new(r, bad).is_err());
        let f = Featurizer::new(RenderOptions { size: 48, ..r }, HogConfig::default()).unwrap();
        assert_eq!(f.hog_dim(), 5 * 5 * 4 * 9);
    }

    #[test]
    fn geometry_separates_superscripts() {
        let b = |x0: f64, y0: f64, x1: f64, y1: f64| BBox {
            x_min: x0,
            y_min: y0,
            x_max: x1,
            y_max: y1,
        };
        // x ^ 2 = 1 0: the digits and x 10 high, the raised 2 and the = 6 high.
        let g = geometry(&[
            b(0., 0., 8., 10.),
            b(9., -6., 13., 0.),
            b(15., 2., 22., 8.),
            b(24., 0., 27., 10.),
            b(29., 0., 35., 10.),
        ]);
        assert_eq!(g[0][0], 0.0);
        assert!(g[1][4] < -0.5 && g[0][4].abs() < 0.2, "{g:?}");
        assert!((g[0][3] - 1.0).abs() < 1e-6);
    }
}
