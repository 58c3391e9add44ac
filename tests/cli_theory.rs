//! `theory gap` at `scripts/gap.sh --quick` sizes and `theory api` at a small depth: their
//! files, their JSON, and clear errors.

use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
}

#[test]
fn theory_gap_quick_writes_its_table_figure_and_slopes() {
    let dir = std::env::temp_dir().join(format!("aggrevated-cli-theory-{}", std::process::id()));
    let o = bin()
        .args(["theory", "gap", "--depths", "2,4,6", "--episodes", "2000"])
        .args(["--seeds", "1,2", "--json", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let slopes = v["slopes"].as_array().unwrap();
    assert_eq!(slopes.len(), 4);
    // AggreVaTe-FTL with exact Q* stops accruing regret: a flat log R_N against log N.
    assert_eq!(slopes[0]["algo"], "aggrevate-ftl");
    assert!(slopes[0]["vs_n"].as_f64().unwrap().abs() < 0.01, "{v}");
    // 4 algorithms x 3 depths at the last N; FTL's regret below every RL learner's at K = 6.
    let last = v["final"].as_array().unwrap();
    assert_eq!(last.len(), 12);
    let at = |algo: &str, depth: u64| {
        last.iter()
            .find(|b| b["algo"] == algo && b["depth"] == depth)
            .unwrap()["mean"]
            .as_f64()
            .unwrap()
    };
    assert!(at("aggrevate-ftl", 6) < at("reinforce", 6));
    assert!(at("aggrevate-ftl", 6) < at("ucb-q", 6));
    let csv = std::fs::read_to_string(dir.join("gap.csv")).unwrap();
    assert!(csv.starts_with("algo,depth,states,n,mean,min,max,seed1,seed2\n"));
    // 4 algorithms x 3 depths x 11 checkpoints (1, 2, 5, ..., 500, 1000, 2000), and the header.
    assert_eq!(csv.lines().count(), 1 + 4 * 3 * 11);
    let md = std::fs::read_to_string(dir.join("gap.md")).unwrap();
    assert!(md.contains("| ucb-q |") && md.contains("log R vs log N"));
    let png = std::fs::read(dir.join("gap.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // The same settings give the same numbers.
    let again = bin()
        .args(["theory", "gap", "--depths", "2,4,6", "--episodes", "2000"])
        .args(["--seeds", "1,2", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(again.status.success());
    assert_eq!(csv, std::fs::read_to_string(dir.join("gap.csv")).unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn theory_gap_bad_settings_are_clear_errors() {
    for (flag, says) in [
        ("--depths=1", "depth 1"),
        ("--episodes=0", "0 episodes"),
        ("--noise=-1", "noise -1"),
    ] {
        let o = bin()
            .args(["theory", "gap", flag, "--out"])
            .arg(std::env::temp_dir().join("aggrevated-theory-never"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

#[test]
fn theory_api_prints_every_members_costs_gap_and_the_weak_step() {
    let args = [
        "theory",
        "api",
        "--mdp",
        "tree",
        "--depth",
        "4",
        "--iterations",
        "40",
    ];
    let o = bin()
        .args(args)
        .args(["--seeds", "1,2", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let runs = v["runs"].as_array().unwrap();
    // 5 members x 2 seeds, each with J(pi_0) ... J(pi_40).
    assert_eq!(runs.len(), 10);
    for r in runs {
        let costs = r["costs"].as_array().unwrap();
        assert_eq!(costs.len(), 41);
        let gap = r["gap"].as_f64().unwrap();
        assert!((0.0..0.05).contains(&gap), "{r}");
        if r["member"] == "cpi" {
            assert_eq!(r["increases"], 0, "{r}");
        }
    }
    assert_eq!(runs[0]["member"], "aggrevate");
    assert_eq!(runs[0]["gap"].as_f64().unwrap(), 0.0);
    for w in v["weak"].as_array().unwrap() {
        let (weak, step) = (
            w["exact"]["weak"].as_f64().unwrap(),
            w["exact"]["improved"].as_f64().unwrap(),
        );
        assert!(step < weak, "{w}");
    }
    let md = bin().args(args).args(["--seeds", "1,2"]).output().unwrap();
    let text = String::from_utf8_lossy(&md.stdout);
    assert!(
        text.contains("| npg-ipw |") && text.contains("J(step), exact"),
        "{text}"
    );
    // The same settings give the same numbers.
    let again = bin()
        .args(args)
        .args(["--seeds", "1,2", "--json"])
        .output()
        .unwrap();
    let w: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(v["runs"], w["runs"]);
}

#[test]
fn theory_api_bad_settings_are_clear_errors() {
    for (flag, says) in [
        ("--depth=0", "depth 0"),
        ("--iterations=0", "0 iterations"),
        ("--mdp=grid", "grid"),
        ("--estimator=td", "td"),
        ("--weak-p=2", "p 2"),
    ] {
        let o = bin().args(["theory", "api", flag]).output().unwrap();
        assert!(!o.status.success());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}
