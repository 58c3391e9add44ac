//! Conservative policy iteration (Kakade & Langford 2002) on a mixture policy
//! ([`crate::nn::mixture`]): slot 0 holds the initial policy and slot n the classifier of
//! iteration n. Each iteration
//! 1. rolls in K episodes with the current mixture pi (its own samples);
//! 2. estimates the advantages A(s, a) at the visited states: the current mixture's own
//!    (`advantage = "current"`: at `states` sampled steps per trajectory, each action taken and
//!    pi rolled out from a copy of the state, [`crate::imitation::policy_q`]), or the expert's
//!    Q* at every step (`"expert"`);
//! 3. fits the new classifier pi' by the cost-sensitive loss sum_a pi'(a|s) A(s, a), warm-started
//!    from the previous classifier (`steps` Adam steps on the iteration's states);
//! 4. moves the mixture: every weight times (1 - eta), and eta on slot n; eta = 1 / (n + 1)
//!    (the Frank-Wolfe step, which leaves all n + 1 slots at weight 1 / (n + 1)) or fixed.
//!
//! AggreVaTe differs at step 4: it retrains one classifier on everything aggregated and drops
//! the old ones; CPI keeps every classifier and only shifts weight.

use super::aggregation::expected_advantage_step;
use super::slots::{check_slot, fit_slot, mixture_base, own_roll_in, slot_adam};
use crate::error::{Error, Result};
use crate::imitation::config::{AdvantageSource, CpiSettings, StepScale};
use crate::imitation::learner::{optimizer_state, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{advantages, NnActor};
use crate::imitation::policy_q::current_advantages;
use crate::imitation::rollout::Trajectory;
use crate::imitation::task::Task;
use crate::nn::{Adam, Architecture, MixtureConfig, Policy};

pub struct Cpi {
    settings: CpiSettings,
    /// Over one slot's parameters; built at the first iteration, when the base is known.
    adam: Option<Adam>,
    base: Option<(MixtureConfig, Box<dyn Policy<f32>>)>,
}

impl Cpi {
    pub fn new(settings: &CpiSettings) -> Result<Self> {
        Ok(Cpi {
            settings: settings.clone(),
            adam: None,
            base: None,
        })
    }

    /// Keeps the mixture's config and base policy of `policy`; an error for any other policy.
    fn ensure_base(&mut self, policy: &dyn Policy<f32>) -> Result<()> {
        if self.base.is_none() {
            let (mc, base) = mixture_base(policy, "cpi")?;
            if self.settings.advantage == AdvantageSource::Current
                && !matches!(*mc.base, Architecture::Mlp(_))
            {
                return Err(Error::invalid(
                    "cpi's advantage = \"current\" rolls the policy out from a copy of a state, \
                     where a recurrent policy's memory of the history is lost: use an mlp or \
                     linear policy, or advantage = \"expert\"",
                ));
            }
            self.base = Some((mc, base));
        }
        Ok(())
    }
}

/// The mixture step of iteration `n`.
fn eta(settings: &CpiSettings, n: usize) -> f64 {
    if settings.eta > 0.0 {
        settings.eta
    } else {
        1.0 / (n as f64 + 1.0)
    }
}

impl<T: Task> Learner<T> for Cpi {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        if ctx.task.action_space().is_continuous() {
            return Err(Error::invalid(
                "cpi mixes categorical classifiers: a continuous task's Gaussian policies do \
                 not mix into one",
            ));
        }
        let settings = self.settings.clone();
        let n = ctx.iteration;
        self.ensure_base(ctx.policy)?;
        let (mc, base) = self.base.as_ref().expect("ensured");
        let (mc, base) = (mc.clone(), base.as_ref());
        check_slot(&mc, n)?;
        let d = base.num_params();
        let source = settings.advantage;
        let expert_q = source == AdvantageSource::Expert;
        let (trajectories, train_cost) = own_roll_in(ctx, params, settings.episodes, expert_q)?;
        let adv = match source {
            AdvantageSource::Expert => {
                let batch: Vec<&Trajectory> = trajectories.iter().collect();
                advantages(&batch, ctx.task.num_actions(), 0.0)?
            }
            AdvantageSource::Current => {
                let actor = NnActor {
                    policy: ctx.policy,
                    params,
                };
                let shape = (settings.states, settings.rollouts);
                let threads = ctx.cfg.threads;
                current_advantages(ctx.task, &actor, &trajectories, shape, ctx.seed, threads)?.0
            }
        };
        // The new classifier starts from the latest one in the mixture.
        let latest = (0..n)
            .rev()
            .find(|&i| mc.weights(params)[i] > 0.0)
            .ok_or_else(|| Error::invalid("the mixture has no slot of positive weight"))?;
        let mut slot = mc.slot(params, d, latest).to_vec();
        let adam = slot_adam(&mut self.adam, &settings.adam, d)?;
        let batch: Vec<&Trajectory> = trajectories.iter().collect();
        let scale = StepScale {
            lr: 1.0,
            decay: 0.0,
        };
        let (last, loss) = fit_slot(settings.steps, &mut slot, |s, slot| {
            expected_advantage_step(
                adam,
                base,
                slot,
                &batch,
                adv.clone(),
                (scale, settings.entropy as f32),
                (0.0, ctx.dropout_seed(s as u64)),
            )
        })?;
        if last.skipped.is_none() {
            mc.slot_mut(params, d, n).copy_from_slice(&slot);
            let eta = eta(&settings, n);
            for w in mc.weights_mut(params).iter_mut() {
                *w *= (1.0 - eta) as f32;
            }
            mc.weights_mut(params)[n] = eta as f32;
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
