//! Oracles for arc-eager: the static (canonical) oracle and the exact dynamic oracle of
//! Goldberg & Nivre (2012, 2013), under the post-hoc root convention of
//! [`arc_eager`](super::arc_eager).
//!
//! The cost of an action is the number of gold arcs reachable before it and unreachable after
//! it (+1 for a wrong label on a gold arc it creates, in a labelled system). A gold arc `h -> d`
//! is reachable while it is built, or while `d` has no head and `h`, `d` are not both on the
//! stack and neither has been popped; a root arc `0 -> r` while `r` has no head. Arc-eager is
//! arc-decomposable for projective gold trees, so Q*(c, a) equals
//! [`lost`](DynamicOracle::lost)(c) plus cost(a), the best completion loses nothing more, and
//! the advantage is cost(a) - min cost.
//! The exhaustive test in `tests/oracle_brute_force.rs` checks exactly this.

use super::arc_eager::{ArcEager, Config, Guide, Kind, Label, Transition};
use crate::error::{Error, Result};
use crate::parsing::tree::DepTree;

/// Cost of an illegal action in [`ActionCosts`].
pub const ILLEGAL: u32 = u32::MAX;

/// The costs of every action in one configuration, in O(1) space: the unlabelled cost per
/// kind, and for the arc kinds the gold label whose choice avoids the extra label cost.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ActionCosts {
    pub shift: u32,
    pub reduce: u32,
    pub left_arc: u32,
    pub right_arc: u32,
    /// Some(l) when LEFT-ARC creates a gold arc whose gold label is `l` (labelled systems).
    pub left_label: Option<Label>,
    pub right_label: Option<Label>,
}

impl ActionCosts {
    /// Cost of `t`, `None` when illegal.
    pub fn cost(&self, t: Transition) -> Option<u32> {
        let c = match t {
            Transition::Shift => self.shift,
            Transition::Reduce => self.reduce,
            Transition::LeftArc(l) => label_cost(self.left_arc, self.left_label, l),
            Transition::RightArc(l) => label_cost(self.right_arc, self.right_label, l),
        };
        (c != ILLEGAL).then_some(c)
    }

    /// The unlabelled cost of a kind (ILLEGAL when illegal).
    pub fn kind_cost(&self, k: Kind) -> u32 {
        match k {
            Kind::Shift => self.shift,
            Kind::Reduce => self.reduce,
            Kind::LeftArc => self.left_arc,
            Kind::RightArc => self.right_arc,
        }
    }

    /// The smallest cost of a legal action (0 in any configuration, by arc-decomposability).
    pub fn min(&self) -> u32 {
        self.shift
            .min(self.reduce)
            .min(self.left_arc)
            .min(self.right_arc)
    }

    /// Costs over the whole action table of `system`, `f32::INFINITY` for illegal actions.
    pub fn fill(&self, system: &ArcEager, out: &mut [f32]) {
        let nl = system.num_labels();
        assert_eq!(
            out.len(),
            system.num_actions(),
            "cost vector of the wrong length"
        );
        let f = |c: u32| {
            if c == ILLEGAL {
                f32::INFINITY
            } else {
                c as f32
            }
        };
        out[0] = f(self.shift);
        out[1] = f(self.reduce);
        fill_arcs(&mut out[2..2 + nl], self.left_arc, self.left_label);
        fill_arcs(&mut out[2 + nl..], self.right_arc, self.right_label);
    }

    /// The legal transitions of cost 0 (labels: the gold one where it matters, else all).
    pub fn zero_cost(&self, system: &ArcEager) -> Vec<Transition> {
        (0..system.num_actions())
            .filter_map(|i| system.transition(i))
            .filter(|&t| self.cost(t) == Some(0))
            .collect()
    }
}

fn label_cost(base: u32, gold: Option<Label>, l: Label) -> u32 {
    match gold {
        _ if base == ILLEGAL => ILLEGAL,
        Some(g) if g != l => base + 1,
        _ => base,
    }
}

fn fill_arcs(out: &mut [f32], base: u32, gold: Option<Label>) {
    if base == ILLEGAL {
        out.fill(f32::INFINITY);
        return;
    }
    match gold {
        Some(g) => {
            out.fill(base as f32 + 1.0);
            out[g as usize] = base as f32;
        }
        None => out.fill(base as f32),
    }
}

