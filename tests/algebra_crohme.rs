//! The CROHME loader and conversion against the reference files of `../shared/data/crohme`.
//! Skips (with a printed reason) where the data is absent.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};

use aggrevated::algebra::crohme::read_crohme;
use aggrevated::algebra::lg::{read_lg, Relation};
use aggrevated::algebra::InkExpression;

fn crohme_dir() -> Option<PathBuf> {
    let d = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/data/crohme"
    ));
    if d.join("derived/deps_operator_xmin.tsv").exists() {
        Some(d)
    } else {
        eprintln!("skipping: CROHME data not found at {}", d.display());
        None
    }
}

struct RefRow {
    class: String,
    lg_id: String,
    strokes: String,
    head: usize,
    label: String,
    srt_head: usize,
    srt_label: String,
}

fn read_reference(d: &Path) -> Vec<(String, bool, Vec<RefRow>)> {
    let text = std::fs::read_to_string(d.join("derived/deps_operator_xmin.tsv")).unwrap();
    let mut out = Vec::new();
    for block in text.split("\n\n").filter(|b| !b.trim().is_empty()) {
        let mut id = String::new();
        let mut proj = false;
        let mut rows = Vec::new();
        for (k, line) in block.lines().enumerate() {
            if let Some(v) = line.strip_prefix("# id = ") {
                id = v.to_string();
            } else if let Some(v) = line.strip_prefix("# projective = ") {
                proj = v == "1";
            } else if !line.starts_with('#') {
                let f: Vec<&str> = line.split('\t').collect();
                assert_eq!(f.len(), 8, "{id}: {line}");
                assert_eq!(
                    f[0].parse::<usize>().unwrap(),
                    rows.len() + 1,
                    "{id} line {k}"
                );
                rows.push(RefRow {
                    class: f[1].into(),
                    lg_id: f[2].into(),
                    strokes: f[3].into(),
                    head: f[4].parse().unwrap(),
                    label: f[5].into(),
                    srt_head: f[6].parse().unwrap(),
                    srt_label: f[7].into(),
                });
            }
        }
        out.push((id, proj, rows));
    }
    out
}

fn mismatch(e: &InkExpression, rows: &[RefRow]) -> Option<String> {
    if e.symbols.len() != rows.len() {
        return Some(format!(
            "{} symbols, reference {}",
            e.symbols.len(),
            rows.len()
        ));
    }
    for (p, (s, r)) in e.symbols.iter().zip(rows).enumerate() {
        let d = p + 1;
        let got = (
            s.class.as_str(),
            s.source_id.as_str(),
            s.trace_ids.join(","),
            e.tree.head(d),
            e.tree.label(d).unwrap(),
            e.layout_heads[p],
            e.layout_labels[p].as_str(),
        );
        let want = (
            r.class.as_str(),
            r.lg_id.as_str(),
            r.strokes.clone(),
            r.head,
            r.label.as_str(),
            r.srt_head,
            r.srt_label.as_str(),
        );
        if got != want {
            return Some(format!("position {d}: got {got:?}, reference {want:?}"));
        }
    }
    None
}

