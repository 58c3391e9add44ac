//! The `aggrevated` command line: one module per subcommand; `main.rs` only dispatches.

use clap::{Parser, Subcommand};

pub mod bench;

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
    /// Speed benchmarks (`bench nn`).
    Bench(bench::BenchArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> crate::Result<()> {
    match cli.command {
        Command::Bench(a) => bench::run(a),
    }
}
