//! The recognizer's second stage: each symbol's class read again from the first stage's
//! posteriors of the symbol and of its neighbours in the expression (`[recognizer] neighbours =
//! true`).
//!
//! Why: the first stage sees one symbol (its raster, pen path and the neighbours' geometry), and
//! the pairs it confuses most look alike and sit alike (x against \times, | against 1): what
//! tells them apart is what stands beside them (a \times between two numbers, | in pairs). The
//! second stage reads the log posteriors of a window of [`WINDOW`] symbols on each side and
//! adds a correction to the symbol's own log posteriors: logits = log p + ReLU-layer(window),
//! the correction's output layer starting at zero, so that the stage starts as the first stage
//! and moves only where the neighbours tell (a plain MLP over the window, measured first, lost
//! test accuracy on crohme-all). It is fitted on the training split's out-of-fold first-stage
//! posteriors, so that it learns how far to trust posteriors as wrong as those of writers the
//! first stage never saw.

use ndarray::{s, Array2, ArrayView2, Axis};
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::config::RecognizerConfig;
use super::inputs::{standardisation, standardised};
use super::mlp_fit::shuffle;
use crate::error::{Error, Result};
use crate::nn::convnet::softmax_rows;
use crate::nn::{AdamConfig, Layout, Linear};

/// Neighbours read on each side.
pub const WINDOW: usize = 2;
/// Posteriors below this are read as it: the log of a zero is not an input.
const FLOOR: f32 = 1e-4;

/// The second stage's settings, a preset rather than knobs: one hidden layer of this width,
/// the first stage's learning rate, batch and weight decay, this many epochs.
const HIDDEN: usize = 256;
const EPOCHS: usize = 20;

/// Columns of [`window_rows`] for `classes` classes.
pub fn window_width(classes: usize) -> usize {
    (2 * WINDOW + 1) * classes + 2 * WINDOW
}

/// Per symbol of one expression (rows of `posteriors`, in x order): the log posteriors of the
/// symbol, then of each neighbour from the nearest left outwards and from the nearest right
/// outwards (zeros where there is none), then one flag per neighbour slot that is empty.
pub fn window_rows(posteriors: ArrayView2<f32>) -> Array2<f32> {
    let (n, c) = posteriors.dim();
    let mut x = Array2::zeros((n, window_width(c)));
    let offsets: Vec<isize> = std::iter::once(0)
        .chain((1..=WINDOW as isize).map(|k| -k))
        .chain(1..=WINDOW as isize)
        .collect();
    for i in 0..n {
        for (slot, &o) in offsets.iter().enumerate() {
            let j = i as isize + o;
            if (0..n as isize).contains(&j) {
                let logs = posteriors.row(j as usize).mapv(|p| p.max(FLOOR).ln());
                x.slice_mut(s![i, slot * c..(slot + 1) * c]).assign(&logs);
            } else {
                x[[i, offsets.len() * c + slot - 1]] = 1.0;
            }
        }
    }
    x
}

/// The fitted second stage: input standardisation, the correction's two layers' flat
/// parameters (hidden `w`, `b`, then output `w`, `b`), the class count.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NeighbourStage {
    mean: Vec<f32>,
    scale: Vec<f32>,
    hidden: usize,
    classes: usize,
    params: Vec<f32>,
}

/// The correction's layers over a flat parameter vector.
struct Layers {
    hidden: Linear,
    out: Linear,
    len: usize,
}

fn layers(inputs: usize, hidden: usize, classes: usize) -> Layers {
    let mut layout = Layout::new();
    let h = Linear::new(&mut layout, "hidden", inputs, hidden);
    let out = Linear::new(&mut layout, "out", hidden, classes);
    Layers {
        hidden: h,
        out,
        len: layout.len(),
    }
}

impl Layers {
    /// Logits: the own log posteriors (the window's first `classes` columns of `raw`) plus
    /// the correction of the standardised window `z`; and the hidden activations.
    fn forward(
        &self,
        flat: &[f32],
        z: ArrayView2<f32>,
        raw: ArrayView2<f32>,
    ) -> (Array2<f32>, Array2<f32>) {
        let mut h = self.hidden.forward(flat, z);
        h.mapv_inplace(|v| v.max(0.0));
        let c = self.out.outputs();
        let logits = self.out.forward(flat, h.view()) + raw.slice(s![.., ..c]);
        (logits, h)
    }

    /// Mean cross-entropy of `y` and its gradient.
    fn loss_and_gradient(
        &self,
        flat: &[f32],
        z: ArrayView2<f32>,
        raw: ArrayView2<f32>,
        y: &[usize],
    ) -> (f32, Vec<f32>) {
        let (mut p, h) = self.forward(flat, z, raw);
        softmax_rows(&mut p);
        let w = 1.0 / y.len() as f32;
        let mut loss = 0.0;
        for (k, &c) in y.iter().enumerate() {
            loss -= p[[k, c]].max(1e-30).ln() * w;
            p[[k, c]] -= 1.0;
        }
        p *= w;
        let mut grad = vec![0.0; self.len];
        self.out.w.view_mut(&mut grad).assign(&h.t().dot(&p));
        self.out
            .b
            .slice_mut(&mut grad)
            .copy_from_slice(p.sum_axis(Axis(0)).as_slice().expect("fresh"));
        let mut dh = p.dot(&self.out.w.view(flat).t());
        dh.zip_mut_with(&h, |g, &v| {
            if v <= 0.0 {
                *g = 0.0
            }
        });
        self.hidden.w.view_mut(&mut grad).assign(&z.t().dot(&dh));
        self.hidden
            .b
            .slice_mut(&mut grad)
            .copy_from_slice(dh.sum_axis(Axis(0)).as_slice().expect("fresh"));
        (loss, grad)
    }
}

