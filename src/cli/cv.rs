//! `aggrevated cv`: cross-validation by writer (`cv run`), and the comparison of
//! cross-validations on the same folds (`cv compare`).

use super::train::{config, RunArgs};
use crate::algebra::crossval::{
    cross_validate, fold_path, fold_seconds, CrossValidation, FoldPlan,
};
use crate::algebra::dataset::Dataset;
use crate::error::{Error, Result};
use crate::report::crossval::{compare_default, CvRow};
use std::path::PathBuf;

#[derive(clap::Subcommand, Debug)]
pub enum CvCommand {
    /// Train one parser per writer fold (test on the fold, select on the next, train on the
    /// rest) and pool every expression's heads; writes `OUT/cv.json` and each fold's model,
    /// log and result. Rerun with the same arguments to continue after an interruption.
    Run(RunCvArgs),
    /// Compare cross-validations on the same folds: each ROW is `[name=]DIR[,DIR...]`, one
    /// directory per seed; the first row is the reference.
    Compare(CompareArgs),
}

#[derive(clap::Args, Debug)]
pub struct RunCvArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Writer folds.
    #[arg(long, default_value_t = 10)]
    pub folds: usize,
    /// Seed of the writer-to-fold assignment: keep it to compare runs.
    #[arg(long, default_value_t = 2017)]
    pub fold_seed: u64,
    /// Folds trained at once, each with `--threads` rollout threads.
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Cache the folds' recognizers here (shared by runs that differ only in the parser);
    /// default: beside each fold's model.
    #[arg(long)]
    pub recognizers: Option<PathBuf>,
    /// Directory for the folds' files and `cv.json`.
    #[arg(long)]
    pub out: PathBuf,
    /// Print `cv.json` at the end instead of the summary.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Args, Debug)]
pub struct CompareArgs {
    /// `[name=]DIR[,DIR...]`: a configuration's cross-validation directories, one per seed.
    #[arg(required = true)]
    pub rows: Vec<String>,
    /// Also give each row's share of draws at or above this UAS (the paper's, say).
    #[arg(long)]
    pub target: Option<f64>,
}

pub fn run(cmd: CvCommand) -> Result<()> {
    match cmd {
        CvCommand::Run(a) => run_cv(a),
        CvCommand::Compare(a) => compare_cv(a),
    }
}

fn run_cv(args: RunCvArgs) -> Result<()> {
    let (cfg, source) = config(&args.run)?;
    let cfg = cfg.check_in(&source)?;
    if args.jobs == 0 {
        return Err(Error::invalid("--jobs must be at least 1"));
    }
    let ds = Dataset::open(&args.run.data)?;
    let plan = FoldPlan {
        folds: args.folds,
        fold_seed: args.fold_seed,
        jobs: args.jobs,
    };
    let quiet = args.json;
    let cv = cross_validate(
        &ds,
        &cfg,
        args.run.features,
        args.run.appearance,
        &plan,
        &args.out,
        args.recognizers.as_deref(),
        |f| {
            if !quiet {
                eprintln!(
                    "fold {}: {} expressions by {} writers: test UAS {:.4} (validation {:.4}, iteration {}, {}) -> {}",
                    f.fold,
                    f.test_expressions,
                    f.test_writers,
                    f.test,
                    f.validation,
                    f.best_iteration,
                    match fold_seconds(&args.out, f.fold) {
                        Ok(Some(s)) => format!("{s:.0} s"),
                        _ => "time unknown".to_string(),
                    },
                    fold_path(&args.out, f.fold, "model").display()
                );
            }
        },
    )?;
    if args.json {
        outln!(
            "{}",
            serde_json::to_string(&cv).map_err(|e| Error::invalid(e.to_string()))?
        );
    } else {
        outln!(
            "{} {} ({}) on {}, seed {}: {}-fold writer cross-validation, {} symbols: UAS {:.4} (mean validation {:.4}) -> {}",
            cv.algo,
            cv.policy,
            cv.inputs,
            cv.dataset,
            cv.seed,
            cv.folds,
            cv.symbols,
            cv.uas,
            cv.validation,
            args.out.join("cv.json").display()
        );
    }
    Ok(())
}

fn compare_cv(args: CompareArgs) -> Result<()> {
    let rows = args
        .rows
        .iter()
        .map(|spec| {
            let (name, dirs) = match spec.split_once('=') {
                Some((n, d)) => (n.to_string(), d),
                None => (spec.clone(), spec.as_str()),
            };
            let runs = dirs
                .split(',')
                .filter(|d| !d.is_empty())
                .map(|d| CrossValidation::load(&PathBuf::from(d).join("cv.json")))
                .collect::<Result<Vec<_>>>()?;
            Ok(CvRow { name, runs })
        })
        .collect::<Result<Vec<_>>>()?;
    out!("{}", compare_default(&rows, args.target)?.markdown());
    Ok(())
}
