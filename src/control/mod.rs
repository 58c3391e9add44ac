//! Control environments: CartPole-v1 and Acrobot-v1 (analytic, gymnasium 1.4.0 bit for bit),
//! their partially observed variants Acrobot-POMDP (the learner sees only the link angles)
//! and CartPole-POMDP (only the cart's position and the pole's angle), and Hopper / Walker2d
//! on rapier2d (MuJoCo Hopper-v4 / Walker2d-v4 semantics).
//!
//! Every environment implements [`Env`]: an observation vector, an action space, `reset(seed)`,
//! `step` returning a cost (= −reward, the learners minimise costs) with gymnasium's
//! terminated / truncated flags, and `snapshot` / `restore` for bit-identical continuation
//! (Monte-Carlo cost-to-go from any state).
//!
//! Hopper and Walker ([`walkers`]) run on the private `planar` simulator, a folder with one
//! file per part: the robot description, building the rapier multibody, MuJoCo's soft
//! constraints, and the step.

pub mod acrobot;
pub mod cartpole;
pub mod dqn;
pub mod expert;
pub mod gaussian_expert;
pub mod learned_expert;
mod planar;
pub mod task;
pub mod trpo;
pub mod walkers;

pub use acrobot::{Acrobot, AcrobotPomdp};
pub use cartpole::{CartPole, CartPolePomdp};
pub use walkers::{Hopper, Walker};

use crate::{Error, Result};
use rand::rngs::Xoshiro256PlusPlus;
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// The actions an environment accepts.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum ActionSpace {
    /// Actions `0..n`.
    Discrete { n: usize },
    /// Real vectors; components outside `[low, high]` are clipped by the dynamics (as MuJoCo's
    /// `ctrllimited` does) but still pay their full control cost.
    Continuous { low: Vec<f64>, high: Vec<f64> },
}

impl ActionSpace {
    /// Number of discrete actions, or the dimension of a continuous action.
    pub fn dim(&self) -> usize {
        match self {
            ActionSpace::Discrete { n } => *n,
            ActionSpace::Continuous { low, .. } => low.len(),
        }
    }
}

/// One action, borrowed so that stepping allocates nothing for it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action<'a> {
    Discrete(usize),
    Continuous(&'a [f64]),
}

/// The outcome of one environment step.
#[derive(Clone, Debug, PartialEq)]
pub struct Step {
    /// What the learner observes after the step.
    pub observation: Vec<f64>,
    /// −reward of this step.
    pub cost: f64,
    /// The episode ended in a terminal state (fallen pole, goal reached, robot unhealthy).
    pub terminated: bool,
    /// The episode was cut by the time limit.
    pub truncated: bool,
}

/// An episodic control environment.
///
/// After `terminated` or `truncated`, `step` is an error until the next `reset` (or `restore`
/// of a live state). Every random choice of an environment happens in `reset`, from its seed.
pub trait Env: Send {
    /// A complete copy of the state; `restore` continues bit-identically from it.
    type Snapshot: Clone + Send + Sync + 'static;

    /// The gymnasium-style id, e.g. `CartPole-v1`.
    fn name(&self) -> &'static str;
    /// Length of [`Env::observation`].
    fn observation_dim(&self) -> usize;
    fn action_space(&self) -> ActionSpace;
    /// The time limit after which an episode is truncated.
    fn max_episode_steps(&self) -> usize;
    /// Starts a new episode from the environment's reset distribution; returns the observation.
    fn reset(&mut self, seed: u64) -> Vec<f64>;
    /// What the learner observes now.
    fn observation(&self) -> Vec<f64>;
    /// What an expert observes now: the full observation. Equal to [`Env::observation`] except
    /// for partially observed environments.
    fn expert_observation(&self) -> Vec<f64> {
        self.observation()
    }
    fn step(&mut self, action: Action<'_>) -> Result<Step>;
    fn snapshot(&self) -> Self::Snapshot;
    fn restore(&mut self, snapshot: &Self::Snapshot);
    /// The torso's forward (x) position, for the locomotion robots; `None` elsewhere.
    fn forward_position(&self) -> Option<f64> {
        None
    }
}

/// The five environments by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum EnvId {
    CartPole,
    Acrobot,
    AcrobotPomdp,
    Hopper,
    Walker,
    CartPolePomdp,
}

