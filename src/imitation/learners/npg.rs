//! The natural policy gradient with compatible features (Kakade 2001; the compatible function
//! approximation of Sutton et al. 2000). At the roll-in's states the advantages A(s, a) are
//! fitted by ridge regression on the policy's own score vectors psi(s, a) = grad log pi(a|s),
//! every legal action weighted by pi(a|s): the fit w = (Psi^T C Psi + lambda I)^-1 Psi^T C A is
//! the natural gradient F^-1 grad J, with F = E[psi psi^T] the Fisher. The policy then steps
//! against w by eta with 1/2 eta^2 w^T F w = max_kl, halved while the KL measured at the
//! visited states exceeds 1.5 max_kl.
//!
//! The advantages are the current policy's own by roll-outs from copies of the states
//! (`advantage = "current"`, at `states` sampled steps per trajectory, as CPI's) or the
//! expert's Q* at every state. Each (state, action) is scored as a one-step episode, so the
//! policy must be reactive; the d x d normal equations bound its size.

use super::slots::own_roll_in;
use crate::error::{Error, Result};
use crate::imitation::config::{AdvantageSource, NpgSettings};
use crate::imitation::learner::{Ctx, Learner, UpdateStats};
use crate::imitation::policy::{advantages, NnActor};
use crate::imitation::policy_q::current_advantages;
use crate::imitation::rollout::Trajectory;
use crate::imitation::task::Task;
use crate::nn::natural::cholesky_solve;
use crate::nn::{Action, Actions, Architecture, Episode, EpisodeBatch, Objective};
use ndarray::{Array2, Array3, ArrayView2};

/// Halvings of the step before an iteration gives up on it.
const BACKTRACKS: usize = 15;

/// The most parameters whose d x d normal equations the fit solves.
pub const MAX_PARAMS: usize = 4096;

pub struct Npg {
    settings: NpgSettings,
}

impl Npg {
    pub fn new(settings: &NpgSettings) -> Result<Self> {
        Ok(Npg {
            settings: settings.clone(),
        })
    }
}

/// The ridge fit `argmin_w sum_m c_m (psi_m . w - y_m)^2 + lambda |w|^2` of `targets` on the
/// rows of `psi` with weights `c`, by the normal equations.
pub fn compatible_fit(
    psi: ArrayView2<'_, f32>,
    c: &[f64],
    targets: &[f64],
    lambda: f64,
) -> Result<Vec<f64>> {
    let (m, d) = psi.dim();
    if c.len() != m || targets.len() != m {
        return Err(Error::invalid(format!(
            "compatible fit: {m} rows, {} weights and {} targets",
            c.len(),
            targets.len()
        )));
    }
    let mut a = Array2::<f64>::zeros((d, d));
    let mut b = vec![0.0; d];
    for (r, row) in psi.rows().into_iter().enumerate() {
        let row: Vec<f64> = row.iter().map(|&v| v as f64).collect();
        for i in 0..d {
            let ci = c[r] * row[i];
            if ci == 0.0 {
                continue;
            }
            b[i] += ci * targets[r];
            for j in 0..d {
                a[[i, j]] += ci * row[j];
            }
        }
    }
    for i in 0..d {
        a[[i, i]] += lambda;
    }
    cholesky_solve(&a, &b)
}

