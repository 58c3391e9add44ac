//! SL-RL: behaviour cloning for the first `sl_iterations`, then REINFORCE from the cloned
//! policy (the paper's baseline that starts RL from imitation).

use super::reinforce::Reinforce;
use super::sl::Sl;
use crate::error::Result;
use crate::imitation::config::{RlSettings, SlRlSettings, SlSettings};
use crate::imitation::learner::{Ctx, Learner, UpdateStats};
use crate::imitation::task::Task;

pub struct SlThenRl {
    sl: Sl,
    rl: Reinforce,
    switch: usize,
}

impl SlThenRl {
    /// The learner for a policy of `d` parameters: each phase with its own Adam, under the
    /// run's one learning-rate schedule.
    pub fn new(s: &SlRlSettings, d: usize) -> Result<Self> {
        let sl = SlSettings {
            episodes: s.episodes,
            adam: s.adam.clone(),
            lr_final: s.lr_final,
            weight_decay: s.weight_decay,
            input_dropout: s.input_dropout,
        };
        let rl = RlSettings {
            episodes: s.episodes,
            adam: s.rl_adam.clone(),
            lr_final: s.lr_final,
            weight_decay: s.weight_decay,
            baseline: Default::default(),
        };
        Ok(SlThenRl {
            sl: Sl::new(&sl, d)?,
            rl: Reinforce::new(&rl, d)?,
            switch: s.sl_iterations,
        })
    }
}

impl<T: Task> Learner<T> for SlThenRl {
    fn iterate(&mut self, ctx: &Ctx<'_, T>, params: &mut [f32]) -> Result<UpdateStats> {
        if ctx.iteration <= self.switch {
            Learner::<T>::iterate(&mut self.sl, ctx, params)
        } else {
            Learner::<T>::iterate(&mut self.rl, ctx, params)
        }
    }

    fn state(&self) -> Result<serde_json::Value> {
        Ok(serde_json::json!({
            "sl": Learner::<T>::state(&self.sl)?,
            "rl": Learner::<T>::state(&self.rl)?,
        }))
    }

    fn restore(&mut self, mut state: serde_json::Value, task: &T) -> Result<()> {
        Learner::<T>::restore(&mut self.sl, state["sl"].take(), task)?;
        Learner::<T>::restore(&mut self.rl, state["rl"].take(), task)
    }
}
