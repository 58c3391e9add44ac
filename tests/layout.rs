//! The architecture check: a file-level dependency graph of `src/`, read from the `crate::...`
//! and `super::...` paths of each file (comments stripped, `use crate::a::{b, c}` groups expanded
//! one level), each path resolved to the source file that defines the module. It reports
//!
//! 1. cycles between the top-level folders of `src/` (the top-level files error.rs, io.rs,
//!    checksum.rs, process.rs, lib.rs and main.rs are not folders and take no part),
//! 2. file-level cycles inside `src/imitation/` and `src/nn/` (strongly connected components of
//!    more than one file),
//! 3. any file of `src/imitation/` importing a file outside `imitation/` and `nn/` (the top-level
//!    files excepted): the core imports no application,
//! 4. source files over 600 lines, except the data table `src/algebra/synth/allographs.rs`.
//!
//! `cargo test --release --test layout` runs it alone; `-- --nocapture` prints the graph's size.
//! The scanner is deliberately plain (no parser): it sees a path written in a string literal too.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Top-level files of `src/`, outside the folder graph.
const TOP_FILES: [&str; 6] = ["error", "io", "checksum", "process", "lib", "main"];
/// Folders whose files must not import one another in a cycle.
const INNER: [&str; 2] = ["imitation", "nn"];
/// Files that are data tables, allowed over the line limit (relative to `src/`).
const DATA_TABLES: [&str; 1] = ["algebra/synth/allographs.rs"];
const MAX_LINES: usize = 600;

/// A module path: `["imitation", "learner"]`.
type ModPath = Vec<String>;
/// Files (relative to `src/`) and the files each one names.
type Graph = BTreeMap<PathBuf, BTreeSet<PathBuf>>;

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

// ---------------------------------------------------------------------------------------------
// Paths and names

/// `a/b/c.rs` as written in the report, whatever the platform's separator.
fn show(rel: &Path) -> String {
    let parts: Vec<String> = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    parts.join("/")
}

/// The position of a file name's suffix (`.rs` in `a.rs`), by pathlib's rule: the last dot,
/// neither the first character nor the last.
fn suffix_start(name: &str) -> Option<usize> {
    let i = name.rfind('.')?;
    (i > 0 && i < name.len() - 1).then_some(i)
}

fn stem(name: &str) -> &str {
    suffix_start(name).map_or(name, |i| &name[..i])
}

/// The module path of a file: `imitation/learners/sl.rs` is `[imitation, learners, sl]`,
/// `imitation/learners/mod.rs` is `[imitation, learners]`.
fn module_of(rel: &Path) -> ModPath {
    let mut parts: ModPath = rel
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if let Some(last) = parts.last_mut() {
        *last = stem(last).to_string();
        if last == "mod" {
            parts.pop();
        }
    }
    parts
}

/// The source file (relative to `src`) that defines module path `parts`: the longest prefix
/// with an `X.rs` or `X/mod.rs`, so an item's path resolves to its module's file.
fn file_of(src: &Path, parts: &[String]) -> Option<PathBuf> {
    for n in (1..=parts.len()).rev() {
        let dir: PathBuf = parts[..n - 1].iter().collect();
        let last = &parts[n - 1];
        let as_file = dir.join(format!("{}.rs", stem(last)));
        let as_dir = dir.join(last).join("mod.rs");
        for cand in [as_file, as_dir] {
            if src.join(&cand).exists() {
                return Some(cand);
            }
        }
    }
    None
}

/// The top-level folder of a file, or a top-level file's stem (`error`).
fn folder(rel: &Path) -> String {
    let parts: Vec<_> = rel.components().collect();
    let first = parts[0].as_os_str().to_string_lossy();
    if parts.len() > 1 {
        first.into_owned()
    } else {
        stem(&first).to_string()
    }
}

// ---------------------------------------------------------------------------------------------
// The scanner

