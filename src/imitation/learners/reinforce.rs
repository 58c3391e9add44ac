//! REINFORCE (Williams 1992) with the episode cost: roll out the learner, and descend
//! sum_t (G_t - b_t) log pi(a_t | s_t), where G_t is the cost-to-go from step t and the
//! baseline b_t the batch mean of G_t at step t (over the episodes that reach it).

use crate::error::Result;
use crate::imitation::config::RlSettings;
use crate::imitation::learner::{guarded_step, optimizer_state, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{actions, episode_batch, per_step, NnActor};
use crate::imitation::rollout::{rollout, Record, RollIn};
use crate::imitation::task::Task;
use crate::nn::{Adam, Objective};

pub struct Reinforce {
    settings: RlSettings,
    adam: Adam,
}

impl Reinforce {
    /// The learner for a policy of `d` parameters.
    pub fn new(settings: &RlSettings, d: usize) -> Result<Self> {
        Ok(Reinforce {
            adam: settings.adam.build(d)?,
            settings: settings.clone(),
        })
    }
}

impl<T: Task> Learner<T> for Reinforce {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let instances = ctx.sample_instances(self.settings.episodes, 0);
        let actor = NnActor {
            policy: ctx.policy,
            params,
        };
        let trajs = rollout(
            ctx.task,
            Some(&actor),
            &instances,
            RollIn::Mixture { alpha: 0.0 },
            Record::default(),
            ctx.seed,
            ctx.cfg.threads,
        )?;
        let refs: Vec<_> = trajs.iter().collect();
        let k = refs.len() as f32;
        let to_go: Vec<Vec<f64>> = refs
            .iter()
            .map(|t| {
                let mut g = t.costs.clone();
                for i in (0..g.len().saturating_sub(1)).rev() {
                    g[i] += g[i + 1];
                }
                g
            })
            .collect();
        let t_max = refs.iter().map(|t| t.len()).max().unwrap_or(0);
        let baseline: Vec<f64> = (0..t_max)
            .map(|t| {
                let (s, n) = to_go
                    .iter()
                    .filter(|g| g.len() > t)
                    .fold((0.0, 0.0), |(s, n), g| (s + g[t], n + 1.0));
                s / n
            })
            .collect();
        let adv: Vec<Vec<f32>> = to_go
            .iter()
            .map(|g| {
                g.iter()
                    .enumerate()
                    .map(|(t, &v)| ((v - baseline[t]) / k as f64) as f32)
                    .collect()
            })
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
            train_cost: refs.iter().map(|t| t.outcome.cost).sum::<f64>() / k as f64,
            loss: g.loss as f64,
            kl: f64::NAN,
            alpha: 0.0,
            ..UpdateStats::default()
        };
        match guarded_step(
            &mut self.adam,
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

    optimizer_state!();
}
