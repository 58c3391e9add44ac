//! The members: each is an advantage source, a policy representation and an update, built
//! from [`super::advantage`] and [`super::policy`], and each is a [`Learner`]: one call of
//! `episode` is one iteration (one roll-in episode with the policy [`Learner::policy`] returns,
//! advantages at the (step, state)s it visits, one update), so the regret machinery counts
//! the roll-in policy of every iteration. Monte-Carlo roll-outs are the estimator's queries,
//! like the oracle's, and are counted apart ([`Member::rollouts`]).

use super::advantage::{AdvantageSource, Estimate, Estimator, Reference};
use super::policy::{blend, classifier, compatible_fit, ipw_targets, Example, Mixture, Softmax};
use crate::error::{Error, Result};
use crate::theory::dp::{evaluate, TabularPolicy};
use crate::theory::learner::{rollout, Learner, Step};
use crate::theory::mdp::{Rng, TabularMdp};
use crate::theory::oracle::QOracle;

/// A learner of the family: also says how many roll-outs its estimator sampled.
pub trait Member: Learner {
    fn rollouts(&self) -> usize;
}

/// The cost-sensitive examples of one roll-in: the estimated advantage row of every visited
/// (step, state).
fn visit(
    est: &mut Estimate,
    mdp: &TabularMdp,
    oracle: &mut QOracle,
    traj: &[Step],
    r: &mut Rng,
) -> Vec<Example> {
    traj.iter()
        .map(|st| {
            let mut costs = vec![0.0; mdp.actions()];
            est.all(mdp, oracle, (st.h, st.s), &mut costs, r);
            Example {
                h: st.h,
                s: st.s,
                costs,
            }
        })
        .collect()
}

fn check_unit(what: &str, x: f64) -> Result<()> {
    if !(0.0..=1.0).contains(&x) {
        return Err(Error::invalid(format!("{what} {x}: must be in [0, 1]")));
    }
    Ok(())
}

fn check_step(what: &str, eta: f64) -> Result<()> {
    if !(eta.is_finite() && eta > 0.0) {
        return Err(Error::invalid(format!(
            "{what}: step {eta} must be finite and > 0"
        )));
    }
    Ok(())
}

/// AggreVaTe as first written (Ross and Bagnell 2014): every iteration's examples join one
/// aggregated data set, the classifier is retrained on all of it, and iteration i plays the
/// state-wise mixture beta_i * reference + (1 - beta_i) * learned, beta_i = beta0 * decay^i.
pub struct Aggrevate {
    source: AdvantageSource,
    beta0: f64,
    decay: f64,
    iteration: usize,
    /// The mixing policy; None when the reference is the learner itself (nothing to mix).
    expert: Option<TabularPolicy>,
    uniform: TabularPolicy,
    learned: TabularPolicy,
    played: TabularPolicy,
    data: Vec<Example>,
    sizes: Vec<usize>,
    rollouts: usize,
    cells: (usize, usize),
}

impl Aggrevate {
    pub fn new(
        mdp: &TabularMdp,
        oracle: &QOracle,
        source: AdvantageSource,
        beta0: f64,
        decay: f64,
    ) -> Result<Self> {
        check_unit("aggrevate: beta0", beta0)?;
        check_unit("aggrevate: beta decay", decay)?;
        let uniform = TabularPolicy::uniform(mdp);
        let cells = (mdp.horizon(), mdp.states());
        let expert = match source.reference {
            Reference::Current => None,
            _ => Some(source.prepare(mdp, oracle, &uniform)?.reference().clone()),
        };
        let played = match &expert {
            Some(e) => blend(e, &uniform, beta0, cells),
            None => uniform.clone(),
        };
        Ok(Aggrevate {
            source,
            beta0,
            decay,
            iteration: 0,
            expert,
            learned: uniform.clone(),
            uniform,
            played,
            data: Vec::new(),
            sizes: Vec::new(),
            rollouts: 0,
            cells,
        })
    }

    /// beta_i, the reference's share of iteration i's roll-in.
    pub fn beta(&self, i: usize) -> f64 {
        self.beta0 * self.decay.powi(i.min(i32::MAX as usize) as i32)
    }

    /// The aggregated data set: every iteration's examples, in order.
    pub fn data(&self) -> &[Example] {
        &self.data
    }

    /// How many examples each iteration added.
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// The classifier trained on the whole data set (without the reference's share).
    pub fn learned(&self) -> &TabularPolicy {
        &self.learned
    }
}

