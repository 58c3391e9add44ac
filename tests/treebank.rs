//! Treebank parsing end to end: `train --data <UD directory>`, `parse` of CoNLL-U and of
//! tokenised text, `eval` of what it wrote; on a generated toy treebank (subtyped relations,
//! non-projective sentences, multiword tokens), and the shipped-data checks on English-EWT.

use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aggrevated"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("aggrevated-tb-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// One word line of the toy treebank.
struct Word {
    form: String,
    upos: &'static str,
    head: usize,
    rel: &'static str,
}

const SUBJ: [&str; 6] = ["kelon", "mapon", "tiron", "sudon", "belon", "rakon"];
const OBJ: [&str; 6] = ["fumon", "galon", "hizon", "jokon", "lemon", "niron"];
const VERBS: [&str; 5] = ["dovet", "kalet", "somet", "pinet", "ruvet"];
const ADJ: [&str; 4] = ["brik", "selik", "tomik", "vanik"];

/// A noun phrase starting at position `at` (1-based): determiner, maybe an adjective, the
/// noun; the noun's position and the words (the noun's head and relation set by the caller).
fn noun_phrase(rng: &mut StdRng, nouns: &[&str], at: usize) -> (usize, Vec<Word>) {
    let mut w = vec![Word {
        form: ["la", "le"][rng.random_range(0..2)].into(),
        upos: "DET",
        head: 0,
        rel: "det",
    }];
    if rng.random_bool(0.4) {
        w.push(Word {
            form: ADJ[rng.random_range(0..ADJ.len())].into(),
            upos: "ADJ",
            head: 0,
            rel: "amod",
        });
    }
    let noun = at + w.len();
    for x in &mut w {
        x.head = noun;
    }
    w.push(Word {
        form: nouns[rng.random_range(0..nouns.len())].into(),
        upos: "NOUN",
        head: 0,
        rel: "_",
    });
    (noun, w)
}

/// A sentence: subject NP, verb (passive ones end in -etu and take nsubj:pass), object NP,
/// maybe a prepositional phrase on the object (nmod) or, extraposed past the object, on the
/// subject (non-projective); a full stop.
fn sentence(rng: &mut StdRng) -> Vec<Word> {
    let (subj, mut w) = noun_phrase(rng, &SUBJ, 1);
    let verb = w.len() + 1;
    let passive = rng.random_bool(0.3);
    let v = VERBS[rng.random_range(0..VERBS.len())];
    w[subj - 1].head = verb;
    w[subj - 1].rel = if passive { "nsubj:pass" } else { "nsubj" };
    w.push(Word {
        form: if passive { format!("{v}u") } else { v.into() },
        upos: "VERB",
        head: 0,
        rel: "root",
    });
    let (obj, np) = noun_phrase(rng, &OBJ, verb + 1);
    w.extend(np);
    w[obj - 1].head = verb;
    w[obj - 1].rel = if passive { "obl:agent" } else { "obj" };
    let pp = rng.random_range(0..4);
    if pp >= 2 {
        let case = w.len() + 1;
        w.push(Word {
            form: ["de", "su"][rng.random_range(0..2)].into(),
            upos: "ADP",
            head: 0,
            rel: "case",
        });
        let (noun, np) = noun_phrase(rng, &SUBJ, case + 1);
        w.extend(np);
        w[case - 1].head = noun;
        // pp == 3: the phrase belongs to the subject, across the verb's arcs.
        w[noun - 1].head = if pp == 3 { subj } else { obj };
        w[noun - 1].rel = "nmod";
    }
    w.push(Word {
        form: ".".into(),
        upos: "PUNCT",
        head: verb,
        rel: "punct",
    });
    w
}

/// `n` sentences as CoNLL-U; a preposition `de` followed by `la` is written as the multiword
/// token `della` over both.
fn conllu(rng: &mut StdRng, n: usize, split: &str) -> String {
    let mut out = String::new();
    for i in 0..n {
        let words = sentence(rng);
        writeln!(out, "# sent_id = {split}-{}", i + 1).unwrap();
        let text: Vec<&str> = words.iter().map(|w| w.form.as_str()).collect();
        writeln!(out, "# text = {}", text.join(" ")).unwrap();
        for (k, w) in words.iter().enumerate() {
            let id = k + 1;
            if w.form == "de" && words.get(k + 1).is_some_and(|n| n.form == "la") {
                writeln!(out, "{id}-{}\tdella\t_\t_\t_\t_\t_\t_\t_\t_", id + 1).unwrap();
            }
            writeln!(
                out,
                "{id}\t{}\t{}\t{}\t_\t_\t{}\t{}\t_\t_",
                w.form, w.form, w.upos, w.head, w.rel
            )
            .unwrap();
        }
        out.push('\n');
    }
    out
}

/// The toy treebank in `dir`, under UD's file names.
fn toy_treebank(dir: &Path) {
    let mut rng = StdRng::seed_from_u64(7);
    for (split, n) in [("train", 240), ("dev", 40), ("test", 40)] {
        std::fs::write(
            dir.join(format!("xx_toy-ud-{split}.conllu")),
            conllu(&mut rng, n, split),
        )
        .unwrap();
    }
}

