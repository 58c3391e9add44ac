//! A CROHME-shaped directory with one good expression and several broken ones: the import
//! reads the good one, and reports each bad file with its place and reason instead of stopping.

use std::fs;
use std::path::Path;

use aggrevated::algebra::crohme::read_crohme;

const INK: &str = r#"<ink xmlns="http://www.w3.org/2003/InkML">
<annotation type="truth">$x+1$</annotation>
<annotation type="writer">w1</annotation>
<trace id="0">0 0, 10 10</trace>
<trace id="1">12 5, 18 5</trace>
<trace id="2">15 2, 15 8</trace>
<trace id="3">22 0, 22 10,</trace>
</ink>
"#;

const LG: &str = "# IUD, t\nO, x_1, x, 1.0, 0\nO, +_1, +, 1.0, 1, 2\nO, 1_1, 1, 1.0, 3\n\nR, x_1, +_1, Right, 1.0\nR, +_1, 1_1, Right, 1.0\n";

fn write(dir: &Path, name: &str, ink: &str, lg: Option<&str>) {
    fs::write(dir.join("inkml/T").join(format!("{name}.inkml")), ink).unwrap();
    if let Some(lg) = lg {
        fs::write(dir.join("lg/T_lg").join(format!("{name}.lg")), lg).unwrap();
    }
}

#[test]
fn bad_files_are_reported_and_skipped() {
    let dir = std::env::temp_dir().join(format!("aggrevated-malformed-{}", std::process::id()));
    fs::create_dir_all(dir.join("inkml/T")).unwrap();
    fs::create_dir_all(dir.join("lg/T_lg")).unwrap();
    write(&dir, "a_good", INK, Some(LG));
    write(&dir, "b_truncated", &INK[..INK.len() / 2], Some(LG));
    write(
        &dir,
        "c_missing_trace",
        INK,
        Some(&LG.replace("1.0, 3\n", "1.0, 9\n")),
    );
    write(
        &dir,
        "d_empty_trace",
        &INK.replace("22 0, 22 10,", " , "),
        Some(LG),
    );
    write(
        &dir,
        "e_unknown_relation",
        INK,
        Some(&LG.replace("+_1, 1_1, Right", "+_1, 1_1, Beside")),
    );
    write(&dir, "f_no_label_graph", INK, None);
    write(
        &dir,
        "g_bad_number",
        &INK.replace("12 5", "12 five"),
        Some(LG),
    );
    write(
        &dir,
        "h_two_roots",
        INK,
        Some(&LG.replace("R, +_1, 1_1, Right, 1.0\n", "")),
    );

    let imp = read_crohme(&dir, false).unwrap();
    assert_eq!(imp.expressions.len(), 1);
    let good = &imp.expressions[0];
    assert_eq!((good.id.as_str(), good.writer.as_str()), ("T/a_good", "w1"));
    assert_eq!(good.tree.heads(), &[2, 0, 2]);

    let reasons: Vec<(String, String)> = imp
        .skipped
        .iter()
        .map(|(f, e)| {
            (
                f.file_stem().unwrap().to_string_lossy().to_string(),
                e.to_string(),
            )
        })
        .collect();
    for (f, e) in &reasons {
        eprintln!("{f}: {e}");
    }
    let expect = [
        ("b_truncated", "b_truncated.inkml:", "XML"),
        ("c_missing_trace", "c_missing_trace.lg:4:", "trace 9"),
        ("d_empty_trace", "d_empty_trace.lg:4:", "no points"),
        (
            "e_unknown_relation",
            "e_unknown_relation.lg:7:",
            "unknown relation \"Beside\"",
        ),
        ("f_no_label_graph", "f_no_label_graph.lg", "No such file"),
        ("g_bad_number", "g_bad_number.inkml:5:", "not a number"),
        ("h_two_roots", "h_two_roots.lg:", "2 roots"),
    ];
    assert_eq!(reasons.len(), expect.len());
    for ((f, e), (name, place, why)) in reasons.iter().zip(expect) {
        assert_eq!(f, name);
        assert!(e.contains(place) && e.contains(why), "{f}: {e}");
    }
    fs::remove_dir_all(&dir).unwrap();
}
