//! Table 1 as markdown and CSV, and Figure 3 as a PNG, from fixture runs.

mod report_common;

use aggrevated::algebra::experiment::Features;
use aggrevated::report::aggregate::rows;
use aggrevated::report::figure::{panels, render_png, PANEL_SIZE};
use aggrevated::report::runs::discover;
use aggrevated::report::table::{csv, markdown, TableNotes, TABLE_COLUMNS};
use aggrevated::report::{write_report, ReportOptions};
use report_common::{flat, temp_dir, write_run};
use std::path::Path;

/// Two datasets; on `synthetic` regular and natural AggreVaTeD (2 seeds), the ablation pair,
/// and an SL-RL row that loses to SL (an ordering the paper has the other way).
fn fixture(dir: &Path) {
    let rising = |top: f64| -> Vec<(Option<f64>, Option<f64>)> {
        (0..=10)
            .map(|i| {
                let x = top * i as f64 / 10.0;
                (Some(x), Some(x * 0.95))
            })
            .collect()
    };
    write_run(
        dir,
        "synthetic",
        "aggrevated-seq2seq-geometry-s1",
        &rising(0.9),
        12.0,
    );
    write_run(
        dir,
        "synthetic",
        "aggrevated-seq2seq-geometry-s2",
        &rising(0.7),
        14.0,
    );
    write_run(
        dir,
        "synthetic",
        "aggrevated-natural-seq2seq-geometry-s1",
        &rising(0.7),
        30.0,
    );
    write_run(
        dir,
        "synthetic",
        "aggrevated-natural-seq2seq-geometry-s2",
        &rising(0.5),
        32.0,
    );
    write_run(
        dir,
        "synthetic",
        "aggrevated-seq2seq-paper-s1",
        &flat(10, 0.5, 0.45),
        11.0,
    );
    write_run(
        dir,
        "synthetic",
        "sl-seq2seq-geometry-s1",
        &flat(10, 0.7, 0.66),
        3.0,
    );
    write_run(
        dir,
        "synthetic",
        "sl-rl-seq2seq-geometry-s1",
        &flat(10, 0.6, 0.61),
        3.0,
    );
    write_run(
        dir,
        "crohme-equations",
        "aggrevated-seq2seq-geometry-s1",
        &rising(0.95),
        20.0,
    );
}

#[test]
fn markdown_has_rows_paper_ablation_and_ordering() {
    let dir = temp_dir("report-md");
    fixture(&dir);
    let r = rows(&discover(&dir).unwrap());
    let md = markdown(
        &r,
        &TableNotes {
            runs: "runs/".into(),
            wall_seconds: Some(125.0),
            ..TableNotes::default()
        },
    );
    assert!(md.starts_with("# Table 1"));
    assert!(md.contains("## crohme-equations") && md.contains("## synthetic"));
    assert!(md.find("## crohme-equations") < md.find("## synthetic"));
    // Seeds 1, 2 reach validation 0.9 and 0.7 (test 0.855, 0.665): mean 0.76, std 0.134.
    assert!(
        md.contains("| AggreVaTeD (regular) | seq2seq | HoG + geometry | 0.760 ± 0.134 | 0.924 | -0.164 | 0.800 ± 0.141 |"),
        "{md}"
    );
    assert!(md.contains("| 1, 2 | 10 | 10, 10 |"), "{md}");
    assert!(
        md.contains("| AggreVaTeD (natural) | seq2seq | HoG + geometry | 0.570 ± 0.134 | 0.915 |")
    );
    // One seed: no standard deviation.
    assert!(
        md.contains("| AggreVaTeD (regular) | seq2seq | HoG (paper) | 0.450 | 0.924 |"),
        "{md}"
    );
    assert!(md.contains("### Ablation: the paper's inputs"));
    assert!(
        md.contains(
            "| AggreVaTeD (regular) | seq2seq | 0.450 | 0.760 ± 0.134 | HoG + geometry | +0.310 | 1 / 1, 2 |"
        ),
        "{md}"
    );
    assert!(md.contains("SL-RL seq2seq > SL seq2seq (HoG + geometry): 0.610 vs 0.660, **does not hold**: short by 0.050"), "{md}");
    assert!(
        !md.contains("SL seq2seq > RL seq2seq"),
        "no RL run, no claim"
    );
    assert!(
        md.contains("Training time: 125.0 s summed over the 8 runs."),
        "{md}"
    );
    assert!(md.contains("Wall time of the whole script"));
    // Only one ablation section: crohme has no HoG-only run.
    assert_eq!(md.matches("### Ablation").count(), 1);
}

