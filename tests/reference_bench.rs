//! `bench reference` writes a fixture that says what our policies compute on its batch; the
//! PyTorch reference (`scripts/reference/torch_reference.py`) checks itself against it, so the
//! fixture's parts must agree with one another and with the policies.

use std::path::Path;

use aggrevated::bench::reference::{run, ReferenceConfig};
use aggrevated::nn::Policy;

fn f32s(dir: &Path, name: &str) -> Vec<f32> {
    let b = std::fs::read(dir.join(name)).unwrap();
    b.chunks(4)
        .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

fn f64s(dir: &Path, name: &str) -> Vec<f64> {
    let b = std::fs::read(dir.join(name)).unwrap();
    b.chunks(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
        .collect()
}

#[test]
fn the_fixture_is_consistent_with_itself_and_the_policies() {
    let dir = std::env::temp_dir().join(format!("aggrevated-reference-{}", std::process::id()));
    let cfg = ReferenceConfig::smoke();
    let r = run(&cfg, &dir).unwrap();
    let h: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("fixture.json")).unwrap()).unwrap();
    let (k, t, te) = (
        cfg.k,
        h["steps"].as_u64().unwrap() as usize,
        h["context_steps"].as_u64().unwrap() as usize,
    );
    assert_eq!(h["episodes"].as_u64().unwrap() as usize, k);
    assert_eq!(f32s(&dir, "context.f32").len(), te * k * cfg.input_dim);
    assert_eq!(f32s(&dir, "obs.f32").len(), t * k * cfg.input_dim);
    assert_eq!(
        std::fs::read(dir.join("legal.u8")).unwrap().len(),
        t * k * cfg.actions
    );
    let lengths: Vec<usize> = h["lengths"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_u64().unwrap() as usize)
        .collect();
    assert_eq!(lengths.iter().sum::<usize>(), r.steps);
    for (name, n, init) in [
        (
            "seq2seq",
            r.seq2seq_params,
            Policy::<f32>::init_params(&cfg.seq2seq().build().unwrap(), cfg.seed),
        ),
        (
            "mlp",
            r.mlp_params,
            Policy::<f32>::init_params(&cfg.mlp().build().unwrap(), cfg.seed),
        ),
    ] {
        assert_eq!(h[name]["params"].as_u64().unwrap() as usize, n);
        assert_eq!(
            f32s(&dir, &format!("{name}_params.f32")),
            init,
            "{name}: the initial parameters"
        );
        let grad = f32s(&dir, &format!("{name}_grad.f32"));
        let rows = f32s(&dir, &format!("{name}_score_rows.f32"));
        let gram = f64s(&dir, &format!("{name}_gram.f64"));
        let sg = f64s(&dir, &format!("{name}_scores_g.f64"));
        assert_eq!(
            (grad.len(), rows.len(), gram.len(), sg.len()),
            (n, 2 * n, k * k, k)
        );
        assert!(
            grad.iter().any(|&g| g != 0.0),
            "{name}: a zero gradient checks nothing"
        );
        // Rows 0 and K-1 of S against the Gram matrix's diagonal and S g.
        for (i, row) in [(0, &rows[..n]), (k - 1, &rows[n..])] {
            let sq: f64 = row.iter().map(|&v| f64::from(v) * f64::from(v)).sum();
            let dot: f64 = row
                .iter()
                .zip(&grad)
                .map(|(&a, &b)| f64::from(a) * f64::from(b))
                .sum();
            assert!(
                (sq - gram[i * k + i]).abs() <= 1e-9 * sq.max(1.0),
                "{name}: row {i}'s norm"
            );
            assert!(
                (dot - sg[i]).abs() <= 1e-9 * dot.abs().max(1.0),
                "{name}: row {i} . g"
            );
        }
        let eta = h[name]["eta"].as_f64().unwrap();
        assert!(eta.is_finite() && eta > 0.0);
    }
    for t in [&r.seq2seq, &r.mlp] {
        assert!(t.regular_ms > 0.0 && t.natural_ms > 0.0);
    }
    // A fixture directory that is a file is an error, not a panic.
    let file = dir.join("fixture.json");
    assert!(run(&cfg, &file).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
}
