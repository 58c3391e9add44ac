//! AggreVaTeD's gradient on a continuous task (the paper's Sec. 3.2): with no Q* for every
//! action, the learner's sampled action a_t at a few steps of each roll-in is scored by the
//! expert's Monte-Carlo cost-to-go Q*(s_t, a_t) ([`crate::imitation::monte_carlo`]), and the
//! objective is the likelihood-ratio form sum_t (Q*(s_t, a_t) - b(s_t)) log pi(a_t | s_t)
//! (Eq. 8 without the baseline, Eq. 9 with it). Each switch step stands for the T / J steps
//! of its trajectory it was drawn from, so the sum over the J steps is scaled by T / J.
//!
//! The linear baseline b(s) = w^T phi(s, t) is fitted on the switch states and their Q* of
//! the iterations before (a fit on the same roll-outs would correlate it with the advantages
//! it centres), refitted after each iteration on that iteration's data. The expert baseline
//! (beyond the paper) rolls the expert out once more from each switch state, so that
//! Q* - b is the expert's advantage A*(s_t, a_t).

use crate::error::{Error, Result};
use crate::imitation::baseline::LinearBaseline;
use crate::imitation::config::{ContinuousSettings, SwitchBaseline};
use crate::imitation::learner::Ctx;
use crate::imitation::monte_carlo::sampled_switches;
use crate::imitation::task::Task;
use crate::imitation::trajectory::Trajectory;
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// The sampled-action advantages and the baseline they are centred by.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SampledAdvantages {
    baseline: Option<LinearBaseline>,
}

/// Salt of the switch steps' draws, apart from the roll-in's.
const SWITCH_SALT: u64 = 0x7377_6974_6368_0000;

impl SampledAdvantages {
    /// `(T, B)` advantages of the taken actions of `trajectories` (zero away from the switch
    /// steps), and the baseline refitted for the next iteration.
    pub fn advantages<T: Task>(
        &mut self,
        ctx: &Ctx<'_, T>,
        settings: &ContinuousSettings,
        trajectories: &[&Trajectory],
    ) -> Result<Array2<f32>> {
        let expert_too = settings.baseline == SwitchBaseline::Expert;
        let q = sampled_switches(
            ctx.task,
            trajectories,
            settings.switches,
            ctx.seed ^ SWITCH_SALT,
            ctx.cfg.threads,
            expert_too,
        )?;
        let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
        let mut adv = Array2::zeros((t_max, trajectories.len()));
        let mut rows = Vec::new();
        for (b, (traj, qs)) in trajectories.iter().zip(&q).enumerate() {
            let scale = traj.len() as f64 / qs.len().max(1) as f64;
            for &(t, value, own) in qs {
                if !value.is_finite() || (expert_too && !own.is_finite()) {
                    return Err(Error::invalid(format!(
                        "iteration {}: the expert's cost-to-go at step {t} of instance {} is {value}",
                        ctx.iteration, traj.instance
                    )));
                }
                let obs = traj.obs.row(t).to_slice().expect("contiguous rows");
                let base = match (settings.baseline, &self.baseline) {
                    (SwitchBaseline::Expert, _) => own,
                    (SwitchBaseline::Linear, Some(b)) => b.predict(obs, t),
                    _ => 0.0,
                };
                adv[[t, b]] = ((value - base) * scale) as f32;
                rows.push((obs, t, value));
            }
        }
        if settings.baseline == SwitchBaseline::Linear {
            let mut fitted = self
                .baseline
                .take()
                .unwrap_or_else(|| LinearBaseline::new(ctx.task.obs_dim(), settings.ridge));
            fitted.fit(&rows)?;
            self.baseline = Some(fitted);
        }
        Ok(adv)
    }
}
