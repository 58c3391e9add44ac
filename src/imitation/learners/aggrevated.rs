//! AggreVaTeD (Sun et al. 2017, Algorithm 1): roll in with the mixture of expert and learner,
//! ask the expert for Q*(s, a) of every action at every visited state, and descend the
//! full-information objective sum_t sum_a pi(a|s_t) A*(s_t, a) (Eq. 7) — with Adam, or with the
//! natural gradient: preconditioned by the Fisher of the K trajectories' score vectors and
//! scaled to a KL bound. On a continuous task the objective is the sampled-action Eq. 8/9
//! ([`super::sampled`]) under the same two updates; either may start by cloning the expert
//! (`[algo.continuous] clone_iterations`, the paper's initialisation on Hopper and Walker).

use super::natural_step::{natural_step, NaturalOutcome};
use super::sampled::SampledAdvantages;
use super::sl::likelihood_step;
use crate::error::Error;
use crate::error::Result;
use crate::imitation::config::{
    AggrevatedSettings, ContinuousSettings, NaturalSettings, StepScale,
};
use crate::imitation::learner::{
    decode, encode, guarded_step, sample_indices, Ctx, Learner, UpdateStats,
};
use crate::imitation::policy::{
    actions, advantages, episode_batch, input_dropout, proposals, NnActor,
};
use crate::imitation::rollout::{rollout, Record, RollIn, Trajectory};
use crate::imitation::task::Task;
use crate::nn::{Actions, Adam, EpisodeBatch, Gradients, NaturalGradient, Objective, Policy};
use ndarray::{Array2, Array3};
use serde::{Deserialize, Serialize};

pub struct AggreVaTeD {
    update: Update,
    /// The optimizer of the behaviour-cloning iterations (apart from the update's own).
    clone_adam: Adam,
    sampled: SampledAdvantages,
    /// The natural gradient's last K x P score matrix, written over by the next iteration:
    /// allocated afresh (K = 50, MLP[1000]: about 100 MB) its pages were faulted in again every
    /// iteration (docs/results.md, "Speed").
    scores: Option<ndarray::Array2<f32>>,
}

/// How the objective's gradient moves the parameters.
enum Update {
    Adam {
        settings: AggrevatedSettings,
        adam: Adam,
    },
    Natural {
        settings: NaturalSettings,
        solver: NaturalGradient,
    },
}

impl AggreVaTeD {
    /// Regular AggreVaTeD for a policy of `d` parameters.
    pub fn regular(settings: &AggrevatedSettings, d: usize) -> Result<Self> {
        Ok(AggreVaTeD {
            update: Update::Adam {
                adam: settings.adam.build(d)?,
                settings: settings.clone(),
            },
            clone_adam: settings.adam.build(d)?,
            sampled: SampledAdvantages::default(),
            scores: None,
        })
    }

    /// Natural AggreVaTeD for a policy of `d` parameters (which its cloning iterations' Adam
    /// needs, with regular AggreVaTeD's default settings).
    pub fn natural(settings: &NaturalSettings, d: usize) -> Result<Self> {
        Ok(AggreVaTeD {
            update: Update::Natural {
                solver: settings.natural.build()?,
                settings: settings.clone(),
            },
            clone_adam: AggrevatedSettings::default().adam.build(d)?,
            sampled: SampledAdvantages::default(),
            scores: None,
        })
    }

    fn continuous(&self) -> &ContinuousSettings {
        match &self.update {
            Update::Adam { settings, .. } => &settings.continuous,
            Update::Natural { settings, .. } => &settings.continuous,
        }
    }

    /// One behaviour-cloning iteration: `clone_steps` Adam steps on the expert's
    /// demonstrations from K fixed starts.
    fn clone_expert<T: Task>(
        &mut self,
        ctx: &Ctx<'_, T>,
        params: &mut [f32],
    ) -> Result<UpdateStats> {
        let (episodes, _, _) = self.roll_in();
        let starts = sample_indices(ctx.task.len(), episodes, ctx.cfg.seed ^ CLONE_SALT);
        let record = Record {
            expert_q: false,
            expert_action: true,
        };
        let demos = rollout::<T, NnActor>(
            ctx.task,
            None,
            &starts,
            RollIn::Mixture { alpha: 1.0 },
            record,
            ctx.seed,
            ctx.cfg.threads,
        )?;
        let batch: Vec<&Trajectory> = demos.iter().collect();
        let scale = StepScale {
            lr: 1.0,
            decay: 0.0,
        };
        let mut stats = UpdateStats::default();
        for _ in 0..self.continuous().clone_steps {
            stats = likelihood_step(
                &mut self.clone_adam,
                ctx.policy,
                params,
                &batch,
                scale,
                (0.0, 0),
            )?;
            if stats.skipped.is_some() {
                break;
            }
        }
        stats.alpha = 1.0;
        stats.train_cost = batch.iter().map(|t| t.outcome.cost).sum::<f64>() / batch.len() as f64;
        Ok(stats)
    }