#[test]
fn csv_has_one_line_per_row() {
    let dir = temp_dir("report-csv");
    fixture(&dir);
    let r = rows(&discover(&dir).unwrap());
    let bytes = csv(&r).unwrap();
    let mut rdr = csv::Reader::from_reader(bytes.as_slice());
    assert_eq!(
        rdr.headers().unwrap().iter().collect::<Vec<_>>(),
        TABLE_COLUMNS
    );
    let recs: Vec<csv::StringRecord> = rdr.records().map(|r| r.unwrap()).collect();
    assert_eq!(recs.len(), r.len());
    assert_eq!(recs.len(), 6);
    let a = recs
        .iter()
        .find(|x| &x[0] == "synthetic" && &x[1] == "aggrevated" && &x[3] == "geometry")
        .unwrap();
    assert_eq!((&a[2], &a[4], &a[5]), ("seq2seq", "2", "1;2"));
    assert!((a[6].parse::<f64>().unwrap() - 0.76).abs() < 1e-12);
    let sd = 0.19 / 2f64.sqrt();
    assert!((a[7].parse::<f64>().unwrap() - sd).abs() < 1e-12);
    assert_eq!(&a[12], "0.924");
    assert_eq!(&a[15], "13");
    assert_eq!(
        &a[18], "unrecorded",
        "the fixture's summaries carry no config"
    );
    let s = recs.iter().find(|x| &x[1] == "sl").unwrap();
    assert_eq!(&s[7], "", "no std for one seed");
    let n = recs.iter().find(|x| &x[1] == "sl-rl").unwrap();
    assert_eq!((&n[12], &n[17]), ("0.826", "SL-RL"));
}

#[test]
fn the_figure_is_a_png_with_one_panel_per_dataset() {
    let dir = temp_dir("report-png");
    fixture(&dir);
    let runs = discover(&dir).unwrap();
    let p = panels(&runs, "seq2seq", Features::Geometry.into());
    assert_eq!(p.len(), 2);
    assert_eq!(p[1].dataset, "synthetic");
    assert_eq!(p[1].series.len(), 2);
    assert_eq!(p[1].series[0].runs, 2);
    assert_eq!(p[0].series.len(), 1, "crohme has only the regular gradient");
    let png = render_png(&p, "seq2seq", Features::Geometry.into()).unwrap();
    let img = image::load_from_memory(&png).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (2 * PANEL_SIZE.0, PANEL_SIZE.1));
    let count = |c: [u8; 3]| img.pixels().filter(|p| p.0 == c).count();
    // The curves' colours and dark text are there.
    assert!(count([31, 119, 180]) > 500, "regular-gradient blue");
    assert!(count([214, 39, 40]) > 300, "natural-gradient red");
    let dark = img.pixels().filter(|p| p.0.iter().all(|&v| v < 60)).count();
    assert!(dark > 2000, "text and the expert line: {dark} dark pixels");
}

#[test]
fn no_aggrevated_runs_for_the_figure_is_an_error_after_the_tables() {
    let dir = temp_dir("report-nofig");
    write_run(&dir, "d", "sl-mlp-geometry-s1", &flat(2, 0.6, 0.5), 1.0);
    let out = dir.join("out");
    let e = write_report(&ReportOptions {
        runs: dir.clone(),
        out: out.clone(),
        figure_policy: "seq2seq".into(),
        figure_features: Features::Geometry.into(),
        wall_seconds: None,
    })
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("no aggrevated or aggrevated-natural runs with policy seq2seq"),
        "{e}"
    );
    assert!(out.join("table1.md").exists() && out.join("table1.csv").exists());
    assert!(!out.join("figure3.png").exists());
}

