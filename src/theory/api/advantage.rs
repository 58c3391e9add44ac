//! The first part: the advantage A^ref(h, s, a) = Q^ref(h, s, a) - V^ref(h, s) of a reference
//! policy at the states a member visits, exactly (dynamic programming, or the oracle for the
//! expert) or by Monte-Carlo roll-outs of the reference.

use crate::error::{Error, Result};
use crate::theory::dp::{argmin, evaluate, TabularPolicy, Values};
use crate::theory::mdp::{Rng, TabularMdp};
use crate::theory::oracle::QOracle;

/// Whose advantages are estimated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reference {
    /// pi*, greedy in the oracle's Q*.
    Expert,
    /// The member's own current policy: policy improvement without an optimal expert.
    Current,
    /// An epsilon-optimal expert: pi*'s action with probability p, the others share 1 - p.
    Weak(f64),
}

/// How the advantages are estimated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Estimator {
    /// From the tables: the oracle's Q* for the expert, policy evaluation otherwise.
    Exact,
    /// The mean cost of `rollouts` sampled roll-outs of the reference after each action.
    MonteCarlo { rollouts: usize },
}

/// pi*: the first of the oracle's minimisers at every (step, state).
pub fn expert_policy(mdp: &TabularMdp, opt: &Values) -> TabularPolicy {
    let mut pi = TabularPolicy::uniform(mdp);
    for h in 0..mdp.horizon() {
        for s in 0..mdp.states() {
            pi.set_greedy(h, s, argmin(opt.q_row(h, s)));
        }
    }
    pi
}

/// The weak expert of `p`: pi*'s action with probability p, each other action (1 - p) / (A - 1),
/// so it reaches the best leaf only sometimes.
pub fn weak_expert(mdp: &TabularMdp, opt: &Values, p: f64) -> Result<TabularPolicy> {
    check_p(p)?;
    let mut pi = TabularPolicy::uniform(mdp);
    let a = mdp.actions();
    for h in 0..mdp.horizon() {
        for s in 0..mdp.states() {
            let best = argmin(opt.q_row(h, s));
            let row = pi.row_mut(h, s);
            if a == 1 {
                row[0] = 1.0;
                continue;
            }
            row.fill((1.0 - p) / (a - 1) as f64);
            row[best] = p;
        }
    }
    Ok(pi)
}

fn check_p(p: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&p) {
        return Err(Error::invalid(format!(
            "weak expert: p {p} must be a probability in [0, 1]"
        )));
    }
    Ok(())
}

/// A reference and an estimator: what a member is told to estimate each iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AdvantageSource {
    pub reference: Reference,
    pub estimator: Estimator,
}

impl AdvantageSource {
    pub fn new(reference: Reference, estimator: Estimator) -> Result<Self> {
        if let Reference::Weak(p) = reference {
            check_p(p)?;
        }
        if estimator == (Estimator::MonteCarlo { rollouts: 0 }) {
            return Err(Error::invalid(
                "monte-carlo advantages: rollouts must be at least 1",
            ));
        }
        Ok(AdvantageSource {
            reference,
            estimator,
        })
    }

    /// The estimator of one iteration, for the reference as it is now (`current` is the
    /// member's policy, used when the reference is the member itself).
    pub fn prepare(
        &self,
        mdp: &TabularMdp,
        oracle: &QOracle,
        current: &TabularPolicy,
    ) -> Result<Estimate> {
        let reference = match self.reference {
            Reference::Expert => expert_policy(mdp, oracle.exact()),
            Reference::Current => current.clone(),
            Reference::Weak(p) => weak_expert(mdp, oracle.exact(), p)?,
        };
        reference.check(mdp)?;
        let kind = match (self.estimator, self.reference) {
            // The expert's Q is the oracle's answer (noisy if the oracle is): Q^{pi*} = Q*.
            (Estimator::Exact, Reference::Expert) => Kind::Oracle,
            (Estimator::Exact, _) => Kind::Table(evaluate(mdp, &reference)),
            (Estimator::MonteCarlo { rollouts }, _) => Kind::Rollouts(rollouts),
        };
        Ok(Estimate {
            reference,
            kind,
            rollouts: 0,
        })
    }
}

enum Kind {
    Oracle,
    Table(Values),
    Rollouts(usize),
}

/// The advantages of one iteration's reference policy.
pub struct Estimate {
    reference: TabularPolicy,
    kind: Kind,
    rollouts: usize,
}

impl Estimate {
    /// The reference policy these advantages are of.
    pub fn reference(&self) -> &TabularPolicy {
        &self.reference
    }

    /// How many roll-outs the Monte-Carlo estimates have sampled so far (0 when exact).
    pub fn rollouts(&self) -> usize {
        self.rollouts
    }

    /// Writes A^ref(h, s, .) into `out`. Monte-Carlo: Q is the mean of m roll-outs after each
    /// action and V the reference's expectation of those Q, so the estimate has exactly zero
    /// mean under the reference, as the true advantage does.
    pub fn all(
        &mut self,
        mdp: &TabularMdp,
        oracle: &mut QOracle,
        (h, s): (usize, usize),
        out: &mut [f64],
        r: &mut Rng,
    ) {
        match &self.kind {
            Kind::Oracle => {
                oracle.query(h, s, out);
                // V* is a per-state constant: unbiased Q answers give unbiased advantages.
                let v = oracle.exact().v(h, s);
                out.iter_mut().for_each(|x| *x -= v);
            }
            Kind::Table(values) => {
                let v = values.v(h, s);
                out.iter_mut()
                    .zip(values.q_row(h, s))
                    .for_each(|(x, q)| *x = q - v);
            }
            &Kind::Rollouts(m) => {
                for (a, x) in out.iter_mut().enumerate() {
                    *x = self.mean_cost(mdp, (h, s), Some(a), m, r);
                }
                let v: f64 = self
                    .reference
                    .row(h, s)
                    .iter()
                    .zip(&*out)
                    .map(|(p, q)| p * q)
                    .sum();
                out.iter_mut().for_each(|x| *x -= v);
            }
        }
    }

    /// A^ref(h, s, a) of one action. Monte-Carlo: m roll-outs after `a` minus m roll-outs of
    /// the reference from (h, s) (its first action sampled too), so only the taken action is
    /// tried.
    pub fn one(
        &mut self,
        mdp: &TabularMdp,
        oracle: &mut QOracle,
        (h, s): (usize, usize),
        a: usize,
        r: &mut Rng,
    ) -> f64 {
        if let &Kind::Rollouts(m) = &self.kind {
            let q = self.mean_cost(mdp, (h, s), Some(a), m, r);
            return q - self.mean_cost(mdp, (h, s), None, m, r);
        }
        let mut row = vec![0.0; mdp.actions()];
        self.all(mdp, oracle, (h, s), &mut row, r);
        row[a]
    }

    /// The mean sampled cost-to-go of `m` roll-outs from (h, s): `first` (or the reference's
    /// choice), then the reference to the horizon.
    fn mean_cost(
        &mut self,
        mdp: &TabularMdp,
        (h, s): (usize, usize),
        first: Option<usize>,
        m: usize,
        r: &mut Rng,
    ) -> f64 {
        let mut total = 0.0;
        for _ in 0..m {
            let mut state = s;
            for step in h..mdp.horizon() {
                let a = match first {
                    Some(a) if step == h => a,
                    _ => self.reference.sample(step, state, r),
                };
                let (next, cost) = mdp.sample(state, a, r);
                total += cost;
                state = next;
            }
        }
        self.rollouts += m;
        total / m as f64
    }
}
