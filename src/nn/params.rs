//! One flat parameter vector per policy, with named matrix views, and the gradient sinks that
//! a backward pass writes into (one summed vector, or one contiguous row per episode).

use ndarray::{
    linalg::general_mat_mul, s, Array2, Array3, ArrayView1, ArrayView2, ArrayView3, ArrayViewMut2,
    Axis,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::gemm::gemm;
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
    /// `block[ids[t, b]] += dy[t, b]` over the valid steps: an embedding table's gradient;
    /// `ids` is `(T, B)` (each `< rows`), `dy` is `(T, B, cols)`.
    Rows {
        block: &'a Block,
        ids: ArrayView2<'a, usize>,
        dy: ArrayView3<'a, F>,
        lengths: &'a [usize],
    },
}

/// The flat indices `t * b + r` of the valid steps (`t < lengths[r]`) of a time-major
/// `(t, b, ..)` batch, in order; `None` when they are nearly all of it (gathering would not
/// pay).
pub(crate) fn sparse_rows(lengths: &[usize], t: usize, b: usize) -> Option<Vec<usize>> {
    let rows: Vec<usize> = (0..t)
        .flat_map(|s| {
            (0..b)
                .filter(move |&r| s < lengths[r])
                .map(move |r| s * b + r)
        })
        .collect();
    (rows.len() * 10 < t * b * 9).then_some(rows)
}

/// `f` (a row-wise map of a time-major `(T, B, in)` batch to `(T, B, width)`) at the valid
/// steps only (`t < lengths[b]`); rows at padded steps are zero. Rows do not mix in `f`, and a
/// batch of episodes of mixed lengths is mostly padding.
pub(crate) fn at_valid_steps<F: Real>(
    x: ArrayView3<F>,
    lengths: &[usize],
    f: impl Fn(ArrayView3<F>) -> Array3<F>,
) -> Array3<F> {
    let (t, b, _) = x.dim();
    let Some(rows) = sparse_rows(lengths, t, b) else {
        return f(x);
    };
    scatter_rows(f(gather_rows(x, &rows).view()), &rows, t, b)
}

/// The rows `rows` (flat indices `t * B + b`, as [`sparse_rows`] gives) of a time-major batch,
/// as a `(rows, 1, n)` batch of one-step sequences.
pub(crate) fn gather_rows<F: Real>(x: ArrayView3<F>, rows: &[usize]) -> Array3<F> {
    let (t, b, n) = x.dim();
    let x2 = x.into_shape_with_order((t * b, n)).expect("contiguous");
    x2.select(Axis(0), rows).insert_axis(Axis(1))
}

/// Inverse of [`gather_rows`]: `a` `(rows, 1, w)` placed at `rows` of a zero `(t, b, w)` batch.
pub(crate) fn scatter_rows<F: Real>(a: Array3<F>, rows: &[usize], t: usize, b: usize) -> Array3<F> {
    let w = a.dim().2;
    let mut z = Array2::zeros((t * b, w));
    for (&r, ar) in rows.iter().zip(a.outer_iter()) {
        z.row_mut(r).assign(&ar.index_axis(Axis(0), 0));
    }
    z.into_shape_with_order((t, b, w)).expect("contiguous")
}

fn flat2<'a, F>(a: &ArrayView3<'a, F>) -> ArrayView2<'a, F> {
    let (t, b, n) = a.dim();
    (*a).into_shape_with_order((t * b, n))
        .expect("time-major arrays are contiguous")
}