#[test]
fn reproduces_reference_conversion_and_counts() {
    let Some(d) = crohme_dir() else { return };
    let t = std::time::Instant::now();
    let imp = read_crohme(&d, false).unwrap();
    eprintln!(
        "read {} expressions, skipped {} in {:.2?}",
        imp.expressions.len(),
        imp.skipped.len(),
        t.elapsed()
    );
    for (f, e) in &imp.skipped {
        eprintln!("skipped {}: {e}", f.display());
    }
    assert!(imp.skipped.is_empty());
    let by_id: HashMap<&str, &InkExpression> =
        imp.expressions.iter().map(|e| (e.id.as_str(), e)).collect();

    // Exact reproduction of every reference tree.
    let reference = read_reference(&d);
    assert_eq!(reference.len(), 2132);
    let mut bad = Vec::new();
    for (id, proj, rows) in &reference {
        let e = by_id
            .get(id.as_str())
            .unwrap_or_else(|| panic!("{id} not imported"));
        if let Some(m) = mismatch(e, rows) {
            bad.push(format!("{id}: {m}"));
        } else if e.reference_projective() != *proj {
            bad.push(format!(
                "{id}: projective {} vs {proj}",
                e.reference_projective()
            ));
        }
    }
    assert!(
        bad.is_empty(),
        "{} mismatches, first: {:?}",
        bad.len(),
        &bad[..bad.len().min(5)]
    );

    // The manifest's projectivity flags.
    let manifest = std::fs::read_to_string(d.join("manifest.tsv")).unwrap();
    let mut flags = 0;
    for line in manifest.lines().skip(1) {
        let f: Vec<&str> = line.split('\t').collect();
        let e = by_id[format!("{}/{}", f[0], f[1]).as_str()];
        assert_eq!(e.reference_projective(), f[6] == "1", "{}", e.id);
        assert_eq!(e.writer, f[2], "{}", e.id);
        assert_eq!(e.symbols.len(), f[3].parse::<usize>().unwrap(), "{}", e.id);
        flags += 1;
    }
    assert_eq!(flags, 2132);

    // Counts of CONVERSION.md.
    let ex = &imp.expressions;
    assert_eq!(ex.len(), 2132);
    assert_eq!(ex.iter().map(|e| e.symbols.len()).sum::<usize>(), 21_102);
    let classes: BTreeSet<&str> = ex
        .iter()
        .flat_map(|e| e.symbols.iter().map(|s| s.class.as_str()))
        .collect();
    assert_eq!(classes.len(), 101);
    let mut sizes: Vec<usize> = ex.iter().map(|e| e.symbols.len()).collect();
    sizes.sort();
    assert_eq!(
        (sizes[0], sizes[sizes.len() - 1], sizes[sizes.len() / 2]),
        (1, 48, 8)
    );
    assert_eq!(ex.iter().filter(|e| e.reference_projective()).count(), 1578);
    // Documented disagreement: the reference flag counts "no crossing arcs"; five fractions
    // pass it but are not projective with the root arc, so arc-eager cannot build them.
    let strict_only: Vec<&str> = ex
        .iter()
        .filter(|e| e.reference_projective() && !e.tree.is_projective())
        .map(|e| e.id.as_str())
        .collect();
    assert_eq!(
        strict_only,
        [
            "MathBrush/2009212-1031-128",
            "MathBrush/2009212-952-60",
            "MathBrush/200924-1312-144",
            "MathBrush/200924-1312-222",
            "MathBrush/200926-1550-43"
        ]
    );
    assert!(ex
        .iter()
        .all(|e| !e.tree.is_projective() || e.reference_projective()));
    let mut alg: BTreeMap<&str, usize> = BTreeMap::new();
    for e in ex.iter().filter(|e| e.is_algebra_equation()) {
        *alg.entry(e.id.split('/').next().unwrap()).or_default() += 1;
    }
    assert_eq!(alg.values().sum::<usize>(), 410);
    let want: BTreeMap<&str, usize> = [
        ("HAMEX", 212),
        ("MfrDB", 88),
        ("expressmatch", 52),
        ("KAIST", 29),
        ("MathBrush", 29),
    ]
    .into();
    assert_eq!(alg, want);
    let mut edges: BTreeMap<&str, usize> = BTreeMap::new();
    for e in ex {
        for l in &e.layout_labels {
            *edges.entry(l.as_str()).or_default() += 1;
        }
    }
    let want: BTreeMap<&str, usize> = [
        ("ROOT", 2132),
        ("Right", 13_865),
        ("Sup", 1461),
        ("Below", 1111),
        ("Above", 1064),
        ("Sub", 993),
        ("Inside", 476),
    ]
    .into();
    assert_eq!(edges, want);
}

#[test]
fn inside_cleaning_on_real_files() {
    let Some(d) = crohme_dir() else { return };
    let (mut dropped, mut files) = (0, 0);
    for (_, _, lg) in aggrevated::algebra::crohme::list_files(&d).unwrap() {
        let g = read_lg(&lg).unwrap();
        let (kept, k) = g.clean_inside();
        dropped += k;
        files += usize::from(k > 0);
        assert!(kept.iter().all(|e| e.relation != Relation::Inside
            || !kept
                .iter()
                .any(|f| f.child == e.child && f.relation == Relation::Right)));
        g.layout_tree().unwrap();
    }
    eprintln!("dropped {dropped} redundant Inside edges in {files} files");
    assert_eq!(dropped, 255);
}
