//! The `aggrevated` command line: one module per subcommand; `main.rs` only dispatches.

/// `print!` that returns an error instead of panicking when standard output fails (a full
/// disk, `> /dev/full`); the enclosing function returns [`crate::Result`].
macro_rules! out {
    ($($arg:tt)*) => {
        $crate::cli::write_stdout(format_args!($($arg)*))?
    };
}

/// `println!` as [`out!`] does it.
macro_rules! outln {
    () => {
        $crate::cli::write_stdout(format_args!("\n"))?
    };
    ($($arg:tt)*) => {
        $crate::cli::write_stdout(format_args!("{}\n", format_args!($($arg)*)))?
    };
}

pub mod bench;
pub mod control;
pub mod cv;

use clap::{Parser, Subcommand};
use std::io::Write;

/// Writes to standard output; a failure is an error naming it. A closed pipe ends the process
/// before this sees it (`process::end_quietly_on_closed_pipe`).
pub fn write_stdout(args: std::fmt::Arguments<'_>) -> crate::Result<()> {
    std::io::stdout()
        .lock()
        .write_fmt(args)
        .map_err(|e| crate::Error::invalid(format!("standard output: {e}")))
}

pub mod data;
pub mod eval;
pub mod fuzz;
pub mod oracle_check;
pub mod parse;
pub mod report;
pub mod theory;
pub mod train;
pub mod train_treebank;

#[derive(Parser, Debug)]
#[command(
    name = "aggrevated",
    version,
    about = "Imitation learning for structured prediction (AggreVaTeD)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Replay the static and dynamic arc-eager oracles on a CoNLL-U file and time cost queries.
    OracleCheck(oracle_check::Args),
    /// Attachment scores: predicted CoNLL-U against gold, or a trained parser on a dataset.
    Eval(eval::Args),
    /// Train a parser for handwritten algebra (AggreVaTeD and the paper's baselines).
    Train(train::Args),
    /// Parse prepared datasets or segmented InkML files with a trained parser into CoNLL-U.
    Parse(parse::Args),
    /// Cross-validation by writer: one parser per fold, every expression tested once.
    Cv {
        #[command(subcommand)]
        cmd: cv::CvCommand,
    },
    /// Table 1 (markdown, CSV) and Figure 3 (PNG) from the logs and summaries of training runs;
    /// `report figure2`: Figure 2 (PNG, CSV, markdown) from control runs.
    Report(report::Args),
    /// Handwritten algebra data: import CROHME, generate synthetic handwriting, inspect, export.
    Data(data::DataArgs),
    /// Control environments: CartPole, Acrobot, Acrobot-POMDP, Hopper, Walker.
    Control {
        #[command(subcommand)]
        cmd: control::ControlCommand,
    },
    /// The fuzz harness: mutated inputs of every file format read, counted by outcome.
    Fuzz(fuzz::Args),
    /// The paper's Section 5 on tabular MDPs: `theory gap` measures the regret of imitation
    /// against RL on the tree MDP; `theory api` the approximate-policy-improvement family.
    Theory {
        #[command(subcommand)]
        cmd: theory::TheoryCommand,
    },
    /// Speed benchmarks.
    Bench {
        #[command(subcommand)]
        cmd: bench::BenchCommand,
    },
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> crate::Result<()> {
    match cli.command {
        Command::OracleCheck(a) => oracle_check::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Train(a) => train::run(a),
        Command::Parse(a) => parse::run(a),
        Command::Cv { cmd } => cv::run(cmd),
        Command::Report(a) => report::run(a),
        Command::Data(a) => data::run(a),
        Command::Control { cmd } => control::run(cmd),
        Command::Bench { cmd } => bench::run(cmd),
        Command::Fuzz(a) => fuzz::run(a),
        Command::Theory { cmd } => theory::run(cmd),
    }
}
