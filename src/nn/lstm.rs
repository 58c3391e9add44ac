//! LSTM layer (gates i, f, g, o; forget-gate bias 1) over masked time-major batches, with
//! backpropagation through time and the cache it reads. The recurrent policy on it is in
//! [`super::recurrent_policy`]; the seq2seq policy uses two (three with pointers) in
//! [`super::seq2seq`].

use ndarray::{s, Array2, Array3, ArrayView2, ArrayView3, ArrayViewMut1, Axis};
use rand::rngs::StdRng;
use rand::RngExt;

use super::gemm::gemm;
use super::params::{at_valid_steps, Block, GradOp, Layout};
use super::real::{sigmoid, tanh, Real};

/// One LSTM layer: `z = x Wx + h Wh + b`, gates `[i | f | g | o]` of width `hidden` each.
#[derive(Debug, Clone, PartialEq)]
pub struct Lstm {
    pub wx: Block,
    pub wh: Block,
    pub b: Block,
    pub hidden: usize,
}

/// What the backward pass needs from a forward pass over `T` steps and `B` sequences.
#[derive(Debug, Clone)]
pub struct LstmCache<F> {
    /// Activated gates `(T, B, 4H)`.
    pub gates: Array3<F>,
    /// Cell states `(T+1, B, H)`, index 0 the initial state.
    pub c: Array3<F>,
    /// Hidden states `(T+1, B, H)`, index 0 the initial state.
    pub h: Array3<F>,
    /// `tanh(c_t)` `(T, B, H)`.
    pub tanh_c: Array3<F>,
}

impl<F: Real> LstmCache<F> {
    /// Hidden states after each step, `(T, B, H)`.
    pub fn outputs(&self) -> ArrayView3<'_, F> {
        self.h.slice(s![1.., .., ..])
    }

    /// Final hidden and cell state (the state after each sequence's own last step).
    pub fn final_state(&self) -> (ArrayView2<'_, F>, ArrayView2<'_, F>) {
        let t = self.h.len_of(Axis(0)) - 1;
        (self.h.index_axis(Axis(0), t), self.c.index_axis(Axis(0), t))
    }
}

/// Pre-activation gate gradients `(T, B, 4H)` and the gradient w.r.t. the initial state.
#[derive(Debug, Clone)]
pub struct LstmDeltas<F> {
    pub dz: Array3<F>,
    pub dh0: Array2<F>,
    pub dc0: Array2<F>,
}

impl Lstm {
    /// Adds blocks `{name}.wx`, `{name}.wh`, `{name}.b`.
    pub fn new(layout: &mut Layout, name: &str, inputs: usize, hidden: usize) -> Self {
        let wx = layout.add(format!("{name}.wx"), inputs, 4 * hidden);
        let wh = layout.add(format!("{name}.wh"), hidden, 4 * hidden);
        let b = layout.add(format!("{name}.b"), 1, 4 * hidden);
        Lstm { wx, wh, b, hidden }
    }

    pub fn inputs(&self) -> usize {
        self.wx.rows
    }

    /// Uniform(-1/sqrt(H), 1/sqrt(H)) weights, zero biases except the forget gate's (1), so that
    /// early in training the cell keeps its state.
    pub fn init<F: Real>(&self, flat: &mut [F], rng: &mut StdRng) {
        let a = 1.0 / (self.hidden as f64).sqrt();
        for blk in [&self.wx, &self.wh] {
            for v in blk.slice_mut(flat) {
                *v = F::c(rng.random_range(-a..a));
            }
        }
        let h = self.hidden;
        for (j, v) in self.b.slice_mut(flat).iter_mut().enumerate() {
            *v = if (h..2 * h).contains(&j) {
                F::one()
            } else {
                F::zero()
            };
        }
    }

    /// Input projection `x Wx + b` for all steps at once (one large product).
    pub fn project<F: Real>(&self, flat: &[F], x: ArrayView3<F>) -> Array3<F> {
        let (t, b, n) = x.dim();
        let x2 = x.into_shape_with_order((t * b, n)).expect("contiguous");
        let bias = self.b.slice(flat);
        let mut z = Array2::from_shape_fn((t * b, 4 * self.hidden), |(_, j)| bias[j]);
        gemm(F::one(), &x2, &self.wx.view(flat), F::one(), &mut z);
        z.into_shape_with_order((t, b, 4 * self.hidden))
            .expect("contiguous")
    }

    /// [`Self::project`] at the valid steps only (`t < lengths[b]`); rows at padded steps are
    /// zero. Each row is the same as `project`'s (rows do not mix in a product), and a batch
    /// of episodes of mixed lengths is mostly padding.
    pub fn project_valid<F: Real>(
        &self,
        flat: &[F],
        x: ArrayView3<F>,
        lengths: &[usize],
    ) -> Array3<F> {
        at_valid_steps(x, lengths, |v| self.project(flat, v))
    }

