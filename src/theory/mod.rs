//! The paper's Section 5 made measurable: how much faster imitation with a cost-to-go oracle
//! learns than reinforcement learning, on tabular MDPs where every regret is exact.
//!
//! - [`mdp`]: finite-horizon tabular MDPs: the depth-K binary tree of Figure 1, seeded random
//!   MDPs.
//! - [`dp`]: Q*, V* and policy evaluation by dynamic programming; tabular policies.
//! - [`oracle`]: the exact or noisy (unbiased) Q* oracle.
//! - [`il`]: AggreVaTe with follow-the-leader and AggreVaTeD with weighted majority.
//! - [`rl`]: REINFORCE and UCB-Q (Jin et al. 2018), which see only sampled costs.
//! - [`gap`] and [`gap_report`]: the regret-against-N-and-K measurement behind `aggrevated theory gap`.
//! - [`api`]: approximate policy improvement as parts (advantage estimator, policy
//!   representation, update) and its members (AggreVaTe, CPI, boosting, the natural gradient),
//!   behind `aggrevated theory api`.
//!
//! The tabular learners are their own module, not learners of [`crate::imitation`]'s task
//! interface: the theorems are about policies indexed by (step, state) and regrets computed
//! exactly from the tables, which the task traits (observations, a neural policy, sampled
//! scores) neither need nor expose. Each learner reads only what its theorem allows: the IL
//! learners the oracle's Q* at the states they visit, the RL learners the sampled costs.

pub mod api;
pub mod dp;
pub mod gap;
mod gap_plot;
pub mod gap_report;
pub mod il;
pub mod learner;
pub mod mdp;
pub mod oracle;
pub mod rl;

#[cfg(test)]
mod tests_api;
#[cfg(test)]
mod tests_dp;
#[cfg(test)]
mod tests_learners;
