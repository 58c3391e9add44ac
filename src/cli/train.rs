//! `aggrevated train`: train a parser for handwritten algebra by imitation learning.

use crate::algebra::dataset::Dataset;
use crate::algebra::experiment::{
    train_parser, Appearance, Features, Inputs, ParserConfig, ParsingTraining,
};
use crate::control::dqn::DqnExpert;
use crate::control::gaussian_expert::GaussianExpert;
use crate::control::learned_expert::LearnedExpert;
use crate::control::task::{train_control, ContinuousExpert, ControlExpert};
use crate::control::{Acrobot, AcrobotPomdp, CartPole, CartPolePomdp, EnvId, Hopper, Walker};
use crate::error::{Error, Result};
use crate::imitation::log::LogWriter;
use crate::imitation::timings::timings_path;
use crate::imitation::train::{Checkpoint, IterationRecord, TrainOptions};
use crate::imitation::{Algo, CheckedConfig, ConfigFile, ConfigSource, PolicyKind, TrainConfig};
use clap::ValueEnum;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PolicyArg {
    /// The paper's dual-LSTM (hidden size from the config, default 64).
    Seq2seq,
    /// Beyond the paper: the dual-LSTM with a bidirectional encoder read at the items'
    /// positions (hidden size from the config, default 64).
    Bilstm,
    /// Reactive MLP (hidden layers from the config, default the paper's 1000 ReLU units).
    Mlp,
    /// Linear softmax classifier.
    Linear,
    /// One LSTM over the observation history (control with partial observations; default 32
    /// units, the paper's).
    Lstm,
    /// One GRU over the observation history (the paper's policy for partially observable
    /// CartPole; default 32 units).
    Gru,
}

/// What defines a training run, shared by `train` and `cv run`.
#[derive(clap::Args, Debug)]
pub struct RunArgs {
    /// A prepared dataset directory, or `synthetic` for the shipped one.
    #[arg(long, default_value = "synthetic")]
    pub data: String,
    #[arg(long, value_enum)]
    pub policy: Option<PolicyArg>,
    #[arg(long, value_enum)]
    pub algo: Option<Algo>,
    #[arg(long)]
    pub iterations: Option<usize>,
    #[arg(long)]
    pub seed: Option<u64>,
    /// Trajectories per iteration (K).
    #[arg(long)]
    pub episodes: Option<usize>,
    /// Threads for the whole run: roll-ins, evaluation and the parallel loops of the
    /// recognizer's fit and the natural-gradient solve (results do not depend on it).
    #[arg(long)]
    pub threads: Option<usize>,
    /// A TOML config (a preset in `configs/`, or your own); `--set` and the other flags
    /// override it.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// `KEY=VALUE`: one config setting, dotted (`--set algo.steps=4`, `--set
    /// parsing.geometry_jitter=0.3`, `--set recognizer.extra_data=DIR`); repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Observation features: the paper's, or the paper's plus geometry and structure.
    #[arg(long, value_enum, default_value_t = Features::Geometry)]
    pub features: Features,
    /// Each symbol's appearance: the class posterior of a symbol recognizer trained on the
    /// training split (config key `recognizer`), its HoG (the paper's), or both; `gold` is the
    /// perfect-recognition diagnostic (one-hot gold class).
    #[arg(long, value_enum, default_value_t = Appearance::Posterior)]
    pub appearance: Appearance,
}

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// Reuse the symbol recognizer stored in this file when it was fitted on the same data
    /// with the same settings and seed; otherwise fit it and store it there.
    #[arg(long)]
    pub recognizer_cache: Option<PathBuf>,
    /// The model file (default `models/<algo>-<policy>.model`); the CSV log, the checkpoint and
    /// the timings (`M.timings.csv`) are written beside it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Continue from the checkpoint beside `--out` (from the beginning when there is none).
    #[arg(long)]
    pub resume: bool,
    /// Checkpoint every this many iterations (and after the last).
    #[arg(long, default_value_t = crate::imitation::train::DEFAULT_CHECKPOINT_EVERY,
          value_parser = at_least_one)]
    pub checkpoint_every: usize,
    /// Print one JSON object at the end instead of the summary line; no progress bar.
    #[arg(long)]
    pub json: bool,
    /// Print the whole config the run would read (defaults, `--config`, `--set`, the flags)
    /// as TOML, and exit without training.
    #[arg(long)]
    pub print_config: bool,
    /// Train for a control environment instead of parsing (CartPole-v1, Acrobot-v1,
    /// Acrobot-POMDP, Hopper, Walker; see `control envs`), with the expert of `--expert`
    /// (`control expert`): the same learners, on start states instead of expressions
    /// (500 training, 20 validation, 100 test), scored by mean return. `--data`,
    /// `--features`, `--appearance` and `--recognizer-cache` do not apply.
    #[arg(long, requires = "expert")]
    pub env: Option<String>,
    /// The expert file for `--env`: a DQN (`control expert` on a discrete environment), a
    /// model a `train --env` run wrote (its greedy policy, Q by roll-outs: policy improvement
    /// without an optimal expert), or a TRPO Gaussian policy (Hopper, Walker).
    #[arg(long, requires = "env")]
    pub expert: Option<PathBuf>,
    /// The imitation horizon H for `--env`: episodes end after H steps if the environment has
    /// not ended them (default: the paper's, 500 CartPole, 200 Acrobot, 100 Hopper/Walker).
    #[arg(long, requires = "env", value_parser = at_least_one)]
    pub horizon: Option<usize>,
}

