//! The arc-eager transition system (Nivre 2003, 2008).
//!
//! # Root convention: post-hoc root attachment
//!
//! The stack starts empty and the buffer holds tokens `1..=n`; there is no root token on the
//! stack or in the buffer. The parse is over when the buffer is empty, and every token still
//! without a head is then attached to the root (head 0, the system's root label).
//!
//! Why this one: no transition is ever needed to attach the root, so no configuration is a
//! dead end (SHIFT is legal whenever the parse is not over), the action set needs no special
//! case for the root, and a gold tree's root arc is kept exactly by never giving the root word
//! a head. The cost of an action on the root arc is therefore simple: it is lost precisely when
//! an action gives the gold root word a head (LEFT-ARC on it, or RIGHT-ARC onto it). Trees
//! may come out with several roots when the policy leaves several tokens headless; the oracle
//! counts every such token but the gold root as an error.
//!
//! The buffer is always a suffix `front..=n` of the sentence, so it is stored as one index.

use crate::error::{Error, Result};
use crate::parsing::tree::{DepTree, Roots};
use std::collections::BTreeSet;

/// Index of an arc label in [`ArcEager::labels`].
pub type Label = u32;

/// Marker for "no head yet" in [`Config`].
pub const NO_HEAD: u32 = u32::MAX;

/// An arc-eager transition. `s` is the stack top, `b` the buffer front.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Transition {
    /// Precondition: the buffer is not empty.
    /// Effect: push `b` onto the stack.
    /// Cost: gold arcs between `b` and the stack: `b`'s gold head if it is on the stack, and
    /// `b`'s gold dependents on the stack that still have no head.
    Shift,
    /// Precondition: the stack is not empty, `s` has a head, the buffer is not empty.
    /// Effect: pop `s`.
    /// Cost: `s`'s gold dependents in the buffer.
    Reduce,
    /// Precondition: the stack and the buffer are not empty and `s` has no head.
    /// Effect: add `b -> s` with the label, pop `s`.
    /// Cost: `s`'s gold head if it is in the buffer after `b` or is the root, plus `s`'s gold
    /// dependents in the buffer (`b` included: a gold `s -> b` is lost), plus 1 in the labelled
    /// system if `b -> s` is gold and the label is wrong.
    LeftArc(Label),
    /// Precondition: the stack and the buffer are not empty.
    /// Effect: add `s -> b` with the label, push `b`.
    /// Cost: `b`'s gold head unless it is `s` (when it is the root, anywhere in the buffer, or
    /// on the stack below `s`), plus `b`'s gold dependents on the stack that still have no head
    /// (`s` included: a gold `b -> s` is lost), plus 1 in the labelled system if `s -> b` is
    /// gold and the label is wrong.
    RightArc(Label),
}

impl Transition {
    pub fn kind(self) -> Kind {
        match self {
            Transition::Shift => Kind::Shift,
            Transition::Reduce => Kind::Reduce,
            Transition::LeftArc(_) => Kind::LeftArc,
            Transition::RightArc(_) => Kind::RightArc,
        }
    }
}

/// A transition without its label.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    Shift,
    Reduce,
    LeftArc,
    RightArc,
}

/// Which kinds of transition are legal in a configuration (labels never restrict legality).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Legal {
    pub shift: bool,
    pub reduce: bool,
    pub left_arc: bool,
    pub right_arc: bool,
}

impl Legal {
    pub fn allows(&self, k: Kind) -> bool {
        match k {
            Kind::Shift => self.shift,
            Kind::Reduce => self.reduce,
            Kind::LeftArc => self.left_arc,
            Kind::RightArc => self.right_arc,
        }
    }

    pub fn any(&self) -> bool {
        self.shift || self.reduce || self.left_arc || self.right_arc
    }
}

/// A parser configuration over a sentence of `n` tokens.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Config {
    n: u32,
    stack: Vec<u32>,
    /// First token of the buffer; the buffer is `front..=n`, empty when `front > n`.
    front: u32,
    /// `heads[d]` for token `d` (index 0 unused), [`NO_HEAD`] when not attached yet.
    heads: Vec<u32>,
    labels: Vec<Label>,
    in_stack: Vec<bool>,
    /// Dependents in the order their arcs were built (features read the latest arcs).
    arcs: Vec<u32>,
}

impl Config {
    /// The initial configuration: empty stack, all tokens in the buffer, no arcs.
    pub fn new(n: usize) -> Config {
        let n32 = n as u32;
        Config {
            n: n32,
            stack: Vec::with_capacity(n),
            front: 1,
            heads: vec![NO_HEAD; n + 1],
            labels: vec![0; n + 1],
            in_stack: vec![false; n + 1],
            arcs: Vec::with_capacity(n),
        }
    }