    /// (episodes, alpha, entropy) of either update.
    fn roll_in(&self) -> (usize, crate::imitation::config::AlphaSchedule, f64) {
        match &self.update {
            Update::Adam { settings: s, .. } => (s.episodes, s.alpha, s.entropy),
            Update::Natural { settings: s, .. } => (s.episodes, s.alpha, s.entropy),
        }
    }
}

/// Salt of the cloning iterations' fixed start states.
const CLONE_SALT: u64 = 0x636c_6f6e_6500_0000;

/// What the iteration's roll-ins teach: Q* of every action (a discrete task's Eq. 7), or the
/// taken actions with their sampled advantages (a continuous task's Eq. 8/9).
enum Signal {
    Full(Array3<f32>),
    Sampled {
        taken: Actions<f32>,
        advantages: Array2<f32>,
        /// log pi(a_t | s_t) under the roll-in's parameters, for the importance weights of
        /// the further steps of an iteration.
        roll_in: Option<Array2<f32>>,
    },
}

impl Signal {
    /// The objective at `params`: a sampled signal's advantages are weighted by
    /// pi_params(a | s) / pi_roll-in(a | s) once the parameters have moved (Eq. 8's
    /// importance weighting), so further steps on the same roll-outs stay unbiased.
    fn gradients(
        &self,
        policy: &dyn Policy<f32>,
        params: &[f32],
        batch: &EpisodeBatch<f32>,
        score: Option<&Actions<f32>>,
        buffer: Option<Array2<f32>>,
    ) -> Result<Gradients<f32>> {
        match self {
            Signal::Full(adv) => policy.gradients_reusing(
                params,
                batch,
                &Objective::ExpectedAdvantage(adv),
                score,
                buffer,
            ),
            Signal::Sampled {
                taken,
                advantages,
                roll_in,
            } => {
                let weighted = match roll_in {
                    Some(old) => {
                        let trace = policy.forward(params, batch)?;
                        let now = trace.dist.log_prob(taken, &trace.lengths)?;
                        advantages * &(now - old).mapv(f32::exp)
                    }
                    None => advantages.clone(),
                };
                policy.gradients_reusing(
                    params,
                    batch,
                    &Objective::LogProbAdvantage {
                        actions: taken,
                        advantages: &weighted,
                    },
                    score,
                    buffer,
                )
            }
        }
    }
}

