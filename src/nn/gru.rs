//! GRU layer (Cho et al. 2014, with the reset gate applied after the hidden product, as cuDNN
//! and PyTorch do) over masked time-major batches, with backpropagation through time:
//!
//! `r = σ(x Wr + br + h Ur + cr)`, `z = σ(x Wz + bz + h Uz + cz)`,
//! `n = tanh(x Wn + bn + r ⊙ (h Un + cn))`, `h' = (1 − z) ⊙ n + z ⊙ h`.
//!
//! The input side `x W + b` and the hidden side `h U + c` are each one [`Linear`] of width `3H`
//! (`[r | z | n]`), so the input projection of all steps is one product. The recurrent policy
//! on it is in [`super::recurrent_policy`].

use ndarray::{s, Array2, Array3, ArrayView2, ArrayView3, Axis};
use rand::rngs::StdRng;
use rand::RngExt;

use super::gemm::gemm;
use super::layers::Linear;
use super::params::{at_valid_steps, GradOp, Layout};
use super::real::{sigmoid, tanh, Real};

/// One GRU layer; see the module docs for the equations.
#[derive(Debug, Clone, PartialEq)]
pub struct Gru {
    /// `x W + b`, `in -> 3H`.
    pub input: Linear,
    /// `h U + c`, `H -> 3H`.
    pub recurrent: Linear,
    pub hidden: usize,
}

/// What the backward pass needs from a forward pass over `T` steps and `B` sequences.
#[derive(Debug, Clone)]
pub struct GruCache<F> {
    /// Activated gates `[r | z | n]`, `(T, B, 3H)`.
    pub gates: Array3<F>,
    /// The hidden side of the candidate before the reset gate, `h Un + cn`, `(T, B, H)`.
    pub hn: Array3<F>,
    /// Hidden states `(T+1, B, H)`, index 0 the initial state.
    pub h: Array3<F>,
}

impl<F: Real> GruCache<F> {
    /// Hidden states after each step, `(T, B, H)`.
    pub fn outputs(&self) -> ArrayView3<'_, F> {
        self.h.slice(s![1.., .., ..])
    }
}

/// Pre-activation gradients of both sides, `(T, B, 3H)` each, and of the initial state.
#[derive(Debug, Clone)]
pub struct GruDeltas<F> {
    /// W.r.t. `x W + b`.
    pub dx_side: Array3<F>,
    /// W.r.t. `h U + c` (the candidate's part is gated by `r`, so the sides differ there).
    pub dh_side: Array3<F>,
    pub dh0: Array2<F>,
}

impl Gru {
    /// Adds blocks `{name}.x.w`, `{name}.x.b`, `{name}.h.w`, `{name}.h.b`.
    pub fn new(layout: &mut Layout, name: &str, inputs: usize, hidden: usize) -> Self {
        let input = Linear::new(layout, &format!("{name}.x"), inputs, 3 * hidden);
        let recurrent = Linear::new(layout, &format!("{name}.h"), hidden, 3 * hidden);
        Gru {
            input,
            recurrent,
            hidden,
        }
    }

    pub fn inputs(&self) -> usize {
        self.input.inputs()
    }

    /// Uniform(-1/sqrt(H), 1/sqrt(H)) weights and biases, the usual GRU initialisation (no
    /// gate needs a bias of its own: `z` near 1/2 already keeps half of the state).
    pub fn init<F: Real>(&self, flat: &mut [F], rng: &mut StdRng) {
        let a = 1.0 / (self.hidden as f64).sqrt();
        for blk in [
            &self.input.w,
            &self.input.b,
            &self.recurrent.w,
            &self.recurrent.b,
        ] {
            for v in blk.slice_mut(flat) {
                *v = F::c(rng.random_range(-a..a));
            }
        }
    }

    /// One rollout step of every row on its observation `(B, in)`: updates `h` in place.
    pub fn advance<F: Real>(&self, flat: &[F], h: &mut Array2<F>, obs: ArrayView2<F>) {
        let zx = self.input.forward(flat, obs);
        self.step(flat, zx.view(), h, |_| true);
    }

    /// One step for a batch: `zx` is this step's input side `(B, 3H)`; updates `h` for the
    /// rows whose `active` flag is set and returns their activated gates and `h Un + cn`
    /// (zero for the other rows, whose sequences ended and which keep their state).
    pub fn step<F: Real>(
        &self,
        flat: &[F],
        zx: ArrayView2<F>,
        h: &mut Array2<F>,
        active: impl Fn(usize) -> bool,
    ) -> (Array2<F>, Array2<F>) {
        let (b, hd) = (h.nrows(), self.hidden);
        let rows: Vec<usize> = (0..b).filter(|&r| active(r)).collect();
        let zh = self
            .recurrent
            .forward(flat, h.select(Axis(0), &rows).view());
        let mut gates = Array2::zeros((b, 3 * hd));
        let mut hn = Array2::zeros((b, hd));
        for (k, &r) in rows.iter().enumerate() {
            for j in 0..hd {
                let rg = sigmoid(zx[[r, j]] + zh[[k, j]]);
                let zg = sigmoid(zx[[r, hd + j]] + zh[[k, hd + j]]);
                let hnj = zh[[k, 2 * hd + j]];
                let ng = tanh(zx[[r, 2 * hd + j]] + rg * hnj);
                gates[[r, j]] = rg;
                gates[[r, hd + j]] = zg;
                gates[[r, 2 * hd + j]] = ng;
                hn[[r, j]] = hnj;
                h[[r, j]] = (F::one() - zg) * ng + zg * h[[r, j]];
            }
        }
        (gates, hn)
    }

