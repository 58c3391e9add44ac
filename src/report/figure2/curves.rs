//! Figure 2's numbers: each algorithm's validation return against episodes, mean and spread
//! over seeds, and the summary of its runs that the table prints.

use super::runs::{ControlRun, EnvRuns};
use crate::error::{Error, Result};
use crate::imitation::Algo;

/// One point of a curve: the seeds evaluated at this iteration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    pub iteration: usize,
    /// Iteration times K: trajectories rolled out before this evaluation.
    pub episodes: usize,
    pub mean: f64,
    /// Sample standard deviation over seeds (0 for one seed).
    pub std: f64,
    pub min: f64,
    pub max: f64,
    pub n: usize,
    /// Mean test return of the same seeds, where every one was tested.
    pub test: Option<f64>,
}

/// Mean ± std over values, sample std (n − 1), 0 for one value.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let std = if xs.len() > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (mean, std)
}

/// One algorithm's runs on one environment.
#[derive(Clone, Debug)]
pub struct AlgoCurve {
    pub algo: Algo,
    pub seeds: Vec<u64>,
    /// K, shared by every seed.
    pub episodes: usize,
    pub points: Vec<CurvePoint>,
    pub summary: AlgoSummary,
}

/// What the table says of one algorithm on one environment.
#[derive(Clone, Debug, PartialEq)]
pub struct AlgoSummary {
    /// Mean test return at each seed's last tested iteration.
    pub final_test: (f64, f64),
    /// The mean validation curve's best point: (episodes, mean validation, mean test there).
    pub best: (usize, f64, Option<f64>),
    /// Test return of the policy each seed kept on validation (`return.test`), mean ± std.
    pub kept_test: (f64, f64),
    /// Forward travel of the kept policies on the test starts, mean (Hopper, Walker).
    pub distance: Option<f64>,
    /// Mean training seconds per run.
    pub seconds: f64,
    /// Episodes after which the mean validation curve first comes within 10% of the expert's
    /// return (R ≥ R* − 0.1 |R*|); `None` if it never does.
    pub episodes_to_expert: Option<usize>,
}

/// The curves of an environment's algorithms, in the paper's order.
#[derive(Clone, Debug)]
pub struct EnvCurves {
    pub env: String,
    pub expert_test: f64,
    /// The expert's forward travel on the test starts, where recorded.
    pub expert_distance: Option<f64>,
    /// Horizons of the runs (one, unless runs differ).
    pub horizons: Vec<usize>,
    pub curves: Vec<AlgoCurve>,
}

/// Within this share of the expert's return counts as reaching it, for the speed column.
pub const REACH: f64 = 0.1;

pub fn env_curves(e: &EnvRuns) -> Result<EnvCurves> {
    let mut curves = Vec::new();
    let mut i = 0;
    while i < e.runs.len() {
        let algo = e.runs[i].algo;
        let j = i + e.runs[i..].iter().take_while(|r| r.algo == algo).count();
        curves.push(algo_curve(&e.runs[i..j], e.expert_test)?);
        i = j;
    }
    let distances: Vec<f64> = e
        .runs
        .iter()
        .filter_map(|r| r.summary.distance.map(|d| d.1))
        .collect();
    let mut horizons: Vec<usize> = e.runs.iter().filter_map(|r| r.summary.horizon).collect();
    horizons.sort_unstable();
    horizons.dedup();
    Ok(EnvCurves {
        env: e.env.clone(),
        expert_test: e.expert_test,
        expert_distance: (!distances.is_empty()).then(|| mean_std(&distances).0),
        horizons,
        curves,
    })
}

/// The seeds of one algorithm (non-empty, one algorithm) averaged.
pub fn algo_curve(runs: &[ControlRun], expert: f64) -> Result<AlgoCurve> {
    let first = &runs[0];
    let k = first.summary.episodes;
    if let Some(r) = runs.iter().find(|r| r.summary.episodes != k) {
        return Err(Error::parse(
            r.json.display(),
            1,
            format!(
                "config.algo.episodes is {} but {} has {k}: the seeds of one curve share K",
                r.summary.episodes,
                first.json.display()
            ),
        ));
    }
    let len = runs.iter().map(|r| r.points.len()).max().unwrap_or(0);
    let mut points = Vec::new();
    for it in 0..len {
        let at: Vec<_> = runs.iter().filter_map(|r| r.points.get(it)).collect();
        let vals: Vec<f64> = at.iter().filter_map(|p| p.validation).collect();
        if vals.is_empty() {
            continue;
        }
        let tests: Vec<f64> = at.iter().filter_map(|p| p.test).collect();
        let (mean, std) = mean_std(&vals);
        points.push(CurvePoint {
            iteration: it,
            episodes: it * k,
            mean,
            std,
            min: vals.iter().copied().fold(f64::INFINITY, f64::min),
            max: vals.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            n: vals.len(),
            test: (tests.len() == at.len()).then(|| mean_std(&tests).0),
        });
    }
    let last_tests: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.points.iter().rev().find_map(|p| p.test))
        .collect();
    let kept: Vec<f64> = runs.iter().map(|r| r.summary.test).collect();
    let best = points
        .iter()
        .fold(None::<&CurvePoint>, |b, p| match b {
            Some(b) if b.mean >= p.mean => Some(b),
            _ => Some(p),
        })
        .map(|p| (p.episodes, p.mean, p.test))
        .unwrap_or((0, f64::NAN, None));
    let reach = expert - REACH * expert.abs();
    let distances: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.summary.distance.map(|d| d.0))
        .collect();
    let secs: Vec<f64> = runs.iter().map(|r| r.summary.seconds).collect();
    let summary = AlgoSummary {
        final_test: if last_tests.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            mean_std(&last_tests)
        },
        best,
        kept_test: mean_std(&kept),
        distance: (!distances.is_empty()).then(|| mean_std(&distances).0),
        seconds: mean_std(&secs).0,
        episodes_to_expert: points.iter().find(|p| p.mean >= reach).map(|p| p.episodes),
    };
    Ok(AlgoCurve {
        algo: first.algo,
        seeds: runs.iter().map(|r| r.seed).collect(),
        episodes: k,
        points,
        summary,
    })
}

/// (R − R*) / |R*|: +0.25 beats the expert by 25%, −0.08 reaches 92% of it (for a negative
/// R*, as on Acrobot, a return 8% of |R*| further below it). `None` when R* is 0.
pub fn relative_to_expert(r: f64, expert: f64) -> Option<f64> {
    (expert != 0.0).then(|| (r - expert) / expert.abs())
}
