//! The MLP recognizer's fit: Adam on minibatch cross-entropy over seeded shuffles of the
//! training rows (the convolutional recognizer's is in [`super::conv`]).

use ndarray::{s, Array2, Array3, ArrayView2};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

use super::config::RecognizerConfig;
use crate::error::{Error, Result};
use crate::nn::{Actions, AdamConfig, EpisodeBatch, MlpPolicy, Objective, Policy};

/// Fisher-Yates in place: each epoch's order of the training rows (both recognizers).
pub fn shuffle(order: &mut [usize], rng: &mut StdRng) {
    for i in (1..order.len()).rev() {
        order.swap(i, rng.random_range(0..=i));
    }
}

/// One network fitted to standardised rows `z` from `seed`: Adam on minibatch cross-entropy.
pub fn train(
    policy: &MlpPolicy,
    z: ArrayView2<f32>,
    y: &[usize],
    cfg: &RecognizerConfig,
    seed: u64,
) -> Result<Vec<f32>> {
    let (n, d) = z.dim();
    let mut params = Policy::<f32>::init_params(policy, seed);
    let adam_cfg = AdamConfig {
        lr: cfg.lr,
        clip_norm: Some(10.0),
        ..AdamConfig::default()
    };
    let mut adam = adam_cfg.build(params.len())?;
    let mut rng = StdRng::seed_from_u64(seed ^ 0x5ec0_91e5);
    let mut order: Vec<usize> = (0..n).collect();
    let decay = (cfg.lr * cfg.weight_decay) as f32;
    for epoch in 0..cfg.epochs {
        shuffle(&mut order, &mut rng);
        for chunk in order.chunks(cfg.batch) {
            let b = chunk.len();
            let mut obs = Array3::zeros((1, b, d));
            let mut labels = Array2::zeros((1, b));
            for (k, &i) in chunk.iter().enumerate() {
                obs.slice_mut(s![0, k, ..]).assign(&z.row(i));
                labels[[0, k]] = y[i];
            }
            let batch = EpisodeBatch {
                obs,
                lengths: vec![1; b],
                legal: None,
                context: None,
            };
            let adv = Array2::from_elem((1, b), -1.0 / b as f32);
            let g = policy.gradients(
                &params,
                &batch,
                &Objective::LogProbAdvantage {
                    actions: &Actions::Discrete(labels),
                    advantages: &adv,
                },
                None,
            )?;
            if !g.loss.is_finite() || g.grad.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(format!(
                    "recognizer: non-finite loss or gradient in epoch {epoch}"
                )));
            }
            adam.step(&mut params, &g.grad)?;
            if decay > 0.0 {
                for p in params.iter_mut() {
                    *p -= decay * *p;
                }
            }
        }
    }
    Ok(params)
}
