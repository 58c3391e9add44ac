//! Rollouts: K episodes advanced step-synchronously under the per-step mixture
//! pi_hat = alpha pi* + (1 - alpha) pi_theta, recording what every learner needs.
//!
//! The roll-in policy is an option of one engine, not a code path per learner: alpha = 1 is
//! the expert's own trajectories (behaviour cloning), alpha = 0 the learner's (AggreVaTeD's
//! and REINFORCE's), anything between a DAgger-style mixture. The learner's policy is stepped
//! at every step, also when the expert acts, so that a recurrent policy reads the whole
//! history it will be trained on. A continuous task's episodes take the same roll-ins through
//! [`super::continuous`]; [`rollout`] picks the engine by the task's action space.
//!
//! Randomness: each episode draws from its own generator seeded by (seed, episode index), so
//! a batch is reproducible whatever the number of threads.

use super::continuous;
use super::parallel::episode_rng;
pub(crate) use super::parallel::in_chunks;
use super::task::Task;
use super::trajectory::running_rows;
pub use super::trajectory::{Actor, Record, RollIn, Trajectory};
use crate::error::{Error, Result};
use ndarray::Array2;
use rand::rngs::StdRng;
use rand::RngExt;

/// Rolls out one episode per entry of `instances` on `threads` threads.
pub fn rollout<T: Task, P: Actor>(
    task: &T,
    actor: Option<&P>,
    instances: &[usize],
    roll_in: RollIn,
    record: Record,
    seed: u64,
    threads: usize,
) -> Result<Vec<Trajectory>> {
    check_roll_in(actor.is_some(), roll_in)?;
    in_chunks(instances, threads, "a rollout thread", |first, part| {
        let episodes: Vec<usize> = (first..first + part.len()).collect();
        one_batch(task, actor, part, &episodes, roll_in, record, seed)
    })
}

/// [`rollout`] in step-synchronous batches of `batch` episodes of similar `length` (an
/// instance's expected number of steps), the batches spread over Rayon's threads (the caller's
/// pool), longest first: batches wide enough for the policy's matrix products, whose rows end
/// together rather than leaving a few long episodes to step alone, and enough of them to keep
/// every thread busy. The result is [`rollout`]'s, in the order of `instances`: each episode
/// draws from its generator by its place in `instances`, and the rows of a batch never mix.
#[allow(clippy::too_many_arguments)]
pub fn rollout_batched<T: Task, P: Actor>(
    task: &T,
    actor: Option<&P>,
    instances: &[usize],
    roll_in: RollIn,
    record: Record,
    seed: u64,
    batch: usize,
    length: impl Fn(usize) -> usize + Sync,
) -> Result<Vec<Trajectory>> {
    use rayon::prelude::*;
    check_roll_in(actor.is_some(), roll_in)?;
    if batch == 0 {
        return Err(Error::invalid(
            "a rollout batch must hold at least one episode",
        ));
    }
    // Places in `instances`, longest first (a stable sort: ties keep their order).
    let mut order: Vec<usize> = (0..instances.len()).collect();
    order.sort_by_key(|&p| std::cmp::Reverse(length(instances[p])));
    let parts: Vec<Vec<Trajectory>> = order
        .par_chunks(batch)
        .map(|places| {
            let part: Vec<usize> = places.iter().map(|&p| instances[p]).collect();
            one_batch(task, actor, &part, places, roll_in, record, seed)
        })
        .collect::<Result<_>>()?;
    let mut out: Vec<Option<Trajectory>> = (0..instances.len()).map(|_| None).collect();
    for (&p, t) in order.iter().zip(parts.into_iter().flatten()) {
        out[p] = Some(t);
    }
    Ok(out.into_iter().map(|t| t.expect("every place")).collect())
}

/// One step-synchronous batch by the engine of the task's action space.
fn one_batch<T: Task, P: Actor>(
    task: &T,
    actor: Option<&P>,
    part: &[usize],
    episodes: &[usize],
    roll_in: RollIn,
    record: Record,
    seed: u64,
) -> Result<Vec<Trajectory>> {
    if task.action_space().is_continuous() {
        continuous::rollout_batch(task, actor, part, episodes, roll_in, record, seed)
    } else {
        rollout_batch(task, actor, part, episodes, roll_in, record, seed)
    }
}

/// Errors for a mixture weight outside [0, 1] and a roll-in that needs an absent actor.
fn check_roll_in(has_actor: bool, roll_in: RollIn) -> Result<()> {
    if let RollIn::Mixture { alpha } = roll_in {
        if !(0.0..=1.0).contains(&alpha) {
            return Err(Error::invalid(format!(
                "mixture alpha {alpha} is not in [0, 1]"
            )));
        }
    }
    let needs_actor = match roll_in {
        RollIn::Uniform => false,
        RollIn::Greedy => true,
        RollIn::Mixture { alpha } => alpha < 1.0,
    };
    if needs_actor && !has_actor {
        return Err(Error::invalid("this roll-in needs a learner policy"));
    }
    Ok(())
}

