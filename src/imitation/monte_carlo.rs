//! Q* by Monte Carlo: the cost of an action taken in a recorded state, plus the expert's cost
//! from there to the end of the episode (the task's horizon), measured by rolling the expert
//! out from a copy of the state. This is the paper's Q* for continuous actions (Sec. 3.2:
//! roll in the learner, at a sampled step take the learner's sampled action, then switch to
//! the expert); it reads only the task interface, so it serves discrete tasks too.
//!
//! A recorded state is reached again by replaying the episode from its instance and reset
//! seed: tasks are deterministic given both (the [`Episodes::reset`] contract), and a replay
//! whose costs differ from the recorded ones is an error rather than a wrong estimate.

use super::parallel::{episode_rng, in_chunks};
use super::task::{Episodes, Task};
use super::trajectory::Trajectory;
use crate::error::{Error, Result};
use rand::RngExt;

/// The expert's cost-to-go, counted from step `t`, of the learner's action at each step of
/// `steps` (ascending): the action's own cost plus every cost of the expert that follows.
/// The learner's action is its proposal where the roll-in recorded one (a mixture roll-in,
/// whoever acted), else the action taken.
pub fn expert_cost_to_go<T: Task>(
    task: &T,
    traj: &Trajectory,
    steps: &[usize],
) -> Result<Vec<f64>> {
    Ok(cost_to_go(task, traj, steps, false)?
        .into_iter()
        .map(|(q, _)| q)
        .collect())
}

/// [`expert_cost_to_go`] and, with `expert_too`, the expert's own cost-to-go from each of the
/// same states, Q*(s_t, pi*(s_t)) = V*(s_t) (NaN without).
pub fn cost_to_go<T: Task>(
    task: &T,
    traj: &Trajectory,
    steps: &[usize],
    expert_too: bool,
) -> Result<Vec<(f64, f64)>> {
    let n = traj.len();
    if let Some(w) = steps.windows(2).find(|w| w[0] >= w[1]) {
        return Err(Error::invalid(format!(
            "steps must ascend, got {} then {}",
            w[0], w[1]
        )));
    }
    if let Some(&t) = steps.last().filter(|&&t| t >= n) {
        return Err(Error::invalid(format!(
            "step {t} of an episode of {n} steps"
        )));
    }
    let at =
        |what: &str, e: Error| Error::invalid(format!("instance {}: {what}: {e}", traj.instance));
    let mut state = task.reset(traj.instance, traj.reset_seed);
    let mut out = Vec::with_capacity(steps.len());
    let mut next = steps.iter().peekable();
    for t in 0..n {
        if next.peek() == Some(&&t) {
            next.next();
            let mut copy = state.clone();
            let mut q = switch(task, &mut copy, traj, t).map_err(|e| at("the switch step", e))?;
            q += expert_to_end(task, &mut copy).map_err(|e| at("the expert's roll-out", e))?;
            let v = if expert_too {
                let mut copy = state.clone();
                expert_to_end(task, &mut copy).map_err(|e| at("the expert's own roll-out", e))?
            } else {
                f64::NAN
            };
            out.push((q, v));
        }
        if next.peek().is_none() {
            break;
        }
        let cost = take(task, &mut state, traj, t).map_err(|e| at("the replay", e))?;
        let recorded = traj.costs[t];
        if (cost - recorded).abs() > 1e-9 * (1.0 + recorded.abs()) {
            return Err(Error::invalid(format!(
                "instance {}: the replay's cost at step {t} is {cost}, the recording's \
                 {recorded}: the task is not deterministic from its reset seed",
                traj.instance
            )));
        }
    }
    Ok(out)
}

/// Takes the learner's action of step `t`: its proposal, else the recorded action.
fn switch<T: Task>(task: &T, s: &mut T::State, traj: &Trajectory, t: usize) -> Result<f64> {
    match &traj.proposals {
        Some(p) => task.step_continuous(s, p.row(t).as_slice().expect("contiguous")),
        None => take(task, s, traj, t),
    }
}

/// Takes the recorded action of step `t`.
fn take<T: Task>(task: &T, s: &mut T::State, traj: &Trajectory, t: usize) -> Result<f64> {
    match &traj.vectors {
        Some(v) => task.step_continuous(s, v.row(t).as_slice().expect("contiguous")),
        None => task.step(s, traj.actions[t]),
    }
}

/// The expert's summed cost from `s` to the end of the episode.
fn expert_to_end<T: Task>(task: &T, s: &mut T::State) -> Result<f64> {
    let dim = task.action_space().dim();
    let continuous = task.action_space().is_continuous();
    let mut action = vec![0f32; dim];
    let mut total = 0.0;
    while !task.is_done(s) {
        total += if continuous {
            task.expert_continuous(s, &mut action)?;
            task.step_continuous(s, &action)?
        } else {
            let a = task.expert_action(s);
            Episodes::step(task, s, a)?
        };
    }
    Ok(total)
}

/// For each trajectory, `switches` distinct steps drawn uniformly (every step of a shorter
/// episode), ascending, each with the expert's cost-to-go of the learner's action there;
/// seeded per trajectory by (`seed`, its index), on `threads` threads.
pub fn sampled_cost_to_go<T: Task>(
    task: &T,
    trajectories: &[&Trajectory],
    switches: usize,
    seed: u64,
    threads: usize,
) -> Result<Vec<Vec<(usize, f64)>>> {
    Ok(
        sampled_switches(task, trajectories, switches, seed, threads, false)?
            .into_iter()
            .map(|per| per.into_iter().map(|(t, q, _)| (t, q)).collect())
            .collect(),
    )
}

/// [`sampled_cost_to_go`], with the expert's own cost-to-go from each switch state when
/// `expert_too` (NaN without): `(step, Q*(s, a), V*(s))`.
pub fn sampled_switches<T: Task>(
    task: &T,
    trajectories: &[&Trajectory],
    switches: usize,
    seed: u64,
    threads: usize,
    expert_too: bool,
) -> Result<Vec<Vec<(usize, f64, f64)>>> {
    if switches == 0 {
        return Err(Error::invalid("at least one switch step per trajectory"));
    }
    in_chunks(
        trajectories,
        threads,
        "a Monte-Carlo thread",
        |first, part| {
            part.iter()
                .enumerate()
                .map(|(j, traj)| {
                    let steps = choose_steps(traj.len(), switches, seed, first + j);
                    let q = cost_to_go(task, traj, &steps, expert_too)?;
                    Ok(steps
                        .into_iter()
                        .zip(q)
                        .map(|(t, (q, v))| (t, q, v))
                        .collect())
                })
                .collect()
        },
    )
}

/// `k` distinct steps of `0..n` (all of them when `n <= k`), ascending.
fn choose_steps(n: usize, k: usize, seed: u64, index: usize) -> Vec<usize> {
    if n <= k {
        return (0..n).collect();
    }
    let mut rng = episode_rng(seed ^ 0x6d63_0000_0000_0000, index);
    // Floyd's algorithm: k distinct draws without a permutation of all n.
    let mut chosen = std::collections::BTreeSet::new();
    for j in (n - k)..n {
        let r = rng.random_range(0..=j);
        if !chosen.insert(r) {
            chosen.insert(j);
        }
    }
    chosen.into_iter().collect()
}
