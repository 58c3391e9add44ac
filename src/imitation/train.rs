//! The training loop every learner shares: iterate, evaluate on validation (and test) after
//! each iteration, keep the best policy on validation (Algorithm 1, line 9), log everything.

pub use super::checkpoint::{Checkpoint, CHECKPOINT_FORMAT, CHECKPOINT_VERSION};
use super::config::{Algo, CheckedConfig};
use super::learner::{Ctx, UpdateStats};
pub use super::log::IterationRecord;
use super::policy::NnActor;
use super::rollout::{rollout, score, Record, RollIn};
use super::task::Task;
use super::timings::{read_timings, write_timings, Timing};
use crate::error::{Error, Result};
use crate::nn::Policy;
use std::path::PathBuf;
use std::time::Instant;

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// The result of a training run.
#[derive(Clone, Debug)]
pub struct TrainOutcome {
    pub best_params: Vec<f32>,
    pub best_iteration: usize,
    /// Scores of the best policy.
    pub train: f64,
    pub validation: f64,
    pub test: f64,
    pub history: Vec<IterationRecord>,
    /// Wall-clock seconds of the whole run (with the parts before a resume, where known).
    pub seconds: f64,
    /// Each iteration's times, as in the timings file.
    pub timings: Vec<Timing>,
}

/// The seed of iteration `n` of a run.
fn iteration_seed(seed: u64, n: usize) -> u64 {
    seed.wrapping_mul(0xA076_1D64_78BD_642F) ^ (n as u64).wrapping_mul(0xE703_7ED1_A0B4_28DB)
}

/// The seed of a run's evaluations: only the random baseline's (uniform actions) reads it.
pub(crate) fn eval_seed(seed: u64) -> u64 {
    iteration_seed(seed, usize::MAX)
}

/// How a run's policy decodes when it is scored: greedily, or by uniform legal actions for the
/// random baseline (its network is never trained).
pub(crate) fn eval_roll_in(algo: Algo) -> RollIn {
    if algo == Algo::Random {
        RollIn::Uniform
    } else {
        RollIn::Greedy
    }
}

/// Scores a policy on every instance of `task`: greedy decoding (uniform for `Random`).
pub fn evaluate<T: Task>(
    task: &T,
    policy: &dyn Policy<f32>,
    params: &[f32],
    algo: Algo,
    seed: u64,
    threads: usize,
) -> Result<f64> {
    let all: Vec<usize> = (0..task.len()).collect();
    let actor = NnActor { policy, params };
    let t = rollout(
        task,
        Some(&actor),
        &all,
        eval_roll_in(algo),
        Record::default(),
        seed,
        threads,
    )?;
    Ok(score(task, &t))
}

/// Iterations between checkpoints unless told otherwise. Each is written and synced in full,
/// so checkpointing every few iterations slowed the larger policies' runs markedly, most with a
/// second run beside them (docs/results.md, "Why the defaults").
pub const DEFAULT_CHECKPOINT_EVERY: usize = 25;

/// Where and how often to checkpoint, and what to resume from.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// Written atomically every `checkpoint_every` iterations and after the last.
    pub checkpoint: Option<PathBuf>,
    pub checkpoint_every: usize,
    pub resume: Option<Checkpoint>,
    /// The timings file ([`super::timings`]), written with each checkpoint and after the last
    /// iteration; on resume its rows up to the checkpoint's iteration are kept.
    pub timings: Option<PathBuf>,
    /// What the policy's inputs mean (a parser: its dataset's classes, by name), stored in
    /// each checkpoint; a resume whose inputs are described otherwise is refused.
    pub inputs: Option<serde_json::Value>,
}

/// The tasks of one experiment: trained on `train`, selected on `validation`, reported on
/// `test`.
#[derive(Clone, Copy)]
pub struct Splits<'a, T> {
    pub train: &'a T,
    /// The training split as the outcome's training UAS scores it: `train` itself, or, when
    /// training perturbs its episodes (geometry jitter), the same split as it is.
    pub train_scored: &'a T,
    pub validation: &'a T,
    pub test: &'a T,
}

