//! Our regular and natural AggreVaTeD iterations on the fixed batch, timed by phase.

use std::time::Instant;

use ndarray::{Array2, Axis};
use rand::rngs::StdRng;
use serde::Serialize;

use super::fixture::{fisher_scale, natural, Batch};
use super::ReferenceConfig;
use crate::bench::nn::harness::median;
use crate::nn::{Fisher, Objective, Policy};
use crate::Result;

/// Medians in ms over the repeats (after one warm-up) of whole iterations and their phases.
#[derive(Debug, Clone, Serialize)]
pub struct IterationTimes {
    pub regular_ms: f64,
    pub natural_ms: f64,
    /// Roll-out, gradient, update.
    pub regular_phases_ms: [f64; 3],
    /// Roll-out, gradient and the K score vectors, solve and update.
    pub natural_phases_ms: [f64; 3],
}

/// The roll-out: K rows stepped together for the batch's longest episode, one sampled action
/// per valid step (observations are the batch's own; a parser would compute them).
fn rollout(pol: &dyn Policy<f32>, params: &[f32], data: &Batch, rng: &mut StdRng) -> Result<usize> {
    let b = &data.batch;
    let k = b.episodes();
    let legal = b.legal.as_ref().expect("episodes have masks");
    let mut state = pol.start(params, k, b.context.as_ref())?;
    let mut taken = 0;
    for t in 0..b.steps() {
        // Rows past their end still step (as training's lockstep roll-out does), legal anywhere.
        let mut mask: Array2<bool> = legal.index_axis(Axis(0), t).to_owned();
        for (e, mut row) in mask.rows_mut().into_iter().enumerate() {
            if t >= b.lengths[e] {
                row.fill(true);
            }
        }
        let d = pol.step(
            params,
            &mut state,
            b.obs.index_axis(Axis(0), t),
            Some(mask.view()),
        )?;
        for e in (0..k).filter(|&e| t < b.lengths[e]) {
            std::hint::black_box(d.sample(0, e, rng));
            taken += 1;
        }
    }
    Ok(taken)
}

/// Times both iterations of `pol` from its initial parameters, `cfg.repeats` times each.
pub(super) fn iterations(
    cfg: &ReferenceConfig,
    pol: &dyn Policy<f32>,
    data: &Batch,
    rng: &mut StdRng,
) -> Result<IterationTimes> {
    let init: Vec<f32> = pol.init_params(cfg.seed);
    let ng = natural(cfg)?;
    let objective = Objective::ExpectedAdvantage(&data.advantages);
    let lr = cfg.lr as f32;
    let ms = |a: Instant, b: Instant| (b - a).as_secs_f64() * 1e3;
    let mut regular = Vec::new();
    let mut natural_runs = Vec::new();
    let mut buf = None;
    for _ in 0..=cfg.repeats {
        let mut params = init.clone();
        let t0 = Instant::now();
        rollout(pol, &params, data, rng)?;
        let t1 = Instant::now();
        let g = pol.gradients(&params, &data.batch, &objective, None)?;
        let t2 = Instant::now();
        for (p, d) in params.iter_mut().zip(&g.grad) {
            *p -= lr * d;
        }
        let t3 = Instant::now();
        regular.push([ms(t0, t3), ms(t0, t1), ms(t1, t2), ms(t2, t3)]);
        std::hint::black_box(&params);

        let mut params = init.clone();
        let t0 = Instant::now();
        rollout(pol, &params, data, rng)?;
        let t1 = Instant::now();
        let g = pol.gradients_reusing(
            &params,
            &data.batch,
            &objective,
            Some(&data.actions),
            buf.take(),
        )?;
        let t2 = Instant::now();
        let scores = g.scores.expect("actions given");
        let fisher = Fisher::new(scores.view(), fisher_scale(&data.batch))?;
        ng.step(&fisher, &g.grad)?.apply(&mut params);
        let t3 = Instant::now();
        natural_runs.push([ms(t0, t3), ms(t0, t1), ms(t1, t2), ms(t2, t3)]);
        buf = Some(scores);
        std::hint::black_box(&params);
    }
    // The first run of each is the warm-up.
    let med = |runs: &[[f64; 4]], i: usize| median(runs[1..].iter().map(|r| r[i]).collect());
    Ok(IterationTimes {
        regular_ms: med(&regular, 0),
        natural_ms: med(&natural_runs, 0),
        regular_phases_ms: [med(&regular, 1), med(&regular, 2), med(&regular, 3)],
        natural_phases_ms: [
            med(&natural_runs, 1),
            med(&natural_runs, 2),
            med(&natural_runs, 3),
        ],
    })
}
