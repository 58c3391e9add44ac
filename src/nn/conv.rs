//! 2-D convolution (stride 1, zero "same" padding) by im2col and one matrix product, and max
//! pooling over non-overlapping windows, forward and backward, on channels-last batches. A
//! sequence is an image one pixel high, so a `1 x k` kernel and a `1 x 2` window make the 1-D
//! convolution and pooling of the pen-trajectory encoder.
//!
//! A batch of `N` images of `H x W` pixels and `C` channels is an `N x (H*W*C)` matrix, each
//! row pixel-major with the channels innermost, so that im2col of the whole batch is one
//! `(N*H*W) x (k*k*C)` matrix and the convolution one product with the `(k*k*C) x C_out` kernel:
//! its output is already channels-last, with no transpose between layers.

use ndarray::{linalg::general_mat_mul, Array2, ArrayView2, ArrayViewMut2, Axis};
use rand::rngs::StdRng;
use rand::RngExt;

use super::params::{Block, Layout};
use super::real::Real;

/// Image geometry of one layer's input: `height x width` pixels of `channels`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    pub height: usize,
    pub width: usize,
    pub channels: usize,
}

impl Shape {
    pub fn len(&self) -> usize {
        self.height * self.width * self.channels
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn pixels(&self) -> usize {
        self.height * self.width
    }
}

/// `kr x kc` convolution from `input` to `outputs` channels, same height and width.
#[derive(Debug, Clone, PartialEq)]
pub struct Conv2d {
    /// `(kr*kc*C_in) x C_out`, rows ordered (dy, dx, c_in).
    pub w: Block,
    pub b: Block,
    pub input: Shape,
    /// Kernel rows and columns, each odd.
    pub kernel: (usize, usize),
}

impl Conv2d {
    /// A square `kernel x kernel` convolution: see [`Conv2d::rect`].
    pub fn new(
        layout: &mut Layout,
        name: &str,
        input: Shape,
        outputs: usize,
        kernel: usize,
    ) -> Self {
        Self::rect(layout, name, input, outputs, (kernel, kernel))
    }

    /// Adds blocks `{name}.w` and `{name}.b`. Both sides of `kernel` must be odd (the padding
    /// is half of each).
    pub fn rect(
        layout: &mut Layout,
        name: &str,
        input: Shape,
        outputs: usize,
        kernel: (usize, usize),
    ) -> Self {
        assert!(
            !kernel.0.is_multiple_of(2) && !kernel.1.is_multiple_of(2),
            "odd kernel"
        );
        let w = layout.add(
            format!("{name}.w"),
            kernel.0 * kernel.1 * input.channels,
            outputs,
        );
        let b = layout.add(format!("{name}.b"), 1, outputs);
        Conv2d {
            w,
            b,
            input,
            kernel,
        }
    }

    fn patch_width(&self) -> usize {
        self.kernel.0 * self.kernel.1 * self.input.channels
    }

    pub fn output(&self) -> Shape {
        Shape {
            channels: self.w.cols,
            ..self.input
        }
    }

    /// He-uniform weights for a ReLU after it, zero bias.
    pub fn init<F: Real>(&self, flat: &mut [F], rng: &mut StdRng) {
        let a = (6.0 / self.w.rows as f64).sqrt();
        for v in self.w.slice_mut(flat) {
            *v = F::c(rng.random_range(-a..a));
        }
        self.b.slice_mut(flat).fill(F::zero());
    }

    /// Calls `f(row, pixel, slot)` for every in-image entry of every patch of one image: patch
    /// `row` (pixel-major), the source pixel's offset in the image and the slot's offset in the
    /// patch row, each `C` wide. im2col copies along these pairs and col2im adds back along
    /// them, which is what makes one the other's adjoint.
    fn for_each_patch_entry(&self, mut f: impl FnMut(usize, usize, usize)) {
        let Shape {
            height: h,
            width: w,
            channels: c,
        } = self.input;
        let (kr, kc) = self.kernel;
        for i in 0..h {
            for j in 0..w {
                for di in 0..kr {
                    let ii = (i + di).wrapping_sub(kr / 2);
                    if ii >= h {
                        continue;
                    }
                    for dj in 0..kc {
                        let jj = (j + dj).wrapping_sub(kc / 2);
                        if jj < w {
                            f(i * w + j, (ii * w + jj) * c, (di * kc + dj) * c);
                        }
                    }
                }
            }
        }
    }

    /// The `(N*H*W) x (kr*kc*C)` patch matrix of `x` (`N x (H*W*C)`), zeros outside the
    /// image.
    pub fn im2col<F: Real>(&self, x: ArrayView2<F>) -> Array2<F> {
        let (hw, c) = (self.input.pixels(), self.input.channels);
        let mut cols = Array2::zeros((x.nrows() * hw, self.patch_width()));
        let width = cols.ncols();
        let out = cols.as_slice_mut().expect("fresh array");
        for (e, img) in x.outer_iter().enumerate() {
            let img = img.as_slice().expect("contiguous rows");
            let base = e * hw * width;
            self.for_each_patch_entry(|row, src, dst| {
                let at = base + row * width + dst;
                out[at..at + c].copy_from_slice(&img[src..src + c]);
            });
        }
        cols
    }

