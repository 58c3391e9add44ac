//! `aggrevated report figure2` on a small synthetic folder of control runs: the curves (mean,
//! std, episodes = iteration × K), the table's numbers against the expert's and the paper's
//! claims, the PNG, and every malformed input as an error naming its file (and line).

use aggrevated::report::figure2::{curves, runs, write_figure2};
use std::path::{Path, PathBuf};
use std::process::Command;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aggrevated-fig2-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One run as `scripts/figure2.sh` saves it: validation returns per iteration (the test return
/// is the validation one minus 1), the policy kept at the best validation.
struct Fake<'a> {
    env: &'a str,
    algo: &'a str,
    seed: u64,
    k: usize,
    validation: &'a [f64],
    expert: f64,
    distance: Option<(f64, f64)>,
}

impl Fake<'_> {
    fn dir(&self, root: &Path) -> PathBuf {
        root.join(self.env)
            .join(self.algo)
            .join(format!("seed{}", self.seed))
    }

    fn write(&self, root: &Path) -> PathBuf {
        let dir = self.dir(root);
        std::fs::create_dir_all(&dir).unwrap();
        let mut csv = String::from(
            "iteration,alpha,train_cost,loss,grad_norm,kl,validation,test,seconds,skipped\n",
        );
        for (i, v) in self.validation.iter().enumerate() {
            csv.push_str(&format!("{i},,,,,,{v},{},0.5,\n", v - 1.0));
        }
        std::fs::write(dir.join("run.csv"), csv).unwrap();
        let best = (0..self.validation.len()).fold(0, |b, i| {
            if self.validation[i] > self.validation[b] {
                i
            } else {
                b
            }
        });
        let distance = self.distance.map_or("null".to_string(), |(d, e)| {
            format!("{{\"expert_test\":{e},\"test\":{d}}}")
        });
        let json = format!(
            "{{\"algo\":\"{}\",\"best_iteration\":{best},\"config\":{{\"algo\":{{\"episodes\":{},\"name\":\"{}\"}},\"seed\":{}}},\"distance\":{distance},\"env\":\"{}\",\"expert_return\":{{\"test\":{},\"validation\":{}}},\"horizon\":100,\"iterations\":{},\"policy\":\"mlp\",\"return\":{{\"test\":{},\"train\":0.0,\"validation\":{}}},\"seconds\":2.0}}\n",
            self.algo,
            self.k,
            self.algo,
            self.seed,
            self.env,
            self.expert,
            self.expert,
            self.validation.len() - 1,
            self.validation[best] - 1.0,
            self.validation[best]
        );
        std::fs::write(dir.join("run.json"), json).unwrap();
        dir
    }
}

/// CartPole (expert.json, four learners, two seeds each) and Hopper (no expert.json, distances).
fn synthetic(root: &Path) {
    let cp = |algo, seed, validation| Fake {
        env: "CartPole-v1",
        algo,
        seed,
        k: 10,
        validation,
        expert: 400.0,
        distance: None,
    };
    cp("aggrevated", 1, &[20.0, 300.0, 420.0, 500.0]).write(root);
    cp("aggrevated", 2, &[22.0, 200.0, 380.0, 480.0]).write(root);
    cp("aggrevated-natural", 1, &[20.0, 380.0, 500.0, 500.0]).write(root);
    cp("rl", 1, &[20.0, 25.0, 30.0, 40.0]).write(root);
    cp("rl", 2, &[22.0, 24.0, 28.0, 45.0]).write(root);
    cp("tnpg", 1, &[20.0, 30.0, 60.0, 90.0]).write(root);
    std::fs::write(
        root.join("CartPole-v1/expert.json"),
        "{\"env\":\"CartPole-v1\",\"expert_return_test\":400.0}\n",
    )
    .unwrap();
    let hop = |algo, seed, validation, d| Fake {
        env: "Hopper",
        algo,
        seed,
        k: 5,
        validation,
        expert: 300.0,
        distance: Some((d, 1.5)),
    };
    hop("aggrevated", 1, &[100.0, 250.0, 290.0], 1.25).write(root);
    hop("tnpg", 1, &[100.0, 120.0, 150.0], 0.5).write(root);
}

fn find<'a>(envs: &'a [curves::EnvCurves], env: &str, algo: &str) -> &'a curves::AlgoCurve {
    envs.iter()
        .find(|e| e.env == env)
        .unwrap()
        .curves
        .iter()
        .find(|c| c.algo.name() == algo)
        .unwrap()
}

