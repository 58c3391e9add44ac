//! Which observation features a parsing task builds: the items read from the stack, buffer
//! and arcs, and what is read of each ([`FeatureSet`]), and the config's changes to the set a
//! policy's default picks ([`FeatureOverrides`]).

/// Head of s0, leftmost and rightmost dependents of s0, leftmost dependent of b0.
pub(crate) const TREE_SLOTS: usize = 4;

/// Which observation features a parsing task builds. Validated into a [`ParsingTask`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct FeatureSet {
    /// Items read from the top of the stack, the front of the buffer, the latest arcs.
    pub stack: usize,
    pub buffer: usize,
    pub arcs: usize,
    /// Per-item geometry, relative geometry of stack top and buffer front, structure.
    pub geometry: bool,
    /// The partial tree around the decision (beyond the paper): the head of the stack top, its
    /// leftmost and rightmost dependents, the leftmost dependent of the buffer front, and (with
    /// geometry) the relative geometry of (second stack item, buffer front) and of (head of the
    /// stack top, buffer front). Closing brackets and operator arguments need to know which
    /// subtree the stack top belongs to.
    #[serde(default)]
    pub tree: bool,
    /// Beyond the paper: the observation starts with every item's position in the sentence
    /// (-1 when absent), for a policy that reads a bidirectional encoder there.
    #[serde(default)]
    pub pointers: bool,
    /// Beyond the paper: the transition taken last, one-hot (all zero at the first step).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub previous_action: bool,
    /// Beyond the paper: the parser also chooses each arc's relation (labelled arc-eager, whose
    /// dynamic oracle counts a wrong label on a gold arc as one more lost arc), and reads the
    /// relation of each stack and arc item, one-hot, after everything else. Whether the
    /// stack top hangs from its head by juxtaposition or as a subscript says what the next
    /// symbol on the baseline attaches to; an unlabelled parser has to infer it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub labels: bool,
    /// Beyond the paper: each item's slot holds its presence flag and geometry but not its
    /// appearance. For tokens whose appearance rows are ids (a treebank's words): only the
    /// encoder's embeddings can read them, at the item's position (needs `pointers`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub encoder_only: bool,
}

impl FeatureSet {
    /// The paper's MLP features: three items each, appearance only.
    pub fn paper_mlp() -> Self {
        FeatureSet {
            stack: 3,
            buffer: 3,
            arcs: 3,
            geometry: false,
            tree: false,
            pointers: false,
            previous_action: false,
            labels: false,
            encoder_only: false,
        }
    }

    /// The paper's seq2seq decoder features: the most recent item of each, appearance only.
    pub fn paper_seq2seq() -> Self {
        FeatureSet {
            stack: 1,
            buffer: 1,
            arcs: 1,
            geometry: false,
            tree: false,
            pointers: false,
            previous_action: false,
            labels: false,
            encoder_only: false,
        }
    }

    pub fn with_geometry(self) -> Self {
        FeatureSet {
            geometry: true,
            ..self
        }
    }

    pub fn with_tree(self) -> Self {
        FeatureSet { tree: true, ..self }
    }

    pub fn with_pointers(self) -> Self {
        FeatureSet {
            pointers: true,
            ..self
        }
    }

    /// Items whose position a pointer observation gives.
    pub(crate) fn pointer_count(&self) -> usize {
        if self.pointers {
            self.slots() + if self.tree { TREE_SLOTS } else { 0 }
        } else {
            0
        }
    }

    pub(crate) fn slots(&self) -> usize {
        self.stack + self.buffer + self.arcs
    }
}

/// Config `[parsing.features]`, beyond the paper: changes to the feature set `--features` picks
/// (the item counts of the paper's or of ours, whether the transition taken last is read, and
/// a labelled parser).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FeatureOverrides {
    /// Items read from the top of the stack, the front of the buffer, the latest arcs, in
    /// place of `--features`' counts.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stack: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub buffer: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arcs: Option<usize>,
    /// [`FeatureSet::previous_action`].
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub previous_action: bool,
    /// [`FeatureSet::labels`].
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub labels: bool,
}

impl FeatureOverrides {
    /// The most items one structure may give (a wider window is more likely a typo).
    pub const MAX_ITEMS: usize = 16;

    pub fn is_empty(&self) -> bool {
        *self == FeatureOverrides::default()
    }

    pub fn apply(&self, set: FeatureSet) -> FeatureSet {
        FeatureSet {
            stack: self.stack.unwrap_or(set.stack),
            buffer: self.buffer.unwrap_or(set.buffer),
            arcs: self.arcs.unwrap_or(set.arcs),
            previous_action: set.previous_action || self.previous_action,
            labels: set.labels || self.labels,
            ..set
        }
    }
}