impl EnvId {
    pub const ALL: [EnvId; 6] = [
        EnvId::CartPole,
        EnvId::Acrobot,
        EnvId::AcrobotPomdp,
        EnvId::Hopper,
        EnvId::Walker,
        EnvId::CartPolePomdp,
    ];

    /// The fully observed environment under a partially observed one (itself otherwise):
    /// its expert serves both, since experts read [`Env::expert_observation`].
    pub fn fully_observed(self) -> EnvId {
        match self {
            EnvId::CartPolePomdp => EnvId::CartPole,
            other => other,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            EnvId::CartPole => "CartPole-v1",
            EnvId::Acrobot => "Acrobot-v1",
            EnvId::AcrobotPomdp => "Acrobot-POMDP",
            EnvId::Hopper => "Hopper",
            EnvId::Walker => "Walker",
            EnvId::CartPolePomdp => "CartPole-POMDP",
        }
    }

    /// Short description for listings.
    pub fn description(self) -> &'static str {
        match self {
            EnvId::CartPole => "gymnasium 1.4.0 CartPole-v1, bit-exact dynamics",
            EnvId::Acrobot => "gymnasium 1.4.0 Acrobot-v1, bit-exact RK4 book dynamics",
            EnvId::AcrobotPomdp => {
                "Acrobot-v1 observing cos/sin of both angles only; the expert sees all six values"
            }
            EnvId::Hopper => "Hopper-v4 semantics (MuJoCo model) on rapier2d",
            EnvId::Walker => "Walker2d-v4 semantics (MuJoCo model) on rapier2d",
            EnvId::CartPolePomdp => {
                "CartPole-v1 observing the cart's position and the pole's angle only; the expert \
                 sees all four values"
            }
        }
    }
}

impl fmt::Display for EnvId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for EnvId {
    type Err = Error;

    /// Accepts the listed names and short aliases, case-insensitively.
    fn from_str(s: &str) -> Result<Self> {
        let key = s.to_ascii_lowercase();
        let id = match key.as_str() {
            "cartpole-v1" | "cartpole" => EnvId::CartPole,
            "acrobot-v1" | "acrobot" => EnvId::Acrobot,
            "acrobot-pomdp" | "acrobot_pomdp" | "acrobotpomdp" => EnvId::AcrobotPomdp,
            "hopper" | "hopper-v4" => EnvId::Hopper,
            "walker" | "walker2d" | "walker2d-v4" => EnvId::Walker,
            "cartpole-pomdp" | "cartpole_pomdp" | "cartpolepomdp" => EnvId::CartPolePomdp,
            _ => {
                let names: Vec<&str> = EnvId::ALL.iter().map(|e| e.name()).collect();
                return Err(Error::invalid(format!(
                    "unknown environment '{s}' (known: {})",
                    names.join(", ")
                )));
            }
        };
        Ok(id)
    }
}

/// Whether an expert trained on the environment named `trained_on` serves the one named
/// `env`: the same one, or a partially observed variant of it (experts read
/// [`Env::expert_observation`], the full observation).
pub fn expert_serves(trained_on: &str, env: &str) -> bool {
    trained_on == env
        || env
            .parse::<EnvId>()
            .is_ok_and(|id| id.fully_observed().name() == trained_on)
}

/// Calls `f` with a freshly built environment of the given kind, so that code generic over
/// [`Env`] can be driven by a runtime name.
pub fn with_env<R>(id: EnvId, f: impl EnvVisitor<R>) -> R {
    match id {
        EnvId::CartPole => f.visit(CartPole::new()),
        EnvId::Acrobot => f.visit(Acrobot::new()),
        EnvId::AcrobotPomdp => f.visit(AcrobotPomdp::new()),
        EnvId::Hopper => f.visit(Hopper::new()),
        EnvId::Walker => f.visit(Walker::new()),
        EnvId::CartPolePomdp => f.visit(CartPolePomdp::new()),
    }
}

