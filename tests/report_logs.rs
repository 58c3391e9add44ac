//! Reading `train` logs, `--json` summaries and run names, and every way they can be wrong.

mod report_common;

use aggrevated::algebra::experiment::{Appearance, Features};
use aggrevated::imitation::log::{parse_log, LEGACY_LOG_COLUMNS, LOG_COLUMNS};
use aggrevated::imitation::timings::{read_timings, timings_path, write_timings, Timing};
use aggrevated::imitation::Algo;
use aggrevated::report::runs::{parse_run_name, run_name, Inputs};
use aggrevated::report::summary::parse_summary;
use report_common::{log_text, records};

#[test]
fn the_header_train_writes_is_the_one_the_report_reads() {
    let text = log_text(&records(&[(Some(0.2), Some(0.1))]));
    assert_eq!(text.lines().next().unwrap(), LOG_COLUMNS.join(","));
}

/// Logs written before session 24 carry each iteration's seconds before `skipped`: they still
/// read, to the same records, and their times are still checked.
#[test]
fn a_legacy_log_with_seconds_still_reads() {
    let recs = records(&[(Some(0.2), Some(0.1)), (None, None)]);
    let legacy: String = log_text(&recs)
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let (head, skipped) = l.rsplit_once(',').unwrap();
            let t = if i == 0 { "seconds" } else { "0.5" };
            format!("{head},{t},{skipped}\n")
        })
        .collect();
    assert!(
        legacy.starts_with(&LEGACY_LOG_COLUMNS.join(",")),
        "{legacy}"
    );
    assert_eq!(parse_log("old.csv", &legacy).unwrap(), recs);
    let e = parse_log("old.csv", &legacy.replacen(",0.5,", ",-1,", 1)).unwrap_err();
    assert_eq!(e.to_string(), "old.csv:2: seconds -1 is not a time");
}

