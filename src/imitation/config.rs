//! Training hyperparameters, validated once before training into a [`CheckedConfig`].
//!
//! What every run shares (iterations, seed, threads, the policy, evaluation) sits at the top;
//! each algorithm's own settings sit in the `[algo]` section, tagged by `name`, so that a
//! config holds only what its algorithm reads (as linfa's per-algorithm parameter sets).
//! Applications keep their own sections (the parser's `[parsing]`, the recognizer's
//! `[recognizer]`) and take them out before this config is read (see [`ConfigFile`]).

use crate::error::{Error, Result};
use crate::nn::{AdamConfig, Damping, NaturalConfig, NaturalGradient, Solver};
use serde::{Deserialize, Serialize};

mod file;
pub use file::ConfigFile;

/// The learning algorithms (the paper's AggreVaTeD and its baselines).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// AggreVaTeD with the full-information gradient (Eq. 7) and Adam.
    Aggrevated,
    /// AggreVaTeD preconditioned by the Fisher of the K trajectories, KL-bounded step.
    AggrevatedNatural,
    /// Behaviour cloning on the expert's own trajectories.
    Sl,
    /// Behaviour cloning, then REINFORCE from the cloned policy.
    SlRl,
    /// REINFORCE from scratch with the episode cost and a baseline.
    Rl,
    /// DAgger: aggregate learner-visited states labelled by the expert, retrain.
    Dagger,
    /// Uniformly random legal actions.
    Random,
}

impl Algo {
    pub const ALL: [Algo; 7] = [
        Algo::Aggrevated,
        Algo::AggrevatedNatural,
        Algo::Sl,
        Algo::SlRl,
        Algo::Rl,
        Algo::Dagger,
        Algo::Random,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Algo::Aggrevated => "aggrevated",
            Algo::AggrevatedNatural => "aggrevated-natural",
            Algo::Sl => "sl",
            Algo::SlRl => "sl-rl",
            Algo::Rl => "rl",
            Algo::Dagger => "dagger",
            Algo::Random => "random",
        }
    }

    pub fn named(name: &str) -> Option<Algo> {
        Algo::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// Roll-in mixture weight of the expert at iteration n: `initial * decay^n` (-> 0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AlphaSchedule {
    pub initial: f64,
    pub decay: f64,
}

impl AlphaSchedule {
    pub fn at(&self, iteration: usize) -> f64 {
        self.initial * self.decay.powi(iteration as i32)
    }
}

/// An Adam learner's step-size schedule: a cosine from the configured rate at iteration 1 to
/// `lr_final` times it at the last, and decoupled weight decay (AdamW) that follows the rate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Schedule {
    pub lr_final: f64,
    pub weight_decay: f64,
    pub iterations: usize,
}

impl Schedule {
    /// The learning-rate factor at iteration `n` (1 ..= iterations).
    pub fn lr_factor(&self, n: usize) -> f64 {
        let f = self.lr_final;
        if f == 1.0 {
            return 1.0;
        }
        let last = self.iterations.max(2) - 1;
        let t = (n.saturating_sub(1) as f64 / last as f64).min(1.0);
        f + (1.0 - f) * 0.5 * (1.0 + (std::f64::consts::PI * t).cos())
    }

    /// How iteration `n`'s steps of an optimizer with `adam`'s rate are scaled.
    pub fn at(&self, n: usize, adam: &AdamConfig) -> StepScale {
        let lr = self.lr_factor(n);
        StepScale {
            lr,
            decay: self.weight_decay * adam.lr * lr,
        }
    }
}

/// How an iteration's optimizer steps are scaled: the learning-rate schedule's factor, and the
/// decoupled weight decay fraction (which follows the learning rate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepScale {
    pub lr: f64,
    pub decay: f64,
}

fn aggrevated_adam() -> AdamConfig {
    AdamConfig {
        lr: 3e-3,
        clip_norm: Some(10.0),
        ..AdamConfig::default()
    }
}

