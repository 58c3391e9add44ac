//! Each algorithm's own settings: the config's `[algo]` section, tagged by `name`, with their
//! defaults (validated by `algo_check`).

use super::defaults::{aggrevated_adam, AGGREGATE_STEPS, ENTROPY};
pub use super::policy_improvement::{AdvantageSource, BoostingSettings, CpiSettings, NpgSettings};
use super::{Algo, AlphaSchedule};
use crate::error::{Error, Result};
use crate::nn::{AdamConfig, Architecture, Combine, Damping, MixtureConfig, NaturalConfig, Solver};
use serde::{Deserialize, Serialize};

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

/// The baseline b(s_t) a continuous task's AggreVaTeD subtracts from Q*(s_t, a_t).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SwitchBaseline {
    /// Eq. 8: none.
    None,
    /// Eq. 9: b(s) = w^T phi(s, t), phi = (s, s^2, t, t^2, t^3, 1), fitted by ridge on the
    /// switch states of the iterations before.
    Linear,
    /// Beyond the paper: the expert's own cost-to-go from the same state, Q*(s_t, pi*(s_t)),
    /// by one more roll-out per switch: then Q* - b is the expert's advantage A*(s_t, a_t),
    /// what Eq. 7 descends on a discrete task.
    Expert,
}

/// AggreVaTeD on a continuous task (the paper's Sec. 3.2, Eq. 8 and 9), and the behaviour
/// cloning it may start from: the `[algo.continuous]` table. The cloning applies to discrete
/// tasks too.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ContinuousSettings {
    /// Steps per trajectory at which the expert takes over after the learner's sampled
    /// action, each giving one Monte-Carlo Q*(s_t, a_t) (the paper: 1).
    pub switches: usize,
    /// What Q*(s_t, a_t) is centred by: `linear` (Eq. 9), `none` (Eq. 8) or `expert`.
    pub baseline: SwitchBaseline,
    /// The baseline's ridge.
    pub ridge: f64,
    /// The first iterations clone the expert (maximum likelihood of its actions on K = episodes
    /// demonstrations from fixed start states: the paper's initialisation on Hopper and
    /// Walker) before AggreVaTeD's own; 0: none.
    pub clone_iterations: usize,
    /// Adam steps per cloning iteration on its demonstrations (1: one step, as each of SL's
    /// iterations takes).
    pub clone_steps: usize,
}

impl Default for ContinuousSettings {
    fn default() -> Self {
        ContinuousSettings {
            switches: 1,
            baseline: SwitchBaseline::Linear,
            ridge: 1e-5,
            clone_iterations: 0,
            clone_steps: 1,
        }
    }
}

fn is_default_continuous(c: &ContinuousSettings) -> bool {
    *c == ContinuousSettings::default()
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
    /// A continuous task's gradient and the behaviour cloning before.
    #[serde(skip_serializing_if = "is_default_continuous")]
    pub continuous: ContinuousSettings,
}

impl Default for AggrevatedSettings {
    fn default() -> Self {
        AggrevatedSettings {
            episodes: 50,
            alpha: default_alpha(),
            entropy: ENTROPY,
            steps: 1,
            adam: aggrevated_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            input_dropout: 0.0,
            continuous: ContinuousSettings::default(),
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
    #[serde(skip_serializing_if = "is_default_continuous")]
    pub continuous: ContinuousSettings,
}

impl Default for NaturalSettings {
    fn default() -> Self {
        NaturalSettings {
            episodes: 50,
            alpha: default_alpha(),
            entropy: ENTROPY,
            steps: 1,
            natural: NaturalConfig {
                lambda: 1.0,
                max_kl: 0.02,
                solver: Solver::Woodbury,
                line_search: 10,
                expand: false,
                damping: Damping::Diagonal,
            },
            continuous: ContinuousSettings::default(),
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

/// The baseline b_t a policy-gradient learner subtracts from the cost-to-go G_t.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RlBaseline {
    /// The batch's mean G_t at step t, over the episodes that reach it.
    #[default]
    Mean,
    /// b(s) = w^T phi(s, t), phi = (s, s^2, t, t^2, t^3, 1), fitted by ridge on the iteration
    /// before's returns (rllab's linear feature baseline; the mean on the first iteration).
    Linear,
}

fn is_mean(b: &RlBaseline) -> bool {
    *b == RlBaseline::Mean
}

/// REINFORCE from scratch with the episode cost and a baseline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RlSettings {
    pub episodes: usize,
    pub adam: AdamConfig,
    pub lr_final: f64,
    pub weight_decay: f64,
    #[serde(skip_serializing_if = "is_mean")]
    pub baseline: RlBaseline,
}

impl Default for RlSettings {
    fn default() -> Self {
        RlSettings {
            episodes: 50,
            adam: reinforce_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            baseline: RlBaseline::Mean,
        }
    }
}

/// Truncated natural policy gradient (TNPG; Duan et al. 2016): REINFORCE's gradient with the
/// linear baseline, preconditioned by the Fisher of the K trajectories' score vectors (a few
/// conjugate-gradient iterations) and scaled to a KL bound, with no line search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TnpgSettings {
    pub episodes: usize,
    pub baseline: RlBaseline,
    pub natural: NaturalConfig,
}

impl Default for TnpgSettings {
    fn default() -> Self {
        TnpgSettings {
            episodes: 50,
            baseline: RlBaseline::Linear,
            natural: NaturalConfig {
                lambda: 0.1,
                max_kl: 0.01,
                solver: Solver::Cg { iters: 10 },
                line_search: 0,
                expand: false,
                damping: Damping::Identity,
            },
        }
    }
}

/// DAgger: the roll-in's states labelled by the expert's action, aggregated, retrained on.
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
            steps: AGGREGATE_STEPS,
            adam: aggrevated_adam(),
            lr_final: 1.0,
            weight_decay: 0.0,
            input_dropout: 0.0,
        }
    }
}

