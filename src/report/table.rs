//! Table 1 as markdown (for people) and CSV (for programs), with the ablation and the paper's
//! orderings.

use super::aggregate::{Row, Stat};
use super::ensembles::EnsembleResult;
use super::errors::RowBreakdown;
use super::paper::{algo_label, Claim, BEYOND_CLAIMS, ORDER_CLAIMS};
use super::runs::Inputs;
use super::settings::{describe, RowSettings};
use super::uncertainty::{RowDraws, DRAWS, SEED};
use crate::error::{Error, Result};
use std::fmt::Write;

/// `0.912 ± 0.004` (or just the mean for one seed).
pub fn format_stat(s: &Stat) -> String {
    match s.std {
        Some(sd) => format!("{:.3} ± {:.3}", s.mean, sd),
        None => format!("{:.3}", s.mean),
    }
}

fn seeds(r: &Row) -> String {
    r.seeds
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn iterations(r: &Row) -> String {
    r.iterations
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>()
        .join("/")
}

fn datasets(rows: &[Row]) -> Vec<&str> {
    let mut d: Vec<&str> = rows.iter().map(|r| r.id.dataset.as_str()).collect();
    d.dedup();
    d
}

/// What the markdown says besides the rows.
#[derive(Clone, Debug, Default)]
pub struct TableNotes {
    /// Where the runs were read from.
    pub runs: String,
    /// Wall time of the whole experiment script, when it says so.
    pub wall_seconds: Option<f64>,
    /// Ensembles evaluated beside the runs ([`super::ensembles`]).
    pub ensembles: Vec<EnsembleResult>,
    /// Rows' test UAS on resampled test splits ([`super::uncertainty`]).
    pub draws: Vec<RowDraws>,
    /// Where rows' heads go wrong on the test split ([`super::errors`]).
    pub breakdowns: Vec<RowBreakdown>,
}

pub fn markdown(rows: &[Row], notes: &TableNotes) -> String {
    let mut s = String::new();
    let runs: usize = rows.iter().map(|r| r.seeds.len()).sum();
    let train_seconds: f64 = rows.iter().map(|r| r.seconds_total).sum();
    let _ = writeln!(
        s,
        "# Table 1: test UAS of the policy chosen on validation\n"
    );
    let _ = writeln!(
        s,
        "{runs} runs from `{}`. Each cell: mean ± sample standard deviation over seeds of the \
         test UAS of the iteration with the best validation UAS (the paper's Algorithm 1, \
         line 9). *paper*: Sun et al. (ICML 2017), Table 1, on the paper's handwritten-algebra \
         set with HoG features (LSTM = seq2seq, NN = MLP; *bilstm*, beyond the paper, is the \
         seq2seq policy with a bidirectional encoder whose states at the stack, buffer and arc \
         items the decoder reads, set against the paper's LSTM). *s / run*: mean wall time of \
         one training run.\n",
        notes.runs
    );
    for d in datasets(rows) {
        let ds: Vec<&Row> = rows.iter().filter(|r| r.id.dataset == d).collect();
        let _ = writeln!(s, "## {d}\n");
        let _ = writeln!(
            s,
            "| algorithm | policy | features | test UAS | paper | ours − paper | validation UAS | train UAS | seeds | iterations | best iteration | s / run |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|");
        for r in &ds {
            let (paper, diff) = match r.paper {
                Some(p) => (format!("{p:.3}"), format!("{:+.3}", r.test.mean - p)),
                None => ("–".into(), "–".into()),
            };
            let best = r
                .best_iterations
                .iter()
                .map(|b| b.to_string())
                .collect::<Vec<_>>()
                .join(", ");
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} |",
                algo_label(r.id.algo),
                r.id.policy,
                r.id.features.label(),
                format_stat(&r.test),
                paper,
                diff,
                format_stat(&r.validation),
                format_stat(&r.train),
                seeds(r),
                iterations(r),
                best,
                r.seconds_mean
            );
        }
        s.push('\n');
        settings(&mut s, &ds);
        sampling(&mut s, &ds, &notes.draws);
        wrong_heads(&mut s, &ds, &notes.breakdowns);
        ablation(&mut s, &ds);
        ordering(
            &mut s,
            &ds,
            &notes.draws,
            &ORDER_CLAIMS,
            "The paper's ordering (mean test UAS)",
        );
        ordering(
            &mut s,
            &ds,
            &notes.draws,
            &BEYOND_CLAIMS,
            "Beyond the paper's ordering (mean test UAS)",
        );
        ensembles(&mut s, notes.ensembles.iter().filter(|e| e.dataset == d));
    }
    let _ = writeln!(
        s,
        "Training time: {train_seconds:.1} s summed over the {runs} runs."
    );
    if let Some(w) = notes.wall_seconds {
        let _ = writeln!(
            s,
            "Wall time of the whole script (data import, build, every run, this report): {w:.0} s ({:.1} min).",
            w / 60.0
        );
    }
    s
}

