//! DQN (Mnih et al., 2015): the paper's experts for the discrete control tasks. A Q-network
//! learns from a replay buffer against a target network copied every `target_every` steps,
//! with double-DQN targets (van Hasselt et al., 2016), the Huber loss and Adam. AggreVaTeD reads
//! Q*(s, a) off the expert's network, as the paper does.
//!
//! The network sees [`Env::expert_observation`]: on Acrobot-POMDP the expert cheats (the
//! paper's setting) while the learner sees the angles only. DQN is unstable late in training,
//! so the expert kept is the network with the best greedy return over fixed evaluation starts.

use super::{rng_from_seed, Action, ActionSpace, Env, EnvId};
use crate::io::write_atomic;
use crate::nn::params::reduce_sum;
use crate::nn::{Activation, Adam, AdamConfig, Layout, Mlp};
use crate::{Error, Result};
use ndarray::{Array3, ArrayView3};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// DQN's hyperparameters; [`DqnConfig::check`] validates them before any step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DqnConfig {
    /// Hidden layers of the Q-network (ReLU).
    pub hidden: Vec<usize>,
    /// Environment steps in all.
    pub steps: usize,
    /// Replay buffer capacity (transitions; the oldest are overwritten).
    pub buffer: usize,
    pub batch: usize,
    pub gamma: f64,
    pub lr: f64,
    /// Gradient-norm clip of each Adam step.
    pub clip_norm: f64,
    /// Steps of pure exploration before the first update.
    pub learning_starts: usize,
    /// One gradient step every this many environment steps.
    pub train_every: usize,
    /// The target network is copied from the online one every this many steps.
    pub target_every: usize,
    /// Epsilon-greedy exploration: linear from `epsilon_start` to `epsilon_end` over the first
    /// `epsilon_fraction` of the steps.
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    pub epsilon_fraction: f64,
    /// Greedy evaluation every this many steps (and after the last), over `eval_episodes`
    /// fixed starts; the best network so far is the expert.
    pub eval_every: usize,
    pub eval_episodes: usize,
    pub seed: u64,
}

impl Default for DqnConfig {
    fn default() -> Self {
        DqnConfig {
            hidden: vec![64, 64],
            steps: 50_000,
            buffer: 50_000,
            batch: 64,
            gamma: 0.99,
            lr: 1e-3,
            clip_norm: 10.0,
            learning_starts: 1_000,
            train_every: 1,
            target_every: 100,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_fraction: 0.2,
            eval_every: 2_500,
            eval_episodes: 10,
            seed: 1,
        }
    }
}

impl DqnConfig {
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("dqn config: {m}")));
        for (name, v) in [
            ("steps", self.steps),
            ("buffer", self.buffer),
            ("batch", self.batch),
            ("train_every", self.train_every),
            ("target_every", self.target_every),
            ("eval_every", self.eval_every),
            ("eval_episodes", self.eval_episodes),
        ] {
            if v == 0 {
                return bad(format!("{name} must be at least 1"));
            }
        }
        if self.hidden.contains(&0) {
            return bad("hidden layers must have at least one unit".into());
        }
        // `hidden = [1000000000]` aborted allocating its weights.
        crate::imitation::config::check_widths("hidden", &self.hidden).or_else(bad)?;
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return bad(format!("gamma must be in (0, 1], got {}", self.gamma));
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return bad(format!("lr must be finite and > 0, got {}", self.lr));
        }
        if !(self.clip_norm.is_finite() && self.clip_norm > 0.0) {
            return bad(format!(
                "clip_norm must be finite and > 0, got {}",
                self.clip_norm
            ));
        }
        for (name, v) in [
            ("epsilon_start", self.epsilon_start),
            ("epsilon_end", self.epsilon_end),
            ("epsilon_fraction", self.epsilon_fraction),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} must be in [0, 1], got {v}"));
            }
        }
        if self.batch > self.buffer {
            return bad(format!(
                "batch ({}) must not exceed the buffer ({})",
                self.batch, self.buffer
            ));
        }
        Ok(())
    }

    fn epsilon(&self, step: usize) -> f64 {
        let span = self.epsilon_fraction * self.steps as f64;
        if span <= 0.0 {
            return self.epsilon_end;
        }
        let f = (step as f64 / span).min(1.0);
        self.epsilon_start + f * (self.epsilon_end - self.epsilon_start)
    }
}

