//! Layout tree -> dependency tree over symbols: the operator-headed conversion of
//! `shared/data/crohme/CONVERSION.md`, symbols in x-min order.
//!
//! Rules, per baseline (a maximal `Right` chain, in chain order): brackets `( )`, `[ ]`,
//! `\{ \}` are matched (a stack; a closer that does not match the innermost open bracket is an
//! ordinary symbol, and so are openers left open); a group's content head heads the group and
//! both brackets hang from it (`open`, `close`). A sequence is split at the last operator of
//! the lowest precedence present, which heads the heads of its non-empty left and right parts
//! (`arg`); a run without operators is headed by its first item (`juxt`). Every non-`Right`
//! child starts a nested baseline whose head hangs from that child's parent, labelled with the
//! relation. The head of the top baseline is the root (`ROOT`).
//!
//! An empty group `()` has no content head; then the opening bracket heads the group and the
//! closing one hangs from it (`close`). The reference data has no such case.

use super::lg::{LayoutTree, Relation};
use crate::parsing::tree::DepTree;

pub const ROOT: &str = "ROOT";
pub const ARG: &str = "arg";
pub const JUXT: &str = "juxt";
pub const OPEN: &str = "open";
pub const CLOSE: &str = "close";

/// Every dependency label the conversion produces.
pub const DEP_LABELS: [&str; 10] = [
    ROOT, ARG, JUXT, OPEN, CLOSE, "Sup", "Sub", "Above", "Below", "Inside",
];

/// Precedence level of an operator class (lower binds more loosely), `None` for operands.
pub fn precedence(class: &str) -> Option<u8> {
    match class {
        "COMMA" => Some(0),
        "=" | "\\neq" | "\\lt" | "\\gt" | "\\leq" | "\\geq" | "\\rightarrow" | "\\in" => Some(1),
        "+" | "-" | "\\pm" => Some(2),
        "\\times" | "\\div" | "/" | "\\cdot" => Some(3),
        _ => None,
    }
}

fn closer_of(class: &str) -> Option<&'static str> {
    match class {
        "(" => Some(")"),
        "[" => Some("]"),
        "\\{" => Some("\\}"),
        _ => None,
    }
}

/// Axis-aligned bounding box in collection coordinates (Y down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BBox {
    pub x_min: f64,
    pub y_min: f64,
    pub x_max: f64,
    pub y_max: f64,
}

impl BBox {
    /// The box around all points, `None` when there are none.
    pub fn of_points<'a>(points: impl IntoIterator<Item = &'a [f64; 2]>) -> Option<BBox> {
        let mut b: Option<BBox> = None;
        for p in points {
            let e = b.get_or_insert(BBox {
                x_min: p[0],
                y_min: p[1],
                x_max: p[0],
                y_max: p[1],
            });
            e.x_min = e.x_min.min(p[0]);
            e.y_min = e.y_min.min(p[1]);
            e.x_max = e.x_max.max(p[0]);
            e.y_max = e.y_max.max(p[1]);
        }
        b
    }
    pub fn width(&self) -> f64 {
        self.x_max - self.x_min
    }
    pub fn height(&self) -> f64 {
        self.y_max - self.y_min
    }
}

/// Symbol order left to right by bounding-box min x; ties by first stroke (writing order).
/// Returns the symbol indices in that order.
pub fn xmin_order(x_min: &[f64], first_stroke: &[usize]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..x_min.len()).collect();
    order.sort_by(|&a, &b| {
        x_min[a]
            .total_cmp(&x_min[b])
            .then(first_stroke[a].cmp(&first_stroke[b]))
    });
    order
}

/// The result of converting one expression.
#[derive(Clone, Debug, PartialEq)]
pub struct Conversion {
    /// `order[p - 1]` is the symbol (object index) at 1-based position `p`.
    pub order: Vec<usize>,
    /// The dependency tree over positions, labelled.
    pub tree: DepTree,
    /// Head position of each position in the layout tree itself (0 for its root).
    pub layout_heads: Vec<usize>,
    /// Layout relation to that head (`ROOT` for the root).
    pub layout_labels: Vec<String>,
}

#[derive(Clone, Copy)]
enum Item {
    Sym(usize),
    /// A bracket group, represented by its head.
    Group(usize),
}

impl Item {
    fn head(self) -> usize {
        match self {
            Item::Sym(s) | Item::Group(s) => s,
        }
    }
}

struct Builder<'a> {
    classes: &'a [String],
    layout: &'a LayoutTree,
    head: Vec<Option<usize>>,
    label: Vec<&'static str>,
}