/// Each row's settings beyond the defaults: those every row shares once, then each row's own.
fn settings(s: &mut String, ds: &[&Row]) {
    let same: Vec<&Vec<(String, String)>> = ds
        .iter()
        .filter_map(|r| match &r.settings {
            RowSettings::Same(kv) => Some(kv),
            _ => None,
        })
        .collect();
    let Some(first) = same.first() else {
        return;
    };
    let shared: Vec<(String, String)> = first
        .iter()
        .filter(|kv| same.iter().all(|o| o.contains(kv)))
        .cloned()
        .collect();
    let _ = writeln!(s, "### Settings\n");
    let every = if shared.is_empty() {
        "Rows not listed ran with the defaults.".to_string()
    } else {
        format!(
            "Every row: {}; rows not listed, nothing more.",
            describe(&shared, ", ")
        )
    };
    let _ = writeln!(
        s,
        "Each row's config beyond its algorithm's and its policy's defaults (a config holds \
         only what its algorithm reads), from the `config` of its runs' `train --json` \
         summaries (algorithm, policy, iterations and seed are the table's columns). {every}\n"
    );
    for r in ds {
        let own = match &r.settings {
            RowSettings::Same(kv) => {
                let own: Vec<(String, String)> =
                    kv.iter().filter(|x| !shared.contains(x)).cloned().collect();
                if own.is_empty() {
                    continue;
                }
                describe(&own, ", ")
            }
            RowSettings::Differ(keys) => format!("the seeds differ in {}", keys.join(", ")),
            RowSettings::Unrecorded => "not recorded (a summary without `config`)".into(),
        };
        let _ = writeln!(
            s,
            "- {} {} ({}): {own}",
            algo_label(r.id.algo),
            r.id.policy,
            r.id.features.label()
        );
    }
    s.push('\n');
}

/// The paper's inputs (HoG only) against each other input set, for each (algorithm, policy)
/// run with both.
fn ablation(s: &mut String, ds: &[&Row]) {
    let pairs: Vec<(&Row, &Row)> = ds
        .iter()
        .filter(|r| r.id.features == Inputs::PAPER)
        .flat_map(|p| {
            ds.iter()
                .filter(move |g| {
                    g.id.features != Inputs::PAPER
                        && g.id.algo == p.id.algo
                        && g.id.policy == p.id.policy
                })
                .map(move |g| (*p, *g))
        })
        .collect();
    if pairs.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "### Ablation: the paper's inputs (HoG of the latest items, `--features paper`) against ours\n"
    );
    let _ = writeln!(
        s,
        "| algorithm | policy | HoG only | ours | inputs | gain | seeds |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (p, g) in pairs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {:+.3} | {} / {} |",
            algo_label(p.id.algo),
            p.id.policy,
            format_stat(&p.test),
            format_stat(&g.test),
            g.id.features.label(),
            g.test.mean - p.test.mean,
            seeds(p),
            seeds(g)
        );
    }
    s.push('\n');
}

/// Ensembles of this dataset's models, against their members alone.
fn ensembles<'a>(s: &mut String, es: impl Iterator<Item = &'a EnsembleResult>) {
    let es: Vec<&EnsembleResult> = es.collect();
    if es.is_empty() {
        return;
    }
    let _ = writeln!(
        s,
        "### Ensembles (beyond the paper)\n\nThe models of the runs above, deciding each \
         transition together by the mean of their log-probabilities (`eval --model A --model B \
         ...`). *members alone*: the mean test UAS of the same models one by one.\n"
    );
    let _ = writeln!(
        s,
        "| ensemble | models | test UAS | members alone | gain | validation UAS |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for e in es {
        let _ = writeln!(
            s,
            "| {} | {} | {:.3} | {:.3} | {:+.3} | {:.3} |",
            e.name,
            e.members,
            e.test,
            e.members_test,
            e.test - e.members_test,
            e.validation
        );
    }
    s.push('\n');
}

