//! Lockstep batched parsing writes what parsing each expression alone writes: `parse --batch`
//! of any size, and `bench parse`, which checks its batched path against the per-expression
//! one, for seq2seq (unlabelled and labelled), MLP and an ensemble of tiny models trained here
//! on the shipped synthetic set (expressions of 2 to 20-odd symbols).

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
}

fn ok(o: &std::process::Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A model trained for one iteration with this config (a small recognizer besides).
fn train(dir: &Path, name: &str, config: &str) -> PathBuf {
    let cfg = dir.join(format!("{name}.toml"));
    std::fs::write(
        &cfg,
        format!("{config}\n[recognizer]\nhidden = [32]\nepochs = 3\nfolds = 2\n"),
    )
    .unwrap();
    let model = dir.join(format!("{name}.model"));
    ok(&bin()
        .args(["train", "--iterations", "1", "--episodes", "8", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap());
    model
}

/// `parse` of every synthetic expression in lockstep batches of `batch`: the CoNLL-U text.
fn parse(dir: &Path, models: &[&Path], batch: &str) -> String {
    let out = dir.join(format!("parsed-{batch}.conllu"));
    let mut cmd = bin();
    cmd.arg("parse");
    for m in models {
        cmd.arg("--model").arg(m);
    }
    ok(&cmd
        .args(["synthetic", "--batch", batch, "--out"])
        .arg(&out)
        .output()
        .unwrap());
    std::fs::read_to_string(&out).unwrap()
}

#[test]
fn batched_parses_are_the_per_expression_ones() {
    let dir = std::env::temp_dir().join(format!("aggrevated-batched-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let s2s = train(&dir, "s2s", "[policy]\nkind = \"seq2seq\"\nhidden = 8");
    let labelled = train(
        &dir,
        "labelled",
        "[policy]\nkind = \"seq2seq\"\nhidden = 8\n[parsing.features]\nlabels = true",
    );
    let mlp = train(&dir, "mlp", "[policy]\nkind = \"mlp\"\nhidden = [16]");
    let ensemble = [s2s.as_path(), mlp.as_path()];
    let runs: [&[&Path]; 4] = [&[&s2s], &[&labelled], &[&mlp], &ensemble];
    for models in runs {
        let what = models
            .iter()
            .map(|m| m.file_name().unwrap().to_string_lossy())
            .collect::<Vec<_>>()
            .join(" + ");
        // Each expression alone, batches of similar lengths, and one batch of all 400, where
        // expressions of 2 symbols finish long before those of 20.
        let alone = parse(&dir, models, "1");
        assert_eq!(alone.matches("# sent_id").count(), 400, "{what}");
        for batch in ["7", "64", "100000"] {
            assert!(parse(&dir, models, batch) == alone, "{what}: batch {batch}");
        }
        // The benchmark's own check: batched recognition and decoding against each expression
        // recognized and decoded alone.
        let mut cmd = bin();
        cmd.args(["bench", "parse", "--data", "synthetic", "--repeats", "1"]);
        for m in models {
            cmd.arg("--model").arg(m);
        }
        let v: serde_json::Value = serde_json::from_str(&ok(&cmd
            .args(["--batch", "16", "--json"])
            .output()
            .unwrap()))
        .unwrap();
        assert_eq!(v["identical"], true, "{what}: {v}");
        assert_eq!(v["expressions"], 400, "{what}");
        assert_eq!(v["symbols"], 4763, "{what}");
        for k in ["symbols_per_second", "symbols_per_second_single", "seconds"] {
            assert!(v[k].as_f64().unwrap() > 0.0, "{what}: {k} in {v}");
        }
        for k in ["load", "recognise", "decode", "write"] {
            assert!(
                v["phases"][k].as_f64().is_some(),
                "{what}: phase {k} in {v}"
            );
        }
    }
    // Labels are written: the labelled parser's DEPREL is not `_`.
    let text = parse(&dir, &[&labelled], "64");
    assert!(text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
        .any(|l| l.split('\t').nth(7) != Some("_")));
    std::fs::remove_dir_all(&dir).unwrap();
}