impl<F: Real> GradOp<'_, F> {
    fn block(&self) -> &Block {
        match self {
            GradOp::Weight { block, .. }
            | GradOp::Bias { block, .. }
            | GradOp::Rows { block, .. } => block,
        }
    }

    /// Adds (or with `overwrite`, writes) this op's summed contribution into `out`, the
    /// block's own slice.
    fn apply_sum(&self, out: &mut [F], overwrite: bool) {
        // gemm with beta = 0 does not read the output (matrixmultiply's contract).
        let beta = if overwrite { F::zero() } else { F::one() };
        match self {
            GradOp::Weight {
                block,
                x,
                dy,
                lengths,
            } => {
                let mut w =
                    ArrayViewMut2::from_shape((block.rows, block.cols), out).expect("block");
                let (t, b, _) = x.dim();
                match sparse_rows(lengths, t, b) {
                    // The valid steps gathered: padded ones add nothing but their cost.
                    Some(rows) => {
                        let xs = flat2(x).select(Axis(0), &rows);
                        let ds = flat2(dy).select(Axis(0), &rows);
                        gemm(F::one(), &xs.t(), &ds, beta, &mut w);
                    }
                    None => gemm(F::one(), &flat2(x).t(), &flat2(dy), beta, &mut w),
                }
            }
            GradOp::Bias { dy, lengths, .. } => {
                // Valid steps only, so that nothing at padded steps can leak in. Not
                // `beta * o + v`: 0 * NaN left in a reused buffer would stay NaN.
                if overwrite {
                    out.iter_mut().for_each(|o| *o = F::zero());
                }
                for (e, &len) in lengths.iter().enumerate() {
                    for t in 0..len {
                        for (o, v) in out.iter_mut().zip(dy.slice(s![t, e, ..]).iter()) {
                            *o += *v;
                        }
                    }
                }
            }
            GradOp::Rows {
                block,
                ids,
                dy,
                lengths,
            } => {
                // The whole table zeroed: only the rows read are added to.
                if overwrite {
                    out.iter_mut().for_each(|o| *o = F::zero());
                }
                for e in 0..lengths.len() {
                    add_rows(block, ids, dy, lengths, e, out);
                }
            }
        }
    }

    /// Adds (or with `overwrite`, writes) episode `e`'s contribution (its valid steps).
    fn apply_episode(&self, e: usize, out: &mut [F], overwrite: bool) {
        let beta = if overwrite { F::zero() } else { F::one() };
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
                general_mat_mul(F::one(), &xe.t(), &de, beta, &mut w);
            }
            GradOp::Bias { dy, lengths, .. } => {
                if overwrite {
                    out.iter_mut().for_each(|o| *o = F::zero());
                }
                for t in 0..lengths[e] {
                    for (o, v) in out.iter_mut().zip(dy.slice(s![t, e, ..]).iter()) {
                        *o += *v;
                    }
                }
            }
            GradOp::Rows {
                block,
                ids,
                dy,
                lengths,
            } => {
                if overwrite {
                    out.iter_mut().for_each(|o| *o = F::zero());
                }
                add_rows(block, ids, dy, lengths, e, out);
            }
        }
    }
}

/// `out[ids[t, e]] += dy[t, e]` (rows of `block`'s width) over episode `e`'s valid steps, in
/// step order, so that a summed or per-episode result does not depend on the thread count.
fn add_rows<F: Real>(
    block: &Block,
    ids: &ArrayView2<usize>,
    dy: &ArrayView3<F>,
    lengths: &[usize],
    e: usize,
    out: &mut [F],
) {
    let w = block.cols;
    for t in 0..lengths[e] {
        let r = ids[[t, e]];
        for (o, v) in out[r * w..(r + 1) * w]
            .iter_mut()
            .zip(dy.slice(s![t, e, ..]).iter())
        {
            *o += *v;
        }
    }
}

/// For each op, whether it is the first on its block (it then overwrites instead of adding,
/// which saves reading the output); and the blocks no op touches (they are zeroed).
fn plan<'b, F: Real>(layout: &'b Layout, ops: &[GradOp<'_, F>]) -> (Vec<bool>, Vec<&'b Block>) {
    let mut seen: Vec<usize> = Vec::new();
    let first = ops
        .iter()
        .map(|op| {
            let off = op.block().offset;
            if seen.contains(&off) {
                false
            } else {
                seen.push(off);
                true
            }
        })
        .collect();
    let untouched = layout
        .blocks()
        .iter()
        .filter(|b| !seen.contains(&b.offset))
        .collect();
    (first, untouched)
}

/// Runs the deferred ops into a summed gradient, reusing `out`'s allocation.
pub(crate) fn reduce_sum<F: Real>(
    layout: &Layout,
    ops: &[GradOp<'_, F>],
    mut out: Vec<F>,
) -> Vec<F> {
    out.resize(layout.len(), F::zero());
    let (first, untouched) = plan(layout, ops);
    for b in untouched {
        b.slice_mut(&mut out)
            .iter_mut()
            .for_each(|v| *v = F::zero());
    }
    for (op, &fst) in ops.iter().zip(&first) {
        let b = op.block();
        op.apply_sum(&mut out[b.offset..b.offset + b.len()], fst);
    }
    out
}

/// Runs the deferred ops into one row per episode (`k x d`), reusing `out` when its shape
/// fits. Episodes run in parallel; each row is computed by the same sequence of operations
/// whatever the thread count, so the result is bit-identical to a single-thread run.
pub(crate) fn reduce_per_episode<F: Real>(
    layout: &Layout,
    k: usize,
    ops: &[GradOp<'_, F>],
    out: Option<Array2<F>>,
) -> Array2<F> {
    let d = layout.len();
    let mut s = match out {
        Some(a) if a.dim() == (k, d) && a.is_standard_layout() => a,
        _ => Array2::<F>::zeros((k, d)),
    };
    let (first, untouched) = plan(layout, ops);
    s.as_slice_mut()
        .expect("standard layout")
        .par_chunks_mut(d.max(1))
        .enumerate()
        .for_each(|(e, row)| {
            for b in &untouched {
                b.slice_mut(row).iter_mut().for_each(|v| *v = F::zero());
            }
            for (op, &fst) in ops.iter().zip(&first) {
                let b = op.block();
                op.apply_episode(e, &mut row[b.offset..b.offset + b.len()], fst);
            }
        });
    s
}
