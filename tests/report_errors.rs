//! The report's "Where the heads go wrong" section, from fixture runs and `eval --json`
//! outputs with per-relation and recognition counts.

mod report_common;

use aggrevated::algebra::experiment::{HeadCount as Heads, RecognitionHeads};
use aggrevated::report::aggregate::rows;
use aggrevated::report::errors::{read_breakdown, row_breakdowns};
use aggrevated::report::runs::discover;
use aggrevated::report::{write_report, ReportOptions};
use report_common::{flat, temp_dir, write_eval_with, write_run};
use serde_json::json;
use std::path::Path;

const IDS: [&str; 2] = ["e1", "e2"];

fn report(dir: &Path) -> String {
    let out = dir.join("out");
    write_report(&ReportOptions {
        runs: dir.to_path_buf(),
        out: out.clone(),
        figure_policy: "seq2seq".into(),
        figure_features: aggrevated::algebra::experiment::Features::Geometry.into(),
        wall_seconds: None,
    })
    .unwrap();
    std::fs::read_to_string(out.join("table1.md")).unwrap()
}

fn count(symbols: usize, correct: usize) -> serde_json::Value {
    json!({"symbols": symbols, "uas": if symbols == 0 { 0.0 } else { correct as f64 / symbols as f64 }})
}

#[test]
fn relations_and_recognition_are_summed_over_seeds() {
    let dir = temp_dir("report-errors");
    // Seed 1: 6 of 8 heads (arg 4 of 5, juxt 2 of 3); the recognizer right on 6 symbols (5
    // heads right) and wrong on 2 (1 right).
    let s1 = "aggrevated-seq2seq-geometry-s1";
    write_run(&dir, "d", s1, &flat(4, 0.7, 0.75), 1.0);
    let extra = |arg: usize, hit: (usize, usize), miss: (usize, usize)| {
        json!({
            "per_relation": {"arg": count(5, arg), "juxt": count(3, 2)},
            "recognition": {"accuracy": 0.0, "recognized": count(hit.0, hit.1),
                            "misrecognized": count(miss.0, miss.1)},
        })
    };
    write_eval_with(
        &dir,
        "d",
        s1,
        &[(4, 4), (2, 4)],
        &IDS,
        extra(4, (6, 5), (2, 1)),
    );
    // Seed 2: 7 of 8 (arg 5 of 5, juxt 2 of 3); every symbol recognized.
    let s2 = "aggrevated-seq2seq-geometry-s2";
    write_run(&dir, "d", s2, &flat(4, 0.7, 0.875), 1.0);
    write_eval_with(
        &dir,
        "d",
        s2,
        &[(4, 4), (3, 4)],
        &IDS,
        extra(5, (8, 7), (0, 0)),
    );
    // DAgger's evaluation has no per-relation counts (an `eval` before them): no breakdown.
    let d1 = "dagger-seq2seq-geometry-s1";
    write_run(&dir, "d", d1, &flat(4, 0.6, 0.5), 1.0);
    write_eval_with(&dir, "d", d1, &[(2, 4), (2, 4)], &IDS, json!({}));

    let runs = discover(&dir).unwrap();
    let found: Vec<_> = runs.iter().map(|r| read_breakdown(r).unwrap()).collect();
    assert_eq!(found.iter().filter(|b| b.is_some()).count(), 2);
    let rs = rows(&runs);
    let b = row_breakdowns(&rs, &runs, &found);
    assert_eq!(b.len(), 1, "only the row whose runs all have counts");
    let sum = &b[0].breakdown;
    assert_eq!(
        sum.per_relation["arg"],
        Heads {
            symbols: 10,
            correct: 9
        }
    );
    assert_eq!(
        sum.per_relation["juxt"],
        Heads {
            symbols: 6,
            correct: 4
        }
    );
    assert_eq!(
        sum.recognition,
        Some(RecognitionHeads {
            recognized: Heads {
                symbols: 14,
                correct: 12
            },
            misrecognized: Heads {
                symbols: 2,
                correct: 1
            }
        })
    );
    // Three wrong heads, one of them at a misrecognized symbol.
    assert!((sum.recognition.unwrap().wrong_at_misrecognized() - 1.0 / 3.0).abs() < 1e-12);

    let md = report(&dir);
    let at = md.find("### Where the heads go wrong").expect(&md);
    let section = &md[at..md[at + 4..].find("###").map_or(md.len(), |e| at + 4 + e)];
    assert!(section.contains("| arg (5) | juxt (3) |"), "{section}");
    assert!(
        section.contains("| 0.900 | 0.667 | 0.875 | 0.857 / 0.500 | 33% |"),
        "{section}"
    );
    assert!(!section.contains("DAgger"), "{section}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn counts_that_do_not_add_up_are_an_error_and_old_evaluations_are_left_out() {
    let dir = temp_dir("report-errors-bad");
    let stem = "aggrevated-seq2seq-geometry-s1";
    write_run(&dir, "d", stem, &flat(4, 0.7, 0.75), 1.0);
    // 6 of 8 heads, but the relations count 5 of 8.
    let bad = json!({"per_relation": {"arg": count(5, 3), "juxt": count(3, 2)}});
    write_eval_with(&dir, "d", stem, &[(4, 4), (2, 4)], &IDS, bad);
    let runs = discover(&dir).unwrap();
    let e = read_breakdown(&runs[0]).unwrap_err().to_string();
    assert!(
        e.contains("evals") && e.contains("per_relation's count 8 symbols with 5 correct heads"),
        "{e}"
    );
    // Recognition counting other symbols than the relations.
    let bad = json!({
        "per_relation": {"arg": count(5, 4), "juxt": count(3, 2)},
        "recognition": {"recognized": count(6, 5), "misrecognized": count(1, 1)},
    });
    write_eval_with(&dir, "d", stem, &[(4, 4), (2, 4)], &IDS, bad);
    let e = read_breakdown(&runs[0]).unwrap_err().to_string();
    assert!(e.contains("recognition's count 7 symbols"), "{e}");
    // Without the keys: no breakdown, and no section.
    write_eval_with(&dir, "d", stem, &[(4, 4), (2, 4)], &IDS, json!({}));
    assert_eq!(read_breakdown(&runs[0]).unwrap(), None);
    assert!(!report(&dir).contains("Where the heads go wrong"));
    std::fs::remove_dir_all(&dir).unwrap();
}
