//! Each algorithm's own settings: the config's `[algo]` section, tagged by `name`, with their
//! defaults and their validation.

use super::place::KeyError;
use super::{Algo, AlphaSchedule};
use crate::error::{Error, Result};
use crate::nn::{AdamConfig, Damping, NaturalConfig, NaturalGradient, Solver};
use serde::{Deserialize, Serialize};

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

/// A failed check of `[algo]`: the key under it, dotted, and the message.
type Checked<T = ()> = std::result::Result<T, KeyError>;

fn bad<T>(key: &str, msg: String) -> Checked<T> {
    Err(KeyError::new(format!("algo.{key}"), msg))
}

fn check_continuous(c: &ContinuousSettings, iterations: usize) -> Checked {
    if c.switches == 0 {
        return bad(
            "continuous.switches",
            "continuous.switches must be at least 1".into(),
        );
    }
    if !(c.ridge.is_finite() && c.ridge > 0.0) {
        let m = format!("continuous.ridge must be positive, got {}", c.ridge);
        return bad("continuous.ridge", m);
    }
    if c.clone_steps == 0 {
        let m = "continuous.clone_steps must be at least 1".into();
        return bad("continuous.clone_steps", m);
    }
    if c.clone_iterations >= iterations {
        let m = format!(
            "continuous.clone_iterations ({}) must be below iterations ({iterations})",
            c.clone_iterations
        );
        return Err(KeyError::new("algo.continuous.clone_iterations", m).or_at("iterations"));
    }
    Ok(())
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
            entropy: 0.2,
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
    Tnpg(TnpgSettings),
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
            Algo::Tnpg => AlgoConfig::Tnpg(Default::default()),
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
            AlgoConfig::Tnpg(_) => Algo::Tnpg,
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
            AlgoConfig::Tnpg(s) => Some(s.episodes),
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
            AlgoConfig::Tnpg(s) => s.episodes = k,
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

fn check_episodes(k: usize) -> Checked {
    if k == 0 {
        return bad("episodes", "episodes (K) must be at least 1".into());
    }
    super::check_size(
        "episodes",
        k,
        super::MAX_EPISODES,
        "an iteration holds every episode's trajectory",
    )
    .or_else(|m| bad("episodes", m))
}

fn check_alpha(a: &AlphaSchedule) -> Checked {
    for (key, v) in [("initial", a.initial), ("decay", a.decay)] {
        if !(0.0..=1.0).contains(&v) {
            let m = format!(
                "alpha initial {} and decay {} must be in [0, 1]",
                a.initial, a.decay
            );
            return bad(&format!("alpha.{key}"), m);
        }
    }
    Ok(())
}

fn check_entropy(tau: f64) -> Checked {
    if !(tau.is_finite() && tau >= 0.0) {
        return bad(
            "entropy",
            format!("entropy must be finite and >= 0, got {tau}"),
        );
    }
    Ok(())
}

fn check_steps(steps: usize) -> Checked {
    if steps == 0 {
        return bad("steps", "steps must be at least 1".into());
    }
    Ok(())
}

/// Adam settings with the schedule and input dropout that go with them.
fn check_adam(
    adams: &[(&str, &AdamConfig)],
    lr_final: f64,
    weight_decay: f64,
    input_dropout: f64,
) -> Checked {
    for (name, adam) in adams {
        if let Some((key, m)) = adam.invalid_field() {
            return bad(&format!("{name}.{key}"), format!("{name}: {m}"));
        }
    }
    if !(0.0..1.0).contains(&input_dropout) {
        let m = format!("input_dropout must be in [0, 1), got {input_dropout}");
        return bad("input_dropout", m);
    }
    if !(lr_final > 0.0 && lr_final <= 1.0) {
        return bad(
            "lr_final",
            format!("lr_final must be in (0, 1], got {lr_final}"),
        );
    }
    if !(weight_decay.is_finite() && weight_decay >= 0.0) {
        let m = format!("weight_decay must be finite and >= 0, got {weight_decay}");
        return bad("weight_decay", m);
    }
    let lr = adams.iter().map(|(_, a)| a.lr).fold(0.0, f64::max);
    if weight_decay * lr >= 1.0 {
        let m = format!("weight_decay {weight_decay} times the learning rate must stay below 1");
        return bad("weight_decay", m);
    }
    Ok(())
}

/// The natural gradient's solver, or the error of the first invalid key of `[algo.natural]`.
fn build_natural(n: &NaturalConfig) -> Checked<NaturalGradient> {
    if let Some((key, m)) = n.invalid_field() {
        return bad(&format!("natural.{key}"), format!("natural: {m}"));
    }
    n.build()
        .or_else(|e| bad("natural", format!("natural: {e}")))
}

/// Checks `algo`'s settings for a run of `iterations`; builds the natural gradient's solver.
pub(super) fn check(algo: &AlgoConfig, iterations: usize) -> Checked<Option<NaturalGradient>> {
    match algo {
        AlgoConfig::Aggrevated(s) => {
            check_episodes(s.episodes)?;
            check_alpha(&s.alpha)?;
            check_entropy(s.entropy)?;
            check_steps(s.steps)?;
            check_continuous(&s.continuous, iterations)?;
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
            check_continuous(&s.continuous, iterations)?;
            return build_natural(&s.natural).map(Some);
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
                let m = format!(
                    "sl_iterations ({}) must be below iterations ({iterations})",
                    s.sl_iterations
                );
                return Err(KeyError::new("algo.sl_iterations", m).or_at("iterations"));
            }
        }
        AlgoConfig::Rl(s) => {
            check_episodes(s.episodes)?;
            check_adam(&[("adam", &s.adam)], s.lr_final, s.weight_decay, 0.0)?;
        }
        AlgoConfig::Tnpg(s) => {
            check_episodes(s.episodes)?;
            return build_natural(&s.natural).map(Some);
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
