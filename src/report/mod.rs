//! Experiment reports: Table 1 (markdown and CSV, with the paper's numbers, the features
//! ablation and the paper's row order) and Figure 3 (PNG) from the logs and summaries that
//! `train` writes, one pair per run; and Figure 2 (control tasks) from `train --env` runs
//! ([`figure2`]).
//!
//! Input: a folder with one subfolder per dataset holding `<algo>-<policy>-<features>-s<seed>.csv`
//! (the `train` log) and `.json` (the `train --json` summary) per run ([`runs`]), and
//! optionally an `ensembles` folder of `eval --json` outputs ([`ensembles`]) and an `evals`
//! folder of each run's test evaluation ([`uncertainty`], [`errors`]).

pub mod aggregate;
pub mod crossval;
pub mod ensembles;
pub mod errors;
pub mod figure;
pub mod figure2;
pub mod paper;
pub mod runs;
pub mod settings;
pub mod summary;
pub mod table;
pub mod uncertainty;

use crate::error::Result;
use runs::Inputs;
use std::path::PathBuf;

/// What to report and where.
#[derive(Clone, Debug)]
pub struct ReportOptions {
    pub runs: PathBuf,
    pub out: PathBuf,
    /// Figure 3's policy and feature set.
    pub figure_policy: String,
    pub figure_features: Inputs,
    /// Wall time of the experiment script, printed in the table when given.
    pub wall_seconds: Option<f64>,
}

/// What [`write_report`] wrote.
#[derive(Clone, Debug)]
pub struct ReportFiles {
    pub runs: usize,
    pub rows: usize,
    pub files: Vec<PathBuf>,
}

/// Reads every run, writes `table1.md`, `table1.csv`, `figure3.png` and `figure3.csv` into
/// `out`. The tables are written before the figure, so they survive a figure error.
pub fn write_report(o: &ReportOptions) -> Result<ReportFiles> {
    let all = runs::discover(&o.runs)?;
    let rows = aggregate::rows(&all);
    let scores = all
        .iter()
        .map(uncertainty::read_scores)
        .collect::<Result<Vec<_>>>()?;
    let draws =
        uncertainty::row_draws(&rows, &all, &scores, uncertainty::DRAWS, uncertainty::SEED)?;
    let found = all
        .iter()
        .map(errors::read_breakdown)
        .collect::<Result<Vec<_>>>()?;
    let breakdowns = errors::row_breakdowns(&rows, &all, &found);
    std::fs::create_dir_all(&o.out).map_err(|e| crate::Error::io(&o.out, e))?;
    let notes = table::TableNotes {
        runs: o.runs.display().to_string(),
        wall_seconds: o.wall_seconds,
        ensembles: ensembles::discover(&o.runs)?,
        draws,
        breakdowns,
    };
    let mut files = Vec::new();
    let mut put = |name: &str, bytes: &[u8]| -> Result<()> {
        let p = o.out.join(name);
        crate::io::write_atomic(&p, bytes)?;
        files.push(p);
        Ok(())
    };
    put("table1.md", table::markdown(&rows, &notes).as_bytes())?;
    put("table1.csv", &table::csv(&rows)?)?;
    let panels = figure::panels(&all, &o.figure_policy, o.figure_features);
    put("figure3.csv", &figure::csv(&panels))?;
    let png = figure::render_png(&panels, &o.figure_policy, o.figure_features)?;
    put("figure3.png", &png)?;
    Ok(ReportFiles {
        runs: all.len(),
        rows: rows.len(),
        files,
    })
}
