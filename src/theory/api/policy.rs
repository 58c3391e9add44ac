//! The second and third parts: how a policy is represented and moved. A tabular cost-sensitive
//! classifier (the argmin of summed costs), a state-wise mixture of policies (CPI's
//! Frank-Wolfe steps), a softmax of logits (boosting and the natural gradient), and the
//! least-squares fit of an advantage on the softmax's compatible features.

use crate::error::{Error, Result};
use crate::theory::dp::{argmin, TabularPolicy};

/// One cost-sensitive example: a visited (step, state) and a cost per action (an advantage).
#[derive(Clone, Debug, PartialEq)]
pub struct Example {
    pub h: usize,
    pub s: usize,
    pub costs: Vec<f64>,
}

/// The tabular cost-sensitive classifier trained on `data`: at every (h, s) with examples, all
/// mass on the argmin of their summed costs (first of ties); elsewhere `base`'s row, so a
/// classifier never moves a policy where it has seen nothing.
pub fn classifier(base: &TabularPolicy, data: &[Example]) -> TabularPolicy {
    let mut sums: std::collections::BTreeMap<(usize, usize), Vec<f64>> = Default::default();
    for e in data {
        let sum = sums
            .entry((e.h, e.s))
            .or_insert_with(|| vec![0.0; e.costs.len()]);
        sum.iter_mut().zip(&e.costs).for_each(|(x, c)| *x += c);
    }
    let mut pi = base.clone();
    for ((h, s), sum) in &sums {
        pi.set_greedy(*h, *s, argmin(sum));
    }
    pi
}

/// The state-wise mixture beta * a + (1 - beta) * b, row by row.
pub fn blend(
    a: &TabularPolicy,
    b: &TabularPolicy,
    beta: f64,
    cells: (usize, usize),
) -> TabularPolicy {
    let mut out = b.clone();
    for h in 0..cells.0 {
        for s in 0..cells.1 {
            out.row_mut(h, s)
                .iter_mut()
                .zip(a.row(h, s))
                .for_each(|(x, y)| *x = beta * y + (1.0 - beta) * *x);
        }
    }
    out
}

/// A state-wise mixture of policies, sum_j w_j pi_j, grown by Frank-Wolfe steps
/// pi <- (1 - eta) pi + eta * component.
#[derive(Clone, Debug)]
pub struct Mixture {
    components: Vec<TabularPolicy>,
    weights: Vec<f64>,
    pi: TabularPolicy,
    cells: (usize, usize),
}

impl Mixture {
    /// The mixture of one component, `initial`, over `cells` = (horizon, states).
    pub fn new(initial: TabularPolicy, cells: (usize, usize)) -> Self {
        Mixture {
            components: vec![initial.clone()],
            weights: vec![1.0],
            pi: initial,
            cells,
        }
    }

    /// Moves the mixture a step `eta` in [0, 1] toward `component`.
    pub fn step(&mut self, component: TabularPolicy, eta: f64) -> Result<()> {
        if !(0.0..=1.0).contains(&eta) {
            return Err(Error::invalid(format!(
                "mixture step {eta}: must be in [0, 1]"
            )));
        }
        self.weights.iter_mut().for_each(|w| *w *= 1.0 - eta);
        self.weights.push(eta);
        self.pi = blend(&component, &self.pi, eta, self.cells);
        self.components.push(component);
        Ok(())
    }

    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    pub fn components(&self) -> &[TabularPolicy] {
        &self.components
    }

    /// The mixed policy (kept up to date step by step, equal to sum_j w_j pi_j).
    pub fn policy(&self) -> &TabularPolicy {
        &self.pi
    }
}

/// A tabular softmax policy: pi(a | h, s) proportional to exp(theta(h, s, a)).
#[derive(Clone, Debug)]
pub struct Softmax {
    logits: Vec<f64>,
    pi: TabularPolicy,
    states: usize,
    actions: usize,
}

impl Softmax {
    /// All logits 0: the uniform policy `uniform`.
    pub fn new(uniform: TabularPolicy, states: usize, actions: usize, horizon: usize) -> Self {
        Softmax {
            logits: vec![0.0; states * actions * horizon],
            pi: uniform,
            states,
            actions,
        }
    }

    pub fn logits(&self, h: usize, s: usize) -> &[f64] {
        let i = (h * self.states + s) * self.actions;
        &self.logits[i..i + self.actions]
    }

    /// theta(h, s, .) -= eta * cost, then the row's probabilities again.
    pub fn descend(&mut self, h: usize, s: usize, cost: &[f64], eta: f64) {
        let i = (h * self.states + s) * self.actions;
        let row = &mut self.logits[i..i + self.actions];
        row.iter_mut().zip(cost).for_each(|(t, c)| *t -= eta * c);
        softmax_into(row, self.pi.row_mut(h, s));
    }

    pub fn policy(&self) -> &TabularPolicy {
        &self.pi
    }
}

/// exp(x) / sum exp(x), shifted by the maximum so exp() does not overflow.
pub fn softmax_into(x: &[f64], out: &mut [f64]) {
    let m = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    out.iter_mut().zip(x).for_each(|(p, t)| *p = (t - m).exp());
    let total: f64 = out.iter().sum();
    out.iter_mut().for_each(|p| *p /= total);
}

/// The least-squares fit of `targets` on the compatible features psi_a = grad log pi(a) =
/// e_a - pi of a softmax row, action a weighted by `pi`: the w minimising
/// sum_a pi_a (psi_a . w - t_a)^2 with 1 . w = 0 (psi is blind to constants). Its normal
/// equations F w = g have the Fisher matrix F = diag(pi) - pi pi^T and g = sum_a pi_a t_a psi_a
/// (the policy gradient), so w = F^+ g is the natural gradient; they read
/// pi_a (w_a - pi . w) = g_a and are solved row by row. An action of probability 0 carries no
/// data and gets w_a = 0 before centring.
pub fn compatible_fit(pi: &[f64], targets: &[f64]) -> Vec<f64> {
    let mean_t: f64 = pi.iter().zip(targets).map(|(p, t)| p * t).sum();
    let g: Vec<f64> = pi
        .iter()
        .zip(targets)
        .map(|(p, t)| p * (t - mean_t))
        .collect();
    let mut w: Vec<f64> = g
        .iter()
        .zip(pi)
        .map(|(g, p)| if *p > 0.0 { g / p } else { 0.0 })
        .collect();
    let centre = w.iter().sum::<f64>() / w.len().max(1) as f64;
    w.iter_mut().for_each(|x| *x -= centre);
    w
}

/// The inverse-propensity targets of one sampled action `a` with advantage `adv`:
/// t_b = 1[b = a] adv / pi_a, unbiased for the whole advantage row when a ~ pi.
pub fn ipw_targets(pi: &[f64], a: usize, adv: f64) -> Vec<f64> {
    let mut t = vec![0.0; pi.len()];
    if pi[a] > 0.0 {
        t[a] = adv / pi[a];
    }
    t
}