    /// Output `N x (H*W*C_out)` and the patch matrix that backward reads.
    pub fn forward<F: Real>(&self, flat: &[F], x: ArrayView2<F>) -> (Array2<F>, Array2<F>) {
        let cols = self.im2col(x);
        let out = self.w.cols;
        let bias = self.b.slice(flat);
        let mut y = Array2::from_shape_fn((cols.nrows(), out), |(_, o)| bias[o]);
        general_mat_mul(F::one(), &cols, &self.w.view(flat), F::one(), &mut y);
        let n = x.nrows();
        let y = y
            .into_shape_with_order((n, self.output().len()))
            .expect("contiguous");
        (y, cols)
    }

    /// Adds the parameter gradients for output gradient `dy` into `grad`, and returns the
    /// input gradient when `want_input`.
    pub fn backward<F: Real>(
        &self,
        flat: &[F],
        cols: &Array2<F>,
        dy: ArrayView2<F>,
        grad: &mut [F],
        want_input: bool,
    ) -> Option<Array2<F>> {
        let n = dy.nrows();
        let out = self.w.cols;
        let dy = dy
            .as_standard_layout()
            .into_owned()
            .into_shape_with_order((n * self.input.pixels(), out))
            .expect("contiguous");
        let mut dw = self.w.view_mut(grad);
        general_mat_mul(F::one(), &cols.t(), &dy, F::one(), &mut dw);
        let db = dy.sum_axis(Axis(0));
        for (g, d) in self.b.slice_mut(grad).iter_mut().zip(db.iter()) {
            *g += *d;
        }
        if !want_input {
            return None;
        }
        let mut dcols = Array2::zeros(cols.dim());
        general_mat_mul(F::one(), &dy, &self.w.view(flat).t(), F::zero(), &mut dcols);
        Some(self.col2im(dcols.view(), n))
    }

    /// The adjoint of [`Conv2d::im2col`]: each patch entry added back onto its pixel.
    fn col2im<F: Real>(&self, dcols: ArrayView2<F>, n: usize) -> Array2<F> {
        let (hw, c) = (self.input.pixels(), self.input.channels);
        let width = dcols.ncols();
        let dcols = dcols.as_slice().expect("contiguous");
        let mut dx = Array2::zeros((n, self.input.len()));
        for (e, mut img) in dx.outer_iter_mut().enumerate() {
            let img = img.as_slice_mut().expect("contiguous");
            let base = e * hw * width;
            self.for_each_patch_entry(|row, dst, src| {
                let at = base + row * width + src;
                for (a, b) in img[dst..dst + c].iter_mut().zip(&dcols[at..at + c]) {
                    *a += *b;
                }
            });
        }
        dx
    }
}

/// Max pooling over non-overlapping `window` (rows, columns) squares, stride the window (a last
/// partial row or column of windows is dropped).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MaxPool {
    pub input: Shape,
    pub window: (usize, usize),
}

impl MaxPool {
    /// 2x2 pooling: each image block halves the raster.
    pub fn square(input: Shape) -> Self {
        MaxPool {
            input,
            window: (2, 2),
        }
    }

    /// 1x2 pooling: halves a sequence (an image one pixel high).
    pub fn along_width(input: Shape) -> Self {
        MaxPool {
            input,
            window: (1, 2),
        }
    }

    pub fn output(&self) -> Shape {
        Shape {
            height: self.input.height / self.window.0,
            width: self.input.width / self.window.1,
            channels: self.input.channels,
        }
    }

    /// Output and, per output entry, the index within its row of the input that won.
    pub fn forward<F: Real>(&self, x: ArrayView2<F>) -> (Array2<F>, Vec<u32>) {
        let Shape {
            width: w,
            channels: c,
            ..
        } = self.input;
        let (wr, wc) = self.window;
        let o = self.output();
        let n = x.nrows();
        let mut y = Array2::zeros((n, o.len()));
        let mut arg = vec![0u32; n * o.len()];
        for (e, (img, mut out)) in x.outer_iter().zip(y.outer_iter_mut()).enumerate() {
            let img = img.as_slice().expect("contiguous rows");
            let out = out.as_slice_mut().expect("contiguous");
            let arg = &mut arg[e * o.len()..(e + 1) * o.len()];
            for i in 0..o.height {
                for j in 0..o.width {
                    for ch in 0..c {
                        let at = |di: usize, dj: usize| ((wr * i + di) * w + wc * j + dj) * c + ch;
                        let mut best = at(0, 0);
                        for di in 0..wr {
                            for dj in 0..wc {
                                if img[at(di, dj)] > img[best] {
                                    best = at(di, dj);
                                }
                            }
                        }
                        let q = (i * o.width + j) * c + ch;
                        out[q] = img[best];
                        arg[q] = best as u32;
                    }
                }
            }
        }
        (y, arg)
    }