impl Learner for Aggrevate {
    fn name(&self) -> &'static str {
        "aggrevate"
    }
    fn policy(&self) -> &TabularPolicy {
        &self.played
    }
    fn episode(&mut self, mdp: &TabularMdp, oracle: &mut QOracle, r: &mut Rng) -> Result<()> {
        let mut est = self.source.prepare(mdp, oracle, &self.learned)?;
        let traj = rollout(mdp, &self.played, r);
        let new = visit(&mut est, mdp, oracle, &traj, r);
        self.rollouts += est.rollouts();
        self.sizes.push(new.len());
        self.data.extend(new);
        self.learned = classifier(&self.uniform, &self.data);
        self.iteration += 1;
        self.played = match &self.expert {
            Some(e) => blend(e, &self.learned, self.beta(self.iteration), self.cells),
            None => self.learned.clone(),
        };
        Ok(())
    }
}

impl Member for Aggrevate {
    fn rollouts(&self) -> usize {
        self.rollouts
    }
}

/// CPI's step: eta_i = 1 / (i + 1) at the i-th update (the mixture's components then weigh
/// alike), or a fixed eta.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CpiStep {
    Harmonic,
    Fixed(f64),
}

/// Conservative policy iteration (Kakade and Langford 2002): pi_{i+1} = (1 - eta_i) pi_i +
/// eta_i * greedy(A^ref) with the greedy classifier trained on this iteration's examples
/// (pi_i's row where it has none).
pub struct Cpi {
    source: AdvantageSource,
    step: CpiStep,
    mix: Mixture,
    iteration: usize,
    rollouts: usize,
}

impl Cpi {
    pub fn new(mdp: &TabularMdp, source: AdvantageSource, step: CpiStep) -> Result<Self> {
        if let CpiStep::Fixed(eta) = step {
            if !(eta > 0.0 && eta <= 1.0) {
                return Err(Error::invalid(format!(
                    "cpi: fixed step {eta} must be in (0, 1]"
                )));
            }
        }
        Ok(Cpi {
            source,
            step,
            mix: Mixture::new(TabularPolicy::uniform(mdp), (mdp.horizon(), mdp.states())),
            iteration: 0,
            rollouts: 0,
        })
    }

    pub fn mixture(&self) -> &Mixture {
        &self.mix
    }
}

impl Learner for Cpi {
    fn name(&self) -> &'static str {
        "cpi"
    }
    fn policy(&self) -> &TabularPolicy {
        self.mix.policy()
    }
    fn episode(&mut self, mdp: &TabularMdp, oracle: &mut QOracle, r: &mut Rng) -> Result<()> {
        let pi = self.mix.policy().clone();
        let mut est = self.source.prepare(mdp, oracle, &pi)?;
        let traj = rollout(mdp, &pi, r);
        let examples = visit(&mut est, mdp, oracle, &traj, r);
        self.rollouts += est.rollouts();
        self.iteration += 1;
        let eta = match self.step {
            CpiStep::Harmonic => 1.0 / (self.iteration + 1) as f64,
            CpiStep::Fixed(eta) => eta,
        };
        self.mix.step(classifier(&pi, &examples), eta)
    }
}

impl Member for Cpi {
    fn rollouts(&self) -> usize {
        self.rollouts
    }
}

/// Policy boosting: pi proportional to exp(-sum_i eta * A_i), A_i the advantages fitted at
/// iteration i (the logits hold the running sum, 0 where never visited).
pub struct Boosting {
    source: AdvantageSource,
    eta: f64,
    soft: Softmax,
    rollouts: usize,
}

impl Boosting {
    pub fn new(mdp: &TabularMdp, source: AdvantageSource, eta: f64) -> Result<Self> {
        check_step("boosting", eta)?;
        Ok(Boosting {
            source,
            eta,
            soft: softmax(mdp),
            rollouts: 0,
        })
    }

    /// -sum_i eta A_i(h, s, .).
    pub fn logits(&self, h: usize, s: usize) -> &[f64] {
        self.soft.logits(h, s)
    }
}

fn softmax(mdp: &TabularMdp) -> Softmax {
    Softmax::new(
        TabularPolicy::uniform(mdp),
        mdp.states(),
        mdp.actions(),
        mdp.horizon(),
    )
}