fn reinforce_adam() -> AdamConfig {
    AdamConfig {
        lr: 1e-3,
        clip_norm: Some(10.0),
        ..AdamConfig::default()
    }
}

fn default_alpha() -> AlphaSchedule {
    AlphaSchedule {
        initial: 1.0,
        decay: 0.8,
    }
}

/// Left out of serialised configs at its default, as settings beyond the paper are.
fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Regular AggreVaTeD (Eq. 7 with Adam).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AggrevatedSettings {
    /// Trajectories per iteration (K).
    pub episodes: usize,
    /// Expert weight in the roll-in.
    pub alpha: AlphaSchedule,
    /// Entropy bonus tau of the objective, sum_a pi A - tau H(pi) (0: the paper's Eq. 7
    /// exactly): without it the softmax saturates on wrong actions.
    pub entropy: f64,
    /// Adam steps per iteration on the iteration's states (the paper: 1); further steps refit
    /// the same states, since Eq. 7 is a cost-sensitive loss that holds for any policy.
    pub steps: usize,
    pub adam: AdamConfig,
    /// The cosine learning-rate schedule's final factor ([`Schedule`]); 1: constant (the paper).
    pub lr_final: f64,
    /// Decoupled weight decay per step, times the learning rate; 0: none.
    pub weight_decay: f64,
    /// Inverted dropout on the policy's inputs in the Adam steps (not on a seq2seq policy's
    /// pointer positions; roll-outs and evaluation read clean inputs); 0: none (the paper).
    #[serde(skip_serializing_if = "is_zero")]
    pub input_dropout: f64,
}

impl Default for AggrevatedSettings {
    fn default() -> Self {
        AggrevatedSettings {
            episodes: 50,
            alpha: default_alpha(),
            entropy: 0.2,
            steps: 1,
            adam: aggrevated_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            input_dropout: 0.0,
        }
    }
}

/// AggreVaTeD with the natural gradient: the Fisher of the K trajectories, a KL-bounded step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NaturalSettings {
    pub episodes: usize,
    pub alpha: AlphaSchedule,
    pub entropy: f64,
    /// KL-bounded steps per iteration on the iteration's states (the paper: 1), each with the
    /// gradient and Fisher at the current parameters (the log's `kl` is their sum).
    pub steps: usize,
    /// Damping by the Fisher's diagonal with lambda 1 by default: the K-rank Fisher is a poor
    /// estimate, and more damping leans on its diagonal.
    pub natural: NaturalConfig,
}

impl Default for NaturalSettings {
    fn default() -> Self {
        NaturalSettings {
            episodes: 50,
            alpha: default_alpha(),
            entropy: 0.2,
            steps: 1,
            natural: NaturalConfig {
                lambda: 1.0,
                max_kl: 0.02,
                solver: Solver::Woodbury,
                line_search: 10,
                expand: false,
                damping: Damping::Diagonal,
            },
        }
    }
}

/// Behaviour cloning on the expert's trajectories.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlSettings {
    pub episodes: usize,
    pub adam: AdamConfig,
    pub lr_final: f64,
    pub weight_decay: f64,
    #[serde(skip_serializing_if = "is_zero")]
    pub input_dropout: f64,
}

impl Default for SlSettings {
    fn default() -> Self {
        SlSettings {
            episodes: 50,
            adam: aggrevated_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            input_dropout: 0.0,
        }
    }
}

/// Behaviour cloning for `sl_iterations`, then REINFORCE from the cloned policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlRlSettings {
    pub episodes: usize,
    /// Iterations of behaviour cloning before REINFORCE; below the run's iterations.
    pub sl_iterations: usize,
    /// Adam of the behaviour-cloning phase.
    pub adam: AdamConfig,
    /// Adam of the REINFORCE phase, usually with a smaller step.
    pub rl_adam: AdamConfig,
    pub lr_final: f64,
    pub weight_decay: f64,
    /// Input dropout of the behaviour-cloning phase.
    #[serde(skip_serializing_if = "is_zero")]
    pub input_dropout: f64,
}