/// A count of at least 1 (`--checkpoint-every 0` would never checkpoint before the end).
fn at_least_one(s: &str) -> std::result::Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// The config file (or `default` without `--config`) with the `--set` overrides applied.
pub(super) fn config_file(args: &RunArgs, default: ConfigFile) -> Result<ConfigFile> {
    let mut file = match &args.config {
        Some(p) => ConfigFile::read(p)?,
        None => default,
    };
    for s in &args.set {
        file.set(s)?;
    }
    // A `[policy]` given only by `--set policy.KEY=...` takes `--policy`'s kind (else the
    // default's), as the flag would have picked it.
    match args.policy {
        Some(p) => {
            let name = p.to_possible_value().expect("no skipped variants");
            file.default_kind("policy", name.get_name());
        }
        None => file.default_kind("policy", TrainConfig::default().policy.name()),
    }
    Ok(file)
}

/// A parsing run's config: defaults, then the file and `--set`, then the flags; with where
/// each key was given, to place its validation errors ([`ParserConfig::check_in`]).
pub fn config(args: &RunArgs) -> Result<(ParserConfig, ConfigSource)> {
    let file = config_file(args, ConfigFile::empty())?;
    let mut source = file.source().clone();
    let mut c = ParserConfig::from_file(file, args.algo)?;
    apply_flags(args, &mut c.train, &mut source)?;
    Ok((c, source))
}

/// A control run's config: as [`config`], without the parsing sections.
fn control_config(args: &RunArgs) -> Result<(TrainConfig, ConfigSource)> {
    let file = config_file(args, ConfigFile::empty())?;
    let mut source = file.source().clone();
    let mut c = file.train_config(args.algo)?;
    apply_flags(args, &mut c, &mut source)?;
    Ok((c, source))
}

/// The flags over the config, each recorded in `source` as the place of the key it sets.
pub(super) fn apply_flags(
    args: &RunArgs,
    c: &mut TrainConfig,
    source: &mut ConfigSource,
) -> Result<()> {
    if let Some(p) = args.policy {
        c.policy = match (p, &c.policy) {
            (PolicyArg::Seq2seq, PolicyKind::Seq2Seq { .. })
            | (PolicyArg::Bilstm, PolicyKind::Bilstm { .. })
            | (PolicyArg::Mlp, PolicyKind::Mlp { .. })
            | (PolicyArg::Lstm, PolicyKind::Lstm { .. })
            | (PolicyArg::Gru, PolicyKind::Gru { .. }) => c.policy.clone(),
            (p, _) => {
                let name = p.to_possible_value().expect("no skipped variants");
                source.flag("policy", "--policy");
                PolicyKind::named(name.get_name()).expect("every --policy has defaults")
            }
        };
    }
    if let Some(n) = args.iterations {
        c.iterations = n;
        source.flag("iterations", "--iterations");
    }
    if let Some(s) = args.seed {
        c.seed = s;
        source.flag("seed", "--seed");
    }
    if let Some(k) = args.episodes {
        c.algo.set_episodes(k)?;
        source.flag("algo.episodes", "--episodes");
    }
    if let Some(t) = args.threads {
        c.threads = t;
        source.flag("threads", "--threads");
    }
    Ok(())
}

/// The model path (`--out` or the default under `models/`), its folder created.
pub(super) fn model_path(args: &Args, cfg: &CheckedConfig, prefix: &str) -> Result<PathBuf> {
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from(format!(
            "models/{prefix}{}-{}.model",
            cfg.algo().name(),
            cfg.policy.name()
        ))
    });
    // The model and its sidecars (log, checkpoint) must all be replaceable before any is
    // written or any training spent.
    for p in [
        out.clone(),
        out.with_extension("csv"),
        out.with_extension("ckpt"),
    ] {
        crate::io::check_replaceable(&p)?;
    }
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    Ok(out)
}

/// What a run shows and logs as it goes: the progress bar with the validation score, the CSV
/// log beside the model, the first log error (reported once the run ends).
pub(super) struct Progress<'a> {
    bar: indicatif::ProgressBar,
    log: LogWriter,
    error: Option<Error>,
    best: f64,
    metric: &'a str,
    digits: usize,
}

