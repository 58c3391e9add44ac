//! Dot-product attention of a decoder over an encoder's memory (after Luong et al. 2015, the
//! "general" score): at each decoder step the query `q = h Wa + ba` scores every position `i`
//! of the input by `q . m_i`, the scores' softmax over the sequence's own positions weights
//! the memory, and the weighted sum (the context) joins the decoder state before the output
//! layer. The decoder sees the whole input at every step, not only its final summary.

use ndarray::{s, Array3, ArrayView3};

use super::layers::Linear;
use super::params::Layout;
use super::real::Real;

/// The query layer of the attention: decoder state `H` to memory width `W`.
#[derive(Debug, Clone, PartialEq)]
pub struct Attention {
    pub query: Linear,
}

/// What the forward pass keeps for the backward: queries, weights and contexts.
#[derive(Debug, Clone)]
pub(crate) struct Attended<F> {
    /// `(T, B, W)`.
    pub query: Array3<F>,
    /// `(T, B, Te)`, zero past each sequence's length.
    pub weights: Array3<F>,
    /// `[decoder state | context]`, `(T, B, H + W)`: the output layer's input.
    pub joined: Array3<F>,
}

impl Attention {
    /// Adds the query layer `{name}.w`, `{name}.b`.
    pub fn new(layout: &mut Layout, name: &str, hidden: usize, width: usize) -> Self {
        Attention {
            query: Linear::new(layout, name, hidden, width),
        }
    }

    /// Weights and contexts for decoder states `h` `(T, B, H)` over `memory` `(Te, B, W)` whose
    /// sequence `b` has `lengths[b]` positions.
    pub(crate) fn forward<F: Real>(
        &self,
        params: &[F],
        h: ArrayView3<F>,
        memory: ArrayView3<F>,
        lengths: &[usize],
    ) -> Attended<F> {
        let query = self.query.forward3(params, h);
        let (t_max, b, hd) = h.dim();
        let (te, _, w) = memory.dim();
        let mut weights = Array3::zeros((t_max, b, te));
        let mut joined = Array3::zeros((t_max, b, hd + w));
        joined.slice_mut(s![.., .., ..hd]).assign(&h);
        for t in 0..t_max {
            for r in 0..b {
                let q = query.slice(s![t, r, ..]);
                let len = lengths[r];
                let scores: Vec<F> = (0..len)
                    .map(|i| q.dot(&memory.slice(s![i, r, ..])))
                    .collect();
                let max = scores.iter().fold(F::neg_infinity(), |m, &v| m.max(v));
                let e: Vec<F> = scores.iter().map(|&v| (v - max).exp()).collect();
                let z: F = e.iter().copied().sum();
                let mut ctx = joined.slice_mut(s![t, r, hd..]);
                for (i, ei) in e.into_iter().enumerate() {
                    let a = ei / z;
                    weights[[t, r, i]] = a;
                    ctx.scaled_add(a, &memory.slice(s![i, r, ..]));
                }
            }
        }
        Attended {
            query,
            weights,
            joined,
        }
    }

    /// From the gradient of the contexts `dctx` `(T, B, W)`: the gradient of the queries
    /// `(T, B, W)`, and adds the memory's to `dmemory` `(Te, B, W)`.
    pub(crate) fn backward<F: Real>(
        &self,
        att: &Attended<F>,
        dctx: ArrayView3<F>,
        memory: ArrayView3<F>,
        lengths: &[usize],
        dmemory: &mut Array3<F>,
    ) -> Array3<F> {
        let (t_max, b, w) = dctx.dim();
        let mut dq = Array3::zeros((t_max, b, w));
        for t in 0..t_max {
            for (r, &len) in lengths.iter().enumerate().take(b) {
                let dc = dctx.slice(s![t, r, ..]);
                // d weight_i = dctx . m_i; through the softmax: a_i (d a_i - sum_j a_j d a_j).
                let da: Vec<F> = (0..len)
                    .map(|i| dc.dot(&memory.slice(s![i, r, ..])))
                    .collect();
                let a = att.weights.slice(s![t, r, ..]);
                let mean: F = (0..len).map(|i| a[i] * da[i]).sum();
                let q = att.query.slice(s![t, r, ..]);
                for (i, &dai) in da.iter().enumerate() {
                    let de = a[i] * (dai - mean);
                    dq.slice_mut(s![t, r, ..])
                        .scaled_add(de, &memory.slice(s![i, r, ..]));
                    let mut dm = dmemory.slice_mut(s![i, r, ..]);
                    dm.scaled_add(a[i], &dc);
                    dm.scaled_add(de, &q);
                }
            }
        }
        dq
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array3;

    #[test]
    fn weights_are_a_softmax_over_each_sequence_and_the_context_their_mean() {
        let mut layout = Layout::new();
        let att = Attention::new(&mut layout, "att", 2, 2);
        // Query = state (identity weights, zero bias).
        let mut p = vec![0.0f64; layout.len()];
        p[att.query.w.offset] = 1.0;
        p[att.query.w.offset + 3] = 1.0;
        let h = Array3::from_shape_vec((1, 2, 2), vec![3.0, 0.0, 0.0, 1.0]).unwrap();
        // Sequence 0 has 3 positions, sequence 1 has 2 (its third is padding, and huge).
        let mut m = Array3::zeros((3, 2, 2));
        for (i, v) in [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]].iter().enumerate() {
            m[[i, 0, 0]] = v[0];
            m[[i, 0, 1]] = v[1];
        }
        m[[0, 1, 1]] = 2.0;
        m[[2, 1, 1]] = 100.0;
        let a = att.forward(&p, h.view(), m.view(), &[3, 2]);
        // Scores of sequence 0: 3, 0, -3.
        let z = 3f64.exp() + 1.0 + (-3f64).exp();
        let want = [3f64.exp() / z, 1.0 / z, (-3f64).exp() / z];
        for (i, w) in want.iter().enumerate() {
            assert!((a.weights[[0, 0, i]] - w).abs() < 1e-12);
        }
        let ctx0 = [want[0] - want[2], want[1]];
        assert!((a.joined[[0, 0, 2]] - ctx0[0]).abs() < 1e-12);
        assert!((a.joined[[0, 0, 3]] - ctx0[1]).abs() < 1e-12);
        // Sequence 1: scores 2, 0; the padded position has no weight.
        assert_eq!(a.weights[[0, 1, 2]], 0.0);
        let w1 = 2f64.exp() / (2f64.exp() + 1.0);
        assert!((a.weights[[0, 1, 0]] - w1).abs() < 1e-12);
        assert!((a.joined[[0, 1, 3]] - 2.0 * w1).abs() < 1e-12);
        // The state itself comes first.
        assert_eq!(a.joined.slice(s![0, .., ..2]), h.slice(s![0, .., ..]));
    }
}