/// Each row's 95% interval over resampled test splits, and how often it reaches the paper.
fn sampling(s: &mut String, ds: &[&Row], draws: &[RowDraws]) {
    let with: Vec<(&Row, &RowDraws)> = ds
        .iter()
        .filter_map(|r| draws.iter().find(|d| d.of(r)).map(|d| (*r, d)))
        .collect();
    let Some((_, first)) = with.first() else {
        return;
    };
    let _ = writeln!(s, "### How much the test split decides\n");
    let _ = writeln!(
        s,
        "The {} test expressions resampled with replacement, {DRAWS} times (seed {SEED}, the \
         same draws for every row); per draw, the mean over the row's seeds of the test UAS of \
         their chosen policies (`evals/*.test.json`). *95% interval*: the central 95% of the \
         draws; *draws ≥ paper*: the share of draws at or above the paper's number.\n",
        first.expressions
    );
    let _ = writeln!(
        s,
        "| algorithm | policy | features | test UAS | 95% interval | paper | draws ≥ paper |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|");
    for (r, d) in with {
        let (lo, hi) = d.interval(0.95);
        let (paper, share) = match r.paper {
            Some(p) => (
                format!("{p:.3}"),
                format!("{:.1}%", 100.0 * d.share_at_least(p)),
            ),
            None => ("–".into(), "–".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.3} | {lo:.3} – {hi:.3} | {paper} | {share} |",
            algo_label(r.id.algo),
            r.id.policy,
            r.id.features.label(),
            r.test.mean
        );
    }
    s.push('\n');
}

/// Head accuracy per gold relation, and how much of the error the recognizer explains.
fn wrong_heads(s: &mut String, ds: &[&Row], breakdowns: &[RowBreakdown]) {
    let with: Vec<(&Row, &RowBreakdown)> = ds
        .iter()
        .filter_map(|r| breakdowns.iter().find(|b| b.of(r)).map(|b| (*r, b)))
        .collect();
    if with.is_empty() {
        return;
    }
    // Relations in order of how many symbols carry them (the first row's counts; every row
    // scores the same test symbols).
    let mut relations: Vec<(&str, usize)> = with[0]
        .1
        .breakdown
        .per_relation
        .iter()
        .map(|(k, h)| (k.as_str(), h.symbols))
        .collect();
    relations.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(b.0)));
    let seeds = with[0].0.seeds.len().max(1);
    let _ = writeln!(s, "### Where the heads go wrong (test split)\n");
    let _ = writeln!(
        s,
        "Head accuracy per gold relation (symbols per seed in brackets), over the row's seeds \
         (`evals/*.test.json`). For rows that read a recognizer's posteriors: its symbol \
         accuracy, head accuracy where it was right and where it was wrong, and the share of \
         the wrong heads that are at misrecognized symbols (the rest a perfect recognizer \
         would not obviously mend).\n"
    );
    let mut head = "| algorithm | policy | features |".to_string();
    for (k, n) in &relations {
        let _ = write!(head, " {k} ({}) |", n / seeds);
    }
    head.push_str(
        " recognizer accuracy | heads where right / wrong | wrong heads at misrecognized |",
    );
    let _ = writeln!(s, "{head}");
    let _ = writeln!(
        s,
        "|---|---|---|{}---|---|---|",
        "---|".repeat(relations.len())
    );
    for (r, b) in with {
        let mut line = format!(
            "| {} | {} | {} |",
            algo_label(r.id.algo),
            r.id.policy,
            r.id.features.label()
        );
        for (k, _) in &relations {
            match b.breakdown.per_relation.get(*k) {
                Some(h) => {
                    let _ = write!(line, " {:.3} |", h.uas());
                }
                None => line.push_str(" – |"),
            }
        }
        match b.breakdown.recognition {
            Some(r) => {
                let _ = write!(
                    line,
                    " {:.3} | {:.3} / {:.3} | {:.0}% |",
                    r.accuracy(),
                    r.recognized.uas(),
                    r.misrecognized.uas(),
                    100.0 * r.wrong_at_misrecognized()
                );
            }
            None => line.push_str(" – | – | – |"),
        }
        let _ = writeln!(s, "{line}");
    }
    s.push('\n');
}

