//! Approximate policy improvement as composable parts, on the tabular MDPs of
//! [`crate::theory`]: estimate the advantage of a reference policy, train a policy to have low
//! expected advantage, move the current policy toward it. A member is one choice of each part.
//!
//! - [`advantage`]: the advantage estimator. A^ref(h, s, a) = Q^ref - V^ref at the visited
//!   (step, state), exact (the oracle's Q* for the expert, dynamic programming otherwise) or
//!   Monte-Carlo (m seeded roll-outs of the reference after each action); the reference is the
//!   expert pi*, the member's current policy, or a weak (epsilon-optimal) expert.
//! - [`policy`]: the representations and updates. A tabular cost-sensitive classifier (argmin
//!   of summed costs), a state-wise mixture grown by Frank-Wolfe steps, a softmax of logits
//!   moved by exponentiated steps, and the least-squares fit on compatible features.
//! - [`members`]: the members, each a [`crate::theory::learner::Learner`] (one `episode` is
//!   one iteration, its roll-in the policy the regret is counted for):
//!
//! | member | advantage reference | representation | update |
//! | --- | --- | --- | --- |
//! | [`members::Aggrevate`] | expert | classifier on all data, mixed with the expert | retrain, beta_i = beta0 decay^i |
//! | [`members::Cpi`] | current | mixture of greedy classifiers | pi <- (1 - eta) pi + eta greedy |
//! | [`members::Boosting`] | expert | softmax | theta -= eta A_i |
//! | [`members::Npg`] | current | softmax | theta -= eta w, w the compatible fit of A |
//! | [`members::weak_improvement`] | weak expert | classifier | one greedy step |
//!
//! - [`family`]: the measurement behind `aggrevated theory api`: J(pi_i) per iteration by
//!   dynamic programming, the final gap J(pi_N) - J(pi*), and the step over a weak expert.

pub mod advantage;
pub mod family;
pub mod members;
pub mod policy;
