//! From runs to table rows: group by (dataset, algorithm, policy, features), mean and sample
//! standard deviation over seeds of the scores of the policy chosen on validation.

use super::paper::paper_uas;
use super::runs::{RowId, Run, RunKey};
use super::settings::{row_settings, RowSettings};

/// Mean and sample standard deviation (n - 1; `None` for a single value) of some values.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stat {
    pub n: usize,
    pub mean: f64,
    pub std: Option<f64>,
}

/// `None` for no values.
pub fn mean_std(xs: &[f64]) -> Option<Stat> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let std = (n > 1).then(|| {
        let ss: f64 = xs.iter().map(|x| (x - mean) * (x - mean)).sum();
        (ss / (n - 1) as f64).sqrt()
    });
    Some(Stat { n, mean, std })
}

/// One row of Table 1.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub id: RowId,
    /// Seeds, ascending.
    pub seeds: Vec<u64>,
    pub test: Stat,
    pub validation: Stat,
    pub train: Stat,
    /// Iterations the runs ran (distinct values, ascending).
    pub iterations: Vec<usize>,
    /// Best iteration (on validation) per seed, in seed order.
    pub best_iterations: Vec<usize>,
    /// Mean and total of the runs' own wall times.
    pub seconds_mean: f64,
    pub seconds_total: f64,
    pub paper: Option<f64>,
    /// What the runs were set to beyond the defaults.
    pub settings: RowSettings,
}

impl Row {
    /// Whether the run of `key` is one of this row's seeds.
    pub fn includes(&self, key: &RunKey) -> bool {
        key.row == self.id
    }
}

/// The rows of all runs: datasets in name order, then the paper's row order.
pub fn rows(runs: &[Run]) -> Vec<Row> {
    let mut groups: Vec<Vec<&Run>> = Vec::new();
    for r in runs {
        match groups.iter_mut().find(|g| g[0].key.row == r.key.row) {
            Some(g) => g.push(r),
            None => groups.push(vec![r]),
        }
    }
    let mut out: Vec<Row> = groups
        .into_iter()
        .map(|mut g| {
            g.sort_by_key(|r| r.key.seed);
            let k = &g[0].key;
            let stat = |f: &dyn Fn(&Run) -> f64| {
                mean_std(&g.iter().map(|r| f(r)).collect::<Vec<_>>()).expect("a group has a run")
            };
            // Iterations actually run (the log), not asked for: random runs none.
            let mut iterations: Vec<usize> = g
                .iter()
                .map(|r| r.history.last().map_or(0, |h| h.iteration))
                .collect();
            iterations.sort_unstable();
            iterations.dedup();
            let seconds_total: f64 = g.iter().map(|r| r.summary.seconds).sum();
            Row {
                id: k.row.clone(),
                seeds: g.iter().map(|r| r.key.seed).collect(),
                test: stat(&|r| r.summary.test),
                validation: stat(&|r| r.summary.validation),
                train: stat(&|r| r.summary.train),
                iterations,
                best_iterations: g.iter().map(|r| r.summary.best_iteration).collect(),
                seconds_mean: seconds_total / g.len() as f64,
                seconds_total,
                paper: paper_uas(k.row.algo, &k.row.policy),
                settings: row_settings(
                    &g.iter()
                        .map(|r| r.summary.config.as_ref())
                        .collect::<Vec<_>>(),
                    k.row.features.appearance.needs_recognizer(),
                ),
            }
        })
        .collect();
    out.sort_by(|a, b| a.id.order().cmp(&b.id.order()));
    out
}

/// Mean over seeds of validation and test UAS at each iteration where every run was evaluated:
/// `(iteration, validation, test)`.
pub fn mean_curve(runs: &[&Run]) -> Vec<(usize, f64, f64)> {
    let Some(len) = runs.iter().map(|r| r.history.len()).min() else {
        return Vec::new();
    };
    (0..len)
        .filter_map(|i| {
            let mut v = Vec::with_capacity(runs.len());
            let mut t = Vec::with_capacity(runs.len());
            for r in runs {
                let rec = &r.history[i];
                v.push(rec.validation?);
                t.push(rec.test?);
            }
            let n = runs.len() as f64;
            Some((i, v.iter().sum::<f64>() / n, t.iter().sum::<f64>() / n))
        })
        .collect()
}
