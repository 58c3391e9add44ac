//! The aggregation learners' defining properties: every iteration's roll-ins join the
//! aggregate (K trajectories each), AggreVaTe fits the expected expert cost
//! sum_a pi(a|s) A*(s, a) over the aggregate's states (DAgger their expert actions), the
//! aggregate survives a checkpoint, and AggreVaTe runs on a control task through `train`.

mod learn_common;

use aggrevated::imitation::config::DaggerSettings;
use aggrevated::imitation::learner::{Ctx, Learner};
use aggrevated::imitation::learners::aggregation::{Aggregation, Label};
use aggrevated::imitation::policy::episode_batch;
use aggrevated::imitation::rollout::{replay, Record};
use aggrevated::imitation::{Algo, AlphaSchedule, CheckedConfig, PolicyKind, TrainConfig};
use aggrevated::nn::{DistBatch, Policy};
use aggrevated::parsing::{FeatureSet, ParsingTask};
use learn_common::{parsing_task, TREES};

/// The four-tree task, a checked config of `algo` for `iterations`, and its MLP[8] policy.
fn setup(algo: Algo, iterations: usize) -> (ParsingTask, CheckedConfig, Box<dyn Policy<f32>>) {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    let cfg = TrainConfig {
        policy: PolicyKind::Mlp { hidden: vec![8] },
        iterations,
        threads: 1,
        ..TrainConfig::for_algo(algo)
    }
    .check()
    .unwrap();
    let policy = cfg
        .policy
        .architecture(&task)
        .unwrap()
        .build::<f32>()
        .unwrap();
    (task, cfg, policy)
}

#[test]
fn aggrevate_aggregates_each_roll_in_and_fits_the_expected_expert_cost() {
    let (task, cfg, policy) = setup(Algo::Aggrevate, 3);
    let mut params = policy.init_params(1);
    let k = TREES.len();
    let settings = DaggerSettings {
        episodes: k,
        steps: 1,
        alpha: AlphaSchedule {
            initial: 0.5,
            decay: 0.5,
        },
        ..DaggerSettings::default()
    };
    let label = Label::CostToGo { entropy: 0.0 };
    let mut learner = Aggregation::new(&settings, params.len(), label).unwrap();
    for iteration in 1..=3 {
        let before = params.clone();
        let ctx = Ctx {
            task: &task,
            policy: policy.as_ref(),
            cfg: &cfg,
            iteration,
            seed: 100 + iteration as u64,
        };
        let stats = learner.iterate(&ctx, &mut params).unwrap();
        assert!(stats.skipped.is_none(), "{stats:?}");
        assert_eq!(
            learner.aggregate().len(),
            k * iteration,
            "K more each iteration"
        );
        assert_ne!(params, before, "the step moved the parameters");
        if iteration > 1 {
            continue;
        }
        // One step on K of K aggregated trajectories: its loss at the parameters before the
        // step is the mean over them of sum_t sum_a pi(a|s_t) A*(s_t, a), computed here from
        // the trajectories replayed with the expert's Q*.
        let record = Record {
            expert_q: true,
            expert_action: false,
        };
        let mut expected = 0.0f64;
        for v in learner.aggregate() {
            let t = replay(&task, v.instance, v.reset_seed, &v.actions, record).unwrap();
            let adv = t.advantages().unwrap();
            let eb = episode_batch(&[&t], false).unwrap();
            let trace = policy.forward(&before, &eb).unwrap();
            let DistBatch::Categorical { probs, .. } = &trace.dist else {
                panic!("a parser's policy is categorical")
            };
            for ((s, a), &q) in adv.indexed_iter() {
                expected += (probs[[s, 0, a]] * q) as f64;
            }
        }
        expected /= k as f64;
        assert!(
            (stats.loss - expected).abs() <= 1e-5 * expected.abs().max(1.0),
            "loss {} against the expected cost {expected}",
            stats.loss
        );
        assert_eq!(stats.alpha, 0.5, "the first roll-in's expert weight");
    }
    // The aggregate is what a checkpoint keeps, and what a restored learner continues from.
    let state = Learner::<ParsingTask>::state(&learner).unwrap();
    let mut restored = Aggregation::new(&settings, params.len(), label).unwrap();
    restored.restore(state, &task).unwrap();
    assert_eq!(restored.aggregate(), learner.aggregate());
}

#[test]
fn dagger_fits_the_expert_actions_of_the_same_aggregate() {
    let (task, cfg, policy) = setup(Algo::Dagger, 1);
    let init = policy.init_params(1);
    let settings = DaggerSettings {
        episodes: TREES.len(),
        steps: 1,
        ..DaggerSettings::default()
    };
    let ctx = Ctx {
        task: &task,
        policy: policy.as_ref(),
        cfg: &cfg,
        iteration: 1,
        seed: 7,
    };
    let run = |label| {
        let mut p = init.clone();
        let mut l = Aggregation::new(&settings, p.len(), label).unwrap();
        let stats = l.iterate(&ctx, &mut p).unwrap();
        (l.aggregate().to_vec(), stats.loss)
    };
    let (dagger, nll) = run(Label::ExpertAction);
    let (aggrevate, cost) = run(Label::CostToGo { entropy: 0.0 });
    // The same roll-ins (same seed, same parameters), labelled differently: DAgger's loss is a
    // negative log-likelihood (positive), AggreVaTe's an expected advantage (at least 0, as
    // A* >= 0 with the expert's action at 0).
    assert_eq!(dagger, aggrevate);
    assert!(nll > 0.0 && cost >= 0.0, "{nll} {cost}");
    assert_ne!(nll, cost);
}

#[test]
fn aggrevate_trains_on_cartpole_through_train() {
    let expert = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/experts/cartpole-v1-dqn.json"
    );
    let dir = std::env::temp_dir().join(format!("aggrevated-aggrevate-{}", std::process::id()));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args(["train", "--env", "CartPole-v1", "--expert", expert])
        .args(["--algo", "aggrevate", "--set", "policy.kind=\"mlp\""])
        .args(["--set", "policy.hidden=[32]"])
        .args(["--iterations", "2", "--episodes", "4", "--json", "--out"])
        .arg(dir.join("m.model"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["algo"], "aggrevate");
    assert_eq!(v["config"]["algo"]["entropy"], 0.2);
    assert!(v["return"]["test"].as_f64().unwrap() >= 1.0);
    let log = std::fs::read_to_string(dir.join("m.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 3, "header and iterations 0-2");
    let _ = std::fs::remove_dir_all(&dir);
}
