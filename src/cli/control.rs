//! `aggrevated control`: list the control environments, roll out simple policies.

use crate::control::{self, EnvId, EnvVisitor, RolloutStats, SimplePolicy};
use crate::{Error, Result};
use clap::Subcommand;
use serde::Serialize;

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
    println!("{text}");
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
            println!(
                "{:<15} {:>4} {:<22} {:>6}  description",
                "env", "obs", "actions", "limit"
            );
            for i in &infos {
                println!(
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
            println!("env                  {}", id.name());
            println!("episodes             {}", stats.episodes);
            println!("mean_return          {:.4}", stats.mean_return);
            println!("mean_episode_length  {:.3}", stats.mean_episode_length);
            if let Some(d) = stats.mean_distance {
                println!("mean_distance        {d:.4}");
            }
            Ok(())
        }
    }
}
