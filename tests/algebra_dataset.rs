//! Prepared CROHME benchmarks: sizes, writer-disjoint splits, save/load round trip and load time.
//! Skips (with a printed reason) where `../shared/data/crohme` is absent.

use std::collections::HashMap;
use std::path::PathBuf;
use std::time::Instant;

use aggrevated::algebra::crohme::read_crohme;
use aggrevated::algebra::dataset::{
    from_crohme, nearest_centroid_accuracy, nearest_neighbour_accuracy, to_conllu, Benchmark,
    Dataset, Split, SplitScheme,
};
use aggrevated::algebra::features::Featurizer;

fn crohme_dir() -> Option<PathBuf> {
    let d = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/crohme"
    ));
    if d.join("inkml").exists() {
        Some(d)
    } else {
        eprintln!("skipping: CROHME data not found at {}", d.display());
        None
    }
}

fn check_writer_disjoint(ds: &Dataset) {
    let mut of: HashMap<&str, Split> = HashMap::new();
    for e in &ds.expressions {
        assert_eq!(
            *of.entry(&e.writer).or_insert(e.split),
            e.split,
            "writer {} in two splits",
            e.writer
        );
    }
}

#[test]
fn benchmarks_round_trip_and_load_fast() {
    let Some(d) = crohme_dir() else { return };
    let imp = read_crohme(&d, false).unwrap();
    let fz = Featurizer::default();
    let tmp = std::env::temp_dir().join(format!("aggrevated-ds-{}", std::process::id()));
    // (benchmark, expressions, strictly projective ones: arc-eager builds them unlifted)
    for (b, n, strict) in [
        (Benchmark::CrohmeEquations, 410, 410),
        (Benchmark::CrohmeProjective, 1578, 1573),
    ] {
        let t = Instant::now();
        let ds = from_crohme(&imp, b, "crohme", (1, SplitScheme::Writer), &fz, false).unwrap();
        let built = t.elapsed();
        assert_eq!(ds.expressions.len(), n);
        assert!(ds.expressions.iter().all(|e| !e.tree.has_crossing_arcs()));
        assert_eq!(
            ds.expressions.iter().filter(|e| e.is_projective()).count(),
            strict
        );
        assert!(ds
            .expressions
            .iter()
            .all(|e| e.symbols.iter().all(|s| s.features.len() == 329)));
        check_writer_disjoint(&ds);
        let sz = ds.split_sizes();
        eprintln!(
            "{}: {n} expressions, {} symbols, splits {sz:?}, built in {built:.2?}",
            b.name(),
            ds.meta.symbols
        );
        for (got, want) in [(sz.train, 0.8), (sz.validation, 0.1), (sz.test, 0.1)] {
            let f = got as f64 / n as f64;
            assert!(
                (f - want).abs() < 0.04,
                "{} split share {f} vs {want}",
                b.name()
            );
        }
        // Same seed, same split; another seed, another split.
        let again = from_crohme(&imp, b, "crohme", (1, SplitScheme::Writer), &fz, false).unwrap();
        assert_eq!(again.expressions, ds.expressions);
        let other = from_crohme(&imp, b, "crohme", (2, SplitScheme::Writer), &fz, false).unwrap();
        assert_ne!(
            other
                .expressions
                .iter()
                .map(|e| e.split)
                .collect::<Vec<_>>(),
            ds.expressions.iter().map(|e| e.split).collect::<Vec<_>>()
        );

        let dir = tmp.join(b.name());
        ds.save(&dir).unwrap();
        let t = Instant::now();
        let back = Dataset::load(&dir).unwrap();
        let load = t.elapsed();
        eprintln!("{}: loaded in {load:.2?}", b.name());
        assert!(load.as_secs_f64() < 1.0, "loading took {load:?}");
        assert_eq!(back.meta, ds.meta);
        assert_eq!(back.expressions, ds.expressions);
        assert_eq!(back.images(3).unwrap(), ds.images(3).unwrap());

        let (acc, m) = nearest_centroid_accuracy(&ds, Split::Test, true);
        let (acc1, _) = nearest_neighbour_accuracy(&ds, Split::Test);
        eprintln!(
            "{}: test symbol accuracy on HoG ({m} symbols): nearest centroid {acc:.3}, 1-NN {acc1:.3}",
            b.name()
        );
        assert!(acc1 > acc);

        // CoNLL-U export: one sentence per expression with the reference ids and the gold arcs.
        let conllu = to_conllu(&ds);
        let blocks: Vec<&str> = conllu
            .split("\n\n")
            .filter(|b| !b.trim().is_empty())
            .collect();
        assert_eq!(blocks.len(), n);
        for (blk, e) in blocks.iter().zip(&ds.expressions) {
            assert_eq!(blk.lines().next().unwrap(), format!("# sent_id = {}", e.id));
            let heads: Vec<usize> = blk
                .lines()
                .filter(|l| !l.starts_with('#'))
                .map(|l| l.split('\t').nth(6).unwrap().parse().unwrap())
                .collect();
            assert_eq!(heads, e.tree.heads());
        }
        // Far above chance (1/101) and far from perfect: real handwriting.
        assert!(acc > 0.4 && acc < 0.95, "{acc}");
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn crohme_algebra_adds_training_data_and_keeps_the_equations_evaluation_splits() {
    let Some(d) = crohme_dir() else { return };
    let imp = read_crohme(&d, false).unwrap();
    let fz = Featurizer::default();
    let eq = from_crohme(
        &imp,
        Benchmark::CrohmeEquations,
        "crohme",
        (1, SplitScheme::Writer),
        &fz,
        false,
    )
    .unwrap();
    let alg = from_crohme(
        &imp,
        Benchmark::CrohmeAlgebra,
        "crohme",
        (1, SplitScheme::Writer),
        &fz,
        false,
    )
    .unwrap();
    let ids = |ds: &Dataset, s: Split| {
        let mut v: Vec<String> = ds.split(s).map(|e| e.id.clone()).collect();
        v.sort();
        v
    };
    assert_eq!(ids(&alg, Split::Validation), ids(&eq, Split::Validation));
    assert_eq!(ids(&alg, Split::Test), ids(&eq, Split::Test));
    let train = ids(&alg, Split::Train);
    assert!(ids(&eq, Split::Train).iter().all(|i| train.contains(i)));
    assert_eq!((alg.expressions.len(), train.len()), (1164, 1075));
    assert!(alg.expressions.iter().all(|e| e.is_projective()));
    check_writer_disjoint(&alg);
}
