//! The measurement behind `aggrevated theory api`: every member on the depth-K tree for every
//! seed, J(pi_i) = V^{pi_i}(s0) of each iteration's roll-in policy exactly by dynamic
//! programming, the final gap J(pi_N) - J(pi*), and one greedy step over a weak expert.

use super::advantage::{AdvantageSource, Estimator, Reference};
use super::members::{
    weak_improvement, Aggrevate, Boosting, Cpi, CpiStep, Fit, Member, Npg, WeakStep,
};
use crate::error::{Error, Result};
use crate::theory::dp::{evaluate, optimal};
use crate::theory::gap::checkpoints;
use crate::theory::mdp::{rng, TabularMdp};
use crate::theory::oracle::QOracle;
use serde::Serialize;
use std::fmt::Write;

/// The members, in the order of the issue.
pub const MEMBERS: [&str; 5] = ["aggrevate", "cpi", "boosting", "npg", "npg-ipw"];

#[derive(Clone, Debug, Serialize)]
pub struct ApiConfig {
    /// Only "tree" (the depth-K tree of Figure 1).
    pub mdp: String,
    pub depth: usize,
    pub iterations: usize,
    pub seeds: Vec<u64>,
    /// "exact" or "mc".
    pub estimator: String,
    /// Roll-outs per action of the Monte-Carlo estimator (and of the weak step's mc column).
    pub rollouts: usize,
    /// The weak expert's probability of pi*'s action.
    pub weak_p: f64,
    /// AggreVaTe's beta_i = beta0 * decay^i.
    pub beta0: f64,
    pub beta_decay: f64,
    /// The step of boosting and of the natural gradient.
    pub eta: f64,
    /// CPI's fixed step; None: eta_i = 1 / (i + 1).
    pub cpi_eta: Option<f64>,
}

impl ApiConfig {
    pub fn check(&self) -> Result<()> {
        if self.mdp != "tree" {
            return Err(Error::invalid(format!(
                "theory api: mdp {:?}: only \"tree\" is measured",
                self.mdp
            )));
        }
        if !(2..=12).contains(&self.depth) {
            return Err(Error::invalid(format!(
                "theory api: depth {} outside 2..=12 (S = 2^K - 1 up to 4095)",
                self.depth
            )));
        }
        if !(1..=100_000).contains(&self.iterations) {
            return Err(Error::invalid(format!(
                "theory api: {} iterations: must be 1 to 100000",
                self.iterations
            )));
        }
        if self.seeds.is_empty() {
            return Err(Error::invalid("theory api: give at least one seed"));
        }
        if self.rollouts == 0 || self.rollouts > 100_000 {
            return Err(Error::invalid(format!(
                "theory api: {} rollouts: must be 1 to 100000",
                self.rollouts
            )));
        }
        self.estimator()?;
        Ok(())
    }

    fn estimator(&self) -> Result<Estimator> {
        match self.estimator.as_str() {
            "exact" => Ok(Estimator::Exact),
            "mc" => Ok(Estimator::MonteCarlo {
                rollouts: self.rollouts,
            }),
            other => Err(Error::invalid(format!(
                "theory api: estimator {other:?}: must be exact or mc"
            ))),
        }
    }
}

/// One member on one seed.
#[derive(Clone, Debug, Serialize)]
pub struct MemberRun {
    pub member: &'static str,
    pub seed: u64,
    /// J(pi_i) for i = 0..=N: pi_0 the initial policy, pi_N the one after the last iteration.
    pub costs: Vec<f64>,
    /// J(pi_N) - J(pi*).
    pub gap: f64,
    /// Iterations where J rose by more than 1e-12.
    pub increases: usize,
    pub rollouts: usize,
}

/// The weak-expert step on one seed, with exact and Monte-Carlo advantages.
#[derive(Clone, Debug, Serialize)]
pub struct WeakRun {
    pub seed: u64,
    pub exact: WeakStep,
    pub mc: WeakStep,
}

#[derive(Clone, Debug, Serialize)]
pub struct ApiResult {
    pub config: ApiConfig,
    pub runs: Vec<MemberRun>,
    pub weak: Vec<WeakRun>,
}

/// The member `name` with its advantage source: the expert's for AggreVaTe and boosting, the
/// member's own for CPI and the natural gradient.
pub fn member(
    name: &str,
    mdp: &TabularMdp,
    oracle: &QOracle,
    cfg: &ApiConfig,
) -> Result<Box<dyn Member>> {
    let est = cfg.estimator()?;
    let expert = AdvantageSource::new(Reference::Expert, est)?;
    let own = AdvantageSource::new(Reference::Current, est)?;
    let step = cfg.cpi_eta.map_or(CpiStep::Harmonic, CpiStep::Fixed);
    Ok(match name {
        "aggrevate" => Box::new(Aggrevate::new(
            mdp,
            oracle,
            expert,
            cfg.beta0,
            cfg.beta_decay,
        )?),
        "cpi" => Box::new(Cpi::new(mdp, own, step)?),
        "boosting" => Box::new(Boosting::new(mdp, expert, cfg.eta)?),
        "npg" => Box::new(Npg::new(mdp, own, cfg.eta, Fit::AllActions)?),
        "npg-ipw" => Box::new(Npg::new(mdp, own, cfg.eta, Fit::SampledIpw)?),
        other => return Err(Error::invalid(format!("theory api: no member {other}"))),
    })
}

