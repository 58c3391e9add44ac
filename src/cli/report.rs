//! `aggrevated report`: Table 1 and Figure 3 from a folder of training runs.

use crate::error::{Error, Result};
use crate::report::runs::Inputs;
use crate::report::{write_report, ReportOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A folder with one subfolder per dataset, each holding `<algo>-<policy>-<features>-s<seed>.csv`
    /// (the `train` log) and `.json` (the `train --json` summary) for every run.
    #[arg(long)]
    pub runs: PathBuf,
    /// Where `table1.md`, `table1.csv`, `figure3.png` and `figure3.csv` go.
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Policy of the Figure 3 curves.
    #[arg(long, default_value = "seq2seq")]
    pub figure_policy: String,
    /// Inputs of the Figure 3 curves, as run names spell them: `paper`, `geometry`, `tree`,
    /// optionally with `+posterior`, `+both` or `+gold`.
    #[arg(long, default_value = "geometry+posterior")]
    pub figure_features: String,
    /// Wall time of the experiment script, printed under the table.
    #[arg(long)]
    pub wall_seconds: Option<f64>,
}

pub fn run(args: Args) -> Result<()> {
    if !crate::report::runs::POLICIES.contains(&args.figure_policy.as_str()) {
        return Err(Error::invalid(format!(
            "--figure-policy {:?}: expected one of {}",
            args.figure_policy,
            crate::report::runs::POLICIES.join(", ")
        )));
    }
    if let Some(w) = args.wall_seconds {
        if !(w.is_finite() && w >= 0.0) {
            return Err(Error::invalid(format!("--wall-seconds {w}: not a time")));
        }
    }
    let figure_features = Inputs::parse(&args.figure_features).ok_or_else(|| {
        Error::invalid(format!(
            "--figure-features {:?}: expected paper, geometry or tree, optionally +posterior, +both or +gold",
            args.figure_features
        ))
    })?;
    let done = write_report(&ReportOptions {
        runs: args.runs,
        out: args.out,
        figure_policy: args.figure_policy,
        figure_features,
        wall_seconds: args.wall_seconds,
    })?;
    let files: Vec<String> = done.files.iter().map(|p| p.display().to_string()).collect();
    outln!(
        "{} runs, {} rows -> {}",
        done.runs,
        done.rows,
        files.join(", ")
    );
    Ok(())
}
