//! How much of Table 1 the test split's draw decides: a bootstrap over its expressions.
//!
//! Why: crohme-equations' test split has 40 expressions (397 symbols), most of them by two
//! writers, so one wrong head moves a run's UAS by 0.0025 and which expressions happen to be in
//! the split moves a row by more than the seeds do. Resampling the expressions (with
//! replacement, the same draws for every row of a dataset) gives each row's mean-over-seeds
//! test UAS an interval, and each ordering claim the share of draws in which it holds.
//!
//! Input: `<runs>/<dataset>/evals/<run>.test.json`, the `eval --json --split test` output of the
//! run's saved model (its `per_expression` counts). Its UAS must equal the run summary's test
//! UAS: the saved model is the policy the run chose.

use super::aggregate::Row;
use super::runs::{RowId, Run};
use crate::error::{Error, Result};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Bootstrap draws per dataset.
pub const DRAWS: usize = 2000;
/// Seed of the draws (a report is reproducible from its runs).
pub const SEED: u64 = 2017;

/// One run's heads on the test split, per expression in split order.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpressionScores {
    pub ids: Vec<String>,
    pub correct: Vec<usize>,
    pub symbols: Vec<usize>,
}

impl ExpressionScores {
    pub fn uas(&self, picks: impl Iterator<Item = usize>) -> f64 {
        let (mut right, mut all) = (0, 0);
        for i in picks {
            right += self.correct[i];
            all += self.symbols[i];
        }
        right as f64 / all.max(1) as f64
    }
}

#[derive(Deserialize)]
struct EvalFile {
    uas: f64,
    split: String,
    per_expression: Vec<ExpressionEntry>,
}

#[derive(Deserialize)]
struct ExpressionEntry {
    id: String,
    correct: usize,
    symbols: usize,
}

/// Where the test evaluation of `run` is kept.
pub fn eval_path(run: &Run) -> PathBuf {
    let dir = run.json.parent().unwrap_or(Path::new("."));
    let stem = run
        .json
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    dir.join("evals").join(format!("{stem}.test.json"))
}

/// The test evaluation of `run` read as `T` with its path, `None` when it has none; `what` says
/// in the error what the file should have held.
pub fn read_eval<T: serde::de::DeserializeOwned>(
    run: &Run,
    what: &str,
) -> Result<Option<(PathBuf, T)>> {
    let path = eval_path(run);
    if !path.exists() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&path).map_err(|e| Error::io(&path, e))?;
    let f = serde_json::from_str(&text).map_err(|e| {
        Error::parse(
            path.display(),
            e.line().max(1),
            format!("not an `eval --json` output {what}: {e}"),
        )
    })?;
    Ok(Some((path, f)))
}

/// The test evaluation of `run`, `None` when it has none; an error when it is malformed or does
/// not describe the run's chosen policy.
pub fn read_scores(run: &Run) -> Result<Option<ExpressionScores>> {
    let Some((path, f)) = read_eval::<EvalFile>(run, "with per-expression counts")? else {
        return Ok(None);
    };
    let bad = |m: String| Err(Error::parse(path.display(), 1, m));
    if f.split != "test" {
        return bad(format!("split is {:?}, expected \"test\"", f.split));
    }
    if f.per_expression.is_empty() {
        return bad("no expressions".into());
    }
    if let Some(e) = f
        .per_expression
        .iter()
        .find(|e| e.correct > e.symbols || e.symbols == 0)
    {
        return bad(format!(
            "expression {}: {} correct heads of {} symbols",
            e.id, e.correct, e.symbols
        ));
    }
    let scores = ExpressionScores {
        ids: f.per_expression.iter().map(|e| e.id.clone()).collect(),
        correct: f.per_expression.iter().map(|e| e.correct).collect(),
        symbols: f.per_expression.iter().map(|e| e.symbols).collect(),
    };
    let total = scores.uas(0..scores.ids.len());
    if (total - f.uas).abs() > 1e-9 || (total - run.summary.test).abs() > 1e-9 {
        return bad(format!(
            "test UAS {:.6} (per expression {total:.6}), but the run {} chose a policy of test UAS {:.6}",
            f.uas,
            run.json.display(),
            run.summary.test
        ));
    }
    Ok(Some(scores))
}

/// A row's test UAS under resampled test splits.
#[derive(Clone, Debug, PartialEq)]
pub struct RowDraws {
    pub row: RowId,
    /// Test expressions resampled in each draw.
    pub expressions: usize,
    /// Mean over the row's seeds of the UAS on each draw, in draw order.
    pub draws: Vec<f64>,
}

impl RowDraws {
    /// Whether these are the draws of `row`.
    pub fn of(&self, row: &Row) -> bool {
        self.row == row.id
    }

    /// The central `level` interval (percentiles) of the draws.
    pub fn interval(&self, level: f64) -> (f64, f64) {
        percentile_interval(&self.draws, level)
    }

    /// Share of draws at or above `v`.
    pub fn share_at_least(&self, v: f64) -> f64 {
        share_at_least(&self.draws, v)
    }

