//! Training hyperparameters, validated once before training into a [`CheckedConfig`].
//!
//! What every run shares (iterations, seed, threads, the policy, evaluation) sits at the top;
//! each algorithm's own settings sit in the `[algo]` section, tagged by `name`, so that a
//! config holds only what its algorithm reads (as linfa's per-algorithm parameter sets).
//! Applications keep their own sections (the parser's `[parsing]`, the recognizer's
//! `[recognizer]`) and take them out before this config is read (see [`ConfigFile`]).

use crate::error::Result;
use crate::nn::{AdamConfig, NaturalGradient};
use serde::{Deserialize, Serialize};

mod algo;
mod algo_check;
mod defaults;
mod file;
pub mod layout;
mod place;
mod policy_improvement;
pub use algo::{
    AdvantageSource, AggrevatedSettings, AlgoConfig, BoostingSettings, ContinuousSettings,
    CpiSettings, DaggerSettings, NaturalSettings, NpgSettings, RandomSettings, RlBaseline,
    RlSettings, SlRlSettings, SlSettings, SwitchBaseline, TnpgSettings,
};
pub use file::ConfigFile;
pub use place::{ConfigSource, KeyError};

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
    /// Truncated natural policy gradient: REINFORCE's gradient, a KL-bounded natural step.
    Tnpg,
    /// DAgger: aggregate learner-visited states labelled by the expert, retrain.
    Dagger,
    /// AggreVaTe (Ross & Bagnell 2014): aggregate learner-visited states labelled with the
    /// expert's cost-to-go of every action, retrain on the cost-sensitive aggregate.
    Aggrevate,
    /// Conservative policy iteration (Kakade & Langford 2002): a mixture of the iterations'
    /// classifiers, each fitted to the current advantages, mixed in with step 1 / (n + 1).
    Cpi,
    /// Policy boosting: the softmax of the initial logits minus eta times the sum of the
    /// iterations' regressors of the expert's advantages.
    Boosting,
    /// The natural policy gradient with compatible features (Kakade 2001).
    Npg,
    /// Uniformly random legal actions.
    Random,
}

impl Algo {
    pub const ALL: [Algo; 12] = [
        Algo::Aggrevated,
        Algo::AggrevatedNatural,
        Algo::Sl,
        Algo::SlRl,
        Algo::Rl,
        Algo::Tnpg,
        Algo::Dagger,
        Algo::Aggrevate,
        Algo::Cpi,
        Algo::Boosting,
        Algo::Npg,
        Algo::Random,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Algo::Aggrevated => "aggrevated",
            Algo::AggrevatedNatural => "aggrevated-natural",
            Algo::Sl => "sl",
            Algo::SlRl => "sl-rl",
            Algo::Rl => "rl",
            Algo::Tnpg => "tnpg",
            Algo::Dagger => "dagger",
            Algo::Aggrevate => "aggrevate",
            Algo::Cpi => "cpi",
            Algo::Boosting => "boosting",
            Algo::Npg => "npg",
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

/// Left out of serialised configs at its default, as settings beyond the paper are.
fn is_zero(v: &f64) -> bool {
    *v == 0.0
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

    /// Validates every hyperparameter once, before training; errors name the key at fault.
    pub fn check(self) -> Result<CheckedConfig> {
        self.checked().map_err(KeyError::unplaced)
    }

    /// [`Self::check`] for a config read from `source`: errors name where the key was given.
    pub fn check_in(self, source: &ConfigSource) -> Result<CheckedConfig> {
        self.checked().map_err(|e| source.place(e))
    }

    /// [`Self::check`], its error by key, to be placed where the key was given.
    pub fn checked(self) -> std::result::Result<CheckedConfig, KeyError> {
        let at_least_one = |key: &str| Err(KeyError::new(key, format!("{key} must be at least 1")));
        if self.iterations == 0 {
            return at_least_one("iterations");
        }
        if self.threads == 0 {
            return at_least_one("threads");
        }
        if self.eval_every == 0 {
            return at_least_one("eval_every");
        }
        if !(0.0..1.0).contains(&self.average) {
            return Err(KeyError::new(
                "average",
                format!(
                    "average must be a decay in [0, 1) (0: no averaging), got {}",
                    self.average
                ),
            ));
        }
        check_size("threads", self.threads, MAX_THREADS, "a thread each")
            .map_err(|m| KeyError::new("threads", m))?;
        let hidden = |m: String| KeyError::new("policy.hidden", m);
        match &self.policy {
            crate::imitation::PolicyKind::Seq2Seq { hidden: h, .. }
            | crate::imitation::PolicyKind::Bilstm { hidden: h, .. }
                if *h == 0 =>
            {
                return Err(hidden(format!(
                    "{} hidden must be positive",
                    self.policy.name()
                )))
            }
            crate::imitation::PolicyKind::Mlp { hidden: h } if h.contains(&0) => {
                return Err(hidden("MLP hidden widths must be positive".into()))
            }
            crate::imitation::PolicyKind::Seq2Seq { hidden: h, .. }
            | crate::imitation::PolicyKind::Bilstm { hidden: h, .. } => {
                check_size("policy.hidden", *h, MAX_WIDTH, WIDTH_WHY).map_err(hidden)?;
            }
            crate::imitation::PolicyKind::Mlp { hidden: h } => {
                check_widths("policy.hidden", h).map_err(hidden)?;
            }
            _ => {}
        }
        // The algorithm's name stays in the message: a key of `[algo]` depends on it.
        let natural = algo_check::check(&self.algo, self.iterations).map_err(|e| {
            let msg = format!("algo ({}): {}", self.algo().name(), e.message());
            e.with_message(msg)
        })?;
        Ok(CheckedConfig {
            config: self,
            natural,
        })
    }
}

/// The widest layer a config may ask for: weights grow as its square (an LSTM's recurrent
/// matrix is 4·4096² floats, 256 MB; the table's runs use 64), and `hidden = 1000000000`
/// panicked with "capacity overflow" allocating them.
pub const MAX_WIDTH: usize = 4096;
pub const WIDTH_WHY: &str = "weights grow as its square: 4096 is 256 MB an LSTM matrix";
/// Episodes of one iteration, each held with its trajectory until the update
/// (`episodes = 1000000000000` aborted allocating 8 TB of indices).
pub const MAX_EPISODES: usize = 1_000_000;
/// Worker threads (one stack each).
pub const MAX_THREADS: usize = 1024;

/// `key = value` against an explicit `limit`, with the reason for the message.
pub fn check_size(
    key: &str,
    value: usize,
    limit: usize,
    why: &str,
) -> std::result::Result<(), String> {
    if value > limit {
        return Err(format!(
            "{key} = {value} is above the limit {limit} ({why})"
        ));
    }
    Ok(())
}

/// The layer widths of a network's `key` (`hidden = [...]`): each within [`MAX_WIDTH`], and
/// at most 64 layers.
pub fn check_widths(key: &str, widths: &[usize]) -> std::result::Result<(), String> {
    for &w in widths {
        check_size(key, w, MAX_WIDTH, WIDTH_WHY)?;
    }
    check_size(&format!("{key} (layers)"), widths.len(), 64, "a layer each")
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
