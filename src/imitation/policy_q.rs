//! The current policy's own cost-to-go, by Monte Carlo: from a copy of a visited state take an
//! action, then follow the policy's sampled actions to the end of the episode. This is the
//! Q^pi(s, a) that conservative policy iteration improves on (Kakade & Langford 2002), where
//! [`super::monte_carlo`] rolls the expert out instead.
//!
//! The policy starts fresh at each copied state, so it must be reactive (its action a function
//! of the observation only); a recurrent policy's memory of the history before the state is not
//! in the state. Callers check.

use super::parallel::episode_rng;
use super::rollout::{sample, Actor, Trajectory};
use super::task::Task;
use crate::error::{Error, Result};
use ndarray::{Array2, Array3};
use rand::seq::index::sample as sample_distinct;
use rand::RngExt;

/// For each `(state, action)`: the action's cost plus the costs of the actor's samples from
/// there to the end. Rows step in lockstep batches on `threads` threads; row `i` samples from
/// its own generator (seed, i), so the result does not depend on the threads.
pub fn policy_cost_to_go<T: Task, P: Actor>(
    task: &T,
    actor: &P,
    mut branches: Vec<(T::State, usize)>,
    seed: u64,
    threads: usize,
) -> Result<Vec<f64>> {
    let chunk = branches.len().div_ceil(threads.max(1)).max(1);
    let mut parts = Vec::new();
    while branches.len() > chunk {
        let rest = branches.split_off(chunk);
        parts.push(std::mem::replace(&mut branches, rest));
    }
    parts.push(branches);
    if parts.len() == 1 {
        return lockstep(task, actor, parts.pop().expect("one part"), seed, 0);
    }
    let results: Vec<Result<Vec<f64>>> = std::thread::scope(|scope| {
        let handles: Vec<_> = parts
            .into_iter()
            .enumerate()
            .map(|(k, part)| scope.spawn(move || lockstep(task, actor, part, seed, k * chunk)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(Error::invalid("a roll-out thread panicked")))
            })
            .collect()
    });
    let mut out = Vec::new();
    for r in results {
        out.extend(r?);
    }
    Ok(out)
}

/// One lockstep batch of [`policy_cost_to_go`] whose first row is row `first` of the whole.
fn lockstep<T: Task, P: Actor>(
    task: &T,
    actor: &P,
    branches: Vec<(T::State, usize)>,
    seed: u64,
    first: usize,
) -> Result<Vec<f64>> {
    let n = branches.len();
    let mut states = Vec::with_capacity(n);
    let mut totals = vec![0.0; n];
    for (i, (mut s, a)) in branches.into_iter().enumerate() {
        totals[i] = task.step(&mut s, a)?;
        states.push(s);
    }
    let mut rngs: Vec<_> = (0..n).map(|i| episode_rng(seed, first + i)).collect();
    let mut running: Vec<usize> = (0..n).filter(|&i| !task.is_done(&states[i])).collect();
    if running.is_empty() {
        return Ok(totals);
    }
    let contexts: Vec<_> = running.iter().map(|&i| task.context(&states[i])).collect();
    let mut memory = actor.start(&contexts)?;
    let (od, na) = (task.obs_dim(), task.num_actions());
    while !running.is_empty() {
        let mut obs = Array2::zeros((running.len(), od));
        let mut legal = Array2::from_elem((running.len(), na), false);
        for (r, &i) in running.iter().enumerate() {
            task.observe(
                &states[i],
                obs.row_mut(r).as_slice_mut().expect("row-major"),
            );
            task.legal(
                &states[i],
                legal.row_mut(r).as_slice_mut().expect("row-major"),
            );
        }
        let probs = actor.probs(&mut memory, obs.view(), legal.view())?;
        let mut kept = Vec::with_capacity(running.len());
        for (r, &i) in running.iter().enumerate() {
            let p = probs.row(r);
            let l = legal.row(r);
            let u = rngs[i].random::<f64>();
            let a = sample(
                p.as_slice().expect("row-major"),
                l.as_slice().expect("row-major"),
                u,
            )
            .ok_or_else(|| Error::invalid("the policy gave no legal action a probability"))?;
            totals[i] += task.step(&mut states[i], a)?;
            if !task.is_done(&states[i]) {
                kept.push(r);
            }
        }
        if kept.len() < running.len() {
            memory = actor.select(&memory, &kept)?;
            running = kept.iter().map(|&r| running[r]).collect();
        }
    }
    Ok(totals)
}

/// The current policy's advantages at `states` distinct steps (uniformly drawn) of each
/// trajectory, zero at the others: Q^pi(s, a) - min_a Q^pi(s, a) over the legal actions, Q^pi
/// the mean of `rollouts` roll-outs of `actor` after taking `a`; and which `(step, trajectory)`
/// were sampled.
pub fn current_advantages<T: Task, P: Actor>(
    task: &T,
    actor: &P,
    trajectories: &[Trajectory],
    (states, rollouts): (usize, usize),
    seed: u64,
    threads: usize,
) -> Result<(Array3<f32>, Array2<bool>)> {
    let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
    let na = task.num_actions();
    let mut adv = Array3::zeros((t_max, trajectories.len(), na));
    let mut sampled = Array2::from_elem((t_max, trajectories.len()), false);
    // (trajectory, step, action) of each branch, `rollouts` branches each.
    let mut at = Vec::new();
    let mut branches = Vec::new();
    for (b, t) in trajectories.iter().enumerate() {
        let mut rng = episode_rng(seed ^ 0x6370_6900, b);
        let mut steps = sample_distinct(&mut rng, t.len(), states.min(t.len())).into_vec();
        steps.sort_unstable();
        let mut state = task.reset(t.instance, t.reset_seed);
        let mut next = steps.iter().peekable();
        for (s, &taken) in t.actions.iter().enumerate() {
            if next.next_if(|&&x| x == s).is_some() {
                sampled[[s, b]] = true;
                for a in (0..na).filter(|&a| t.legal[[s, a]]) {
                    for _ in 0..rollouts {
                        at.push((b, s, a));
                        branches.push((state.clone(), a));
                    }
                }
            }
            task.step(&mut state, taken)
                .map_err(|e| Error::invalid(format!("replaying instance {}: {e}", t.instance)))?;
        }
    }
    let q = policy_cost_to_go(task, actor, branches, seed, threads)?;
    let mut sum = Array3::<f64>::zeros(adv.dim());
    for (&(b, s, a), v) in at.iter().zip(&q) {
        sum[[s, b, a]] += v / rollouts as f64;
    }
    for (b, t) in trajectories.iter().enumerate() {
        for s in (0..t.len()).filter(|&s| sampled[[s, b]]) {
            let legal: Vec<usize> = (0..na).filter(|&a| t.legal[[s, a]]).collect();
            let min = legal
                .iter()
                .map(|&a| sum[[s, b, a]])
                .fold(f64::INFINITY, f64::min);
            for &a in &legal {
                adv[[s, b, a]] = (sum[[s, b, a]] - min) as f32;
            }
        }
    }
    Ok((adv, sampled))
}