    /// Forward over `(T, B, in)` from the zero state; sequence `b` runs for `lengths[b]` steps
    /// and then holds its state.
    pub fn forward<F: Real>(&self, flat: &[F], x: ArrayView3<F>, lengths: &[usize]) -> GruCache<F> {
        let (t_max, b, _) = x.dim();
        let hd = self.hidden;
        let zx = at_valid_steps(x, lengths, |v| self.input.forward3(flat, v));
        let mut gates = Array3::zeros((t_max, b, 3 * hd));
        let mut hns = Array3::zeros((t_max, b, hd));
        let mut hs = Array3::zeros((t_max + 1, b, hd));
        let mut h = Array2::zeros((b, hd));
        for t in 0..t_max {
            let (g, hn) = self.step(flat, zx.index_axis(Axis(0), t), &mut h, |r| t < lengths[r]);
            gates.index_axis_mut(Axis(0), t).assign(&g);
            hns.index_axis_mut(Axis(0), t).assign(&hn);
            hs.index_axis_mut(Axis(0), t + 1).assign(&h);
        }
        GruCache {
            gates,
            hn: hns,
            h: hs,
        }
    }

    /// Backpropagation through time. `dh_out` is the gradient w.r.t. each step's output
    /// `(T, B, H)` (`None`: zero).
    pub fn backward<F: Real>(
        &self,
        flat: &[F],
        cache: &GruCache<F>,
        lengths: &[usize],
        dh_out: Option<ArrayView3<F>>,
    ) -> GruDeltas<F> {
        let (t_max, b, _) = cache.gates.dim();
        let hd = self.hidden;
        let mut dh = Array2::<F>::zeros((b, hd));
        let mut dx_side = Array3::<F>::zeros((t_max, b, 3 * hd));
        let mut dh_side = Array3::<F>::zeros((t_max, b, 3 * hd));
        let u = self.recurrent.w.view(flat);
        let one = F::one();
        for t in (0..t_max).rev() {
            if let Some(d) = &dh_out {
                dh += &d.index_axis(Axis(0), t);
            }
            // Rows that stepped at t; held rows pass dh through unchanged, their deltas stay 0.
            let rows: Vec<usize> = (0..b).filter(|&r| t < lengths[r]).collect();
            let mut direct = Array2::<F>::zeros((rows.len(), hd));
            for (k, &r) in rows.iter().enumerate() {
                for j in 0..hd {
                    let (rg, zg, ng) = (
                        cache.gates[[t, r, j]],
                        cache.gates[[t, r, hd + j]],
                        cache.gates[[t, r, 2 * hd + j]],
                    );
                    let dhj = dh[[r, j]];
                    let da_n = dhj * (one - zg) * (one - ng * ng);
                    let da_z = dhj * (cache.h[[t, r, j]] - ng) * zg * (one - zg);
                    let da_r = da_n * cache.hn[[t, r, j]] * rg * (one - rg);
                    dx_side[[t, r, j]] = da_r;
                    dx_side[[t, r, hd + j]] = da_z;
                    dx_side[[t, r, 2 * hd + j]] = da_n;
                    dh_side[[t, r, j]] = da_r;
                    dh_side[[t, r, hd + j]] = da_z;
                    dh_side[[t, r, 2 * hd + j]] = da_n * rg;
                    direct[[k, j]] = dhj * zg;
                }
            }
            // dh_{t-1} = dh ⊙ z + dh_side U^T for rows that stepped; held rows keep dh.
            gemm(
                one,
                &dh_side.index_axis(Axis(0), t).select(Axis(0), &rows),
                &u.t(),
                one,
                &mut direct,
            );
            for (&r, d) in rows.iter().zip(direct.outer_iter()) {
                dh.row_mut(r).assign(&d);
            }
        }
        GruDeltas {
            dx_side,
            dh_side,
            dh0: dh,
        }
    }

    /// Parameter-gradient ops for input `x` `(T, B, in)` and the deltas of a backward pass.
    pub(crate) fn grad_ops<'a, F: Real>(
        &'a self,
        x: ArrayView3<'a, F>,
        cache: &'a GruCache<F>,
        deltas: &'a GruDeltas<F>,
        lengths: &'a [usize],
        ops: &mut Vec<GradOp<'a, F>>,
    ) {
        let t = cache.gates.len_of(Axis(0));
        self.input.grad_ops(x, deltas.dx_side.view(), lengths, ops);
        self.recurrent.grad_ops(
            cache.h.slice(s![..t, .., ..]),
            deltas.dh_side.view(),
            lengths,
            ops,
        );
    }
}
