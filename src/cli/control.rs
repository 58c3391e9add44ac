//! `aggrevated control`: list the control environments, roll out simple policies, train the
//! DQN experts of the discrete ones.

use crate::control::dqn::{train_dqn, DqnConfig, DqnExpert};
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
    /// Runs whole episodes of a built-in policy and prints mean return, mean episode length
    /// and (Hopper, Walker) mean forward distance.
    Rollout {
        /// Environment name (see `control envs`).
        #[arg(long)]
        env: String,
        /// `random` (uniform actions) or `zero` (zero torques / action 0).
        #[arg(long, default_value = "random")]
        policy: String,
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        /// Episode i resets with seed + i; random actions draw from a stream seeded by it.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Print JSON (keys mean_return, mean_episode_length, mean_distance).
        #[arg(long)]
        json: bool,
    },
    /// Trains a DQN expert for a discrete environment (CartPole-v1, Acrobot-v1,
    /// Acrobot-POMDP, whose expert sees the full state) and writes it as JSON; `train --env`
    /// reads its Q-network as Q*. Prints the greedy return of each evaluation.
    Expert {
        #[arg(long)]
        env: String,
        /// A TOML file with any DQN keys (hidden, steps, buffer, batch, gamma, lr, clip_norm,
        /// learning_starts, train_every, target_every, epsilon_start, epsilon_end,
        /// epsilon_fraction, eval_every, eval_episodes, seed); the flags override it.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Environment steps in all.
        #[arg(long)]
        steps: Option<usize>,
        #[arg(long)]
        seed: Option<u64>,
        /// The expert file (default models/<env>-dqn.json).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Print one JSON object at the end (keys env, best_return, best_step, steps, seconds,
        /// out) instead of the progress lines.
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
            json,
        } => {
            let id: EnvId = env.parse()?;
            let policy: SimplePolicy = policy.parse()?;
            let stats = control::with_env(
                id,
                Rollout {
                    policy,
                    episodes,
                    seed,
                },
            )?;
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
            seed,
            out,
            json,
        } => {
            let id: EnvId = env.parse()?;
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