#[test]
fn curves_and_summaries_by_hand() {
    let root = temp_dir("curves");
    synthetic(&root);
    let found = runs::discover(&root).unwrap();
    assert_eq!(
        found.iter().map(|e| e.env.as_str()).collect::<Vec<_>>(),
        ["CartPole-v1", "Hopper"],
        "the paper's order"
    );
    assert_eq!(found[0].expert_source, root.join("CartPole-v1/expert.json"));
    let envs: Vec<_> = found
        .iter()
        .map(|e| curves::env_curves(e).unwrap())
        .collect();
    let order: Vec<&str> = envs[0].curves.iter().map(|c| c.algo.name()).collect();
    assert_eq!(order, ["aggrevated", "aggrevated-natural", "rl", "tnpg"]);
    let a = find(&envs, "CartPole-v1", "aggrevated");
    assert_eq!(a.seeds, [1, 2]);
    let eps: Vec<usize> = a.points.iter().map(|p| p.episodes).collect();
    assert_eq!(eps, [0, 10, 20, 30], "episodes = iteration × K");
    let p = a.points[1];
    assert_eq!((p.mean, p.n, p.min, p.max), (250.0, 2, 200.0, 300.0));
    assert!((p.std - 50.0 * 2f64.sqrt()).abs() < 1e-12, "sample std");
    let m = &a.summary;
    assert_eq!(m.final_test, (489.0, 10.0 * 2f64.sqrt()));
    assert_eq!(m.best, (30, 490.0, Some(489.0)));
    assert_eq!(m.kept_test.0, 489.0);
    // Within 10% of 400: 360, first reached by the mean curve (250, 400) at iteration 2.
    assert_eq!(m.episodes_to_expert, Some(20));
    assert_eq!(
        find(&envs, "CartPole-v1", "rl").summary.episodes_to_expert,
        None
    );
    let h = find(&envs, "Hopper", "aggrevated");
    assert_eq!(h.summary.distance, Some(1.25));
    assert_eq!(envs[1].expert_distance, Some(1.5));
    assert_eq!(
        envs[1].expert_test, 300.0,
        "read from run.json without expert.json"
    );
    assert_eq!(curves::relative_to_expert(500.0, 400.0), Some(0.25));
    assert_eq!(
        curves::relative_to_expert(-68.0, -72.0).map(|r| r > 0.0),
        Some(true)
    );
}

#[test]
fn report_figure2_writes_png_csv_and_table() {
    let root = temp_dir("cli");
    synthetic(&root);
    let out = root.join("out");
    let o = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args(["report", "figure2", "--wall-seconds", "90", "--runs"])
        .arg(&root)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("8 runs, 2 environments -> "));
    let csv = std::fs::read_to_string(out.join("figure2.csv")).unwrap();
    assert!(csv.starts_with("env,algo,episodes,mean,std,n,iteration,min,max\n"));
    assert!(
        csv.contains("\nCartPole-v1,rl,30,42.5,3.5355339059327378,2,3,40,45\n"),
        "{csv}"
    );
    assert!(csv.contains("\nHopper,tnpg,5,120,0,1,1,120,120\n"), "{csv}");
    let md = std::fs::read_to_string(out.join("figure2.md")).unwrap();
    for want in [
        "## CartPole-v1",
        "Expert: test return 400.0, H = 100.",
        "| AggreVaTeD (regular) | 10 | 1–2 | 489.0 ± 14.1 | 490.0 (30) | 489.0 | 489.0 ± 14.1 | +22.2% | 20 | 2.0 |",
        "| REINFORCE | 10 | 1–2 |",
        "| TNPG | 10 | 1 |",
        "not in 30",
        "Paper: AggreVaTeD beats the expert by 25% (+25.0%)",
        "AggreVaTeD within reach of the expert after 10 episodes, the RL baselines never: holds.",
        "## Hopper",
        "distance 1.50 m",
        "| distance (m) |",
        "| AggreVaTeD (regular) | 5 | 1 | 289.0 ± 0.0 | 290.0 (10) | 289.0 | 289.0 ± 0.0 | -3.7% | 10 | 1.25 | 2.0 |",
        "Paper: AggreVaTeD reaches 97% of the expert (-3.0%)",
        "Wall time of the experiment script: 90 s (1.5 min).",
    ] {
        assert!(md.contains(want), "missing {want:?} in\n{md}");
    }
    let png = image::open(out.join("figure2.png")).unwrap();
    assert_eq!((png.width(), png.height()), (2 * 680, 500));
    // Not blank: the curves' colours are there.
    let rgb = png.to_rgb8();
    assert!(
        rgb.pixels().any(|p| p.0 == [31, 119, 180]),
        "AggreVaTeD's blue"
    );
    assert!(
        rgb.pixels().any(|p| p.0 == [148, 103, 189]),
        "TNPG's purple"
    );
}

fn error_of(root: &Path) -> String {
    match write_figure2(root, &root.join("out"), None) {
        Ok(_) => panic!("{} read without error", root.display()),
        Err(e) => e.to_string(),
    }
}

fn expect(name: &str, break_it: impl Fn(&Path), want: &[&str]) {
    let root = temp_dir(name);
    synthetic(&root);
    break_it(&root);
    let e = error_of(&root);
    for w in want {
        let w = w.replace("ROOT", &root.display().to_string());
        assert!(e.contains(&w), "{name}: {e:?} lacks {w:?}");
    }
}