#[test]
fn write_report_writes_every_file() {
    let dir = temp_dir("report-all");
    fixture(&dir.join("runs"));
    let out = dir.join("results");
    let done = write_report(&ReportOptions {
        runs: dir.join("runs"),
        out: out.clone(),
        figure_policy: "seq2seq".into(),
        figure_features: Features::Geometry.into(),
        wall_seconds: None,
    })
    .unwrap();
    assert_eq!((done.runs, done.rows), (8, 6));
    for f in ["table1.md", "table1.csv", "figure3.png", "figure3.csv"] {
        let len = std::fs::metadata(out.join(f)).unwrap().len();
        assert!(len > 100, "{f}: {len} bytes");
    }
    let fig = std::fs::read_to_string(out.join("figure3.csv")).unwrap();
    assert_eq!(fig.lines().count(), 1 + 3 * 11, "3 curves x 11 iterations");
    let last = fig
        .lines()
        .find(|l| l.starts_with("synthetic,aggrevated-natural,2,10,"))
        .unwrap();
    let v: f64 = last.split(',').nth(4).unwrap().parse().unwrap();
    assert!((v - 0.6).abs() < 1e-12, "{last}");
}

#[test]
fn an_exact_tie_does_not_hold_and_says_so() {
    let dir = temp_dir("report-tie");
    write_run(
        &dir,
        "d",
        "sl-seq2seq-geometry-s1",
        &flat(2, 0.7, 0.66),
        1.0,
    );
    write_run(&dir, "d", "sl-mlp-geometry-s1", &flat(2, 0.6, 0.66), 1.0);
    let md = markdown(&rows(&discover(&dir).unwrap()), &TableNotes::default());
    assert!(
        md.contains(
            "- SL seq2seq > SL mlp (HoG + geometry): 0.660 vs 0.660, **does not hold**: a tie"
        ),
        "{md}"
    );
}

/// `ensembles/<name>.<split>.json` (the `eval --json` of an ensemble) appear under their
/// dataset with the members' mean test UAS from their runs' summaries.
#[test]
fn ensembles_are_reported_against_their_members() {
    use aggrevated::report::ensembles;
    let dir = temp_dir("report-ensembles");
    fixture(&dir);
    let d = dir.join("synthetic");
    let models: Vec<String> = ["sl-seq2seq-geometry-s1", "sl-rl-seq2seq-geometry-s1"]
        .iter()
        .map(|m| d.join(format!("{m}.model")).display().to_string())
        .collect();
    let e = d.join("ensembles");
    std::fs::create_dir_all(&e).unwrap();
    let put = |file: &str, split: &str, uas: f64, models: &[String]| {
        let v = serde_json::json!({"uas": uas, "split": split, "models": models, "members": models.len()});
        std::fs::write(e.join(file), v.to_string()).unwrap();
    };
    put("sl-pair.test.json", "test", 0.7, &models);
    put("sl-pair.validation.json", "validation", 0.72, &models);
    let found = ensembles::discover(&dir).unwrap();
    assert_eq!(found.len(), 1);
    let r = &found[0];
    assert_eq!(
        (r.dataset.as_str(), r.name.as_str(), r.members),
        ("synthetic", "sl-pair", 2)
    );
    // Members alone: test 0.66 and 0.61.
    assert!((r.members_test - 0.635).abs() < 1e-12, "{r:?}");
    let md = markdown(
        &rows(&discover(&dir).unwrap()),
        &TableNotes {
            ensembles: found.clone(),
            ..TableNotes::default()
        },
    );
    assert!(
        md.contains("| sl-pair | 2 | 0.700 | 0.635 | +0.065 | 0.720 |"),
        "{md}"
    );
    assert!(md.find("### Ensembles") > md.find("## synthetic"), "{md}");
    assert_eq!(md.matches("### Ensembles").count(), 1);
    // The whole report still reads the runs (the ensembles folder is not a dataset of runs).
    assert_eq!(discover(&dir).unwrap().len(), 8);

    // A validation file of other models, or a mislabelled split, is an error naming the file.
    put("sl-pair.validation.json", "validation", 0.72, &models[..1]);
    let err = ensembles::discover(&dir).unwrap_err().to_string();
    assert!(
        err.contains("sl-pair.test.json") && err.contains("differ"),
        "{err}"
    );
    put("sl-pair.validation.json", "test", 0.72, &models);
    let err = ensembles::discover(&dir).unwrap_err().to_string();
    assert!(
        err.contains("sl-pair.validation.json") && err.contains("split"),
        "{err}"
    );
}
