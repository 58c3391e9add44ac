//! The recognizer's second stage: each symbol's class read again from the first stage's
//! posteriors of the symbol and of its neighbours in the expression (`[recognizer] neighbours =
//! true`).
//!
//! Why: the first stage sees one symbol (its raster, pen path and the neighbours' geometry), and
//! the pairs it confuses most look alike and sit alike (x against \times, | against 1): what
//! tells them apart is what stands beside them (a \times between two numbers, | in pairs). The
//! second stage is a ReLU MLP over the log posteriors of a window of [`WINDOW`] symbols on each
//! side, fitted on the training split's out-of-fold first-stage posteriors, so that it learns
//! how far to trust posteriors as wrong as those of writers the first stage never saw.

use ndarray::{s, Array2, ArrayView2, Axis};
use serde::{Deserialize, Serialize};

use super::config::RecognizerConfig;
use super::mlp_fit::train;
use crate::error::{Error, Result};
use crate::nn::{Activation, DistBatch, EpisodeBatch, HeadConfig, MlpPolicyConfig, Policy};

/// Neighbours read on each side.
pub const WINDOW: usize = 2;
/// Posteriors below this are read as it: the log of a zero is not an input.
const FLOOR: f32 = 1e-4;

/// The second stage's settings, a preset rather than knobs: one hidden layer, the first stage's
/// optimiser, fewer epochs (its inputs are few and already separate the classes).
fn stage_config(first: &RecognizerConfig) -> RecognizerConfig {
    RecognizerConfig {
        hidden: vec![256],
        epochs: 20,
        conv: None,
        ..first.clone()
    }
}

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

/// The fitted second stage: input standardisation, network, parameters.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct NeighbourStage {
    mean: Vec<f32>,
    scale: Vec<f32>,
    network: MlpPolicyConfig,
    params: Vec<f32>,
}

impl NeighbourStage {
    /// Fits on the first stage's posteriors of whole expressions (`posteriors[e]`, one row per
    /// symbol in x order) and their symbols' classes.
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
        let x = ndarray::concatenate(Axis(0), &views)
            .map_err(|e| Error::invalid(format!("recognizer.neighbours: {e}")))?;
        let y: Vec<usize> = labels.iter().flatten().copied().collect();
        if x.nrows() == 0 {
            return Err(Error::invalid("recognizer.neighbours: no training symbol"));
        }
        let mean = x.mean_axis(Axis(0)).expect("rows").to_vec();
        let scale = x
            .std_axis(Axis(0), 0.0)
            .iter()
            .map(|&s| 1.0 / s.max(1e-3))
            .collect();
        let cfg = stage_config(cfg);
        let network = MlpPolicyConfig {
            obs_dim: x.ncols(),
            hidden: cfg.hidden.clone(),
            activation: Activation::Relu,
            head: HeadConfig::Categorical { actions: classes },
        };
        let mut stage = NeighbourStage {
            mean,
            scale,
            network,
            params: Vec::new(),
        };
        let z = stage.standardise(x);
        stage.params = train(&stage.network.build()?, z.view(), &y, &cfg, seed ^ 0x2e16)?;
        Ok(stage)
    }

    fn standardise(&self, mut x: Array2<f32>) -> Array2<f32> {
        for mut row in x.rows_mut() {
            for ((v, m), s) in row.iter_mut().zip(&self.mean).zip(&self.scale) {
                *v = (*v - m) * s;
            }
        }
        x
    }

    /// The posteriors of one expression's symbols read again beside their neighbours'.
    pub fn apply(&self, posteriors: ArrayView2<f32>) -> Result<Array2<f32>> {
        let (n, c) = posteriors.dim();
        if window_width(c) != self.mean.len() {
            return Err(Error::invalid(format!(
                "recognizer.neighbours reads {} inputs per symbol, {c} classes give {}",
                self.mean.len(),
                window_width(c)
            )));
        }
        if n == 0 {
            return Ok(Array2::zeros((0, c)));
        }
        let policy = self.network.build()?;
        if Policy::<f32>::num_params(&policy) != self.params.len() {
            return Err(Error::invalid(format!(
                "recognizer.neighbours has {} parameters, its network needs {}",
                self.params.len(),
                Policy::<f32>::num_params(&policy)
            )));
        }
        let z = self.standardise(window_rows(posteriors));
        let batch = EpisodeBatch {
            obs: z.insert_axis(Axis(0)),
            lengths: vec![1; n],
            legal: None,
            context: None,
        };
        match policy.forward(&self.params, &batch)?.dist {
            DistBatch::Categorical { probs, .. } => Ok(probs.index_axis(Axis(0), 0).to_owned()),
            DistBatch::Gaussian { .. } => unreachable!("a categorical head"),
        }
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
}
