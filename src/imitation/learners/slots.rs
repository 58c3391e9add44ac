//! What the learners that train a mixture one slot at a time (CPI, boosting) share: the
//! mixture's base policy, the check that an iteration has a slot, the fit of one slot, and the
//! roll-in by the policy itself that CPI, boosting and the compatible natural gradient start
//! from.

use crate::error::{Error, Result};
use crate::imitation::learner::{Ctx, UpdateStats};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout, Record, RollIn, Trajectory};
use crate::imitation::task::Task;
use crate::nn::{Adam, AdamConfig, Architecture, MixtureConfig, Policy};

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

/// Error unless the mixture has a slot for iteration `n` (slot 0 is the initial policy).
pub(crate) fn check_slot(mc: &MixtureConfig, n: usize) -> Result<()> {
    if n >= mc.slots {
        return Err(Error::invalid(format!(
            "iteration {n} of a mixture of {} slots (one per iteration and the initial policy)",
            mc.slots
        )));
    }
    Ok(())
}

/// The optimizer of one slot of `d` parameters, built the first time it is asked for.
pub(crate) fn slot_adam<'a>(
    adam: &'a mut Option<Adam>,
    config: &AdamConfig,
    d: usize,
) -> Result<&'a mut Adam> {
    Ok(match adam {
        Some(a) => a,
        None => adam.insert(config.build(d)?),
    })
}

/// `steps` calls of `step` on `slot`, stopping at the first skipped one: the last step's stats
/// and the loss averaged over `steps`.
pub(crate) fn fit_slot(
    steps: usize,
    slot: &mut [f32],
    mut step: impl FnMut(usize, &mut [f32]) -> Result<UpdateStats>,
) -> Result<(UpdateStats, f64)> {
    let mut last = UpdateStats::default();
    let mut loss = 0.0;
    for s in 0..steps {
        last = step(s, slot)?;
        if last.skipped.is_some() {
            break;
        }
        loss += last.loss / steps as f64;
    }
    Ok((last, loss))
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
