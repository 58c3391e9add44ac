//! An image classifier: convolution blocks (conv, ReLU, 2x2 max pool) over a square grey
//! raster, optionally 1-D convolution blocks over a sequence held in the side inputs (the pen
//! trajectory), their features joined with the side inputs (box shape, pen features), then a
//! ReLU MLP and a softmax over classes; trained by softmax cross-entropy.

use ndarray::{concatenate, s, Array2, ArrayView2, Axis};
use rand::rngs::StdRng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};

use super::conv::{add_outer, Conv2d, MaxPool, Shape};
use super::layers::Linear;
use super::params::Layout;
use super::real::Real;
use crate::error::{Error, Result};

/// The network's shape; [`ConvNetConfig::build`] validates it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConvNetConfig {
    /// Side of the square input raster, in pixels.
    pub size: usize,
    /// Output channels of each conv block; each block halves the raster.
    pub channels: Vec<usize>,
    /// Odd kernel side.
    pub kernel: usize,
    /// Side inputs joined after the convolutions.
    pub side: usize,
    /// Widths of the hidden dense layers.
    pub hidden: Vec<usize>,
    pub classes: usize,
    /// A 1-D convolutional encoder of a sequence among the side inputs.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sequence: Option<SequenceConfig>,
}

/// A sequence read from the side inputs, `steps` rows of `dims` values each (step-major), from
/// side column `start`; each block is a 1-D convolution along the steps, ReLU and max pooling
/// by 2. The side inputs still join the dense layers whole.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SequenceConfig {
    pub start: usize,
    pub steps: usize,
    pub dims: usize,
    pub channels: Vec<usize>,
    /// Odd kernel length.
    pub kernel: usize,
}

impl SequenceConfig {
    fn len(&self) -> usize {
        self.steps * self.dims
    }
}

/// Largest width of any layer (channels, hidden units), and of the raster's side.
pub const MAX_WIDTH: usize = 4096;
pub const MAX_SIZE: usize = 256;

impl ConvNetConfig {
    pub fn build(&self) -> Result<ConvNet> {
        let bad = |m: String| Err(Error::invalid(format!("conv net: {m}")));
        if self.size == 0 || self.size > MAX_SIZE {
            return bad(format!("size {} (1 to {MAX_SIZE})", self.size));
        }
        if self.kernel.is_multiple_of(2) || self.kernel > 9 {
            return bad(format!("kernel {} (odd, at most 9)", self.kernel));
        }
        if self.size >> self.channels.len() == 0 {
            return bad(format!(
                "{} blocks halve a {}-pixel raster to nothing",
                self.channels.len(),
                self.size
            ));
        }
        let sequence_channels = self.sequence.iter().flat_map(|q| &q.channels);
        for &w in self
            .channels
            .iter()
            .chain(&self.hidden)
            .chain(sequence_channels)
        {
            if w == 0 || w > MAX_WIDTH {
                return bad(format!("a layer of width {w} (1 to {MAX_WIDTH})"));
            }
        }
        if self.classes < 2 || self.side > MAX_WIDTH {
            return bad(format!(
                "{} classes, {} side inputs",
                self.classes, self.side
            ));
        }
        let mut layout = Layout::new();
        let mut shape = Shape {
            height: self.size,
            width: self.size,
            channels: 1,
        };
        let mut blocks = Vec::new();
        for (l, &c) in self.channels.iter().enumerate() {
            let conv = Conv2d::new(&mut layout, &format!("conv.{l}"), shape, c, self.kernel);
            let pool = MaxPool::square(conv.output());
            shape = pool.output();
            blocks.push((conv, pool));
        }
        let mut sequence = Vec::new();
        let mut seq_len = 0;
        if let Some(q) = &self.sequence {
            if q.kernel.is_multiple_of(2) || q.kernel > 9 {
                return bad(format!("sequence kernel {} (odd, at most 9)", q.kernel));
            }
            if q.dims == 0 || q.start + q.len() > self.side {
                return bad(format!(
                    "a sequence of {} x {} from side column {} of {}",
                    q.steps, q.dims, q.start, self.side
                ));
            }
            if q.steps >> q.channels.len() == 0 {
                return bad(format!(
                    "{} sequence blocks halve {} steps to nothing",
                    q.channels.len(),
                    q.steps
                ));
            }
            let mut shape = Shape {
                height: 1,
                width: q.steps,
                channels: q.dims,
            };
            for (l, &c) in q.channels.iter().enumerate() {
                let conv = Conv2d::rect(&mut layout, &format!("seq.{l}"), shape, c, (1, q.kernel));
                let pool = MaxPool::along_width(conv.output());
                shape = pool.output();
                sequence.push((conv, pool));
            }
            seq_len = shape.len();
        }
        let mut dims = vec![shape.len() + seq_len + self.side];
        dims.extend(&self.hidden);
        dims.push(self.classes);
        let dense = dims
            .windows(2)
            .enumerate()
            .map(|(l, w)| Linear::new(&mut layout, &format!("dense.{l}"), w[0], w[1]))
            .collect();
        Ok(ConvNet {
            config: self.clone(),
            blocks,
            sequence,
            dense,
            layout,
        })
    }