impl<T: Task> Learner<T> for Npg {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let s = &self.settings;
        if ctx.task.action_space().is_continuous() {
            return Err(Error::invalid(
                "npg fits the advantage of every action, which a continuous task does not have",
            ));
        }
        if !matches!(ctx.policy.architecture(), Architecture::Mlp(_)) {
            return Err(Error::invalid(
                "npg scores each (state, action) as a one-step episode, which a recurrent \
                 policy's history does not allow: use an mlp or linear policy",
            ));
        }
        let d = params.len();
        if d > MAX_PARAMS {
            return Err(Error::invalid(format!(
                "npg solves the d x d normal equations of its fit, and the policy has {d} \
                 parameters (at most {MAX_PARAMS}: a linear policy or a small mlp)"
            )));
        }
        let expert_q = s.advantage == AdvantageSource::Expert;
        let (trajectories, train_cost) = own_roll_in(ctx, params, s.episodes, expert_q)?;
        let actor = NnActor {
            policy: ctx.policy,
            params,
        };
        let batch: Vec<&Trajectory> = trajectories.iter().collect();
        let na = ctx.task.num_actions();
        let (adv, sampled) = match s.advantage {
            AdvantageSource::Current => current_advantages(
                ctx.task,
                &actor,
                &trajectories,
                (s.states, s.rollouts),
                ctx.seed,
                ctx.cfg.threads,
            )?,
            AdvantageSource::Expert => {
                let adv = advantages(&batch, na, 0.0)?;
                let t_max = adv.dim().0;
                let all = Array2::from_shape_fn((t_max, batch.len()), |(t, b)| t < batch[b].len());
                (adv, all)
            }
        };
        // One one-step episode per sampled state and legal action.
        let (mut episodes, mut taken, mut c, mut y) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut states = 0usize;
        for (b, t) in trajectories.iter().enumerate() {
            let probs = t
                .probs
                .as_ref()
                .ok_or_else(|| Error::invalid("the roll-in recorded no probabilities"))?;
            for step in (0..t.len()).filter(|&k| sampled[[k, b]]) {
                states += 1;
                for a in (0..na).filter(|&a| t.legal[[step, a]]) {
                    episodes.push(Episode {
                        context: None,
                        obs: t.obs.row(step).insert_axis(ndarray::Axis(0)).to_owned(),
                        legal: Some(t.legal.row(step).insert_axis(ndarray::Axis(0)).to_owned()),
                    });
                    taken.push(vec![Action::Discrete(a)]);
                    c.push(probs[[step, a]] as f64);
                    y.push(adv[[step, b, a]] as f64);
                }
            }
        }
        if episodes.is_empty() {
            return Err(Error::invalid(
                "npg: no state with a legal action to fit at",
            ));
        }
        let eb = EpisodeBatch::new(&episodes)?;
        let acts = Actions::from_episodes(&taken, 1)?;
        let zero = Array3::zeros((1, episodes.len(), na));
        let g = ctx.policy.gradients(
            params,
            &eb,
            &Objective::ExpectedAdvantage(&zero),
            Some(&acts),
        )?;
        let psi = g.scores.ok_or_else(|| Error::invalid("no score vectors"))?;
        let w = compatible_fit(psi.view(), &c, &y, s.lambda)?;
        // w^T F w with F the pi-weighted second moment of the scores per state.
        let quad = psi
            .rows()
            .into_iter()
            .zip(&c)
            .map(|(row, &ci)| {
                let v: f64 = row.iter().zip(&w).map(|(&p, &wi)| p as f64 * wi).sum();
                ci * v * v
            })
            .sum::<f64>()
            / states as f64;
        let expected: f64 = c.iter().zip(&y).map(|(ci, yi)| ci * yi).sum::<f64>() / states as f64;
        let mut stats = UpdateStats {
            train_cost,
            loss: expected,
            grad_norm: w.iter().map(|v| v * v).sum::<f64>().sqrt(),
            kl: f64::NAN,
            alpha: f64::NAN,
            skipped: None,
        };
        if !(quad.is_finite() && w.iter().all(|v| v.is_finite())) {
            stats.skipped = Some(format!(
                "the compatible fit is not finite (w^T F w = {quad})"
            ));
            return Ok(stats);
        }
        if quad > 0.0 {
            // The sampled Fisher sees only the visited states: the KL the step actually takes
            // there is measured, and the step halved until it is within 1.5 max_kl (TRPO's
            // backtracking).
            let mut eta = (2.0 * s.max_kl / quad).sqrt();
            for _ in 0..BACKTRACKS {
                let moved: Vec<f32> = params
                    .iter()
                    .zip(&w)
                    .map(|(&p, wi)| p - (eta * wi) as f32)
                    .collect();
                let kl = ctx.policy.kl(params, &moved, &eb)? as f64;
                if kl.is_finite() && kl <= 1.5 * s.max_kl {
                    params.copy_from_slice(&moved);
                    stats.kl = kl;
                    return Ok(stats);
                }
                eta *= 0.5;
            }
            stats.skipped = Some(format!(
                "no step within {BACKTRACKS} halvings kept the KL within 1.5 max_kl"
            ));
        }
        Ok(stats)
    }

    fn state(&self) -> Result<serde_json::Value> {
        Ok(serde_json::Value::Null)
    }

    fn restore(&mut self, _state: serde_json::Value, _task: &T) -> Result<()> {
        Ok(())
    }
}
