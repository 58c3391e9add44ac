//! Beam search: decoding a policy by the action sequences of highest total log-probability,
//! keeping `width` hypotheses per step instead of the greedy one.
//!
//! Written against [`Task`] and [`Actor`] like every rollout, so it decodes any policy (or an
//! ensemble) on any discrete task. A hypothesis that has finished keeps its score and its place
//! while the others go on; the search ends when every hypothesis in the beam has finished.
//! Width 1 is greedy decoding.

use super::rollout::{in_chunks, Actor};
use super::task::Task;
use crate::error::{Error, Result};
use ndarray::Array2;

struct Hypothesis<S> {
    state: S,
    score: f64,
    actions: Vec<usize>,
    done: bool,
}

/// The actions of the best finished hypothesis of a width-`width` beam over instance
/// `instance` (started from `reset_seed`).
pub fn beam_search<T: Task, A: Actor>(
    task: &T,
    actor: &A,
    instance: usize,
    reset_seed: u64,
    width: usize,
) -> Result<Vec<usize>> {
    if width == 0 {
        return Err(Error::invalid("a beam must hold at least one hypothesis"));
    }
    let start = task.reset(instance, reset_seed);
    let done = task.is_done(&start);
    let mut memory = actor.start(&[task.context(&start)])?;
    let mut beam = vec![Hypothesis {
        state: start,
        score: 0.0,
        actions: Vec::new(),
        done,
    }];
    let (od, na) = (task.obs_dim(), task.num_actions());
    while beam.iter().any(|h| !h.done) {
        let mut obs = Array2::<f32>::zeros((beam.len(), od));
        let mut legal = Array2::from_elem((beam.len(), na), true);
        for (i, h) in beam.iter().enumerate().filter(|(_, h)| !h.done) {
            task.observe(
                &h.state,
                obs.row_mut(i).as_slice_mut().expect("standard layout"),
            );
            task.legal(
                &h.state,
                legal.row_mut(i).as_slice_mut().expect("standard layout"),
            );
        }
        let probs = actor.probs(&mut memory, obs.view(), legal.view())?;
        // (score, hypothesis, action): finished hypotheses compete with their own score.
        let mut candidates: Vec<(f64, usize, Option<usize>)> = Vec::new();
        for (i, h) in beam.iter().enumerate() {
            if h.done {
                candidates.push((h.score, i, None));
                continue;
            }
            for a in (0..na).filter(|&a| legal[[i, a]]) {
                let p = probs[[i, a]];
                if !p.is_finite() || p < 0.0 {
                    return Err(Error::invalid(format!(
                        "instance {instance}: the policy gave action {a} probability {p}"
                    )));
                }
                if p > 0.0 {
                    candidates.push((h.score + (p as f64).ln(), i, Some(a)));
                }
            }
        }
        if candidates.is_empty() {
            return Err(Error::invalid(format!(
                "instance {instance}: no legal action has positive probability"
            )));
        }
        // Best first; ties to the earlier hypothesis, then the lower action (deterministic).
        candidates.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        candidates.truncate(width);
        let parents: Vec<usize> = candidates.iter().map(|c| c.1).collect();
        let next = candidates
            .iter()
            .map(|&(score, i, a)| {
                let h = &beam[i];
                let mut state = h.state.clone();
                let mut actions = h.actions.clone();
                if let Some(a) = a {
                    task.step(&mut state, a)?;
                    actions.push(a);
                }
                let done = task.is_done(&state);
                Ok(Hypothesis {
                    state,
                    score,
                    actions,
                    done,
                })
            })
            .collect::<Result<_>>()?;
        memory = actor.select(&memory, &parents)?;
        beam = next;
    }
    Ok(beam.swap_remove(0).actions)
}

/// [`beam_search`] over `instances` on `threads` threads, in order.
pub fn beam_decode<T: Task, A: Actor>(
    task: &T,
    actor: &A,
    instances: &[(usize, u64)],
    width: usize,
    threads: usize,
) -> Result<Vec<Vec<usize>>> {
    in_chunks(instances, threads, "a decoding thread", |_, part| {
        part.iter()
            .map(|&(i, seed)| beam_search(task, actor, i, seed, width))
            .collect()
    })
}
