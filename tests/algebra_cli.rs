//! The `aggrevated data` commands (and the algebra benchmarks) on the committed synthetic set and a
//! small generated one.

use std::process::Command;

fn run(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "aggrevated {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn stats_export_show_synth() {
    let json: serde_json::Value =
        serde_json::from_str(&run(&["data", "stats", "synthetic", "--json"])).unwrap();
    assert_eq!(json["expressions"], 400);
    assert_eq!(json["projective"], 400);
    assert_eq!(json["classes"], 37);
    let s = &json["splits"];
    assert_eq!(
        s["train"].as_u64().unwrap()
            + s["validation"].as_u64().unwrap()
            + s["test"].as_u64().unwrap(),
        400
    );
    assert!(json["symbols"].as_u64().unwrap() > 400 * 4);

    let tmp = std::env::temp_dir().join(format!("aggrevated-cli-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let conllu = tmp.join("s.conllu");
    run(&[
        "data",
        "export",
        "synthetic",
        "--out",
        conllu.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&conllu).unwrap();
    let blocks: Vec<&str> = text
        .split("\n\n")
        .filter(|b| !b.trim().is_empty())
        .collect();
    assert_eq!(blocks.len(), 400);
    assert!(blocks[0].starts_with("# sent_id = synthetic/eq0001\n"));
    for b in &blocks {
        let rows: Vec<Vec<&str>> = b
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(|l| l.split('\t').collect())
            .collect();
        assert!(rows.iter().all(|r| r.len() == 10));
        assert_eq!(
            rows.iter()
                .filter(|r| r[6] == "0" && r[7] == "ROOT")
                .count(),
            1
        );
    }

    let png = tmp.join("eq.png");
    run(&[
        "data",
        "show",
        "synthetic",
        "synthetic/eq0002",
        "--out",
        png.to_str().unwrap(),
    ]);
    let img = image::open(&png).unwrap();
    assert!(img.width() > 200 && img.height() > 100);

    let out = tmp.join("small");
    let msg = run(&[
        "data",
        "synth",
        "--equations",
        "12",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(msg.contains("12 expressions"), "{msg}");
    let again = tmp.join("small2");
    let msg2 = run(&[
        "data",
        "synth",
        "--equations",
        "12",
        "--seed",
        "3",
        "--out",
        again.to_str().unwrap(),
    ]);
    let sha = |m: &str| m.rsplit("sha256 ").next().unwrap().trim().to_string();
    assert_eq!(sha(&msg), sha(&msg2));
    let json: serde_json::Value =
        serde_json::from_str(&run(&["data", "stats", out.to_str().unwrap(), "--json"])).unwrap();
    assert_eq!(json["expressions"], 12);

    let bad = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args([
            "data",
            "show",
            "synthetic",
            "synthetic/nope",
            "--out",
            png.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no expression \"synthetic/nope\""));
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn stats_recognizer_reads_a_config_and_an_extra_pool() {
    let tmp = std::env::temp_dir().join(format!("aggrevated-cli-rec-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let cfg = tmp.join("rec.toml");
    std::fs::write(&cfg, "[recognizer]\nhidden = [16]\nepochs = 2\n").unwrap();
    let stats = |extra: &[&str]| -> serde_json::Value {
        let mut args = vec!["data", "stats", "synthetic", "--json", "--recognizer"];
        args.extend(["--config", cfg.to_str().unwrap()]);
        args.extend(extra);
        let json: serde_json::Value = serde_json::from_str(&run(&args)).unwrap();
        json["recognizer"].clone()
    };
    let plain = stats(&[]);
    assert!(plain["validation"].as_f64().unwrap() > 0.0);
    // A pool holding only the dataset's own expressions lends nothing.
    let lent = stats(&["--extra-data", "synthetic"]);
    for k in ["validation", "test", "confusions"] {
        assert_eq!(plain[k], lent[k], "{k}");
    }
    // Fails with a message on stderr.
    let stats_error = |flag: &str, value: &std::path::Path| -> String {
        let out = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
            .args(["data", "stats", "synthetic", "--recognizer", flag])
            .arg(value)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = stats_error("--extra-data", &tmp.join("no-such-pool"));
    assert!(
        err.contains("extra_data") && err.contains("no-such-pool"),
        "{err}"
    );
    std::fs::write(&cfg, "[recognizer]\nepochs = 2\nwidth = 3\n").unwrap();
    let err = stats_error("--config", &cfg);
    assert!(
        err.contains("rec.toml:3:") && err.contains("width"),
        "{err}"
    );
    std::fs::remove_dir_all(&tmp).ok();
}

/// The algebra benchmarks behind `bench`: timings per symbol and per dataset, and the three
/// recognition baselines, which on the shipped set are far above chance (37 classes) and
/// ordered as the methods' strength.
#[test]
fn bench_algebra_and_baselines() {
    let t = run(&["bench", "algebra", "data/synthetic", "--repeats", "1"]);
    assert!(
        t.contains("symbols: render") && t.contains("load data/synthetic"),
        "{t}"
    );
    let b = run(&["bench", "baselines"]);
    let acc = |name: &str| -> f64 {
        let at = b.find(name).unwrap_or_else(|| panic!("{name} in {b}")) + name.len() + 1;
        b[at..]
            .split([',', '\n'])
            .next()
            .unwrap()
            .trim()
            .parse()
            .unwrap()
    };
    let (c, nn, lr) = (
        acc("nearest centroid"),
        acc("1-NN"),
        acc("logistic regression"),
    );
    assert!(c > 0.5 && c < nn && nn <= lr && lr <= 1.0, "{b}");
    let e = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .args(["bench", "baselines", "no/such/dataset"])
        .output()
        .unwrap();
    assert!(!e.status.success());
}

/// A failing standard output (a full disk) is an error with a non-zero exit, not a panic: the
/// commands print through one writer that returns the failure.
#[test]
fn a_full_stdout_is_an_error_not_a_panic() {
    let Ok(full) = std::fs::OpenOptions::new().write(true).open("/dev/full") else {
        println!("skipped: no /dev/full on this system");
        return;
    };
    for args in [
        &["data", "stats", "synthetic", "--json"][..],
        &["oracle-check", "data/sample.conllu"][..],
        &["train", "--print-config"][..],
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_aggrevated"))
            .args(args)
            .stdout(full.try_clone().unwrap())
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains("error: standard output:") && !err.contains("panicked"),
            "{err}"
        );
    }
}
