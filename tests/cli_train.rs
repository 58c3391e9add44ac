//! `train` and `eval --model` end to end on the shipped synthetic dataset (a few iterations).

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
}

fn ok(o: &std::process::Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null)
}

/// `eval --json` of these models together (or of one alone) on the synthetic test split.
fn eval_ensemble(models: &[&Path]) -> serde_json::Value {
    let mut cmd = bin();
    cmd.arg("eval");
    for m in models {
        cmd.arg("--model").arg(m);
    }
    ok(&cmd
        .args(["--data", "synthetic", "--json"])
        .output()
        .unwrap())
}

/// `parse --model` of the synthetic test split, scored by `eval --gold` against the exported
/// gold trees of that split: the eval JSON.
fn parse_test_split_and_score(dir: &Path, model: &Path) -> serde_json::Value {
    let pred = dir.join("pred.conllu");
    ok(&bin()
        .args(["parse", "--model"])
        .arg(model)
        .args(["synthetic", "--split", "test", "--out"])
        .arg(&pred)
        .output()
        .unwrap());
    let gold = dir.join("gold.conllu");
    ok(&bin()
        .args(["data", "export", "synthetic", "--out"])
        .arg(&gold)
        .output()
        .unwrap());
    let test_gold: String = std::fs::read_to_string(&gold)
        .unwrap()
        .split_inclusive("\n\n")
        .filter(|s| s.contains("# split = test"))
        .collect();
    std::fs::write(&gold, test_gold).unwrap();
    ok(&bin()
        .args(["eval", "--gold"])
        .arg(&gold)
        .arg("--pred")
        .arg(&pred)
        .arg("--json")
        .output()
        .unwrap())
}

