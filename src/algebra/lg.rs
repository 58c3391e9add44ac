//! Label graphs (`.lg`): symbols with their strokes, and the symbol layout tree (SLT).

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

use crate::{Error, Result};

/// A spatial relation of the symbol layout tree.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Relation {
    Right,
    Sup,
    Sub,
    Above,
    Below,
    Inside,
}

impl Relation {
    pub const ALL: [Relation; 6] = [
        Relation::Right,
        Relation::Sup,
        Relation::Sub,
        Relation::Above,
        Relation::Below,
        Relation::Inside,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Relation::Right => "Right",
            Relation::Sup => "Sup",
            Relation::Sub => "Sub",
            Relation::Above => "Above",
            Relation::Below => "Below",
            Relation::Inside => "Inside",
        }
    }

    pub fn from_name(s: &str) -> Option<Relation> {
        Relation::ALL.into_iter().find(|r| r.as_str() == s)
    }
}

impl fmt::Display for Relation {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One `O` record: a symbol.
#[derive(Clone, Debug, PartialEq)]
pub struct LgObject {
    pub id: String,
    pub class: String,
    pub trace_ids: Vec<String>,
    /// 1-based line in the file.
    pub line: usize,
}

/// One `R` record: a layout edge between two objects (indices into `objects`).
#[derive(Clone, Debug, PartialEq)]
pub struct LgEdge {
    pub parent: usize,
    pub child: usize,
    pub relation: Relation,
    pub line: usize,
}

/// A parsed label graph, as written (before cleaning).
#[derive(Clone, Debug, PartialEq)]
pub struct LabelGraph {
    pub file: String,
    pub objects: Vec<LgObject>,
    pub edges: Vec<LgEdge>,
}

/// A cleaned layout tree: every object but the root has exactly one parent.
#[derive(Clone, Debug, PartialEq)]
pub struct LayoutTree {
    /// `parent[i]`: the parent object and relation of object `i`, `None` for the root.
    pub parent: Vec<Option<(usize, Relation)>>,
    /// Children of each object in file order of the edges.
    pub children: Vec<Vec<(usize, Relation)>>,
    pub root: usize,
}

impl LayoutTree {
    /// The child of `i` by `Right`, if any.
    pub fn right_child(&self, i: usize) -> Option<usize> {
        self.children[i]
            .iter()
            .find(|(_, r)| *r == Relation::Right)
            .map(|&(c, _)| c)
    }

    /// Builds and validates a tree from edges (parent, child, relation) over `n` nodes.
    pub fn from_edges(
        n: usize,
        edges: &[(usize, usize, Relation)],
    ) -> std::result::Result<Self, String> {
        let mut parent = vec![None; n];
        let mut children = vec![Vec::new(); n];
        for &(p, c, r) in edges {
            if p >= n || c >= n {
                return Err(format!("edge {p} -> {c} outside 0..{n}"));
            }
            if p == c {
                return Err(format!("node {c} is its own parent"));
            }
            if parent[c].is_some() {
                return Err(format!("node {c} has two parents"));
            }
            parent[c] = Some((p, r));
            children[p].push((c, r));
        }
        for (i, ch) in children.iter().enumerate() {
            if ch.iter().filter(|(_, r)| *r == Relation::Right).count() > 1 {
                return Err(format!("node {i} has two Right children"));
            }
        }
        let roots: Vec<usize> = (0..n).filter(|&i| parent[i].is_none()).collect();
        if roots.len() != 1 {
            return Err(format!("{} roots, expected one", roots.len()));
        }
        // Every node must reach the root (no cycle).
        for start in 0..n {
            let (mut i, mut steps) = (start, 0);
            while let Some((p, _)) = parent[i] {
                i = p;
                steps += 1;
                if steps > n {
                    return Err(format!("node {start} is on a cycle"));
                }
            }
        }
        Ok(LayoutTree {
            parent,
            children,
            root: roots[0],
        })
    }
}

/// Reads and parses a label graph file.
pub fn read_lg(path: &Path) -> Result<LabelGraph> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    parse_lg(
        &super::inkml::decode_text(&bytes),
        &path.display().to_string(),
    )
}

