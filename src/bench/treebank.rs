//! Treebank parsing throughput (`aggrevated bench parse` with a treebank parser): the model
//! and a CoNLL-U file loaded, every sentence parsed, the parses written as CoNLL-U to memory.
//! Lockstep batches and each sentence alone run side by side and must write the same bytes.
//! The figures are those of the repeat with the median total; the peak resident memory is the
//! process's over the whole benchmark.

use super::parse::{cpu_seconds, first_difference};
use crate::error::{Error, Result};
use crate::parsing::conllu;
use crate::treebank::{TreebankFiles, TreebankModel};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to time.
#[derive(Clone, Debug)]
pub struct TreebankBenchConfig {
    pub model: PathBuf,
    /// A CoNLL-U file, or a treebank directory (its test file is parsed).
    pub data: PathBuf,
    pub repeats: usize,
    pub batch: usize,
    pub threads: usize,
}

/// Seconds of one path: loading (model and file), parsing, writing; and its CPU seconds.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct TreebankPhases {
    pub load: f64,
    pub parse: f64,
    pub write: f64,
    pub cpu: Option<f64>,
}

impl TreebankPhases {
    pub fn total(&self) -> f64 {
        self.load + self.parse + self.write
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct TreebankBenchReport {
    pub data: String,
    pub model: String,
    pub sentences: usize,
    pub words: usize,
    pub threads: usize,
    pub batch: usize,
    pub repeats: usize,
    pub seconds: f64,
    pub seconds_single: f64,
    pub words_per_second: f64,
    pub words_per_second_single: f64,
    pub phases: TreebankPhases,
    pub phases_single: TreebankPhases,
    /// Peak resident memory of the process, MiB (`None` where unknown).
    pub peak_memory_mib: Option<f64>,
    pub identical: bool,
}

/// The file a benchmark parses: `data` itself, or a treebank directory's test file.
fn input(data: &Path) -> Result<PathBuf> {
    if data.is_dir() {
        Ok(TreebankFiles::find(data)?.test)
    } else {
        Ok(data.to_path_buf())
    }
}

fn one_run(
    cfg: &TreebankBenchConfig,
    file: &Path,
    batch: usize,
) -> Result<(TreebankPhases, String, usize, usize)> {
    let cpu_before = cpu_seconds();
    let t0 = Instant::now();
    let (model, sentences) = rayon::join(
        || TreebankModel::load(&cfg.model),
        || conllu::read_file(file),
    );
    let (model, sentences) = (model?, sentences?);
    let t1 = Instant::now();
    let parsed = model.parse(&sentences, &file.display().to_string(), batch)?;
    let t2 = Instant::now();
    let text = conllu::to_string(&parsed);
    let t3 = Instant::now();
    let cpu = cpu_before.zip(cpu_seconds()).map(|(a, b)| b - a);
    let words = parsed.iter().map(|s| s.len()).sum();
    let phases = TreebankPhases {
        load: (t1 - t0).as_secs_f64(),
        parse: (t2 - t1).as_secs_f64(),
        write: (t3 - t2).as_secs_f64(),
        cpu,
    };
    Ok((phases, text, parsed.len(), words))
}

fn median(mut runs: Vec<TreebankPhases>) -> TreebankPhases {
    runs.sort_by(|a, b| a.total().total_cmp(&b.total()));
    runs[runs.len() / 2]
}

/// Peak resident memory of this process so far, MiB.
fn peak_memory_mib() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: getrusage writes the struct it is given and reads nothing else.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } == 0 {
            // Linux reports kibibytes.
            return Some(u.ru_maxrss as f64 / 1024.0);
        }
    }
    None
}

pub fn run(cfg: &TreebankBenchConfig) -> Result<TreebankBenchReport> {
    if cfg.repeats == 0 || cfg.batch == 0 || cfg.threads == 0 {
        return Err(Error::invalid(
            "bench parse needs at least one repeat, one sentence per batch and one thread",
        ));
    }
    let file = input(&cfg.data)?;
    crate::imitation::train::with_threads(cfg.threads, || {
        let (mut batched, mut single, mut counts) = (Vec::new(), Vec::new(), (0, 0));
        for _ in 0..cfg.repeats {
            let (p, text, n, w) = one_run(cfg, &file, cfg.batch)?;
            batched.push(p);
            let (q, reference, _, _) = one_run(cfg, &file, 1)?;
            single.push(q);
            if text != reference {
                return Err(Error::invalid(format!(
                    "the batched parses differ from the per-sentence ones, first at {}",
                    first_difference(&text, &reference)
                )));
            }
            counts = (n, w);
        }
        let (phases, phases_single) = (median(batched), median(single));
        let (sentences, words) = counts;
        Ok(TreebankBenchReport {
            data: file.display().to_string(),
            model: cfg.model.display().to_string(),
            sentences,
            words,
            threads: cfg.threads,
            batch: cfg.batch,
            repeats: cfg.repeats,
            seconds: phases.total(),
            seconds_single: phases_single.total(),
            words_per_second: words as f64 / phases.total(),
            words_per_second_single: words as f64 / phases_single.total(),
            phases,
            phases_single,
            peak_memory_mib: peak_memory_mib(),
            identical: true,
        })
    })
}

impl TreebankBenchReport {
    pub fn text(&self) -> String {
        let row = |name: &str, p: &TreebankPhases| {
            format!(
                "{name:<13} {:>9.0} words/s {:>8.3} s = load {:.3} + parse {:.3} + write {:.3}{}\n",
                self.words as f64 / p.total(),
                p.total(),
                p.load,
                p.parse,
                p.write,
                p.cpu.map_or(String::new(), |c| format!(" ({c:.3} CPU s)"))
            )
        };
        format!(
            "parse {} ({} sentences, {} words) with {}: {} threads, batches of {}, median of {}\n\
             {}{}both paths wrote the same CoNLL-U; peak memory {}\n",
            self.data,
            self.sentences,
            self.words,
            self.model,
            self.threads,
            self.batch,
            self.repeats,
            row("batched", &self.phases),
            row("per-sentence", &self.phases_single),
            self.peak_memory_mib
                .map_or("unknown".to_string(), |m| format!("{m:.0} MiB"))
        )
    }
}
