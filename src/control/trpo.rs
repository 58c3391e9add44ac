//! TRPO (Schulman et al., 2015, single path): the experts of the continuous control tasks, as
//! the paper trains its Hopper and Walker experts. Each iteration samples a fixed number of
//! environment steps with actions drawn from the Gaussian policy, computes GAE advantages
//! (Schulman et al., 2016) against a [`LinearBaseline`] (refitted afterwards on the
//! iteration's discounted returns, as rllab does), normalises them, and takes the natural
//! gradient step of the surrogate `mean(pi/pi_old A)` scaled to the KL bound, by conjugate
//! gradient on the Fisher and a backtracking line search.
//!
//! The Fisher is the per-sample Fisher of the score vectors, `F = S^T S / N + damping I`: each
//! sampled step is its own length-1 episode of an [`EpisodeBatch`] (the policy is reactive),
//! so one backward pass gives one score row per sample. The actions are drawn from the policy
//! itself, so `S^T S / N` is an unbiased estimate of the exact Fisher.
//!
//! Sampling runs in `lanes` independent streams of `steps_per_iteration / lanes` steps, each
//! with its own environment and generator (from the seed, the iteration and the lane); the
//! streams run on rayon's threads, so results depend on `lanes`, never on the thread count.
//! A stream's last episode is cut by its step budget and bootstrapped with the baseline; an
//! episode ended by the environment or by the time limit is not (the baseline reads the time
//! step, so the value of a time-limited episode falls to 0 at its end).

use super::gaussian_expert::{gaussian_policy, GaussianExpert, ObsNorm};
use super::{ActionSpace, Env};
use crate::imitation::baseline::LinearBaseline;
use crate::nn::natural::{conjugate_gradient, Fisher};
use crate::nn::{Actions, Activation, DistBatch, EpisodeBatch, MlpPolicy, Objective, Policy};
use crate::{Error, Result};
use ndarray::{Array2, Array3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

mod sample;
use sample::{advantages, eval_episode, mix, sample_stream, End, EvalEpisode, Path, RunningStats};

/// TRPO's hyperparameters; [`TrpoConfig::check`] validates them before any step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrpoConfig {
    /// Hidden layers of the policy (the paper: one of 64 units).
    pub hidden: Vec<usize>,
    /// Their activation (tanh, as rllab's Gaussian MLP policy).
    pub activation: Activation,
    pub iterations: usize,
    /// Environment steps sampled per iteration.
    pub steps_per_iteration: usize,
    pub gamma: f64,
    /// GAE's lambda.
    pub gae_lambda: f64,
    /// Bound on the mean KL(pi_old || pi_new) over the iteration's samples.
    pub max_kl: f64,
    pub cg_iterations: usize,
    /// Added to the Fisher's diagonal in the conjugate-gradient solve.
    pub cg_damping: f64,
    /// Step sizes the line search tries: the full KL-scaled step, then halvings; the first
    /// that improves the surrogate and keeps the KL bound is taken (none: no update).
    pub line_search: usize,
    /// Initial log standard deviation of every action component.
    pub init_log_std: f64,
    /// Ridge of the linear baseline's least squares (rllab: 1e-5).
    pub baseline_ridge: f64,
    /// Evaluation with the mean action before training, every this many iterations and after
    /// the last, over `eval_episodes` fixed starts; the best policy is the expert.
    pub eval_every: usize,
    pub eval_episodes: usize,
    /// Training episodes are cut at this many steps; absent: the environment's own limit.
    /// Evaluations always run to the environment's limit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_episode_steps: Option<usize>,
    /// Independent sampling streams per iteration (see the module documentation).
    pub lanes: usize,
    /// The policy reads observations normalised by the running mean and deviation of every
    /// training sample so far (updated after each iteration; stored with the expert).
    pub normalize_obs: bool,
}

impl Default for TrpoConfig {
    fn default() -> Self {
        TrpoConfig {
            hidden: vec![64],
            activation: Activation::Tanh,
            iterations: 200,
            steps_per_iteration: 5000,
            gamma: 0.99,
            gae_lambda: 0.97,
            max_kl: 0.01,
            cg_iterations: 10,
            cg_damping: 0.1,
            line_search: 10,
            init_log_std: 0.0,
            baseline_ridge: 1e-5,
            eval_every: 10,
            eval_episodes: 5,
            max_episode_steps: None,
            lanes: 2,
            normalize_obs: true,
        }
    }
}