/// One greedy evaluation during training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DqnEvaluation {
    /// Environment steps taken when it was made.
    pub step: usize,
    pub mean_return: f64,
    pub epsilon: f64,
}

/// A trained Q-network for one environment, as stored on disk (JSON).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DqnExpert {
    pub format: String,
    pub version: u32,
    /// The environment's name (`EnvId::name`).
    pub env: String,
    pub config: DqnConfig,
    /// Width of the expert observation the network reads.
    pub obs_dim: usize,
    pub actions: usize,
    /// The evaluation of the network kept (the best).
    pub best: DqnEvaluation,
    /// Every evaluation, in order.
    pub history: Vec<DqnEvaluation>,
    /// Wall time of the training; not stored, so that the same config and seed write the same
    /// bytes (`control expert --json` prints it).
    #[serde(skip)]
    pub seconds: f64,
    #[serde(with = "crate::io::f32_base64")]
    pub params: Vec<f32>,
    #[serde(skip)]
    net: Option<(Layout, Mlp)>,
}

pub const DQN_FORMAT: &str = "aggrevated-dqn-expert";
pub const DQN_VERSION: u32 = 1;

fn q_network(obs_dim: usize, hidden: &[usize], actions: usize) -> (Layout, Mlp) {
    let mut layout = Layout::new();
    let mlp = Mlp::new(&mut layout, "q", obs_dim, hidden, actions, Activation::Relu);
    (layout, mlp)
}

/// Q-values `(B, A)` of rows `x` (`B x obs_dim`, row-major).
fn q_values(mlp: &Mlp, params: &[f32], x: &[f32], rows: usize) -> Array3<f32> {
    let dim = x.len() / rows.max(1);
    let view = ArrayView3::from_shape((1, rows, dim), x).expect("rows x obs_dim values");
    mlp.forward(params, view).0
}

/// Q-values of one observation.
fn q_of(mlp: &Mlp, params: &[f32], obs: &[f64]) -> Vec<f32> {
    let x: Vec<f32> = obs.iter().map(|&v| v as f32).collect();
    q_values(mlp, params, &x, 1).iter().copied().collect()
}

/// The action of highest Q for one observation.
fn greedy(mlp: &Mlp, params: &[f32], obs: &[f64]) -> usize {
    argmax(q_of(mlp, params, obs).into_iter())
}

fn argmax(q: impl Iterator<Item = f32>) -> usize {
    let mut best = (0, f32::NEG_INFINITY);
    for (a, v) in q.enumerate() {
        if v > best.1 {
            best = (a, v);
        }
    }
    best.0
}

impl DqnExpert {
    /// Q(s, a) for every action from the expert observation `obs` (discounted return, reward
    /// units: higher is better).
    pub fn q(&self, obs: &[f64]) -> Vec<f32> {
        let (_, mlp) = self
            .net
            .as_ref()
            .expect("a loaded or trained expert has its network");
        q_of(mlp, &self.params, obs)
    }

    /// The greedy action for the expert observation `obs`.
    pub fn act(&self, obs: &[f64]) -> usize {
        argmax(self.q(obs).into_iter())
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self).map_err(|e| Error::invalid(e.to_string()))?;
        write_atomic(path, text.as_bytes())
    }

    /// Reads an expert file, checking its format and that the parameters fit the network.
    pub fn load(path: &Path) -> Result<DqnExpert> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        crate::io::check_json_format(path, &text, DQN_FORMAT, "a DQN expert")?;
        let mut e: DqnExpert = serde_json::from_str(&text).map_err(|err| {
            Error::parse(
                path.display(),
                err.line(),
                format!(
                    "not a DQN expert: {}",
                    crate::nn::json_path::describe(text.as_bytes(), &err)
                ),
            )
        })?;
        if e.format != DQN_FORMAT || e.version != DQN_VERSION {
            return Err(Error::invalid(format!(
                "{}: format {} version {}, expected {DQN_FORMAT} version {DQN_VERSION}",
                path.display(),
                e.format,
                e.version
            )));
        }
        e.config
            .check()
            .map_err(|err| Error::invalid(format!("{}: {err}", path.display())))?;
        let (layout, mlp) = q_network(e.obs_dim, &e.config.hidden, e.actions);
        if layout.len() != e.params.len() {
            return Err(Error::invalid(format!(
                "{}: {} parameters, the network needs {}",
                path.display(),
                e.params.len(),
                layout.len()
            )));
        }
        if let Some(i) = e.params.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(format!(
                "{}: parameter {i} is not finite",
                path.display()
            )));
        }
        e.net = Some((layout, mlp));
        Ok(e)
    }

    /// The environment the expert was trained on.
    pub fn env_id(&self) -> Result<EnvId> {
        self.env.parse()
    }
}