impl Default for SlRlSettings {
    fn default() -> Self {
        SlRlSettings {
            episodes: 50,
            sl_iterations: 20,
            adam: aggrevated_adam(),
            rl_adam: reinforce_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            input_dropout: 0.0,
        }
    }
}

/// REINFORCE from scratch with the episode cost and a baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RlSettings {
    pub episodes: usize,
    pub adam: AdamConfig,
    pub lr_final: f64,
    pub weight_decay: f64,
}

impl Default for RlSettings {
    fn default() -> Self {
        RlSettings {
            episodes: 50,
            adam: reinforce_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
        }
    }
}

/// DAgger: the roll-in's states labelled by the expert, aggregated, retrained on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DaggerSettings {
    pub episodes: usize,
    /// Expert weight (beta) in the roll-in.
    pub alpha: AlphaSchedule,
    /// Gradient steps on the aggregated data per iteration.
    pub steps: usize,
    pub adam: AdamConfig,
    pub lr_final: f64,
    pub weight_decay: f64,
    #[serde(skip_serializing_if = "is_zero")]
    pub input_dropout: f64,
}

impl Default for DaggerSettings {
    fn default() -> Self {
        DaggerSettings {
            episodes: 50,
            alpha: default_alpha(),
            steps: 20,
            adam: aggrevated_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            input_dropout: 0.0,
        }
    }
}

/// The uniformly random baseline reads no setting.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomSettings {}

/// The algorithm and its own settings: the config's `[algo]` section, tagged by `name`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "kebab-case")]
pub enum AlgoConfig {
    Aggrevated(AggrevatedSettings),
    AggrevatedNatural(NaturalSettings),
    Sl(SlSettings),
    SlRl(SlRlSettings),
    Rl(RlSettings),
    Dagger(DaggerSettings),
    Random(RandomSettings),
}

impl AlgoConfig {
    /// `algo` with its default settings.
    pub fn default_for(algo: Algo) -> AlgoConfig {
        match algo {
            Algo::Aggrevated => AlgoConfig::Aggrevated(Default::default()),
            Algo::AggrevatedNatural => AlgoConfig::AggrevatedNatural(Default::default()),
            Algo::Sl => AlgoConfig::Sl(Default::default()),
            Algo::SlRl => AlgoConfig::SlRl(Default::default()),
            Algo::Rl => AlgoConfig::Rl(Default::default()),
            Algo::Dagger => AlgoConfig::Dagger(Default::default()),
            Algo::Random => AlgoConfig::Random(RandomSettings {}),
        }
    }

    pub fn algo(&self) -> Algo {
        match self {
            AlgoConfig::Aggrevated(_) => Algo::Aggrevated,
            AlgoConfig::AggrevatedNatural(_) => Algo::AggrevatedNatural,
            AlgoConfig::Sl(_) => Algo::Sl,
            AlgoConfig::SlRl(_) => Algo::SlRl,
            AlgoConfig::Rl(_) => Algo::Rl,
            AlgoConfig::Dagger(_) => Algo::Dagger,
            AlgoConfig::Random(_) => Algo::Random,
        }
    }

    /// Trajectories per iteration (K); none for the random baseline.
    pub fn episodes(&self) -> Option<usize> {
        match self {
            AlgoConfig::Aggrevated(s) => Some(s.episodes),
            AlgoConfig::AggrevatedNatural(s) => Some(s.episodes),
            AlgoConfig::Sl(s) => Some(s.episodes),
            AlgoConfig::SlRl(s) => Some(s.episodes),
            AlgoConfig::Rl(s) => Some(s.episodes),
            AlgoConfig::Dagger(s) => Some(s.episodes),
            AlgoConfig::Random(_) => None,
        }
    }

