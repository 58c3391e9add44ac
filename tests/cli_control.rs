//! `control expert` and `train --env` end to end on CartPole (a short DQN, a few iterations).

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
}

fn ok(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null)
}

fn failed(o: &std::process::Output) -> String {
    assert!(
        !o.status.success(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn control_expert_then_train_env_runs_the_learners_on_cartpole() {
    let dir = std::env::temp_dir().join(format!("aggrevated-cli-control-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let expert = dir.join("cartpole-dqn.json");
    let cfg = dir.join("dqn.toml");
    std::fs::write(&cfg, "learning_starts = 500\neval_every = 1000\n").unwrap();
    let e = ok(&bin()
        .args([
            "control", "expert", "--env", "cartpole", "--steps", "3000", "--json",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&expert)
        .output()
        .unwrap());
    assert_eq!(e["env"], "CartPole-v1");
    assert_eq!(e["steps"], 3000);
    assert!(e["best_step"].as_u64().unwrap().is_multiple_of(1000), "{e}");
    assert!(expert.exists());
    // The same config and seed write the same bytes (no wall-clock time in the file).
    let again = dir.join("cartpole-dqn-again.json");
    ok(&bin()
        .args([
            "control", "expert", "--env", "cartpole", "--steps", "3000", "--json",
        ])
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap());
    assert!(std::fs::read(&expert).unwrap() == std::fs::read(&again).unwrap());

    let model = dir.join("agg.model");
    let r = ok(&bin()
        .args(["train", "--env", "CartPole-v1", "--expert"])
        .arg(&expert)
        .args([
            "--policy",
            "mlp",
            "--iterations",
            "3",
            "--episodes",
            "4",
            "--json",
        ])
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap());
    assert_eq!(
        (r["algo"].as_str(), r["env"].as_str()),
        (Some("aggrevated"), Some("CartPole-v1"))
    );
    for split in ["train", "validation", "test"] {
        let v = r["return"][split].as_f64().unwrap();
        assert!((1.0..=500.0).contains(&v), "{split}: {v}");
    }
    assert!(r["expert_return"]["test"].as_f64().unwrap() > 0.0);
    let log = std::fs::read_to_string(model.with_extension("csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 4, "header and iterations 0-3");

    // Bad input: a malformed DQN config names its file; the wrong expert, continuous
    // actions and a recurrent policy are refused.
    std::fs::write(&cfg, "steps = \"many\"\n").unwrap();
    let err = failed(
        &bin()
            .args(["control", "expert", "--env", "cartpole", "--config"])
            .arg(&cfg)
            .output()
            .unwrap(),
    );
    assert!(err.contains("dqn.toml"), "{err}");
    let err = failed(
        &bin()
            .args(["train", "--env", "Acrobot-v1", "--expert"])
            .arg(&expert)
            .args(["--policy", "mlp", "--iterations", "1"])
            .output()
            .unwrap(),
    );
    assert!(err.contains("CartPole-v1"), "{err}");
    let err = failed(
        &bin()
            .args(["train", "--env", "Hopper", "--expert"])
            .arg(&expert)
            .args(["--iterations", "1"])
            .output()
            .unwrap(),
    );
    // Hopper's expert is a Gaussian policy: a DQN file is refused, naming the file.
    assert!(
        err.contains("cartpole-dqn.json") && err.contains("Gaussian"),
        "{err}"
    );
    let err = failed(
        &bin()
            .args(["train", "--env", "CartPole-v1", "--expert"])
            .arg(&expert)
            .args(["--iterations", "1"])
            .arg("--out")
            .arg(dir.join("s2s.model"))
            .output()
            .unwrap(),
    );
    assert!(err.contains("--policy mlp"), "{err}");
    let err = failed(
        &bin()
            .args(["train", "--env", "CartPole-v1"])
            .output()
            .unwrap(),
    );
    assert!(err.contains("--expert"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Sizes that aborted allocating (a 28 GB network, a 1.6 TB replay buffer) are refused first,
/// naming the key and the limit.
#[test]
fn a_dqn_config_too_large_is_refused_before_it_is_allocated() {
    let dir = std::env::temp_dir().join(format!("aggrevated-dqn-huge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (text, want) in [
        (
            "hidden = [1000000000]\n",
            "dqn config: hidden = 1000000000 is above the limit 4096",
        ),
        (
            "buffer = 100000000000\n",
            "dqn config: buffer = 100000000000 (the replay buffer) needs about",
        ),
    ] {
        let cfg = dir.join("dqn.toml");
        std::fs::write(&cfg, text).unwrap();
        let o = bin()
            .args([
                "control", "expert", "--env", "cartpole", "--steps", "100", "--config",
            ])
            .arg(&cfg)
            .arg("--out")
            .arg(dir.join("e.json"))
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{text}: {e}");
        assert!(e.contains(want), "{text}: {e}");
        assert!(!dir.join("e.json").exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