/// A character of an identifier (the regex class `\w`).
fn is_word(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Python's `str.isspace`.
fn is_space(c: char) -> bool {
    c.is_whitespace() || ('\x1c'..='\x1f').contains(&c)
}

/// Text without `/* ... */` (not nested, first `*/` closes) and then without `//` to the end of
/// each line; as plain as that, strings included.
fn strip_comments(text: &str) -> String {
    let text = text.replace("\r\n", "\n").replace('\r', "\n");
    let mut rest = text.as_str();
    let mut kept = String::with_capacity(text.len());
    while let Some(open) = rest.find("/*") {
        match rest[open + 2..].find("*/") {
            Some(close) => {
                kept.push_str(&rest[..open]);
                rest = &rest[open + 2 + close + 2..];
            }
            None => break,
        }
    }
    kept.push_str(rest);
    // Lines as Python's `str.splitlines` breaks them.
    let breaks = [
        '\n', '\x0b', '\x0c', '\x1c', '\x1d', '\x1e', '\u{85}', '\u{2028}', '\u{2029}',
    ];
    kept.split(|c| breaks.contains(&c))
        .map(|line| line.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// A `{...}` group without nested braces starting at `chars[at]`: its contents and the index
/// after its `}`.
fn brace_group(chars: &[char], at: usize) -> Option<(String, usize)> {
    if chars.get(at) != Some(&'{') {
        return None;
    }
    let len = chars[at + 1..].iter().position(|&c| c == '{' || c == '}')?;
    let close = at + 1 + len;
    (chars[close] == '}').then(|| (chars[at + 1..close].iter().collect(), close + 1))
}

fn starts_with(chars: &[char], at: usize, word: &str) -> bool {
    (at..)
        .zip(word.chars())
        .all(|(i, w)| chars.get(i) == Some(&w))
}

/// The first segment of each entry of a use group: `b, c::d, E as F` gives `b`, `c`, `E as F`.
fn group_heads(group: &str) -> Vec<String> {
    group
        .split(',')
        .map(|g| g.trim_matches(is_space))
        .filter(|g| !g.is_empty())
        .map(|g| g.split("::").next().unwrap_or("").to_string())
        .collect()
}

/// The module paths that the text of the file at module path `me` names through `crate::` and
/// `super::`: `crate::a::b` (and `crate::a::{b, c::d}` as `a::b` and `a::c`), `super::x` from
/// `me[..len-1]`, each further leading `super` one level up; `crate::{a, b}` as `a` and `b`.
fn references(me: &[String], text: &str) -> Vec<ModPath> {
    let text = strip_comments(text);
    let chars: Vec<char> = text.chars().collect();
    let boundary = |i: usize| i == 0 || !is_word(chars[i - 1]);
    let mut out = Vec::new();
    // \b(crate|super)((?:::\w+)+)(::\{([^{}]*)\})?
    let mut i = 0;
    while i < chars.len() {
        let head = ["crate", "super"]
            .into_iter()
            .find(|h| boundary(i) && starts_with(&chars, i, h));
        let Some(head) = head else {
            i += 1;
            continue;
        };
        let mut j = i + head.len();
        let mut segs: Vec<String> = Vec::new();
        while starts_with(&chars, j, "::") && chars.get(j + 2).is_some_and(|&c| is_word(c)) {
            let start = j + 2;
            j = start;
            while chars.get(j).is_some_and(|&c| is_word(c)) {
                j += 1;
            }
            segs.push(chars[start..j].iter().collect());
        }
        if segs.is_empty() {
            i += 1;
            continue;
        }
        let group = if starts_with(&chars, j, "::") {
            brace_group(&chars, j + 2)
        } else {
            None
        };
        let mut base: ModPath = if head == "crate" {
            Vec::new()
        } else {
            me[..me.len().saturating_sub(1)].to_vec()
        };
        let mut segs = &segs[..];
        while head == "super" && segs.first().is_some_and(|s| s == "super") {
            base.pop();
            segs = &segs[1..];
        }
        base.extend(segs.iter().cloned());
        match group {
            Some((group, end)) => {
                for g in group_heads(&group) {
                    let mut path = base.clone();
                    path.push(g);
                    out.push(path);
                }
                j = end;
            }
            None => out.push(base),
        }
        i = j;
    }
    // \bcrate::\{([^{}]*)\}
    let mut i = 0;
    while i < chars.len() {
        if boundary(i) && starts_with(&chars, i, "crate::") {
            if let Some((group, end)) = brace_group(&chars, i + 7) {
                out.extend(group_heads(&group).into_iter().map(|g| vec![g]));
                i = end;
                continue;
            }
        }
        i += 1;
    }
    out
}

// ---------------------------------------------------------------------------------------------
// The graph and its cycles

/// Every `.rs` file under `dir`, relative to `src`.
fn rust_files(src: &Path, dir: &Path, out: &mut Vec<PathBuf>) {
    let entries = fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {}", dir.display(), e));
    for entry in entries {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            rust_files(src, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path.strip_prefix(src).expect("under src").to_path_buf());
        }
    }
}

fn read(path: &Path) -> String {
    fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {}", path.display(), e))
}

/// Each file of `src` and the other files it names.
fn graph(src: &Path) -> Graph {
    let mut files = Vec::new();
    rust_files(src, src, &mut files);
    files
        .into_iter()
        .map(|f| {
            let me = module_of(&f);
            let deps = references(&me, &read(&src.join(&f)))
                .iter()
                .filter_map(|r| file_of(src, r))
                .filter(|t| *t != f)
                .collect();
            (f, deps)
        })
        .collect()
}

/// The strongly connected components of more than one node among `nodes` (Tarjan), each one
/// sorted; edges to nodes outside `nodes` are ignored.
fn cycles<T: Ord + Clone>(nodes: &BTreeSet<T>, edges: &BTreeMap<T, BTreeSet<T>>) -> Vec<Vec<T>> {
    struct Tarjan<'a, T> {
        nodes: &'a BTreeSet<T>,
        edges: &'a BTreeMap<T, BTreeSet<T>>,
        index: BTreeMap<T, usize>,
        low: BTreeMap<T, usize>,
        stack: Vec<T>,
        on: BTreeSet<T>,
        out: Vec<Vec<T>>,
    }
    impl<T: Ord + Clone> Tarjan<'_, T> {
        fn visit(&mut self, v: &T) {
            let n = self.index.len();
            self.index.insert(v.clone(), n);
            self.low.insert(v.clone(), n);
            self.stack.push(v.clone());
            self.on.insert(v.clone());
            for w in self.edges.get(v).into_iter().flatten() {
                if !self.nodes.contains(w) {
                    continue;
                }
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let low = self.low[v].min(self.low[w]);
                    self.low.insert(v.clone(), low);
                } else if self.on.contains(w) {
                    let low = self.low[v].min(self.index[w]);
                    self.low.insert(v.clone(), low);
                }
            }
            if self.low[v] == self.index[v] {
                let mut comp = Vec::new();
                loop {
                    let w = self.stack.pop().expect("v is on the stack");
                    self.on.remove(&w);
                    let done = w == *v;
                    comp.push(w);
                    if done {
                        break;
                    }
                }
                if comp.len() > 1 {
                    comp.sort();
                    self.out.push(comp);
                }
            }
        }
    }
    let mut t = Tarjan {
        nodes,
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        out: Vec::new(),
    };
    for v in nodes {
        if !t.index.contains_key(v) {
            t.visit(v);
        }
    }
    t.out
}

