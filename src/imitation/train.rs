//! The training loop every learner shares: iterate, evaluate on validation (and test) after
//! each iteration, keep the best policy on validation (Algorithm 1, line 9), log everything.

use super::config::{Algo, CheckedConfig, TrainConfig};
use super::learners::aggrevated::AggreVaTeD;
use super::learners::dagger::Dagger;
use super::learners::reinforce::Reinforce;
use super::learners::sl::Sl;
use super::policy::NnActor;
use super::rollout::{rollout, score, Record, RollIn};
use super::task::Task;
use crate::error::{Error, Result};
use crate::nn::{Adam, Policy, StepInfo};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What one iteration's update saw and did.
#[derive(Clone, Debug, Default, Serialize)]
pub struct UpdateStats {
    /// Mean episode cost of the iteration's own rollouts (NaN when it rolled none out).
    pub train_cost: f64,
    /// The objective that was minimised, per trajectory.
    pub loss: f64,
    pub grad_norm: f64,
    /// The natural step's KL: measured on the batch under its line search, else the quadratic
    /// model's prediction (NaN for other learners).
    pub kl: f64,
    /// Expert weight of the roll-in (NaN when not a mixture).
    pub alpha: f64,
    /// Why the update was skipped (non-finite loss or gradient); the parameters are unchanged.
    pub skipped: Option<String>,
}

/// One row of the training log; `None` where a value does not apply (no update at iteration
/// 0, no KL outside the natural gradient, no evaluation between `eval_every` iterations).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    pub iteration: usize,
    pub alpha: Option<f64>,
    pub train_cost: Option<f64>,
    pub loss: Option<f64>,
    pub grad_norm: Option<f64>,
    pub kl: Option<f64>,
    pub validation: Option<f64>,
    pub test: Option<f64>,
    pub seconds: f64,
    /// Why the update was skipped, empty when it was not.
    pub skipped: String,
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// What every learner shares in an iteration.
pub struct Ctx<'a, T: Task> {
    pub task: &'a T,
    pub policy: &'a dyn Policy<f32>,
    pub cfg: &'a CheckedConfig,
    pub iteration: usize,
    /// This iteration's seed (derived from the run's seed and the iteration).
    pub seed: u64,
}

impl<T: Task> Ctx<'_, T> {
    /// This iteration's step scale for an optimizer configured as `adam`
    /// ([`TrainConfig::lr_final`](super::TrainConfig::lr_final)).
    pub fn step_scale(&self, adam: &crate::nn::AdamConfig) -> StepScale {
        let lr = self.cfg.lr_factor(self.iteration);
        StepScale {
            lr,
            decay: self.cfg.decay(adam) * lr,
        }
    }

    /// The seed of this iteration's `step`-th input-dropout mask.
    pub fn dropout_seed(&self, step: u64) -> u64 {
        self.seed ^ 0x6472_6f70_0000_0000 ^ step.wrapping_mul(0x9e37_79b9_7f4a_7c15)
    }

    /// K instance indices for this iteration: a seeded shuffle, cycled when K exceeds them.
    pub fn sample_instances(&self, salt: u64) -> Vec<usize> {
        sample_indices(self.task.len(), self.cfg.episodes, self.seed ^ salt)
    }
}

/// `k` indices of `0..n`: a seeded permutation, repeated as needed.
pub fn sample_indices(n: usize, k: usize, seed: u64) -> Vec<usize> {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(k);
    while out.len() < k {
        let mut perm: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            perm.swap(i, rng.random_range(0..=i));
        }
        out.extend(perm.into_iter().take(k - out.len()));
    }
    out
}

/// One learning algorithm: improves `params` in place from one iteration of experience.
pub trait Learner<T: Task> {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats>;

    /// Everything the learner carries between iterations (optimizer moments, aggregated data),
    /// for checkpoints.
    fn state(&self) -> Result<serde_json::Value>;

    /// Restores [`state`](Self::state) output; `task` rebuilds what is stored by reference.
    fn restore(&mut self, state: serde_json::Value, task: &T) -> Result<()>;
}

/// `state` and `restore` of a learner whose only state is its optimizer, field `adam`.
macro_rules! optimizer_state {
    () => {
        fn state(&self) -> crate::error::Result<serde_json::Value> {
            crate::imitation::train::encode(&self.adam)
        }

        fn restore(&mut self, state: serde_json::Value, _task: &T) -> crate::error::Result<()> {
            self.adam = crate::imitation::train::decode(state, "optimizer")?;
            Ok(())
        }
    };
}
pub(crate) use optimizer_state;

/// Decodes a learner's checkpointed state.
pub(crate) fn decode<S: serde::de::DeserializeOwned>(
    v: serde_json::Value,
    what: &str,
) -> Result<S> {
    serde_json::from_value(v)
        .map_err(|e| Error::invalid(format!("checkpoint: bad {what} state: {e}")))
}

