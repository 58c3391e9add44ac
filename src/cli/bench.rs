//! `aggrevated bench`: speed measurements. `bench envs` times the control environments,
//! `bench nn` the neural core (passes, score vectors, natural-gradient solves).

use crate::bench::nn::{self as nn_bench, BenchConfig};
use crate::control::{self, EnvId, EnvVisitor};
use crate::{Error, Result};
use clap::Subcommand;

#[derive(Subcommand, Debug)]
pub enum BenchCommand {
    /// Environment steps per second for each control environment (uniformly random actions,
    /// resets included); the median of several repeats.
    Envs {
        /// Steps per repeat (whole episodes, so slightly more).
        #[arg(long, default_value_t = 20_000)]
        steps: usize,
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        /// Only these environments (repeatable); all five by default.
        #[arg(long = "env")]
        envs: Vec<String>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print one JSON object: env name -> steps per second.
        #[arg(long)]
        json: bool,
    },
    /// The neural core: seq2seq and MLP passes, K score vectors, natural-gradient solves, one
    /// training iteration.
    Nn {
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Timed repetitions per figure (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Tiny sizes, for checking that the benchmark runs.
        #[arg(long)]
        smoke: bool,
    },
}

struct Time {
    steps: usize,
    seed: u64,
}

impl EnvVisitor<Result<f64>> for Time {
    fn visit<E: control::Env>(self, mut env: E) -> Result<f64> {
        control::steps_per_second(&mut env, self.steps, self.seed)
    }
}

pub fn run(cmd: BenchCommand) -> Result<()> {
    match cmd {
        BenchCommand::Nn {
            json,
            repeats,
            smoke,
        } => {
            let mut cfg = if smoke {
                BenchConfig::smoke()
            } else {
                BenchConfig::default()
            };
            cfg.repeats = repeats;
            let r = nn_bench::run(&cfg)?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string(&r).map_err(|e| Error::invalid(e.to_string()))?
                );
            } else {
                print!("{}", r.text());
            }
            Ok(())
        }
        BenchCommand::Envs {
            steps,
            repeats,
            envs,
            seed,
            json,
        } => {
            if repeats == 0 {
                return Err(Error::invalid("--repeats must be at least 1"));
            }
            let ids: Vec<EnvId> = if envs.is_empty() {
                EnvId::ALL.to_vec()
            } else {
                envs.iter().map(|e| e.parse()).collect::<Result<_>>()?
            };
            let mut results = serde_json::Map::new();
            for id in ids {
                let mut rates = (0..repeats)
                    .map(|r| {
                        control::with_env(
                            id,
                            Time {
                                steps,
                                seed: seed + r as u64,
                            },
                        )
                    })
                    .collect::<Result<Vec<f64>>>()?;
                rates.sort_by(f64::total_cmp);
                let median = rates[rates.len() / 2];
                if !json {
                    println!("{:<15} {:>12.0} steps/s", id.name(), median);
                }
                results.insert(id.name().to_string(), median.into());
            }
            if json {
                println!("{}", serde_json::Value::Object(results));
            }
            Ok(())
        }
    }
}
