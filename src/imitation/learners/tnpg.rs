//! Truncated natural policy gradient (TNPG; Duan et al. 2016, the paper's RL baseline beside
//! REINFORCE): roll out the learner, take REINFORCE's gradient of sum_t (G_t - b_t)
//! log pi(a_t | s_t) with the linear baseline, and step along the natural direction that a
//! few conjugate-gradient iterations on the Fisher of the K trajectories' score vectors give,
//! scaled to the KL bound; no line search, as the method has none.

use super::natural_step::{natural_step, NaturalOutcome};
use super::returns::{learner_episodes, Returns};
use crate::error::Result;
use crate::imitation::config::TnpgSettings;
use crate::imitation::learner::{decode, encode, Ctx, Learner, UpdateStats};
use crate::imitation::policy::{actions, episode_batch, per_step};
use crate::imitation::task::Task;
use crate::nn::{NaturalGradient, Objective};

pub struct Tnpg {
    settings: TnpgSettings,
    solver: NaturalGradient,
    returns: Returns,
    /// The last score matrix, written over by the next iteration's.
    scores: Option<ndarray::Array2<f32>>,
}

impl Tnpg {
    pub fn new(settings: &TnpgSettings) -> Result<Self> {
        Ok(Tnpg {
            solver: settings.natural.build()?,
            settings: settings.clone(),
            returns: Returns::default(),
            scores: None,
        })
    }
}

impl<T: Task> Learner<T> for Tnpg {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        let trajs = learner_episodes(ctx, params, self.settings.episodes)?;
        let refs: Vec<_> = trajs.iter().collect();
        let k = refs.len() as f32;
        let horizon = refs.iter().map(|t| t.len()).sum::<usize>() as f32 / k;
        let adv: Vec<Vec<f32>> = self
            .returns
            .advantages(self.settings.baseline, &refs, ctx.iteration)?
            .iter()
            .map(|g| g.iter().map(|&v| v as f32).collect())
            .collect();
        let batch = episode_batch(&refs, ctx.policy.context_dim().is_some())?;
        let taken = actions(&refs, false)?;
        let g = ctx.policy.gradients_reusing(
            params,
            &batch,
            &Objective::LogProbAdvantage {
                actions: &taken,
                advantages: &per_step(&refs, &adv),
            },
            Some(&taken),
            self.scores.take(),
        )?;
        let mut stats = UpdateStats {
            train_cost: refs.iter().map(|t| t.outcome.cost).sum::<f64>() / k as f64,
            loss: g.loss as f64 / k as f64,
            alpha: 0.0,
            ..UpdateStats::default()
        };
        let done = natural_step(
            &self.solver,
            ctx.policy,
            params,
            &batch,
            g,
            horizon,
            k,
            &mut self.scores,
        )?;
        stats.grad_norm = done.grad_norm;
        match done.outcome {
            NaturalOutcome::Stepped(kl) => stats.kl = kl,
            NaturalOutcome::AtOptimum => stats.kl = 0.0,
            NaturalOutcome::Skipped(why) => {
                stats.kl = f64::NAN;
                stats.skipped = Some(why);
            }
        }
        Ok(stats)
    }

    fn state(&self) -> Result<serde_json::Value> {
        encode(&self.returns)
    }

    fn restore(&mut self, state: serde_json::Value, _task: &T) -> Result<()> {
        self.returns = decode(state, "TNPG baseline")?;
        Ok(())
    }
}
