//! `aggrevated bench`: speed benchmarks.

use clap::{Args, ValueEnum};

use crate::nn::bench::{self, BenchConfig};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BenchTarget {
    /// The neural core: seq2seq and MLP passes, score vectors, natural-gradient solves.
    Nn,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// What to benchmark.
    pub target: BenchTarget,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Timed repetitions per figure (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Tiny sizes, for checking that the benchmark runs.
    #[arg(long)]
    pub smoke: bool,
}

pub fn run(args: BenchArgs) -> crate::Result<()> {
    match args.target {
        BenchTarget::Nn => {
            let mut cfg = if args.smoke {
                BenchConfig::smoke()
            } else {
                BenchConfig::default()
            };
            cfg.repeats = args.repeats;
            let r = bench::run(&cfg)?;
            if args.json {
                println!(
                    "{}",
                    serde_json::to_string(&r).map_err(|e| crate::Error::invalid(e.to_string()))?
                );
            } else {
                print!("{}", r.text());
            }
            Ok(())
        }
    }
}