    /// Share of draws in which this row is above `other` (the same draws).
    pub fn share_above(&self, other: &RowDraws) -> f64 {
        share_above(&self.draws, &other.draws)
    }
}

/// Share of `draws` at or above `v`.
pub fn share_at_least(draws: &[f64], v: f64) -> f64 {
    draws.iter().filter(|&&d| d >= v - 1e-12).count() as f64 / draws.len() as f64
}

/// Share of draws in which `a` is above `b` (draw by draw, the same draws).
pub fn share_above(a: &[f64], b: &[f64]) -> f64 {
    let above = a.iter().zip(b).filter(|(x, y)| x > y).count();
    above as f64 / a.len() as f64
}

/// `draws` resamples of `n` items with replacement (indices), from `seed`.
pub fn resample(n: usize, draws: usize, seed: u64) -> Vec<Vec<usize>> {
    let mut rng = StdRng::seed_from_u64(seed);
    (0..draws)
        .map(|_| (0..n).map(|_| rng.random_range(0..n)).collect())
        .collect()
}

/// The central `level` interval (percentiles) of `draws`.
pub fn percentile_interval(draws: &[f64], level: f64) -> (f64, f64) {
    let mut d = draws.to_vec();
    d.sort_by(f64::total_cmp);
    let at = |q: f64| d[((q * (d.len() - 1) as f64).round() as usize).min(d.len() - 1)];
    (at((1.0 - level) / 2.0), at((1.0 + level) / 2.0))
}

/// Draws for every row whose runs all have test evaluations. `scores[i]` belongs to `runs[i]`;
/// the rows' runs are found by key. Each dataset draws its expressions once (`draws` draws
/// from `seed`), shared by its rows, so that rows compare on the same resampled splits.
pub fn row_draws(
    rows: &[Row],
    runs: &[Run],
    scores: &[Option<ExpressionScores>],
    draws: usize,
    seed: u64,
) -> Result<Vec<RowDraws>> {
    let mut out = Vec::new();
    let mut datasets: Vec<&str> = rows.iter().map(|r| r.id.dataset.as_str()).collect();
    datasets.dedup();
    for (d_index, dataset) in datasets.into_iter().enumerate() {
        let mut ids: Option<&[String]> = None;
        let mut members: Vec<(&Row, Vec<&ExpressionScores>)> = Vec::new();
        for r in rows.iter().filter(|r| r.id.dataset == dataset) {
            let of_row: Vec<(&Run, &Option<ExpressionScores>)> = runs
                .iter()
                .zip(scores)
                .filter(|(run, _)| r.includes(&run.key))
                .collect();
            if of_row.is_empty() || of_row.iter().any(|(_, s)| s.is_none()) {
                continue;
            }
            let mut these = Vec::new();
            for (run, s) in of_row {
                let s = s.as_ref().expect("checked");
                match ids {
                    None => ids = Some(&s.ids),
                    Some(i) if i != s.ids.as_slice() => {
                        return Err(Error::invalid(format!(
                            "{}: its test expressions differ from another run's of {dataset}",
                            eval_path(run).display()
                        )))
                    }
                    Some(_) => {}
                }
                these.push(s);
            }
            members.push((r, these));
        }
        let Some(ids) = ids else { continue };
        let n = ids.len();
        let picks = resample(n, draws, seed.wrapping_add(d_index as u64));
        for (row, runs_of_row) in members {
            let draws = picks
                .iter()
                .map(|p| {
                    runs_of_row
                        .iter()
                        .map(|s| s.uas(p.iter().copied()))
                        .sum::<f64>()
                        / runs_of_row.len() as f64
                })
                .collect();
            out.push(RowDraws {
                row: row.id.clone(),
                expressions: n,
                draws,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draws(v: &[f64]) -> RowDraws {
        RowDraws {
            row: RowId {
                dataset: "d".into(),
                algo: crate::imitation::Algo::Aggrevated,
                policy: "seq2seq".into(),
                features: super::super::runs::Inputs::PAPER,
            },
            expressions: 3,
            draws: v.to_vec(),
        }
    }

    #[test]
    fn intervals_and_shares() {
        let d = draws(&(0..101).map(|i| i as f64 / 100.0).collect::<Vec<_>>());
        let (lo, hi) = d.interval(0.9);
        assert!((lo - 0.05).abs() < 1e-12 && (hi - 0.95).abs() < 1e-12);
        assert!((d.share_at_least(0.9) - 11.0 / 101.0).abs() < 1e-12);
        let lower = draws(&d.draws.iter().map(|x| x - 0.001).collect::<Vec<_>>());
        assert_eq!(d.share_above(&lower), 1.0);
        assert_eq!(lower.share_above(&d), 0.0);
    }

    #[test]
    fn uas_pools_the_picked_expressions() {
        let s = ExpressionScores {
            ids: vec!["a".into(), "b".into()],
            correct: vec![3, 1],
            symbols: vec![4, 4],
        };
        assert_eq!(s.uas(0..2), 0.5);
        assert_eq!(s.uas([0, 0].into_iter()), 0.75);
    }
}
