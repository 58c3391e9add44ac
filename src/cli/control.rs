//! `aggrevated control`: list the control environments, roll out simple policies, train the
//! experts: DQN for the discrete environments, TRPO for the continuous ones.

use crate::control::dqn::{train_dqn, DqnConfig, DqnExpert};
use crate::control::gaussian_expert::GaussianExpert;
use crate::control::trpo::{train_trpo, Evaluation, TrpoConfig};
use crate::control::{self, EnvId, EnvVisitor, RolloutStats, SimplePolicy};
use crate::{Error, Result};
use clap::Subcommand;
use serde::Serialize;
use std::path::{Path, PathBuf};

#[derive(Subcommand, Debug)]
pub enum ControlCommand {
    /// Lists the environments with their observation and action spaces.
    Envs {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Runs whole episodes of a built-in policy, or of a TRPO expert's mean action, and
    /// prints mean return, mean episode length and (Hopper, Walker) mean forward distance.
    Rollout {
        /// Environment name (see `control envs`).
        #[arg(long)]
        env: String,
        /// `random` (uniform actions, the default) or `zero` (zero torques / action 0).
        #[arg(long)]
        policy: Option<String>,
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Episode i resets with seed + i; random actions draw from a stream seeded by it.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A TRPO expert file (Hopper, Walker) to roll out with its mean action instead of
        /// `--policy`.
        #[arg(long, conflicts_with = "policy")]
        expert: Option<PathBuf>,
        /// With `--expert`: cut each episode after this many steps (the paper's imitation
        /// horizon on Hopper and Walker is 100).
        #[arg(long, requires = "expert")]
        max_steps: Option<usize>,
        /// Print JSON (keys mean_return, mean_episode_length, mean_distance).
        #[arg(long)]
        json: bool,
    },
    /// Trains an expert and writes it as JSON: a DQN for a discrete environment (CartPole-v1,
    /// Acrobot-v1, Acrobot-POMDP, whose expert sees the full state), whose Q-network
    /// `train --env` reads as Q*; a TRPO Gaussian policy for a continuous one (Hopper,
    /// Walker), which acts with its mean. Prints each evaluation.
    Expert {
        #[arg(long)]
        env: String,
        /// A TOML file with any DQN keys (hidden, steps, buffer, batch, gamma, lr, clip_norm,
        /// learning_starts, train_every, target_every, epsilon_start, epsilon_end,
        /// epsilon_fraction, eval_every, eval_episodes, seed), or for Hopper and Walker any
        /// TRPO keys (hidden, activation, iterations, steps_per_iteration, gamma, gae_lambda,
        /// max_kl, cg_iterations, cg_damping, line_search, init_log_std, baseline_ridge,
        /// eval_every, eval_episodes, max_episode_steps, lanes); the flags override it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// DQN: environment steps in all.
        #[arg(long)]
        steps: Option<usize>,
        /// TRPO: iterations (of steps_per_iteration environment steps each).
        #[arg(long)]
        iterations: Option<usize>,
        /// The training seed (TRPO's default: 1).
        #[arg(long)]
        seed: Option<u64>,
        /// The expert file (default models/<env>-dqn.json, models/experts/<env>-trpo.json).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print one JSON object at the end (DQN: keys env, best_return, best_step, steps,
        /// seconds, out; TRPO: env, best_return, best_iteration, best_distance,
        /// best_return_100, iterations, steps, seed, seconds, out) instead of the progress
        /// lines.
        #[arg(long)]
        json: bool,
    },
}

/// DQN's defaults per environment: Acrobot's sparse reward needs more exploration steps.
pub fn dqn_defaults(id: EnvId) -> DqnConfig {
    match id {
        EnvId::Acrobot | EnvId::AcrobotPomdp => DqnConfig {
            steps: 100_000,
            ..DqnConfig::default()
        },
        _ => DqnConfig::default(),
    }
}

fn read_dqn_config(path: &Path, defaults: DqnConfig) -> Result<DqnConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    // Keys absent from the file keep the environment's defaults.
    let mut table: toml::Table = toml::to_string(&defaults)
        .ok()
        .and_then(|t| t.parse().ok())
        .expect("the defaults serialize");
    let given: toml::Table = text.parse().map_err(|e| Error::toml(path, &text, &e))?;
    for (k, v) in given {
        table.insert(k, v);
    }
    // The merged table is not the file's text: its errors name line 1.
    table
        .try_into()
        .map_err(|e: toml::de::Error| Error::parse(path.display(), 1, e.message().to_string()))
}

struct TrainExpert {
    config: DqnConfig,
    quiet: bool,
}

