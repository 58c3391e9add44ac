//! AggreVaTeD (Sun et al. 2017, Algorithm 1): roll in with the mixture of expert and learner,
//! ask the expert for Q*(s, a) of every action at every visited state, and descend the
//! full-information objective sum_t sum_a pi(a|s_t) A*(s_t, a) (Eq. 7) — with Adam, or with the
//! natural gradient: preconditioned by the Fisher of the K trajectories' score vectors and
//! scaled to a KL bound.

use crate::error::Error;
use crate::error::Result;
use crate::imitation::config::{AggrevatedSettings, NaturalSettings};
use crate::imitation::learner::{decode, encode, guarded_step, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{actions, advantages, episode_batch, input_dropout, NnActor};
use crate::imitation::rollout::{rollout, Record, RollIn};
use crate::imitation::task::Task;
use crate::nn::{Adam, EpisodeBatch, Fisher, Gradients, NaturalGradient, Objective};

pub struct AggreVaTeD {
    update: Update,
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
            scores: None,
        })
    }

    pub fn natural(settings: &NaturalSettings) -> Result<Self> {
        Ok(AggreVaTeD {
            update: Update::Natural {
                solver: settings.natural.build()?,
                settings: settings.clone(),
            },
            scores: None,
        })
    }

    /// (episodes, alpha, entropy) of either update.
    fn roll_in(&self) -> (usize, crate::imitation::config::AlphaSchedule, f64) {
        match &self.update {
            Update::Adam { settings: s, .. } => (s.episodes, s.alpha, s.entropy),
            Update::Natural { settings: s, .. } => (s.episodes, s.alpha, s.entropy),
        }
    }
}

impl<T: Task> Learner<T> for AggreVaTeD {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let (episodes, alpha, entropy) = self.roll_in();
        let alpha = alpha.at(ctx.iteration - 1);
        let instances = ctx.sample_instances(episodes, 0);
        let actor = NnActor {
            policy: ctx.policy,
            params,
        };
        let record = Record {
            expert_q: true,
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
        let adv = advantages(&refs, ctx.task.num_actions(), entropy as f32)?;
        let natural = matches!(self.update, Update::Natural { .. });
        let taken = if natural {
            Some(actions(&refs, false)?)
        } else {
            None
        };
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
        let g = ctx.policy.gradients_reusing(
            params,
            first.as_ref().unwrap_or(&batch),
            &Objective::ExpectedAdvantage(&adv),
            taken.as_ref(),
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
                        let g = ctx.policy.gradients(
                            params,
                            b.as_ref().unwrap_or(&batch),
                            &Objective::ExpectedAdvantage(&adv),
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
            Update::Natural { settings, .. } => {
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
                        None => ctx.policy.gradients_reusing(
                            params,
                            &batch,
                            &Objective::ExpectedAdvantage(&adv),
                            Some(taken),
                            self.scores.take(),
                        )?,
                    };
                    let done = self.natural_step(ctx, params, &batch, g, horizon, k)?;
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
        match &self.update {
            Update::Adam { adam, .. } => encode(adam),
            // The natural gradient carries nothing between iterations.
            Update::Natural { .. } => Ok(serde_json::Value::Null),
        }
    }

    fn restore(&mut self, state: serde_json::Value, _task: &T) -> Result<()> {
        match &mut self.update {
            Update::Adam { adam, .. } => *adam = decode(state, "optimizer")?,
            Update::Natural { .. } if state.is_null() => {}
            Update::Natural { .. } => {
                return Err(Error::invalid(
                    "checkpoint: the natural gradient keeps no optimizer state",
                ))
            }
        }
        Ok(())
    }
}

/// What one natural step did.
enum NaturalOutcome {
    /// Applied, with this KL (measured on the batch, or the quadratic model's without the line
    /// search).
    Stepped(f64),
    /// Every advantage is zero: the policy already agrees with the expert here.
    AtOptimum,
    Skipped(String),
}

/// One natural step: the norm of the gradient it started from, and what it did.
struct NaturalTaken {
    grad_norm: f64,
    outcome: NaturalOutcome,
}

impl AggreVaTeD {
    /// One KL-bounded natural step from the gradients `g` (with scores) at `params`; keeps the
    /// score matrix for the next solve to write over.
    fn natural_step<T: Task>(
        &mut self,
        ctx: &Ctx<'_, T>,
        params: &mut [f32],
        batch: &EpisodeBatch<f32>,
        g: Gradients<f32>,
        horizon: f32,
        k: f32,
    ) -> Result<NaturalTaken> {
        // The gradient per step and trajectory, as the Fisher's 1 / (H sqrt K) scaling.
        let grad: Vec<f32> = g.grad.iter().map(|v| v / (k * horizon)).collect();
        let mut scores = g.scores.expect("scores were requested");
        let grad_norm = grad.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        let loss = g.loss as f64 / k as f64;
        let outcome = if !loss.is_finite() || !grad_norm.is_finite() {
            NaturalOutcome::Skipped(format!(
                "loss {loss} / gradient norm {grad_norm} not finite"
            ))
        } else if grad_norm == 0.0 {
            NaturalOutcome::AtOptimum
        } else {
            // The scores are written over (the next gradient refills the buffer anyway).
            let scale = Fisher::paper_scale(horizon.round() as usize, batch.lengths.len());
            let Update::Natural { solver, .. } = &self.update else {
                unreachable!("natural steps run under the natural update")
            };
            let natural = &solver.config;
            let step = solver
                .step_overwriting(scores.view_mut(), scale, &grad)
                .and_then(|mut step| {
                    if natural.line_search == 0 {
                        step.apply(params);
                        Ok(step.predicted_kl as f64)
                    } else {
                        let kl = step.apply_within(
                            ctx.policy,
                            params,
                            batch,
                            &g.trace,
                            natural.max_kl as f32,
                            natural.line_search,
                            natural.expand,
                        )?;
                        Ok(kl as f64)
                    }
                });
            match step {
                Ok(kl) => NaturalOutcome::Stepped(kl),
                Err(e) => NaturalOutcome::Skipped(format!("natural step: {e}")),
            }
        };
        self.scores = Some(scores);
        Ok(NaturalTaken { grad_norm, outcome })
    }
}