impl<'a> Progress<'a> {
    pub(super) fn new(
        args: &Args,
        cfg: &CheckedConfig,
        out: &Path,
        metric: &'a str,
        digits: usize,
    ) -> Self {
        Progress {
            bar: progress_bar(args, cfg),
            log: LogWriter::new(&out.with_extension("csv")),
            error: None,
            best: f64::NEG_INFINITY,
            metric,
            digits,
        }
    }

    pub(super) fn record(&mut self, r: &IterationRecord) {
        let d = self.digits;
        if let Some(v) = r.validation {
            self.best = self.best.max(v);
        }
        self.bar.set_position(r.iteration as u64 + 1);
        self.bar.set_message(format!(
            "validation {} {}  best {:.d$}",
            self.metric,
            r.validation.map_or("-".into(), |v| format!("{v:.d$}")),
            self.best
        ));
        if !r.skipped.is_empty() {
            self.bar
                .println(format!("warning: update skipped: {}", r.skipped));
        }
        if let Err(e) = self.log.write(r) {
            self.error.get_or_insert(e);
        }
    }

    pub(super) fn finish(self) -> Result<()> {
        self.bar.finish_and_clear();
        self.error.map_or(Ok(()), Err)
    }
}

fn progress_bar(args: &Args, cfg: &CheckedConfig) -> indicatif::ProgressBar {
    if args.json {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(if cfg.algo() == Algo::Random {
            1
        } else {
            cfg.iterations as u64 + 1
        });
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} iterations  {msg}  [{elapsed} < {eta}]",
            )
            .expect("a valid template"),
        );
        b
    }
}

pub(super) fn train_options(
    args: &Args,
    out: &std::path::Path,
    inputs: Option<serde_json::Value>,
) -> Result<TrainOptions> {
    let ckpt = out.with_extension("ckpt");
    // A run stopped before its first checkpoint (in the recognizer's fit, before iteration 0
    // ended) has nothing to continue: starting over is then the uninterrupted run.
    let resume = if args.resume && ckpt.exists() {
        Some(Checkpoint::load(&ckpt)?)
    } else {
        if args.resume {
            eprintln!(
                "note: no checkpoint {}: the run starts from the beginning",
                ckpt.display()
            );
        }
        None
    };
    Ok(TrainOptions {
        checkpoint: Some(ckpt),
        checkpoint_every: args.checkpoint_every,
        resume,
        timings: Some(timings_path(out)),
        inputs,
    })
}

pub fn run(args: Args) -> Result<()> {
    if let (Some(env), Some(expert)) = (&args.env, &args.expert) {
        let (cfg, source) = control_config(&args.run)?;
        if args.print_config {
            out!(
                "{}",
                toml::to_string(&cfg).map_err(|e| Error::invalid(e.to_string()))?
            );
            return Ok(());
        }
        let cfg = cfg.check_in(&source)?;
        return run_control(&args, &cfg, env, expert);
    }
    if crate::treebank::TreebankFiles::looks_like(Path::new(&args.run.data)) {
        return super::train_treebank::run(&args);
    }
    let (parser, source) = config(&args.run)?;
    if args.print_config {
        out!("{}", parser.to_toml()?);
        return Ok(());
    }
    let parser = parser.check_in(&source)?;
    let cfg = &parser.train;
    let ds = Dataset::open(&args.run.data)?;
    let out = model_path(&args, cfg, "")?;
    // Classes by name: a resume on a dataset whose class list differs would read the gold
    // one-hots and the posteriors' units as other classes.
    let inputs = serde_json::json!({ "classes": ds.meta.classes });
    let options = train_options(&args, &out, Some(inputs))?;
    let mut progress = Progress::new(&args, cfg, &out, "UAS", 4);
    let (outcome, model) = train_parser(
        &ds,
        &parser,
        args.run.features,
        args.run.appearance,
        args.recognizer_cache.as_deref(),
        &options,
        |r| progress.record(r),
    )?;
    progress.finish()?;
    model.save(&out)?;
    if args.json {
        let mut v = serde_json::json!({
            "algo": cfg.algo().name(),
            "policy": cfg.policy.name(),
            "iterations": cfg.iterations,
            "inputs": Inputs { features: args.run.features, appearance: args.run.appearance }.name(),
            "best_iteration": outcome.best_iteration,
            "uas": {"train": outcome.train, "validation": outcome.validation, "test": outcome.test},
            "seconds": outcome.seconds,
            // The whole checked config, so that a report can say what each run was set to.
            "config": parser.unchecked().to_json()?,
        });
        // The temperature the posteriors were read at: chosen by the fit with "auto".
        let training = ParsingTraining::deserialize(&model.header.training);
        if let Some(clf) = training.ok().and_then(|t| t.recognizer) {
            v["recognizer_temperature"] = serde_json::json!(clf.temperature());
        }
        outln!("{v}");
    } else {
        outln!(
            "{} {} on {}: best iteration {} of {}: UAS train {:.4} validation {:.4} test {:.4} ({:.1} s) -> {}",
            cfg.algo().name(),
            cfg.policy.name(),
            ds.meta.name,
            outcome.best_iteration,
            cfg.iterations,
            outcome.train,
            outcome.validation,
            outcome.test,
            outcome.seconds,
            out.display()
        );
    }
    Ok(())
}

