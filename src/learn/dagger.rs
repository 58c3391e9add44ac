//! DAgger (Ross et al. 2011): roll in with the mixture of expert and learner, label every
//! visited state with the expert's action, add it to the aggregate, retrain on the aggregate.
//! The states of a recurrent policy are whole histories, so the aggregate keeps trajectories.

use super::policy::NnActor;
use super::rollout::{replay, rollout, Record, RollIn, Trajectory};
use super::sl::likelihood_step;
use super::task::Task;
use super::train::{decode, encode, sample_indices, Ctx, Learner, UpdateStats};
use crate::error::Result;
use crate::nn::Adam;

pub struct Dagger {
    adam: Adam,
    data: Vec<Trajectory>,
}

impl Dagger {
    pub fn new(adam: Adam) -> Self {
        Dagger {
            adam,
            data: Vec::new(),
        }
    }

    /// Trajectories aggregated so far.
    pub fn aggregate(&self) -> &[Trajectory] {
        &self.data
    }
}

impl<T: Task> Learner<T> for Dagger {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let beta = ctx.cfg.alpha.at(ctx.iteration - 1);
        let instances = ctx.sample_instances(0);
        let actor = NnActor {
            policy: ctx.policy,
            params,
        };
        let record = Record {
            expert_q: false,
            expert_action: true,
        };
        let new = rollout(
            ctx.task,
            Some(&actor),
            &instances,
            RollIn::Mixture { alpha: beta },
            record,
            ctx.seed,
            ctx.cfg.threads,
        )?;
        let train_cost = new.iter().map(|t| t.outcome.cost).sum::<f64>() / new.len() as f64;
        self.data.extend(new);
        let mut last = UpdateStats::default();
        let mut loss = 0.0;
        let steps = ctx.cfg.dagger_steps;
        for s in 0..steps {
            let pick = sample_indices(
                self.data.len(),
                ctx.cfg.episodes.min(self.data.len()),
                ctx.seed ^ (s as u64 + 1),
            );
            let batch: Vec<&Trajectory> = pick.iter().map(|&i| &self.data[i]).collect();
            last = likelihood_step(
                &mut self.adam,
                ctx.policy,
                params,
                &batch,
                ctx.cfg.decay(&ctx.cfg.adam),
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
            .map(|t| (t.instance, t.reset_seed, t.actions.as_slice()))
            .collect();
        Ok(serde_json::json!({ "adam": encode(&self.adam)?, "aggregate": encode(&aggregate)? }))
    }

    fn restore(&mut self, mut state: serde_json::Value, task: &T) -> Result<()> {
        self.adam = decode(state["adam"].take(), "optimizer")?;
        let aggregate: Vec<(usize, u64, Vec<usize>)> =
            decode(state["aggregate"].take(), "DAgger aggregate")?;
        let record = Record {
            expert_q: false,
            expert_action: true,
        };
        self.data = aggregate
            .iter()
            .map(|(i, seed, actions)| replay(task, *i, *seed, actions, record))
            .collect::<Result<_>>()?;
        Ok(())
    }
}
