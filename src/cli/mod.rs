//! The `aggrevated` command line: one module per subcommand; `main.rs` only dispatches.

pub mod bench;
pub mod control;

use clap::{Parser, Subcommand};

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
    /// Control environments: CartPole, Acrobot, Acrobot-POMDP, Hopper, Walker.
    Control {
        #[command(subcommand)]
        cmd: control::ControlCommand,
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
        Command::Control { cmd } => control::run(cmd),
        Command::Bench { cmd } => bench::run(cmd),
    }
}