/// The rows of one episode as it is recorded.
struct Recorder {
    instance: usize,
    reset_seed: u64,
    record: Record,
    with_probs: bool,
    obs: Vec<f32>,
    legal: Vec<bool>,
    q: Vec<f32>,
    expert: Vec<usize>,
    probs: Vec<f32>,
    actions: Vec<usize>,
    costs: Vec<f64>,
}

impl Recorder {
    fn new(instance: usize, reset_seed: u64, record: Record, with_probs: bool) -> Self {
        Recorder {
            instance,
            reset_seed,
            record,
            with_probs,
            obs: Vec::new(),
            legal: Vec::new(),
            q: Vec::new(),
            expert: Vec::new(),
            probs: Vec::new(),
            actions: Vec::new(),
            costs: Vec::new(),
        }
    }

    /// Records the state before `action` and takes it.
    #[allow(clippy::too_many_arguments)]
    fn step<T: Task>(
        &mut self,
        task: &T,
        state: &mut T::State,
        obs: &[f32],
        legal: &[bool],
        probs: Option<&[f32]>,
        expert: Option<usize>,
        action: usize,
    ) -> Result<()> {
        if !legal.get(action).copied().unwrap_or(false) {
            return Err(Error::invalid(format!(
                "illegal action {action} chosen for instance {}",
                self.instance
            )));
        }
        if self.record.expert_q {
            let at = self.q.len();
            self.q.resize(at + legal.len(), 0.0);
            task.expert_q(state, &mut self.q[at..]);
        }
        if self.record.expert_action {
            self.expert
                .push(expert.unwrap_or_else(|| task.expert_action(state)));
        }
        if let (true, Some(p)) = (self.with_probs, probs) {
            self.probs.extend_from_slice(p);
        }
        self.obs.extend_from_slice(obs);
        self.legal.extend_from_slice(legal);
        let cost = task
            .step(state, action)
            .map_err(|e| Error::invalid(format!("instance {}: {e}", self.instance)))?;
        self.costs.push(cost);
        self.actions.push(action);
        Ok(())
    }

    fn finish<T: Task>(self, task: &T, state: &T::State) -> Trajectory {
        let t = self.actions.len();
        let na = task.num_actions();
        let shape = |rows: Vec<f32>, w: usize| {
            Array2::from_shape_vec((t, w), rows).expect("rows of equal width")
        };
        Trajectory {
            instance: self.instance,
            reset_seed: self.reset_seed,
            context: task.context(state).map(|c| c.to_owned()),
            obs: shape(self.obs, task.obs_dim()),
            legal: Array2::from_shape_vec((t, na), self.legal).expect("rows of equal width"),
            actions: self.actions,
            vectors: None,
            costs: self.costs,
            expert_q: self.record.expert_q.then(|| shape(self.q, na)),
            expert_actions: self.record.expert_action.then_some(self.expert),
            expert_vectors: None,
            proposals: None,
            probs: self.with_probs.then(|| shape(self.probs, na)),
            outcome: task.outcome(state),
        }
    }
}

/// Re-records an episode from its instance, reset seed and actions (checkpointed aggregates
/// keep only these).
pub fn replay<T: Task>(
    task: &T,
    instance: usize,
    reset_seed: u64,
    actions: &[usize],
    record: Record,
) -> Result<Trajectory> {
    if instance >= task.len() {
        return Err(Error::invalid(format!(
            "instance {instance} of a task with {}",
            task.len()
        )));
    }
    let mut state = task.reset(instance, reset_seed);
    let mut rec = Recorder::new(instance, reset_seed, record, false);
    let mut obs = vec![0f32; task.obs_dim()];
    let mut legal = vec![false; task.num_actions()];
    for &a in actions {
        if task.is_done(&state) {
            return Err(Error::invalid(format!(
                "instance {instance}: the episode ended before its recorded actions"
            )));
        }
        task.observe(&state, &mut obs);
        task.legal(&state, &mut legal);
        rec.step(task, &mut state, &obs, &legal, None, None, a)?;
    }
    if !task.is_done(&state) {
        return Err(Error::invalid(format!(
            "instance {instance}: the recorded actions do not finish the episode"
        )));
    }
    Ok(rec.finish(task, &state))
}