/// Lines as Python counts them reading the file: a last line without its newline counts too.
fn line_count(text: &str) -> usize {
    let text = text.replace("\r\n", "\n").replace('\r', "\n");
    text.matches('\n').count() + usize::from(!text.is_empty() && !text.ends_with('\n'))
}

// ---------------------------------------------------------------------------------------------
// The check

struct Report {
    files: usize,
    dependencies: usize,
    folders: usize,
    problems: Vec<String>,
}

impl Report {
    fn summary(&self) -> String {
        format!(
            "{} files, {} file dependencies, {} folders; {} problems",
            self.files,
            self.dependencies,
            self.folders,
            self.problems.len()
        )
    }
}

fn check(src: &Path) -> Report {
    let edges = graph(src);
    let top = |name: &str| TOP_FILES.contains(&name);
    let mut problems = Vec::new();

    // 1. Folder cycles.
    let mut fedges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (f, deps) in &edges {
        for d in deps {
            let (a, b) = (folder(f), folder(d));
            if a != b && !top(&a) && !top(&b) {
                fedges.entry(a).or_default().insert(b);
            }
        }
    }
    let fnodes: BTreeSet<String> = fedges
        .iter()
        .flat_map(|(a, bs)| std::iter::once(a).chain(bs))
        .cloned()
        .collect();
    for comp in cycles(&fnodes, &fedges) {
        let mut text = format!("folder cycle: {}", comp.join(" <-> "));
        for a in &comp {
            for b in fedges.get(a).into_iter().flatten() {
                if !comp.contains(b) {
                    continue;
                }
                let imports: Vec<String> = edges
                    .iter()
                    .filter(|(f, _)| folder(f) == *a)
                    .flat_map(|(f, ds)| {
                        ds.iter()
                            .filter(|d| folder(d) == *b)
                            .map(move |d| format!("{} -> {}", show(f), show(d)))
                    })
                    .collect();
                text += &format!("\n    {} -> {}: {}", a, b, imports.join(", "));
            }
        }
        problems.push(text);
    }

    // 2. File cycles inside the core folders.
    for name in INNER {
        let nodes: BTreeSet<PathBuf> = edges
            .keys()
            .filter(|f| folder(f) == name)
            .cloned()
            .collect();
        for comp in cycles(&nodes, &edges) {
            let files: Vec<String> = comp.iter().map(|f| show(f)).collect();
            let inside: Vec<String> = comp
                .iter()
                .flat_map(|f| {
                    edges[f]
                        .iter()
                        .filter(|d| comp.contains(d))
                        .map(move |d| format!("{} -> {}", show(f), show(d)))
                })
                .collect();
            problems.push(format!(
                "file cycle in {}/: {}\n    {}",
                name,
                files.join(", "),
                inside.join(", ")
            ));
        }
    }

    // 3. The imitation core imports no application.
    for (f, deps) in &edges {
        if folder(f) != "imitation" {
            continue;
        }
        for d in deps {
            let b = folder(d);
            if b != "imitation" && b != "nn" && !top(&b) {
                problems.push(format!(
                    "imitation imports an application: {} -> {}",
                    show(f),
                    show(d)
                ));
            }
        }
    }

    // 4. File length.
    for f in edges.keys() {
        let n = line_count(&read(&src.join(f)));
        let rel = show(f);
        if n > MAX_LINES && !DATA_TABLES.contains(&rel.as_str()) {
            problems.push(format!("over {} lines: {} ({})", MAX_LINES, rel, n));
        }
    }

    Report {
        files: edges.len(),
        dependencies: edges.values().map(BTreeSet::len).sum(),
        folders: fedges.len(),
        problems,
    }
}

