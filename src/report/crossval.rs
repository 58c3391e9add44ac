//! Comparing cross-validations ([`crate::algebra::crossval`]): each row is one configuration,
//! one cross-validation per seed, all on the same folds of the same data. A bootstrap over the
//! dataset's expressions (the same draws for every row) gives each row an interval and each
//! row's lead over the first the share of draws in which it holds.

use super::aggregate::mean_std;
use super::uncertainty::{
    percentile_interval, resample, share_above, share_at_least, ExpressionScores, DRAWS, SEED,
};
use crate::algebra::crossval::CrossValidation;
use crate::error::{Error, Result};
use std::fmt::Write;

/// One configuration: its name and its cross-validations (one per seed).
pub struct CvRow {
    pub name: String,
    pub runs: Vec<CrossValidation>,
}

/// A row's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct CvRowSummary {
    pub name: String,
    pub seeds: Vec<u64>,
    /// Mean over seeds of the pooled UAS, and the standard deviation over seeds.
    pub uas: f64,
    pub std: f64,
    pub validation: f64,
    /// 95% interval of the mean over seeds under resampled expressions.
    pub interval: (f64, f64),
    /// Mean UAS minus the first row's, and the share of draws in which this row is above it.
    pub lead: f64,
    pub share_above_first: f64,
    /// Share of draws at or above the target, when one is given.
    pub share_at_target: Option<f64>,
    /// Per fold, the mean over seeds of the fold's test UAS.
    pub per_fold: Vec<f64>,
}

/// The comparison of rows of cross-validations on the same folds.
#[derive(Clone, Debug, PartialEq)]
pub struct CvComparison {
    pub dataset: String,
    pub folds: usize,
    pub fold_seed: u64,
    pub expressions: usize,
    pub symbols: usize,
    pub draws: usize,
    pub target: Option<f64>,
    pub rows: Vec<CvRowSummary>,
}

/// Compares `rows` (the first is the reference) with `draws` bootstrap draws from `seed`.
pub fn compare(
    rows: &[CvRow],
    target: Option<f64>,
    draws: usize,
    seed: u64,
) -> Result<CvComparison> {
    let first = rows
        .first()
        .and_then(|r| r.runs.first())
        .ok_or_else(|| Error::invalid("nothing to compare: no cross-validation given"))?;
    let ids: Vec<(&str, usize)> = first
        .expressions()
        .map(|e| (e.id.as_str(), e.fold))
        .collect();
    for row in rows {
        if row.runs.is_empty() {
            return Err(Error::invalid(format!(
                "row {}: no cross-validation",
                row.name
            )));
        }
        for cv in &row.runs {
            let same_folds = cv.dataset == first.dataset
                && cv.folds == first.folds
                && cv.fold_seed == first.fold_seed
                && cv
                    .expressions()
                    .map(|e| (e.id.as_str(), e.fold))
                    .eq(ids.iter().copied());
            if !same_folds {
                return Err(Error::invalid(format!(
                    "row {} (seed {}): not on the folds of the first row ({} folds of {} from fold seed {}, against {} of {} from {})",
                    row.name, cv.seed, cv.folds, cv.dataset, cv.fold_seed, first.folds, first.dataset, first.fold_seed
                )));
            }
        }
    }
    let n = ids.len();
    let picks = resample(n, draws, seed);
    let row_draws: Vec<Vec<f64>> = rows
        .iter()
        .map(|row| {
            let scores: Vec<ExpressionScores> = row.runs.iter().map(scores_of).collect();
            picks
                .iter()
                .map(|p| {
                    scores.iter().map(|s| s.uas(p.iter().copied())).sum::<f64>()
                        / scores.len() as f64
                })
                .collect()
        })
        .collect();
    let mean_of = |xs: Vec<f64>| mean_std(&xs).expect("every row has a run").mean;
    let first_uas = mean_of(rows[0].runs.iter().map(|cv| cv.uas).collect());
    let summaries = rows
        .iter()
        .zip(&row_draws)
        .map(|(row, d)| {
            let u = mean_std(&row.runs.iter().map(|cv| cv.uas).collect::<Vec<_>>())
                .expect("every row has a run");
            CvRowSummary {
                name: row.name.clone(),
                seeds: row.runs.iter().map(|cv| cv.seed).collect(),
                uas: u.mean,
                std: u.std.unwrap_or(0.0),
                validation: mean_of(row.runs.iter().map(|cv| cv.validation).collect()),
                interval: percentile_interval(d, 0.95),
                lead: u.mean - first_uas,
                share_above_first: share_above(d, &row_draws[0]),
                share_at_target: target.map(|t| share_at_least(d, t)),
                per_fold: (0..first.folds)
                    .map(|f| mean_of(row.runs.iter().map(|cv| cv.per_fold[f].test).collect()))
                    .collect(),
            }
        })
        .collect();
    Ok(CvComparison {
        dataset: first.dataset.clone(),
        folds: first.folds,
        fold_seed: first.fold_seed,
        expressions: n,
        symbols: first.symbols,
        draws,
        target,
        rows: summaries,
    })
}

