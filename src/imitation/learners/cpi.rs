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
use crate::error::{Error, Result};
use crate::imitation::config::{AdvantageSource, CpiSettings, StepScale};
use crate::imitation::learner::{optimizer_state, Ctx, Learner, UpdateStats};
use crate::imitation::parallel::episode_rng;
use crate::imitation::policy::{advantages, NnActor};
use crate::imitation::policy_q::policy_cost_to_go;
use crate::imitation::rollout::{rollout, Record, RollIn, Trajectory};
use crate::imitation::task::Task;
use crate::nn::{Adam, Architecture, MixtureConfig, Policy};
use ndarray::Array3;
use rand::seq::index::sample as sample_distinct;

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

/// The mixture's config and its base policy, for the learner `who`; an error for a policy that
/// is not a mixture.
pub(crate) fn mixture_base(
    policy: &dyn Policy<f32>,
    who: &str,
) -> Result<(MixtureConfig, Box<dyn Policy<f32>>)> {
    let Architecture::Mixture(mc) = policy.architecture() else {
        return Err(Error::invalid(format!(
            "{who} trains a mixture policy (train builds one for --algo {who})"
        )));
    };
    let base = mc.base.build::<f32>()?;
    Ok((mc, base))
}

/// `episodes` episodes of the iteration's instances rolled in by the policy itself at
/// `params`, with the expert's Q* recorded when `expert_q`, and their mean cost.
pub(crate) fn own_roll_in<T: Task>(
    ctx: &Ctx<'_, T>,
    params: &[f32],
    episodes: usize,
    expert_q: bool,
) -> Result<(Vec<Trajectory>, f64)> {
    let actor = NnActor {
        policy: ctx.policy,
        params,
    };
    let record = Record {
        expert_q,
        expert_action: false,
    };
    let instances = ctx.sample_instances(episodes, 0);
    let roll_in = RollIn::Mixture { alpha: 0.0 };
    let threads = ctx.cfg.threads;
    let t = rollout(
        ctx.task,
        Some(&actor),
        &instances,
        roll_in,
        record,
        ctx.seed,
        threads,
    )?;
    let cost = t.iter().map(|t| t.outcome.cost).sum::<f64>() / t.len() as f64;
    Ok((t, cost))
}

/// The mixture step of iteration `n`.
fn eta(settings: &CpiSettings, n: usize) -> f64 {
    if settings.eta > 0.0 {
        settings.eta
    } else {
        1.0 / (n as f64 + 1.0)
    }
}

/// The current policy's advantages at `states` distinct steps (uniformly drawn) of each
/// trajectory, zero at the others: Q^pi(s, a) - min_a Q^pi(s, a) over the legal actions, Q^pi
/// the mean of `rollouts` roll-outs of `actor` after taking `a`; and which `(step, trajectory)`
/// were sampled.
pub(crate) fn current_advantages<T: Task>(
    task: &T,
    actor: &NnActor<'_>,
    trajectories: &[Trajectory],
    (states, rollouts): (usize, usize),
    seed: u64,
    threads: usize,
) -> Result<(Array3<f32>, ndarray::Array2<bool>)> {
    let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
    let na = task.num_actions();
    let mut adv = Array3::zeros((t_max, trajectories.len(), na));
    let mut sampled = ndarray::Array2::from_elem((t_max, trajectories.len()), false);
    // (trajectory, step, action) of each branch, `rollouts` branches each.
    let mut at = Vec::new();
    let mut branches = Vec::new();
    for (b, t) in trajectories.iter().enumerate() {
        let mut rng = episode_rng(seed ^ 0x6370_6900, b);
        let mut steps = sample_distinct(&mut rng, t.len(), states.min(t.len())).into_vec();
        steps.sort_unstable();
        let mut state = task.reset(t.instance, t.reset_seed);
        let mut next = steps.iter().peekable();
        for (s, &taken) in t.actions.iter().enumerate() {
            if next.next_if(|&&x| x == s).is_some() {
                sampled[[s, b]] = true;
                for a in (0..na).filter(|&a| t.legal[[s, a]]) {
                    for _ in 0..rollouts {
                        at.push((b, s, a));
                        branches.push((state.clone(), a));
                    }
                }
            }
            task.step(&mut state, taken)
                .map_err(|e| Error::invalid(format!("replaying instance {}: {e}", t.instance)))?;
        }
    }
    let q = policy_cost_to_go(task, actor, branches, seed, threads)?;
    let mut sum = Array3::<f64>::zeros(adv.dim());
    for (&(b, s, a), v) in at.iter().zip(&q) {
        sum[[s, b, a]] += v / rollouts as f64;
    }
    for (b, t) in trajectories.iter().enumerate() {
        for s in (0..t.len()).filter(|&s| sampled[[s, b]]) {
            let legal: Vec<usize> = (0..na).filter(|&a| t.legal[[s, a]]).collect();
            let min = legal
                .iter()
                .map(|&a| sum[[s, b, a]])
                .fold(f64::INFINITY, f64::min);
            for &a in &legal {
                adv[[s, b, a]] = (sum[[s, b, a]] - min) as f32;
            }
        }
    }
    Ok((adv, sampled))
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
        if n >= mc.slots {
            return Err(Error::invalid(format!(
                "iteration {n} of a mixture of {} slots (one per iteration and the initial \
                 policy)",
                mc.slots
            )));
        }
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
        let adam = match self.adam.as_mut() {
            Some(a) => a,
            None => self.adam.insert(settings.adam.build(d)?),
        };
        let batch: Vec<&Trajectory> = trajectories.iter().collect();
        let scale = StepScale {
            lr: 1.0,
            decay: 0.0,
        };
        let mut last = UpdateStats::default();
        let mut loss = 0.0;
        for s in 0..settings.steps {
            last = expected_advantage_step(
                adam,
                base,
                &mut slot,
                &batch,
                adv.clone(),
                (scale, settings.entropy as f32),
                (0.0, ctx.dropout_seed(s as u64)),
            )?;
            if last.skipped.is_some() {
                break;
            }
            loss += last.loss / settings.steps as f64;
        }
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