    /// Input gradient: each output's gradient to the input entry that won.
    pub fn backward<F: Real>(&self, arg: &[u32], dy: ArrayView2<F>) -> Array2<F> {
        let n = dy.nrows();
        let m = self.output().len();
        let mut dx = Array2::zeros((n, self.input.len()));
        for (e, (d, mut g)) in dy.outer_iter().zip(dx.outer_iter_mut()).enumerate() {
            for (q, &v) in d.iter().enumerate() {
                g[arg[e * m + q] as usize] += v;
            }
        }
        dx
    }
}

/// `grad_block += x^T dy` for a dense layer's weight block.
pub(crate) fn add_outer<F: Real>(mut dw: ArrayViewMut2<F>, x: ArrayView2<F>, dy: ArrayView2<F>) {
    general_mat_mul(F::one(), &x.t(), &dy, F::one(), &mut dw);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The convolution by im2col equals the definition summed by hand.
    #[test]
    fn matches_the_direct_sum() {
        let mut layout = Layout::new();
        let input = Shape {
            height: 5,
            width: 4,
            channels: 2,
        };
        let conv = Conv2d::new(&mut layout, "c", input, 3, 3);
        let mut rng = StdRng::seed_from_u64(1);
        let flat: Vec<f64> = (0..layout.len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let x = Array2::from_shape_fn((2, input.len()), |_| rng.random_range(-1.0..1.0));
        let (y, _) = conv.forward(&flat, x.view());
        let w = conv.w.view(&flat);
        for e in 0..2 {
            for i in 0..5i64 {
                for j in 0..4i64 {
                    for o in 0..3 {
                        let mut s = conv.b.slice(&flat)[o];
                        for di in 0..3i64 {
                            for dj in 0..3i64 {
                                let (ii, jj) = (i + di - 1, j + dj - 1);
                                if !(0..5).contains(&ii) || !(0..4).contains(&jj) {
                                    continue;
                                }
                                for c in 0..2 {
                                    let px = x[[e, ((ii * 4 + jj) * 2 + c) as usize]];
                                    s += px * w[[((di * 3 + dj) * 2 + c) as usize, o]];
                                }
                            }
                        }
                        let got = y[[e, ((i * 4 + j) * 3) as usize + o]];
                        assert!((got - s).abs() < 1e-12, "{got} vs {s}");
                    }
                }
            }
        }
    }

    #[test]
    fn pooling_takes_the_maximum_of_each_square() {
        let pool = MaxPool::square(Shape {
            height: 2,
            width: 4,
            channels: 1,
        });
        let x =
            Array2::from_shape_vec((1, 8), vec![1.0, 5.0, 2.0, 0.0, 3.0, 4.0, 7.0, 1.0]).unwrap();
        let (y, arg) = pool.forward::<f64>(x.view());
        assert_eq!(y.row(0).to_vec(), vec![5.0, 7.0]);
        assert_eq!(arg, vec![1, 6]);
        let dx = pool.backward(&arg, Array2::from_elem((1, 2), 1.0).view());
        assert_eq!(
            dx.row(0).to_vec(),
            vec![0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
        );
    }

    /// A `1 x k` kernel over a one-pixel-high image is the 1-D convolution of a sequence, and
    /// `1 x 2` pooling halves the sequence.
    #[test]
    fn a_one_row_kernel_convolves_a_sequence() {
        let mut layout = Layout::new();
        let input = Shape {
            height: 1,
            width: 6,
            channels: 2,
        };
        let conv = Conv2d::rect(&mut layout, "s", input, 3, (1, 5));
        assert_eq!(conv.w.rows, 10);
        let mut rng = StdRng::seed_from_u64(2);
        let flat: Vec<f64> = (0..layout.len())
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        let x = Array2::from_shape_fn((2, input.len()), |_| rng.random_range(-1.0..1.0));
        let (y, _) = conv.forward(&flat, x.view());
        let w = conv.w.view(&flat);
        for e in 0..2 {
            for t in 0..6i64 {
                for o in 0..3 {
                    let mut s = conv.b.slice(&flat)[o];
                    for d in 0..5i64 {
                        let u = t + d - 2;
                        if (0..6).contains(&u) {
                            for c in 0..2 {
                                s += x[[e, (u * 2 + c) as usize]] * w[[(d * 2 + c) as usize, o]];
                            }
                        }
                    }
                    let got = y[[e, (t * 3) as usize + o]];
                    assert!((got - s).abs() < 1e-12, "{got} vs {s}");
                }
            }
        }
        let pool = MaxPool::along_width(conv.output());
        assert_eq!(pool.output().width, 3);
        let (p, _) = pool.forward(y.view());
        for t in 0..3 {
            let m = y[[0, 6 * t]].max(y[[0, 6 * t + 3]]);
            assert_eq!(p[[0, 3 * t]], m);
        }
    }
}
