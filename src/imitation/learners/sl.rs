//! Behaviour cloning (SL): maximum likelihood of the expert's actions on the expert's own
//! trajectories of the training set.
//!
//! Each iteration rolls the expert out on its sampled instances with the iteration's seed, as
//! every other learner rolls in: where the training task perturbs its episodes (geometry
//! jitter, appearance resampling) SL sees a fresh perturbation each time, and elsewhere the
//! expert's trajectory of an instance is the same whatever the seed. Rolling each instance out
//! once instead fixed one perturbed copy of it for the whole run, which SL then fitted
//! (docs/results.md, "Why the defaults").

use crate::error::Result;
use crate::imitation::config::{SlSettings, StepScale};
use crate::imitation::learner::{guarded_step, optimizer_state, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{actions, episode_batch, input_dropout, per_step};
use crate::imitation::rollout::{rollout, Record, RollIn, Trajectory};
use crate::imitation::task::Task;
use crate::nn::{Adam, Objective, Policy};

pub struct Sl {
    settings: SlSettings,
    adam: Adam,
}

impl Sl {
    /// The learner for a policy of `d` parameters.
    pub fn new(settings: &SlSettings, d: usize) -> Result<Self> {
        Ok(Sl {
            adam: settings.adam.build(d)?,
            settings: settings.clone(),
        })
    }
}

/// One Adam step on -sum log pi(expert action) over `batch`, averaged per trajectory.
pub(crate) fn likelihood_step(
    adam: &mut Adam,
    policy: &dyn Policy<f32>,
    params: &mut [f32],
    batch: &[&Trajectory],
    scale: StepScale,
    dropout: (f64, u64),
) -> Result<UpdateStats> {
    let k = batch.len() as f32;
    let mut eb = episode_batch(batch, policy.context_dim().is_some())?;
    input_dropout(policy, &mut eb, dropout.0, dropout.1);
    let labels = actions(batch, true)?;
    let weights: Vec<Vec<f32>> = batch.iter().map(|t| vec![-1.0 / k; t.len()]).collect();
    let adv = per_step(batch, &weights);
    let g = policy.gradients(
        params,
        &eb,
        &Objective::LogProbAdvantage {
            actions: &labels,
            advantages: &adv,
        },
        None,
    )?;
    let mut stats = UpdateStats {
        train_cost: f64::NAN,
        loss: g.loss as f64,
        kl: f64::NAN,
        alpha: f64::NAN,
        ..UpdateStats::default()
    };
    match guarded_step(adam, params, &g.grad, stats.loss, scale)? {
        Ok(info) => stats.grad_norm = info.grad_norm,
        Err(why) => stats.skipped = Some(why),
    }
    Ok(stats)
}

impl<T: Task> Learner<T> for Sl {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let record = Record {
            expert_q: false,
            expert_action: true,
        };
        let expert = rollout::<T, crate::imitation::policy::NnActor>(
            ctx.task,
            None,
            &ctx.sample_instances(self.settings.episodes, 0),
            RollIn::Mixture { alpha: 1.0 },
            record,
            ctx.seed,
            ctx.cfg.threads,
        )?;
        let batch: Vec<&Trajectory> = expert.iter().collect();
        let mut stats = likelihood_step(
            &mut self.adam,
            ctx.policy,
            params,
            &batch,
            ctx.cfg
                .schedule(self.settings.lr_final, self.settings.weight_decay)
                .at(ctx.iteration, &self.settings.adam),
            (self.settings.input_dropout, ctx.dropout_seed(0)),
        )?;
        stats.alpha = 1.0;
        Ok(stats)
    }

    optimizer_state!();
}
