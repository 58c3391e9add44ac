//! The pointer extension of the seq2seq policy ([`super::seq2seq`]), below the
//! [`Policy`](super::policy::Policy) trait whose traces keep it: the backward-direction
//! encoder's input and cache, the memory of both encoders at every input position, and what a
//! pointer decoder's backward pass needs beyond the paper's.

use ndarray::{s, Array3, ArrayView3};

use super::lstm::LstmCache;
use super::real::Real;

/// The backward-direction encoder's input and cache, and the memory `(Te, B, 2H)`: forward and
/// backward state at every position.
#[derive(Debug, Clone)]
pub(crate) struct Reverse<F> {
    /// Each input sequence reversed within its length ([`reverse_within`]).
    pub seq: Array3<F>,
    pub cache: LstmCache<F>,
    pub memory: Array3<F>,
}

/// What a pointer decoder's backward pass needs beyond the paper's.
#[derive(Debug, Clone)]
pub(crate) struct Pointed<F> {
    pub reverse: Reverse<F>,
    /// The decoder's input: the memory at each pointed position, then the observation's other
    /// values, `(T, B, P*2H + obs_dim - P)`.
    pub input: Array3<F>,
    /// The pointed positions `(T, B, P)`, -1 for none.
    pub at: Array3<isize>,
}

/// Each sequence's first `lengths[b]` steps in reverse order, zero after.
pub(crate) fn reverse_within<F: Real>(x: ArrayView3<F>, lengths: &[usize]) -> Array3<F> {
    let mut out = Array3::zeros(x.raw_dim());
    for (b, &len) in lengths.iter().enumerate() {
        for t in 0..len {
            out.slice_mut(s![t, b, ..])
                .assign(&x.slice(s![len - 1 - t, b, ..]));
        }
    }
    out
}

/// `[forward h_t | backward h_t]` at every position `t` (the backward encoder read position
/// `t` at its step `len - 1 - t`).
pub(crate) fn memory<F: Real>(
    fwd: ArrayView3<F>,
    rev: ArrayView3<F>,
    lengths: &[usize],
) -> Array3<F> {
    let (t_max, b, h) = fwd.dim();
    let mut m = Array3::zeros((t_max, b, 2 * h));
    m.slice_mut(s![.., .., ..h]).assign(&fwd);
    m.slice_mut(s![.., .., h..])
        .assign(&reverse_within(rev, lengths));
    m
}

/// The encoder states attention reads: the memory with pointers, else the forward states.
pub(crate) fn attended_memory<'a, F: Real>(
    forward: &'a LstmCache<F>,
    pointed: Option<&'a Pointed<F>>,
) -> ArrayView3<'a, F> {
    pointed.map_or(forward.outputs(), |p| p.reverse.memory.view())
}