// ---------------------------------------------------------------------------------------------
// Tests

#[test]
fn the_layout_shows_the_architecture() {
    let report = check(&src_dir());
    println!("{}", report.summary());
    assert!(
        report.problems.is_empty(),
        "the layout check found {} problems:\n{}\n({})",
        report.problems.len(),
        report.problems.join("\n"),
        report.summary()
    );
}

fn strings(parts: &[&str]) -> ModPath {
    parts.iter().map(|s| s.to_string()).collect()
}

#[test]
fn the_cycle_finder_finds_a_known_cycle() {
    let edges: BTreeMap<&str, BTreeSet<&str>> = [
        ("a", vec!["b"]),
        ("b", vec!["c", "x"]),
        ("c", vec!["a"]),
        ("d", vec!["a", "e"]),
        ("e", vec!["d"]),
        ("x", vec!["b"]),
        ("f", vec!["g"]),
    ]
    .into_iter()
    .map(|(k, vs)| (k, vs.into_iter().collect()))
    .collect();
    let all: BTreeSet<&str> = ["a", "b", "c", "d", "e", "f", "g", "x"].into();
    let found: BTreeSet<Vec<&str>> = cycles(&all, &edges).into_iter().collect();
    let expected: BTreeSet<Vec<&str>> = [vec!["a", "b", "c", "x"], vec!["d", "e"]].into();
    assert_eq!(found, expected);
    // Without x in the node set, its edges do not count.
    let some: BTreeSet<&str> = ["a", "b", "d", "x"].into();
    assert_eq!(cycles(&some, &edges), vec![vec!["b", "x"]]);
    let acyclic: BTreeSet<&str> = ["f", "g"].into();
    assert!(cycles(&acyclic, &edges).is_empty());
}

#[test]
fn the_scanner_reads_paths_groups_and_super() {
    let me = strings(&["imitation", "learners", "sl"]);
    let text = "use crate::a::{b, c::d,\n  E as F};\n\
                // use crate::commented::out;\n\
                /* crate::block::comment\n super::too */\n\
                let x = crate::g::h(1); use crate::{Error, Result};\n\
                use super::learner; use super::super::config::{X};\n\
                mod tests { use super::*; }\n\
                let s = my_crate::no; // crate::after::code\n";
    let found: BTreeSet<ModPath> = references(&me, text).into_iter().collect();
    let expected: BTreeSet<ModPath> = [
        strings(&["a", "b"]),
        strings(&["a", "c"]),
        strings(&["a", "E as F"]),
        strings(&["g", "h"]),
        strings(&["Error"]),
        strings(&["Result"]),
        strings(&["imitation", "learners", "learner"]),
        strings(&["imitation", "config", "X"]),
    ]
    .into();
    assert_eq!(found, expected);
}

