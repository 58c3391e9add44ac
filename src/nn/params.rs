//! One flat parameter vector per policy, with named matrix views, and the gradient sinks that
//! a backward pass writes into (one summed vector, or one contiguous row per episode).

use ndarray::{
    linalg::general_mat_mul, s, Array2, ArrayView1, ArrayView2, ArrayView3, ArrayViewMut2, Axis,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::real::Real;
use crate::{Error, Result};

/// A named `rows x cols` matrix (a vector when `cols == 1`) inside the flat parameter vector,
/// stored row-major from `offset`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Block {
    pub name: String,
    pub offset: usize,
    pub rows: usize,
    pub cols: usize,
}

impl Block {
    pub fn len(&self) -> usize {
        self.rows * self.cols
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The block's entries in `flat`.
    pub fn slice<'a, F>(&self, flat: &'a [F]) -> &'a [F] {
        &flat[self.offset..self.offset + self.len()]
    }

    pub fn slice_mut<'a, F>(&self, flat: &'a mut [F]) -> &'a mut [F] {
        &mut flat[self.offset..self.offset + self.len()]
    }

    /// The block as a `rows x cols` matrix view of `flat`.
    pub fn view<'a, F>(&self, flat: &'a [F]) -> ArrayView2<'a, F> {
        ArrayView2::from_shape((self.rows, self.cols), self.slice(flat)).expect("block fits")
    }

    pub fn view_mut<'a, F>(&self, flat: &'a mut [F]) -> ArrayViewMut2<'a, F> {
        ArrayViewMut2::from_shape((self.rows, self.cols), self.slice_mut(flat)).expect("block fits")
    }

    /// The block as a vector view (for biases).
    pub fn vector<'a, F>(&self, flat: &'a [F]) -> ArrayView1<'a, F> {
        ArrayView1::from(self.slice(flat))
    }
}

/// The named blocks of one policy's flat parameter vector, in order, without gaps.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Layout {
    blocks: Vec<Block>,
    len: usize,
}

impl Layout {
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends a `rows x cols` block and returns it.
    pub fn add(&mut self, name: impl Into<String>, rows: usize, cols: usize) -> Block {
        let b = Block {
            name: name.into(),
            offset: self.len,
            rows,
            cols,
        };
        self.len += b.len();
        self.blocks.push(b.clone());
        b
    }

    /// Total number of parameters.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// The block called `name`.
    pub fn block(&self, name: &str) -> Option<&Block> {
        self.blocks.iter().find(|b| b.name == name)
    }

    /// Error unless `flat` has exactly this layout's length.
    pub fn check(&self, flat_len: usize, what: &str) -> Result<()> {
        if flat_len != self.len {
            return Err(Error::invalid(format!(
                "{what} has {flat_len} entries, the policy has {} parameters",
                self.len
            )));
        }
        Ok(())
    }
}

/// How a backward pass reduces parameter gradients over the episodes of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reduce {
    /// One vector: the sum over all episodes and steps.
    Sum,
    /// One contiguous row per episode (`K x d`), e.g. the score vectors that make the Fisher's S.
    PerEpisode,
}

/// One parameter-gradient contribution, deferred until the sequential part of a backward pass
/// is done, so that it becomes one matrix product (summed) or one per episode (rows).
pub(crate) enum GradOp<'a, F> {
    /// `block += x^T dy` over the valid steps; `x` is `(T, B, rows)`, `dy` is `(T, B, cols)`.
    Weight {
        block: &'a Block,
        x: ArrayView3<'a, F>,
        dy: ArrayView3<'a, F>,
        lengths: &'a [usize],
    },
    /// `block += sum of dy` over the valid steps; `dy` is `(T, B, len)`.
    Bias {
        block: &'a Block,
        dy: ArrayView3<'a, F>,
        lengths: &'a [usize],
    },
}

fn flat2<'a, F>(a: &ArrayView3<'a, F>) -> ArrayView2<'a, F> {
    let (t, b, n) = a.dim();
    a.clone()
        .into_shape_with_order((t * b, n))
        .expect("time-major arrays are contiguous")
}

impl<F: Real> GradOp<'_, F> {
    fn block(&self) -> &Block {
        match self {
            GradOp::Weight { block, .. } | GradOp::Bias { block, .. } => block,
        }
    }

    /// Adds this op's summed contribution into `out` (the block's own slice).
    fn apply_sum(&self, out: &mut [F]) {
        match self {
            GradOp::Weight { block, x, dy, .. } => {
                let mut w =
                    ArrayViewMut2::from_shape((block.rows, block.cols), out).expect("block");
                general_mat_mul(F::one(), &flat2(x).t(), &flat2(dy), F::one(), &mut w);
            }
            GradOp::Bias { dy, .. } => {
                let s = flat2(dy).sum_axis(Axis(0));
                for (o, v) in out.iter_mut().zip(s.iter()) {
                    *o += *v;
                }
            }
        }
    }

    /// Adds episode `e`'s contribution (its valid steps) into `out`.
    fn apply_episode(&self, e: usize, out: &mut [F]) {
        match self {
            GradOp::Weight {
                block,
                x,
                dy,
                lengths,
            } => {
                let len = lengths[e];
                let mut w =
                    ArrayViewMut2::from_shape((block.rows, block.cols), out).expect("block");
                let xe = x.slice(s![..len, e, ..]);
                let de = dy.slice(s![..len, e, ..]);
                general_mat_mul(F::one(), &xe.t(), &de, F::one(), &mut w);
            }
            GradOp::Bias { dy, lengths, .. } => {
                for t in 0..lengths[e] {
                    for (o, v) in out.iter_mut().zip(dy.slice(s![t, e, ..]).iter()) {
                        *o += *v;
                    }
                }
            }
        }
    }
}

/// Runs the deferred ops into a summed gradient of length `d`.
pub(crate) fn reduce_sum<F: Real>(d: usize, ops: &[GradOp<'_, F>]) -> Vec<F> {
    let mut g = vec![F::zero(); d];
    // Blocks are disjoint, so ops on distinct blocks could run in parallel; several ops may
    // share a block (they then run in order) which keeps the result deterministic.
    for op in ops {
        let b = op.block();
        op.apply_sum(&mut g[b.offset..b.offset + b.len()]);
    }
    g
}

/// Runs the deferred ops into one row per episode (`B x d`), episodes in parallel; each row is
/// computed by the same sequence of operations whatever the thread count, so the result is
/// bit-identical to a single-thread run.
pub(crate) fn reduce_per_episode<F: Real>(d: usize, k: usize, ops: &[GradOp<'_, F>]) -> Array2<F> {
    let mut s = Array2::<F>::zeros((k, d));
    s.as_slice_mut()
        .expect("fresh array is contiguous")
        .par_chunks_mut(d.max(1))
        .enumerate()
        .for_each(|(e, row)| {
            for op in ops {
                let b = op.block();
                op.apply_episode(e, &mut row[b.offset..b.offset + b.len()]);
            }
        });
    s
}