/// The expert of `file` for environment `id`: a DQN or a trained learner's model file (its
/// greedy policy, Q by roll-outs) for the discrete ones, a Gaussian policy for Hopper and
/// Walker.
fn load_expert(file: &Path, id: EnvId) -> Result<ControlExpert> {
    let (trained_on, expert): (EnvId, ControlExpert) = match id {
        EnvId::Hopper | EnvId::Walker => {
            let e = GaussianExpert::load(file)?;
            let on = e.env_id()?;
            let e: Arc<dyn ContinuousExpert> = Arc::new(e);
            (on, e.into())
        }
        _ => {
            let bytes = std::fs::read(file).map_err(|e| Error::io(file, e))?;
            if crate::nn::model::is_model_file(&bytes) {
                let e = LearnedExpert::load(file)?;
                let on = e.env.parse::<EnvId>().map_err(|err| {
                    Error::invalid(format!("{}: header: task: {err}", file.display()))
                })?;
                (on, Arc::new(e).into())
            } else {
                let e = DqnExpert::load(file)?;
                (e.env_id()?, Arc::new(e).into())
            }
        }
    };
    if !crate::control::expert_serves(trained_on.name(), id.name()) {
        return Err(Error::invalid(format!(
            "{}: the expert was trained on {}, not {}",
            file.display(),
            trained_on.name(),
            id.name()
        )));
    }
    Ok(expert)
}

/// `train --env`: the same learners on a control environment, with its expert.
fn run_control(args: &Args, cfg: &CheckedConfig, env: &str, expert: &Path) -> Result<()> {
    let id: EnvId = env.parse()?;
    let expert = load_expert(expert, id)?;
    let out = model_path(args, cfg, &format!("{}-", id.name().to_ascii_lowercase()))?;
    let options = train_options(args, &out, None)?;
    let mut progress = Progress::new(args, cfg, &out, "return", 2);
    let on_record = |r: &IterationRecord| progress.record(r);
    let h = args.horizon;
    let run = match id {
        EnvId::CartPole => train_control(&CartPole::new(), expert, h, cfg, &options, on_record)?,
        EnvId::Acrobot => train_control(&Acrobot::new(), expert, h, cfg, &options, on_record)?,
        EnvId::AcrobotPomdp => {
            train_control(&AcrobotPomdp::new(), expert, h, cfg, &options, on_record)?
        }
        EnvId::Hopper => train_control(&Hopper::new(), expert, h, cfg, &options, on_record)?,
        EnvId::Walker => train_control(&Walker::new(), expert, h, cfg, &options, on_record)?,
        EnvId::CartPolePomdp => {
            train_control(&CartPolePomdp::new(), expert, h, cfg, &options, on_record)?
        }
    };
    progress.finish()?;
    run.model.save(&out)?;
    let o = &run.outcome;
    if args.json {
        let v = serde_json::json!({
            "algo": cfg.algo().name(),
            "policy": cfg.policy.name(),
            "env": id.name(),
            "iterations": cfg.iterations,
            "best_iteration": o.best_iteration,
            "return": {"train": o.train, "validation": o.validation, "test": o.test},
            "expert_return": {"validation": run.expert_validation, "test": run.expert_test},
            "horizon": run.horizon,
            "distance": run.distance_test.map(|(l, e)| serde_json::json!({"test": l, "expert_test": e})),
            "seconds": o.seconds,
            "config": serde_json::to_value(cfg.get()).map_err(|e| Error::invalid(e.to_string()))?,
        });
        outln!("{v}");
    } else {
        outln!(
            "{} {} on {} (H = {}): best iteration {} of {}: return train {:.2} validation {:.2} test {:.2} (expert: validation {:.2} test {:.2}{}; {:.1} s) -> {}",
            cfg.algo().name(),
            cfg.policy.name(),
            id.name(),
            run.horizon,
            o.best_iteration,
            cfg.iterations,
            o.train,
            o.validation,
            o.test,
            run.expert_validation,
            run.expert_test,
            run.distance_test
                .map(|(l, e)| format!("; distance test {l:.3} m, expert {e:.3} m"))
                .unwrap_or_default(),
            o.seconds,
            out.display()
        );
    }
    Ok(())
}