impl TrpoConfig {
    pub fn check(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("trpo config: {m}")));
        for (name, v) in [
            ("iterations", self.iterations),
            ("steps_per_iteration", self.steps_per_iteration),
            ("cg_iterations", self.cg_iterations),
            ("line_search", self.line_search),
            ("eval_every", self.eval_every),
            ("eval_episodes", self.eval_episodes),
            ("lanes", self.lanes),
        ] {
            if v == 0 {
                return bad(format!("{name} must be at least 1"));
            }
        }
        if self.hidden.is_empty() || self.hidden.contains(&0) {
            return bad(format!(
                "hidden must list one or more layers of at least one unit, got {:?}",
                self.hidden
            ));
        }
        // `hidden = [1000000000]` aborted allocating its weights.
        crate::imitation::config::check_widths("hidden", &self.hidden).or_else(bad)?;
        if self.steps_per_iteration < self.lanes {
            return bad(format!(
                "steps_per_iteration ({}) must be at least lanes ({})",
                self.steps_per_iteration, self.lanes
            ));
        }
        if self.max_episode_steps == Some(0) {
            return bad("max_episode_steps must be at least 1".into());
        }
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return bad(format!("gamma must be in (0, 1], got {}", self.gamma));
        }
        if !(0.0..=1.0).contains(&self.gae_lambda) {
            return bad(format!(
                "gae_lambda must be in [0, 1], got {}",
                self.gae_lambda
            ));
        }
        for (name, v) in [("max_kl", self.max_kl), ("cg_damping", self.cg_damping)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{name} must be finite and > 0, got {v}"));
            }
        }
        if !(self.baseline_ridge.is_finite() && self.baseline_ridge >= 0.0) {
            return bad(format!(
                "baseline_ridge must be finite and >= 0, got {}",
                self.baseline_ridge
            ));
        }
        if !(self.init_log_std.is_finite() && self.init_log_std.abs() <= 10.0) {
            return bad(format!(
                "init_log_std must be finite and in [-10, 10], got {}",
                self.init_log_std
            ));
        }
        Ok(())
    }
}

/// One evaluation of the mean-action policy during training.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Iterations done when it was made (0: the initial policy).
    pub iteration: usize,
    /// Training environment steps taken so far.
    pub steps: usize,
    pub mean_return: f64,
    pub mean_episode_length: f64,
    /// Mean forward displacement of the torso (Hopper, Walker).
    pub mean_distance: Option<f64>,
    /// The same episodes' mean return over their first 100 steps (the paper's imitation
    /// horizon on Hopper and Walker).
    pub mean_return_100: f64,
    /// Mean return of the last iteration's training episodes that ended (sampled actions;
    /// `None` before training or when every episode was cut by the step budget).
    pub train_return: Option<f64>,
    /// Iterations since the previous evaluation whose line search found no acceptable step.
    pub rejected_steps: usize,
    /// Mean standard deviation of the policy's action noise.
    pub action_std: f64,
    /// Seconds since training started (shown while training; not stored with the expert).
    #[serde(skip)]
    pub seconds: f64,
}

/// Fixed evaluation starts, apart from the training episodes' seeds.
pub const EVAL_SEED: u64 = 0x0e7a_2000_0000_0000;

/// Mean over the batch of `exp(logp_new - logp_old) * adv`, and the mean KL(old || new).
fn surrogate_and_kl(
    old: &DistBatch<f32>,
    new: &DistBatch<f32>,
    actions: &Actions<f32>,
    adv: &[f64],
    lengths: &[usize],
) -> Result<(f64, f64)> {
    let lp_old = old.log_prob(actions, lengths)?;
    let lp_new = new.log_prob(actions, lengths)?;
    let n = adv.len() as f64;
    let surr = lp_old
        .iter()
        .zip(lp_new.iter())
        .zip(adv)
        .map(|((o, w), a)| ((*w as f64) - (*o as f64)).exp() * a)
        .sum::<f64>()
        / n;
    let kl = old.kl(new, lengths)? as f64 / n;
    Ok((surr, kl))
}