    /// Dependents of the arcs built so far, oldest first; the head of `d` is `head(d)`.
    pub fn arcs(&self) -> &[u32] {
        &self.arcs
    }

    pub fn len(&self) -> usize {
        self.n as usize
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The stack, bottom first.
    pub fn stack(&self) -> &[u32] {
        &self.stack
    }

    /// The stack top `s`.
    pub fn top(&self) -> Option<u32> {
        self.stack.last().copied()
    }

    /// The buffer front `b`, `None` when the buffer is empty.
    pub fn front(&self) -> Option<u32> {
        (self.front <= self.n).then_some(self.front)
    }

    /// The buffer, front first.
    pub fn buffer(&self) -> std::ops::RangeInclusive<u32> {
        self.front..=self.n
    }

    pub fn buffer_len(&self) -> usize {
        (self.n + 1 - self.front) as usize
    }

    pub fn in_stack(&self, d: u32) -> bool {
        self.in_stack[d as usize]
    }

    /// Whether `d` is in the buffer.
    pub fn in_buffer(&self, d: u32) -> bool {
        d >= self.front && d <= self.n
    }

    /// The head given to `d` so far.
    pub fn head(&self, d: u32) -> Option<u32> {
        let h = self.heads[d as usize];
        (h != NO_HEAD).then_some(h)
    }

    pub fn has_head(&self, d: u32) -> bool {
        self.heads[d as usize] != NO_HEAD
    }

    /// The label of `d`'s arc, if it has one.
    pub fn label(&self, d: u32) -> Option<Label> {
        self.has_head(d).then(|| self.labels[d as usize])
    }

    /// The parse is over: the buffer is empty.
    pub fn is_terminal(&self) -> bool {
        self.front > self.n
    }
}

/// The transition system: the label set and the root label, the legality of transitions,
/// their effect, and the action table that maps transitions to indices `0..num_actions()`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ArcEager {
    labels: Vec<String>,
    root_label: Label,
    labelled: bool,
}

impl ArcEager {
    /// An unlabelled system: one label, `_`, also used for the root.
    pub fn unlabelled() -> ArcEager {
        ArcEager {
            labels: vec!["_".to_string()],
            root_label: 0,
            labelled: false,
        }
    }

