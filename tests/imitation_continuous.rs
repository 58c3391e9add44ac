//! The imitation core on a continuous task: a point mass pushed towards the origin, whose
//! expert halves the distance each step. Checks the continuous roll-out engine, the
//! Monte-Carlo Q* against a hand count, and that AggreVaTeD's sampled-action gradient (Eq. 8
//! and Eq. 9), behaviour cloning and REINFORCE learn through the same learners as parsing.

use aggrevated::imitation::monte_carlo::{cost_to_go, expert_cost_to_go, sampled_cost_to_go};
use aggrevated::imitation::policy::NnActor;
use aggrevated::imitation::rollout::{rollout, Record, RollIn};
use aggrevated::imitation::task::prelude::*;
use aggrevated::imitation::train::{train, Splits, TrainOptions};
use aggrevated::imitation::{Algo, AlgoConfig, PolicyKind, TrainConfig};
use aggrevated::{Error, Result};
use ndarray::ArrayView2;

const H: usize = 6;

/// x in R^2 starts at a point of the instance's own; an action a moves it to x + a and costs
/// |x + a|^2 + 0.1 |a|^2; an episode lasts H steps.
struct PointMass {
    starts: Vec<[f32; 2]>,
}

#[derive(Clone)]
struct Point {
    x: [f32; 2],
    t: usize,
    cost: f64,
}

impl PointMass {
    fn new(first: u64, n: usize) -> Self {
        let starts = (0..n as u64)
            .map(|i| {
                let s = (first + i) as f32;
                [(s * 1.7).sin() * 2.0, (s * 0.9).cos() * 2.0]
            })
            .collect();
        PointMass { starts }
    }
}

impl Episodes for PointMass {
    type State = Point;

    fn len(&self) -> usize {
        self.starts.len()
    }

    fn num_actions(&self) -> usize {
        0
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
        }
    }

    fn reset(&self, i: usize, _seed: u64) -> Point {
        Point {
            x: self.starts[i],
            t: 0,
            cost: 0.0,
        }
    }

    fn legal(&self, _s: &Point, out: &mut [bool]) {
        out.fill(true);
    }

    fn is_done(&self, s: &Point) -> bool {
        s.t >= H
    }

    fn step(&self, _s: &mut Point, _action: usize) -> Result<f64> {
        Err(Error::invalid("continuous only"))
    }

    fn step_continuous(&self, s: &mut Point, a: &[f32]) -> Result<f64> {
        if s.t >= H {
            return Err(Error::invalid("after the end"));
        }
        if a.len() != 2 || a.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("bad action"));
        }
        s.x = [s.x[0] + a[0], s.x[1] + a[1]];
        s.t += 1;
        let c =
            (s.x[0] * s.x[0] + s.x[1] * s.x[1]) as f64 + 0.1 * (a[0] * a[0] + a[1] * a[1]) as f64;
        s.cost += c;
        Ok(c)
    }
}

impl Observation for PointMass {
    fn obs_dim(&self) -> usize {
        2
    }

    fn context_dim(&self) -> usize {
        0
    }

    fn context<'a>(&'a self, _s: &'a Point) -> Option<ArrayView2<'a, f32>> {
        None
    }

    fn observe(&self, s: &Point, out: &mut [f32]) {
        out.copy_from_slice(&s.x);
    }
}

impl Expert for PointMass {
    fn expert_action(&self, _s: &Point) -> usize {
        0
    }

    fn expert_q(&self, _s: &Point, _out: &mut [f32]) {}

    fn expert_continuous(&self, s: &Point, out: &mut [f32]) -> Result<()> {
        out[0] = -0.5 * s.x[0];
        out[1] = -0.5 * s.x[1];
        Ok(())
    }
}

impl Score for PointMass {
    fn outcome(&self, s: &Point) -> Outcome {
        Outcome {
            cost: s.cost,
            size: 1.0,
        }
    }

    fn metric_name(&self) -> &'static str {
        "return"
    }

    fn metric(&self, outcomes: &[Outcome]) -> f64 {
        -outcomes.iter().map(|o| o.cost).sum::<f64>() / outcomes.len() as f64
    }
}

fn linear_policy(task: &PointMass) -> Box<dyn aggrevated::nn::Policy<f32>> {
    PolicyKind::Linear
        .architecture(task)
        .unwrap()
        .build::<f32>()
        .unwrap()
}