/// Fixed evaluation starts, apart from the training episodes' seeds.
const EVAL_SEED: u64 = 0x0e7a_1000_0000_0000;

/// Mean greedy return of a Q-network over `episodes` fixed starts.
pub fn greedy_return<E: Env>(
    env: &mut E,
    episodes: usize,
    mut act: impl FnMut(&[f64]) -> usize,
) -> Result<f64> {
    let mut total = 0.0;
    for i in 0..episodes {
        env.reset(EVAL_SEED + i as u64);
        loop {
            let a = act(&env.expert_observation());
            let s = env.step(Action::Discrete(a))?;
            total -= s.cost;
            if s.terminated || s.truncated {
                break;
            }
        }
    }
    Ok(total / episodes as f64)
}

struct Replay {
    obs: Vec<f32>,
    next: Vec<f32>,
    action: Vec<usize>,
    reward: Vec<f32>,
    terminal: Vec<bool>,
    dim: usize,
    cap: usize,
    len: usize,
    head: usize,
}

impl Replay {
    fn new(cap: usize, dim: usize) -> Self {
        Replay {
            obs: vec![0.0; cap * dim],
            next: vec![0.0; cap * dim],
            action: vec![0; cap],
            reward: vec![0.0; cap],
            terminal: vec![false; cap],
            dim,
            cap,
            len: 0,
            head: 0,
        }
    }

    fn push(&mut self, obs: &[f64], action: usize, reward: f64, next: &[f64], terminal: bool) {
        let (i, d) = (self.head, self.dim);
        for (dst, &v) in self.obs[i * d..(i + 1) * d].iter_mut().zip(obs) {
            *dst = v as f32;
        }
        for (dst, &v) in self.next[i * d..(i + 1) * d].iter_mut().zip(next) {
            *dst = v as f32;
        }
        self.action[i] = action;
        self.reward[i] = reward as f32;
        self.terminal[i] = terminal;
        self.head = (self.head + 1) % self.cap;
        self.len = (self.len + 1).min(self.cap);
    }
}