/// Runs every member for every seed. The tree of seed s is shared; member i plays with stream
/// 200 + i of s, the weak step's roll-outs use stream 300.
pub fn run(cfg: &ApiConfig) -> Result<ApiResult> {
    cfg.check()?;
    let mut runs = Vec::new();
    let mut weak = Vec::new();
    for &seed in &cfg.seeds {
        let mdp = TabularMdp::tree(cfg.depth, seed)?;
        let opt = optimal(&mdp);
        let s0 = mdp.start();
        for (i, name) in MEMBERS.iter().enumerate() {
            let mut oracle = QOracle::new(&opt, 0.0, seed)?;
            let mut m = member(name, &mdp, &oracle, cfg)?;
            let mut r = rng(seed, 200 + i as u64);
            let mut costs = Vec::with_capacity(cfg.iterations + 1);
            for _ in 0..cfg.iterations {
                costs.push(evaluate(&mdp, m.policy()).v(0, s0));
                m.episode(&mdp, &mut oracle, &mut r)?;
            }
            costs.push(evaluate(&mdp, m.policy()).v(0, s0));
            runs.push(MemberRun {
                member: name,
                seed,
                gap: costs[cfg.iterations] - opt.v(0, s0),
                increases: costs.windows(2).filter(|w| w[1] > w[0] + 1e-12).count(),
                costs,
                rollouts: m.rollouts(),
            });
        }
        let mut oracle = QOracle::new(&opt, 0.0, seed)?;
        let mut r = rng(seed, 300);
        let mc = Estimator::MonteCarlo {
            rollouts: cfg.rollouts,
        };
        weak.push(WeakRun {
            seed,
            exact: weak_improvement(&mdp, &mut oracle, cfg.weak_p, Estimator::Exact, &mut r)?,
            mc: weak_improvement(&mdp, &mut oracle, cfg.weak_p, mc, &mut r)?,
        });
    }
    Ok(ApiResult {
        config: cfg.clone(),
        runs,
        weak,
    })
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// The tables: J(pi_i) at i = 0, 1, 2, 5, 10, ..., N (mean over seeds), the final gap
/// (mean [min, max]) and the weak-expert step per seed.
pub fn markdown(res: &ApiResult) -> String {
    let cfg = &res.config;
    let marks: Vec<usize> = std::iter::once(0)
        .chain(checkpoints(cfg.iterations))
        .collect();
    let mut out = String::new();
    let step = cfg
        .cpi_eta
        .map_or("1/(i+1)".to_string(), |e| format!("{e}"));
    let _ = writeln!(
        out,
        "J(pi_i) = V^pi_i(s0), exact by dynamic programming, on tree-K{} (S = {}); {} advantages{}; seeds {:?}; mean over seeds. beta_i = {} * {}^i, eta = {}, CPI step {step}.\n",
        cfg.depth,
        (1usize << cfg.depth) - 1,
        cfg.estimator,
        if cfg.estimator == "mc" { format!(" (m = {})", cfg.rollouts) } else { String::new() },
        cfg.seeds,
        cfg.beta0,
        cfg.beta_decay,
        cfg.eta,
    );
    let head: Vec<String> = marks.iter().map(|i| format!("i = {i}")).collect();
    let _ = writeln!(
        out,
        "| member | {} | gap J(pi_N) - J* | J rose |",
        head.join(" | ")
    );
    let _ = writeln!(
        out,
        "| --- |{} ---: | ---: |",
        " ---: |".repeat(marks.len())
    );
    for name in MEMBERS {
        let rs: Vec<&MemberRun> = res.runs.iter().filter(|r| r.member == name).collect();
        let js: Vec<String> = marks
            .iter()
            .map(|&i| {
                let v: Vec<f64> = rs.iter().map(|r| r.costs[i]).collect();
                format!("{:.4}", mean(&v))
            })
            .collect();
        let gaps: Vec<f64> = rs.iter().map(|r| r.gap).collect();
        let lo = gaps.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = gaps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let rose: usize = rs.iter().map(|r| r.increases).sum();
        let _ = writeln!(
            out,
            "| {name} | {} | {:.2e} [{lo:.2e}, {hi:.2e}] | {rose} |",
            js.join(" | "),
            mean(&gaps)
        );
    }
    let _ = writeln!(
        out,
        "\nOne greedy step over the weak expert (pi*'s action with probability {}), advantages at every (step, state):\n",
        cfg.weak_p
    );
    let _ = writeln!(
        out,
        "| seed | J* | J(weak) | J(step), exact | J(step), mc m = {} |",
        cfg.rollouts
    );
    let _ = writeln!(out, "| ---: | ---: | ---: | ---: | ---: |");
    for w in &res.weak {
        let _ = writeln!(
            out,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} |",
            w.seed, w.exact.optimal, w.exact.weak, w.exact.improved, w.mc.improved
        );
    }
    out
}