#[test]
fn malformed_inputs_name_their_file() {
    let rl1 = |r: &Path| r.join("CartPole-v1/rl/seed1");
    expect(
        "missing-json",
        |r| std::fs::remove_file(rl1(r).join("run.json")).unwrap(),
        &["ROOT/CartPole-v1/rl/seed1/run.json: missing"],
    );
    expect(
        "missing-csv",
        |r| std::fs::remove_file(rl1(r).join("run.csv")).unwrap(),
        &["ROOT/CartPole-v1/rl/seed1/run.csv: missing"],
    );
    expect(
        "csv-line",
        |r| {
            let p = rl1(r).join("run.csv");
            let t = std::fs::read_to_string(&p)
                .unwrap()
                .replace("\n2,,,,,,30,", "\n2,,,,,,nan,");
            std::fs::write(p, t).unwrap();
        },
        &["ROOT/CartPole-v1/rl/seed1/run.csv:4: validation \"nan\" is not a finite return"],
    );
    expect(
        "csv-iteration",
        |r| {
            let p = rl1(r).join("run.csv");
            let t = std::fs::read_to_string(&p)
                .unwrap()
                .replace("\n2,,", "\n5,,");
            std::fs::write(p, t).unwrap();
        },
        &["run.csv:4: iteration 5, expected 2"],
    );
    expect(
        "csv-fields",
        |r| std::fs::write(rl1(r).join("run.csv"), "iteration,validation,test\n0,1\n").unwrap(),
        &["run.csv:2: 2 fields, expected 3"],
    );
    expect(
        "csv-header",
        |r| std::fs::write(rl1(r).join("run.csv"), "iteration,uas\n0,1\n").unwrap(),
        &["run.csv:1: no column \"validation\""],
    );
    expect(
        "json-syntax",
        |r| std::fs::write(rl1(r).join("run.json"), "{\"algo\":\n").unwrap(),
        &["ROOT/CartPole-v1/rl/seed1/run.json:2: not a `train --env --json` line"],
    );
    let edit_json = |from: &'static str, to: &'static str| {
        move |r: &Path| {
            let p = rl1(r).join("run.json");
            let t = std::fs::read_to_string(&p).unwrap();
            assert!(t.contains(from), "{t}");
            std::fs::write(p, t.replace(from, to)).unwrap();
        }
    };
    expect(
        "json-key",
        edit_json("\"episodes\":10", "\"k\":10"),
        &["run.json:1: config.algo.episodes: missing or not a whole number"],
    );
    expect(
        "json-algo",
        edit_json("\"algo\":\"rl\"", "\"algo\":\"tnpg\""),
        &["run.json:1: algo is \"tnpg\" but the folder says \"rl\""],
    );
    expect(
        "json-env",
        edit_json("\"env\":\"CartPole-v1\"", "\"env\":\"Acrobot-v1\""),
        &["env is \"Acrobot-v1\" but the folder says \"CartPole-v1\""],
    );
    expect(
        "json-seed",
        edit_json("\"seed\":1", "\"seed\":7"),
        &["config.seed is 7 but the folder says seed1"],
    );
    expect(
        "json-other-run",
        edit_json("\"return\":{\"test\":39", "\"return\":{\"test\":12"),
        &["run.json:1: return validation", "not the same run"],
    );
    expect(
        "k-differs",
        edit_json("\"episodes\":10", "\"episodes\":50"),
        &["config.algo.episodes is", "the seeds of one curve share K"],
    );
    expect(
        "expert-differs",
        edit_json(
            "\"expert_return\":{\"test\":400",
            "\"expert_return\":{\"test\":401",
        ),
        &["run.json:1: expert_return.test 401 differs from 400 in ROOT/CartPole-v1/expert.json"],
    );
    expect(
        "expert-file",
        |r| {
            std::fs::write(
                r.join("CartPole-v1/expert.json"),
                "{\"env\":\"CartPole-v1\"}",
            )
            .unwrap()
        },
        &["ROOT/CartPole-v1/expert.json:1: expert_return_test: missing"],
    );
    expect(
        "seed-folder",
        |r| std::fs::create_dir_all(r.join("CartPole-v1/rl/s3")).unwrap(),
        &["ROOT/CartPole-v1/rl/s3: not a seed's folder (expected seed<N>)"],
    );
    expect(
        "algo-folder",
        |r| std::fs::create_dir_all(r.join("CartPole-v1/reinforce/seed1")).unwrap(),
        &["ROOT/CartPole-v1/reinforce: not an algorithm's folder"],
    );
    let empty = temp_dir("empty");
    assert!(error_of(&empty).contains("no control runs"));
    let missing = empty.join("absent");
    assert!(error_of(&missing).contains("absent"));
}

#[test]
fn cli_errors_exit_1_without_panic() {
    let root = temp_dir("cli-errors");
    synthetic(&root);
    std::fs::remove_file(root.join("Hopper/tnpg/seed1/run.json")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args(["report", "figure2", "--runs"])
        .arg(&root)
        .arg("--out")
        .arg(root.join("out"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("Hopper/tnpg/seed1/run.json: missing"), "{err}");
    // `report` alone still needs --runs, and `report --runs` with a subcommand is refused.
    let o = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .arg("report")
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("--runs"));
}
