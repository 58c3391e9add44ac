//! Scores as the CoNLL 2018 shared task's scorer gives them: tests/fixtures/conll18/scores.json
//! holds what conll18_ud_eval.py v1.2 printed (scripts/record_conll18_fixtures.py) for the
//! small pairs beside it and for a perturbed EWT dev; `eval` must agree count for count and to
//! the two decimals it prints. EWT is skipped with a message when `../shared/data` is absent.

use aggrevated::parsing::conllu::{self, Row, Sentence};
use aggrevated::parsing::eval::{evaluate, is_content, universal, Punct, Relations, Scores};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures/conll18").join(name)
}

fn read(path: &Path) -> Vec<Sentence> {
    conllu::read_file(path).unwrap()
}

fn recorded() -> Value {
    let text = std::fs::read_to_string(fixture("scores.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn score(gold: &[Sentence], pred: &[Sentence], relations: Relations) -> Scores {
    evaluate(gold, pred, Punct::Include, relations, "gold", "pred").unwrap()
}

/// Checks `s` against the scorer's record of one pair: counts exactly, and precision, recall
/// and F1 as it prints them (`{:.2f}` of 100 times the fraction, ties to even in both).
fn agree(name: &str, s: &Scores, rec: &Value) {
    let pct = |x: f64| format!("{:.2}", 100.0 * x);
    let c = s.correct;
    let rows = [
        ("UAS", c.uas, s.tokens, s.tokens, [s.uas, s.uas, s.uas]),
        ("LAS", c.las, s.tokens, s.tokens, [s.las, s.las, s.las]),
        (
            "CLAS",
            c.clas,
            s.content_tokens,
            s.content_tokens_pred,
            [s.clas_precision, s.clas_recall, s.clas],
        ),
    ];
    for (metric, correct, gold, system, [p, r, f1]) in rows {
        let m = &rec[metric];
        assert_eq!(
            (correct, gold, system),
            (
                m["correct"].as_u64().unwrap() as usize,
                m["gold"].as_u64().unwrap() as usize,
                m["system"].as_u64().unwrap() as usize
            ),
            "{name} {metric}: (correct, gold, system)"
        );
        for (ours, key) in [(p, "precision"), (r, "recall"), (f1, "f1")] {
            assert_eq!(pct(ours), m[key].as_str().unwrap(), "{name} {metric} {key}");
        }
    }
    for (metric, correct, f1) in [("MLAS", c.mlas, s.mlas), ("BLEX", c.blex, s.blex)] {
        let m = &rec[metric];
        assert_eq!(
            correct,
            m["correct"].as_u64().unwrap() as usize,
            "{name} {metric}"
        );
        assert_eq!(pct(f1), m["f1"].as_str().unwrap(), "{name} {metric} f1");
    }
}

#[test]
fn the_small_pairs_score_as_the_official_scorer_printed() {
    let rec = recorded();
    let gold = read(&fixture("gold.conllu"));
    let mut seen = Vec::new();
    for pair in rec["pairs"].as_array().unwrap() {
        let name = pair["name"].as_str().unwrap();
        if name.starts_with("ewt") {
            continue;
        }
        let pred = read(&root().join(pair["pred"].as_str().unwrap()));
        agree(
            name,
            &score(&gold, &pred, Relations::Universal),
            &pair["scores"],
        );
        seen.push(name.to_string());
    }
    assert_eq!(
        seen,
        ["heads", "morphology", "punct", "relations", "subtypes"]
    );
}

/// Word `k` (1-based over the file, words only) as scripts/record_conll18_fixtures.py's
/// `perturb` changes it: re-attached to the root word every 7th, subtype changed every 5th,
/// relation replaced every 11th.
fn perturb(sentences: &mut [Sentence]) {
    let mut k = 0;
    for s in sentences {
        let root = s.words().position(|w| w.head == 0).unwrap() + 1;
        for row in &mut s.rows {
            let Row::Word(w) = row else { continue };
            k += 1;
            if k % 7 == 0 && w.head != 0 && w.head != root {
                w.head = root;
            }
            if k % 5 == 0 {
                w.deprel = match w.deprel.split_once(':') {
                    Some((u, _)) => u.to_string(),
                    None => format!("{}:perturbed", w.deprel),
                };
            }
            if k % 11 == 0 {
                let content = is_content(&w.deprel);
                w.deprel = if content { "case" } else { "dep" }.to_string();
            }
        }
    }
}

#[test]
fn perturbed_ewt_dev_scores_as_the_official_scorer_printed() {
    let path = root().join("../shared/data/ud/UD_English-EWT/en_ewt-ud-dev.conllu");
    if !path.exists() {
        eprintln!(
            "skipped: {} not found (UD English-EWT lives in ../shared/data)",
            path.display()
        );
        return;
    }
    let rec = recorded();
    let pair = rec["pairs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "ewt-dev-perturbed")
        .expect("scores.json was recorded without the treebank: rerun the recorder");
    let gold = read(&path);
    let mut pred = gold.clone();
    perturb(&mut pred);
    let s = score(&gold, &pred, Relations::Universal);
    agree("ewt-dev-perturbed", &s, &pair["scores"]);
    // Subtypes count under whole relations: the old LAS is lower.
    assert!(score(&gold, &pred, Relations::Whole).las < s.las);
}

/// The LAS of comparing DEPREL strings whole, counted here independently.
fn old_las(gold: &[Sentence], pred: &[Sentence]) -> f64 {
    let (mut right, mut all) = (0, 0);
    for (g, p) in gold.iter().zip(pred) {
        for (gw, pw) in g.words().zip(p.words()) {
            all += 1;
            right += (gw.head == pw.head && gw.deprel == pw.deprel) as usize;
        }
    }
    right as f64 / all as f64
}

#[test]
fn whole_relations_give_the_old_las() {
    let gold = read(&fixture("gold.conllu"));
    for name in ["subtypes", "relations", "heads", "punct"] {
        let pred = read(&fixture(&format!("pred_{name}.conllu")));
        let whole = score(&gold, &pred, Relations::Whole);
        assert_eq!(whole.las, old_las(&gold, &pred), "{name}");
    }
    // Seven of the 32 words differ from gold in their subtype alone.
    let pred = read(&fixture("pred_subtypes.conllu"));
    let (universal, whole) = (
        score(&gold, &pred, Relations::Universal),
        score(&gold, &pred, Relations::Whole),
    );
    assert_eq!((universal.las, universal.clas), (1.0, 1.0));
    assert_eq!(whole.las, 25.0 / 32.0);
    assert_eq!(
        whole.correct.clas,
        21 - 6,
        "one of the seven is a function word"
    );
    assert_eq!(
        (universal.labelled_exact_match, whole.labelled_exact_match),
        (1.0, 0.25)
    );
}

#[test]
fn clas_counts_content_words_only() {
    let gold = read(&fixture("gold.conllu"));
    let function = ["aux", "case", "cc", "clf", "cop", "det", "mark", "punct"];
    let content = gold
        .iter()
        .flat_map(|s| s.words())
        .filter(|w| !function.contains(&universal(&w.deprel)))
        .count();
    // Every function word and punctuation mark re-attached to its sentence's root word (no
    // cycle can follow), with its relation made another function relation: CLAS is untouched.
    let mut pred = gold.clone();
    let mut moved = 0;
    for s in &mut pred {
        let root = s.words().position(|w| w.head == 0).unwrap() + 1;
        for row in &mut s.rows {
            if let Row::Word(w) = row {
                if function.contains(&universal(&w.deprel)) && w.head != root {
                    w.head = root;
                    w.deprel = if w.deprel == "det" { "case" } else { "det" }.into();
                    moved += 1;
                }
            }
        }
    }
    let s = score(&gold, &pred, Relations::Universal);
    assert_eq!(
        (s.content_tokens, s.content_tokens_pred),
        (content, content)
    );
    assert_eq!(s.correct.uas, s.tokens - moved);
    assert!(s.las < 1.0);
    assert_eq!((s.clas, s.clas_precision, s.clas_recall), (1.0, 1.0, 1.0));
    // One content word's head wrong costs CLAS one content word.
    let committee = pred[0].rows.iter_mut().find_map(|r| match r {
        Row::Word(w) if w.form == "committee" => Some(w),
        _ => None,
    });
    committee.unwrap().head = 2;
    let s = score(&gold, &pred, Relations::Universal);
    assert_eq!(s.clas, (content - 1) as f64 / content as f64);
}

fn eval_cli(pred: &str, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
        .arg("eval")
        .arg("--gold")
        .arg(fixture("gold.conllu"))
        .arg("--pred")
        .arg(fixture(&format!("pred_{pred}.conllu")))
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn the_cli_prints_the_conll18_scores_and_the_definition() {
    let json = |pred: &str, extra: &[&str]| -> Value {
        let o = eval_cli(pred, extra);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let v = json("relations", &["--json"]);
    assert_eq!(v["relations"], "universal");
    assert_eq!(v["las"], 26.0 / 32.0);
    assert_eq!(v["clas"], 2.0 * 17.0 / 41.0);
    assert_eq!(v["clas_recall"], 17.0 / 21.0);
    assert_eq!(v["content_tokens_pred"], 20);
    for k in ["uas", "mlas", "blex", "exact_match", "punct", "correct"] {
        assert!(!v[k].is_null(), "{k} missing: {v}");
    }
    assert_eq!(json("subtypes", &["--json"])["las"], 1.0);
    let w = json("subtypes", &["--json", "--whole-relations"]);
    assert_eq!(w["relations"], "whole");
    assert_eq!(w["las"], 25.0 / 32.0);
    let o = eval_cli("relations", &[]);
    let text = String::from_utf8(o.stdout).unwrap();
    for part in [
        "UAS 1.0000",
        "LAS 0.8125",
        "CLAS 0.8293",
        "MLAS 0.6829",
        "BLEX 0.8293",
        "nsubj:pass",
    ] {
        assert!(text.contains(part), "{part} missing:\n{text}");
    }
}
