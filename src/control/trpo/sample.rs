//! TRPO's sampling: seeded streams of episodes with actions drawn from the Gaussian, the
//! mean-action evaluation episodes, the running observation statistics and GAE.

use super::super::gaussian_expert::ObsNorm;
use super::super::{rng_from_seed, Action, Env};
use super::EVAL_SEED;
use crate::imitation::baseline::LinearBaseline;
use crate::nn::MlpPolicy;
use crate::Result;
use ndarray::ArrayView3;
use rand::RngExt;
use rand_distr::{Distribution, StandardNormal};

/// How a sampled episode ended.
pub(super) enum End {
    /// Terminated, or cut by the time limit: nothing follows.
    Final,
    /// Cut by the stream's step budget in the observation `obs`: bootstrapped.
    Cut(Vec<f32>),
}

/// One sampled episode: observations, actions (row-major) and rewards, from step 0.
pub(super) struct Path {
    pub(super) obs: Vec<f32>,
    pub(super) actions: Vec<f32>,
    pub(super) rewards: Vec<f64>,
    pub(super) end: End,
}

pub(super) fn mix(seed: u64, a: u64, b: u64) -> u64 {
    // splitmix64 over the three words: independent streams per (seed, iteration, lane).
    let mut z = seed;
    for w in [a, b] {
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15 ^ w.wrapping_mul(0xbf58_476d_1ce4_e5b9));
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
    }
    z
}

pub(super) fn to_f32(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

/// The policy's mean action for one (raw) observation.
pub(super) fn mean_action(
    policy: &MlpPolicy,
    params: &[f32],
    norm: &ObsNorm,
    obs: &[f32],
) -> Vec<f32> {
    let x = norm.apply(obs);
    let view = ArrayView3::from_shape((1, 1, x.len()), &x[..]).expect("1 x 1 x obs_dim");
    policy.mlp.forward(params, view).0.iter().copied().collect()
}

/// Running mean and variance of the training observations (Welford, in sample order).
pub(super) struct RunningStats {
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl RunningStats {
    pub(super) fn new(dim: usize) -> Self {
        RunningStats {
            count: 0.0,
            mean: vec![0.0; dim],
            m2: vec![0.0; dim],
        }
    }

    pub(super) fn add(&mut self, obs: &[f32]) {
        self.count += 1.0;
        for ((m, m2), &x) in self.mean.iter_mut().zip(&mut self.m2).zip(obs) {
            let d = x as f64 - *m;
            *m += d / self.count;
            *m2 += d * (x as f64 - *m);
        }
    }

    /// The normalisation: the mean, and the deviation floored at 0.1 (OpenAI baselines'
    /// variance floor of 1e-2), so that nearly constant inputs are not blown up.
    pub(super) fn norm(&self) -> ObsNorm {
        let var = |m2: f64| (m2 / self.count.max(1.0)).max(1e-2);
        ObsNorm {
            mean: self.mean.iter().map(|&m| m as f32).collect(),
            std: self.m2.iter().map(|&m2| var(m2).sqrt() as f32).collect(),
        }
    }
}

/// Samples `budget` steps on `env`: whole episodes of at most `limit` steps, the last one cut.
pub(super) fn sample_stream<E: Env>(
    env: &mut E,
    (policy, params, norm, std): (&MlpPolicy, &[f32], &ObsNorm, &[f32]),
    budget: usize,
    limit: usize,
    seed: u64,
) -> Result<Vec<Path>> {
    let mut rng = rng_from_seed(seed);
    let mut paths = Vec::new();
    let mut used = 0;
    while used < budget {
        env.reset(rng.random::<u64>());
        let mut obs = to_f32(&env.expert_observation());
        let mut p = Path {
            obs: Vec::new(),
            actions: Vec::new(),
            rewards: Vec::new(),
            end: End::Final,
        };
        loop {
            let mut a = mean_action(policy, params, norm, &obs);
            for (x, s) in a.iter_mut().zip(std) {
                let n: f64 = StandardNormal.sample(&mut rng);
                *x += *s * n as f32;
            }
            let a64: Vec<f64> = a.iter().map(|&v| v as f64).collect();
            let step = env.step(Action::Continuous(&a64))?;
            p.obs.extend_from_slice(&obs);
            p.actions.extend_from_slice(&a);
            p.rewards.push(-step.cost);
            used += 1;
            obs = to_f32(&step.observation);
            if step.terminated || step.truncated || p.rewards.len() >= limit {
                break;
            }
            if used == budget {
                p.end = End::Cut(obs);
                break;
            }
        }
        paths.push(p);
    }
    Ok(paths)
}

/// Outcome of the mean-action policy on one evaluation episode.
pub(super) struct EvalEpisode {
    pub(super) ret: f64,
    pub(super) ret_100: f64,
    pub(super) len: usize,
    pub(super) distance: Option<f64>,
}

pub(super) fn eval_episode<E: Env>(
    env: &mut E,
    (policy, params, norm): (&MlpPolicy, &[f32], &ObsNorm),
    i: usize,
) -> Result<EvalEpisode> {
    env.reset(EVAL_SEED + i as u64);
    let x0 = env.forward_position();
    let mut out = EvalEpisode {
        ret: 0.0,
        ret_100: 0.0,
        len: 0,
        distance: None,
    };
    loop {
        let a = mean_action(policy, params, norm, &to_f32(&env.expert_observation()));
        let a64: Vec<f64> = a.iter().map(|&v| v as f64).collect();
        let s = env.step(Action::Continuous(&a64))?;
        out.ret -= s.cost;
        if out.len < 100 {
            out.ret_100 -= s.cost;
        }
        out.len += 1;
        if s.terminated || s.truncated {
            break;
        }
    }
    if let (Some(a), Some(b)) = (x0, env.forward_position()) {
        out.distance = Some(b - a);
    }
    Ok(out)
}

/// GAE advantages and discounted returns of one path, given the baseline's values.
pub(super) fn advantages(
    p: &Path,
    baseline: &LinearBaseline,
    dim: usize,
    (gamma, lambda): (f64, f64),
) -> (Vec<f64>, Vec<f64>) {
    let n = p.rewards.len();
    let v: Vec<f64> = (0..n)
        .map(|t| baseline.predict(&p.obs[t * dim..(t + 1) * dim], t))
        .collect();
    let tail = match &p.end {
        End::Final => 0.0,
        End::Cut(obs) => baseline.predict(obs, n),
    };
    let (mut adv, mut ret) = (vec![0.0; n], vec![0.0; n]);
    let (mut a, mut r, mut next) = (0.0, tail, tail);
    for t in (0..n).rev() {
        let delta = p.rewards[t] + gamma * next - v[t];
        a = delta + gamma * lambda * a;
        r = p.rewards[t] + gamma * r;
        adv[t] = a;
        ret[t] = r;
        next = v[t];
    }
    (adv, ret)
}