    /// Sets K; an error for the random baseline, which rolls nothing out to learn from.
    pub fn set_episodes(&mut self, k: usize) -> Result<()> {
        match self {
            AlgoConfig::Aggrevated(s) => s.episodes = k,
            AlgoConfig::AggrevatedNatural(s) => s.episodes = k,
            AlgoConfig::Sl(s) => s.episodes = k,
            AlgoConfig::SlRl(s) => s.episodes = k,
            AlgoConfig::Rl(s) => s.episodes = k,
            AlgoConfig::Dagger(s) => s.episodes = k,
            AlgoConfig::Random(_) => {
                return Err(Error::invalid(
                    "the random baseline reads no episodes (K): it learns nothing",
                ))
            }
        }
        Ok(())
    }
}

/// Everything that defines a training run besides the data and the application's own
/// sections (with the seed, a run is reproducible from it). Unknown keys are errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    pub iterations: usize,
    pub seed: u64,
    /// Threads for the run: roll-ins and evaluation, and the pool of Rayon's loops
    /// (`train::with_threads`).
    pub threads: usize,
    /// Evaluate on validation and test every this many iterations (and at the end).
    pub eval_every: usize,
    /// Polyak averaging: when set to a decay beta in (0, 1), the policy evaluated, selected and
    /// returned is the exponential moving average of the iterates, a <- beta a + (1 - beta)
    /// theta (the learner itself steps theta as before). 0: the iterate itself (the paper).
    #[serde(skip_serializing_if = "is_zero")]
    pub average: f64,
    pub policy: crate::imitation::PolicyKind,
    pub algo: AlgoConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            iterations: 200,
            seed: 1,
            threads: 2,
            eval_every: 1,
            average: 0.0,
            policy: crate::imitation::PolicyKind::Seq2Seq {
                hidden: 64,
                attention: false,
            },
            algo: AlgoConfig::default_for(Algo::Aggrevated),
        }
    }
}

impl TrainConfig {
    pub fn algo(&self) -> Algo {
        self.algo.algo()
    }

    /// The default config with `algo`'s default settings.
    pub fn for_algo(algo: Algo) -> TrainConfig {
        TrainConfig {
            algo: AlgoConfig::default_for(algo),
            ..TrainConfig::default()
        }
    }

    /// Validates every hyperparameter once, before training.
    pub fn check(self) -> Result<CheckedConfig> {
        let bad = |m: String| Err(Error::invalid(format!("config: {m}")));
        if self.iterations == 0 {
            return bad("iterations must be at least 1".into());
        }
        if self.threads == 0 {
            return bad("threads must be at least 1".into());
        }
        if self.eval_every == 0 {
            return bad("eval_every must be at least 1".into());
        }
        if !(0.0..1.0).contains(&self.average) {
            return bad(format!(
                "average must be a decay in [0, 1) (0: no averaging), got {}",
                self.average
            ));
        }
        match &self.policy {
            crate::imitation::PolicyKind::Seq2Seq { hidden, .. }
            | crate::imitation::PolicyKind::Bilstm { hidden, .. }
                if *hidden == 0 =>
            {
                return bad(format!("{} hidden must be positive", self.policy.name()))
            }
            crate::imitation::PolicyKind::Mlp { hidden } if hidden.contains(&0) => {
                return bad("MLP hidden widths must be positive".into())
            }
            _ => {}
        }
        let natural = check_algo(&self.algo, self.iterations)
            .map_err(|m| Error::invalid(format!("config: algo ({}): {m}", self.algo().name())))?;
        Ok(CheckedConfig {
            config: self,
            natural,
        })
    }
}

fn check_episodes(k: usize) -> std::result::Result<(), String> {
    if k == 0 {
        return Err("episodes (K) must be at least 1".into());
    }
    Ok(())
}

fn check_alpha(a: &AlphaSchedule) -> std::result::Result<(), String> {
    if !(0.0..=1.0).contains(&a.initial) || !(0.0..=1.0).contains(&a.decay) {
        return Err(format!(
            "alpha initial {} and decay {} must be in [0, 1]",
            a.initial, a.decay
        ));
    }
    Ok(())
}

fn check_entropy(tau: f64) -> std::result::Result<(), String> {
    if !(tau.is_finite() && tau >= 0.0) {
        return Err(format!("entropy must be finite and >= 0, got {tau}"));
    }
    Ok(())
}

