//! Beam search against exhaustive search and greedy decoding, with a hand-written actor whose
//! probabilities depend on the observation and on its own memory of past steps.

mod learn_common;

use aggrevated::imitation::beam::{beam_decode, beam_search};
use aggrevated::imitation::rollout::{rollout, Actor, Record, RollIn};
use aggrevated::imitation::task::prelude::*;
use aggrevated::parsing::{FeatureSet, ParsingTask};
use aggrevated::Result;
use learn_common::{parsing_task, TREES};
use ndarray::{Array2, ArrayView2};

/// Softmax over legal actions of scores from the observation and the row's step count (its
/// memory), so that reordering rows without their memory would change the decoding.
struct Wavy;

impl Wavy {
    fn row(&self, steps: usize, obs: &[f32], legal: &[bool]) -> Vec<f32> {
        let s: Vec<f32> = legal
            .iter()
            .enumerate()
            .map(|(a, &ok)| {
                if !ok {
                    return f32::NEG_INFINITY;
                }
                let x: f32 = obs
                    .iter()
                    .enumerate()
                    .map(|(j, v)| v * (j + a + 1) as f32)
                    .sum();
                (1.7 * x + 2.3 * steps as f32 * (a as f32 + 0.5)).sin() * 1.5
            })
            .collect();
        let m = s.iter().cloned().fold(f32::NEG_INFINITY, f32::max);
        let e: Vec<f32> = s.iter().map(|v| (v - m).exp()).collect();
        let z: f32 = e.iter().sum();
        e.iter().map(|v| v / z).collect()
    }
}

impl Actor for Wavy {
    type Memory = Vec<usize>;
    fn start(&self, contexts: &[Option<ArrayView2<'_, f32>>]) -> Result<Vec<usize>> {
        Ok(vec![0; contexts.len()])
    }
    fn probs(
        &self,
        steps: &mut Vec<usize>,
        obs: ArrayView2<'_, f32>,
        legal: ArrayView2<'_, bool>,
    ) -> Result<Array2<f32>> {
        let mut p = Array2::zeros(legal.dim());
        for (i, n) in steps.iter_mut().enumerate() {
            let row = self.row(
                *n,
                obs.row(i).as_slice().unwrap(),
                legal.row(i).as_slice().unwrap(),
            );
            p.row_mut(i).assign(&ndarray::Array1::from(row));
            *n += 1;
        }
        Ok(p)
    }
    fn select(&self, steps: &Vec<usize>, rows: &[usize]) -> Result<Vec<usize>> {
        Ok(rows.iter().map(|&r| steps[r]).collect())
    }
}

/// Every complete action sequence of instance `i` with its log-probability under [`Wavy`].
fn all_sequences(t: &ParsingTask, i: usize) -> Vec<(f64, Vec<usize>)> {
    fn go(
        t: &ParsingTask,
        s: &<ParsingTask as Episodes>::State,
        steps: usize,
        score: f64,
        actions: &mut Vec<usize>,
        out: &mut Vec<(f64, Vec<usize>)>,
    ) {
        if t.is_done(s) {
            out.push((score, actions.clone()));
            return;
        }
        let mut obs = vec![0.0; t.obs_dim()];
        let mut legal = vec![false; t.num_actions()];
        t.observe(s, &mut obs);
        t.legal(s, &mut legal);
        let p = Wavy.row(steps, &obs, &legal);
        for a in (0..legal.len()).filter(|&a| legal[a]) {
            let mut next = s.clone();
            t.step(&mut next, a).unwrap();
            actions.push(a);
            go(
                t,
                &next,
                steps + 1,
                score + (p[a] as f64).ln(),
                actions,
                out,
            );
            actions.pop();
        }
    }
    let mut out = Vec::new();
    go(t, &t.reset(i, 0), 0, 0.0, &mut Vec::new(), &mut out);
    out
}

fn log_prob(t: &ParsingTask, i: usize, actions: &[usize]) -> f64 {
    all_sequences(t, i)
        .into_iter()
        .find(|(_, a)| a == actions)
        .expect("a complete legal sequence")
        .0
}

#[test]
fn a_wide_enough_beam_finds_the_most_probable_sequence() {
    let t = parsing_task(FeatureSet::paper_mlp(), 3, &TREES);
    let mut greedy_worse = 0;
    for i in 0..t.len() {
        let all = all_sequences(&t, i);
        let best = all
            .iter()
            .map(|(s, _)| *s)
            .fold(f64::NEG_INFINITY, f64::max);
        let found = beam_search(&t, &Wavy, i, 0, all.len()).unwrap();
        assert!(
            (log_prob(&t, i, &found) - best).abs() < 1e-9,
            "instance {i}: {} sequences",
            all.len()
        );
        let greedy = log_prob(&t, i, &beam_search(&t, &Wavy, i, 0, 1).unwrap());
        greedy_worse += (greedy < best - 1e-9) as usize;
    }
    // The fixture has instances where greedy decoding misses the best sequence, so the beam
    // is what finds it.
    assert!(greedy_worse >= 2, "{greedy_worse}");
}

#[test]
fn width_one_is_greedy_decoding_and_threads_do_not_matter() {
    let t = parsing_task(FeatureSet::paper_mlp(), 3, &TREES);
    let all: Vec<usize> = (0..t.len()).collect();
    let greedy = rollout(
        &t,
        Some(&Wavy),
        &all,
        RollIn::Greedy,
        Record::default(),
        0,
        1,
    )
    .unwrap();
    let starts: Vec<(usize, u64)> = greedy.iter().map(|g| (g.instance, g.reset_seed)).collect();
    let one = beam_decode(&t, &Wavy, &starts, 1, 1).unwrap();
    for (g, b) in greedy.iter().zip(&one) {
        assert_eq!(&g.actions, b);
    }
    let wide = beam_decode(&t, &Wavy, &starts, 5, 1).unwrap();
    assert_eq!(beam_decode(&t, &Wavy, &starts, 5, 3).unwrap(), wide);
    assert!(beam_search(&t, &Wavy, 0, 0, 0).is_err());
}
