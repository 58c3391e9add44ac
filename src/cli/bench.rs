//! `aggrevated bench`: speed measurements. `bench envs` times the control environments,
//! `bench nn` the neural core (passes, score vectors, natural-gradient solves), `bench algebra`
//! rendering, HoG and loading, `bench baselines` the symbol-recognition baselines, `bench
//! reference` our side of the comparison with PyTorch (`scripts/bench_reference.sh`), `bench
//! parse` parsing a dataset end to end.

use crate::bench::nn::{self as nn_bench, BenchConfig};
use crate::bench::reference::{self, ReferenceConfig};
use crate::control::EnvId;
use crate::{Error, Result};
use clap::Subcommand;
use std::path::{Path, PathBuf};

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
    /// Rasterisation and HoG per symbol of the synthetic writer, and loading prepared datasets
    /// (default: the shipped synthetic set).
    Algebra {
        /// Prepared dataset directories to time loading.
        dirs: Vec<PathBuf>,
        #[arg(long, default_value_t = 5)]
        repeats: usize,
    },
    /// Symbol-recognition baselines on prepared datasets' test splits from HoG alone (nearest
    /// centroid, 1-NN, logistic regression; default: the shipped synthetic set).
    Baselines {
        /// Prepared dataset directories.
        dirs: Vec<PathBuf>,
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
    /// Our side of `scripts/bench_reference.sh`: writes a fixed batch at the paper's sizes and
    /// what our seq2seq and MLP[1000] policies compute on it into DIR (for the PyTorch
    /// reference to check and time), then times our regular and natural iterations on it.
    Reference {
        /// Directory for the fixture (created if missing).
        #[arg(long)]
        out: PathBuf,
        /// Print one JSON object instead of a table.
        #[arg(long)]
        json: bool,
        /// Timed repetitions per figure (the median is reported).
        #[arg(long, default_value_t = 5)]
        repeats: usize,
        /// Tiny sizes, for checking the benchmark and the reference's agreement.
        #[arg(long)]
        smoke: bool,
    },
    /// Parsing end to end (loading, recognition, decoding, CoNLL-U to memory) of every
    /// expression of a dataset: lockstep batches against each expression alone, checked equal.
    Parse {
        /// A trained parser; repeat it for an ensemble.
        #[arg(long, required = true)]
        model: Vec<PathBuf>,
        /// A prepared dataset directory (or `synthetic`); for a treebank parser, a CoNLL-U
        /// file or a treebank directory (its test file).
        #[arg(long, default_value = "synthetic")]
        data: String,
        #[arg(long, default_value_t = 3)]
        repeats: usize,
        #[arg(long, default_value_t = crate::cli::parse::DEFAULT_BATCH as usize)]
        batch: usize,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        #[arg(long)]
        json: bool,
    },
}

/// `dirs`, or the shipped synthetic set.
fn datasets(dirs: &[PathBuf]) -> Vec<&Path> {
    if dirs.is_empty() {
        vec![Path::new("data/synthetic")]
    } else {
        dirs.iter().map(PathBuf::as_path).collect()
    }
}

/// Prints a report as one JSON object, or as its text.
fn emit<R: serde::Serialize>(json: bool, r: &R, text: impl FnOnce() -> String) -> Result<()> {
    if json {
        let j = serde_json::to_string(r).map_err(|e| Error::invalid(e.to_string()))?;
        outln!("{j}");
    } else {
        out!("{}", text());
    }
    Ok(())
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
            emit(json, &r, || r.text())
        }
        BenchCommand::Reference {
            out,
            json,
            repeats,
            smoke,
        } => {
            let mut cfg = if smoke {
                ReferenceConfig::smoke()
            } else {
                ReferenceConfig::default()
            };
            cfg.repeats = repeats;
            let r = reference::run(&cfg, &out)?;
            emit(json, &r, || r.text())
        }
        BenchCommand::Parse {
            model,
            data,
            repeats,
            batch,
            threads,
            json,
        } => {
            if let [m] = model.as_slice() {
                if crate::nn::Model::load(m)?.header.task == crate::treebank::TREEBANK_TASK {
                    let cfg = crate::bench::treebank::TreebankBenchConfig {
                        model: m.clone(),
                        data: data.into(),
                        repeats,
                        batch,
                        threads,
                    };
                    let r = crate::bench::treebank::run(&cfg)?;
                    return emit(json, &r, || r.text());
                }
            }
            let cfg = crate::bench::parse::ParseBenchConfig {
                models: model,
                data,
                repeats,
                batch,
                threads,
            };
            let r = crate::bench::parse::run(&cfg)?;
            emit(json, &r, || r.text())
        }
        BenchCommand::Algebra { dirs, repeats } => {
            for line in crate::bench::algebra::timing(&datasets(&dirs), repeats)? {
                outln!("{line}");
            }
            Ok(())
        }
        BenchCommand::Baselines { dirs } => {
            for line in crate::bench::algebra::baselines(&datasets(&dirs))? {
                outln!("{line}");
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
            let ids: Vec<EnvId> = if envs.is_empty() {
                EnvId::ALL.to_vec()
            } else {
                envs.iter().map(|e| e.parse()).collect::<Result<_>>()?
            };
            let mut results = serde_json::Map::new();
            for (id, median) in crate::bench::envs::run(&ids, steps, repeats, seed)? {
                if !json {
                    outln!("{:<15} {:>12.0} steps/s", id.name(), median);
                }
                results.insert(id.name().to_string(), median.into());
            }
            if json {
                outln!("{}", serde_json::Value::Object(results));
            }
            Ok(())
        }
    }
}