/// Parses label-graph text; `file` names it in error messages.
pub fn parse_lg(text: &str, file: &str) -> Result<LabelGraph> {
    let mut objects: Vec<LgObject> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut raw_edges = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let ln = k + 1;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = t.split(',').map(str::trim).collect();
        match f[0] {
            "O" => {
                if f.len() < 5 {
                    return Err(Error::parse(
                        file,
                        ln,
                        "object record needs id, class, weight and at least one trace",
                    ));
                }
                let (id, class) = (f[1].to_string(), f[2].to_string());
                if id.is_empty() || class.is_empty() {
                    return Err(Error::parse(file, ln, "object with an empty id or class"));
                }
                let trace_ids: Vec<String> = f[4..]
                    .iter()
                    .filter(|s| !s.is_empty())
                    .map(|s| s.to_string())
                    .collect();
                if trace_ids.is_empty() {
                    return Err(Error::parse(file, ln, format!("object {id} has no traces")));
                }
                if index.insert(id.clone(), objects.len()).is_some() {
                    return Err(Error::parse(file, ln, format!("duplicate object id {id}")));
                }
                objects.push(LgObject {
                    id,
                    class,
                    trace_ids,
                    line: ln,
                });
            }
            "R" => {
                if f.len() < 4 {
                    return Err(Error::parse(
                        file,
                        ln,
                        "relation record needs parent, child and relation",
                    ));
                }
                let rel = Relation::from_name(f[3]).ok_or_else(|| {
                    Error::parse(file, ln, format!("unknown relation {:?} (expected Right, Sup, Sub, Above, Below or Inside)", f[3]))
                })?;
                raw_edges.push((f[1].to_string(), f[2].to_string(), rel, ln));
            }
            // Unused strokes section.
            "N" => {}
            other => {
                return Err(Error::parse(
                    file,
                    ln,
                    format!("unknown record type {other:?}"),
                ));
            }
        }
    }
    if objects.is_empty() {
        return Err(Error::parse(
            file,
            text.lines().count().max(1),
            "no objects",
        ));
    }
    let mut edges = Vec::new();
    for (p, c, relation, line) in raw_edges {
        let look = |id: &str| {
            index.get(id).copied().ok_or_else(|| {
                Error::parse(file, line, format!("relation names unknown object {id}"))
            })
        };
        edges.push(LgEdge {
            parent: look(&p)?,
            child: look(&c)?,
            relation,
            line,
        });
    }
    Ok(LabelGraph {
        file: file.to_string(),
        objects,
        edges,
    })
}

impl LabelGraph {
    /// Drops the redundant `Inside` edges: whenever a symbol has both an `Inside` parent and a
    /// `Right` parent, the `Inside` edge goes. Returns the cleaned edges and how many were dropped.
    pub fn clean_inside(&self) -> (Vec<LgEdge>, usize) {
        let n = self.objects.len();
        let mut has_right_parent = vec![false; n];
        for e in &self.edges {
            if e.relation == Relation::Right {
                has_right_parent[e.child] = true;
            }
        }
        let kept: Vec<LgEdge> = self
            .edges
            .iter()
            .filter(|e| !(e.relation == Relation::Inside && has_right_parent[e.child]))
            .cloned()
            .collect();
        let dropped = self.edges.len() - kept.len();
        (kept, dropped)
    }

