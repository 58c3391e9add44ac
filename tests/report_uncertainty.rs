//! The report's bootstrap over test expressions, from fixture runs and their `eval --json`
//! outputs.

mod report_common;

use aggrevated::report::aggregate::rows;
use aggrevated::report::runs::discover;
use aggrevated::report::uncertainty::{read_scores, row_draws};
use aggrevated::report::{write_report, ReportOptions};
use report_common::{flat, temp_dir, write_eval_with, write_run};
use std::path::Path;

fn write_eval(dir: &Path, dataset: &str, stem: &str, heads: &[(usize, usize)], ids: &[&str]) {
    write_eval_with(dir, dataset, stem, heads, ids, serde_json::json!({}));
}

const IDS: [&str; 2] = ["e1", "e2"];

#[test]
fn intervals_shares_and_orderings_come_from_resampled_expressions() {
    let dir = temp_dir("uncertainty");
    // AggreVaTeD: one expression all right, one all wrong (0.5), both seeds.
    for s in [1, 2] {
        let stem = format!("aggrevated-seq2seq-geometry-s{s}");
        write_run(&dir, "d", &stem, &flat(4, 0.6, 0.5), 1.0);
        write_eval(&dir, "d", &stem, &[(4, 4), (0, 4)], &IDS);
    }
    // DAgger: 0.25 on both expressions, below AggreVaTeD unless a draw picks e2 twice.
    for s in [1, 2] {
        let stem = format!("dagger-seq2seq-geometry-s{s}");
        write_run(&dir, "d", &stem, &flat(4, 0.3, 0.25), 1.0);
        write_eval(&dir, "d", &stem, &[(1, 4), (1, 4)], &IDS);
    }
    // bilstm (beyond the paper): 0.75 with no evaluation, so no interval and no share.
    write_run(
        &dir,
        "d",
        "aggrevated-bilstm-geometry-s1",
        &flat(4, 0.8, 0.75),
        1.0,
    );
    let runs = discover(&dir).unwrap();
    let rs = rows(&runs);
    let scores: Vec<_> = runs.iter().map(|r| read_scores(r).unwrap()).collect();
    assert_eq!(scores.iter().filter(|s| s.is_some()).count(), 4);
    let draws = row_draws(&rs, &runs, &scores, 4000, 9).unwrap();
    assert_eq!(draws.len(), 2);
    let agg = draws
        .iter()
        .find(|d| d.row.policy == "seq2seq" && d.row.algo.name() == "aggrevated");
    let agg = agg.unwrap();
    let dagger = draws
        .iter()
        .find(|d| d.row.algo.name() == "dagger")
        .unwrap();
    // Two expressions drawn with replacement: both e1 (1.0) a quarter of the time, both e2 (0)
    // a quarter, one of each (0.5) half.
    assert!((agg.share_at_least(1.0) - 0.25).abs() < 0.03);
    assert!((agg.share_at_least(0.5) - 0.75).abs() < 0.03);
    assert_eq!(agg.interval(0.95), (0.0, 1.0));
    assert_eq!(dagger.interval(0.95), (0.25, 0.25));
    assert!((agg.share_above(dagger) - 0.75).abs() < 0.03);
    assert_eq!(
        row_draws(&rs, &runs, &scores, 4000, 9).unwrap(),
        draws,
        "seeded"
    );

    let out = dir.join("out");
    write_report(&ReportOptions {
        runs: dir.clone(),
        out: out.clone(),
        figure_policy: "seq2seq".into(),
        figure_features: aggrevated::algebra::experiment::Features::Geometry.into(),
        wall_seconds: None,
    })
    .unwrap();
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.contains("### How much the test split decides"), "{md}");
    assert!(md.contains("| 0.500 | 0.000 – 1.000 | 0.924 |"), "{md}");
    assert!(md.contains("of the resampled test splits"), "{md}");
    assert!(
        md.contains("### Beyond the paper's ordering")
            && md.contains("bilstm > AggreVaTeD (regular) seq2seq (HoG + geometry): 0.750 vs 0.500, holds by 0.250\n"),
        "{md}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_eval_that_is_not_the_chosen_policy_or_another_split_is_an_error() {
    let dir = temp_dir("uncertainty-bad");
    let stem = "aggrevated-seq2seq-geometry-s1";
    write_run(&dir, "d", stem, &flat(4, 0.6, 0.5), 1.0);
    // 0.75 against the run's 0.5: not the policy the run chose.
    write_eval(&dir, "d", stem, &[(4, 4), (2, 4)], &IDS);
    let runs = discover(&dir).unwrap();
    let e = read_scores(&runs[0]).unwrap_err().to_string();
    assert!(
        e.contains("evals") && e.contains("chose a policy of test UAS 0.5"),
        "{e}"
    );
    let path = dir.join("d/evals").join(format!("{stem}.test.json"));
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replace("\"test\"", "\"validation\"")).unwrap();
    let e = read_scores(&runs[0]).unwrap_err().to_string();
    assert!(e.contains("split is \"validation\""), "{e}");
    std::fs::write(&path, "{}").unwrap();
    let e = read_scores(&runs[0]).unwrap_err().to_string();
    assert!(e.contains("per-expression"), "{e}");

    // Two runs of one dataset scored on different expressions cannot share draws.
    write_eval(&dir, "d", stem, &[(4, 4), (0, 4)], &IDS);
    let other = "aggrevated-seq2seq-geometry-s2";
    write_run(&dir, "d", other, &flat(4, 0.6, 0.5), 1.0);
    write_eval(&dir, "d", other, &[(4, 4), (0, 4)], &["e1", "e3"]);
    let runs = discover(&dir).unwrap();
    let scores: Vec<_> = runs.iter().map(|r| read_scores(r).unwrap()).collect();
    let e = row_draws(&rows(&runs), &runs, &scores, 10, 1)
        .unwrap_err()
        .to_string();
    assert!(e.contains("test expressions differ"), "{e}");
    // Without evaluations there is nothing to draw, and no error.
    std::fs::remove_dir_all(dir.join("d/evals")).unwrap();
    let scores: Vec<_> = runs.iter().map(|r| read_scores(r).unwrap()).collect();
    assert!(row_draws(&rows(&runs), &runs, &scores, 10, 1)
        .unwrap()
        .is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
