//! The compatible-feature natural gradient's defining properties: its fit recovers an advantage
//! that is linear in the score vectors, its step keeps the measured KL within its bound, it
//! refuses policies it cannot score one state at a time, and it trains through `train`.

mod learn_common;

use aggrevated::imitation::config::{AdvantageSource, NpgSettings};
use aggrevated::imitation::learner::{Ctx, Learner};
use aggrevated::imitation::learners::npg::{compatible_fit, Npg};
use aggrevated::imitation::{Algo, PolicyKind, TrainConfig};
use aggrevated::parsing::FeatureSet;
use learn_common::{parsing_task, TREES};
use ndarray::Array2;

#[test]
fn the_fit_recovers_an_advantage_linear_in_the_features() {
    let psi = Array2::from_shape_fn((40, 5), |(m, j)| ((m * 7 + j * 3) % 11) as f32 - 5.0);
    let w0 = [0.5, -1.0, 2.0, 0.0, 0.25];
    let c: Vec<f64> = (0..40).map(|m| 0.1 + (m % 3) as f64).collect();
    let y: Vec<f64> = psi
        .rows()
        .into_iter()
        .map(|r| r.iter().zip(&w0).map(|(&p, w)| p as f64 * w).sum())
        .collect();
    let w = compatible_fit(psi.view(), &c, &y, 1e-9).unwrap();
    for (a, b) in w.iter().zip(&w0) {
        assert!((a - b).abs() < 1e-6, "{w:?} against {w0:?}");
    }
    // The ridge shrinks it.
    let shrunk = compatible_fit(psi.view(), &c, &y, 1e3).unwrap();
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>();
    assert!(norm(&shrunk) < 0.5 * norm(&w));
    assert!(compatible_fit(psi.view(), &c[..3], &y, 1.0).is_err());
}

#[test]
fn each_step_keeps_the_measured_kl_within_its_bound() {
    let task = parsing_task(FeatureSet::paper_mlp(), 4, &TREES);
    for advantage in [AdvantageSource::Current, AdvantageSource::Expert] {
        let cfg = TrainConfig {
            policy: PolicyKind::Mlp { hidden: vec![8] },
            iterations: 3,
            threads: 1,
            ..TrainConfig::for_algo(Algo::Npg)
        }
        .check()
        .unwrap();
        let policy = cfg
            .policy
            .architecture(&task)
            .unwrap()
            .build::<f32>()
            .unwrap();
        let settings = NpgSettings {
            episodes: 4,
            states: 3,
            advantage,
            max_kl: 0.02,
            ..NpgSettings::default()
        };
        let mut learner = Npg::new(&settings).unwrap();
        let mut params = policy.init_params(2);
        for iteration in 1..=3 {
            let ctx = Ctx {
                task: &task,
                policy: policy.as_ref(),
                cfg: &cfg,
                iteration,
                seed: 40 + iteration as u64,
            };
            let before = params.clone();
            let stats = learner.iterate(&ctx, &mut params).unwrap();
            assert!(stats.skipped.is_none(), "{advantage:?}: {stats:?}");
            assert!(
                stats.kl > 0.0 && stats.kl <= 1.5 * 0.02,
                "{advantage:?}: {stats:?}"
            );
            assert_ne!(params, before);
        }
    }
}

#[test]
fn npg_refuses_a_recurrent_policy_and_trains_a_linear_one_through_train() {
    let expert = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/models/experts/cartpole-v1-dqn.json"
    );
    let dir = std::env::temp_dir().join(format!("aggrevated-npg-{}", std::process::id()));
    let run = |policy: &str| {
        std::process::Command::new(env!("CARGO_BIN_EXE_aggrevated"))
            .args(["train", "--env", "CartPole-v1", "--expert", expert])
            .args(["--algo", "npg", "--policy", policy])
            .args(["--iterations", "2", "--episodes", "4", "--json", "--out"])
            .arg(dir.join(format!("{policy}.model")))
            .output()
            .unwrap()
    };
    let o = run("linear");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["algo"], "npg");
    assert_eq!(v["config"]["algo"]["lambda"], 0.1);
    let o = run("gru");
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("use an mlp or linear policy"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