impl EnvVisitor<Result<DqnExpert>> for TrainExpert {
    fn visit<E: control::Env>(self, mut env: E) -> Result<DqnExpert> {
        let quiet = self.quiet;
        train_dqn(&mut env, &self.config, |e| {
            if !quiet {
                eprintln!(
                    "step {:>7}  greedy return {:>9.2}  epsilon {:.3}",
                    e.step, e.mean_return, e.epsilon
                );
            }
        })
    }
}

#[derive(Serialize)]
struct EnvInfo {
    name: &'static str,
    description: &'static str,
    observation_dim: usize,
    action_space: control::ActionSpace,
    max_episode_steps: usize,
}

struct Describe(EnvId);

impl EnvVisitor<EnvInfo> for Describe {
    fn visit<E: control::Env>(self, env: E) -> EnvInfo {
        EnvInfo {
            name: env.name(),
            description: self.0.description(),
            observation_dim: env.observation_dim(),
            action_space: env.action_space(),
            max_episode_steps: env.max_episode_steps(),
        }
    }
}

struct Rollout {
    policy: SimplePolicy,
    episodes: usize,
    seed: u64,
}

impl EnvVisitor<Result<RolloutStats>> for Rollout {
    fn visit<E: control::Env>(self, mut env: E) -> Result<RolloutStats> {
        control::rollout(&mut env, self.policy, self.episodes, self.seed)
    }
}

fn space_text(space: &control::ActionSpace) -> String {
    match space {
        control::ActionSpace::Discrete { n } => format!("discrete {n}"),
        control::ActionSpace::Continuous { low, high } => {
            let same =
                low.windows(2).all(|w| w[0] == w[1]) && high.windows(2).all(|w| w[0] == w[1]);
            if same && !low.is_empty() {
                format!("box {} in [{}, {}]", low.len(), low[0], high[0])
            } else {
                format!("box {} low {low:?} high {high:?}", low.len())
            }
        }
    }
}

fn json_line<T: Serialize>(value: &T) -> Result<()> {
    let text =
        serde_json::to_string(value).map_err(|e| Error::invalid(format!("JSON output: {e}")))?;
    outln!("{text}");
    Ok(())
}

pub fn run(cmd: ControlCommand) -> Result<()> {
    match cmd {
        ControlCommand::Envs { json } => {
            let infos: Vec<EnvInfo> = EnvId::ALL
                .iter()
                .map(|&id| control::with_env(id, Describe(id)))
                .collect();
            if json {
                return json_line(&infos);
            }
            outln!(
                "{:<15} {:>4} {:<22} {:>6}  description",
                "env",
                "obs",
                "actions",
                "limit"
            );
            for i in &infos {
                outln!(
                    "{:<15} {:>4} {:<22} {:>6}  {}",
                    i.name,
                    i.observation_dim,
                    space_text(&i.action_space),
                    i.max_episode_steps,
                    i.description
                );
            }
            Ok(())
        }
        ControlCommand::Rollout {
            env,
            policy,
            episodes,
            seed,
            expert,
            max_steps,
            json,
        } => {
            let id: EnvId = env.parse()?;
            let stats = match &expert {
                Some(file) => {
                    let e = GaussianExpert::load(file)?;
                    if e.env_id()? != id {
                        return Err(Error::invalid(format!(
                            "{}: the expert was trained on {}, not {}",
                            file.display(),
                            e.env,
                            id.name()
                        )));
                    }
                    match id {
                        EnvId::Hopper => {
                            e.rollout(&mut control::Hopper::new(), episodes, seed, max_steps)?
                        }
                        EnvId::Walker => {
                            e.rollout(&mut control::Walker::new(), episodes, seed, max_steps)?
                        }
                        _ => {
                            return Err(Error::invalid(format!(
                                "{}: a Gaussian expert rolls out on Hopper or Walker",
                                file.display()
                            )))
                        }
                    }
                }
                None => {
                    let policy: SimplePolicy = policy.as_deref().unwrap_or("random").parse()?;
                    control::with_env(
                        id,
                        Rollout {
                            policy,
                            episodes,
                            seed,
                        },
                    )?
                }
            };
            if json {
                return json_line(&stats);
            }
            outln!("env                  {}", id.name());
            outln!("episodes             {}", stats.episodes);
            outln!("mean_return          {:.4}", stats.mean_return);
            outln!("mean_episode_length  {:.3}", stats.mean_episode_length);
            if let Some(d) = stats.mean_distance {
                outln!("mean_distance        {d:.4}");
            }
            Ok(())
        }
        ControlCommand::Expert {
            env,
            config,
            steps,
            iterations,
            seed,
            out,
            json,
        } => {
            let id: EnvId = env.parse()?;
            let space = control::with_env(id, Describe(id)).action_space;
            if matches!(space, control::ActionSpace::Continuous { .. }) {
                if steps.is_some() {
                    return Err(Error::invalid(format!(
                        "--steps is DQN's; {} trains by TRPO: give --iterations, or \
                         steps_per_iteration in --config",
                        id.name()
                    )));
                }
                let opts = TrpoOptions {
                    config,
                    iterations,
                    seed: seed.unwrap_or(1),
                    out,
                    json,
                };
                return run_trpo(id, opts);
            }
            if iterations.is_some() {
                return Err(Error::invalid(format!(
                    "--iterations is TRPO's (Hopper, Walker); {} trains a DQN: give --steps",
                    id.name()
                )));
            }
            let mut c = match &config {
                Some(p) => read_dqn_config(p, dqn_defaults(id))?,
                None => dqn_defaults(id),
            };
            if let Some(n) = steps {
                c.steps = n;
            }
            if let Some(s) = seed {
                c.seed = s;
            }
            c.check()?;
            let out = out.unwrap_or_else(|| {
                PathBuf::from(format!(
                    "models/{}-dqn.json",
                    id.name().to_ascii_lowercase()
                ))
            });
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
            let expert = control::with_env(
                id,
                TrainExpert {
                    config: c,
                    quiet: json,
                },
            )?;
            expert.save(&out)?;
            if json {
                return json_line(&serde_json::json!({
                    "env": expert.env,
                    "best_return": expert.best.mean_return,
                    "best_step": expert.best.step,
                    "steps": expert.config.steps,
                    "seconds": expert.seconds,
                    "out": out.display().to_string(),
                }));
            }
            outln!(
                "DQN expert for {}: greedy return {:.2} at step {} of {} ({:.1} s) -> {}",
                expert.env,
                expert.best.mean_return,
                expert.best.step,
                expert.config.steps,
                expert.seconds,
                out.display()
            );
            Ok(())
        }
    }
}