/// A computation generic over the environment type (see [`with_env`]).
pub trait EnvVisitor<R> {
    fn visit<E: Env>(self, env: E) -> R;
}

/// The seeded generator behind reset noise and random policies (portable across platforms).
pub fn rng_from_seed(seed: u64) -> Xoshiro256PlusPlus {
    Xoshiro256PlusPlus::seed_from_u64(seed)
}

/// Uniformly random actions from an action space, from a seed.
pub struct RandomPolicy {
    rng: Xoshiro256PlusPlus,
    space: ActionSpace,
    buf: Vec<f64>,
}

impl RandomPolicy {
    pub fn new(space: ActionSpace, seed: u64) -> Self {
        let buf = vec![0.0; space.dim()];
        RandomPolicy {
            rng: rng_from_seed(seed),
            space,
            buf,
        }
    }

    /// The next action: uniform over `0..n`, or uniform in `[low, high)` per component.
    pub fn act(&mut self) -> Action<'_> {
        match &self.space {
            ActionSpace::Discrete { n } => Action::Discrete(self.rng.random_range(0..*n)),
            ActionSpace::Continuous { low, high } => {
                for (x, (lo, hi)) in self.buf.iter_mut().zip(low.iter().zip(high)) {
                    *x = self.rng.random_range(*lo..*hi);
                }
                Action::Continuous(&self.buf)
            }
        }
    }
}

/// The policies the `rollout` command knows without a model file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimplePolicy {
    /// Uniformly random actions.
    Random,
    /// Zero torques (continuous) or action 0 (discrete).
    Zero,
}

impl FromStr for SimplePolicy {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "random" => Ok(SimplePolicy::Random),
            "zero" => Ok(SimplePolicy::Zero),
            _ => Err(Error::invalid(format!(
                "unknown policy '{s}' (known: random, zero)"
            ))),
        }
    }
}

/// Averages over the episodes of [`rollout`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RolloutStats {
    pub episodes: usize,
    /// Mean undiscounted return (sum of rewards = −sum of costs).
    pub mean_return: f64,
    pub mean_episode_length: f64,
    /// Mean forward displacement of the torso over an episode (locomotion robots only).
    pub mean_distance: Option<f64>,
}

/// Runs `episodes` full episodes (episode `i` resets with seed `seed + i`; random actions draw
/// from their own stream seeded by `seed`).
pub fn rollout<E: Env>(
    env: &mut E,
    policy: SimplePolicy,
    episodes: usize,
    seed: u64,
) -> Result<RolloutStats> {
    let space = env.action_space();
    let mut random = RandomPolicy::new(space.clone(), seed ^ 0x9e37_79b9_7f4a_7c15);
    let zeros = vec![0.0; space.dim()];
    run_episodes(env, episodes, seed, None, |env| {
        let action = match (policy, &space) {
            (SimplePolicy::Random, _) => random.act(),
            (SimplePolicy::Zero, ActionSpace::Discrete { .. }) => Action::Discrete(0),
            (SimplePolicy::Zero, ActionSpace::Continuous { .. }) => Action::Continuous(&zeros),
        };
        env.step(action)
    })
}