    /// Bytes that training at minibatch `batch` holds at its peak, estimated before anything is
    /// allocated: parameters, gradient and Adam's two moments (4 copies), and per example each
    /// block's input, im2col patches, output and pooled output, twice (forward and gradient).
    /// In u128, so that absurd sizes compare instead of overflowing.
    pub fn training_bytes(&self, batch: usize) -> u128 {
        let (k2, mut side, mut c_in) = (
            (self.kernel * self.kernel) as u128,
            self.size as u128,
            1u128,
        );
        let (mut params, mut per_example) = (0u128, 0u128);
        for &c in &self.channels {
            let c = c as u128;
            params += k2 * c_in * c + c;
            let px = side * side;
            per_example += px * c_in + px * k2 * c_in + px * c + (px / 4) * c;
            side /= 2;
            c_in = c;
        }
        let mut joined = side * side * c_in + self.side as u128;
        if let Some(q) = &self.sequence {
            let (k, mut steps, mut c_in) = (q.kernel as u128, q.steps as u128, q.dims as u128);
            for &c in &q.channels {
                let c = c as u128;
                params += k * c_in * c + c;
                per_example += steps * c_in + steps * k * c_in + steps * c + (steps / 2) * c;
                steps /= 2;
                c_in = c;
            }
            joined += steps * c_in;
        }
        let mut dims = vec![joined];
        dims.extend(self.hidden.iter().map(|&h| h as u128));
        dims.push(self.classes as u128);
        for w in dims.windows(2) {
            params += w[0] * w[1] + w[1];
            per_example += w[0] + w[1];
        }
        4 * (4 * params + 2 * per_example * batch as u128)
    }
}

/// The built network over one flat parameter vector.
#[derive(Debug, Clone)]
pub struct ConvNet {
    pub config: ConvNetConfig,
    blocks: Vec<(Conv2d, MaxPool)>,
    sequence: Vec<(Conv2d, MaxPool)>,
    dense: Vec<Linear>,
    pub layout: Layout,
}

/// What backward reads of one stack of blocks: each block's patches, post-ReLU output and pool
/// winners.
#[derive(Default)]
struct BlockCache<F> {
    cols: Vec<Array2<F>>,
    relu: Vec<Array2<F>>,
    arg: Vec<Vec<u32>>,
}

/// What backward reads: the raster's and the sequence's blocks, each dense layer's input.
struct Cache<F> {
    raster: BlockCache<F>,
    sequence: BlockCache<F>,
    dense_in: Vec<Array2<F>>,
}

/// `x` through conv, ReLU and pool blocks, caching what backward reads.
fn blocks_forward<F: Real>(
    blocks: &[(Conv2d, MaxPool)],
    flat: &[F],
    mut x: Array2<F>,
    cache: &mut BlockCache<F>,
) -> Array2<F> {
    for (conv, pool) in blocks {
        let (mut y, cols) = conv.forward(flat, x.view());
        y.mapv_inplace(|v| v.max(F::zero()));
        let (p, arg) = pool.forward(y.view());
        cache.cols.push(cols);
        cache.relu.push(y);
        cache.arg.push(arg);
        x = p;
    }
    x
}

/// Adds the blocks' parameter gradients for output gradient `d` into `grad` (the first
/// block's input gradient is never needed).
fn blocks_backward<F: Real>(
    blocks: &[(Conv2d, MaxPool)],
    flat: &[F],
    cache: &BlockCache<F>,
    mut d: Array2<F>,
    grad: &mut [F],
) {
    for (b, (conv, pool)) in blocks.iter().enumerate().rev() {
        let mut dr = pool.backward(&cache.arg[b], d.view());
        dr.zip_mut_with(&cache.relu[b], |g, &v| {
            if v <= F::zero() {
                *g = F::zero()
            }
        });
        match conv.backward(flat, &cache.cols[b], dr.view(), grad, b > 0) {
            Some(dx) => d = dx,
            None => break,
        }
    }
}

impl ConvNet {
    pub fn num_params(&self) -> usize {
        self.layout.len()
    }