/// The timings file round-trips, and a bad one is an error naming its file and line.
#[test]
fn timings_round_trip_and_bad_ones_are_placed() {
    let dir = std::env::temp_dir().join(format!("aggrevated-timings-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = timings_path(&dir.join("m.model"));
    assert_eq!(path, dir.join("m.timings.csv"));
    assert_eq!(read_timings(&path).unwrap(), None, "no file yet");
    let rows: Vec<Timing> = (0..3)
        .map(|i| Timing {
            iteration: i,
            seconds: 0.25,
            elapsed: 0.25 * (i + 1) as f64,
        })
        .collect();
    write_timings(&path, &rows).unwrap();
    assert_eq!(read_timings(&path).unwrap(), Some(rows));
    let text = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, text.replacen("0.5\n", "NaN\n", 1)).unwrap();
    let e = read_timings(&path).unwrap_err().to_string();
    assert!(
        e.ends_with("m.timings.csv:3: elapsed NaN is not a time"),
        "{e}"
    );
    std::fs::write(&path, text.replacen("\n1,", "\n0,", 1)).unwrap();
    let e = read_timings(&path).unwrap_err().to_string();
    assert!(
        e.ends_with("m.timings.csv:3: iteration 0 after iteration 0"),
        "{e}"
    );
}

#[test]
fn a_log_round_trips_with_its_gaps() {
    let recs = records(&[
        (Some(0.2), Some(0.1)),
        (None, None),
        (Some(0.5), Some(0.45)),
    ]);
    let back = parse_log("run.csv", &log_text(&recs)).unwrap();
    assert_eq!(back, recs);
    assert_eq!(back[1].validation, None);
    assert_eq!(back[0].loss, None, "iteration 0 has no update");
    assert_eq!(back[2].loss, Some(1.5));
}

fn err(text: &str) -> String {
    parse_log("dir/run.csv", text).unwrap_err().to_string()
}

fn good_text() -> String {
    log_text(&records(&[
        (Some(0.2), Some(0.1)),
        (Some(0.3), Some(0.2)),
        (Some(0.4), Some(0.3)),
    ]))
}

#[test]
fn a_wrong_header_is_an_error_on_line_1() {
    let text = good_text().replacen("validation", "valid", 1);
    let e = err(&text);
    assert!(e.starts_with("dir/run.csv:1: header is"), "{e}");
}

#[test]
fn a_bad_number_names_the_line_and_column() {
    let mut lines: Vec<String> = good_text().lines().map(String::from).collect();
    lines[2] = lines[2].replacen("0.3", "zero.three", 1);
    let e = err(&(lines.join("\n") + "\n"));
    assert!(e.starts_with("dir/run.csv:3: column validation"), "{e}");
}

#[test]
fn a_short_row_names_its_line() {
    let mut lines: Vec<String> = good_text().lines().map(String::from).collect();
    lines[3] = "2,0.5,1".into();
    let e = err(&(lines.join("\n") + "\n"));
    assert!(e.starts_with("dir/run.csv:4: 3 fields, expected 9"), "{e}");
}

#[test]
fn iterations_must_count_up_from_zero() {
    let mut lines: Vec<String> = good_text().lines().map(String::from).collect();
    lines.remove(2);
    let e = err(&(lines.join("\n") + "\n"));
    assert!(
        e.starts_with("dir/run.csv:3: iteration 2, expected 1"),
        "{e}"
    );
}

#[test]
fn a_uas_outside_0_1_is_an_error() {
    let text = log_text(&records(&[(Some(0.2), Some(0.1)), (Some(1.5), Some(0.2))]));
    let e = err(&text);
    assert!(
        e.starts_with("dir/run.csv:3: validation UAS 1.5 is not in [0, 1]"),
        "{e}"
    );
}

#[test]
fn an_empty_or_unevaluated_log_is_an_error() {
    let header = LOG_COLUMNS.join(",") + "\n";
    assert!(err(&header).contains("no iterations"), "{}", err(&header));
    assert!(err("").starts_with("dir/run.csv:1:"), "{}", err(""));
    let text = log_text(&records(&[(None, None), (None, None)]));
    assert!(
        err(&text).contains("no iteration was evaluated"),
        "{}",
        err(&text)
    );
}

const SUMMARY: &str = r#"{"algo":"aggrevated","best_iteration":3,"iterations":5,"policy":"seq2seq","seconds":1.5,"uas":{"test":0.28,"train":0.27,"validation":0.31}}"#;

#[test]
fn a_summary_parses() {
    let s = parse_summary("r.json", SUMMARY).unwrap();
    assert_eq!(
        (s.algo.as_str(), s.policy.as_str()),
        ("aggrevated", "seq2seq")
    );
    assert_eq!((s.iterations, s.best_iteration), (5, 3));
    assert_eq!((s.train, s.validation, s.test), (0.27, 0.31, 0.28));
    assert_eq!(s.seconds, 1.5);
}

#[test]
fn bad_summaries_are_errors_with_file_and_line() {
    let null_test = SUMMARY.replace("\"test\":0.28", "\"test\":null");
    let e = parse_summary("r.json", &null_test).unwrap_err().to_string();
    assert_eq!(e, "r.json:1: uas.test is null");
    let e = parse_summary("r.json", "{\n\"algo\": 3\n}")
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("r.json:2: not a `train --json` summary"),
        "{e}"
    );
    let e = parse_summary("r.json", "").unwrap_err().to_string();
    assert!(e.starts_with("r.json:1:"), "{e}");
    let e = parse_summary("r.json", &SUMMARY.replace("0.31", "31"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("uas.validation 31 is not in [0, 1]"), "{e}");
}

#[test]
fn run_names_split_at_the_policy() {
    let k = parse_run_name("crohme", "aggrevated-natural-seq2seq-geometry-s3").unwrap();
    assert_eq!(k.row.algo, Algo::AggrevatedNatural);
    assert_eq!(k.row.policy, "seq2seq");
    assert_eq!(k.row.features, Features::Geometry.into());
    assert_eq!((k.seed, k.row.dataset.as_str()), (3, "crohme"));
    assert_eq!(run_name(&k), "aggrevated-natural-seq2seq-geometry-s3");
    let k = parse_run_name("d", "sl-rl-mlp-paper-s10").unwrap();
    assert_eq!(
        (k.row.algo, k.row.features, k.seed),
        (Algo::SlRl, Inputs::PAPER, 10)
    );
    let k = parse_run_name("d", "dagger-seq2seq-tree+posterior-s2").unwrap();
    assert_eq!(
        k.row.features,
        Inputs {
            features: Features::Tree,
            appearance: Appearance::Posterior
        }
    );
    assert_eq!(run_name(&k), "dagger-seq2seq-tree+posterior-s2");
    assert_eq!(
        k.row.features.label(),
        "recognizer posterior + geometry + tree"
    );
    // Dashes in the features as well as the algorithm: the policy splits them.
    let k = parse_run_name("d", "sl-rl-seq2seq-paper-geometry-s4").unwrap();
    assert_eq!(
        (k.row.algo, k.row.policy.as_str(), k.row.features, k.seed),
        (Algo::SlRl, "seq2seq", Features::PaperGeometry.into(), 4)
    );
    assert_eq!(run_name(&k), "sl-rl-seq2seq-paper-geometry-s4");
    assert_eq!(k.row.features.label(), "HoG + geometry, the paper's items");
    let k = parse_run_name("d", "aggrevated-bilstm-geometry+gold-s1").unwrap();
    assert_eq!(
        (k.row.algo, k.row.policy.as_str()),
        (Algo::Aggrevated, "bilstm")
    );
    assert_eq!(run_name(&k), "aggrevated-bilstm-geometry+gold-s1");
    for bad in [
        "searn-seq2seq-geometry-s1",
        "aggrevated-seq2seq-geometry-1",
        "aggrevated-cnn-geometry-s1",
        "aggrevated-seq2seq-hog-s1",
        "aggrevated-seq2seq-geometry-s",
        "aggrevated-seq2seq-geometry-s-1",
        "aggrevated-seq2seq-geometry+pixels-s1",
        "aggrevated-seq2seq-paper-hog-s1",
        "aggrevated-mlp-seq2seq-paper-s1",
        "seq2seq-geometry-s1",
    ] {
        assert_eq!(parse_run_name("d", bad), None, "{bad}");
    }
}