/// AggreVaTe: the roll-in's states labelled with the expert's cost-to-go of every action,
/// aggregated, retrained on by the cost-sensitive loss. DAgger's keys, and an entropy bonus.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AggrevateSettings {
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
    /// The entropy bonus tau, as AggreVaTeD's: the expected-cost loss saturates on a wrong
    /// action without it, as Eq. 7 does.
    pub entropy: f64,
}

impl Default for AggrevateSettings {
    fn default() -> Self {
        let d = DaggerSettings::default();
        AggrevateSettings {
            episodes: d.episodes,
            alpha: d.alpha,
            steps: d.steps,
            adam: d.adam,
            lr_final: d.lr_final,
            weight_decay: d.weight_decay,
            input_dropout: d.input_dropout,
            entropy: AggrevatedSettings::default().entropy,
        }
    }
}

impl AggrevateSettings {
    /// The aggregation's settings, which AggreVaTe shares with DAgger, and its entropy bonus.
    pub fn parts(&self) -> (DaggerSettings, f64) {
        let shared = DaggerSettings {
            episodes: self.episodes,
            alpha: self.alpha,
            steps: self.steps,
            adam: self.adam.clone(),
            lr_final: self.lr_final,
            weight_decay: self.weight_decay,
            input_dropout: self.input_dropout,
        };
        (shared, self.entropy)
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
    Tnpg(TnpgSettings),
    Dagger(DaggerSettings),
    Aggrevate(AggrevateSettings),
    Cpi(CpiSettings),
    Boosting(BoostingSettings),
    Npg(NpgSettings),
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
            Algo::Tnpg => AlgoConfig::Tnpg(Default::default()),
            Algo::Dagger => AlgoConfig::Dagger(Default::default()),
            Algo::Aggrevate => AlgoConfig::Aggrevate(Default::default()),
            Algo::Cpi => AlgoConfig::Cpi(Default::default()),
            Algo::Boosting => AlgoConfig::Boosting(Default::default()),
            Algo::Npg => AlgoConfig::Npg(Default::default()),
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
            AlgoConfig::Tnpg(_) => Algo::Tnpg,
            AlgoConfig::Dagger(_) => Algo::Dagger,
            AlgoConfig::Aggrevate(_) => Algo::Aggrevate,
            AlgoConfig::Cpi(_) => Algo::Cpi,
            AlgoConfig::Boosting(_) => Algo::Boosting,
            AlgoConfig::Npg(_) => Algo::Npg,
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
            AlgoConfig::Tnpg(s) => Some(s.episodes),
            AlgoConfig::Dagger(s) => Some(s.episodes),
            AlgoConfig::Aggrevate(s) => Some(s.episodes),
            AlgoConfig::Cpi(s) => Some(s.episodes),
            AlgoConfig::Boosting(s) => Some(s.episodes),
            AlgoConfig::Npg(s) => Some(s.episodes),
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
            AlgoConfig::Tnpg(s) => s.episodes = k,
            AlgoConfig::Dagger(s) => s.episodes = k,
            AlgoConfig::Aggrevate(s) => s.episodes = k,
            AlgoConfig::Cpi(s) => s.episodes = k,
            AlgoConfig::Boosting(s) => s.episodes = k,
            AlgoConfig::Npg(s) => s.episodes = k,
            AlgoConfig::Random(_) => {
                return Err(Error::invalid(
                    "the random baseline reads no episodes (K): it learns nothing",
                ))
            }
        }
        Ok(())
    }

    /// The architecture this algorithm trains on a base policy `base`: for CPI and boosting a
    /// mixture of `iterations + 1` copies of it (the initial policy and one classifier or
    /// regressor per iteration), else `base` itself.
    pub fn trained_architecture(&self, base: Architecture, iterations: usize) -> Architecture {
        match self {
            AlgoConfig::Cpi(_) => Architecture::Mixture(MixtureConfig {
                base: Box::new(base),
                slots: iterations + 1,
                combine: Combine::Probabilities,
            }),
            AlgoConfig::Boosting(_) => Architecture::Mixture(MixtureConfig {
                base: Box::new(base),
                slots: iterations + 1,
                combine: Combine::Logits,
            }),
            _ => base,
        }
    }
}