#[test]
fn the_resolver_finds_the_defining_file() {
    let src = src_dir();
    let resolve = |file: &str, path: &str| -> Option<String> {
        let me = module_of(Path::new(file));
        let refs = references(&me, path);
        assert_eq!(refs.len(), 1, "{}", path);
        file_of(&src, &refs[0]).map(|f| show(&f))
    };
    assert_eq!(
        module_of(Path::new("imitation/learners/mod.rs")),
        strings(&["imitation", "learners"])
    );
    assert_eq!(
        module_of(Path::new("imitation/learners/sl.rs")),
        strings(&["imitation", "learners", "sl"])
    );
    assert_eq!(
        resolve(
            "algebra/experiment/tasks.rs",
            "use crate::parsing::ParsingTask;"
        )
        .as_deref(),
        Some("parsing/mod.rs")
    );
    assert_eq!(
        resolve(
            "algebra/experiment/tasks.rs",
            "crate::imitation::learners::sl::Sl"
        )
        .as_deref(),
        Some("imitation/learners/sl.rs")
    );
    // `super` of a/b.rs is module a; of a/mod.rs, the parent of a.
    assert_eq!(
        resolve("imitation/learners/mod.rs", "use super::learner::Learner;").as_deref(),
        Some("imitation/learner.rs")
    );
    assert_eq!(
        resolve("imitation/learners/sl.rs", "use super::aggregation::X;").as_deref(),
        Some("imitation/learners/aggregation.rs")
    );
    // No learner.rs in learners/: the path stops at the module that would hold it.
    assert_eq!(
        resolve("imitation/learners/sl.rs", "use super::learner;").as_deref(),
        Some("imitation/learners/mod.rs")
    );
    assert_eq!(
        resolve("imitation/learners/sl.rs", "use super::super::learner;").as_deref(),
        Some("imitation/learner.rs")
    );
    // A file beside a folder of its submodules (config.rs and config/).
    assert_eq!(
        resolve("imitation/config/algo.rs", "use super::Thing;").as_deref(),
        Some("imitation/config.rs")
    );
    assert_eq!(resolve("lib.rs", "crate::nowhere::at_all").as_deref(), None);
    assert_eq!(folder(Path::new("error.rs")), "error");
    assert_eq!(folder(Path::new("nn/heads/mod.rs")), "nn");
}

#[test]
fn a_broken_tree_fails_every_rule() {
    let src = Path::new(env!("CARGO_TARGET_TMPDIR")).join("layout-broken-src");
    let _ = fs::remove_dir_all(&src);
    let long = "// filler\n".repeat(MAX_LINES + 1);
    let files: [(&str, &str); 9] = [
        (
            "lib.rs",
            "pub mod imitation; pub mod nn; pub mod parsing; pub mod error;",
        ),
        ("error.rs", "use crate::parsing::Tree;"),
        (
            "imitation/mod.rs",
            "pub mod train; use crate::error::Error;",
        ),
        (
            "imitation/train.rs",
            "use crate::parsing::ParsingTask;\nuse crate::nn::Model;",
        ),
        ("parsing/mod.rs", "use crate::imitation::train::Loop;"),
        ("nn/mod.rs", "pub mod a; pub mod b;"),
        ("nn/a.rs", "use super::b::B;"),
        ("nn/b.rs", "use crate::nn::{a::A};"),
        ("nn/long.rs", &long),
    ];
    for (name, text) in files {
        let path = src.join(name);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::write(path, text).unwrap();
    }
    let report = check(&src);
    let _ = fs::remove_dir_all(&src);
    let problems = report.problems.join("\n");
    assert_eq!(report.problems.len(), 4, "{}", problems);
    assert_eq!(
        report.problems[0],
        "folder cycle: imitation <-> parsing\n    \
         imitation -> parsing: imitation/train.rs -> parsing/mod.rs\n    \
         parsing -> imitation: parsing/mod.rs -> imitation/train.rs"
    );
    assert_eq!(
        report.problems[1],
        "file cycle in nn/: nn/a.rs, nn/b.rs\n    nn/a.rs -> nn/b.rs, nn/b.rs -> nn/a.rs"
    );
    assert_eq!(
        report.problems[2],
        "imitation imports an application: imitation/train.rs -> parsing/mod.rs"
    );
    assert_eq!(
        report.problems[3],
        format!("over {} lines: nn/long.rs ({})", MAX_LINES, MAX_LINES + 1)
    );
    assert_eq!(report.files, 9);
}
