//! The rollout engine on the parsing task with a hand-written actor: mixture semantics,
//! recorded expert information, and reproducibility whatever the number of threads.

mod learn_common;

use aggrevated::imitation::rollout::{rollout, Actor, Record, RollIn};
use aggrevated::imitation::task::prelude::*;
use aggrevated::parsing::{FeatureSet, ParsingTask};
use aggrevated::Result;
use learn_common::{parsing_task, TREES};
use ndarray::{Array2, ArrayView2};

/// Prefers SHIFT strongly, otherwise uniform over legal actions; counts its steps.
struct ShiftLover;

impl Actor for ShiftLover {
    type Memory = usize;
    fn start(&self, contexts: &[Option<ArrayView2<'_, f32>>]) -> Result<usize> {
        assert!(contexts.iter().all(|c| c.is_some()));
        Ok(0)
    }
    fn probs(
        &self,
        steps: &mut usize,
        obs: ArrayView2<'_, f32>,
        legal: ArrayView2<'_, bool>,
    ) -> Result<Array2<f32>> {
        *steps += 1;
        assert_eq!(obs.nrows(), legal.nrows());
        let mut p = legal.mapv(|l| l as u8 as f32);
        for mut row in p.rows_mut() {
            row[0] *= 10.0;
            let s: f32 = row.sum();
            row.mapv_inplace(|v| v / s);
        }
        Ok(p)
    }
    fn select(&self, steps: &usize, _: &[usize]) -> Result<usize> {
        Ok(*steps)
    }
}

fn task() -> ParsingTask {
    parsing_task(FeatureSet::paper_mlp(), 3, &TREES)
}

#[test]
fn expert_roll_in_is_perfect_and_learner_roll_in_is_not() {
    let t = task();
    let all: Vec<usize> = (0..t.len()).collect();
    let rec = Record {
        expert_q: true,
        expert_action: true,
    };
    let expert =
        rollout::<_, ShiftLover>(&t, None, &all, RollIn::Mixture { alpha: 1.0 }, rec, 5, 1)
            .unwrap();
    assert!(expert.iter().all(|tr| tr.outcome.cost == 0.0));
    for tr in &expert {
        assert_eq!(tr.expert_actions.as_ref().unwrap(), &tr.actions);
        let adv = tr.advantages().unwrap();
        for (row, &a) in adv.rows().into_iter().zip(&tr.actions) {
            assert_eq!(row[a], 0.0, "the expert's action has zero advantage");
            assert!(row.iter().all(|&v| v >= 0.0));
        }
        assert_eq!(tr.costs.iter().sum::<f64>(), 0.0);
    }
    let learner = rollout(
        &t,
        Some(&ShiftLover),
        &all,
        RollIn::Mixture { alpha: 0.0 },
        rec,
        5,
        1,
    )
    .unwrap();
    let lost: f64 = learner.iter().map(|tr| tr.outcome.cost).sum();
    assert!(lost > 0.0, "a SHIFT-loving policy makes mistakes");
    for tr in &learner {
        // Costs of the actions taken add up to the wrong heads of the arc-eager forest; the
        // outcome scores the single-rooted tree that `parse` writes.
        let mut s = t.reset(tr.instance, tr.reset_seed);
        for &a in &tr.actions {
            t.step(&mut s, a).unwrap();
        }
        assert_eq!(tr.costs.iter().sum::<f64>(), s.lost as f64);
        let gold = &t.instances()[tr.instance].gold;
        let (right, n) = t.tree(&s).unwrap().correct_heads(gold);
        assert_eq!(tr.outcome.cost, (n - right) as f64);
    }
    assert!(
        rollout::<_, ShiftLover>(&t, None, &all, RollIn::Mixture { alpha: 0.5 }, rec, 5, 1)
            .is_err()
    );
    assert!(rollout(
        &t,
        Some(&ShiftLover),
        &all,
        RollIn::Mixture { alpha: 1.5 },
        rec,
        5,
        1
    )
    .is_err());
}

#[test]
fn reproducible_across_threads_and_runs() {
    let t = task();
    let many: Vec<usize> = (0..40).map(|i| i % t.len()).collect();
    let rec = Record {
        expert_q: true,
        expert_action: false,
    };
    let run = |threads| {
        rollout(
            &t,
            Some(&ShiftLover),
            &many,
            RollIn::Mixture { alpha: 0.3 },
            rec,
            11,
            threads,
        )
        .unwrap()
    };
    let one = run(1);
    let two = run(2);
    let again = run(2);
    let key = |v: &Vec<aggrevated::imitation::rollout::Trajectory>| {
        v.iter().map(|t| t.actions.clone()).collect::<Vec<_>>()
    };
    assert_eq!(key(&one), key(&two));
    assert_eq!(key(&two), key(&again));
    // A different seed gives a different batch.
    let other = rollout(
        &t,
        Some(&ShiftLover),
        &many,
        RollIn::Mixture { alpha: 0.3 },
        rec,
        12,
        2,
    )
    .unwrap();
    assert_ne!(key(&one), key(&other));
    // Greedy decoding always shifts when it can: the same as the argmax of ShiftLover.
    let greedy = rollout(
        &t,
        Some(&ShiftLover),
        &[0],
        RollIn::Greedy,
        Record::default(),
        0,
        1,
    )
    .unwrap();
    assert_eq!(greedy[0].actions, vec![0, 0, 0]);
    let uniform =
        rollout::<_, ShiftLover>(&t, None, &many, RollIn::Uniform, Record::default(), 3, 2)
            .unwrap();
    assert_eq!(uniform.len(), 40);
}

/// The engine drops finished episodes from the policy's batch as it goes; a recurrent policy
/// must then see exactly what it sees when each episode is rolled out alone.
#[test]
fn dropping_finished_episodes_leaves_each_episode_as_if_alone() {
    use aggrevated::imitation::policy::{NnActor, PolicyKind};
    let features = FeatureSet::paper_seq2seq().with_pointers();
    let t = parsing_task(features, 3, &TREES);
    // Lengths 3, 2, 5, 6 repeated: the batch shrinks several times.
    let many: Vec<usize> = (0..12).map(|i| i % t.len()).collect();
    let rec = Record {
        expert_q: false,
        expert_action: false,
    };
    for kind in [
        PolicyKind::Seq2Seq {
            hidden: 8,
            attention: false,
        },
        PolicyKind::Bilstm {
            hidden: 8,
            attention: true,
        },
    ] {
        let policy = kind.architecture(&t).unwrap().build::<f32>().unwrap();
        let params = policy.init_params(3);
        let actor = NnActor {
            policy: policy.as_ref(),
            params: &params,
        };
        let run =
            |threads, roll_in| rollout(&t, Some(&actor), &many, roll_in, rec, 7, threads).unwrap();
        for roll_in in [RollIn::Greedy, RollIn::Mixture { alpha: 0.0 }] {
            // One batch of 12 against 12 batches of one (each on its own thread).
            let batched = run(1, roll_in);
            let alone = run(many.len(), roll_in);
            for (a, b) in batched.iter().zip(&alone) {
                assert_eq!(a.actions, b.actions, "{}", kind.name());
                assert_eq!(
                    a.probs,
                    b.probs,
                    "{}: bit-identical probabilities",
                    kind.name()
                );
            }
        }
    }
}

/// Lockstep batches of any size, grouped by length (`rollout_batched`), give every episode what
/// it gets alone: rows that finish early leave the others' probabilities bit for bit, and each
/// episode keeps its own random stream whatever batch it lands in.
#[test]
fn lockstep_batches_of_any_size_leave_each_episode_as_if_alone() {
    use aggrevated::imitation::policy::{NnActor, PolicyKind};
    use aggrevated::imitation::rollout::rollout_batched;
    // Lengths from 1 to 14: in one batch, the short ones finish long before the others.
    let long: Vec<usize> = (0..14).collect();
    let trees: Vec<&[usize]> = vec![&[0], &long, &TREES[0], &TREES[1], &TREES[2], &TREES[3]];
    let features = FeatureSet::paper_seq2seq().with_pointers();
    let t = parsing_task(features, 3, &trees);
    let many: Vec<usize> = (0..15).map(|i| (i * 5) % t.len()).collect();
    let length = |i: usize| t.instances()[i].len();
    for kind in [
        PolicyKind::Seq2Seq {
            hidden: 8,
            attention: false,
        },
        PolicyKind::Bilstm {
            hidden: 8,
            attention: true,
        },
        PolicyKind::Mlp { hidden: vec![16] },
    ] {
        let policy = kind.architecture(&t).unwrap().build::<f32>().unwrap();
        let params = policy.init_params(5);
        let actor = NnActor {
            policy: policy.as_ref(),
            params: &params,
        };
        for roll_in in [
            RollIn::Greedy,
            RollIn::Mixture { alpha: 0.3 },
            RollIn::Uniform,
        ] {
            let rec = Record::default();
            // Each episode alone (a batch of one per thread): the reference.
            let alone = rollout(&t, Some(&actor), &many, roll_in, rec, 9, many.len()).unwrap();
            for batch in [1, 2, 4, 64] {
                let batched =
                    rollout_batched(&t, Some(&actor), &many, roll_in, rec, 9, batch, length)
                        .unwrap();
                assert_eq!(batched.len(), many.len());
                for (k, (a, b)) in batched.iter().zip(&alone).enumerate() {
                    let what = format!("{} {roll_in:?} batch {batch} episode {k}", kind.name());
                    assert_eq!(a.instance, b.instance, "{what}");
                    assert_eq!(a.reset_seed, b.reset_seed, "{what}");
                    assert_eq!(a.actions, b.actions, "{what}");
                    assert_eq!(a.probs, b.probs, "{what}: bit-identical probabilities");
                }
            }
        }
    }
}