/// One TRPO update of `params` on the iteration's samples (normalised advantages `adv`): the
/// natural direction of the surrogate's gradient by conjugate gradient on the per-sample
/// Fisher, scaled so that `0.5 s^T (F + damping) s = max_kl`, then the line search. Returns
/// whether a step was taken.
fn natural_step(
    policy: &MlpPolicy,
    params: &mut [f32],
    (batch, actions, adv): (&EpisodeBatch<f32>, &Actions<f32>, &[f64]),
    cfg: &TrpoConfig,
) -> Result<bool> {
    let n = adv.len();
    let weights = Array2::from_shape_fn((1, n), |(_, i)| (adv[i] / n as f64) as f32);
    let objective = Objective::LogProbAdvantage {
        actions,
        advantages: &weights,
    };
    let g = policy.gradients(params, batch, &objective, Some(actions))?;
    if g.grad.iter().any(|v| !v.is_finite()) {
        return Err(Error::invalid("the policy gradient is not finite"));
    }
    if g.grad.iter().all(|&v| v == 0.0) {
        return Ok(false); // nothing to improve (every advantage equal)
    }
    let scores = g.scores.as_ref().expect("scores were asked for");
    let fisher = Fisher::new(scores.view(), (1.0 / (n as f64).sqrt()) as f32)?;
    let damping = cfg.cg_damping as f32;
    let x = conjugate_gradient(&fisher, damping, &g.grad, cfg.cg_iterations)?.x;
    // x^T (F + damping) x, twice the KL of the step x in the quadratic model.
    let sx = fisher.s_times(ndarray::ArrayView1::from(&x[..]));
    let xfx = sx.iter().map(|v| (*v as f64).powi(2)).sum::<f64>() / n as f64
        + cfg.cg_damping * x.iter().map(|v| (*v as f64).powi(2)).sum::<f64>();
    if !(xfx.is_finite() && xfx > 0.0) {
        return Err(Error::invalid(format!(
            "the natural direction's curvature x^T F x = {xfx} is not positive"
        )));
    }
    let scale = (2.0 * cfg.max_kl / xfx).sqrt();
    let old = &g.trace.dist;
    let (surr_old, _) = surrogate_and_kl(old, old, actions, adv, &batch.lengths)?;
    let mut trial = params.to_vec();
    for k in 0..cfg.line_search {
        let frac = scale * 0.5f64.powi(k as i32);
        for ((t, p), d) in trial.iter_mut().zip(params.iter()).zip(&x) {
            *t = p + (frac * *d as f64) as f32;
        }
        let after = policy.forward(&trial, batch)?;
        let (surr, kl) = surrogate_and_kl(old, &after.dist, actions, adv, &batch.lengths)?;
        if surr.is_finite() && kl.is_finite() && kl <= cfg.max_kl && surr > surr_old {
            if let Some(i) = trial.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(format!(
                    "policy parameter {i} is not finite"
                )));
            }
            params.copy_from_slice(&trial);
            return Ok(true);
        }
    }
    Ok(false)
}