    /// One rollout step of every row on its observation `(B, in)`: updates `h`, `c` in place.
    pub fn advance<F: Real>(
        &self,
        flat: &[F],
        h: &mut Array2<F>,
        c: &mut Array2<F>,
        obs: ArrayView2<F>,
    ) {
        let x = obs.to_owned().insert_axis(Axis(0));
        let zx = self.project(flat, x.view());
        self.step(flat, zx.index_axis(Axis(0), 0), h, c, |_| true);
    }

    /// One step for a batch: `zx` is this step's input projection `(B, 4H)`; updates `h`, `c`
    /// in place for rows whose `active` flag is set and returns the activated gates and
    /// `tanh(c)` (zero for the other rows: sequences that already ended keep their state and
    /// are not computed).
    pub fn step<F: Real>(
        &self,
        flat: &[F],
        zx: ArrayView2<F>,
        h: &mut Array2<F>,
        c: &mut Array2<F>,
        active: impl Fn(usize) -> bool,
    ) -> (Array2<F>, Array2<F>) {
        let b = h.nrows();
        let rows: Vec<usize> = (0..b).filter(|&r| active(r)).collect();
        if rows.len() == b {
            let mut z = zx.to_owned();
            let mut tc = Array2::zeros(h.raw_dim());
            gemm(F::one(), &h.view(), &self.wh.view(flat), F::one(), &mut z);
            for (((zr, hr), cr), tr) in z
                .outer_iter_mut()
                .zip(h.outer_iter_mut())
                .zip(c.outer_iter_mut())
                .zip(tc.outer_iter_mut())
            {
                self.cell(zr, hr, cr, tr);
            }
            return (z, tc);
        }
        // Only the active rows, gathered: the same arithmetic per row.
        let mut zc = zx.select(Axis(0), &rows);
        gemm(
            F::one(),
            &h.select(Axis(0), &rows),
            &self.wh.view(flat),
            F::one(),
            &mut zc,
        );
        let mut z = Array2::zeros(zx.raw_dim());
        let mut tc = Array2::zeros(h.raw_dim());
        for (&r, zcr) in rows.iter().zip(zc.outer_iter()) {
            let mut zr = z.row_mut(r);
            zr.assign(&zcr);
            self.cell(zr, h.row_mut(r), c.row_mut(r), tc.row_mut(r));
        }
        (z, tc)
    }

    /// One row's gates and state update: `z` (pre-activations in, activated gates out),
    /// `h`, `c` updated, `tc` set to `tanh(c)`.
    fn cell<F: Real>(
        &self,
        mut z: ArrayViewMut1<F>,
        mut h: ArrayViewMut1<F>,
        mut c: ArrayViewMut1<F>,
        mut tc: ArrayViewMut1<F>,
    ) {
        let hd = self.hidden;
        let z = z.as_slice_mut().expect("row");
        let (zi, rest) = z.split_at_mut(hd);
        let (zf, rest) = rest.split_at_mut(hd);
        let (zg, zo) = rest.split_at_mut(hd);
        for j in 0..hd {
            let i = sigmoid(zi[j]);
            let f = sigmoid(zf[j]);
            let g = tanh(zg[j]);
            let o = sigmoid(zo[j]);
            zi[j] = i;
            zf[j] = f;
            zg[j] = g;
            zo[j] = o;
            let cn = f * c[j] + i * g;
            let t = tanh(cn);
            c[j] = cn;
            tc[j] = t;
            h[j] = o * t;
        }
    }

    /// Forward over `(T, B, in)` from initial state `(h0, c0)` (zeros when `None`); sequence
    /// `b` runs for `lengths[b]` steps and then holds its state.
    pub fn forward<F: Real>(
        &self,
        flat: &[F],
        x: ArrayView3<F>,
        lengths: &[usize],
        init: Option<(ArrayView2<F>, ArrayView2<F>)>,
    ) -> LstmCache<F> {
        let (t_max, b, _) = x.dim();
        let hd = self.hidden;
        let zx = self.project_valid(flat, x, lengths);
        let mut gates = Array3::zeros((t_max, b, 4 * hd));
        let mut cs = Array3::zeros((t_max + 1, b, hd));
        let mut hs = Array3::zeros((t_max + 1, b, hd));
        let mut tcs = Array3::zeros((t_max, b, hd));
        let (mut h, mut c) = match init {
            Some((h0, c0)) => (h0.to_owned(), c0.to_owned()),
            None => (Array2::zeros((b, hd)), Array2::zeros((b, hd))),
        };
        hs.index_axis_mut(Axis(0), 0).assign(&h);
        cs.index_axis_mut(Axis(0), 0).assign(&c);
        for t in 0..t_max {
            let (g, tc) = self.step(flat, zx.index_axis(Axis(0), t), &mut h, &mut c, |r| {
                t < lengths[r]
            });
            gates.index_axis_mut(Axis(0), t).assign(&g);
            tcs.index_axis_mut(Axis(0), t).assign(&tc);
            hs.index_axis_mut(Axis(0), t + 1).assign(&h);
            cs.index_axis_mut(Axis(0), t + 1).assign(&c);
        }
        LstmCache {
            gates,
            c: cs,
            h: hs,
            tanh_c: tcs,
        }
    }