impl Learner for Boosting {
    fn name(&self) -> &'static str {
        "boosting"
    }
    fn policy(&self) -> &TabularPolicy {
        self.soft.policy()
    }
    fn episode(&mut self, mdp: &TabularMdp, oracle: &mut QOracle, r: &mut Rng) -> Result<()> {
        let mut est = self.source.prepare(mdp, oracle, self.soft.policy())?;
        let traj = rollout(mdp, self.soft.policy(), r);
        for e in visit(&mut est, mdp, oracle, &traj, r) {
            self.soft.descend(e.h, e.s, &e.costs, self.eta);
        }
        self.rollouts += est.rollouts();
        Ok(())
    }
}

impl Member for Boosting {
    fn rollouts(&self) -> usize {
        self.rollouts
    }
}

/// Which actions the natural gradient's regression sees at a visited state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fit {
    /// Every action's advantage, weighted by pi.
    AllActions,
    /// Only the roll-in's action, inverse-propensity weighted.
    SampledIpw,
}

/// The natural policy gradient with compatible features on the tabular softmax (Kakade 2001):
/// the advantage is fitted by least squares on psi = grad log pi, and the fitted weights are
/// the step: theta -= eta * w. For one-hot features w = A + const, so the step is
/// theta -= eta * A (costs, hence the sign).
pub struct Npg {
    source: AdvantageSource,
    eta: f64,
    fit: Fit,
    soft: Softmax,
    rollouts: usize,
}

impl Npg {
    pub fn new(mdp: &TabularMdp, source: AdvantageSource, eta: f64, fit: Fit) -> Result<Self> {
        check_step("npg", eta)?;
        Ok(Npg {
            source,
            eta,
            fit,
            soft: softmax(mdp),
            rollouts: 0,
        })
    }

    pub fn logits(&self, h: usize, s: usize) -> &[f64] {
        self.soft.logits(h, s)
    }
}

impl Learner for Npg {
    fn name(&self) -> &'static str {
        match self.fit {
            Fit::AllActions => "npg",
            Fit::SampledIpw => "npg-ipw",
        }
    }
    fn policy(&self) -> &TabularPolicy {
        self.soft.policy()
    }
    fn episode(&mut self, mdp: &TabularMdp, oracle: &mut QOracle, r: &mut Rng) -> Result<()> {
        let mut est = self.source.prepare(mdp, oracle, self.soft.policy())?;
        let traj = rollout(mdp, self.soft.policy(), r);
        for st in &traj {
            let pi = self.soft.policy().row(st.h, st.s).to_vec();
            let targets = match self.fit {
                Fit::AllActions => {
                    let mut t = vec![0.0; mdp.actions()];
                    est.all(mdp, oracle, (st.h, st.s), &mut t, r);
                    t
                }
                Fit::SampledIpw => {
                    let adv = est.one(mdp, oracle, (st.h, st.s), st.a, r);
                    ipw_targets(&pi, st.a, adv)
                }
            };
            let w = compatible_fit(&pi, &targets);
            self.soft.descend(st.h, st.s, &w, self.eta);
        }
        self.rollouts += est.rollouts();
        Ok(())
    }
}

impl Member for Npg {
    fn rollouts(&self) -> usize {
        self.rollouts
    }
}

/// One policy-improvement step over a weak expert: J of the weak expert, of the greedy
/// classifier on its estimated advantages at every (step, state), and of pi*.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct WeakStep {
    pub weak: f64,
    pub improved: f64,
    pub optimal: f64,
    pub rollouts: usize,
}

/// Greedy on the weak expert's advantages everywhere: with exact advantages the
/// policy-improvement theorem says J(improved) <= J(weak).
pub fn weak_improvement(
    mdp: &TabularMdp,
    oracle: &mut QOracle,
    p: f64,
    estimator: Estimator,
    r: &mut Rng,
) -> Result<WeakStep> {
    let source = AdvantageSource::new(Reference::Weak(p), estimator)?;
    let mut est = source.prepare(mdp, oracle, &TabularPolicy::uniform(mdp))?;
    let mut examples = Vec::with_capacity(mdp.horizon() * mdp.states());
    for h in 0..mdp.horizon() {
        for s in 0..mdp.states() {
            let mut costs = vec![0.0; mdp.actions()];
            est.all(mdp, oracle, (h, s), &mut costs, r);
            examples.push(Example { h, s, costs });
        }
    }
    let improved = classifier(est.reference(), &examples);
    let s0 = mdp.start();
    Ok(WeakStep {
        weak: evaluate(mdp, est.reference()).v(0, s0),
        improved: evaluate(mdp, &improved).v(0, s0),
        optimal: oracle.exact().v(0, s0),
        rollouts: est.rollouts(),
    })
}
