//! The benchmark's sizes and repetitions: the paper's parsing sizes by default, tiny ones for
//! tests of the benchmark code.

use serde::Serialize;

use crate::nn::convnet::ConvNetConfig;
use crate::{Error, Result};

/// Sizes and repetitions.
#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    /// HoG vector length of one symbol (324 for 32x32, 9 orientations, 8-px cells).
    pub hog_dim: usize,
    /// Seq2seq encoder input and decoder observation width: 3 x `hog_dim`.
    pub input_dim: usize,
    pub hidden: usize,
    pub actions: usize,
    pub mlp_hidden: usize,
    /// Encoder lengths; the decoder runs twice as many steps (arc-eager: 2n transitions).
    pub enc_lens: Vec<usize>,
    pub batches: Vec<usize>,
    /// K: trajectories per iteration (score vectors, Fisher).
    pub k: usize,
    /// Symbols per equation in the training-iteration benchmark.
    pub symbols: usize,
    pub cg_iters: usize,
    /// The convolutional recognizer's network: raster side, channels per block, side inputs
    /// (HoG, box shape, pen features), classes, and the minibatch it trains on.
    pub conv: ConvNetConfig,
    pub conv_batch: usize,
    pub repeats: usize,
    pub seed: u64,
}

impl Default for BenchConfig {
    fn default() -> Self {
        BenchConfig {
            hog_dim: 324,
            input_dim: 3 * 324,
            hidden: 128,
            actions: 4,
            mlp_hidden: 1000,
            enc_lens: vec![10, 20, 40],
            batches: vec![1, 50],
            k: 50,
            symbols: 10,
            cg_iters: 10,
            conv: ConvNetConfig {
                size: 32,
                channels: vec![16, 32, 64],
                kernel: 3,
                side: 324 + 3 + 165,
                hidden: vec![512],
                classes: 101,
                sequence: None,
            },
            conv_batch: 64,
            repeats: 5,
            seed: 7,
        }
    }
}

impl BenchConfig {
    /// A tiny configuration for tests of the benchmark code itself.
    pub fn smoke() -> Self {
        BenchConfig {
            hog_dim: 8,
            input_dim: 24,
            hidden: 8,
            actions: 4,
            mlp_hidden: 16,
            enc_lens: vec![3],
            batches: vec![1, 4],
            k: 4,
            symbols: 3,
            cg_iters: 3,
            conv: ConvNetConfig {
                size: 8,
                channels: vec![2, 3],
                kernel: 3,
                side: 4,
                hidden: vec![5],
                classes: 3,
                sequence: None,
            },
            conv_batch: 4,
            repeats: 1,
            seed: 1,
        }
    }

    pub(super) fn validate(&self) -> Result<()> {
        let all = [
            self.input_dim,
            self.hidden,
            self.actions,
            self.mlp_hidden,
            self.k,
            self.symbols,
            self.cg_iters,
            self.conv_batch,
            self.repeats,
        ];
        if all.contains(&0)
            || self.enc_lens.contains(&0)
            || self.batches.contains(&0)
            || self.enc_lens.is_empty()
            || self.batches.is_empty()
        {
            return Err(Error::invalid("bench sizes must all be positive"));
        }
        Ok(())
    }
}
