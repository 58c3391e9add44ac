//! Policy boosting, as functional gradient descent on the policy's logits: the policy is a
//! logit mixture ([`crate::nn::mixture`], `Combine::Logits`) whose slot 0 is the initial
//! policy and whose slot n, of weight eta, is a regressor of -A* fitted at iteration n, so that
//! pi ∝ exp(log pi_0 - eta sum_i A_i). Each iteration rolls in K episodes with the current
//! policy, reads the expert's advantages A* at every visited state, and fits the new regressor
//! by least squares on the logits centred per state (a softmax ignores a constant per state),
//! from the previous regressor (the first from fresh parameters).

use super::slots::{check_slot, fit_slot, mixture_base, own_roll_in, slot_adam};
use crate::error::{Error, Result};
use crate::imitation::config::{BoostingSettings, StepScale};
use crate::imitation::learner::{guarded_step, optimizer_state, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{advantages, episode_batch};
use crate::imitation::rollout::Trajectory;
use crate::imitation::task::Task;
use crate::nn::{Adam, MixtureConfig, Objective, Policy};
use ndarray::Array3;

pub struct Boosting {
    settings: BoostingSettings,
    /// Over one slot's parameters; built at the first iteration, when the base is known.
    adam: Option<Adam>,
    base: Option<(MixtureConfig, Box<dyn Policy<f32>>)>,
}

impl Boosting {
    pub fn new(settings: &BoostingSettings) -> Result<Self> {
        Ok(Boosting {
            settings: settings.clone(),
            adam: None,
            base: None,
        })
    }
}

/// One Adam step of the least-squares fit of `targets` `(T, B, A)` by the centred logits of
/// `policy` at `params` over `batch`, averaged per trajectory.
fn regression_step(
    adam: &mut Adam,
    policy: &dyn Policy<f32>,
    params: &mut [f32],
    batch: &[&Trajectory],
    targets: &Array3<f32>,
) -> Result<UpdateStats> {
    let k = batch.len() as f32;
    let eb = episode_batch(batch, policy.context_dim().is_some())?;
    let g = policy.gradients(params, &eb, &Objective::CenteredRegression(targets), None)?;
    let grad: Vec<f32> = g.grad.iter().map(|v| v / k).collect();
    let mut stats = UpdateStats {
        train_cost: f64::NAN,
        loss: g.loss as f64 / k as f64,
        kl: f64::NAN,
        alpha: f64::NAN,
        ..UpdateStats::default()
    };
    let scale = StepScale {
        lr: 1.0,
        decay: 0.0,
    };
    match guarded_step(adam, params, &grad, stats.loss, scale)? {
        Ok(info) => stats.grad_norm = info.grad_norm,
        Err(why) => stats.skipped = Some(why),
    }
    Ok(stats)
}

impl<T: Task> Learner<T> for Boosting {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        if ctx.task.action_space().is_continuous() {
            return Err(Error::invalid(
                "boosting fits the expert's advantage of every action, which a continuous \
                 task does not have",
            ));
        }
        if self.base.is_none() {
            self.base = Some(mixture_base(ctx.policy, "boosting")?);
        }
        let (mc, base) = self.base.as_ref().expect("set above");
        let (mc, base) = (mc.clone(), base.as_ref());
        let n = ctx.iteration;
        check_slot(&mc, n)?;
        let d = base.num_params();
        let (trajectories, train_cost) = own_roll_in(ctx, params, self.settings.episodes, true)?;
        let batch: Vec<&Trajectory> = trajectories.iter().collect();
        let targets = -advantages(&batch, ctx.task.num_actions(), 0.0)?;
        let latest = (1..n).rev().find(|&i| mc.weights(params)[i] > 0.0);
        let mut slot = match latest {
            Some(i) => mc.slot(params, d, i).to_vec(),
            None => base.init_params(ctx.seed),
        };
        let adam = slot_adam(&mut self.adam, &self.settings.adam, d)?;
        let (last, loss) = fit_slot(self.settings.steps, &mut slot, |_, slot| {
            regression_step(adam, base, slot, &batch, &targets)
        })?;
        if last.skipped.is_none() {
            mc.slot_mut(params, d, n).copy_from_slice(&slot);
            mc.weights_mut(params)[n] = self.settings.eta as f32;
        }
        Ok(UpdateStats {
            train_cost,
            loss,
            alpha: f64::NAN,
            ..last
        })
    }

    optimizer_state!();
}