#[test]
fn the_continuous_engine_records_vectors_and_is_reproducible() {
    let task = PointMass::new(0, 8);
    let policy = linear_policy(&task);
    let params = policy.init_params(1);
    let actor = NnActor {
        policy: policy.as_ref(),
        params: &params,
    };
    let all: Vec<usize> = (0..8).collect();
    let record = Record {
        expert_q: false,
        expert_action: true,
    };
    let run = |threads| {
        rollout(
            &task,
            Some(&actor),
            &all,
            RollIn::Mixture { alpha: 0.0 },
            record,
            9,
            threads,
        )
        .unwrap()
    };
    let (one, two) = (run(1), run(2));
    for (a, b) in one.iter().zip(&two) {
        assert_eq!(a.vectors, b.vectors, "the thread count changes nothing");
        assert_eq!(a.len(), H);
        assert!(a.is_continuous() && a.actions.is_empty());
        let e = a.expert_vectors.as_ref().unwrap();
        for (t, row) in e.rows().into_iter().enumerate() {
            // The expert halves the observed position.
            assert_eq!(row[0], -0.5 * a.obs[[t, 0]]);
        }
    }
    // The expert's own roll-in takes its actions; greedy takes the Gaussian's mean (the same
    // whatever the seed).
    let expert = rollout::<_, NnActor>(
        &task,
        None,
        &all,
        RollIn::Mixture { alpha: 1.0 },
        record,
        3,
        1,
    )
    .unwrap();
    for t in &expert {
        assert_eq!(t.vectors, t.expert_vectors);
    }
    let g1 = rollout(&task, Some(&actor), &all, RollIn::Greedy, record, 1, 1).unwrap();
    let g2 = rollout(&task, Some(&actor), &all, RollIn::Greedy, record, 2, 1).unwrap();
    assert_eq!(g1[0].vectors, g2[0].vectors);
    // Q* of every action does not exist here.
    let err = rollout(
        &task,
        Some(&actor),
        &all,
        RollIn::Greedy,
        Record {
            expert_q: true,
            expert_action: false,
        },
        1,
        1,
    )
    .unwrap_err();
    assert!(err.to_string().contains("Monte-Carlo") || err.to_string().contains("monte_carlo"));
}

#[test]
fn monte_carlo_q_is_the_action_cost_plus_the_experts_cost_after() {
    let task = PointMass::new(3, 2);
    let policy = linear_policy(&task);
    let params = policy.init_params(4);
    let actor = NnActor {
        policy: policy.as_ref(),
        params: &params,
    };
    let trajs = rollout(
        &task,
        Some(&actor),
        &[0, 1],
        RollIn::Mixture { alpha: 0.0 },
        Record::default(),
        5,
        1,
    )
    .unwrap();
    let tr = &trajs[0];
    let q = expert_cost_to_go(&task, tr, &[0, 2, H - 1]).unwrap();
    for (&t, &got) in [0, 2, H - 1].iter().zip(&q) {
        // By hand: replay to t, take the recorded action, then halve the distance.
        let mut x = task.starts[0];
        for s in 0..t {
            let a = tr.vectors.as_ref().unwrap().row(s);
            x = [x[0] + a[0], x[1] + a[1]];
        }
        let a = tr.vectors.as_ref().unwrap().row(t);
        x = [x[0] + a[0], x[1] + a[1]];
        let mut want =
            (x[0] * x[0] + x[1] * x[1]) as f64 + 0.1 * (a[0] * a[0] + a[1] * a[1]) as f64;
        for _ in t + 1..H {
            let e = [-0.5 * x[0], -0.5 * x[1]];
            x = [x[0] + e[0], x[1] + e[1]];
            want += (x[0] * x[0] + x[1] * x[1]) as f64 + 0.1 * (e[0] * e[0] + e[1] * e[1]) as f64;
        }
        assert!(
            (got - want).abs() < 1e-4 * (1.0 + want),
            "step {t}: {got} vs {want}"
        );
    }
    assert!(
        expert_cost_to_go(&task, tr, &[2, 1]).is_err(),
        "steps must ascend"
    );
    assert!(expert_cost_to_go(&task, tr, &[H]).is_err(), "past the end");
    // A recording that the task does not reproduce is refused, not scored.
    let mut forged = tr.clone();
    forged.costs[0] += 1.0;
    let err = expert_cost_to_go(&task, &forged, &[3]).unwrap_err();
    assert!(err.to_string().contains("not deterministic"), "{err}");
    // Sampled switch steps: distinct, ascending, J of them, reproducible.
    let refs: Vec<_> = trajs.iter().collect();
    let s1 = sampled_cost_to_go(&task, &refs, 3, 11, 1).unwrap();
    let s2 = sampled_cost_to_go(&task, &refs, 3, 11, 2).unwrap();
    assert_eq!(s1, s2);
    for per in &s1 {
        assert_eq!(per.len(), 3);
        assert!(per.windows(2).all(|w| w[0].0 < w[1].0));
    }
    assert_eq!(
        sampled_cost_to_go(&task, &refs, 99, 11, 1).unwrap()[0].len(),
        H
    );
    // On the expert's own episode, the cost-to-go of its action is its own value V*(s).
    let own = rollout::<_, NnActor>(
        &task,
        None,
        &[1],
        RollIn::Mixture { alpha: 1.0 },
        Record::default(),
        5,
        1,
    )
    .unwrap();
    for (q, v) in cost_to_go(&task, &own[0], &[0, 3], true).unwrap() {
        assert_eq!(q, v);
    }
    let (q, v) = cost_to_go(&task, tr, &[1], true).unwrap()[0];
    assert!(
        q > v,
        "the untrained action costs more than the expert's: {q} vs {v}"
    );
}