fn check_steps(steps: usize) -> std::result::Result<(), String> {
    if steps == 0 {
        return Err("steps must be at least 1".into());
    }
    Ok(())
}

/// Adam settings with the schedule and input dropout that go with them.
fn check_adam(
    adams: &[(&str, &AdamConfig)],
    lr_final: f64,
    weight_decay: f64,
    input_dropout: f64,
) -> std::result::Result<(), String> {
    for (name, adam) in adams {
        adam.build(1).map_err(|e| format!("{name}: {e}"))?;
    }
    if !(input_dropout >= 0.0 && input_dropout < 1.0) {
        return Err(format!(
            "input_dropout must be in [0, 1), got {input_dropout}"
        ));
    }
    if !(lr_final > 0.0 && lr_final <= 1.0) {
        return Err(format!("lr_final must be in (0, 1], got {lr_final}"));
    }
    if !(weight_decay.is_finite() && weight_decay >= 0.0) {
        return Err(format!(
            "weight_decay must be finite and >= 0, got {weight_decay}"
        ));
    }
    let lr = adams.iter().map(|(_, a)| a.lr).fold(0.0, f64::max);
    if weight_decay * lr >= 1.0 {
        return Err(format!(
            "weight_decay {weight_decay} times the learning rate must stay below 1"
        ));
    }
    Ok(())
}

/// Checks `algo`'s settings for a run of `iterations`; builds the natural gradient's solver.
fn check_algo(
    algo: &AlgoConfig,
    iterations: usize,
) -> std::result::Result<Option<NaturalGradient>, String> {
    match algo {
        AlgoConfig::Aggrevated(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_entropy(s.entropy)?;
            check_steps(s.steps)?;
            check_adam(
                &[("adam", &s.adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
        }
        AlgoConfig::AggrevatedNatural(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_entropy(s.entropy)?;
            check_steps(s.steps)?;
            let ng = s.natural.build().map_err(|e| format!("natural: {e}"))?;
            return Ok(Some(ng));
        }
        AlgoConfig::Sl(s) => {
            check_episodes(s.episodes)?;
            check_adam(
                &[("adam", &s.adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
        }
        AlgoConfig::SlRl(s) => {
            check_episodes(s.episodes)?;
            check_adam(
                &[("adam", &s.adam), ("rl_adam", &s.rl_adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
            if s.sl_iterations >= iterations {
                return Err(format!(
                    "sl_iterations ({}) must be below iterations ({iterations})",
                    s.sl_iterations
                ));
            }
        }
        AlgoConfig::Rl(s) => {
            check_episodes(s.episodes)?;
            check_adam(&[("adam", &s.adam)], s.lr_final, s.weight_decay, 0.0)?;
        }
        AlgoConfig::Dagger(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_steps(s.steps)?;
            check_adam(
                &[("adam", &s.adam)],
                s.lr_final,
                s.weight_decay,
                s.input_dropout,
            )?;
        }
        AlgoConfig::Random(_) => {}
    }
    Ok(None)
}

/// A validated [`TrainConfig`]; only [`TrainConfig::check`] makes one.
#[derive(Clone, Debug)]
pub struct CheckedConfig {
    config: TrainConfig,
    natural: Option<NaturalGradient>,
}

impl CheckedConfig {
    pub fn get(&self) -> &TrainConfig {
        &self.config
    }

    /// The natural gradient's solver, for `aggrevated-natural`.
    pub fn natural(&self) -> Option<&NaturalGradient> {
        self.natural.as_ref()
    }

    /// The step-size schedule of an Adam learner with these settings over this run.
    pub fn schedule(&self, lr_final: f64, weight_decay: f64) -> Schedule {
        Schedule {
            lr_final,
            weight_decay,
            iterations: self.config.iterations,
        }
    }
}

impl std::ops::Deref for CheckedConfig {
    type Target = TrainConfig;
    fn deref(&self) -> &TrainConfig {
        &self.config
    }
}