    /// A labelled system over `labels` (deduplicated, sorted); `root_label` is the label of
    /// post-hoc root attachments and is added to the set if missing.
    pub fn labelled<I, S>(labels: I, root_label: &str) -> ArcEager
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut set: BTreeSet<String> = labels.into_iter().map(Into::into).collect();
        set.insert(root_label.to_string());
        let labels: Vec<String> = set.into_iter().collect();
        let root_label = labels.iter().position(|l| l == root_label).unwrap() as Label;
        ArcEager {
            labels,
            root_label,
            labelled: true,
        }
    }

    /// A labelled system over every label of `trees`; the root label is the commonest label
    /// of root words (ties: the first in sort order), `root` when there is none.
    pub fn for_trees<'a>(trees: impl IntoIterator<Item = &'a DepTree> + Clone) -> ArcEager {
        let mut root_counts: std::collections::BTreeMap<&str, usize> = Default::default();
        for t in trees.clone() {
            for r in t.roots() {
                if let Some(l) = t.label(r) {
                    *root_counts.entry(l).or_default() += 1;
                }
            }
        }
        let root = root_counts
            .iter()
            .rev()
            .max_by_key(|(_, &n)| n)
            .map_or("root", |(l, _)| l)
            .to_string();
        let labels = trees
            .into_iter()
            .flat_map(|t| t.labels().unwrap_or(&[]).to_vec())
            .collect::<Vec<_>>();
        ArcEager::labelled(labels, &root)
    }

    pub fn is_labelled(&self) -> bool {
        self.labelled
    }

    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    pub fn num_labels(&self) -> usize {
        self.labels.len()
    }

    pub fn root_label(&self) -> Label {
        self.root_label
    }

    pub fn label_id(&self, label: &str) -> Option<Label> {
        self.labels
            .iter()
            .position(|l| l == label)
            .map(|i| i as Label)
    }

    pub fn label_name(&self, l: Label) -> &str {
        &self.labels[l as usize]
    }

    /// Size of the action table: SHIFT, REDUCE, then LEFT-ARC and RIGHT-ARC for each label.
    pub fn num_actions(&self) -> usize {
        2 + 2 * self.labels.len()
    }

    pub fn action_index(&self, t: Transition) -> usize {
        let nl = self.labels.len();
        match t {
            Transition::Shift => 0,
            Transition::Reduce => 1,
            Transition::LeftArc(l) => 2 + l as usize,
            Transition::RightArc(l) => 2 + nl + l as usize,
        }
    }

    pub fn transition(&self, index: usize) -> Option<Transition> {
        let nl = self.labels.len();
        match index {
            0 => Some(Transition::Shift),
            1 => Some(Transition::Reduce),
            i if i < 2 + nl => Some(Transition::LeftArc((i - 2) as Label)),
            i if i < 2 + 2 * nl => Some(Transition::RightArc((i - 2 - nl) as Label)),
            _ => None,
        }
    }

    /// Legal transition kinds in `c` (see each [`Transition`] for its precondition).
    pub fn legal(&self, c: &Config) -> Legal {
        if c.is_terminal() {
            return Legal::default();
        }
        match c.top() {
            None => Legal {
                shift: true,
                ..Legal::default()
            },
            Some(s) => {
                let headed = c.has_head(s);
                Legal {
                    shift: true,
                    reduce: headed,
                    left_arc: !headed,
                    right_arc: true,
                }
            }
        }
    }

    pub fn is_legal(&self, c: &Config, t: Transition) -> bool {
        let label_ok = match t {
            Transition::LeftArc(l) | Transition::RightArc(l) => (l as usize) < self.labels.len(),
            _ => true,
        };
        label_ok && self.legal(c).allows(t.kind())
    }

    /// Writes the legal-action mask over the action table into `mask`.
    pub fn mask_into(&self, c: &Config, mask: &mut [bool]) {
        assert_eq!(mask.len(), self.num_actions(), "mask of the wrong length");
        let legal = self.legal(c);
        let nl = self.labels.len();
        mask[0] = legal.shift;
        mask[1] = legal.reduce;
        mask[2..2 + nl].fill(legal.left_arc);
        mask[2 + nl..].fill(legal.right_arc);
    }

    /// Applies `t` to `c`; an illegal transition is an error and leaves `c` unchanged.
    pub fn apply(&self, c: &mut Config, t: Transition) -> Result<()> {
        if !self.is_legal(c, t) {
            return Err(Error::invalid(format!(
                "illegal transition {t:?} with stack {:?} and buffer front {:?}",
                c.stack,
                c.front()
            )));
        }
        match t {
            Transition::Shift => {
                let b = c.front;
                c.stack.push(b);
                c.in_stack[b as usize] = true;
                c.front += 1;
            }
            Transition::Reduce => {
                let s = c.stack.pop().unwrap();
                c.in_stack[s as usize] = false;
            }
            Transition::LeftArc(l) => {
                let s = c.stack.pop().unwrap();
                c.in_stack[s as usize] = false;
                c.heads[s as usize] = c.front;
                c.labels[s as usize] = l;
                c.arcs.push(s);
            }
            Transition::RightArc(l) => {
                let s = *c.stack.last().unwrap();
                let b = c.front;
                c.heads[b as usize] = s;
                c.labels[b as usize] = l;
                c.arcs.push(b);
                c.stack.push(b);
                c.in_stack[b as usize] = true;
                c.front += 1;
            }
        }
        Ok(())
    }

    /// The tree of a terminal configuration, with post-hoc root attachment of headless tokens.
    pub fn tree(&self, c: &Config) -> Result<DepTree> {
        if !c.is_terminal() {
            return Err(Error::invalid(
                "the parse is not over: the buffer is not empty",
            ));
        }
        let n = c.len();
        let mut heads = Vec::with_capacity(n);
        let mut labels = Vec::with_capacity(n);
        for d in 1..=c.n {
            match c.head(d) {
                Some(h) => {
                    heads.push(h as usize);
                    labels.push(self.label_name(c.labels[d as usize]).to_string());
                }
                None => {
                    heads.push(0);
                    labels.push(self.label_name(self.root_label).to_string());
                }
            }
        }
        let labels = self.labelled.then_some(labels);
        DepTree::with_roots(heads, labels, Roots::Multiple)
            .map_err(|e| Error::invalid(format!("arc-eager produced an invalid tree: {e}")))
    }

    /// Runs `guide` from the initial configuration of an `n`-token sentence to the end.
    pub fn parse(&self, n: usize, guide: &mut dyn Guide) -> Result<DepTree> {
        let mut c = Config::new(n);
        while !c.is_terminal() {
            let t = guide.choose(self, &c)?;
            self.apply(&mut c, t)?;
        }
        self.tree(&c)
    }
}

/// "Given a configuration, choose a transition", for one parser loop ([`ArcEager::parse`]): the
/// static and dynamic oracles and the random guide implement it (`oracle-check`, the oracle
/// tests). Learned policies do not: they decide through the imitation core's task interface,
/// step-synchronously over a batch of sentences with their recurrent state, on
/// [`crate::parsing::ParsingTask`], whose expert is the same dynamic oracle.
pub trait Guide {
    /// A legal transition for the non-terminal configuration `c`.
    fn choose(&mut self, system: &ArcEager, c: &Config) -> Result<Transition>;
}