/// A cross-validation's heads per expression, in [`CrossValidation::expressions`] order.
fn scores_of(cv: &CrossValidation) -> ExpressionScores {
    let es: Vec<_> = cv.expressions().collect();
    ExpressionScores {
        ids: es.iter().map(|e| e.id.clone()).collect(),
        correct: es.iter().map(|e| e.correct).collect(),
        symbols: es.iter().map(|e| e.symbols).collect(),
    }
}

/// [`compare`] with the report's draws and seed.
pub fn compare_default(rows: &[CvRow], target: Option<f64>) -> Result<CvComparison> {
    compare(rows, target, DRAWS, SEED)
}

impl CvComparison {
    /// Markdown: the rows, then the per-fold UAS.
    pub fn markdown(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{}: {}-fold cross-validation by writer (fold seed {}), {} expressions, {} symbols, each tested once. \
             Mean over seeds of the pooled UAS (± its standard deviation over seeds); the interval and shares from {} resamples \
             of the expressions, which cover the draw of expressions only, not the spread between seeds.\n",
            self.dataset, self.folds, self.fold_seed, self.expressions, self.symbols, self.draws
        );
        let target = self
            .target
            .map_or(String::new(), |t| format!(" | draws ≥ {t:.3}"));
        let _ = writeln!(
            s,
            "| row | seeds | UAS | 95% interval | validation | lead over {} | draws above it{target} |",
            self.rows[0].name
        );
        let _ = writeln!(
            s,
            "|---|---|---|---|---|---|---|{}",
            if self.target.is_some() { "---|" } else { "" }
        );
        for (i, r) in self.rows.iter().enumerate() {
            let seeds: Vec<String> = r.seeds.iter().map(|x| x.to_string()).collect();
            let (lead, share) = if i == 0 {
                ("–".to_string(), "–".to_string())
            } else {
                (
                    format!("{:+.3}", r.lead),
                    format!("{:.1}%", 100.0 * r.share_above_first),
                )
            };
            let t = r
                .share_at_target
                .map_or(String::new(), |x| format!(" {:.1}% |", 100.0 * x));
            let _ = writeln!(
                s,
                "| {} | {} | {:.3}{} | {:.3} – {:.3} | {:.3} | {lead} | {share} |{t}",
                r.name,
                seeds.join(" "),
                r.uas,
                if r.seeds.len() > 1 {
                    format!(" ± {:.3}", r.std)
                } else {
                    String::new()
                },
                r.interval.0,
                r.interval.1,
                r.validation
            );
        }
        let _ = writeln!(s, "\nTest UAS per fold (mean over seeds):\n");
        let folds: Vec<String> = (0..self.folds).map(|f| f.to_string()).collect();
        let _ = writeln!(s, "| row | {} |", folds.join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(self.folds));
        for r in &self.rows {
            let v: Vec<String> = r.per_fold.iter().map(|x| format!("{x:.3}")).collect();
            let _ = writeln!(s, "| {} | {} |", r.name, v.join(" | "));
        }
        s
    }
}
