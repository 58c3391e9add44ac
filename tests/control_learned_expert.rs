//! A trained learner as the expert (policy improvement without an optimal expert): its Q of
//! an action is measured by rolling its greedy policy out, so Q of its own action at the start
//! state is its whole episode's cost; only a control task's reactive policy serves; and `train
//! --env --expert M` runs from a model file that an earlier `train --env` wrote.

use aggrevated::control::learned_expert::LearnedExpert;
use aggrevated::control::task::ControlTask;
use aggrevated::control::CartPole;
use aggrevated::imitation::task::prelude::*;
use aggrevated::nn::*;
use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aggrevated-learned-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn mlp(obs: usize, actions: usize) -> Box<dyn Policy<f32>> {
    Box::new(
        MlpPolicyConfig {
            obs_dim: obs,
            hidden: vec![8],
            activation: Activation::Tanh,
            head: HeadConfig::Categorical { actions },
        }
        .build()
        .unwrap(),
    )
}

fn save(path: &std::path::Path, policy: &dyn Policy<f32>, task: &str, actions: usize) {
    let names = (0..actions).map(|a| format!("a{a}")).collect();
    Model::new(
        policy,
        policy.init_params(5),
        task,
        names,
        serde_json::json!({}),
    )
    .unwrap()
    .save(path)
    .unwrap();
}

/// The expert's cost from `s` on: `first`, then its own greedy actions to the end.
fn rolled_out<T: Task>(task: &T, s: &T::State, first: usize) -> f64 {
    let mut s = s.clone();
    let mut total = task.step(&mut s, first).unwrap();
    while !task.is_done(&s) {
        let a = task.expert_action(&s);
        total += task.step(&mut s, a).unwrap();
    }
    total
}

#[test]
fn a_learned_expert_measures_its_q_by_rolling_itself_out() {
    let d = dir("q");
    let m = d.join("cartpole.model");
    save(&m, mlp(4, 2).as_ref(), "control-CartPole-v1", 2);
    let expert = Arc::new(LearnedExpert::load(&m).unwrap());
    let task = ControlTask::new(CartPole::new(), expert, 0x100, 3)
        .unwrap()
        .with_horizon(200)
        .unwrap();
    let mut q = [0f32; 2];
    for i in 0..3 {
        let s = task.reset(i, 9);
        task.expert_q(&s, &mut q);
        for (a, &qa) in q.iter().enumerate() {
            let want = rolled_out(&task, &s, a);
            assert!(
                (qa as f64 - want).abs() < 1e-3,
                "instance {i} action {a}: {qa} {want}"
            );
        }
        // Q of its own action at the start is the cost of its whole episode.
        let own = task.expert_action(&s);
        let mut t = s.clone();
        let mut episode = 0.0;
        while !task.is_done(&t) {
            let a = task.expert_action(&t);
            episode += task.step(&mut t, a).unwrap();
        }
        assert!((q[own] as f64 - episode).abs() < 1e-3);
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn only_a_control_task_s_reactive_policy_serves_as_expert() {
    let d = dir("bad");
    let parser = d.join("parser.model");
    save(&parser, mlp(4, 2).as_ref(), "algebra", 2);
    let e = LearnedExpert::load(&parser).err().unwrap().to_string();
    assert!(
        e.contains("parser.model: header: task") && e.contains("not a control task"),
        "{e}"
    );
    let gru = d.join("gru.model");
    let cell = RecurrentPolicyConfig {
        obs_dim: 4,
        hidden: 4,
        head: HeadConfig::Categorical { actions: 2 },
    }
    .build(Cell::Gru)
    .unwrap();
    save(&gru, &cell, "control-CartPole-v1", 2);
    let e = LearnedExpert::load(&gru).err().unwrap().to_string();
    assert!(
        e.contains("gru.model: header: architecture: a recurrent policy"),
        "{e}"
    );
    let three = d.join("three.model");
    save(&three, mlp(4, 3).as_ref(), "control-CartPole-v1", 3);
    let expert = Arc::new(LearnedExpert::load(&three).unwrap());
    let e = ControlTask::new(CartPole::new(), expert, 0, 2)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("the expert has 3 actions, CartPole-v1 has 2"),
        "{e}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn train_improves_on_from_a_model_an_earlier_run_wrote() {
    let d = dir("cli");
    let bin = || Command::new(env!("CARGO_BIN_EXE_aggrevated"));
    let dqn = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/experts/cartpole-v1-dqn.json"
    );
    let train = |expert: &str, out: &PathBuf| {
        let o = bin()
            .args(["train", "--env", "CartPole-v1", "--expert", expert])
            .args(["--set", "policy.kind=\"mlp\"", "--set", "policy.hidden=[8]"])
            .args(["--iterations", "2", "--episodes", "4", "--horizon", "100"])
            .args(["--json", "--out"])
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice::<serde_json::Value>(&o.stdout).unwrap()
    };
    let first = d.join("first.model");
    let a = train(dqn, &first);
    let b = train(first.to_str().unwrap(), &d.join("second.model"));
    // The second run's expert is the first run's kept policy, scored on the same test starts.
    assert_eq!(b["expert_return"]["test"], a["return"]["test"]);
    assert!(b["return"]["test"].as_f64().unwrap() >= 1.0);
    std::fs::remove_dir_all(&d).unwrap();
}