/// Trains a Gaussian MLP policy on `env` by TRPO from `seed`; calls `on_eval` after every
/// evaluation. The policy kept is the one with the best mean-action evaluation return.
pub fn train_trpo<E: Env + Clone>(
    env: &E,
    cfg: &TrpoConfig,
    seed: u64,
    mut on_eval: impl FnMut(&Evaluation),
) -> Result<GaussianExpert> {
    cfg.check()?;
    let start = std::time::Instant::now();
    let mut probe = env.clone();
    let action_dim = match probe.action_space() {
        ActionSpace::Continuous { low, .. } => low.len(),
        ActionSpace::Discrete { .. } => {
            return Err(Error::invalid(format!(
                "{}: TRPO trains Gaussian policies, which need continuous actions (this \
                 environment's are discrete)",
                env.name()
            )))
        }
    };
    probe.reset(0);
    let dim = probe.expert_observation().len();
    let limit = cfg
        .max_episode_steps
        .unwrap_or(usize::MAX)
        .min(env.max_episode_steps());
    let policy = gaussian_policy(dim, action_dim, cfg)?;
    let log_std = policy
        .layout()
        .block("head.log_std")
        .cloned()
        .ok_or_else(|| Error::invalid("the Gaussian policy has no head.log_std block"))?;
    let mut params: Vec<f32> = Policy::<f32>::init_params(&policy, seed);
    let mut baseline = LinearBaseline::new(dim, cfg.baseline_ridge);
    let mut stats = RunningStats::new(dim);
    let mut norm = ObsNorm::identity(dim);
    let mut lanes: Vec<E> = (0..cfg.lanes).map(|_| env.clone()).collect();
    let mut evals: Vec<E> = (0..cfg.eval_episodes).map(|_| env.clone()).collect();
    let n = cfg.steps_per_iteration;
    let budgets: Vec<usize> = (0..cfg.lanes)
        .map(|l| n / cfg.lanes + usize::from(l < n % cfg.lanes))
        .collect();
    let mut history: Vec<Evaluation> = Vec::new();
    let mut best: Option<(Evaluation, ObsNorm, Vec<f32>)> = None;
    let mut train_return = None;
    let mut rejected = 0;
    for it in 0..=cfg.iterations {
        let at = |e: Error| Error::invalid(format!("trpo iteration {it}: {e}"));
        if it % cfg.eval_every == 0 || it == cfg.iterations {
            let episodes: Vec<EvalEpisode> = evals
                .par_iter_mut()
                .enumerate()
                .map(|(i, e)| eval_episode(e, (&policy, &params, &norm), i))
                .collect::<Result<_>>()
                .map_err(at)?;
            let m = episodes.len() as f64;
            let std = log_std.slice(&params).iter().map(|v| v.exp() as f64);
            let e = Evaluation {
                iteration: it,
                steps: it * n,
                mean_return: episodes.iter().map(|e| e.ret).sum::<f64>() / m,
                mean_episode_length: episodes.iter().map(|e| e.len as f64).sum::<f64>() / m,
                mean_distance: episodes
                    .iter()
                    .map(|e| e.distance)
                    .sum::<Option<f64>>()
                    .map(|d| d / m),
                mean_return_100: episodes.iter().map(|e| e.ret_100).sum::<f64>() / m,
                train_return,
                rejected_steps: std::mem::take(&mut rejected),
                action_std: std.sum::<f64>() / action_dim as f64,
                seconds: start.elapsed().as_secs_f64(),
            };
            if !e.mean_return.is_finite() {
                return Err(at(Error::invalid("the evaluation return is not finite")));
            }
            on_eval(&e);
            if best
                .as_ref()
                .is_none_or(|(b, _, _)| e.mean_return > b.mean_return)
            {
                best = Some((e.clone(), norm.clone(), params.clone()));
            }
            history.push(e);
        }
        if it == cfg.iterations {
            break;
        }
        // Sampling.
        let std: Vec<f32> = log_std.slice(&params).iter().map(|v| v.exp()).collect();
        let paths: Vec<Path> = lanes
            .par_iter_mut()
            .zip(&budgets)
            .enumerate()
            .map(|(l, (e, &budget))| {
                let s = mix(seed, it as u64, l as u64);
                sample_stream(e, (&policy, &params, &norm, &std), budget, limit, s)
            })
            .collect::<Result<Vec<Vec<Path>>>>()
            .map_err(at)?
            .into_iter()
            .flatten()
            .collect();
        let ended: Vec<f64> = paths
            .iter()
            .filter(|p| matches!(p.end, End::Final))
            .map(|p| p.rewards.iter().sum())
            .collect();
        train_return = (!ended.is_empty()).then(|| ended.iter().sum::<f64>() / ended.len() as f64);
        // Advantages against the previous fit, then the baseline refitted on the returns.
        let mut adv = Vec::with_capacity(n);
        let mut rets = Vec::with_capacity(n);
        for p in &paths {
            let (a, r) = advantages(p, &baseline, dim, (cfg.gamma, cfg.gae_lambda));
            adv.extend(a);
            rets.extend(r);
        }
        if let Some(i) = adv.iter().position(|a| !a.is_finite()) {
            return Err(at(Error::invalid(format!(
                "advantage of sample {i} is not finite (rewards or baseline diverged)"
            ))));
        }
        let mut rows = Vec::with_capacity(n);
        let mut k = 0;
        for p in &paths {
            for t in 0..p.rewards.len() {
                rows.push((&p.obs[t * dim..(t + 1) * dim], t, rets[k]));
                k += 1;
            }
        }
        baseline.fit(&rows).map_err(at)?;
        let mean = adv.iter().sum::<f64>() / n as f64;
        let var = adv.iter().map(|a| (a - mean) * (a - mean)).sum::<f64>() / n as f64;
        let adv: Vec<f64> = adv
            .iter()
            .map(|a| (a - mean) / (var.sqrt() + 1e-8))
            .collect();
        // One batch of N length-1 episodes: one score row per sample.
        let mut obs = Vec::with_capacity(n * dim);
        let mut act = Vec::with_capacity(n * action_dim);
        for p in &paths {
            for row in p.obs.chunks(dim) {
                obs.extend(norm.apply(row));
            }
            act.extend_from_slice(&p.actions);
        }
        let batch = EpisodeBatch {
            obs: Array3::from_shape_vec((1, n, dim), obs).expect("n x dim values"),
            lengths: vec![1; n],
            legal: None,
            context: None,
        };
        let actions =
            Actions::Continuous(Array3::from_shape_vec((1, n, action_dim), act).expect("n x a"));
        if !natural_step(&policy, &mut params, (&batch, &actions, &adv), cfg).map_err(at)? {
            rejected += 1;
        }
        if cfg.normalize_obs {
            // The next iteration samples and steps with this one's observations counted.
            for p in &paths {
                p.obs.chunks(dim).for_each(|row| stats.add(row));
            }
            norm = stats.norm();
        }
    }
    let (best, best_norm, best_params) = best.expect("the initial policy is evaluated");
    GaussianExpert::new(
        env.name(),
        dim,
        action_dim,
        cfg.clone(),
        seed,
        (best, history),
        start.elapsed().as_secs_f64(),
        (best_norm, best_params),
    )
}