/// The gold tree of one sentence, indexed for constant-time cost queries.
#[derive(Clone, Debug)]
pub struct DynamicOracle {
    /// `head[d]`, 0 for the root; index 0 unused.
    head: Vec<u32>,
    label: Vec<Label>,
    /// Gold dependents of each head, split by side, in compressed rows: the right dependents
    /// of `h` are `right[right_start[h]..right_start[h + 1]]`, ascending.
    right_start: Vec<u32>,
    right: Vec<u32>,
    left_start: Vec<u32>,
    left: Vec<u32>,
    labelled: bool,
    /// Whether post-hoc attachment can build `d`'s gold arc: `d` is a gold root word whose gold
    /// label is the system's root label (always, unlabelled).
    root_ok: Vec<bool>,
}

impl DynamicOracle {
    /// Indexes `gold`, which must be projective and, for a labelled system, use its labels.
    pub fn new(system: &ArcEager, gold: &DepTree) -> Result<DynamicOracle> {
        if !gold.is_projective() {
            return Err(Error::invalid(format!(
                "the dynamic oracle needs a projective tree; non-projective arcs into tokens {:?} (lift the tree first)",
                gold.non_projective_arcs()
            )));
        }
        let n = gold.len();
        let mut head = vec![0u32; n + 1];
        let mut label = vec![0 as Label; n + 1];
        for d in 1..=n {
            head[d] = gold.head(d) as u32;
            if system.is_labelled() {
                let name = gold.label(d).ok_or_else(|| {
                    Error::invalid("a labelled system needs a labelled gold tree")
                })?;
                label[d] = system.label_id(name).ok_or_else(|| {
                    Error::invalid(format!(
                        "label '{name}' of token {d} is not in the label set"
                    ))
                })?;
            }
        }
        let (right_start, right) = rows(
            n,
            (1..=n).filter(|&d| head[d] as usize > 0 && (head[d] as usize) < d),
            &head,
        );
        let (left_start, left) = rows(n, (1..=n).filter(|&d| head[d] as usize > d), &head);
        let root_ok = (0..=n)
            .map(|d| {
                d > 0 && head[d] == 0 && (!system.is_labelled() || label[d] == system.root_label())
            })
            .collect();
        Ok(DynamicOracle {
            root_ok,
            head,
            label,
            right_start,
            right,
            left_start,
            left,
            labelled: system.is_labelled(),
        })
    }

