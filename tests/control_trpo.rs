//! TRPO experts for the continuous control tasks: learning and reproducibility on short Hopper
//! runs, the expert file and its refusals, the config checks and `control expert --env Hopper`.

use aggrevated::control::gaussian_expert::GaussianExpert;
use aggrevated::control::trpo::{train_trpo, Evaluation, TrpoConfig};
use aggrevated::control::{Action, Env, Hopper};
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

fn tiny() -> TrpoConfig {
    TrpoConfig {
        iterations: 2,
        steps_per_iteration: 600,
        eval_every: 1,
        eval_episodes: 2,
        ..TrpoConfig::default()
    }
}

/// A tiny trained expert, shared by the file tests.
fn tiny_expert() -> &'static GaussianExpert {
    static E: OnceLock<GaussianExpert> = OnceLock::new();
    E.get_or_init(|| train_trpo(&Hopper::new(), &tiny(), 5, |_| {}).expect("TRPO trains"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aggrevated-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn trpo_improves_the_mean_action_return_on_hopper() {
    let cfg = TrpoConfig {
        iterations: 10,
        steps_per_iteration: 3000,
        eval_every: 10,
        eval_episodes: 3,
        ..TrpoConfig::default()
    };
    let mut seen = Vec::new();
    let e = train_trpo(&Hopper::new(), &cfg, 1, |ev| seen.push(ev.clone())).unwrap();
    assert_eq!(seen, e.history);
    let (first, last) = (&e.history[0], e.history.last().unwrap());
    assert_eq!((first.iteration, last.iteration), (0, 10));
    assert_eq!(last.steps, 30_000);
    assert!(
        last.mean_return > first.mean_return + 50.0,
        "{} -> {}",
        first.mean_return,
        last.mean_return
    );
    assert!(e.best.mean_return >= last.mean_return);
    assert!(last.mean_distance.unwrap() > first.mean_distance.unwrap());
    assert!(last.train_return.unwrap() > 0.0 && last.action_std < 1.0);
}

#[test]
fn trpo_is_reproducible_from_its_seed_whatever_the_threads() {
    let pool = |n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .unwrap()
    };
    let a = pool(1).install(|| train_trpo(&Hopper::new(), &tiny(), 3, |_| {}).unwrap());
    let b = pool(2).install(|| train_trpo(&Hopper::new(), &tiny(), 3, |_| {}).unwrap());
    assert_eq!(a.params, b.params);
    assert_eq!(a.history.len(), 3);
    for (x, y) in a.history.iter().zip(&b.history) {
        assert_eq!(
            (x.mean_return, x.train_return),
            (y.mean_return, y.train_return)
        );
    }
    let c = train_trpo(&Hopper::new(), &tiny(), 4, |_| {}).unwrap();
    assert_ne!(a.params, c.params);
}

#[test]
fn the_expert_acts_with_its_mean_and_its_file_round_trips() {
    let e = tiny_expert();
    assert_eq!((e.obs_dim(), e.action_dim()), (11, 3));
    assert_eq!(e.env_id().unwrap().name(), "Hopper");
    let mut env = Hopper::new();
    let obs = env.reset(9);
    let a = e.act(&obs);
    assert_eq!(a.len(), 3);
    assert!(a.iter().all(|v| v.is_finite()));
    assert_eq!(e.act(&obs), a, "deterministic");
    env.step(Action::Continuous(&a)).unwrap();
    // The wrong width: NaN actions (which the environment refuses), or an error.
    assert!(e.act(&obs[..5]).iter().all(|v| v.is_nan()));
    assert!(e
        .try_act(&obs[..5])
        .unwrap_err()
        .to_string()
        .contains("5 values"));

    let dir = temp_dir("gaussian-expert");
    let path = dir.join("hopper-trpo.json");
    e.save(&path).unwrap();
    let back = GaussianExpert::load(&path).unwrap();
    assert_eq!(back.params, e.params);
    // Everything but the wall-clock seconds, which are not stored.
    let timeless = |v: &Evaluation| Evaluation {
        seconds: 0.0,
        ..v.clone()
    };
    assert_eq!(timeless(&back.best), timeless(&e.best));
    assert!(back.history.iter().all(|v| v.seconds == 0.0));
    assert_eq!(
        back.history.iter().map(timeless).collect::<Vec<_>>(),
        e.history.iter().map(timeless).collect::<Vec<_>>()
    );
    assert_eq!((&back.config, back.seed), (&e.config, 5));
    assert_eq!(back.act(&obs), a);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_expert_files_are_refused_naming_the_file() {
    let e = tiny_expert();
    let dir = temp_dir("gaussian-bad");
    let good = dir.join("good.json");
    e.save(&good).unwrap();
    let text = std::fs::read_to_string(&good).unwrap();
    let value: serde_json::Value = serde_json::from_str(&text).unwrap();
    let bad = dir.join("bad.json");
    let refuse = |v: &serde_json::Value| {
        std::fs::write(&bad, v.to_string()).unwrap();
        let err = GaussianExpert::load(&bad).unwrap_err().to_string();
        assert!(err.contains("bad.json"), "{err}");
        err
    };
    let edit = |key: &str, to: serde_json::Value| {
        let mut v = value.clone();
        v[key] = to;
        v
    };
    let err = refuse(&edit("format", "aggrevated-dqn-expert".into()));
    assert!(
        err.contains("format is aggrevated-dqn-expert, not a Gaussian expert"),
        "{err}"
    );
    let err = refuse(&edit("version", 7.into()));
    assert!(err.contains("version 7"), "{err}");
    let err = refuse(&edit("obs_dim", 12.into()));
    assert!(
        err.contains("obs_dim 12") && err.contains("Hopper"),
        "{err}"
    );
    let err = refuse(&edit("env", "Walker".into()));
    assert!(err.contains("Walker"), "{err}");
    let err = refuse(&edit("env", "Pendulum".into()));
    assert!(err.contains("unknown environment"), "{err}");
    let mut v = value.clone();
    v["config"]["hidden"] = serde_json::json!([32]);
    let err = refuse(&v);
    assert!(err.contains("parameters") && err.contains("needs"), "{err}");
    let mut v = value.clone();
    v["config"]["max_kl"] = serde_json::json!(-1.0);
    let err = refuse(&v);
    assert!(err.contains("max_kl"), "{err}");
    let mut v = value.clone();
    v["obs_norm"]["std"][2] = serde_json::json!(0.0);
    let err = refuse(&v);
    assert!(err.contains("obs_norm"), "{err}");
    let mut v = value.clone();
    v["obs_norm"]["mean"] = serde_json::json!([0.0, 1.0]);
    let err = refuse(&v);
    assert!(err.contains("obs_norm has 2 means"), "{err}");
    let mut params = e.params.clone();
    params[3] = f32::NAN;
    let err = refuse(&edit(
        "params",
        aggrevated::io::f32_base64::encode(&params).into(),
    ));
    assert!(err.contains("parameter 3 is not finite"), "{err}");
    // Truncated JSON names the file and a line.
    std::fs::write(&bad, &text[..text.len() / 2]).unwrap();
    let err = GaussianExpert::load(&bad).unwrap_err().to_string();
    assert!(err.starts_with(&format!("{}:1:", bad.display())), "{err}");
    let err = GaussianExpert::load(&dir.join("missing.json"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.json"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_trpo_configs_are_refused_with_the_key() {
    let d = TrpoConfig::default;
    assert!(d().check().is_ok());
    for (c, key) in [
        (
            TrpoConfig {
                iterations: 0,
                ..d()
            },
            "iterations",
        ),
        (
            TrpoConfig {
                hidden: vec![],
                ..d()
            },
            "hidden",
        ),
        (
            TrpoConfig {
                hidden: vec![64, 0],
                ..d()
            },
            "hidden",
        ),
        // Aborted allocating its weights before the width limit.
        (
            TrpoConfig {
                hidden: vec![1_000_000_000],
                ..d()
            },
            "hidden = 1000000000 is above the limit 4096",
        ),
        (TrpoConfig { gamma: 0.0, ..d() }, "gamma"),
        (TrpoConfig { gamma: 1.5, ..d() }, "gamma"),
        (
            TrpoConfig {
                gae_lambda: -0.1,
                ..d()
            },
            "gae_lambda",
        ),
        (TrpoConfig { max_kl: 0.0, ..d() }, "max_kl"),
        (
            TrpoConfig {
                max_kl: f64::NAN,
                ..d()
            },
            "max_kl",
        ),
        (
            TrpoConfig {
                cg_damping: -1.0,
                ..d()
            },
            "cg_damping",
        ),
        (
            TrpoConfig {
                cg_iterations: 0,
                ..d()
            },
            "cg_iterations",
        ),
        (
            TrpoConfig {
                line_search: 0,
                ..d()
            },
            "line_search",
        ),
        (
            TrpoConfig {
                eval_episodes: 0,
                ..d()
            },
            "eval_episodes",
        ),
        (
            TrpoConfig {
                init_log_std: f64::INFINITY,
                ..d()
            },
            "init_log_std",
        ),
        (
            TrpoConfig {
                baseline_ridge: -1.0,
                ..d()
            },
            "baseline_ridge",
        ),
        (
            TrpoConfig {
                max_episode_steps: Some(0),
                ..d()
            },
            "max_episode_steps",
        ),
        (TrpoConfig { lanes: 0, ..d() }, "lanes"),
        (
            TrpoConfig {
                steps_per_iteration: 3,
                lanes: 4,
                ..d()
            },
            "steps_per_iteration",
        ),
    ] {
        let err = c.check().unwrap_err().to_string();
        assert!(
            err.starts_with("trpo config: ") && err.contains(key),
            "{key}: {err}"
        );
        let err = train_trpo(&Hopper::new(), &c, 1, |_| {})
            .unwrap_err()
            .to_string();
        assert!(err.contains(key), "{key}: {err}");
    }
    // Discrete actions are refused.
    let err = train_trpo(&aggrevated::control::CartPole::new(), &tiny(), 1, |_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("continuous actions"), "{err}");
}

#[test]
fn control_expert_trains_trpo_on_hopper() {
    let dir = temp_dir("cli-trpo");
    let cfg = dir.join("trpo.toml");
    let out = dir.join("h.json");
    std::fs::write(&cfg, "steps_per_iteration = 400\neval_episodes = 1\n").unwrap();
    let bin = || Command::new(env!("CARGO_BIN_EXE_aggrevated"));
    let o = bin()
        .args(["control", "expert", "--env", "hopper", "--iterations", "2"])
        .args(["--seed", "2", "--json", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        (v["env"].as_str(), v["steps"].as_u64()),
        (Some("Hopper"), Some(800))
    );
    assert_eq!(v["seed"], 2);
    let e = GaussianExpert::load(&out).unwrap();
    assert_eq!(e.history.len(), 2, "iterations 0 and 2 (eval_every 10)");
    assert_eq!(v["best_return"].as_f64(), Some(e.best.mean_return));
    // The same config and seed write the same bytes (no wall-clock time in the file).
    let again = dir.join("h-again.json");
    let o = bin()
        .args(["control", "expert", "--env", "hopper", "--iterations", "2"])
        .args(["--seed", "2", "--json", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&again)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::read(&out).unwrap() == std::fs::read(&again).unwrap());

    // `control rollout --expert` rolls out its mean action, here cut at 50 steps.
    let o = bin()
        .args(["control", "rollout", "--env", "Hopper", "--episodes", "2"])
        .args(["--max-steps", "50", "--json", "--expert"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let mut env = Hopper::new();
    let stats = e.rollout(&mut env, 2, 0, Some(50)).unwrap();
    assert_eq!(r["mean_return"].as_f64(), Some(stats.mean_return));
    assert!(stats.mean_episode_length <= 50.0);
    let o = bin()
        .args(["control", "rollout", "--env", "Walker", "--expert"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("h.json") && err.contains("Hopper"),
        "{err}"
    );

    // Refusals: an unknown key names the file and line; DQN's --steps; TRPO's --iterations
    // on a discrete environment.
    std::fs::write(&cfg, "iterations = 2\nmax_kll = 0.1\n").unwrap();
    let o = bin()
        .args(["control", "expert", "--env", "Hopper", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("trpo.toml:2"), "{err}");
    for args in [
        ["--env", "Walker", "--steps", "100"],
        ["--env", "CartPole", "--iterations", "3"],
    ] {
        let o = bin()
            .args(["control", "expert"])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(&args[2][2..]), "{err}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_shipped_experts_load_and_move_forward() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/experts");
    // (file, dims, least 100-step return over 3 starts: measured 215-217 and 134-140 on
    // seeds 0-4, where zero torques get about 100)
    for (file, dims, least) in [
        ("hopper-trpo.json", (11, 3), 200.0),
        ("walker-trpo.json", (17, 6), 125.0),
    ] {
        let path = dir.join(file);
        let size = std::fs::metadata(&path).unwrap().len();
        assert!(size < 100_000, "{file}: {size} bytes");
        let e = GaussianExpert::load(&path).unwrap();
        assert_eq!((e.obs_dim(), e.action_dim()), dims, "{file}");
        assert_eq!(e.seed, 1);
        let stats = match e.env_id().unwrap().name() {
            "Hopper" => e.rollout(&mut Hopper::new(), 3, 0, Some(100)),
            _ => e.rollout(&mut aggrevated::control::Walker::new(), 3, 0, Some(100)),
        }
        .unwrap();
        assert!(stats.mean_return > least, "{file}: {}", stats.mean_return);
        assert!(stats.mean_distance.unwrap() > 0.2, "{file}");
    }
    // A whole Hopper episode: the expert hops the 1000 steps.
    let e = GaussianExpert::load(&dir.join("hopper-trpo.json")).unwrap();
    let full = e.rollout(&mut Hopper::new(), 1, 0, None).unwrap();
    assert_eq!(full.mean_episode_length, 1000.0);
    assert!(full.mean_return > 2500.0, "{}", full.mean_return);
}