fn learn(algo: Algo, edit: impl FnOnce(&mut AlgoConfig)) -> (f64, f64) {
    let (tr, va, te) = (
        PointMass::new(0, 64),
        PointMass::new(1000, 16),
        PointMass::new(2000, 16),
    );
    let mut cfg = TrainConfig {
        policy: PolicyKind::Linear,
        iterations: 40,
        seed: 7,
        threads: 2,
        ..TrainConfig::for_algo(algo)
    };
    edit(&mut cfg.algo);
    let cfg = cfg.check().unwrap();
    let policy = linear_policy(&tr);
    let init = policy.init_params(cfg.seed);
    let before = {
        let all: Vec<usize> = (0..te.len()).collect();
        let actor = NnActor {
            policy: policy.as_ref(),
            params: &init,
        };
        let t = rollout(
            &te,
            Some(&actor),
            &all,
            RollIn::Greedy,
            Record::default(),
            0,
            1,
        )
        .unwrap();
        aggrevated::imitation::rollout::score(&te, &t)
    };
    let out = train(
        &cfg,
        policy.as_ref(),
        init,
        Splits {
            train: &tr,
            train_scored: &tr,
            validation: &va,
            test: &te,
        },
        &TrainOptions::default(),
        |_| {},
    )
    .unwrap();
    (before, out.test)
}

fn expert_return() -> f64 {
    let te = PointMass::new(2000, 16);
    let all: Vec<usize> = (0..te.len()).collect();
    let t = rollout::<_, NnActor>(
        &te,
        None,
        &all,
        RollIn::Mixture { alpha: 1.0 },
        Record::default(),
        0,
        1,
    )
    .unwrap();
    aggrevated::imitation::rollout::score(&te, &t)
}

#[test]
fn aggrevated_learns_a_continuous_task_with_and_without_the_baseline() {
    let expert = expert_return();
    use aggrevated::imitation::config::SwitchBaseline;
    for baseline in [
        SwitchBaseline::Linear,
        SwitchBaseline::None,
        SwitchBaseline::Expert,
    ] {
        let (before, after) = learn(Algo::Aggrevated, |a| {
            let AlgoConfig::Aggrevated(s) = a else {
                unreachable!()
            };
            s.entropy = 0.0;
            s.episodes = 16;
            s.adam.lr = 0.05;
            s.continuous.switches = 3;
            s.continuous.baseline = baseline;
        });
        // The untrained policy sits still (its mean is near 0); the expert halves the
        // distance. AggreVaTeD must close most of the gap.
        assert!(
            after - before > 0.6 * (expert - before),
            "baseline {baseline:?}: {before:.2} -> {after:.2}, expert {expert:.2}"
        );
    }
}

#[test]
fn cloning_then_aggrevated_and_the_other_learners_run_on_a_continuous_task() {
    let expert = expert_return();
    let (before, after) = learn(Algo::Aggrevated, |a| {
        let AlgoConfig::Aggrevated(s) = a else {
            unreachable!()
        };
        s.entropy = 0.0;
        s.episodes = 16;
        s.adam.lr = 0.05;
        s.continuous.clone_iterations = 20;
    });
    assert!(
        after - before > 0.6 * (expert - before),
        "{before} -> {after}"
    );
    let (before, after) = learn(Algo::Sl, |a| {
        let AlgoConfig::Sl(s) = a else { unreachable!() };
        s.adam.lr = 0.05;
    });
    assert!(
        after - before > 0.6 * (expert - before),
        "SL: {before} -> {after}"
    );
    let (_, rl) = learn(Algo::Rl, |_| {});
    assert!(rl.is_finite());
    let (_, rl) = learn(Algo::Rl, |a| {
        let AlgoConfig::Rl(s) = a else { unreachable!() };
        s.baseline = aggrevated::imitation::config::RlBaseline::Linear;
    });
    assert!(rl.is_finite());
    // TNPG: the RL baseline with a natural step; slower than imitation, but it learns.
    let (before, tnpg) = learn(Algo::Tnpg, |_| {});
    assert!(
        tnpg > before + 0.2 * (expert - before),
        "TNPG: {before} -> {tnpg}"
    );
    let (_, natural) = learn(Algo::AggrevatedNatural, |a| {
        let AlgoConfig::AggrevatedNatural(s) = a else {
            unreachable!()
        };
        s.entropy = 0.0;
        s.episodes = 16;
    });
    assert!(natural > before, "natural: {before} -> {natural}");
    // An entropy bonus is a discrete task's: refused with a reason, not ignored.
    let tr = PointMass::new(0, 4);
    let cfg = TrainConfig {
        policy: PolicyKind::Linear,
        iterations: 2,
        ..TrainConfig::for_algo(Algo::Aggrevated)
    }
    .check()
    .unwrap();
    let policy = linear_policy(&tr);
    let err = train(
        &cfg,
        policy.as_ref(),
        policy.init_params(1),
        Splits {
            train: &tr,
            train_scored: &tr,
            validation: &tr,
            test: &tr,
        },
        &TrainOptions::default(),
        |_| {},
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("entropy"), "{err}");
}
