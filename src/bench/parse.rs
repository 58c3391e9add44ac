//! Parsing throughput end to end (`aggrevated bench parse`): a model and a prepared dataset
//! loaded, every expression's symbols recognized and its sentence decoded, the parses written
//! as CoNLL-U to memory. The lockstep batched path and the per-expression one run side by side
//! on the same threads and must write the same bytes.
//!
//! Each repeat times both paths from loading on (nothing is kept between them but what the
//! operating system caches); the figures are those of the repeat with the median total.

use crate::algebra::dataset::Dataset;
use crate::algebra::experiment::parse::{from_dataset, parse_items, Decoding, ParseTimes};
use crate::algebra::experiment::ParsingEnsemble;
use crate::error::{Error, Result};
use crate::parsing::conllu;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

/// What to time.
#[derive(Clone, Debug)]
pub struct ParseBenchConfig {
    /// The model, or an ensemble's members.
    pub models: Vec<PathBuf>,
    /// A prepared dataset directory (or `synthetic`); every split is parsed.
    pub data: String,
    pub repeats: usize,
    /// Expressions per lockstep batch.
    pub batch: usize,
    pub threads: usize,
}

/// Seconds per phase of one path: loading (model, dataset, the expressions' features),
/// recognition (posteriors, the tasks' inputs), decoding (roll-outs, trees, sentences),
/// writing the CoNLL-U text.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Phases {
    pub load: f64,
    pub recognise: f64,
    pub decode: f64,
    pub write: f64,
    /// CPU seconds of the whole process over the path (all threads; `None` where unknown):
    /// on a machine shared with other work, what the path cost rather than what it waited.
    pub cpu: Option<f64>,
}

impl Phases {
    pub fn total(&self) -> f64 {
        self.load + self.recognise + self.decode + self.write
    }
}

/// The benchmark's figures: `symbols_per_second` of the batched path, `_single` of the
/// per-expression one, each from its median repeat.
#[derive(Clone, Debug, Serialize)]
pub struct ParseBenchReport {
    pub data: String,
    pub models: Vec<String>,
    pub expressions: usize,
    pub symbols: usize,
    pub threads: usize,
    pub batch: usize,
    pub repeats: usize,
    pub seconds: f64,
    pub seconds_single: f64,
    pub symbols_per_second: f64,
    pub symbols_per_second_single: f64,
    pub phases: Phases,
    pub phases_single: Phases,
    /// Both paths wrote the same CoNLL-U (the benchmark fails otherwise).
    pub identical: bool,
}

/// One path end to end: its phases, the CoNLL-U text, and the expressions' and symbols' count.
fn one_run(cfg: &ParseBenchConfig, decoding: Decoding) -> Result<(Phases, String, usize, usize)> {
    let cpu_before = cpu_seconds();
    let started = Instant::now();
    let (model, ds) = rayon::join(
        || ParsingEnsemble::load(&cfg.models),
        || Dataset::open(&cfg.data),
    );
    let (model, ds) = (model?, ds?);
    let items = from_dataset(&ds, None, model.reads_rasters())?;
    let load = started.elapsed().as_secs_f64();
    let (expressions, symbols) = (items.len(), items.iter().map(|i| i.meta.forms.len()).sum());
    let (sentences, ParseTimes { recognise, decode }) =
        parse_items(&model, items, decoding, 1, cfg.threads)?;
    let started = Instant::now();
    let text = conllu::to_string(&sentences);
    let write = started.elapsed().as_secs_f64();
    let phases = Phases {
        load,
        recognise,
        decode,
        write,
        cpu: cpu_seconds().zip(cpu_before).map(|(a, b)| a - b),
    };
    Ok((phases, text, expressions, symbols))
}

/// User and system CPU seconds of this process so far.
pub(crate) fn cpu_seconds() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: getrusage writes the struct it is given and reads nothing else.
        let mut u: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) } == 0 {
            let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
            return Some(secs(u.ru_utime) + secs(u.ru_stime));
        }
    }
    None
}

/// The first sentence id where two CoNLL-U texts differ.
pub(crate) fn first_difference(a: &str, b: &str) -> String {
    a.split("\n\n")
        .zip(b.split("\n\n"))
        .find(|(x, y)| x != y)
        .and_then(|(x, _)| x.lines().find(|l| l.starts_with("# sent_id")))
        .unwrap_or("(the sentence count)")
        .to_string()
}

/// The phases of the repeat with the median total.
fn median_run(mut runs: Vec<Phases>) -> Phases {
    runs.sort_by(|a, b| a.total().total_cmp(&b.total()));
    runs[runs.len() / 2]
}

/// Runs both paths `repeats` times on `threads` threads.
pub fn run(cfg: &ParseBenchConfig) -> Result<ParseBenchReport> {
    if cfg.repeats == 0 || cfg.batch == 0 || cfg.threads == 0 {
        return Err(Error::invalid(
            "bench parse needs at least one repeat, one expression per batch and one thread",
        ));
    }
    crate::imitation::train::with_threads(cfg.threads, || {
        let (mut batched, mut single) = (Vec::new(), Vec::new());
        let mut counts = (0, 0);
        for _ in 0..cfg.repeats {
            let (p, text, n, s) = one_run(cfg, Decoding::Batched(cfg.batch))?;
            batched.push(p);
            let (q, reference, _, _) = one_run(cfg, Decoding::Single)?;
            single.push(q);
            if text != reference {
                return Err(Error::invalid(format!(
                    "the batched parses differ from the per-expression ones, first at {}",
                    first_difference(&text, &reference)
                )));
            }
            counts = (n, s);
        }
        let (phases, phases_single) = (median_run(batched), median_run(single));
        let (expressions, symbols) = counts;
        Ok(ParseBenchReport {
            data: cfg.data.clone(),
            models: cfg.models.iter().map(|m| m.display().to_string()).collect(),
            expressions,
            symbols,
            threads: cfg.threads,
            batch: cfg.batch,
            repeats: cfg.repeats,
            seconds: phases.total(),
            seconds_single: phases_single.total(),
            symbols_per_second: symbols as f64 / phases.total(),
            symbols_per_second_single: symbols as f64 / phases_single.total(),
            phases,
            phases_single,
            identical: true,
        })
    })
}

impl ParseBenchReport {
    /// The human-readable summary.
    pub fn text(&self) -> String {
        let row = |name: &str, p: &Phases| {
            format!(
                "{name:<15} {:>10.0} symbols/s {:>8.3} s = load {:.3} + recognise {:.3} + \
                 decode {:.3} + write {:.3}{}\n",
                self.symbols as f64 / p.total(),
                p.total(),
                p.load,
                p.recognise,
                p.decode,
                p.write,
                p.cpu.map_or(String::new(), |c| format!(" ({c:.3} CPU s)"))
            )
        };
        format!(
            "parse {} ({} expressions, {} symbols) with {}: {} threads, batches of {}, median \
             of {}\n{}{}both paths wrote the same CoNLL-U\n",
            self.data,
            self.expressions,
            self.symbols,
            self.models.join(" + "),
            self.threads,
            self.batch,
            self.repeats,
            row("batched", &self.phases),
            row("per-expression", &self.phases_single)
        )
    }
}