impl Builder<'_> {
    fn attach(&mut self, dep: usize, head: usize, label: &'static str) {
        self.head[dep] = Some(head);
        self.label[dep] = label;
    }

    fn seq_head(&mut self, items: &[Item]) -> Option<usize> {
        if items.is_empty() {
            return None;
        }
        let level = |it: &Item| match it {
            Item::Sym(s) => precedence(&self.classes[*s]),
            Item::Group(_) => None,
        };
        if let Some(lo) = items.iter().filter_map(level).min() {
            let k = items.iter().rposition(|it| level(it) == Some(lo)).unwrap();
            let op = items[k].head();
            for part in [&items[..k], &items[k + 1..]] {
                if let Some(h) = self.seq_head(part) {
                    self.attach(h, op, ARG);
                }
            }
            return Some(op);
        }
        let first = items[0].head();
        for it in &items[1..] {
            self.attach(it.head(), first, JUXT);
        }
        Some(first)
    }

    fn group(&mut self, chain: &[usize]) -> Option<usize> {
        let mut cur: Vec<Item> = Vec::new();
        let mut stack: Vec<(Vec<Item>, usize)> = Vec::new();
        for &s in chain {
            let class = self.classes[s].as_str();
            if closer_of(class).is_some() {
                stack.push((std::mem::take(&mut cur), s));
            } else if stack
                .last()
                .is_some_and(|&(_, o)| closer_of(&self.classes[o]) == Some(class))
            {
                let (prev, open) = stack.pop().unwrap();
                let h = match self.seq_head(&cur) {
                    Some(h) => {
                        self.attach(open, h, OPEN);
                        h
                    }
                    None => open,
                };
                self.attach(s, h, CLOSE);
                cur = prev;
                cur.push(Item::Group(h));
            } else {
                cur.push(Item::Sym(s));
            }
        }
        while let Some((mut prev, open)) = stack.pop() {
            prev.push(Item::Sym(open));
            prev.append(&mut cur);
            cur = prev;
        }
        self.seq_head(&cur)
    }

    fn baseline(&mut self, start: usize) -> usize {
        let mut chain = vec![start];
        while let Some(next) = self.layout.right_child(*chain.last().unwrap()) {
            chain.push(next);
        }
        let h = self
            .group(&chain)
            .expect("a baseline has at least one symbol");
        for &s in &chain {
            let nested: Vec<(usize, Relation)> = self.layout.children[s]
                .iter()
                .copied()
                .filter(|&(_, r)| r != Relation::Right)
                .collect();
            for (c, r) in nested {
                let hc = self.baseline(c);
                self.attach(hc, s, r.as_str());
            }
        }
        h
    }
}