pub(crate) fn encode<S: Serialize>(s: &S) -> Result<serde_json::Value> {
    serde_json::to_value(s)
        .map_err(|e| Error::invalid(format!("checkpoint: cannot encode state: {e}")))
}

/// How an iteration's optimizer steps are scaled: the learning-rate schedule's factor, and the
/// decoupled weight decay fraction (which follows the learning rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepScale {
    pub lr: f64,
    pub decay: f64,
}

/// An Adam step unless the loss or gradient is non-finite; then the reason, and no change.
/// The step's learning rate is scaled by `scale.lr`; `scale.decay` > 0 then shrinks every
/// parameter by that fraction (decoupled weight decay, AdamW).
pub fn guarded_step(
    adam: &mut Adam,
    params: &mut [f32],
    grad: &[f32],
    loss: f64,
    scale: StepScale,
) -> Result<std::result::Result<StepInfo, String>> {
    if !loss.is_finite() {
        return Ok(Err(format!("loss is {loss}")));
    }
    if let Some(i) = grad.iter().position(|g| !g.is_finite()) {
        return Ok(Err(format!("gradient entry {i} is {}", grad[i])));
    }
    let info = adam.step_scaled(params, grad, scale.lr)?;
    if scale.decay > 0.0 {
        let keep = (1.0 - scale.decay) as f32;
        params.iter_mut().for_each(|p| *p *= keep);
    }
    Ok(Ok(info))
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
    pub seconds: f64,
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

fn learner<T: Task>(cfg: &CheckedConfig, d: usize) -> Result<Option<Box<dyn Learner<T>>>> {
    Ok(match cfg.algo {
        Algo::Aggrevated => Some(Box::new(AggreVaTeD::regular(cfg.adam.build(d)?))),
        Algo::AggrevatedNatural => Some(Box::new(AggreVaTeD::natural())),
        Algo::Sl => Some(Box::new(Sl::new(cfg.adam.build(d)?))),
        Algo::Dagger => Some(Box::new(Dagger::new(cfg.adam.build(d)?))),
        Algo::Rl => Some(Box::new(Reinforce::new(cfg.rl_adam.build(d)?))),
        Algo::SlRl => Some(Box::new(SlThenRl {
            sl: Sl::new(cfg.adam.build(d)?),
            rl: Reinforce::new(cfg.rl_adam.build(d)?),
            switch: cfg.sl_iterations,
        })),
        Algo::Random => None,
    })
}

/// SL-RL: behaviour cloning for the first `switch` iterations, then REINFORCE.
struct SlThenRl {
    sl: Sl,
    rl: Reinforce,
    switch: usize,
}

impl<T: Task> Learner<T> for SlThenRl {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        if ctx.iteration <= self.switch {
            Learner::<T>::iterate(&mut self.sl, ctx, params)
        } else {
            Learner::<T>::iterate(&mut self.rl, ctx, params)
        }
    }

    fn state(&self) -> Result<serde_json::Value> {
        Ok(serde_json::json!({
            "sl": Learner::<T>::state(&self.sl)?,
            "rl": Learner::<T>::state(&self.rl)?,
        }))
    }

    fn restore(&mut self, mut state: serde_json::Value, task: &T) -> Result<()> {
        Learner::<T>::restore(&mut self.sl, state["sl"].take(), task)?;
        Learner::<T>::restore(&mut self.rl, state["rl"].take(), task)
    }
}

/// Format of checkpoint files.
pub const CHECKPOINT_FORMAT: &str = "aggrevated-checkpoint";
pub const CHECKPOINT_VERSION: u32 = 1;

/// Everything needed to continue a run exactly where it stopped.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub version: u32,
    pub config: TrainConfig,
    /// Last completed iteration.
    pub iteration: usize,
    #[serde(with = "crate::io::f32_base64")]
    pub params: Vec<f32>,
    pub best_iteration: usize,
    pub best_validation: Option<f64>,
    pub best_test: Option<f64>,
    #[serde(with = "crate::io::f32_base64")]
    pub best_params: Vec<f32>,
    /// The moving average of the iterates, with `average` > 0.
    #[serde(default, with = "crate::io::f32_base64::option")]
    pub averaged: Option<Vec<f32>>,
    pub history: Vec<IterationRecord>,
    pub learner: serde_json::Value,
    pub seconds: f64,
}

impl Checkpoint {
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes =
            serde_json::to_vec(self).map_err(|e| Error::invalid(format!("checkpoint: {e}")))?;
        crate::io::write_atomic(path, &bytes)
    }

    pub fn load(path: &Path) -> Result<Checkpoint> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let c: Checkpoint = serde_json::from_slice(&bytes).map_err(|e| {
            Error::parse(path.display(), e.line(), format!("not a checkpoint: {e}"))
        })?;
        if c.format != CHECKPOINT_FORMAT || c.version != CHECKPOINT_VERSION {
            return Err(Error::invalid(format!(
                "{}: checkpoint format {} version {}, expected {CHECKPOINT_FORMAT} version {CHECKPOINT_VERSION}",
                path.display(),
                c.format,
                c.version
            )));
        }
        Ok(c)
    }
}