/// Trains a DQN expert on `env`; calls `progress` after every evaluation.
pub fn train_dqn<E: Env>(
    env: &mut E,
    config: &DqnConfig,
    mut progress: impl FnMut(&DqnEvaluation),
) -> Result<DqnExpert> {
    config.check()?;
    let actions = match env.action_space() {
        ActionSpace::Discrete { n } => n,
        ActionSpace::Continuous { .. } => {
            return Err(Error::invalid(format!(
                "{}: DQN needs discrete actions (this environment's are continuous)",
                env.name()
            )))
        }
    };
    let start = std::time::Instant::now();
    env.reset(0);
    let dim = env.expert_observation().len();
    let (layout, mlp) = q_network(dim, &config.hidden, actions);
    let mut params = vec![0.0f32; layout.len()];
    let mut init_rng = StdRng::seed_from_u64(config.seed);
    mlp.init(&mut params, 1.0, &mut init_rng);
    let mut target = params.clone();
    let mut adam = AdamConfig {
        lr: config.lr,
        clip_norm: Some(config.clip_norm),
        ..AdamConfig::default()
    }
    .build(params.len())?;
    let mut rng = rng_from_seed(config.seed ^ 0xd9e0_5eed);
    // The buffer is allocated up front (`buffer = 100000000000` aborted allocating 1.6 TB):
    // both observations in f32, the action, reward and terminal flag of each transition.
    let per = 8 * dim as u128 + (std::mem::size_of::<usize>() + 4 + 1) as u128;
    crate::process::check_fits(
        &format!("dqn config: buffer = {} (the replay buffer)", config.buffer),
        config.buffer as u128 * per,
        crate::process::available_memory(),
    )?;
    let mut replay = Replay::new(config.buffer, dim);
    let mut history = Vec::new();
    let mut best: Option<(DqnEvaluation, Vec<f32>)> = None;
    env.reset(rng.random::<u64>());
    let mut obs = env.expert_observation();
    for step in 1..=config.steps {
        let eps = config.epsilon(step - 1);
        let action = if step <= config.learning_starts || rng.random::<f64>() < eps {
            rng.random_range(0..actions)
        } else {
            greedy(&mlp, &params, &obs)
        };
        let s = env.step(Action::Discrete(action))?;
        let next = env.expert_observation();
        // A truncated episode is not terminal: its last state keeps its value.
        replay.push(&obs, action, -s.cost, &next, s.terminated);
        obs = if s.terminated || s.truncated {
            env.reset(rng.random::<u64>());
            env.expert_observation()
        } else {
            next
        };
        if step > config.learning_starts && step % config.train_every == 0 {
            let idx: Vec<usize> = (0..config.batch)
                .map(|_| rng.random_range(0..replay.len))
                .collect();
            let loss = update(
                &mlp,
                &layout,
                (&mut params, &target),
                &mut adam,
                &replay,
                &idx,
                config.gamma as f32,
            )?;
            if !loss.is_finite() {
                return Err(Error::invalid(format!(
                    "dqn: the loss became {loss} at step {step}"
                )));
            }
        }
        if step % config.target_every == 0 {
            target.copy_from_slice(&params);
        }
        if step % config.eval_every == 0 || step == config.steps {
            // The evaluation episodes run on the same environment; the training episode in
            // progress continues from its snapshot.
            let live = env.snapshot();
            let mean_return =
                greedy_return(env, config.eval_episodes, |o| greedy(&mlp, &params, o))?;
            env.restore(&live);
            let e = DqnEvaluation {
                step,
                mean_return,
                epsilon: eps,
            };
            progress(&e);
            if best
                .as_ref()
                .is_none_or(|(b, _)| mean_return > b.mean_return)
            {
                best = Some((e.clone(), params.clone()));
            }
            history.push(e);
        }
    }
    let (best, best_params) = best.expect("the last step evaluates");
    Ok(DqnExpert {
        format: DQN_FORMAT.into(),
        version: DQN_VERSION,
        env: env.name().into(),
        config: config.clone(),
        obs_dim: dim,
        actions,
        best,
        history,
        seconds: start.elapsed().as_secs_f64(),
        params: best_params,
        net: Some((layout, mlp)),
    })
}

/// One gradient step of the Huber loss between Q(s, a) and the double-DQN target
/// `r + gamma (1 - terminal) Q_target(s', argmax_a' Q(s', a'))`, over the transitions `idx`;
/// returns the batch's mean loss.
fn update(
    mlp: &Mlp,
    layout: &Layout,
    (params, target): (&mut Vec<f32>, &[f32]),
    adam: &mut Adam,
    replay: &Replay,
    idx: &[usize],
    gamma: f32,
) -> Result<f64> {
    let (b, d) = (idx.len(), replay.dim);
    let mut x = Vec::with_capacity(b * d);
    let mut next = Vec::with_capacity(b * d);
    for &i in idx {
        x.extend_from_slice(&replay.obs[i * d..(i + 1) * d]);
        next.extend_from_slice(&replay.next[i * d..(i + 1) * d]);
    }
    let xv = ArrayView3::from_shape((1, b, d), &x[..]).expect("b x d values");
    let (q, cache) = mlp.forward(params.as_slice(), xv);
    let q_next = q_values(mlp, params.as_slice(), &next, b);
    let q_target = q_values(mlp, target, &next, b);
    let mut dout = Array3::<f32>::zeros(q.dim());
    let mut loss = 0.0f64;
    for (j, &i) in idx.iter().enumerate() {
        let a_next = argmax(q_next.slice(ndarray::s![0, j, ..]).iter().copied());
        let bootstrap = if replay.terminal[i] {
            0.0
        } else {
            gamma * q_target[[0, j, a_next]]
        };
        let y = replay.reward[i] + bootstrap;
        let delta = q[[0, j, replay.action[i]]] - y;
        let (l, g) = if delta.abs() <= 1.0 {
            (0.5 * delta * delta, delta)
        } else {
            (delta.abs() - 0.5, delta.signum())
        };
        loss += l as f64 / b as f64;
        dout[[0, j, replay.action[i]]] = g / b as f32;
    }
    let deltas = mlp.backward_deltas(params.as_slice(), &cache, dout);
    let lengths = vec![1; b];
    let mut ops = Vec::new();
    mlp.grad_ops(xv, &cache, &deltas, &lengths, &mut ops);
    let grad = reduce_sum(layout, &ops, Vec::new());
    adam.step(params, &grad)?;
    Ok(loss)
}