    /// Backpropagation through time. `dh_out` is the gradient w.r.t. each step's output
    /// `(T, B, H)` (`None`: zero), `dfinal` the gradient w.r.t. the final `(h, c)`.
    pub fn backward<F: Real>(
        &self,
        flat: &[F],
        cache: &LstmCache<F>,
        lengths: &[usize],
        dh_out: Option<ArrayView3<F>>,
        dfinal: Option<(ArrayView2<F>, ArrayView2<F>)>,
    ) -> LstmDeltas<F> {
        let (t_max, b, _) = cache.gates.dim();
        let hd = self.hidden;
        let (mut dh, mut dc) = match dfinal {
            Some((h, c)) => (h.to_owned(), c.to_owned()),
            None => (Array2::zeros((b, hd)), Array2::zeros((b, hd))),
        };
        let mut dz = Array3::<F>::zeros((t_max, b, 4 * hd));
        let wh = self.wh.view(flat);
        let one = F::one();
        for t in (0..t_max).rev() {
            if let Some(d) = &dh_out {
                dh += &d.index_axis(Axis(0), t);
            }
            let mut dzt = dz.index_axis_mut(Axis(0), t);
            // Rows that stepped at t; held rows pass dh, dc through unchanged, their dz stays 0.
            let rows: Vec<usize> = (0..b).filter(|&r| t < lengths[r]).collect();
            for &r in &rows {
                let g = cache.gates.slice(s![t, r, ..]);
                let g = g.as_slice().expect("row");
                let tc = cache.tanh_c.slice(s![t, r, ..]);
                let cp = cache.c.slice(s![t, r, ..]);
                let mut dzr = dzt.index_axis_mut(Axis(0), r);
                let dzr = dzr.as_slice_mut().expect("row");
                for j in 0..hd {
                    let (i, f, gg, o) = (g[j], g[hd + j], g[2 * hd + j], g[3 * hd + j]);
                    let dhj = dh[[r, j]];
                    let tcj = tc[j];
                    let dcj = dc[[r, j]] + dhj * o * (one - tcj * tcj);
                    dzr[j] = dcj * gg * i * (one - i);
                    dzr[hd + j] = dcj * cp[j] * f * (one - f);
                    dzr[2 * hd + j] = dcj * i * (one - gg * gg);
                    dzr[3 * hd + j] = dhj * tcj * o * (one - o);
                    dc[[r, j]] = dcj * f;
                }
            }
            // dh_{t-1} = dz_t Wh^T for rows that stepped (gathered); held rows keep dh.
            let mut dh_prev = Array2::zeros((rows.len(), hd));
            gemm(
                one,
                &dz.index_axis(Axis(0), t).select(Axis(0), &rows),
                &wh.t(),
                F::zero(),
                &mut dh_prev,
            );
            for (&r, d) in rows.iter().zip(dh_prev.outer_iter()) {
                dh.row_mut(r).assign(&d);
            }
        }
        LstmDeltas {
            dz,
            dh0: dh,
            dc0: dc,
        }
    }

    /// Parameter-gradient ops for input `x` `(T, B, in)` and the deltas of a backward pass.
    pub(crate) fn grad_ops<'a, F: Real>(
        &'a self,
        x: ArrayView3<'a, F>,
        cache: &'a LstmCache<F>,
        deltas: &'a LstmDeltas<F>,
        lengths: &'a [usize],
        ops: &mut Vec<GradOp<'a, F>>,
    ) {
        let t = cache.gates.len_of(Axis(0));
        ops.push(GradOp::Weight {
            block: &self.wx,
            x,
            dy: deltas.dz.view(),
            lengths,
        });
        ops.push(GradOp::Weight {
            block: &self.wh,
            x: cache.h.slice(s![..t, .., ..]),
            dy: deltas.dz.view(),
            lengths,
        });
        ops.push(GradOp::Bias {
            block: &self.b,
            dy: deltas.dz.view(),
            lengths,
        });
    }
}
