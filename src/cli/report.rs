//! `aggrevated report`: Table 1 and Figure 3 from a folder of training runs; `report figure2`:
//! Figure 2 from a folder of control runs.

use crate::error::{Error, Result};
use crate::report::runs::Inputs;
use crate::report::{write_report, ReportOptions};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct Args {
    #[command(subcommand)]
    pub figure: Option<ReportCommand>,
    /// A folder with one subfolder per dataset, each holding `<algo>-<policy>-<features>-s<seed>.csv`
    /// (the `train` log) and `.json` (the `train --json` summary) for every run.
    #[arg(long, required = true)]
    pub runs: Option<PathBuf>,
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

#[derive(clap::Subcommand, Debug)]
pub enum ReportCommand {
    /// Figure 2 (control tasks: return against episodes, with the expert's) and its table.
    Figure2(Figure2Args),
}

#[derive(clap::Args, Debug)]
pub struct Figure2Args {
    /// A folder of control runs: `<env>/<algo>/seed<N>/run.csv` (the `train --env` log) and
    /// `run.json` (its `--json` line), optionally `<env>/expert.json`.
    #[arg(long)]
    pub runs: PathBuf,
    /// Where `figure2.png`, `figure2.csv` and `figure2.md` go.
    #[arg(long, default_value = "results/figure2")]
    pub out: PathBuf,
    /// Wall time of the experiment script, printed under the table.
    #[arg(long)]
    pub wall_seconds: Option<f64>,
}

fn check_wall(w: Option<f64>) -> Result<()> {
    match w {
        Some(w) if !(w.is_finite() && w >= 0.0) => {
            Err(Error::invalid(format!("--wall-seconds {w}: not a time")))
        }
        _ => Ok(()),
    }
}

pub fn run(args: Args) -> Result<()> {
    if let Some(ReportCommand::Figure2(a)) = args.figure {
        return figure2(a);
    }
    let runs = args
        .runs
        .ok_or_else(|| Error::invalid("report: --runs DIR is required"))?;
    if !crate::report::runs::POLICIES.contains(&args.figure_policy.as_str()) {
        return Err(Error::invalid(format!(
            "--figure-policy {:?}: expected one of {}",
            args.figure_policy,
            crate::report::runs::POLICIES.join(", ")
        )));
    }
    check_wall(args.wall_seconds)?;
    let figure_features = Inputs::parse(&args.figure_features).ok_or_else(|| {
        Error::invalid(format!(
            "--figure-features {:?}: expected paper, geometry or tree, optionally +posterior, +both or +gold",
            args.figure_features
        ))
    })?;
    let done = write_report(&ReportOptions {
        runs,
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

fn figure2(a: Figure2Args) -> Result<()> {
    check_wall(a.wall_seconds)?;
    let done = crate::report::figure2::write_figure2(&a.runs, &a.out, a.wall_seconds)?;
    let files: Vec<String> = done.files.iter().map(|p| p.display().to_string()).collect();
    outln!(
        "{} runs, {} environment{} -> {}",
        done.runs,
        done.envs,
        if done.envs == 1 { "" } else { "s" },
        files.join(", ")
    );
    Ok(())
}
