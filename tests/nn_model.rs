//! Model files: round trips, versions, dimensions, atomic writes.

use aggrevated::nn::*;
use std::path::PathBuf;

fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("aggrevated-nn-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn model() -> Model {
    let pol = Seq2SeqConfig {
        context_dim: 6,
        obs_dim: 4,
        hidden: 3,
        head: HeadConfig::Categorical { actions: 4 },
        pointers: 0,
        attention: false,
        embedding: None,
    }
    .build()
    .unwrap();
    let p: Vec<f32> = pol.init_params(1);
    let actions = ["shift", "reduce", "left-arc", "right-arc"]
        .map(String::from)
        .to_vec();
    Model::new(
        &pol,
        p,
        "parse-crohme",
        actions,
        serde_json::json!({"learner": "aggrevated", "seed": 1}),
    )
    .unwrap()
}

#[test]
fn round_trips_in_json_and_binary() {
    let d = tmpdir("rt");
    let m = model();
    for name in ["m.json", "m.bin"] {
        let path = d.join(name);
        m.save(&path).unwrap();
        let back = Model::load(&path).unwrap();
        assert_eq!(back, m);
        assert_eq!(back.header.task, "parse-crohme");
        let pol = back.policy().unwrap();
        assert_eq!(pol.num_params(), m.params.len());
        back.check_dims(4, 4).unwrap();
        assert!(back.check_dims(5, 4).is_err());
        assert!(back.check_dims(4, 3).is_err());
    }
    // The binary form is compact: about 4 bytes per parameter plus the header.
    let bin = std::fs::metadata(d.join("m.bin")).unwrap().len() as usize;
    assert!(bin < 4 * m.params.len() + 2000);
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn other_versions_and_mismatched_dimensions_are_errors() {
    let d = tmpdir("bad");
    let m = model();
    let path = d.join("m.json");
    m.save(&path).unwrap();
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    v["version"] = serde_json::json!(MODEL_VERSION + 1);
    std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    let e = Model::load(&path).unwrap_err().to_string();
    assert!(e.contains("version") && e.contains("m.json"), "{e}");

    // The dimension check behind the checksums (which name any edit first, model_checksums.rs):
    // of a version-1 file, written before them.
    v["version"] = serde_json::json!(1);
    v.as_object_mut().unwrap().remove("sha256");
    v["architecture"]["hidden"] = serde_json::json!(4);
    std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    let e = Model::load(&path).unwrap_err().to_string();
    assert!(e.contains("parameters"), "{e}");

    v["format"] = serde_json::json!("something-else");
    std::fs::write(&path, serde_json::to_vec(&v).unwrap()).unwrap();
    assert!(Model::load(&path)
        .unwrap_err()
        .to_string()
        .contains("not a policy file"));

    // A truncated binary file.
    let bin = d.join("m.bin");
    m.save(&bin).unwrap();
    let bytes = std::fs::read(&bin).unwrap();
    std::fs::write(&bin, &bytes[..bytes.len() - 3]).unwrap();
    assert!(Model::load(&bin).is_err());
    std::fs::write(&bin, &bytes[..bytes.len() - 4]).unwrap();
    assert!(Model::load(&bin).is_err(), "one parameter short");

    // Wrong action table, non-finite parameters.
    let pol = m.policy().unwrap();
    assert!(Model::new(
        pol.as_ref(),
        m.params.clone(),
        "t",
        vec!["a".into()],
        serde_json::Value::Null
    )
    .is_err());
    let mut p = m.params.clone();
    p[0] = f32::NAN;
    assert!(Model::new(pol.as_ref(), p, "t", vec![], serde_json::Value::Null).is_err());
    assert!(Model::load(&d.join("missing.bin")).is_err());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_failed_write_keeps_the_old_file() {
    let d = tmpdir("atomic");
    let m = model();
    let path = d.join("m.bin");
    m.save(&path).unwrap();
    let before = std::fs::read(&path).unwrap();
    // Saving into a directory that does not exist fails without touching anything.
    assert!(m.save(&d.join("nope").join("m.bin")).is_err());
    // Overwriting replaces the file whole.
    let mut m2 = m.clone();
    m2.params[0] += 1.0;
    m2.save(&path).unwrap();
    assert_ne!(std::fs::read(&path).unwrap(), before);
    assert_eq!(Model::load(&path).unwrap(), m2);
    std::fs::remove_dir_all(&d).unwrap();
}

/// A corrupt model file's error names the part at fault, not only the file: the header's
/// field (by its JSON path), the parameter count, the non-finite parameter and its block.
#[test]
fn corrupt_files_name_the_part_at_fault() {
    let d = tmpdir("part");
    let m = model();
    let path = d.join("m.bin");
    m.save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let magic = b"AGGREVATED-POLICY\n".len();
    let n = u64::from_le_bytes(bytes[magic..magic + 8].try_into().unwrap()) as usize;
    let mut head: serde_json::Value =
        serde_json::from_slice(&bytes[magic + 8..magic + 8 + n]).unwrap();
    let body = bytes[magic + 8 + n..].to_vec();
    // A checksummed file names the checksum's part first; the checks behind it still guard
    // version-1 files, which carry none, so the rest of this test reads those.
    let mut cut = bytes.clone();
    cut.truncate(bytes.len() - 8);
    std::fs::write(&path, &cut).unwrap();
    let e = Model::load(&path).unwrap_err().to_string();
    assert!(e.contains("m.bin: parameters: checksum mismatch"), "{e}");
    head["version"] = serde_json::json!(1);
    head.as_object_mut().unwrap().remove("sha256");
    let write = |head: &serde_json::Value, body: &[u8]| {
        let h = serde_json::to_vec(head).unwrap();
        let mut b = b"AGGREVATED-POLICY\n".to_vec();
        b.extend_from_slice(&(h.len() as u64).to_le_bytes());
        b.extend_from_slice(&h);
        b.extend_from_slice(body);
        std::fs::write(&path, b).unwrap();
        Model::load(&path).unwrap_err().to_string()
    };
    let mut h = head.clone();
    h["actions"][2] = serde_json::json!(7);
    let e = write(&h, &body);
    assert!(
        e.contains("m.bin: header: actions[2]: invalid type: integer"),
        "{e}"
    );
    let mut h = head.clone();
    h["num_params"] = serde_json::json!("many");
    let e = write(&h, &body);
    assert!(e.contains("m.bin: header: num_params: invalid type"), "{e}");
    let mut h = head.clone();
    h["architecture"]["hidden"] = serde_json::json!("x");
    let e = write(&h, &body);
    assert!(
        e.contains("m.bin: header: architecture: invalid type"),
        "{e}"
    );
    let e = write(&head, &body[..body.len() - 8]);
    let len = m.params.len();
    let want = format!(
        "m.bin: parameters: {} values, the architecture has {len}",
        len - 2
    );
    assert!(e.contains(&want), "{e}");
    let mut h = head.clone();
    h["num_params"] = serde_json::json!(len + 1);
    let e = write(&h, &body);
    assert!(e.contains("m.bin: header: num_params: "), "{e}");
    let mut nan = body.clone();
    nan[4 * (len - 1)..4 * len].copy_from_slice(&f32::NAN.to_le_bytes());
    let e = write(&head, &nan);
    assert!(
        e.contains(&format!("m.bin: parameter {} (block ", len - 1)),
        "{e}"
    );
    assert!(e.ends_with(") is not finite"), "{e}");
    std::fs::remove_dir_all(&d).unwrap();
}