/// Whether our rows keep the paper's order, per feature set.
fn ordering(s: &mut String, ds: &[&Row], draws: &[RowDraws], claims: &[Claim], title: &str) {
    let mut lines = Vec::new();
    let mut inputs: Vec<Inputs> = Vec::new();
    for r in ds {
        if !inputs.contains(&r.id.features) {
            inputs.push(r.id.features);
        }
    }
    inputs.sort_by_key(|i| i.rank());
    for features in inputs {
        let find = |(algo, policy): (crate::imitation::Algo, &str)| {
            ds.iter()
                .find(|r| r.id.algo == algo && r.id.policy == policy && r.id.features == features)
        };
        for &(hi, lo) in claims {
            let (Some(h), Some(l)) = (find(hi), find(lo)) else {
                continue;
            };
            let d = h.test.mean - l.test.mean;
            // Test sets are small (tens of expressions): exact ties happen.
            let verdict = if d > 0.0 {
                format!("holds by {d:.3}")
            } else if d == 0.0 {
                "**does not hold**: a tie".to_string()
            } else {
                format!("**does not hold**: short by {:.3}", -d)
            };
            let share = match (
                draws.iter().find(|d| d.of(h)),
                draws.iter().find(|d| d.of(l)),
            ) {
                (Some(a), Some(b)) => format!(
                    "; holds in {:.1}% of the resampled test splits",
                    100.0 * a.share_above(b)
                ),
                _ => String::new(),
            };
            lines.push(format!(
                "- {} {} > {} {} ({}): {:.3} vs {:.3}, {verdict}{share}",
                algo_label(h.id.algo),
                h.id.policy,
                algo_label(l.id.algo),
                l.id.policy,
                features.label(),
                h.test.mean,
                l.test.mean
            ));
        }
    }
    if lines.is_empty() {
        return;
    }
    let _ = writeln!(s, "### {title}\n");
    for l in lines {
        let _ = writeln!(s, "{l}");
    }
    s.push('\n');
}

/// The CSV header of `table1.csv`.
pub const TABLE_COLUMNS: [&str; 19] = [
    "dataset",
    "algo",
    "policy",
    "features",
    "runs",
    "seeds",
    "test_mean",
    "test_std",
    "validation_mean",
    "validation_std",
    "train_mean",
    "train_std",
    "paper_test",
    "iterations",
    "best_iterations",
    "seconds_mean",
    "seconds_total",
    "label",
    "settings",
];

/// One line per row; seeds, iterations and best iterations joined by `;`; an empty std for a
/// single seed, an empty paper value where the paper has none; `settings` as the markdown's
/// (`key = value` joined by `; `, empty for the defaults).
pub fn csv(rows: &[Row]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    let err = |e: csv::Error| Error::invalid(format!("table1.csv: {e}"));
    w.write_record(TABLE_COLUMNS).map_err(err)?;
    let join = |v: Vec<String>| v.join(";");
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| x.to_string());
    for r in rows {
        w.write_record([
            r.id.dataset.clone(),
            r.id.algo.name().to_string(),
            r.id.policy.clone(),
            r.id.features.name(),
            r.seeds.len().to_string(),
            join(r.seeds.iter().map(|s| s.to_string()).collect()),
            r.test.mean.to_string(),
            opt(r.test.std),
            r.validation.mean.to_string(),
            opt(r.validation.std),
            r.train.mean.to_string(),
            opt(r.train.std),
            opt(r.paper),
            join(r.iterations.iter().map(|s| s.to_string()).collect()),
            join(r.best_iterations.iter().map(|s| s.to_string()).collect()),
            r.seconds_mean.to_string(),
            r.seconds_total.to_string(),
            algo_label(r.id.algo).to_string(),
            match &r.settings {
                RowSettings::Same(kv) => describe(kv, "; "),
                RowSettings::Differ(keys) => format!("seeds differ: {}", keys.join("; ")),
                RowSettings::Unrecorded => "unrecorded".into(),
            },
        ])
        .map_err(err)?;
    }
    w.into_inner()
        .map_err(|e| Error::invalid(format!("table1.csv: {e}")))
}