fn train_toy(dir: &Path, model: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "train",
        "--data",
        dir.to_str().unwrap(),
        "--out",
        model.to_str().unwrap(),
        "--iterations",
        "300",
        "--set",
        "policy.hidden=32",
        "--set",
        "algo.episodes=16",
        "--set",
        "algo.adam.lr=0.005",
        "--set",
        "eval_every=25",
        "--set",
        "words.word_dim=16",
        "--json",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

#[test]
fn a_toy_treebank_trains_parses_and_scores_as_eval_scores() {
    let dir = scratch("toy");
    toy_treebank(&dir);
    let model = dir.join("toy.model");
    let o = train_toy(&dir, &model, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    for key in ["uas", "las"] {
        for split in ["train", "validation", "test"] {
            assert!(v[key][split].as_f64().is_some(), "{key}.{split} in {v}");
        }
    }
    assert_eq!(v["treebank"], "xx_toy");
    assert_eq!(v["policy"], "bilstm");
    // The toy grammar is learnable: well above chance, and labelled nearly as well.
    let (uas, las) = (
        v["uas"]["test"].as_f64().unwrap(),
        v["las"]["test"].as_f64().unwrap(),
    );
    assert!(uas > 0.9, "test UAS {uas}");
    assert!(las > 0.85, "test LAS {las}");

    // `parse` of the dev file writes what training scored, multiword lines kept.
    let dev = dir.join("xx_toy-ud-dev.conllu");
    let pred = dir.join("dev.pred.conllu");
    let o = run(&[
        "parse",
        "--model",
        model.to_str().unwrap(),
        dev.to_str().unwrap(),
        "--out",
        pred.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let written = std::fs::read_to_string(&pred).unwrap();
    let gold = std::fs::read_to_string(&dev).unwrap();
    let ranges = |t: &str| t.lines().filter(|l| l.contains("\tdella\t")).count();
    assert!(ranges(&gold) > 0);
    assert_eq!(ranges(&written), ranges(&gold));
    let o = run(&[
        "eval",
        "--gold",
        dev.to_str().unwrap(),
        "--pred",
        pred.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(e["uas"], v["uas"]["validation"]);
    assert_eq!(e["las"], v["las"]["validation"]);

    // Tokenised text: one sentence a line, one root each (eval validates that).
    let text = dir.join("new.txt");
    std::fs::write(
        &text,
        "la kelon dovet le fumon .\n\nle brik mapon kaletu la galon su la tiron .\n",
    )
    .unwrap();
    let out = dir.join("new.conllu");
    let o = run(&[
        "parse",
        "--model",
        model.to_str().unwrap(),
        text.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&[
        "eval",
        "--gold",
        out.to_str().unwrap(),
        "--pred",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let parsed = std::fs::read_to_string(&out).unwrap();
    assert_eq!(parsed.matches("# text = ").count(), 2);
    let roots = parsed
        .lines()
        .filter(|l| l.split('\t').nth(6) == Some("0"))
        .count();
    assert_eq!(roots, 2, "{parsed}");

    // The throughput benchmark parses the test file both ways, to the same bytes.
    let o = run(&[
        "bench",
        "parse",
        "--model",
        model.to_str().unwrap(),
        "--data",
        dir.to_str().unwrap(),
        "--repeats",
        "1",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let b: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(b["identical"], true);
    assert_eq!(b["sentences"], 40);
    assert!(b["words_per_second"].as_f64().unwrap() > 0.0);
}

#[test]
fn treebank_errors_name_the_place() {
    let dir = scratch("errors");
    toy_treebank(&dir);
    std::fs::remove_file(dir.join("xx_toy-ud-dev.conllu")).unwrap();
    let o = train_toy(&dir, &dir.join("m.model"), &[]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("no *-ud-dev.conllu"), "{}", stderr(&o));

    let dir = scratch("mlp");
    toy_treebank(&dir);
    let o = train_toy(&dir, &dir.join("m.model"), &["--policy", "mlp"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("needs the bilstm policy"),
        "{}",
        stderr(&o)
    );

    let o = train_toy(&dir, &dir.join("m.model"), &["--set", "words.word_dim=0"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("words.word_dim"), "{}", stderr(&o));
}

#[test]
fn the_preset_prints_and_reads_back() {
    let dir = scratch("preset");
    toy_treebank(&dir);
    let o = run(&["train", "--data", dir.to_str().unwrap(), "--print-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    assert!(
        text.contains("[words]") && text.contains("kind = \"bilstm\""),
        "{text}"
    );
    let file = dir.join("ud.toml");
    std::fs::write(&file, &text).unwrap();
    let o = run(&[
        "train",
        "--data",
        dir.to_str().unwrap(),
        "--config",
        file.to_str().unwrap(),
        "--print-config",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8(o.stdout).unwrap(), text);
}

/// Every treebank preset reads and validates; `configs/ud/default.toml` is the built-in default.
#[test]
fn the_treebank_presets_read_and_validate() {
    use aggrevated::imitation::ConfigFile;
    use aggrevated::treebank::TreebankConfig;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/ud");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let file = ConfigFile::read(&path).unwrap();
        let source = file.source().clone();
        let c = TreebankConfig::from_file(file, None).unwrap_or_else(|e| panic!("{e}"));
        c.check_in(&source)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        n += 1;
    }
    assert!(n >= 2);
    let builtin = TreebankConfig::from_file(TreebankConfig::preset_file().unwrap(), None).unwrap();
    let file = ConfigFile::read(&dir.join("default.toml")).unwrap();
    assert_eq!(TreebankConfig::from_file(file, None).unwrap(), builtin);
}