    pub fn len(&self) -> usize {
        self.head.len() - 1
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Gold head of `d` (0: the root).
    pub fn gold_head(&self, d: u32) -> u32 {
        self.head[d as usize]
    }

    pub fn gold_label(&self, d: u32) -> Label {
        self.label[d as usize]
    }

    fn right_deps(&self, h: u32) -> &[u32] {
        &self.right
            [self.right_start[h as usize] as usize..self.right_start[h as usize + 1] as usize]
    }

    fn left_deps(&self, h: u32) -> &[u32] {
        &self.left[self.left_start[h as usize] as usize..self.left_start[h as usize + 1] as usize]
    }

    /// Gold dependents of `s` in the buffer `front..`: right dependents at or after `front`.
    fn deps_in_buffer(&self, s: u32, front: u32) -> u32 {
        let r = self.right_deps(s);
        (r.len() - r.partition_point(|&d| d < front)) as u32
    }

    /// Gold left dependents of `b` still on the stack without a head.
    fn headless_deps_on_stack(&self, b: u32, c: &Config) -> u32 {
        self.left_deps(b)
            .iter()
            .filter(|&&d| c.in_stack(d) && !c.has_head(d))
            .count() as u32
    }

    /// The cost of every action in `c` (see [`Transition`] for each rule). O(number of gold
    /// dependents of the stack top and buffer front).
    pub fn costs(&self, c: &Config) -> ActionCosts {
        let mut out = ActionCosts {
            shift: ILLEGAL,
            reduce: ILLEGAL,
            left_arc: ILLEGAL,
            right_arc: ILLEGAL,
            left_label: None,
            right_label: None,
        };
        let Some(b) = c.front() else { return out };
        let gb = self.head[b as usize];
        let b_head_on_stack = gb != 0 && c.in_stack(gb);
        let b_deps_on_stack = self.headless_deps_on_stack(b, c);
        out.shift = b_head_on_stack as u32 + b_deps_on_stack;
        let Some(s) = c.top() else { return out };
        let s_deps_in_buffer = self.deps_in_buffer(s, b);
        if c.has_head(s) {
            out.reduce = s_deps_in_buffer;
        } else {
            let gs = self.head[s as usize];
            out.left_arc = (self.root_ok[s as usize] || gs > b) as u32 + s_deps_in_buffer;
            if gs == b && self.labelled {
                out.left_label = Some(self.label[s as usize]);
            }
        }
        // b's gold head is reachable unless it was popped; after RIGHT-ARC only s remains.
        let b_head_lost = gb != s && (self.root_ok[b as usize] || gb > b || c.in_stack(gb));
        out.right_arc = b_head_lost as u32 + b_deps_on_stack;
        if gb == s && self.labelled {
            out.right_label = Some(self.label[b as usize]);
        }
        out
    }

    /// Gold arcs already unreachable in `c` (wrong head or label given, or no way left to build
    /// the arc). O(n): learners track it incrementally by adding the costs of actions taken.
    pub fn lost(&self, c: &Config) -> u32 {
        let front = c.front().unwrap_or(c.len() as u32 + 1);
        let mut lost = 0;
        for d in 1..=c.len() as u32 {
            let g = self.head[d as usize];
            let gold_label = self.label[d as usize];
            lost += match c.head(d) {
                Some(h) => (h != g || (self.labelled && c.label(d) != Some(gold_label))) as u32,
                // A root arc stays reachable while d has no head; it then gets the root label.
                None if g == 0 => !self.root_ok[d as usize] as u32,
                // Head popped, or both d and its head on the stack.
                None if c.in_stack(d) => (g < front) as u32,
                None if c.in_buffer(d) => (g < front && !c.in_stack(g)) as u32,
                None => unreachable!("a popped token always has a head"),
            };
        }
        lost
    }

    /// The transition this oracle takes among those of cost 0: the first legal one in the
    /// order LEFT-ARC, RIGHT-ARC, REDUCE, SHIFT, with the gold label where it matters.
    pub fn best(&self, c: &Config) -> Option<Transition> {
        let costs = self.costs(c);
        let s_label = c.top().map_or(0, |s| self.label[s as usize]);
        let b_label = c.front().map_or(0, |b| self.label[b as usize]);
        if costs.left_arc == 0 {
            Some(Transition::LeftArc(costs.left_label.unwrap_or(s_label)))
        } else if costs.right_arc == 0 {
            Some(Transition::RightArc(costs.right_label.unwrap_or(b_label)))
        } else if costs.reduce == 0 {
            Some(Transition::Reduce)
        } else if costs.shift == 0 {
            Some(Transition::Shift)
        } else {
            None
        }
    }
}

fn rows(n: usize, deps: impl Iterator<Item = usize>, head: &[u32]) -> (Vec<u32>, Vec<u32>) {
    let deps: Vec<usize> = deps.collect();
    let mut start = vec![0u32; n + 2];
    for &d in &deps {
        start[head[d] as usize + 1] += 1;
    }
    for h in 1..start.len() {
        start[h] += start[h - 1];
    }
    let mut fill = start.clone();
    let mut list = vec![0u32; deps.len()];
    // `deps` ascends, so every row comes out ascending.
    for &d in &deps {
        let h = head[d] as usize;
        list[fill[h] as usize] = d as u32;
        fill[h] += 1;
    }
    (start, list)
}

impl Guide for DynamicOracle {
    fn choose(&mut self, _system: &ArcEager, c: &Config) -> Result<Transition> {
        self.best(c).ok_or_else(|| {
            Error::invalid("no legal transition of cost 0: the configuration is terminal")
        })
    }
}

/// The canonical gold transition sequence of a projective tree: LEFT-ARC and RIGHT-ARC as
/// soon as their gold arc can be built, REDUCE as soon as the buffer front is related to a
/// token below the stack top, otherwise SHIFT. Defined on the configurations it leads to.
#[derive(Clone, Debug)]
pub struct StaticOracle {
    gold: DynamicOracle,
}

impl StaticOracle {
    pub fn new(system: &ArcEager, gold: &DepTree) -> Result<StaticOracle> {
        Ok(StaticOracle {
            gold: DynamicOracle::new(system, gold)?,
        })
    }

    pub fn next(&self, c: &Config) -> Option<Transition> {
        let g = &self.gold;
        let b = c.front()?;
        let Some(s) = c.top() else {
            return Some(Transition::Shift);
        };
        if g.gold_head(s) == b && !c.has_head(s) {
            return Some(Transition::LeftArc(g.gold_label(s)));
        }
        if g.gold_head(b) == s {
            return Some(Transition::RightArc(g.gold_label(b)));
        }
        let below = &c.stack()[..c.stack().len() - 1];
        let related = below
            .iter()
            .any(|&k| g.gold_head(b) == k || g.gold_head(k) == b);
        if c.has_head(s) && related {
            return Some(Transition::Reduce);
        }
        Some(Transition::Shift)
    }
}

impl Guide for StaticOracle {
    fn choose(&mut self, _system: &ArcEager, c: &Config) -> Result<Transition> {
        self.next(c)
            .ok_or_else(|| Error::invalid("the configuration is terminal"))
    }
}
