//! `bench envs`: environment steps per second under uniformly random actions, the median of
//! several repeats per environment.

use crate::control::{self, Env, EnvId, EnvVisitor, RandomPolicy};
use crate::error::{Error, Result};

/// Environment steps per second under uniformly random actions, resets included: runs at
/// least `steps` steps (whole episodes; episode `i` resets with seed `seed + i`).
pub fn steps_per_second<E: Env>(env: &mut E, steps: usize, seed: u64) -> Result<f64> {
    if steps == 0 {
        return Err(Error::invalid("a benchmark needs at least one step"));
    }
    let mut policy = RandomPolicy::new(env.action_space(), seed);
    let start = std::time::Instant::now();
    let (mut done, mut episode) = (0usize, 0u64);
    while done < steps {
        env.reset(seed.wrapping_add(episode));
        episode += 1;
        loop {
            let step = env.step(policy.act())?;
            done += 1;
            if step.terminated || step.truncated {
                break;
            }
        }
    }
    Ok(done as f64 / start.elapsed().as_secs_f64())
}

struct Time {
    steps: usize,
    seed: u64,
}

impl EnvVisitor<Result<f64>> for Time {
    fn visit<E: Env>(self, mut env: E) -> Result<f64> {
        steps_per_second(&mut env, self.steps, self.seed)
    }
}

/// Each environment's median steps per second over `repeats` runs of `steps` steps (repeat `r`
/// seeded `seed + r`).
pub fn run(ids: &[EnvId], steps: usize, repeats: usize, seed: u64) -> Result<Vec<(EnvId, f64)>> {
    if repeats == 0 {
        return Err(Error::invalid("--repeats must be at least 1"));
    }
    ids.iter()
        .map(|&id| {
            let mut rates = (0..repeats)
                .map(|r| {
                    control::with_env(
                        id,
                        Time {
                            steps,
                            seed: seed + r as u64,
                        },
                    )
                })
                .collect::<Result<Vec<f64>>>()?;
            rates.sort_by(f64::total_cmp);
            Ok((id, rates[rates.len() / 2]))
        })
        .collect()
}