/// Converts a layout tree over symbols with these classes, positions given by `order`
/// (from [`xmin_order`]).
pub fn convert(classes: &[String], layout: &LayoutTree, order: &[usize]) -> Conversion {
    let n = classes.len();
    assert_eq!(
        layout.parent.len(),
        n,
        "layout and classes disagree in size"
    );
    assert_eq!(order.len(), n, "order and classes disagree in size");
    let mut b = Builder {
        classes,
        layout,
        head: vec![None; n],
        label: vec![ROOT; n],
    };
    b.baseline(layout.root);
    let mut pos = vec![0usize; n];
    for (p, &s) in order.iter().enumerate() {
        pos[s] = p + 1;
    }
    let heads: Vec<usize> = order
        .iter()
        .map(|&s| b.head[s].map_or(0, |h| pos[h]))
        .collect();
    let labels: Vec<String> = order.iter().map(|&s| b.label[s].to_string()).collect();
    let layout_heads = order
        .iter()
        .map(|&s| layout.parent[s].map_or(0, |(p, _)| pos[p]))
        .collect();
    let layout_labels = order
        .iter()
        .map(|&s| layout.parent[s].map_or(ROOT.to_string(), |(_, r)| r.to_string()))
        .collect();
    let tree = DepTree::new(heads, Some(labels))
        .expect("the conversion of a layout tree is a single-rooted tree");
    Conversion {
        order: order.to_vec(),
        tree,
        layout_heads,
        layout_labels,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(classes: &[&str], edges: &[(usize, usize, Relation)]) -> (Vec<usize>, Vec<String>) {
        let classes: Vec<String> = classes.iter().map(|s| s.to_string()).collect();
        let t = LayoutTree::from_edges(classes.len(), edges).unwrap();
        let order: Vec<usize> = (0..classes.len()).collect();
        let c = convert(&classes, &t, &order);
        (c.tree.heads().to_vec(), c.tree.labels().unwrap().to_vec())
    }

    fn chain(n: usize) -> Vec<(usize, usize, Relation)> {
        (1..n).map(|i| (i - 1, i, Relation::Right)).collect()
    }

    #[test]
    fn random_layouts_convert_to_trees() {
        use rand::rngs::Xoshiro256PlusPlus;
        use rand::{RngExt, SeedableRng};
        let pool = [
            "x", "2", "(", ")", "[", "]", "+", "-", "=", "COMMA", "\\times", "\\{", "\\}", "a",
        ];
        let rels = Relation::ALL;
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(9);
        for _ in 0..3000 {
            let n = rng.random_range(1..14);
            let classes: Vec<String> = (0..n)
                .map(|_| pool[rng.random_range(0..pool.len())].to_string())
                .collect();
            // Node i > 0 hangs from a random earlier node; at most one Right child each.
            let mut has_right = vec![false; n];
            let mut edges = Vec::new();
            for i in 1..n {
                let p = rng.random_range(0..i);
                let mut r = rels[rng.random_range(0..rels.len())];
                if r == Relation::Right && has_right[p] {
                    r = Relation::Sup;
                }
                has_right[p] |= r == Relation::Right;
                edges.push((p, i, r));
            }
            let layout = LayoutTree::from_edges(n, &edges).unwrap();
            let x: Vec<f64> = (0..n).map(|_| rng.random_range(0..5) as f64).collect();
            let order = xmin_order(&x, &(0..n).collect::<Vec<_>>());
            let c = convert(&classes, &layout, &order);
            assert_eq!(c.tree.len(), n);
            assert_eq!(c.tree.roots().len(), 1);
            // Only the top baseline's head is the root; layout heads mirror the input.
            assert_eq!(c.layout_heads.iter().filter(|&&h| h == 0).count(), 1);
        }
    }

    #[test]
    fn crossing_vs_strict_projectivity() {
        // \frac{a b}{c} in x-min order a bar c b: a -> bar, c -> bar, b -> a. No two arcs
        // cross (the reference files' `projective`), but a -> b spans the root word.
        let t = DepTree::new(vec![2, 0, 2, 1], None).unwrap();
        assert!(!t.has_crossing_arcs());
        assert!(!t.is_projective());
        let t = DepTree::new(vec![3, 4, 0, 3], None).unwrap();
        assert!(t.has_crossing_arcs());
    }

    #[test]
    fn conversion_md_example() {
        // x^5=x+1 in x-min order: x 5 = x + 1
        use Relation::*;
        let (h, l) = run(
            &["x", "5", "=", "x", "+", "1"],
            &[
                (0, 1, Sup),
                (0, 2, Right),
                (2, 3, Right),
                (3, 4, Right),
                (4, 5, Right),
            ],
        );
        assert_eq!(h, vec![3, 1, 0, 5, 3, 5]);
        assert_eq!(l, vec!["arg", "Sup", "ROOT", "arg", "arg", "arg"]);
    }

    #[test]
    fn left_associative_and_juxtaposition() {
        // 2 x - y - 1 2
        let (h, l) = run(&["2", "x", "-", "y", "-", "1", "2"], &chain(7));
        assert_eq!(h, vec![3, 1, 5, 3, 0, 5, 6]);
        assert_eq!(l, vec!["arg", "juxt", "arg", "arg", "ROOT", "arg", "juxt"]);
        // leading minus: - a
        let (h, _) = run(&["-", "a"], &chain(2));
        assert_eq!(h, vec![0, 1]);
    }

    #[test]
    fn brackets_and_unmatched() {
        // ( a + b ) c
        let (h, l) = run(&["(", "a", "+", "b", ")", "c"], &chain(6));
        assert_eq!(h, vec![3, 3, 0, 3, 3, 3]);
        assert_eq!(l, vec!["open", "arg", "ROOT", "arg", "close", "juxt"]);
        // ( a ] : no match, ordinary symbols
        let (h, _) = run(&["(", "a", "]"], &chain(3));
        assert_eq!(h, vec![0, 1, 1]);
        // empty group: the opener heads
        let (h, l) = run(&["f", "(", ")"], &chain(3));
        assert_eq!(h, vec![0, 1, 2]);
        assert_eq!(l, vec!["ROOT", "juxt", "close"]);
    }
}
