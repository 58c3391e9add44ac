//! DAgger (Ross et al. 2011): roll in with the mixture of expert and learner, label every
//! visited state with the expert's action, add it to the aggregate, retrain on the aggregate.
//! The states of a recurrent policy are whole histories, so the aggregate keeps trajectories,
//! each as its instance, reset seed and actions only: a minibatch is replayed from those when it
//! is drawn. Recorded observations grow with every iteration's roll-ins and the actions are a
//! small fraction of them (docs/results.md, "Why the defaults"); replaying a batch costs far less
//! than its gradient step.

use super::sl::likelihood_step;
use crate::error::Result;
use crate::imitation::config::DaggerSettings;
use crate::imitation::learner::{decode, encode, sample_indices, Ctx, Learner, UpdateStats};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{replay, rollout, Record, RollIn, Trajectory};
use crate::imitation::task::Task;
use crate::nn::Adam;

pub struct Dagger {
    settings: DaggerSettings,
    adam: Adam,
    data: Vec<Visited>,
}

/// One aggregated trajectory: enough to replay it.
#[derive(Clone, Debug, PartialEq)]
pub struct Visited {
    pub instance: usize,
    pub reset_seed: u64,
    pub actions: Vec<usize>,
}

const RECORD: Record = Record {
    expert_q: false,
    expert_action: true,
};

impl Dagger {
    /// The learner for a policy of `d` parameters.
    pub fn new(settings: &DaggerSettings, d: usize) -> Result<Self> {
        Ok(Dagger {
            adam: settings.adam.build(d)?,
            settings: settings.clone(),
            data: Vec::new(),
        })
    }

    /// Trajectories aggregated so far.
    pub fn aggregate(&self) -> &[Visited] {
        &self.data
    }
}

impl<T: Task> Learner<T> for Dagger {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let s = &self.settings;
        let beta = s.alpha.at(ctx.iteration - 1);
        let instances = ctx.sample_instances(s.episodes, 0);
        let actor = NnActor {
            policy: ctx.policy,
            params,
        };
        let new = rollout(
            ctx.task,
            Some(&actor),
            &instances,
            RollIn::Mixture { alpha: beta },
            RECORD,
            ctx.seed,
            ctx.cfg.threads,
        )?;
        let train_cost = new.iter().map(|t| t.outcome.cost).sum::<f64>() / new.len() as f64;
        self.data.extend(new.into_iter().map(|t| Visited {
            instance: t.instance,
            reset_seed: t.reset_seed,
            actions: t.actions,
        }));
        let mut last = UpdateStats::default();
        let mut loss = 0.0;
        let steps = self.settings.steps;
        let scale = ctx
            .cfg
            .schedule(self.settings.lr_final, self.settings.weight_decay)
            .at(ctx.iteration, &self.settings.adam);
        for s in 0..steps {
            let pick = sample_indices(
                self.data.len(),
                self.settings.episodes.min(self.data.len()),
                ctx.seed ^ (s as u64 + 1),
            );
            let replayed: Vec<Trajectory> = pick
                .iter()
                .map(|&i| {
                    let v = &self.data[i];
                    replay(ctx.task, v.instance, v.reset_seed, &v.actions, RECORD)
                })
                .collect::<Result<_>>()?;
            let batch: Vec<&Trajectory> = replayed.iter().collect();
            last = likelihood_step(
                &mut self.adam,
                ctx.policy,
                params,
                &batch,
                scale,
                (self.settings.input_dropout, ctx.dropout_seed(s as u64)),
            )?;
            if last.skipped.is_some() {
                break;
            }
            loss += last.loss / steps as f64;
        }
        Ok(UpdateStats {
            train_cost,
            loss,
            alpha: beta,
            ..last
        })
    }

    fn state(&self) -> Result<serde_json::Value> {
        let aggregate: Vec<(usize, u64, &[usize])> = self
            .data
            .iter()
            .map(|v| (v.instance, v.reset_seed, v.actions.as_slice()))
            .collect();
        Ok(serde_json::json!({ "adam": encode(&self.adam)?, "aggregate": encode(&aggregate)? }))
    }

    fn restore(&mut self, mut state: serde_json::Value, task: &T) -> Result<()> {
        self.adam = decode(state["adam"].take(), "optimizer")?;
        let aggregate: Vec<(usize, u64, Vec<usize>)> =
            decode(state["aggregate"].take(), "DAgger aggregate")?;
        // Replayed once here, so that a checkpoint that does not fit the task fails now.
        for (i, seed, actions) in &aggregate {
            replay(task, *i, *seed, actions, RECORD)?;
        }
        self.data = aggregate
            .into_iter()
            .map(|(instance, reset_seed, actions)| Visited {
                instance,
                reset_seed,
                actions,
            })
            .collect();
        Ok(())
    }
}
