//! The convolutional recognizer ([`ConvSettings`]): its rasters as classifier columns, and its
//! fit (Adam on cross-entropy over seeded minibatches of distorted rasters, a cosine learning
//! rate, the two halves of each minibatch on two threads).

use image::GrayImage;
use ndarray::{Array2, ArrayView2};
use rand::rngs::StdRng;
use rand::SeedableRng;

use super::augment::distort;
use super::config::{ConvSettings, RecognizerConfig};
use super::mlp_fit::shuffle;
use crate::algebra::dataset::{Dataset, Expression};
use crate::algebra::ink::{INK_DIM, INK_POINTS, POINT_DIM};
use crate::error::{Error, Result};
use crate::nn::convnet::{ConvNet, ConvNetConfig, SequenceConfig};
use crate::nn::AdamConfig;

/// A raster's pixels as the network reads them: ink 1, paper 0, row-major.
pub fn raster_row(img: &GrayImage) -> Vec<f32> {
    img.pixels().map(|p| 1.0 - p.0[0] as f32 / 255.0).collect()
}

/// The rasters of `expressions`' symbols, in order, one row each (`size * size` wide), the
/// symbols kept by `keep`.
pub fn raster_rows<'a>(
    ds: &Dataset,
    expressions: impl IntoIterator<Item = &'a Expression>,
    keep: impl Fn(&crate::algebra::dataset::Symbol) -> bool,
) -> Result<Array2<f32>> {
    let size = ds.meta.image_size as usize;
    let mut rows = Vec::new();
    let mut n = 0;
    for e in expressions {
        let images = ds.images_of(e)?;
        for (s, img) in e.symbols.iter().zip(&images) {
            if keep(s) {
                rows.extend(raster_row(img));
                n += 1;
            }
        }
    }
    Array2::from_shape_vec((n, size * size), rows).map_err(|e| Error::invalid(e.to_string()))
}

/// The network a recognizer with `conv` builds for `side` side inputs, the last `ink_dim` of
/// them the online features, over `size`-pixel rasters.
pub fn network(
    cfg: &RecognizerConfig,
    conv: &ConvSettings,
    size: usize,
    side: usize,
    ink_dim: usize,
    classes: usize,
) -> Result<ConvNetConfig> {
    let sequence = if conv.pen.is_empty() {
        None
    } else if ink_dim != INK_DIM || side < ink_dim {
        return Err(Error::invalid(format!(
            "recognizer.conv.pen reads the {INK_DIM} online features, the rows have {ink_dim}"
        )));
    } else {
        // The online features open with the resampled path, point-major.
        Some(SequenceConfig {
            start: side - ink_dim,
            steps: INK_POINTS,
            dims: POINT_DIM,
            channels: conv.pen.clone(),
            kernel: conv.pen_kernel,
        })
    };
    Ok(ConvNetConfig {
        size,
        channels: conv.channels.clone(),
        kernel: conv.kernel,
        side,
        hidden: cfg.hidden.clone(),
        classes,
        sequence,
    })
}

