//! Tests of the experiment pipeline on the shipped synthetic set.

use super::*;
use crate::algebra::convert::DEP_LABELS;
use crate::algebra::dataset::Dataset;
use crate::imitation::train::{eval_seed, evaluate, TrainOptions};
use crate::imitation::{Algo, AlgoConfig, PolicyKind, TrainConfig};
use crate::parsing::{GeometryJitter, ParsingConfig, ParsingTask};

/// A small run of `algo`: 8 episodes (none for the random baseline), one thread.
fn small(algo: Algo, iterations: usize, parsing: ParsingConfig) -> CheckedParserConfig {
    let mut algo = AlgoConfig::default_for(algo);
    algo.set_episodes(8).ok();
    ParserConfig {
        train: TrainConfig {
            iterations,
            threads: 1,
            policy: PolicyKind::Mlp { hidden: vec![16] },
            algo,
            ..TrainConfig::default()
        },
        parsing,
        ..ParserConfig::default()
    }
    .check()
    .unwrap()
}

#[test]
fn paper_geometry_adds_geometry_to_the_papers_items() {
    let seq2seq = PolicyKind::named("seq2seq").unwrap();
    let mlp = PolicyKind::named("mlp").unwrap();
    let s = Features::PaperGeometry.set(&seq2seq);
    assert_eq!(s, Features::Paper.set(&seq2seq).with_geometry());
    assert_eq!((s.stack, s.buffer, s.arcs, s.geometry), (1, 1, 1, true));
    let m = Features::PaperGeometry.set(&mlp);
    assert_eq!(m, Features::Geometry.set(&mlp));
    assert_eq!((m.stack, m.buffer, m.arcs), (3, 3, 3));
    let bilstm = Features::PaperGeometry.set(&PolicyKind::named("bilstm").unwrap());
    assert_eq!(bilstm, s.with_pointers());
}

/// Under geometry jitter the training UAS reported is of the training split as it is (the
/// jittered split is what training reads, not what it is scored on).
#[test]
fn jittered_training_reports_the_clean_training_uas() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic"));
    let ds = Dataset::load(dir).unwrap();
    let parsing = ParsingConfig {
        geometry_jitter: 0.3,
        ..ParsingConfig::default()
    };
    let cfg = small(Algo::Aggrevated, 3, parsing);
    let (features, appearance) = (Features::Geometry, Appearance::Gold);
    let options = TrainOptions::default();
    let (outcome, _) =
        train_parser(&ds, &cfg, features, appearance, None, &options, |_| {}).unwrap();
    let policy = &cfg.train.policy;
    let splits = parsing_splits(&ds, features.set(policy), appearance, None).unwrap();
    let policy = policy.architecture(&splits.train).unwrap();
    let policy = policy.build::<f32>().unwrap();
    let score = |task: &ParsingTask| {
        let p = &outcome.best_params;
        evaluate(task, policy.as_ref(), p, cfg.train.algo(), eval_seed(1), 1).unwrap()
    };
    assert_eq!(outcome.train, score(&splits.train));
    let jittered = splits
        .train
        .clone()
        .with_jitter(GeometryJitter { scale: 0.3 })
        .unwrap();
    assert_ne!(outcome.train, score(&jittered));
}

#[test]
fn labels_widen_the_actions_except_for_the_random_baseline() {
    let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic"));
    let ds = Dataset::load(dir).unwrap();
    let labels = crate::parsing::FeatureOverrides {
        labels: true,
        ..Default::default()
    };
    let actions = |algo| {
        let parsing = ParsingConfig {
            features: labels,
            ..ParsingConfig::default()
        };
        let cfg = small(algo, 1, parsing);
        let options = TrainOptions::default();
        let (_, model) = train_parser(
            &ds,
            &cfg,
            Features::Geometry,
            Appearance::Gold,
            None,
            &options,
            |_| {},
        )
        .unwrap();
        model.header.actions.len()
    };
    let n = system(labels.apply(Features::Geometry.set(&PolicyKind::Mlp { hidden: vec![16] })))
        .num_actions();
    assert_eq!(n, 2 + 2 * DEP_LABELS.len());
    assert_eq!(actions(Algo::Sl), n);
    assert_eq!(actions(Algo::Random), 4, "uniform over the unlabelled ones");
}

/// Every preset in `configs/` reads and validates as a parsing config; `configs/default.toml`
/// is the default; each Table 1 preset names the algorithm and policy its file name says.
#[test]
fn the_presets_read_and_default_toml_is_the_default() {
    let root = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/configs"));
    let read = |p: &std::path::Path| {
        let file = crate::imitation::ConfigFile::read(p).unwrap();
        ParserConfig::from_file(file, None).unwrap_or_else(|e| panic!("{e}"))
    };
    assert_eq!(read(&root.join("default.toml")), ParserConfig::default());
    let mut n = 0;
    for dir in ["", "table1", "table1-paper"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let c = read(&path);
            c.clone()
                .check()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let stem = path.file_stem().unwrap().to_string_lossy().to_string();
            if !dir.is_empty() {
                let algo = c.train.algo().name();
                let policy = c.train.policy.name();
                assert!(
                    stem == format!("{algo}-{policy}")
                        || stem.starts_with(&format!("{algo}-{policy}-")),
                    "{}: {algo} {policy}",
                    path.display()
                );
            }
            n += 1;
        }
    }
    assert!(n >= 28, "{n} presets");
}

/// The parser's own sections are placed as the training keys are: at the key's line, and the
/// recognizer's section named once.
#[test]
fn section_errors_name_the_key_and_line() {
    use crate::imitation::ConfigFile;
    let text = "seed = 1\n[recognizer]\nepochs = 3\nmembers = 0\n[parsing]\ngeometry_jitter = -1\n";
    let f = ConfigFile::parse("t.toml", text).unwrap();
    let source = f.source().clone();
    let p = ParserConfig::from_file(f, None).unwrap();
    let e = p.clone().check_in(&source).unwrap_err().to_string();
    assert!(e.starts_with("t.toml:6: parsing.geometry_jitter: "), "{e}");
    let mut p = p;
    p.parsing.geometry_jitter = 0.0;
    let e = p.clone().check_in(&source).unwrap_err().to_string();
    // The section is named once, by the key (it read `config: recognizer: recognizer:`).
    assert_eq!(
        e,
        "t.toml:4: recognizer.members: members must be at least 1"
    );
    assert_eq!(
        p.check().unwrap_err().to_string(),
        "config: recognizer.members: members must be at least 1"
    );
}
