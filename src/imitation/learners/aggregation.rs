//! Learning from an aggregate (Ross et al. 2011; Ross & Bagnell 2014): roll in with the
//! mixture of expert and learner, label every visited state by the expert, add it to the
//! aggregate, retrain on the aggregate (follow the leader on the iterations' losses). The label
//! is the one difference between the two members:
//! - DAgger: the expert's action, retrained on by maximum likelihood;
//! - AggreVaTe: the expert's cost-to-go Q*(s, a) of every action, retrained on by the
//!   cost-sensitive loss sum_a pi(a|s) A*(s, a) that AggreVaTeD descends one step at a time
//!   (its Eq. 7), so AggreVaTeD is AggreVaTe with the leader replaced by one gradient step.
//!
//! The states of a recurrent policy are whole histories, so the aggregate keeps trajectories,
//! each as its instance, reset seed and actions only: a minibatch is replayed from those when it
//! is drawn, and its labels computed again. Recorded observations grow with every iteration's
//! roll-ins and the actions are a small fraction of them (docs/results.md, "Why the defaults");
//! replaying a batch costs far less than its gradient step.

use super::sl::likelihood_step;
use crate::error::{Error, Result};
use crate::imitation::config::{DaggerSettings, StepScale};
use crate::imitation::learner::{
    decode, encode, guarded_step, sample_indices, Ctx, Learner, UpdateStats,
};
use crate::imitation::policy::{advantages, episode_batch, input_dropout, NnActor};
use crate::imitation::rollout::{replay, rollout, Record, RollIn, Trajectory};
use crate::imitation::task::Task;
use crate::nn::{Adam, DistBatch, Objective, Policy};

/// What the expert labels a visited state with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Label {
    /// Its action (DAgger).
    ExpertAction,
    /// Its cost-to-go of every action (AggreVaTe), fitted with entropy bonus `entropy`.
    CostToGo { entropy: f32 },
}

impl Label {
    fn record(self) -> Record {
        Record {
            expert_q: self != Label::ExpertAction,
            expert_action: self == Label::ExpertAction,
        }
    }
}

pub struct Aggregation {
    settings: DaggerSettings,
    label: Label,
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

impl Aggregation {
    /// The learner for a policy of `d` parameters, labelling by `label`.
    pub fn new(settings: &DaggerSettings, d: usize, label: Label) -> Result<Self> {
        Ok(Aggregation {
            adam: settings.adam.build(d)?,
            settings: settings.clone(),
            label,
            data: Vec::new(),
        })
    }

    /// Trajectories aggregated so far.
    pub fn aggregate(&self) -> &[Visited] {
        &self.data
    }
}

/// One Adam step on AggreVaTe's cost-sensitive loss over `batch`, whose states are labelled
/// by the expert's recorded Q*.
fn cost_sensitive_step(
    adam: &mut Adam,
    policy: &dyn Policy<f32>,
    params: &mut [f32],
    batch: &[&Trajectory],
    actions: usize,
    (scale, entropy): (StepScale, f32),
    dropout: (f64, u64),
) -> Result<UpdateStats> {
    let adv = advantages(batch, actions, 0.0)?;
    expected_advantage_step(adam, policy, params, batch, adv, (scale, entropy), dropout)
}

/// One Adam step on sum over the states of `batch` of sum_a pi(a|s) (A(s, a) + tau log
/// pi(a|s)) for the advantages `adv` `(T, B, A)`, averaged per trajectory: the cost-sensitive
/// fit of AggreVaTe and of CPI's classifiers.
pub(crate) fn expected_advantage_step(
    adam: &mut Adam,
    policy: &dyn Policy<f32>,
    params: &mut [f32],
    batch: &[&Trajectory],
    mut adv: ndarray::Array3<f32>,
    (scale, entropy): (StepScale, f32),
    dropout: (f64, u64),
) -> Result<UpdateStats> {
    let k = batch.len() as f32;
    let mut eb = episode_batch(batch, policy.context_dim().is_some())?;
    input_dropout(policy, &mut eb, dropout.0, dropout.1);
    if entropy > 0.0 {
        // The bonus is of the policy being fitted, not of the one that rolled the data in.
        let trace = policy.forward(params, &eb)?;
        let DistBatch::Categorical { log_probs, .. } = &trace.dist else {
            return Err(Error::invalid(
                "a cost-sensitive fit needs a categorical policy",
            ));
        };
        for (b, t) in batch.iter().enumerate() {
            for ((s, a), &legal) in t.legal.indexed_iter() {
                if legal {
                    adv[[s, b, a]] += entropy * log_probs[[s, b, a]];
                }
            }
        }
    }
    let g = policy.gradients(params, &eb, &Objective::ExpectedAdvantage(&adv), None)?;
    let grad: Vec<f32> = g.grad.iter().map(|v| v / k).collect();
    let mut stats = UpdateStats {
        train_cost: f64::NAN,
        loss: g.loss as f64 / k as f64,
        kl: f64::NAN,
        alpha: f64::NAN,
        ..UpdateStats::default()
    };
    match guarded_step(adam, params, &grad, stats.loss, scale)? {
        Ok(info) => stats.grad_norm = info.grad_norm,
        Err(why) => stats.skipped = Some(why),
    }
    Ok(stats)
}

impl<T: Task> Learner<T> for Aggregation {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let s = &self.settings;
        let record = self.label.record();
        if self.label != Label::ExpertAction && ctx.task.action_space().is_continuous() {
            return Err(Error::invalid(
                "aggrevate labels states with Q* of every action, which a continuous task \
                 does not have (use aggrevated, whose Monte-Carlo Q* is of the sampled action)",
            ));
        }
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
            record,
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
                    replay(ctx.task, v.instance, v.reset_seed, &v.actions, record)
                })
                .collect::<Result<_>>()?;
            let batch: Vec<&Trajectory> = replayed.iter().collect();
            let dropout = (self.settings.input_dropout, ctx.dropout_seed(s as u64));
            last = match self.label {
                Label::ExpertAction => {
                    likelihood_step(&mut self.adam, ctx.policy, params, &batch, scale, dropout)?
                }
                Label::CostToGo { entropy } => cost_sensitive_step(
                    &mut self.adam,
                    ctx.policy,
                    params,
                    &batch,
                    ctx.task.num_actions(),
                    (scale, entropy),
                    dropout,
                )?,
            };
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
            replay(task, *i, *seed, actions, self.label.record())?;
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