/// One network fitted from `seed` to standardised side rows `side` and rasters `pixels`.
pub fn train(
    net: &ConvNet,
    side: ArrayView2<f32>,
    pixels: ArrayView2<f32>,
    y: &[usize],
    cfg: &RecognizerConfig,
    conv: &ConvSettings,
    seed: u64,
) -> Result<Vec<f32>> {
    let n = side.nrows();
    let size = net.config.size;
    let mut params: Vec<f32> = net.init_params(seed);
    let mut adam = AdamConfig {
        lr: cfg.lr,
        clip_norm: Some(10.0),
        ..AdamConfig::default()
    }
    .build(params.len())?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5ec0_91e5);
    let mut order: Vec<usize> = (0..n).collect();
    let steps = cfg.epochs * n.div_ceil(cfg.batch);
    let mut step = 0usize;
    for epoch in 0..cfg.epochs {
        shuffle(&mut order, &mut rng);
        for chunk in order.chunks(cfg.batch) {
            let b = chunk.len();
            let mut px = Array2::zeros((b, size * size));
            let mut sd = Array2::zeros((b, side.ncols()));
            let mut labels = Vec::with_capacity(b);
            for (k, &i) in chunk.iter().enumerate() {
                let row = pixels.row(i).to_vec();
                let row = if conv.augment > 0.0 {
                    distort(&row, size, conv.augment as f32, &mut rng)
                } else {
                    row
                };
                px.row_mut(k).assign(&ndarray::ArrayView1::from(&row[..]));
                sd.row_mut(k).assign(&side.row(i));
                labels.push(y[i]);
            }
            let (loss, grad) = net.loss_and_gradient_halves(
                &params,
                px.view(),
                sd.view(),
                &labels,
                1.0 / b as f32,
            )?;
            if !loss.is_finite() || grad.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(format!(
                    "recognizer: non-finite loss or gradient in epoch {epoch}"
                )));
            }
            // Cosine decay to zero over the run: the last epochs settle what augmentation shook.
            let scale = 0.5 * (1.0 + (std::f64::consts::PI * step as f64 / steps as f64).cos());
            adam.step_scaled(&mut params, &grad, scale)?;
            step += 1;
            let decay = (cfg.lr * scale * cfg.weight_decay) as f32;
            if decay > 0.0 {
                params.iter_mut().for_each(|p| *p -= decay * *p);
            }
        }
    }
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::algebra::recognize::{accuracy, Columns, SymbolClassifier};
    use ndarray::s;
    use rand::RngExt;
    use rand_distr::{Distribution, Normal};

    /// Rows of three raster classes (a vertical, a horizontal and a diagonal stroke, shifted
    /// and noisy) in 12x12 pixels, after four side columns that carry no class information.
    fn strokes(n: usize, seed: u64) -> (Array2<f32>, Vec<usize>) {
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0f32, 0.1).unwrap();
        let side = 4;
        let mut x = Array2::zeros((n, side + 144));
        let mut y = Vec::new();
        for i in 0..n {
            let c = i % 3;
            let off = rng.random_range(3..9usize);
            for t in 2..10 {
                let (r, col) = match c {
                    0 => (t, off),
                    1 => (off, t),
                    _ => (t, (t + off).saturating_sub(4).min(11)),
                };
                x[[i, side + r * 12 + col]] = 1.0;
            }
            for j in 0..side {
                x[[i, j]] = noise.sample(&mut rng) + 1.0;
            }
            for j in side..side + 144 {
                x[[i, j]] += noise.sample(&mut rng);
            }
            y.push(c);
        }
        (x, y)
    }

    fn small() -> RecognizerConfig {
        RecognizerConfig {
            hidden: vec![16],
            epochs: 15,
            batch: 16,
            lr: 3e-3,
            conv: Some(ConvSettings {
                channels: vec![4, 8],
                kernel: 3,
                augment: 0.5,
                ..ConvSettings::default()
            }),
            ..RecognizerConfig::default()
        }
    }

    #[test]
    fn learns_shapes_from_rasters_and_is_seeded() {
        let (x, y) = strokes(240, 1);
        let classes: Vec<String> = ["|", "-", "/"].map(String::from).to_vec();
        let cols = Columns {
            raster: 12,
            ..Columns::default()
        };
        let fit = |seed| SymbolClassifier::fit(x.view(), &y, classes.clone(), cols, &small(), seed);
        let clf = fit(7).unwrap();
        assert_eq!(clf.raster(), 12);
        assert_eq!(clf.input_dim(), 4 + 144);
        let (xt, yt) = strokes(90, 2);
        let acc = accuracy(&clf, xt.view(), &yt).unwrap();
        assert!(acc > 0.95, "held-out accuracy {acc}");
        let p = clf.posteriors(xt.view()).unwrap();
        assert_eq!(
            fit(7).unwrap().posteriors(xt.view()).unwrap(),
            p,
            "same seed, same classifier"
        );
        assert_ne!(fit(8).unwrap().posteriors(xt.view()).unwrap(), p);
        let back: SymbolClassifier =
            serde_json::from_str(&serde_json::to_string(&clf).unwrap()).unwrap();
        assert_eq!(back.posteriors(xt.view()).unwrap(), p);
        // Without its raster columns, or given rasters it was not built for: an error.
        assert!(clf.posteriors(xt.slice(s![.., ..4])).is_err());
        let mlp = RecognizerConfig {
            conv: None,
            ..small()
        };
        let err = SymbolClassifier::fit(x.view(), &y, classes.clone(), cols, &mlp, 1)
            .unwrap_err()
            .to_string();
        assert!(err.contains("an MLP with 12-pixel rasters"), "{err}");
    }

    #[test]
    fn bad_conv_settings_name_their_key() {
        for (conv, key) in [
            (
                ConvSettings {
                    channels: vec![],
                    ..ConvSettings::default()
                },
                "recognizer.conv.channels",
            ),
            (
                ConvSettings {
                    kernel: 4,
                    ..ConvSettings::default()
                },
                "recognizer.conv.kernel",
            ),
            (
                ConvSettings {
                    augment: f64::NAN,
                    ..ConvSettings::default()
                },
                "recognizer.conv.augment",
            ),
            (
                ConvSettings {
                    pen: vec![8, 0],
                    ..ConvSettings::default()
                },
                "recognizer.conv.pen",
            ),
            (
                ConvSettings {
                    pen_kernel: 6,
                    ..ConvSettings::default()
                },
                "recognizer.conv.pen_kernel",
            ),
        ] {
            let cfg = RecognizerConfig {
                conv: Some(conv),
                ..RecognizerConfig::default()
            };
            let err = cfg.validate().unwrap_err().to_string();
            assert!(err.contains(key), "{err}");
        }
    }

    #[test]
    fn the_pen_encoder_needs_the_online_features() {
        let pen = ConvSettings {
            pen: vec![8],
            ..ConvSettings::default()
        };
        let cfg = RecognizerConfig {
            conv: Some(pen),
            ..RecognizerConfig::default()
        };
        let err = cfg.validate().unwrap_err().to_string();
        assert!(
            err.contains("recognizer.conv.pen") && err.contains("ink"),
            "{err}"
        );
        let with_ink = RecognizerConfig { ink: true, ..cfg };
        with_ink.validate().unwrap();
        let c = with_ink.conv.as_ref().unwrap();
        let net = network(&with_ink, c, 32, 10 + INK_DIM, INK_DIM, 5).unwrap();
        let q = net.sequence.as_ref().unwrap();
        assert_eq!((q.start, q.steps, q.dims), (10, INK_POINTS, POINT_DIM));
        net.build().unwrap();
        assert!(network(&with_ink, c, 32, 10, 0, 5).is_err());
    }
}