/// Runs `episodes` episodes (episode `i` resets with seed `seed + i`), each to the
/// environment's end or after `max_steps` steps, `act` choosing and taking each step: the mean
/// return, length and (for the locomotion robots) forward distance.
pub fn run_episodes<E: Env>(
    env: &mut E,
    episodes: usize,
    seed: u64,
    max_steps: Option<usize>,
    mut act: impl FnMut(&mut E) -> Result<Step>,
) -> Result<RolloutStats> {
    if episodes == 0 {
        return Err(Error::invalid("rollout needs at least one episode"));
    }
    let limit = max_steps.unwrap_or(usize::MAX);
    let (mut ret, mut len, mut dist) = (0.0, 0usize, 0.0);
    for i in 0..episodes {
        env.reset(seed.wrapping_add(i as u64));
        let x0 = env.forward_position();
        for _ in 0..limit {
            let step = act(env)?;
            ret -= step.cost;
            len += 1;
            if step.terminated || step.truncated {
                break;
            }
        }
        if let (Some(a), Some(b)) = (x0, env.forward_position()) {
            dist += b - a;
        }
    }
    let n = episodes as f64;
    Ok(RolloutStats {
        episodes,
        mean_return: ret / n,
        mean_episode_length: len as f64 / n,
        mean_distance: env.forward_position().map(|_| dist / n),
    })
}

/// The whole state of a classic-control environment (CartPole, Acrobot): the four-value state
/// vector and the episode clock. It is also their snapshot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClassicState {
    pub(crate) state: [f64; 4],
    pub(crate) clock: Clock,
}

impl ClassicState {
    pub(crate) fn new(max_steps: usize) -> Self {
        ClassicState {
            state: [0.0; 4],
            clock: Clock::new(max_steps),
        }
    }

    /// Starts an episode from `state`, which must be finite (`name` is the environment's).
    pub(crate) fn start_from(&mut self, name: &str, state: [f64; 4]) -> Result<()> {
        if state.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "{name}: state must be finite, got {state:?}"
            )));
        }
        self.start(state);
        Ok(())
    }

    /// Starts an episode from a state drawn by the environment's own reset.
    pub(crate) fn start(&mut self, state: [f64; 4]) {
        self.state = state;
        self.clock.start();
    }
}

/// Episode bookkeeping shared by the environments: step count and whether the episode is over.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Clock {
    pub elapsed: usize,
    pub max_steps: usize,
    pub done: bool,
    pub started: bool,
}

impl Clock {
    pub fn new(max_steps: usize) -> Self {
        Clock {
            elapsed: 0,
            max_steps,
            done: false,
            started: false,
        }
    }

    pub fn start(&mut self) {
        self.elapsed = 0;
        self.done = false;
        self.started = true;
    }

    pub fn check_live(&self, name: &str) -> Result<()> {
        if !self.started {
            return Err(Error::invalid(format!("{name}: step before reset")));
        }
        if self.done {
            return Err(Error::invalid(format!(
                "{name}: step after the episode ended (call reset)"
            )));
        }
        Ok(())
    }

    /// Counts one step; returns `truncated` (time limit reached without termination).
    pub fn tick(&mut self, terminated: bool) -> bool {
        self.elapsed += 1;
        let truncated = !terminated && self.elapsed >= self.max_steps;
        self.done = terminated || truncated;
        truncated
    }
}

pub(crate) fn discrete_action(name: &str, action: Action<'_>, n: usize) -> Result<usize> {
    match action {
        Action::Discrete(a) if a < n => Ok(a),
        Action::Discrete(a) => Err(Error::invalid(format!(
            "{name}: action {a} out of range 0..{n}"
        ))),
        Action::Continuous(_) => Err(Error::invalid(format!(
            "{name}: expects a discrete action in 0..{n}, got a continuous one"
        ))),
    }
}

pub(crate) fn continuous_action<'a>(
    name: &str,
    action: Action<'a>,
    dim: usize,
) -> Result<&'a [f64]> {
    match action {
        Action::Continuous(a) if a.len() == dim => {
            if let Some(i) = a.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(format!(
                    "{name}: action component {i} is not finite ({})",
                    a[i]
                )));
            }
            Ok(a)
        }
        Action::Continuous(a) => Err(Error::invalid(format!(
            "{name}: action has {} components, expected {dim}",
            a.len()
        ))),
        Action::Discrete(_) => Err(Error::invalid(format!(
            "{name}: expects a continuous action of dimension {dim}, got a discrete one"
        ))),
    }
}