impl<T: Task> Learner<T> for AggreVaTeD {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        if ctx.iteration <= self.continuous().clone_iterations {
            return self.clone_expert(ctx, params);
        }
        let (episodes, alpha, entropy) = self.roll_in();
        let alpha = alpha.at(ctx.iteration - 1);
        let continuous = ctx.task.action_space().is_continuous();
        if continuous && entropy > 0.0 {
            return Err(Error::invalid(
                "an entropy bonus applies to a discrete task's Eq. 7: set [algo] entropy = 0 \
                 for a continuous task",
            ));
        }
        let instances = ctx.sample_instances(episodes, 0);
        let actor = NnActor {
            policy: ctx.policy,
            params,
        };
        let record = Record {
            expert_q: !continuous,
            expert_action: false,
        };
        let trajs = rollout(
            ctx.task,
            Some(&actor),
            &instances,
            RollIn::Mixture { alpha },
            record,
            ctx.seed,
            ctx.cfg.threads,
        )?;
        let refs: Vec<_> = trajs.iter().collect();
        let k = refs.len() as f32;
        let horizon = refs.iter().map(|t| t.len()).sum::<usize>() as f32 / k;
        let batch = episode_batch(&refs, ctx.policy.context_dim().is_some())?;
        let natural = matches!(self.update, Update::Natural { .. });
        let steps = match &self.update {
            Update::Adam { settings, .. } => settings.steps,
            Update::Natural { settings, .. } => settings.steps,
        };
        // The actions scored: a continuous task's are the learner's proposals (its samples
        // at every step, whoever acted), so that Eq. 8's likelihood ratio holds under any
        // roll-in mixture and the Fisher is the learner's own.
        let taken = if continuous {
            Some(proposals(&refs)?)
        } else if natural {
            Some(actions(&refs, false)?)
        } else {
            None
        };
        let signal = if continuous {
            let settings = self.continuous().clone();
            let advantages = self.sampled.advantages(ctx, &settings, &refs)?;
            let taken = taken.clone().expect("taken actions of a continuous task");
            let roll_in = if steps > 1 {
                let trace = ctx.policy.forward(params, &batch)?;
                Some(trace.dist.log_prob(&taken, &trace.lengths)?)
            } else {
                None
            };
            Signal::Sampled {
                taken,
                advantages,
                roll_in,
            }
        } else {
            Signal::Full(advantages(&refs, ctx.task.num_actions(), entropy as f32)?)
        };
        let score = if natural { taken.as_ref() } else { None };
        // Regular steps read inputs under dropout, a fresh mask each step.
        let dropout = match &self.update {
            Update::Adam { settings, .. } => settings.input_dropout,
            Update::Natural { .. } => 0.0,
        };
        let masked = |step: usize| {
            (dropout > 0.0).then(|| {
                let mut b = batch.clone();
                input_dropout(ctx.policy, &mut b, dropout, ctx.dropout_seed(step as u64));
                b
            })
        };
        let first = masked(0);
        let g = signal.gradients(
            ctx.policy,
            params,
            first.as_ref().unwrap_or(&batch),
            score,
            self.scores.take(),
        )?;
        let mut stats = UpdateStats {
            train_cost: refs.iter().map(|t| t.outcome.cost).sum::<f64>() / k as f64,
            loss: g.loss as f64 / k as f64,
            alpha,
            kl: f64::NAN,
            ..UpdateStats::default()
        };
        match &mut self.update {
            Update::Adam { settings, adam } => {
                // Step 1 takes the gradient above. Further steps refit the same states: Eq. 7
                // is a cost-sensitive loss over the visited states that holds for any policy.
                let mut grad: Vec<f32> = g.grad.iter().map(|v| v / k).collect();
                let mut loss = stats.loss;
                let scale = ctx
                    .cfg
                    .schedule(settings.lr_final, settings.weight_decay)
                    .at(ctx.iteration, &settings.adam);
                for step in 0..settings.steps {
                    if step > 0 {
                        let b = masked(step);
                        let g = signal.gradients(
                            ctx.policy,
                            params,
                            b.as_ref().unwrap_or(&batch),
                            None,
                            None,
                        )?;
                        grad = g.grad.iter().map(|v| v / k).collect();
                        loss = g.loss as f64 / k as f64;
                    }
                    match guarded_step(adam, params, &grad, loss, scale)? {
                        Ok(info) => stats.grad_norm = info.grad_norm,
                        Err(why) => {
                            stats.skipped = Some(why);
                            break;
                        }
                    }
                }
            }
            Update::Natural { settings, solver } => {
                let steps = settings.steps;
                // Further natural steps refit the same states, as the Adam steps do: each at the
                // current parameters, with the Fisher of the roll-in's actions scored there.
                let taken = taken
                    .as_ref()
                    .expect("natural steps score the taken actions");
                let mut first = Some(g);
                stats.kl = 0.0;
                for step in 0..steps {
                    let g = match first.take() {
                        Some(g) => g,
                        None => signal.gradients(
                            ctx.policy,
                            params,
                            &batch,
                            Some(taken),
                            self.scores.take(),
                        )?,
                    };
                    let done = natural_step(
                        solver,
                        ctx.policy,
                        params,
                        &batch,
                        g,
                        horizon,
                        k,
                        &mut self.scores,
                    )?;
                    if step == 0 {
                        stats.grad_norm = done.grad_norm;
                    }
                    match done.outcome {
                        NaturalOutcome::Stepped(kl) => stats.kl += kl,
                        NaturalOutcome::AtOptimum => break,
                        NaturalOutcome::Skipped(why) if step == 0 => {
                            stats.kl = f64::NAN;
                            stats.skipped = Some(why);
                            break;
                        }
                        NaturalOutcome::Skipped(why) => {
                            // The earlier steps of this iteration stand.
                            stats.skipped = Some(format!("step {}: {why}", step + 1));
                            break;
                        }
                    }
                }
            }
        }
        Ok(stats)
    }

    fn state(&self) -> Result<serde_json::Value> {
        encode(&State {
            // The natural gradient carries no optimizer between iterations.
            adam: match &self.update {
                Update::Adam { adam, .. } => Some(adam.clone()),
                Update::Natural { .. } => None,
            },
            clone_adam: self.clone_adam.clone(),
            sampled: self.sampled.clone(),
        })
    }

    fn restore(&mut self, state: serde_json::Value, _task: &T) -> Result<()> {
        let s: State = decode(state, "AggreVaTeD")?;
        match (&mut self.update, s.adam) {
            (Update::Adam { adam, .. }, Some(a)) => *adam = a,
            (Update::Natural { .. }, None) => {}
            (Update::Adam { .. }, None) => {
                return Err(Error::invalid(
                    "checkpoint: regular AggreVaTeD needs its optimizer state",
                ))
            }
            (Update::Natural { .. }, Some(_)) => {
                return Err(Error::invalid(
                    "checkpoint: the natural gradient keeps no optimizer state",
                ))
            }
        }
        self.clone_adam = s.clone_adam;
        self.sampled = s.sampled;
        Ok(())
    }
}

/// What a checkpoint keeps of the learner.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    adam: Option<Adam>,
    clone_adam: Adam,
    sampled: SampledAdvantages,
}