    pub fn init_params<F: Real>(&self, seed: u64) -> Vec<F> {
        let mut rng = StdRng::seed_from_u64(seed);
        let mut flat = vec![F::zero(); self.num_params()];
        for (conv, _) in self.blocks.iter().chain(&self.sequence) {
            conv.init(&mut flat, &mut rng);
        }
        let n = self.dense.len();
        for (l, d) in self.dense.iter().enumerate() {
            d.init(
                &mut flat,
                if l + 1 == n { 1.0 } else { 2f64.sqrt() },
                &mut rng,
            );
        }
        flat
    }

    fn check<F>(&self, flat: &[F], pixels: ArrayView2<F>, side: ArrayView2<F>) -> Result<()> {
        self.layout.check(flat.len(), "conv net")?;
        let want = self.config.size * self.config.size;
        if pixels.ncols() != want || side.ncols() != self.config.side {
            return Err(Error::invalid(format!(
                "conv net reads {want} pixels and {} side inputs per row, got {} and {}",
                self.config.side,
                pixels.ncols(),
                side.ncols()
            )));
        }
        if pixels.nrows() != side.nrows() {
            return Err(Error::invalid(format!(
                "conv net: {} rasters against {} side rows",
                pixels.nrows(),
                side.nrows()
            )));
        }
        Ok(())
    }

    fn forward<F: Real>(
        &self,
        flat: &[F],
        pixels: ArrayView2<F>,
        side: ArrayView2<F>,
    ) -> (Array2<F>, Cache<F>) {
        let mut cache = Cache {
            raster: BlockCache::default(),
            sequence: BlockCache::default(),
            dense_in: Vec::new(),
        };
        let x = pixels.as_standard_layout().into_owned();
        let x = blocks_forward(&self.blocks, flat, x, &mut cache.raster);
        let mut h = match &self.config.sequence {
            Some(q) => {
                let seq = side
                    .slice(s![.., q.start..q.start + q.len()])
                    .as_standard_layout()
                    .into_owned();
                let e = blocks_forward(&self.sequence, flat, seq, &mut cache.sequence);
                concatenate(Axis(1), &[x.view(), e.view(), side]).expect("same rows")
            }
            None => concatenate(Axis(1), &[x.view(), side]).expect("same rows"),
        };
        let n = self.dense.len();
        for (l, d) in self.dense.iter().enumerate() {
            let mut y = d.forward(flat, h.view());
            if l + 1 < n {
                y.mapv_inplace(|v| v.max(F::zero()));
            }
            cache.dense_in.push(h);
            h = y;
        }
        (h, cache)
    }

    /// Class probabilities, one row per raster.
    pub fn probabilities<F: Real>(
        &self,
        flat: &[F],
        pixels: ArrayView2<F>,
        side: ArrayView2<F>,
    ) -> Result<Array2<F>> {
        self.check(flat, pixels, side)?;
        let (mut z, _) = self.forward(flat, pixels, side);
        softmax_rows(&mut z);
        Ok(z)
    }

    /// Summed cross-entropy of `labels` times `weight` and its gradient (same layout as the
    /// parameters); `weight = 1/N` gives the mean.
    pub fn loss_and_gradient<F: Real>(
        &self,
        flat: &[F],
        pixels: ArrayView2<F>,
        side: ArrayView2<F>,
        labels: &[usize],
        weight: F,
    ) -> Result<(F, Vec<F>)> {
        self.check(flat, pixels, side)?;
        if labels.len() != pixels.nrows() {
            return Err(Error::invalid(format!(
                "conv net: {} labels for {} rasters",
                labels.len(),
                pixels.nrows()
            )));
        }
        if let Some(&c) = labels.iter().find(|&&c| c >= self.config.classes) {
            return Err(Error::invalid(format!(
                "conv net: label {c} of {} classes",
                self.config.classes
            )));
        }
        let (mut p, cache) = self.forward(flat, pixels, side);
        softmax_rows(&mut p);
        let mut loss = F::zero();
        for (k, &c) in labels.iter().enumerate() {
            loss -= p[[k, c]].max(F::c(1e-30)).ln() * weight;
            p[[k, c]] -= F::one();
        }
        p *= weight;
        let mut grad = vec![F::zero(); self.num_params()];
        let mut dy = p;
        for (l, d) in self.dense.iter().enumerate().rev() {
            let x = &cache.dense_in[l];
            add_outer(d.w.view_mut(&mut grad), x.view(), dy.view());
            let db = dy.sum_axis(Axis(0));
            for (g, v) in d.b.slice_mut(&mut grad).iter_mut().zip(db.iter()) {
                *g += *v;
            }
            let mut dx = dy.dot(&d.w.view(flat).t());
            if l > 0 {
                // The dense layer's input is the previous layer's ReLU output.
                dx.zip_mut_with(x, |g, &v| {
                    if v <= F::zero() {
                        *g = F::zero()
                    }
                });
            }
            dy = dx;
        }
        let seq_out = self.sequence.last().map_or(0, |(_, p)| p.output().len());
        let conv_out = dy.ncols() - self.config.side - seq_out;
        let d = dy.slice(s![.., ..conv_out]).to_owned();
        blocks_backward(&self.blocks, flat, &cache.raster, d, &mut grad);
        if seq_out > 0 {
            let d = dy.slice(s![.., conv_out..conv_out + seq_out]).to_owned();
            blocks_backward(&self.sequence, flat, &cache.sequence, d, &mut grad);
        }
        Ok((loss, grad))
    }