/// Runs `f` with Rayon's loops (the recognizer's folds, per-episode scores, the
/// natural-gradient solve) in a pool of `threads`, not the global one, so that `--threads`
/// bounds the whole run and jobs side by side (cross-validation, the table) share the cores
/// as asked. Every such loop sums in a fixed order, so the result does not depend on it.
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> Result<R> + Send) -> Result<R> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads.max(1))
        .build()
        .map_err(|e| Error::invalid(format!("cannot start {threads} threads: {e}")))?
        .install(f)
}

/// The policy chosen so far: the first with the highest validation score (Algorithm 1, line 9).
struct Best {
    validation: Option<f64>,
    iteration: usize,
    params: Vec<f32>,
    test: Option<f64>,
}

impl Best {
    /// Keeps iteration `n`'s policy if it was evaluated and beats the best so far.
    fn offer(&mut self, n: usize, validation: Option<f64>, params: &[f32], test: Option<f64>) {
        if let Some(v) = validation {
            if self.validation.is_none_or(|b| v > b) {
                *self = Best {
                    validation,
                    iteration: n,
                    params: params.to_vec(),
                    test,
                };
            }
        }
    }
}

/// Trains `policy` on `train` from `init` parameters, selecting on `validation`; calls
/// `observe` after every logged iteration (iteration 0 is the initial policy).
pub fn train<T: Task>(
    cfg: &CheckedConfig,
    policy: &dyn Policy<f32>,
    init: Vec<f32>,
    tasks: Splits<'_, T>,
    options: &TrainOptions,
    mut observe: impl FnMut(&IterationRecord),
) -> Result<TrainOutcome> {
    let Splits {
        train,
        train_scored,
        validation,
        test,
    } = tasks;
    if init.len() != policy.num_params() {
        return Err(Error::invalid(format!(
            "initial parameters have {} entries, the policy {}",
            init.len(),
            policy.num_params()
        )));
    }
    super::memory::check_training_memory(cfg, init.len())?;
    let start = Instant::now();
    let eval_seed = eval_seed(cfg.seed);
    let mut params = init;
    let mut learner = super::learners::build::<T>(&cfg.algo, params.len())?;
    let iterations = if learner.is_some() { cfg.iterations } else { 0 };
    let mut history = Vec::new();
    let mut best = Best {
        validation: None,
        iteration: 0,
        params: params.clone(),
        test: None,
    };
    // Polyak average of the iterates: what is evaluated and kept when averaging is on.
    let beta = cfg.average as f32;
    let mut averaged = (beta > 0.0).then(|| params.clone());
    let mut first = 0;
    let mut elapsed = 0.0;
    let mut timings: Vec<Timing> = Vec::new();
    if let Some(c) = &options.resume {
        let mut same = c.config.clone();
        same.iterations = cfg.iterations;
        if &same != cfg.get() {
            return Err(Error::invalid(
                "the checkpoint was made with another config (only iterations may change on resume)",
            ));
        }
        if let (Some(was), Some(now)) = (&c.inputs, &options.inputs) {
            if let Some(d) = super::checkpoint::first_difference(was, now) {
                return Err(Error::invalid(format!(
                    "the checkpoint was made on other inputs (only iterations may change on \
                     resume): {d} (the checkpoint's against this run's)"
                )));
            }
        }
        if c.params.len() != params.len()
            || c.best_params.len() != params.len()
            || c.averaged.as_ref().map(|a| a.len()) != averaged.as_ref().map(|a| a.len())
        {
            // A mixture's size follows the iterations, the one setting a resume may change.
            let why = match policy.architecture() {
                crate::nn::Architecture::Mixture(m) => format!(
                    " (a mixture policy has a slot per iteration: {} here; resume {} with the \
                     iterations it started with)",
                    m.slots,
                    cfg.algo().name()
                ),
                _ => String::new(),
            };
            return Err(Error::invalid(format!(
                "the checkpoint's parameters do not fit this policy{why}"
            )));
        }
        params = c.params.clone();
        averaged = c.averaged.clone();
        best = Best {
            validation: c.best_validation,
            iteration: c.best_iteration,
            params: c.best_params.clone(),
            test: c.best_test,
        };
        history = c.history.clone();
        if let Some(l) = learner.as_mut() {
            l.restore(c.learner.clone(), train)?;
        }
        first = c.iteration + 1;
        // The times of the iterations kept; without a timings file, a version-2 checkpoint's.
        let earlier = match &options.timings {
            Some(path) => read_timings(path)?,
            None => None,
        };
        match earlier {
            Some(rows) => {
                timings = rows.into_iter().filter(|t| t.iteration < first).collect();
                elapsed = timings.last().map_or(0.0, |t| t.elapsed);
            }
            None => elapsed = c.legacy_seconds.unwrap_or(0.0),
        }
        for r in &history {
            observe(r);
        }
    }
    for n in first..=iterations {
        let t0 = Instant::now();
        let stats = match (&mut learner, n) {
            (Some(l), n) if n > 0 => {
                let ctx = Ctx {
                    task: train,
                    policy,
                    cfg,
                    iteration: n,
                    seed: iteration_seed(cfg.seed, n),
                };
                l.iterate(&ctx, &mut params)?
            }
            _ => UpdateStats {
                train_cost: f64::NAN,
                loss: f64::NAN,
                grad_norm: f64::NAN,
                kl: f64::NAN,
                alpha: f64::NAN,
                skipped: None,
            },
        };
        if let Some(i) = params.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(format!(
                "iteration {n}: parameter {i} became {} (the update was not guarded)",
                params[i]
            )));
        }
        if let Some(a) = averaged.as_mut() {
            for (a, &p) in a.iter_mut().zip(&params) {
                *a = beta * *a + (1.0 - beta) * p;
            }
        }
        let current = averaged.as_deref().unwrap_or(&params);
        let evaluate_now = n % cfg.eval_every == 0 || n == iterations;
        let score = |task: &T| evaluate(task, policy, current, cfg.algo(), eval_seed, cfg.threads);
        let (val, tst) = if evaluate_now {
            (Some(score(validation)?), Some(score(test)?))
        } else {
            (None, None)
        };
        best.offer(n, val, current, tst);
        let record = IterationRecord {
            iteration: n,
            alpha: finite(stats.alpha),
            train_cost: finite(stats.train_cost),
            loss: finite(stats.loss),
            grad_norm: finite(stats.grad_norm),
            kl: finite(stats.kl),
            validation: val,
            test: tst,
            skipped: stats
                .skipped
                .clone()
                .map(|s| format!("iteration {n}: {s}"))
                .unwrap_or_default(),
        };
        timings.push(Timing {
            iteration: n,
            seconds: t0.elapsed().as_secs_f64(),
            elapsed: elapsed + start.elapsed().as_secs_f64(),
        });
        observe(&record);
        history.push(record);
        let due = options.checkpoint_every > 0 && n % options.checkpoint_every == 0;
        // Timings before the checkpoint: a resume drops rows past its checkpoint, but could not
        // fill rows missing before it.
        if let (Some(path), true) = (&options.timings, due || n == iterations) {
            write_timings(path, &timings)?;
        }
        if let (Some(path), true) = (&options.checkpoint, due || n == iterations) {
            Checkpoint {
                format: CHECKPOINT_FORMAT.to_string(),
                version: CHECKPOINT_VERSION,
                config: cfg.get().clone(),
                iteration: n,
                params: params.clone(),
                best_iteration: best.iteration,
                best_validation: best.validation,
                best_test: best.test,
                best_params: best.params.clone(),
                averaged: averaged.clone(),
                history: history.clone(),
                learner: match &learner {
                    Some(l) => l.state()?,
                    None => serde_json::Value::Null,
                },
                inputs: options.inputs.clone(),
                legacy_seconds: None,
            }
            .save(path)?;
        }
    }
    let train_score = evaluate(
        train_scored,
        policy,
        &best.params,
        cfg.algo(),
        eval_seed,
        cfg.threads,
    )?;
    Ok(TrainOutcome {
        best_params: best.params,
        best_iteration: best.iteration,
        train: train_score,
        validation: best.validation.unwrap_or(f64::NAN),
        test: best.test.unwrap_or(f64::NAN),
        history,
        seconds: elapsed + start.elapsed().as_secs_f64(),
        timings,
    })
}
