//! The convolutional recognizer's network at its training minibatch: forward, and forward +
//! backward of the cross-entropy gradient, two threads splitting the minibatch as its fit does.

use ndarray::Array2;
use rand::rngs::StdRng;
use rand::RngExt;
use serde::Serialize;

use super::config::BenchConfig;
use super::harness::time_ms;
use crate::nn::convnet::ConvNet;
use crate::Result;

#[derive(Debug, Clone, Serialize)]
pub struct ConvTiming {
    pub params: usize,
    pub batch: usize,
    pub forward_ms: f64,
    pub forward_backward_ms: f64,
    /// Convolution and dense multiply-adds x 2 (forward) x 3 (with backward), per second.
    pub gflops: f64,
}

pub(super) fn conv_passes(cfg: &BenchConfig, rng: &mut StdRng) -> Result<ConvTiming> {
    let net = cfg.conv.build()?;
    let flat: Vec<f32> = net.init_params(cfg.seed);
    let b = cfg.conv_batch;
    let c = &cfg.conv;
    let px = Array2::from_shape_fn((b, c.size * c.size), |_| rng.random_range(0.0..1.0f32));
    let side = Array2::from_shape_fn((b, c.side), |_| rng.random_range(-1.0..1.0f32));
    let labels: Vec<usize> = (0..b).map(|_| rng.random_range(0..c.classes)).collect();
    let forward = time_ms(cfg.repeats, || {
        net.probabilities(&flat, px.view(), side.view())
    })?;
    let forward_backward = time_ms(cfg.repeats, || {
        net.loss_and_gradient_halves(&flat, px.view(), side.view(), &labels, 1.0 / b as f32)
    })?;
    Ok(ConvTiming {
        params: net.num_params(),
        batch: b,
        forward_ms: forward,
        forward_backward_ms: forward_backward,
        gflops: 6.0 * multiply_adds(&net) * b as f64 / (forward_backward * 1e6),
    })
}

/// Multiply-adds of one example's forward pass.
fn multiply_adds(net: &ConvNet) -> f64 {
    let c = &net.config;
    let (mut side, mut inputs, mut macs) = (c.size, 1usize, 0f64);
    for &ch in &c.channels {
        macs += (side * side * c.kernel * c.kernel * inputs * ch) as f64;
        side /= 2;
        inputs = ch;
    }
    let mut width = side * side * inputs + c.side;
    for &h in c.hidden.iter().chain([&c.classes]) {
        macs += (width * h) as f64;
        width = h;
    }
    macs
}
