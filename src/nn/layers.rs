//! Linear layers and elementwise activations, forward and backward, on time-major batches.

use ndarray::{Array2, Array3, ArrayView2, ArrayView3};
use rand::rngs::StdRng;
use rand::RngExt;
use serde::{Deserialize, Serialize};

use super::gemm::gemm;
use super::params::{Block, GradOp, Layout};
use super::real::{self, Real};

/// Elementwise nonlinearity after a hidden layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    Relu,
    Tanh,
}

impl Activation {
    /// Applies the activation in place.
    pub fn forward<F: Real>(self, z: &mut [F]) {
        match self {
            Activation::Relu => z.iter_mut().for_each(|v| *v = v.max(F::zero())),
            Activation::Tanh => z.iter_mut().for_each(|v| *v = real::tanh(*v)),
        }
    }

    /// Turns `dy` (gradient w.r.t. the output `y`) into the gradient w.r.t. the input, in place.
    pub fn backward<F: Real>(self, y: &[F], dy: &mut [F]) {
        match self {
            Activation::Relu => y.iter().zip(dy.iter_mut()).for_each(|(y, d)| {
                if *y <= F::zero() {
                    *d = F::zero()
                }
            }),
            Activation::Tanh => y
                .iter()
                .zip(dy.iter_mut())
                .for_each(|(y, d)| *d *= F::one() - *y * *y),
        }
    }
}

/// `y = x W + b` with `W` stored `in x out`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linear {
    pub w: Block,
    pub b: Block,
}

impl Linear {
    /// Adds the layer's blocks `{name}.w` and `{name}.b` to `layout`.
    pub fn new(layout: &mut Layout, name: &str, inputs: usize, outputs: usize) -> Self {
        let w = layout.add(format!("{name}.w"), inputs, outputs);
        let b = layout.add(format!("{name}.b"), 1, outputs);
        Linear { w, b }
    }

    pub fn inputs(&self) -> usize {
        self.w.rows
    }

    pub fn outputs(&self) -> usize {
        self.w.cols
    }

    /// Glorot-uniform weights scaled by `gain`, zero bias.
    pub fn init<F: Real>(&self, flat: &mut [F], gain: f64, rng: &mut StdRng) {
        let a = gain * (6.0 / (self.inputs() + self.outputs()) as f64).sqrt();
        for v in self.w.slice_mut(flat) {
            *v = F::c(rng.random_range(-a..a));
        }
        self.b
            .slice_mut(flat)
            .iter_mut()
            .for_each(|v| *v = F::zero());
    }

    /// Forward over `N x in` rows.
    pub fn forward<F: Real>(&self, flat: &[F], x: ArrayView2<F>) -> Array2<F> {
        let mut y =
            Array2::from_shape_fn((x.nrows(), self.outputs()), |(_, j)| self.b.slice(flat)[j]);
        gemm(F::one(), &x, &self.w.view(flat), F::one(), &mut y);
        y
    }

    /// Forward over a time-major `(T, B, in)` batch.
    pub fn forward3<F: Real>(&self, flat: &[F], x: ArrayView3<F>) -> Array3<F> {
        let (t, b, n) = x.dim();
        let x2 = x.into_shape_with_order((t * b, n)).expect("contiguous");
        self.forward(flat, x2)
            .into_shape_with_order((t, b, self.outputs()))
            .expect("contiguous")
    }

    /// Gradient w.r.t. the input, `dx = dy W^T`, for `(T, B, out)`.
    pub fn backward_input<F: Real>(&self, flat: &[F], dy: ArrayView3<F>) -> Array3<F> {
        let (t, b, n) = dy.dim();
        let dy2 = dy.into_shape_with_order((t * b, n)).expect("contiguous");
        let mut dx = Array2::zeros((t * b, self.inputs()));
        gemm(F::one(), &dy2, &self.w.view(flat).t(), F::zero(), &mut dx);
        dx.into_shape_with_order((t, b, self.inputs()))
            .expect("contiguous")
    }

    /// The deferred parameter-gradient ops for input `x` and output gradient `dy`.
    pub(crate) fn grad_ops<'a, F: Real>(
        &'a self,
        x: ArrayView3<'a, F>,
        dy: ArrayView3<'a, F>,
        lengths: &'a [usize],
        ops: &mut Vec<GradOp<'a, F>>,
    ) {
        ops.push(GradOp::Weight {
            block: &self.w,
            x,
            dy,
            lengths,
        });
        ops.push(GradOp::Bias {
            block: &self.b,
            dy,
            lengths,
        });
    }
}