    /// The cleaned layout tree, or an error naming the file if it is not a tree.
    pub fn layout_tree(&self) -> Result<LayoutTree> {
        let (edges, _) = self.clean_inside();
        let bad = |line: usize, m: String| {
            Error::parse(
                &self.file,
                line,
                format!("layout is not a tree after cleaning: {m}"),
            )
        };
        let n = self.objects.len();
        let mut parent_edge: Vec<Option<&LgEdge>> = vec![None; n];
        let mut right_edge: Vec<Option<&LgEdge>> = vec![None; n];
        for e in &edges {
            let (p, c) = (&self.objects[e.parent].id, &self.objects[e.child].id);
            if e.parent == e.child {
                return Err(bad(e.line, format!("{c} is its own parent")));
            }
            if let Some(first) = parent_edge[e.child] {
                return Err(bad(
                    e.line,
                    format!("{c} has a second parent (the first at line {})", first.line),
                ));
            }
            parent_edge[e.child] = Some(e);
            if e.relation == Relation::Right {
                if let Some(first) = right_edge[e.parent] {
                    return Err(bad(
                        e.line,
                        format!(
                            "{p} has a second Right child (the first at line {})",
                            first.line
                        ),
                    ));
                }
                right_edge[e.parent] = Some(e);
            }
        }
        let roots: Vec<&str> = (0..n)
            .filter(|&i| parent_edge[i].is_none())
            .map(|i| self.objects[i].id.as_str())
            .collect();
        if roots.len() != 1 {
            let line = edges.last().map_or(self.objects[0].line, |e| e.line);
            return Err(bad(
                line,
                format!("{} roots, expected one ({})", roots.len(), roots.join(", ")),
            ));
        }
        let triples: Vec<_> = edges
            .iter()
            .map(|e| (e.parent, e.child, e.relation))
            .collect();
        // What is left to fail is a cycle (with one root, only away from it).
        LayoutTree::from_edges(n, &triples).map_err(|m| {
            let id = m
                .split_whitespace()
                .nth(1)
                .and_then(|k| k.parse::<usize>().ok())
                .map_or("?", |k| self.objects[k].id.as_str());
            let line = parent_edge.iter().flatten().next().map_or(1, |e| e.line);
            bad(line, format!("{id} is on a cycle"))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SQRT: &str = "# IUD, x\n# Objects(3):\nO, s_1, \\sqrt, 1.0, 0\nO, a_1, a, 1.0, 1\nO, b_1, b, 1.0, 2, 3\n\n# Relations from SRT:\nR, s_1, a_1, Inside, 1.0\nR, a_1, b_1, Right, 1.0\nR, s_1, b_1, Inside, 1.0\n# Unused Strokes:\nN, 4\n";

    #[test]
    fn inside_cleaning_makes_a_tree() {
        let g = parse_lg(SQRT, "s.lg").unwrap();
        assert_eq!(g.objects.len(), 3);
        assert_eq!(g.objects[2].trace_ids, vec!["2", "3"]);
        let (kept, dropped) = g.clean_inside();
        assert_eq!((kept.len(), dropped), (2, 1));
        let t = g.layout_tree().unwrap();
        assert_eq!(t.root, 0);
        assert_eq!(t.parent[2], Some((1, Relation::Right)));
        assert_eq!(t.right_child(1), Some(2));
    }

    #[test]
    fn truncations_never_panic() {
        for k in 0..SQRT.len() {
            if let Ok(g) = parse_lg(&SQRT[..k], "cut.lg") {
                let _ = g.layout_tree();
            }
        }
    }

    #[test]
    fn malformed() {
        let e = parse_lg(&SQRT.replace("a_1, b_1, Right", "a_1, b_1, Beside"), "u.lg").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("u.lg:9: unknown relation \"Beside\""),
            "{e}"
        );
        let e = parse_lg(&SQRT.replace("R, a_1, b_1", "R, a_1, c_1"), "u.lg").unwrap_err();
        assert!(
            e.to_string().starts_with("u.lg:9:") && e.to_string().contains("c_1"),
            "{e}"
        );
        let e = parse_lg("O, a, a, 1.0\n", "v.lg").unwrap_err();
        assert!(e.to_string().starts_with("v.lg:1:"), "{e}");
        let g = parse_lg("O, a, a, 1.0, 0\nO, b, b, 1.0, 1\n", "w.lg").unwrap();
        let e = g.layout_tree().unwrap_err();
        assert!(
            e.to_string().contains("2 roots, expected one (a, b)"),
            "{e}"
        );
        let g = parse_lg("O, a, a, 1.0, 0\nO, b, b, 1.0, 1\nO, c, c, 1.0, 2\nR, a, c, Right, 1.0\nR, b, c, Sup, 1.0\n", "x.lg").unwrap();
        let e = g.layout_tree().unwrap_err().to_string();
        assert!(
            e.starts_with("x.lg:5:") && e.contains("c has a second parent (the first at line 4)"),
            "{e}"
        );
        let g = parse_lg("O, a, a, 1.0, 0\nO, b, b, 1.0, 1\nO, c, c, 1.0, 2\nR, a, b, Right, 1.0\nR, b, c, Right, 1.0\nR, c, b, Sup, 1.0\n", "y.lg").unwrap();
        let e = g.layout_tree().unwrap_err().to_string();
        assert!(e.contains("second parent"), "{e}");
        let g = parse_lg("O, r, r, 1.0, 0\nO, b, b, 1.0, 1\nO, c, c, 1.0, 2\nR, b, c, Right, 1.0\nR, c, b, Sup, 1.0\n", "z.lg").unwrap();
        let e = g.layout_tree().unwrap_err().to_string();
        assert!(
            e.starts_with("z.lg:") && e.contains("b is on a cycle"),
            "{e}"
        );
    }
}