impl NeighbourStage {
    /// Fits on the first stage's posteriors of whole expressions (`posteriors[e]`, one row per
    /// symbol in x order) and their symbols' classes: Adam on minibatch cross-entropy with the
    /// first stage's learning rate, batch and decoupled weight decay.
    pub fn fit(
        posteriors: &[ArrayView2<f32>],
        labels: &[Vec<usize>],
        cfg: &RecognizerConfig,
        seed: u64,
    ) -> Result<NeighbourStage> {
        let Some(classes) = posteriors.first().map(|p| p.ncols()) else {
            return Err(Error::invalid(
                "recognizer.neighbours: no training expression",
            ));
        };
        if posteriors.len() != labels.len()
            || posteriors
                .iter()
                .zip(labels)
                .any(|(p, y)| p.nrows() != y.len() || p.ncols() != classes)
        {
            return Err(Error::invalid(
                "recognizer.neighbours: posteriors and labels of different shapes",
            ));
        }
        let rows: Vec<Array2<f32>> = posteriors.iter().map(|p| window_rows(*p)).collect();
        let views: Vec<ArrayView2<f32>> = rows.iter().map(|r| r.view()).collect();
        let raw = ndarray::concatenate(Axis(0), &views)
            .map_err(|e| Error::invalid(format!("recognizer.neighbours: {e}")))?;
        drop(rows);
        let y: Vec<usize> = labels.iter().flatten().copied().collect();
        let n = raw.nrows();
        if n == 0 {
            return Err(Error::invalid("recognizer.neighbours: no training symbol"));
        }
        let (mean, scale) = standardisation(raw.view());
        let mut stage = NeighbourStage {
            mean,
            scale,
            hidden: HIDDEN,
            classes,
            params: Vec::new(),
        };
        let z = stage.standardise(&raw);
        let net = layers(raw.ncols(), HIDDEN, classes);
        let mut rng = StdRng::seed_from_u64(seed ^ 0x2e16);
        let mut params = vec![0.0f32; net.len];
        // The output layer stays zero: the stage starts as the first stage.
        net.hidden.init(&mut params, 2f64.sqrt(), &mut rng);
        let mut adam = AdamConfig {
            lr: cfg.lr,
            clip_norm: Some(10.0),
            ..AdamConfig::default()
        }
        .build(params.len())?;
        let decay = (cfg.lr * cfg.weight_decay) as f32;
        let mut order: Vec<usize> = (0..n).collect();
        for epoch in 0..EPOCHS {
            shuffle(&mut order, &mut rng);
            for chunk in order.chunks(cfg.batch) {
                let zb = z.select(Axis(0), chunk);
                let rb = raw.select(Axis(0), chunk);
                let yb: Vec<usize> = chunk.iter().map(|&i| y[i]).collect();
                let (loss, grad) = net.loss_and_gradient(&params, zb.view(), rb.view(), &yb);
                if !loss.is_finite() || grad.iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid(format!(
                        "recognizer.neighbours: non-finite loss or gradient in epoch {epoch}"
                    )));
                }
                adam.step(&mut params, &grad)?;
                if decay > 0.0 {
                    params.iter_mut().for_each(|p| *p -= decay * *p);
                }
            }
        }
        stage.params = params;
        Ok(stage)
    }

    fn standardise(&self, x: &Array2<f32>) -> Array2<f32> {
        standardised(x.view(), &self.mean, &self.scale)
    }

    /// The posteriors of one expression's symbols read again beside their neighbours'.
    pub fn apply(&self, posteriors: ArrayView2<f32>) -> Result<Array2<f32>> {
        let (n, c) = posteriors.dim();
        let width = window_width(c);
        let net = layers(width, self.hidden, self.classes);
        if c != self.classes || width != self.mean.len() || net.len != self.params.len() {
            return Err(Error::invalid(format!(
                "recognizer.neighbours reads {} classes ({} parameters), got posteriors of {c} \
                 classes",
                self.classes,
                self.params.len()
            )));
        }
        if n == 0 {
            return Ok(Array2::zeros((0, c)));
        }
        let raw = window_rows(posteriors);
        let z = self.standardise(&raw);
        let (mut p, _) = net.forward(&self.params, z.view(), raw.view());
        softmax_rows(&mut p);
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn a_window_holds_the_neighbours_log_posteriors_and_flags_the_missing_ones() {
        let p = ndarray::arr2(&[[0.5, 0.5], [1.0, 0.0], [0.25, 0.75]]);
        let x = window_rows(p.view());
        assert_eq!(x.dim(), (3, window_width(2)));
        let ln = |v: f32| v.max(FLOOR).ln();
        // The middle symbol: itself, left 1, left 2 (none), right 1, right 2 (none).
        let mid = x.row(1).to_vec();
        assert_eq!(&mid[..2], &[0.0, ln(0.0)]);
        assert_eq!(&mid[2..4], &[ln(0.5), ln(0.5)]);
        assert_eq!(&mid[4..6], &[0.0, 0.0]);
        assert_eq!(&mid[6..8], &[ln(0.25), ln(0.75)]);
        assert_eq!(&mid[10..], &[0.0, 1.0, 0.0, 1.0]);
        // The first symbol has no left neighbours.
        assert_eq!(&x.row(0).to_vec()[10..], &[1.0, 1.0, 0.0, 0.0]);
    }

    /// Two classes the first stage cannot tell apart (posteriors 0.5 / 0.5) that their left
    /// neighbour's class decides: the second stage learns it from the window.
    #[test]
    fn it_learns_a_class_from_the_neighbours() {
        let mut rng = StdRng::seed_from_u64(3);
        let (mut ps, mut ys) = (Vec::new(), Vec::new());
        for _ in 0..300 {
            // Class 2 or 3 decides the ambiguous symbol after it: 0 after 2, 1 after 3.
            let cue = rng.random_range(2..4usize);
            let mut p = Array2::from_elem((2, 4), 0.0f32);
            p[[0, cue]] = 1.0;
            p[[1, 0]] = 0.5;
            p[[1, 1]] = 0.5;
            ps.push(p);
            ys.push(vec![cue, cue - 2]);
        }
        let views: Vec<ArrayView2<f32>> = ps.iter().map(|p| p.view()).collect();
        let cfg = RecognizerConfig::default();
        let stage = NeighbourStage::fit(&views, &ys, &cfg, 1).unwrap();
        for cue in [2, 3] {
            let mut p = Array2::from_elem((2, 4), 0.0f32);
            p[[0, cue]] = 1.0;
            p[[1, 0]] = 0.5;
            p[[1, 1]] = 0.5;
            let q = stage.apply(p.view()).unwrap();
            assert!(q[[1, cue - 2]] > 0.9, "after {cue}: {:?}", q.row(1));
            assert!(q[[0, cue]] > 0.9);
        }
        let back: NeighbourStage =
            serde_json::from_str(&serde_json::to_string(&stage).unwrap()).unwrap();
        assert_eq!(
            back.apply(ps[0].view()).unwrap(),
            stage.apply(ps[0].view()).unwrap()
        );
        assert!(stage.apply(Array2::zeros((2, 3)).view()).is_err());
    }

    /// The correction's gradient against central differences (in f32, so loosely), at every
    /// parameter of a small stage.
    #[test]
    fn the_gradient_matches_finite_differences() {
        let mut rng = StdRng::seed_from_u64(5);
        let (n, c) = (6, 3);
        let width = window_width(c);
        let net = layers(width, 4, c);
        let flat: Vec<f32> = (0..net.len).map(|_| rng.random_range(-0.5..0.5)).collect();
        let z = Array2::from_shape_fn((n, width), |_| rng.random_range(-1.0..1.0f32));
        let raw = Array2::from_shape_fn((n, width), |_| rng.random_range(-3.0..0.0f32));
        let y = [0, 2, 1, 1, 0, 2];
        let (_, g) = net.loss_and_gradient(&flat, z.view(), raw.view(), &y);
        let loss = |p: &[f32]| net.loss_and_gradient(p, z.view(), raw.view(), &y).0 as f64;
        let eps = 1e-2f32;
        for i in 0..net.len {
            let (mut a, mut b) = (flat.clone(), flat.clone());
            a[i] += eps;
            b[i] -= eps;
            let fd = (loss(&a) - loss(&b)) / (2.0 * eps as f64);
            assert!(
                (fd - g[i] as f64).abs() < 2e-3 + 0.05 * fd.abs(),
                "parameter {i}: {} against {fd}",
                g[i]
            );
        }
        assert!(g.iter().any(|v| v.abs() > 1e-3));
    }

    /// With its output layer at zero (where a fit starts) the stage returns the first stage's
    /// posteriors (floored at [`FLOOR`]).
    #[test]
    fn it_starts_as_the_first_stage() {
        let c = 3;
        let net = layers(window_width(c), 4, c);
        let mut rng = StdRng::seed_from_u64(1);
        let mut params = vec![0.0f32; net.len];
        net.hidden.init(&mut params, 1.0, &mut rng);
        let stage = NeighbourStage {
            mean: vec![0.0; window_width(c)],
            scale: vec![1.0; window_width(c)],
            hidden: 4,
            classes: c,
            params,
        };
        let p = ndarray::arr2(&[[0.2f32, 0.3, 0.5], [0.9, 0.05, 0.05]]);
        let q = stage.apply(p.view()).unwrap();
        for (a, b) in p.iter().zip(q.iter()) {
            assert!((a - b).abs() < 1e-5, "{p} against {q}");
        }
    }
}