    /// [`ConvNet::loss_and_gradient`] of the rows' two halves on two threads, summed: what a
    /// minibatch step costs on two cores (one row: one thread).
    pub fn loss_and_gradient_halves<F: Real>(
        &self,
        flat: &[F],
        pixels: ArrayView2<F>,
        side: ArrayView2<F>,
        labels: &[usize],
        weight: F,
    ) -> Result<(F, Vec<F>)> {
        let b = pixels.nrows();
        let part = |r: std::ops::Range<usize>| {
            self.loss_and_gradient(
                flat,
                pixels.slice(s![r.clone(), ..]),
                side.slice(s![r.clone(), ..]),
                labels.get(r.clone()).unwrap_or(&[]),
                weight,
            )
        };
        if b < 2 {
            return part(0..b);
        }
        let half = b.div_ceil(2);
        let (a, c) = rayon::join(|| part(0..half), || part(half..b));
        let ((la, mut grad), (lc, gc)) = (a?, c?);
        grad.iter_mut().zip(&gc).for_each(|(g, v)| *g += *v);
        Ok((la + lc, grad))
    }
}

/// Each row of logits `z` replaced by its softmax.
pub fn softmax_rows<F: Real>(z: &mut Array2<F>) {
    for mut r in z.rows_mut() {
        let m = r.fold(F::neg_infinity(), |a, &b| a.max(b));
        r.mapv_inplace(|v| (v - m).exp());
        let s = r.sum();
        r /= s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bad_shape_is_an_error_not_a_panic() {
        let cfg = ConvNetConfig {
            size: 8,
            channels: vec![2, 3],
            kernel: 3,
            side: 2,
            hidden: vec![5],
            classes: 3,
            sequence: None,
        };
        let net = cfg.build().unwrap();
        let flat: Vec<f32> = net.init_params(1);
        let px = Array2::zeros((2, 64));
        let side = Array2::zeros((2, 2));
        assert_eq!(
            net.probabilities(&flat, px.view(), side.view())
                .unwrap()
                .dim(),
            (2, 3)
        );
        let narrow = Array2::zeros((2, 63));
        assert!(net
            .probabilities(&flat, narrow.view(), side.view())
            .is_err());
        assert!(net
            .loss_and_gradient(&flat, px.view(), side.view(), &[0, 3], 1.0)
            .unwrap_err()
            .to_string()
            .contains("label 3"));
        for bad in [
            ConvNetConfig {
                kernel: 2,
                ..cfg.clone()
            },
            ConvNetConfig {
                channels: vec![2; 4],
                ..cfg.clone()
            },
            ConvNetConfig {
                hidden: vec![0],
                ..cfg.clone()
            },
            ConvNetConfig {
                sequence: Some(SequenceConfig {
                    start: 1,
                    steps: 1,
                    dims: 2,
                    channels: vec![2],
                    kernel: 3,
                }),
                ..cfg.clone()
            },
        ] {
            assert!(bad.build().is_err(), "{bad:?}");
        }
    }
}

#[cfg(test)]
mod memory_tests {
    use super::ConvNetConfig;

    fn net(size: usize, channels: Vec<usize>) -> ConvNetConfig {
        ConvNetConfig {
            size,
            channels,
            kernel: 3,
            side: 502,
            hidden: vec![512],
            classes: 101,
            sequence: None,
        }
    }

    #[test]
    fn the_training_estimate_counts_parameters_four_times_and_activations_twice() {
        let tiny = ConvNetConfig {
            size: 4,
            channels: vec![2],
            kernel: 3,
            side: 1,
            hidden: vec![3],
            classes: 2,
            sequence: None,
        };
        // 58 parameters; per example 200 values in the block and 17 in the dense layers.
        assert_eq!(tiny.training_bytes(1), 4 * (4 * 58 + 2 * 217));
        assert_eq!(tiny.training_bytes(3), 4 * (4 * 58 + 2 * 217 * 3));
        // The shipped preset is small; five blocks of 4096 channels are beyond any machine here.
        assert!(net(32, vec![16, 32, 64]).training_bytes(64) < 1 << 30);
        assert!(net(32, vec![4096; 5]).training_bytes(1024) > 64 << 30);
    }
}
