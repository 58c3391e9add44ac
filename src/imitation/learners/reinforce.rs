//! REINFORCE (Williams 1992) with the episode cost: roll out the learner, and descend
//! sum_t (G_t - b_t) log pi(a_t | s_t), where G_t is the cost-to-go from step t and the
//! baseline b_t the batch mean of G_t at step t (over the episodes that reach it) or a linear
//! b(s) ([`super::returns`]).

use super::returns::{learner_episodes, Returns};
use crate::error::Result;
use crate::imitation::config::RlSettings;
use crate::imitation::learner::{decode, encode, guarded_step, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{actions, episode_batch, per_step};
use crate::imitation::task::Task;
use crate::nn::{Adam, Objective};
use serde::{Deserialize, Serialize};

pub struct Reinforce {
    settings: RlSettings,
    state: State,
}

/// What the learner carries between iterations.
#[derive(Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    adam: Adam,
    returns: Returns,
}

impl Reinforce {
    /// The learner for a policy of `d` parameters.
    pub fn new(settings: &RlSettings, d: usize) -> Result<Self> {
        Ok(Reinforce {
            state: State {
                adam: settings.adam.build(d)?,
                returns: Returns::default(),
            },
            settings: settings.clone(),
        })
    }
}

impl<T: Task> Learner<T> for Reinforce {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let trajs = learner_episodes(ctx, params, self.settings.episodes)?;
        let refs: Vec<_> = trajs.iter().collect();
        let k = refs.len() as f64;
        let adv: Vec<Vec<f32>> = self
            .state
            .returns
            .advantages(self.settings.baseline, &refs, ctx.iteration)?
            .iter()
            .map(|g| g.iter().map(|&v| (v / k) as f32).collect())
            .collect();
        let batch = episode_batch(&refs, ctx.policy.context_dim().is_some())?;
        let taken = actions(&refs, false)?;
        let g = ctx.policy.gradients(
            params,
            &batch,
            &Objective::LogProbAdvantage {
                actions: &taken,
                advantages: &per_step(&refs, &adv),
            },
            None,
        )?;
        let mut stats = UpdateStats {
            train_cost: refs.iter().map(|t| t.outcome.cost).sum::<f64>() / k,
            loss: g.loss as f64,
            kl: f64::NAN,
            alpha: 0.0,
            ..UpdateStats::default()
        };
        match guarded_step(
            &mut self.state.adam,
            params,
            &g.grad,
            stats.loss,
            ctx.cfg
                .schedule(self.settings.lr_final, self.settings.weight_decay)
                .at(ctx.iteration, &self.settings.adam),
        )? {
            Ok(info) => stats.grad_norm = info.grad_norm,
            Err(why) => stats.skipped = Some(why),
        }
        Ok(stats)
    }

    fn state(&self) -> Result<serde_json::Value> {
        encode(&self.state)
    }

    fn restore(&mut self, state: serde_json::Value, _task: &T) -> Result<()> {
        self.state = decode(state, "REINFORCE")?;
        Ok(())
    }
}