/// Iterations between checkpoints unless told otherwise. Each is written and synced in full
/// (12 MB for the bilstm policy on crohme-equations): every 5 iterations, with a second run
/// beside it, that made a 30-iteration bilstm run take 42.6 s instead of 28.7 s.
pub const DEFAULT_CHECKPOINT_EVERY: usize = 25;

/// Where and how often to checkpoint, and what to resume from.
#[derive(Clone, Debug, Default)]
pub struct TrainOptions {
    /// Written atomically every `checkpoint_every` iterations and after the last.
    pub checkpoint: Option<PathBuf>,
    pub checkpoint_every: usize,
    pub resume: Option<Checkpoint>,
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
    let start = Instant::now();
    let eval_seed = eval_seed(cfg.seed);
    let mut params = init;
    let mut learner = learner::<T>(cfg, params.len())?;
    let iterations = if learner.is_some() { cfg.iterations } else { 0 };
    let mut history = Vec::new();
    // (validation, iteration, params, test) of the best policy so far.
    let mut best: (Option<f64>, usize, Vec<f32>, Option<f64>) = (None, 0, params.clone(), None);
    // Polyak average of the iterates: what is evaluated and kept when averaging is on.
    let beta = cfg.average as f32;
    let mut averaged = (beta > 0.0).then(|| params.clone());
    let mut first = 0;
    let mut elapsed = 0.0;
    if let Some(c) = &options.resume {
        let mut same = c.config.clone();
        same.iterations = cfg.iterations;
        if &same != cfg.get() {
            return Err(Error::invalid(
                "the checkpoint was made with another config (only iterations may change on resume)",
            ));
        }
        if c.params.len() != params.len()
            || c.best_params.len() != params.len()
            || c.averaged.as_ref().map(|a| a.len()) != averaged.as_ref().map(|a| a.len())
        {
            return Err(Error::invalid(
                "the checkpoint's parameters do not fit this policy",
            ));
        }
        params = c.params.clone();
        averaged = c.averaged.clone();
        best = (
            c.best_validation,
            c.best_iteration,
            c.best_params.clone(),
            c.best_test,
        );
        history = c.history.clone();
        if let Some(l) = learner.as_mut() {
            l.restore(c.learner.clone(), train)?;
        }
        first = c.iteration + 1;
        elapsed = c.seconds;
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
        let (val, tst) = if evaluate_now {
            (
                Some(evaluate(
                    validation,
                    policy,
                    current,
                    cfg.algo,
                    eval_seed,
                    cfg.threads,
                )?),
                Some(evaluate(
                    test,
                    policy,
                    current,
                    cfg.algo,
                    eval_seed,
                    cfg.threads,
                )?),
            )
        } else {
            (None, None)
        };
        if val.is_some() && (best.0.is_none() || val > best.0) {
            best = (val, n, current.to_vec(), tst);
        }
        let record = IterationRecord {
            iteration: n,
            alpha: finite(stats.alpha),
            train_cost: finite(stats.train_cost),
            loss: finite(stats.loss),
            grad_norm: finite(stats.grad_norm),
            kl: finite(stats.kl),
            validation: val,
            test: tst,
            seconds: t0.elapsed().as_secs_f64(),
            skipped: stats
                .skipped
                .clone()
                .map(|s| format!("iteration {n}: {s}"))
                .unwrap_or_default(),
        };
        observe(&record);
        history.push(record);
        let due = options.checkpoint_every > 0 && n % options.checkpoint_every == 0;
        if let (Some(path), true) = (&options.checkpoint, due || n == iterations) {
            Checkpoint {
                format: CHECKPOINT_FORMAT.to_string(),
                version: CHECKPOINT_VERSION,
                config: cfg.get().clone(),
                iteration: n,
                params: params.clone(),
                best_iteration: best.1,
                best_validation: best.0,
                best_test: best.3,
                best_params: best.2.clone(),
                averaged: averaged.clone(),
                history: history.clone(),
                learner: match &learner {
                    Some(l) => l.state()?,
                    None => serde_json::Value::Null,
                },
                seconds: elapsed + start.elapsed().as_secs_f64(),
            }
            .save(path)?;
        }
    }
    let (validation_score, best_iteration, best_params, test_score) = best;
    let train_score = evaluate(
        train_scored,
        policy,
        &best_params,
        cfg.algo,
        eval_seed,
        cfg.threads,
    )?;
    Ok(TrainOutcome {
        best_params,
        best_iteration,
        train: train_score,
        validation: validation_score.unwrap_or(f64::NAN),
        test: test_score.unwrap_or(f64::NAN),
        history,
        seconds: elapsed + start.elapsed().as_secs_f64(),
    })
}