/// One step-synchronous batch; `episodes[k]` is the index of its episode `k` in the whole call
/// (what keys its generator).
fn rollout_batch<T: Task, P: Actor>(
    task: &T,
    actor: Option<&P>,
    instances: &[usize],
    episodes: &[usize],
    roll_in: RollIn,
    record: Record,
    seed: u64,
) -> Result<Vec<Trajectory>> {
    let b = instances.len();
    let (na, od) = (task.num_actions(), task.obs_dim());
    let mut rngs: Vec<StdRng> = episodes.iter().map(|&e| episode_rng(seed, e)).collect();
    let resets: Vec<u64> = rngs.iter_mut().map(|r| r.random()).collect();
    let mut states: Vec<T::State> = instances
        .iter()
        .zip(&resets)
        .map(|(&i, &r)| task.reset(i, r))
        .collect();
    let mut recorders: Vec<Recorder> = instances
        .iter()
        .zip(&resets)
        .map(|(&i, &r)| Recorder::new(i, r, record, actor.is_some()))
        .collect();
    let mut memory = match actor {
        Some(a) => Some(a.start(&states.iter().map(|s| task.context(s)).collect::<Vec<_>>())?),
        None => None,
    };
    // `rows[i]`: the episode that row i of the actor's batch steps. Finished episodes are
    // dropped from the batch once a fifth of its rows are finished, so that the policy does
    // not step them; each row's arithmetic is the same whatever the batch (rows do not mix).
    let mut rows: Vec<usize> = (0..b).collect();
    let mut obs = Array2::<f32>::zeros((b, od));
    let mut legal = Array2::from_elem((b, na), false);
    loop {
        let (running, shrunk) = running_rows(actor, memory.as_mut(), &mut rows, |k| {
            task.is_done(&states[k])
        })?;
        if running.is_empty() {
            break;
        }
        if shrunk {
            obs = Array2::zeros((rows.len(), od));
            legal = Array2::from_elem((rows.len(), na), false);
        }
        obs.fill(0.0);
        legal.fill(true);
        for &i in &running {
            let k = rows[i];
            task.observe(
                &states[k],
                obs.row_mut(i).as_slice_mut().expect("contiguous"),
            );
            task.legal(
                &states[k],
                legal.row_mut(i).as_slice_mut().expect("contiguous"),
            );
        }
        let probs = match (actor, memory.as_mut()) {
            (Some(a), Some(m)) => Some(a.probs(m, obs.view(), legal.view())?),
            _ => None,
        };
        for &i in &running {
            let k = rows[i];
            let lg = legal.row(i).to_slice().expect("contiguous");
            let pk = probs
                .as_ref()
                .map(|p| p.row(i).to_slice().expect("contiguous"));
            let expert = (record.expert_action || matches!(roll_in, RollIn::Mixture { .. }))
                .then(|| task.expert_action(&states[k]));
            let a = match roll_in {
                RollIn::Uniform => {
                    let choices: Vec<usize> = (0..na).filter(|&i| lg[i]).collect();
                    choices[rngs[k].random_range(0..choices.len())]
                }
                RollIn::Greedy => argmax_legal(pk.expect("an actor"), lg),
                RollIn::Mixture { alpha } => {
                    // Draw the coin even at alpha = 0 or 1, so the stream does not depend on it.
                    let coin = rngs[k].random::<f64>();
                    let u = rngs[k].random::<f64>();
                    if coin < alpha {
                        expert.expect("computed for mixtures")
                    } else {
                        sample(pk.expect("an actor"), lg, u).ok_or_else(|| {
                            Error::invalid(format!(
                                "the policy gives no probability to any legal action (episode {})",
                                episodes[k]
                            ))
                        })?
                    }
                }
            };
            let o = obs.row(i).to_slice().expect("contiguous");
            recorders[k].step(task, &mut states[k], o, lg, pk, expert, a)?;
        }
    }
    Ok(recorders
        .into_iter()
        .zip(&states)
        .map(|(r, s)| r.finish(task, s))
        .collect())
}

/// The legal action of highest probability (lowest index on ties).
pub fn argmax_legal(probs: &[f32], legal: &[bool]) -> usize {
    let mut best = usize::MAX;
    for (i, (&p, &l)) in probs.iter().zip(legal).enumerate() {
        if l && (best == usize::MAX || p > probs[best]) {
            best = i;
        }
    }
    best
}

/// Inverse-CDF sample over legal actions with `u` in [0, 1); `None` when they carry no mass.
pub fn sample(probs: &[f32], legal: &[bool], u: f64) -> Option<usize> {
    let total: f64 = probs
        .iter()
        .zip(legal)
        .filter(|(_, &l)| l)
        .map(|(&p, _)| p as f64)
        .sum();
    if total.is_nan() || total <= 0.0 || total.is_infinite() {
        return None;
    }
    let target = u * total;
    let mut acc = 0.0;
    let mut last = None;
    for (i, (&p, &l)) in probs.iter().zip(legal).enumerate() {
        if l && p > 0.0 {
            acc += p as f64;
            last = Some(i);
            if target < acc {
                return Some(i);
            }
        }
    }
    last
}

/// The score of a set of trajectories under the task's metric.
pub fn score<T: Task>(task: &T, trajectories: &[Trajectory]) -> f64 {
    task.metric(&trajectories.iter().map(|t| t.outcome).collect::<Vec<_>>())
}