#[test]
fn train_then_eval_the_model() {
    let dir = std::env::temp_dir().join(format!("aggrevated-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.model");
    let o = bin()
        .args([
            "train",
            "--algo",
            "aggrevated",
            "--policy",
            "mlp",
            "--iterations",
            "2",
            "--episodes",
            "8",
            "--json",
            "--out",
        ])
        .arg(&model)
        .args(["--config"])
        .arg({
            let p = dir.join("small.toml");
            std::fs::write(&p, "[policy]\nkind = \"mlp\"\nhidden = [16]\n[recognizer]\nhidden = [32]\nepochs = 5\nfolds = 3\n").unwrap();
            p
        })
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for k in ["algo", "policy", "iterations", "best_iteration", "seconds"] {
        assert!(!v[k].is_null(), "{k} missing in {v}");
    }
    assert_eq!(v["policy"], "mlp");
    let test_uas = v["uas"]["test"].as_f64().unwrap();
    assert!(model.exists() && dir.join("m.csv").exists() && dir.join("m.ckpt").exists());
    let log = std::fs::read_to_string(dir.join("m.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 3, "header and iterations 0..=2");

    // The saved model reproduces the test UAS of training.
    let e = eval_ensemble(&[model.as_path()]);
    assert_eq!(e["uas"].as_f64().unwrap(), test_uas);
    // A beam of width 1 is the greedy decoding; a wider one parses every symbol too.
    let beam = |k: &str| {
        ok(&bin()
            .args(["eval", "--model"])
            .arg(&model)
            .args(["--data", "synthetic", "--json", "--beam", k])
            .output()
            .unwrap())
    };
    assert_eq!(beam("1")["uas"], e["uas"]);
    let wide = beam("4");
    assert_eq!(
        (wide["beam"].as_u64(), wide["symbols"].clone()),
        (Some(4), e["symbols"].clone())
    );
    let o = bin()
        .args(["eval", "--model"])
        .arg(&model)
        .args(["--data", "synthetic", "--beam", "0"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert_eq!(e["expressions"], 40);
    let per_class = e["per_class"].as_object().unwrap();
    let n: u64 = per_class
        .values()
        .map(|c| c["symbols"].as_u64().unwrap())
        .sum();
    assert_eq!(
        n,
        e["symbols"].as_u64().unwrap(),
        "every symbol is in one class"
    );
    // Per expression, in split order: the counts add up to the UAS.
    let per = e["per_expression"].as_array().unwrap();
    assert_eq!(per.len(), 40);
    let ds = aggrevated::algebra::dataset::Dataset::open("synthetic").unwrap();
    let test_ids: Vec<&str> = ds
        .split(aggrevated::algebra::dataset::Split::Test)
        .map(|x| x.id.as_str())
        .collect();
    let ids: Vec<&str> = per.iter().map(|x| x["id"].as_str().unwrap()).collect();
    assert_eq!(ids, test_ids);
    let (right, all) = per.iter().fold((0, 0), |(r, a), x| {
        (
            r + x["correct"].as_u64().unwrap(),
            a + x["symbols"].as_u64().unwrap(),
        )
    });
    assert_eq!(all, n);
    assert_eq!(right as f64 / all as f64, test_uas);
    // Per gold relation, and split by whether the recognizer was right: every symbol once,
    // and the correct heads add up to the UAS.
    let heads_of = |parts: Vec<&serde_json::Value>| {
        parts.iter().fold((0.0, 0), |(r, a), c| {
            let s = c["symbols"].as_u64().unwrap();
            (r + c["uas"].as_f64().unwrap() * s as f64, a + s)
        })
    };
    let relations = e["per_relation"].as_object().unwrap();
    assert!(relations.contains_key("juxt") && relations.contains_key("ROOT"));
    let (r, a) = heads_of(relations.values().collect());
    assert_eq!(a, n);
    assert!((r - right as f64).abs() < 1e-6, "{r} against {right}");
    let rec = &e["recognition"];
    let (r, a) = heads_of(vec![&rec["recognized"], &rec["misrecognized"]]);
    assert_eq!(a, n);
    assert!((r - right as f64).abs() < 1e-6, "{r} against {right}");

    // An ensemble of the model with itself decides as the model: the same UAS.
    let e = eval_ensemble(&[model.as_path(), model.as_path()]);
    assert_eq!(
        (e["uas"].as_f64().unwrap(), e["members"].as_u64()),
        (test_uas, Some(2))
    );

    // `parse` writes the test split as CoNLL-U; scored against the exported gold trees of the
    // same split it gives the UAS of `eval --model`.
    let p = parse_test_split_and_score(&dir, &model);
    assert_eq!(p["uas"].as_f64().unwrap(), test_uas);
    assert_eq!(p["sentences"], 40);
    // The symbols `eval` counts as recognized are those whose XPOS (the recognizer's class)
    // is their FORM (the gold class) in `parse`'s output.
    let agree = std::fs::read_to_string(dir.join("pred.conllu"))
        .unwrap()
        .lines()
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .filter(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            f[1] == f[4]
        })
        .count();
    assert_eq!(Some(agree as u64), rec["recognized"]["symbols"].as_u64());
    assert!(rec["misrecognized"]["symbols"].as_u64().unwrap() > 0);

    // Resuming a finished run with more iterations continues it.
    let o = bin()
        .args([
            "train",
            "--policy",
            "mlp",
            "--iterations",
            "3",
            "--episodes",
            "8",
            "--json",
            "--resume",
            "--out",
        ])
        .arg(&model)
        .arg("--config")
        .arg(dir.join("small.toml"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_to_string(dir.join("m.csv"))
            .unwrap()
            .lines()
            .count(),
        1 + 4
    );

    // Bad config: an unknown key is named with its line.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "iterations = 3\nlearning_rate = 0.1\n").unwrap();
    let o = bin()
        .args(["train", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.toml:2:") && err.contains("learning_rate"),
        "{err}"
    );
}

/// The bilstm policy (pointer observations) trains with the natural gradient, whose score
/// vectors come from the same backward pass, and its model file reproduces the run.
#[test]
fn bilstm_trains_with_the_natural_gradient_and_reproduces() {
    let dir = std::env::temp_dir().join(format!("aggrevated-bilstm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("b.model");
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        "[policy]\nkind = \"bilstm\"\nhidden = 8\n[recognizer]\nhidden = [32]\nepochs = 5\nfolds = 3\n",
    )
    .unwrap();
    let o = bin()
        .args([
            "train",
            "--algo",
            "aggrevated-natural",
            "--policy",
            "bilstm",
        ])
        .args(["--iterations", "2", "--episodes", "8", "--json", "--out"])
        .arg(&model)
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["policy"], "bilstm");
    let test_uas = v["uas"]["test"].as_f64().unwrap();
    let e = eval_ensemble(&[model.as_path()]);
    assert_eq!(e["uas"].as_f64().unwrap(), test_uas);
    let p = parse_test_split_and_score(&dir, &model);
    assert_eq!(p["uas"].as_f64().unwrap(), test_uas);
}

/// A labelled parser (config `[parsing.features] labels = true`) chooses relations too: `eval`
/// and `parse` reproduce its test UAS, and `parse` writes the relations it chose.
#[test]
fn a_labelled_parser_writes_its_relations() {
    let dir = std::env::temp_dir().join(format!("aggrevated-labelled-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("l.model");
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        "[policy]\nkind = \"seq2seq\"\nhidden = 8\n[parsing.features]\nlabels = true\n\
         [recognizer]\nhidden = [32]\nepochs = 5\nfolds = 3\n",
    )
    .unwrap();
    let o = bin()
        .args(["train", "--algo", "sl", "--policy", "seq2seq"])
        .args(["--iterations", "4", "--episodes", "8", "--json", "--out"])
        .arg(&model)
        .arg("--config")
        .arg(&cfg)
        .output()
        .unwrap();
    let v = ok(&o);
    assert_eq!(v["config"]["parsing"]["features"]["labels"], true, "{v}");
    let test_uas = v["uas"]["test"].as_f64().unwrap();
    assert_eq!(
        eval_ensemble(&[model.as_path()])["uas"].as_f64().unwrap(),
        test_uas
    );
    let p = parse_test_split_and_score(&dir, &model);
    assert_eq!(p["uas"].as_f64().unwrap(), test_uas);
    // Relations, not `_`: LAS is scored against the gold ones (and cannot pass UAS).
    let las = p["las"].as_f64().unwrap();
    assert!(las > 0.0 && las <= test_uas, "{p}");
    // The algebra relations have no subtypes and none is a UD content relation: whole
    // relations give the same LAS, and CLAS has no word to count.
    assert_eq!(
        (&p["relations"], &p["content_tokens"]),
        (&"universal".into(), &0.into())
    );
    let whole = ok(&bin()
        .args(["eval", "--json", "--whole-relations", "--gold"])
        .arg(dir.join("gold.conllu"))
        .arg("--pred")
        .arg(dir.join("pred.conllu"))
        .output()
        .unwrap());
    assert_eq!(whole["las"], p["las"]);
    let pred = std::fs::read_to_string(dir.join("pred.conllu")).unwrap();
    let relations: std::collections::BTreeSet<&str> = pred
        .lines()
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| l.split('\t').nth(7).unwrap())
        .collect();
    assert!(
        relations.contains("ROOT") && !relations.contains("_"),
        "{relations:?}"
    );
}

/// A parser that reads the class posteriors of its symbol recognizer stores the recognizer:
/// `eval --model` and `parse` reproduce the test UAS of training from HoG alone.
#[test]
fn posterior_appearance_model_carries_its_recognizer() {
    let dir = std::env::temp_dir().join(format!("aggrevated-post-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("small.toml");
    std::fs::write(
        &cfg,
        "[policy]\nkind = \"mlp\"\nhidden = [16]\n[recognizer]\nhidden = [32]\nepochs = 5\nfolds = 3\n",
    )
    .unwrap();
    let train = |appearance: &str, model: &std::path::Path| {
        bin()
            .args(["train", "--algo", "aggrevated", "--policy", "mlp"])
            .args(["--iterations", "3", "--episodes", "8", "--json"])
            .args(["--appearance", appearance, "--config"])
            .arg(&cfg)
            .arg("--out")
            .arg(model)
            .output()
            .unwrap()
    };
    let model = dir.join("post.model");
    let v = ok(&train("posterior", &model));
    let test_uas = v["uas"]["test"].as_f64().unwrap();
    let e = eval_ensemble(&[model.as_path()]);
    assert_eq!(e["uas"].as_f64().unwrap(), test_uas);

    let p = parse_test_split_and_score(&dir, &model);
    assert_eq!(p["uas"].as_f64().unwrap(), test_uas);
    // XPOS is the class the parser's recognizer saw: its predictions on the split, in order.
    let xpos: Vec<String> = std::fs::read_to_string(dir.join("pred.conllu"))
        .unwrap()
        .lines()
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| l.split('\t').nth(4).unwrap().to_string())
        .collect();
    let ds = aggrevated::algebra::dataset::Dataset::open("synthetic").unwrap();
    let clf = aggrevated::algebra::experiment::ParsingModel::load(&model)
        .unwrap()
        .training
        .recognizer
        .unwrap();
    let (x, _) = aggrevated::algebra::recognize::split_rows(
        &ds,
        aggrevated::algebra::dataset::Split::Test,
        aggrevated::algebra::recognize::Columns::default(),
    )
    .unwrap();
    let predicted: Vec<String> = clf
        .predict(x.view())
        .unwrap()
        .into_iter()
        .map(|c| clf.classes[c].clone())
        .collect();
    assert_eq!(xpos, predicted);

    // A recognizer that reads the online pen features: `parse` hands them to it as training did.
    let ink_cfg = dir.join("ink.toml");
    std::fs::write(
        &ink_cfg,
        "[policy]\nkind = \"mlp\"\nhidden = [16]\n[recognizer]\nhidden = [32]\nepochs = 5\nfolds = 3\nink = true\nmembers = 2\n",
    )
    .unwrap();
    let ink_model = dir.join("ink.model");
    let v = ok(&bin()
        .args(["train", "--algo", "aggrevated", "--policy", "mlp"])
        .args(["--iterations", "3", "--episodes", "8", "--json", "--config"])
        .arg(&ink_cfg)
        .arg("--out")
        .arg(&ink_model)
        .output()
        .unwrap());
    let p = parse_test_split_and_score(&dir, &ink_model);
    assert_eq!(
        p["uas"].as_f64().unwrap(),
        v["uas"]["test"].as_f64().unwrap()
    );

    // The perfect-recognition diagnostic trains and evaluates, and refuses to parse.
    let gold_model = dir.join("gold.model");
    ok(&train("gold", &gold_model));
    // `parse` with these models must fail, writing nothing; returns its error output.
    let refused = |models: &[&Path]| {
        let mut cmd = bin();
        cmd.arg("parse");
        for m in models {
            cmd.arg("--model").arg(m);
        }
        let o = cmd
            .args(["synthetic", "--split", "test", "--out"])
            .arg(dir.join("never.conllu"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(!dir.join("never.conllu").exists());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    assert!(refused(&[gold_model.as_path()]).contains("gold symbol classes"));

    // Members that read the data differently (posteriors of a recognizer, gold classes) still
    // decide together on a dataset; with the gold member, the ensemble cannot parse either.
    let e = eval_ensemble(&[model.as_path(), gold_model.as_path()]);
    assert_eq!(e["members"], 2);
    assert!(e["uas"].as_f64().unwrap() > 0.0);
    assert!(refused(&[model.as_path(), gold_model.as_path()]).contains("gold symbol classes"));
}

#[test]
fn the_random_baseline_model_parses_at_random_as_its_run_did() {
    let dir = std::env::temp_dir().join(format!("aggrevated-random-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("random.model");
    let v = ok(&bin()
        .args([
            "train",
            "--algo",
            "random",
            "--policy",
            "mlp",
            "--appearance",
            "hog",
        ])
        .args(["--seed", "5", "--json", "--out"])
        .arg(&model)
        .output()
        .unwrap());
    let e = eval_ensemble(&[model.as_path()]);
    assert_eq!(
        e["uas"].as_f64().unwrap(),
        v["uas"]["test"].as_f64().unwrap()
    );
    // Uniform legal actions: far below any trained parser.
    assert!(e["uas"].as_f64().unwrap() < 0.5);
    // Random actions leave many tokens headless: what `parse` writes still has one root per
    // sentence, passes the validation `eval` applies, and scores as `eval --model` does.
    let p = parse_test_split_and_score(&dir, &model);
    assert_eq!(p["uas"], e["uas"]);
    let all = dir.join("all.conllu");
    ok(&bin()
        .args(["parse", "--model"])
        .arg(&model)
        .args(["synthetic", "--out"])
        .arg(&all)
        .output()
        .unwrap());
    let written = aggrevated::parsing::conllu::read_file(&all).unwrap();
    assert_eq!(written.len(), 400);
    aggrevated::parsing::eval::validate(&written, "all.conllu").unwrap();
    let o = bin()
        .args(["eval", "--model"])
        .arg(&model)
        .arg("--model")
        .arg(&model)
        .args(["--data", "synthetic"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("random baseline"));
    let o = bin()
        .args(["eval", "--model"])
        .arg(&model)
        .args(["--data", "synthetic", "--beam", "3"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no beam"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// How the command line resolves a config: a preset, `--set` over it, the flags over both
/// (`--print-config` shows the result and trains nothing); and what it refuses, with the place.
#[test]
fn the_command_line_resolves_presets_overrides_and_refusals() {
    let run = |args: &[&str]| bin().arg("train").args(args).output().unwrap();
    let preset = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/configs/table1/aggrevated-seq2seq.toml"
    );
    let o = run(&[
        "--config",
        preset,
        "--set",
        "algo.steps=2",
        "--set",
        "recognizer.extra_data=../pool",
        "--iterations",
        "7",
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let c: toml::Table = toml::from_str(&text).unwrap();
    assert_eq!(c["iterations"].as_integer(), Some(7));
    assert_eq!(c["algo"]["name"].as_str(), Some("aggrevated"));
    assert_eq!(c["algo"]["steps"].as_integer(), Some(2));
    assert_eq!(c["algo"]["lr_final"].as_float(), Some(0.1));
    assert_eq!(c["parsing"]["geometry_jitter"].as_float(), Some(0.3));
    assert_eq!(c["recognizer"]["extra_data"].as_str(), Some("../pool"));
    // A `[policy]` given only by `--set` takes `--policy`'s kind, or the default's.
    let policy_of = |args: &[&str]| {
        let o = run(args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let c: toml::Table = toml::from_str(&String::from_utf8(o.stdout).unwrap()).unwrap();
        c["policy"].clone()
    };
    let p = policy_of(&[
        "--policy",
        "mlp",
        "--set",
        "policy.hidden=[8]",
        "--print-config",
    ]);
    assert_eq!(p["kind"].as_str(), Some("mlp"));
    assert_eq!(p["hidden"].as_array().map(|a| a.len()), Some(1));
    let p = policy_of(&["--set", "policy.hidden=128", "--print-config"]);
    assert_eq!(
        (p["kind"].as_str(), p["hidden"].as_integer()),
        (Some("seq2seq"), Some(128))
    );
    let refused = |args: &[&str], want: &str| {
        let o = run(args);
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(!o.status.success() && e.contains(want), "{args:?}: {e}");
    };
    refused(
        &[
            "--policy",
            "mlp",
            "--set",
            "policy.hidden=0",
            "--print-config",
        ],
        "--set policy: invalid type: integer `0`, expected a sequence",
    );
    // The preset sets AggreVaTeD's own settings: another algorithm would silently drop them.
    refused(
        &["--config", preset, "--algo", "dagger", "--print-config"],
        "aggrevated-seq2seq.toml:16: algo: the section sets aggrevated's settings",
    );
    refused(
        &["--algo", "random", "--episodes", "5"],
        "the random baseline reads no episodes",
    );
    refused(
        &["--set", "algo.stepz=2", "--print-config"],
        "--set algo.stepz: unknown field",
    );
    refused(&["--checkpoint-every", "0"], "must be at least 1");
    // Sizes beyond any use are refused before allocating (a panic and an abort before).
    let huge = std::env::temp_dir().join(format!("aggrevated-huge-{}.toml", std::process::id()));
    std::fs::write(&huge, "[policy]\nkind = \"seq2seq\"\nhidden = 1000000000\n").unwrap();
    refused(
        &["--config", huge.to_str().unwrap()],
        "policy.hidden = 1000000000 is above the limit 4096",
    );
    std::fs::remove_file(&huge).unwrap();
    refused(
        &["--episodes", "1000000000000"],
        "episodes = 1000000000000 is above the limit 1000000",
    );
    refused(
        &["--set", "recognizer.members=100000000"],
        "members = 100000000 is above the limit 1000",
    );
    refused(
        &["--threads", "100000000"],
        "threads = 100000000 is above the limit 1024",
    );
}

/// `train --out` over a device, a FIFO or a directory is refused before training, and neither
/// the log nor the checkpoint is written beside it (`--out /dev/full` replaced the device node
/// and wrote `/dev/full.csv` and `/dev/full.ckpt`).
#[test]
fn train_refuses_an_out_that_is_not_a_regular_file_before_writing_anything() {
    let dir = std::env::temp_dir().join(format!("aggrevated-special-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = |name: &str| {
        let p = dir.join(name);
        assert!(Command::new("mkfifo").arg(&p).status().unwrap().success());
        p
    };
    let train = |out: &Path| {
        let o = bin()
            .args(["train", "--policy", "mlp", "--iterations", "1", "--out"])
            .arg(out)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let model = fifo("m.model");
    let e = train(&model);
    assert!(e.contains("m.model: is a FIFO"), "{e}");
    // The log's path is checked too, before the model or checkpoint exists.
    fifo("n.csv");
    let e = train(&dir.join("n.model"));
    assert!(e.contains("n.csv: is a FIFO"), "{e}");
    let mut left: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["m.model", "n.csv"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A value the config's validation refuses is named where it was given: the file, the key and
/// its line; the `--set` or the flag that gave it. Before, each said only `error: config: ...`.
#[test]
fn config_validation_errors_name_the_file_key_and_line() {
    let dir = std::env::temp_dir().join(format!("aggrevated-placed-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("lr.toml");
    std::fs::write(&bad, "iterations = 3\n\n[algo.adam]\nlr = -1\n").unwrap();
    let err = |extra: &[&str]| {
        let o = bin()
            .args(["train", "--config"])
            .arg(&bad)
            .args(extra)
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).into_owned()
    };
    let e = err(&[]);
    assert!(e.contains("lr.toml:4: algo.adam.lr: "), "{e}");
    assert!(
        e.contains("learning rate must be finite and > 0, got -1"),
        "{e}"
    );
    let e = err(&["--set", "algo.adam.lr=0"]);
    assert!(e.contains("--set algo.adam.lr: "), "{e}");
    assert!(!e.contains("lr.toml"), "{e}");
    let e = err(&["--set", "algo.adam.lr=0.1", "--threads", "100000"]);
    assert!(e.contains("--threads: threads: threads = 100000"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `train --json` on the synthetic set for 2 iterations from posteriors, its recognizer small
/// (4 epochs, 2 folds, hidden [32]) and set further by `sets`, the model written to `model`
/// (its folder created).
fn train_with_a_small_recognizer(model: &Path, sets: &[&str]) -> serde_json::Value {
    std::fs::create_dir_all(model.parent().unwrap()).unwrap();
    let mut cmd = bin();
    cmd.args(["train", "--data", "synthetic", "--appearance", "posterior"])
        .args(["--iterations", "2", "--json", "--out"])
        .arg(model);
    for set in [
        "recognizer.epochs=4",
        "recognizer.folds=2",
        "recognizer.hidden=[32]",
    ]
    .iter()
    .chain(sets)
    {
        cmd.args(["--set", set]);
    }
    ok(&cmd.output().unwrap())
}

/// A convolutional recognizer (`[recognizer.conv]`) goes through train, eval and parse: the
/// model holds it, eval and parse hand it each symbol's raster, and a dataset whose images are
/// gone is an error naming the image file, not a parse from blank rasters.
#[test]
fn a_convolutional_recognizer_trains_evaluates_and_parses() {
    let dir = std::env::temp_dir().join(format!("aggrevated-conv-{}", std::process::id()));
    let model = dir.join("m.bin");
    let train = train_with_a_small_recognizer(
        &model,
        &["recognizer.conv.channels=[4, 8]", "recognizer.context=true"],
    );
    assert_eq!(
        train["config"]["recognizer"]["conv"]["channels"],
        serde_json::json!([4, 8])
    );
    let eval = eval_ensemble(&[&model]);
    let acc = eval["recognition"]["accuracy"].as_f64().unwrap();
    assert!(acc > 0.5, "the conv recognizer's test accuracy {acc}");
    let scored = parse_test_split_and_score(&dir, &model);
    assert_eq!(
        scored["uas"], eval["uas"],
        "parse reads the rasters eval reads"
    );
    // The dataset without its images.
    let copy = dir.join("synthetic");
    std::fs::create_dir_all(copy.join("images")).unwrap();
    for f in std::fs::read_dir("data/synthetic").unwrap() {
        let f = f.unwrap();
        if f.file_type().unwrap().is_file() {
            std::fs::copy(f.path(), copy.join(f.file_name())).unwrap();
        }
    }
    let o = bin()
        .args(["eval", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(&copy)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(".png"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The recognizer's pen-path encoder and its second stage over the neighbours' posteriors go
/// into the model file, and eval (each expression alone) and parse (all symbols at once, then
/// each expression) read them alike.
#[test]
fn a_two_stage_recognizer_with_a_pen_encoder_trains_evaluates_and_parses() {
    let dir = std::env::temp_dir().join(format!("aggrevated-pen-{}", std::process::id()));
    let model = dir.join("m.bin");
    let train = train_with_a_small_recognizer(
        &model,
        &[
            "recognizer.ink=true",
            "recognizer.conv.channels=[4]",
            "recognizer.conv.pen=[4, 8]",
            "recognizer.neighbours=true",
        ],
    );
    assert_eq!(train["config"]["recognizer"]["neighbours"], true);
    assert_eq!(
        train["config"]["recognizer"]["conv"]["pen"],
        serde_json::json!([4, 8])
    );
    let eval = eval_ensemble(&[&model]);
    let acc = eval["recognition"]["accuracy"].as_f64().unwrap();
    assert!(acc > 0.5, "the two-stage recognizer's test accuracy {acc}");
    let scored = parse_test_split_and_score(&dir, &model);
    assert_eq!(
        scored["uas"], eval["uas"],
        "parse and eval read one recognizer"
    );
    // The pen encoder without the online features is refused by key.
    let o = bin()
        .args(["train", "--data", "synthetic", "--iterations", "1"])
        .args(["--set", "recognizer.conv.pen=[4]"])
        .arg("--out")
        .arg(dir.join("no.bin"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("recognizer.conv.pen"), "{err}");
    assert!(!dir.join("no.bin").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_recognizer_too_large_for_the_memory_is_refused_before_it_is_allocated() {
    let dir = std::env::temp_dir().join(format!("aggrevated-conv-huge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.bin");
    // Each width passes its own limit; together, at this minibatch, they need about 170 GiB.
    let o = bin()
        .args(["train", "--data", "synthetic", "--appearance", "posterior"])
        .args(["--iterations", "1", "--out"])
        .arg(&model)
        .args([
            "--set",
            "recognizer.conv.channels=[4096, 4096, 4096, 4096, 4096]",
        ])
        .args(["--set", "recognizer.batch=1024"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("recognizer.conv.channels") && err.contains("GiB available"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!model.exists(), "nothing written");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_policy_whose_score_matrix_exceeds_the_memory_is_refused_before_it_is_allocated() {
    let dir = std::env::temp_dir().join(format!("aggrevated-policy-huge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.bin");
    // Hidden and episodes each pass their own limit; the natural gradient's 1000 x 141M score
    // matrix would be about 530 GiB.
    let started = std::time::Instant::now();
    let o = bin()
        .args(["train", "--data", "synthetic", "--appearance", "gold"])
        .args(["--algo", "aggrevated-natural", "--episodes", "1000"])
        .args([
            "--set",
            "policy.kind=seq2seq",
            "--set",
            "policy.hidden=4096",
        ])
        .args(["--iterations", "1", "--out"])
        .arg(&model)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains("episodes = 1000")
            && err.contains("policy.hidden")
            && err.contains("GiB available"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(!model.exists(), "nothing written");
    // Refused from the sizes alone: initialising 141M parameters would take seconds.
    assert!(started.elapsed() < std::time::Duration::from_secs(5));
    std::fs::remove_dir_all(&dir).unwrap();
}