/// What `control expert` passes to TRPO.
struct TrpoOptions {
    config: Option<PathBuf>,
    iterations: Option<usize>,
    seed: u64,
    out: Option<PathBuf>,
    json: bool,
}

/// A TRPO config file: any [`TrpoConfig`] keys, the rest at their defaults; errors name the
/// file and line.
fn read_trpo_config(path: &Path) -> Result<TrpoConfig> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    toml::from_str(&text).map_err(|e| Error::toml(path, &text, &e))
}

/// One progress line per evaluation.
fn print_evaluation(e: &Evaluation) {
    eprintln!(
        "iteration {:>4}  steps {:>8}  return {:>8.1}  length {:>6.1}  distance {:>6.2}  \
         return@100 {:>6.1}  train return {:>8}  std {:.3}  {:>6.0} s",
        e.iteration,
        e.steps,
        e.mean_return,
        e.mean_episode_length,
        e.mean_distance.unwrap_or(f64::NAN),
        e.mean_return_100,
        e.train_return.map_or("-".into(), |r| format!("{r:.1}")),
        e.action_std,
        e.seconds
    );
}

fn run_trpo(id: EnvId, opts: TrpoOptions) -> Result<()> {
    let mut c = match &opts.config {
        Some(p) => read_trpo_config(p)?,
        None => TrpoConfig::default(),
    };
    if let Some(n) = opts.iterations {
        c.iterations = n;
    }
    c.check()?;
    let out = opts.out.unwrap_or_else(|| {
        PathBuf::from(format!(
            "models/experts/{}-trpo.json",
            id.name().to_ascii_lowercase()
        ))
    });
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let quiet = opts.json;
    let progress = |e: &Evaluation| {
        if !quiet {
            print_evaluation(e)
        }
    };
    let expert = match id {
        EnvId::Hopper => train_trpo(&control::Hopper::new(), &c, opts.seed, progress)?,
        EnvId::Walker => train_trpo(&control::Walker::new(), &c, opts.seed, progress)?,
        _ => {
            return Err(Error::invalid(format!(
                "{}: TRPO trains the continuous environments (Hopper, Walker)",
                id.name()
            )))
        }
    };
    expert.save(&out)?;
    let b = &expert.best;
    if opts.json {
        return json_line(&serde_json::json!({
            "env": expert.env,
            "best_return": b.mean_return,
            "best_iteration": b.iteration,
            "best_distance": b.mean_distance,
            "best_return_100": b.mean_return_100,
            "iterations": expert.config.iterations,
            "steps": expert.config.iterations * expert.config.steps_per_iteration,
            "seed": expert.seed,
            "seconds": expert.seconds,
            "out": out.display().to_string(),
        }));
    }
    outln!(
        "TRPO expert for {}: mean-action return {:.1} (distance {:.2}, length {:.0}, return@100 \
         {:.1}) at iteration {} of {} ({:.1} s) -> {}",
        expert.env,
        b.mean_return,
        b.mean_distance.unwrap_or(f64::NAN),
        b.mean_episode_length,
        b.mean_return_100,
        b.iteration,
        expert.config.iterations,
        expert.seconds,
        out.display()
    );
    Ok(())
}
