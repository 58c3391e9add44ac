//! `aggrevated report` on the logs and summaries of real (tiny) `train` runs, and its errors.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("aggrevated-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One small MLP run saved as the script saves it: `stem.csv` by `train`, `stem.json` its stdout.
fn train(dir: &Path, algo: &str, seed: u64) {
    let config = dir.join("small.toml");
    std::fs::write(&config, "[policy]\nkind = \"mlp\"\nhidden = [16]\n[recognizer]\nhidden = [32]\nepochs = 5\nfolds = 3\n").unwrap();
    let stem = format!("{algo}-mlp-geometry+posterior-s{seed}");
    let o = bin()
        .args([
            "train",
            "--algo",
            algo,
            "--policy",
            "mlp",
            "--iterations",
            "2",
        ])
        .args(["--episodes", "8", "--seed", &seed.to_string(), "--json"])
        .arg("--config")
        .arg(&config)
        .arg("--out")
        .arg(dir.join(format!("{stem}.model")))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    std::fs::write(dir.join(format!("{stem}.json")), &o.stdout).unwrap();
}

#[test]
fn report_reads_what_train_writes() {
    let dir = temp_dir("report-cli");
    let runs = dir.join("runs/synthetic");
    std::fs::create_dir_all(&runs).unwrap();
    train(&runs, "aggrevated", 1);
    train(&runs, "aggrevated", 2);
    train(&runs, "aggrevated-natural", 1);
    let out = dir.join("results");
    let o = bin()
        .args([
            "report",
            "--figure-policy",
            "mlp",
            "--wall-seconds",
            "12",
            "--runs",
        ])
        .arg(dir.join("runs"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.starts_with("3 runs, 2 rows -> "), "{stdout}");
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.contains("## synthetic"), "{md}");
    assert!(
        md.contains("| AggreVaTeD (regular) | mlp | recognizer posterior + geometry |"),
        "{md}"
    );
    assert!(md.contains("| 0.851 |") && md.contains("| 0.800 |"), "{md}");
    assert!(md.contains("| 1, 2 | 2 |"), "seeds and iterations: {md}");
    assert!(md.contains("12 s (0.2 min)"), "{md}");
    // What the runs were set to beyond the defaults, from their summaries' configs.
    assert!(
        md.contains("Every row: algo.episodes = 8, policy.hidden = [16], recognizer.epochs = 5, recognizer.folds = 3, recognizer.hidden = [32]; rows not listed, nothing more."),
        "{md}"
    );
    let png = std::fs::read(out.join("figure3.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
        "{} bytes",
        png.len()
    );
    let fig = std::fs::read_to_string(out.join("figure3.csv")).unwrap();
    assert_eq!(fig.lines().count(), 1 + 2 * 3, "{fig}");

    // The test UAS in the table is that of the summary (the policy chosen on validation).
    let s: serde_json::Value = serde_json::from_slice(
        &std::fs::read(runs.join("aggrevated-natural-mlp-geometry+posterior-s1.json")).unwrap(),
    )
    .unwrap();
    let table = std::fs::read_to_string(out.join("table1.csv")).unwrap();
    let row = table
        .lines()
        .find(|l| l.starts_with("synthetic,aggrevated-natural,"))
        .unwrap();
    let test: f64 = row.split(',').nth(6).unwrap().parse().unwrap();
    assert_eq!(test, s["uas"]["test"].as_f64().unwrap());

    // A summary whose recorded inputs disagree with its file name is refused.
    let lie = runs.join("aggrevated-natural-mlp-paper-s1");
    std::fs::copy(
        runs.join("aggrevated-natural-mlp-geometry+posterior-s1.csv"),
        lie.with_extension("csv"),
    )
    .unwrap();
    std::fs::copy(
        runs.join("aggrevated-natural-mlp-geometry+posterior-s1.json"),
        lie.with_extension("json"),
    )
    .unwrap();
    let o = bin()
        .args(["report", "--runs"])
        .arg(dir.join("runs"))
        .arg("--out")
        .arg(dir.join("results2"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("but the file name says \"paper\""), "{err}");
}

#[test]
fn bad_input_exits_1_naming_file_and_line() {
    let dir = temp_dir("report-cli-bad");
    let d = dir.join("d");
    std::fs::create_dir_all(&d).unwrap();
    let header = "iteration,alpha,train_cost,loss,grad_norm,kl,validation,test,seconds,skipped\n";
    let csv = d.join("sl-seq2seq-geometry-s1.csv");
    std::fs::write(
        &csv,
        format!("{header}0,,,,,,0.2,0.1,0.1,\n1,1.0,2.0,1.0,0.5,,oops,0.2,0.3,\n"),
    )
    .unwrap();
    std::fs::write(d.join("sl-seq2seq-geometry-s1.json"), "{}").unwrap();
    let o = bin()
        .arg("report")
        .arg("--runs")
        .arg(&dir)
        .arg("--out")
        .arg(dir.join("o"))
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.starts_with(&format!("error: {}:3: column validation", csv.display())),
        "{err}"
    );

    let o = bin()
        .args(["report", "--figure-policy", "cnn", "--runs"])
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--figure-policy \"cnn\""));
}
