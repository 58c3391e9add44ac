//! Natural gradient (paper, Eq. 10): the Fisher estimate `I = S S^T` from per-trajectory score
//! vectors, the damped solve `(S S^T + lambda I) x = g` by conjugate gradient (never forming
//! the d x d matrix) or exactly by the Woodbury identity, and the KL-bounded step size.
//!
//! Scores are stored as the rows of a `K x d` array (each contiguous), i.e. the transpose of
//! the paper's d x K matrix S; `scale` multiplies every score (the paper: `1 / (H sqrt K)`).
//!
//! The files, each importing only those before it: `fisher.rs` ([`Fisher`] and its products),
//! `solve.rs` (the solvers: [`conjugate_gradient`], [`conjugate_gradient_gram`], [`woodbury`],
//! [`cholesky_solve`]), `step.rs` ([`NaturalStep`]: the KL-bounded step size and the line
//! search), `gradient.rs` ([`NaturalConfig`], [`NaturalGradient`]: solver and damping chosen,
//! the step for a gradient).

mod fisher;
mod gradient;
mod solve;
mod step;

pub use fisher::Fisher;
pub use gradient::{Damping, NaturalConfig, NaturalGradient, Solver};
pub use solve::{
    cholesky_solve, conjugate_gradient, conjugate_gradient_gram, woodbury, CgSolution,
};
pub use step::{kl_step_size, NaturalStep};
