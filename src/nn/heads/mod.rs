//! Action distributions: a categorical softmax with a legal-action mask and a diagonal
//! Gaussian with a learned state-independent log-std; their log-probabilities, entropies, KL
//! divergences, and the gradients of the AggreVaTeD objectives w.r.t. the network outputs.
//!
//! All batch arrays are time-major and padded: `(T, B, ..)` with `lengths[b]` valid steps.
//! Sums run over valid steps only; padded steps get zero gradient.
//!
//! The files, each importing only those before it: `actions.rs` ([`Action`], [`Actions`]),
//! `dist.rs` ([`DistBatch`] and the masked softmax [`categorical`]: sampling, log-probabilities,
//! entropy, KL), `objectives.rs` ([`HeadGrad`]: the objectives' gradients), `head.rs`
//! ([`HeadConfig`], [`Head`]: a policy's head, its parameters, its distribution).

mod actions;
mod dist;
mod head;
mod objectives;

pub use actions::{Action, Actions};
pub use dist::{categorical, DistBatch};
pub use head::{Head, HeadConfig};
pub use objectives::HeadGrad;
