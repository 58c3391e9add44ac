//! Multi-layer perceptron: hidden layers with one activation, then a linear output layer; and
//! the cache its backward pass reads. The reactive policy on it is in [`super::mlp_policy`].

use ndarray::{Array3, ArrayView3};
use rand::rngs::StdRng;

use super::layers::{Activation, Linear};
use super::params::{gather_rows, scatter_rows, sparse_rows, GradOp, Layout};
use super::real::Real;

/// `in -> hidden[0] -> ... -> out`, activation after every hidden layer, none after the last.
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    pub layers: Vec<Linear>,
    pub activation: Activation,
}

/// Post-activation outputs of the hidden layers, `(T, B, hidden[l])` each.
#[derive(Debug, Clone)]
pub struct MlpCache<F> {
    pub hidden: Vec<Array3<F>>,
}

impl Mlp {
    /// Adds blocks `{name}.{l}.w/b` to `layout`.
    pub fn new(
        layout: &mut Layout,
        name: &str,
        inputs: usize,
        hidden: &[usize],
        outputs: usize,
        activation: Activation,
    ) -> Self {
        let mut dims = vec![inputs];
        dims.extend_from_slice(hidden);
        dims.push(outputs);
        let layers = dims
            .windows(2)
            .enumerate()
            .map(|(l, w)| Linear::new(layout, &format!("{name}.{l}"), w[0], w[1]))
            .collect();
        Mlp { layers, activation }
    }

    /// He-style gain for ReLU hidden layers, Glorot for tanh; `out_gain` for the output layer.
    pub fn init<F: Real>(&self, flat: &mut [F], out_gain: f64, rng: &mut StdRng) {
        let hidden_gain = match self.activation {
            Activation::Relu => 2f64.sqrt(),
            Activation::Tanh => 1.0,
        };
        let n = self.layers.len();
        for (l, layer) in self.layers.iter().enumerate() {
            layer.init(flat, if l + 1 == n { out_gain } else { hidden_gain }, rng);
        }
    }

    /// Forward over `(T, B, in)`; returns the output and the cache for backward.
    pub fn forward<F: Real>(&self, flat: &[F], x: ArrayView3<F>) -> (Array3<F>, MlpCache<F>) {
        let mut hidden = Vec::with_capacity(self.layers.len().saturating_sub(1));
        let mut cur: Option<Array3<F>> = None;
        for (l, layer) in self.layers.iter().enumerate() {
            let input = cur.as_ref().map(|a| a.view()).unwrap_or(x.view());
            let mut y = layer.forward3(flat, input);
            if l + 1 < self.layers.len() {
                self.activation
                    .forward(y.as_slice_mut().expect("contiguous"));
                if let Some(prev) = cur.take() {
                    hidden.push(prev);
                }
                cur = Some(y);
            } else {
                if let Some(prev) = cur.take() {
                    hidden.push(prev);
                }
                return (y, MlpCache { hidden });
            }
        }
        unreachable!("an MLP has at least one layer")
    }

    /// [`Mlp::forward`] at the valid steps only (`t < lengths[b]`): the outputs and the cache
    /// are zero at padded steps, which every loss and gradient masks. Rows do not mix, so each
    /// valid row is the same as `forward`'s.
    pub fn forward_valid<F: Real>(
        &self,
        flat: &[F],
        x: ArrayView3<F>,
        lengths: &[usize],
    ) -> (Array3<F>, MlpCache<F>) {
        let (t, b, _) = x.dim();
        let Some(rows) = sparse_rows(lengths, t, b) else {
            return self.forward(flat, x);
        };
        let (out, cache) = self.forward(flat, gather_rows(x, &rows).view());
        let scatter = |a| scatter_rows(a, &rows, t, b);
        let hidden = cache.hidden.into_iter().map(scatter).collect();
        (scatter(out), MlpCache { hidden })
    }

    /// Pre-activation gradients of every layer, first to last, for output gradient `dout`.
    pub fn backward_deltas<F: Real>(
        &self,
        flat: &[F],
        cache: &MlpCache<F>,
        dout: Array3<F>,
    ) -> Vec<Array3<F>> {
        let n = self.layers.len();
        let mut deltas = vec![dout];
        for l in (1..n).rev() {
            let mut dx = self.layers[l].backward_input(flat, deltas.last().expect("one").view());
            self.activation.backward(
                cache.hidden[l - 1].as_slice().expect("contiguous"),
                dx.as_slice_mut().expect("contiguous"),
            );
            deltas.push(dx);
        }
        deltas.reverse();
        deltas
    }

    /// Parameter-gradient ops from the deltas of [`Mlp::backward_deltas`].
    pub(crate) fn grad_ops<'a, F: Real>(
        &'a self,
        x: ArrayView3<'a, F>,
        cache: &'a MlpCache<F>,
        deltas: &'a [Array3<F>],
        lengths: &'a [usize],
        ops: &mut Vec<GradOp<'a, F>>,
    ) {
        for (l, layer) in self.layers.iter().enumerate() {
            let input = if l == 0 {
                x
            } else {
                cache.hidden[l - 1].view()
            };
            layer.grad_ops(input, deltas[l].view(), lengths, ops);
        }
    }
}
