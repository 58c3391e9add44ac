//! Dependency parsing as a [`Task`]: arc-eager over a sequence of token feature vectors, with
//! the exact dynamic oracle as the expert.
//!
//! Observations follow the paper (the appearance features of the most recent items of stack,
//! buffer and arcs, zero-padded with a presence flag) and, beyond it, the geometry of those
//! items, the relative geometry of stack top and buffer front, and a few structural features.
//! With `FeatureSet::pointers`, each observation starts with the items' positions in the
//! sentence, for a policy that reads its encoder there (`Task::pointers`).

use crate::algebra::dataset::{Dataset, Expression, Split};
use crate::error::{Error, Result};
use crate::imitation::task::{Outcome, Task};
use crate::parsing::tree::DepTree;
use crate::parsing::{ArcEager, Config, DynamicOracle, Transition};
use ndarray::{Array2, ArrayView1, ArrayView2, ArrayViewMut1};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::sync::Arc;

/// Columns of a token's geometry row, as the algebra data provides it: x-min, y-min, width,
/// height, vertical centre, in units of the expression's median symbol height.
pub const GEOMETRY_DIM: usize = 5;
const X_MIN: usize = 0;
const Y_MIN: usize = 1;
const WIDTH: usize = 2;
const HEIGHT: usize = 3;
const Y_CENTRE: usize = 4;

/// Relative features of (stack top, buffer front): horizontal gap, vertical offset of the
/// centres and of the tops, log height ratio, and a presence flag.
const RELATIVE_DIM: usize = 5;
/// Stack size / n, buffer size / n, stack top has a head, stack has a second item.
const STRUCTURAL_DIM: usize = 4;
/// Head of s0, leftmost and rightmost dependents of s0, leftmost dependent of b0.
const TREE_SLOTS: usize = 4;

/// One sentence: per-token appearance features, optional geometry, and the gold tree.
#[derive(Clone, Debug)]
pub struct ParseInstance {
    pub id: String,
    /// `n x appearance_dim` (HoG for handwriting).
    pub appearance: Array2<f32>,
    /// `n x GEOMETRY_DIM`, or `0 x GEOMETRY_DIM` when the data has none.
    pub geometry: Array2<f32>,
    /// `n x ink_dim` online pen features for the symbol recognizer, or `n x 0` without them.
    /// The parser's observations never read them.
    pub ink: Array2<f32>,
    pub gold: DepTree,
}

impl ParseInstance {
    pub fn new(
        id: impl Into<String>,
        appearance: Array2<f32>,
        geometry: Option<Array2<f32>>,
        gold: DepTree,
    ) -> Result<Self> {
        let id = id.into();
        let n = gold.len();
        if appearance.nrows() != n {
            return Err(Error::invalid(format!(
                "{id}: {} feature rows for {n} tokens",
                appearance.nrows()
            )));
        }
        let geometry = geometry.unwrap_or_else(|| Array2::zeros((0, GEOMETRY_DIM)));
        if geometry.nrows() != 0 && geometry.dim() != (n, GEOMETRY_DIM) {
            return Err(Error::invalid(format!(
                "{id}: geometry has shape {:?}, expected ({n}, {GEOMETRY_DIM})",
                geometry.dim()
            )));
        }
        if appearance
            .iter()
            .chain(geometry.iter())
            .any(|v| !v.is_finite())
        {
            return Err(Error::invalid(format!(
                "{id}: a feature is NaN or infinite"
            )));
        }
        Ok(ParseInstance {
            id,
            appearance,
            geometry,
            ink: Array2::zeros((n, 0)),
            gold,
        })
    }

    /// The instance with online features `ink` (one row per token) for its recognizer.
    pub fn with_ink(mut self, ink: Array2<f32>) -> Result<Self> {
        if ink.nrows() != self.len() {
            return Err(Error::invalid(format!(
                "{}: {} online feature rows for {} tokens",
                self.id,
                ink.nrows(),
                self.len()
            )));
        }
        if ink.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "{}: an online feature is NaN or infinite",
                self.id
            )));
        }
        self.ink = ink;
        Ok(self)
    }

    pub fn len(&self) -> usize {
        self.gold.len()
    }

    pub fn is_empty(&self) -> bool {
        self.gold.is_empty()
    }

    /// A sentence to parse that has no gold tree. The task needs one for its expert, so a
    /// chain (each token headed by the one before) stands in: parses of it are real, its
    /// costs and scores are meaningless.
    pub fn to_parse(
        id: impl Into<String>,
        appearance: Array2<f32>,
        geometry: Option<Array2<f32>>,
    ) -> Result<Self> {
        let n = appearance.nrows();
        if n == 0 {
            return Err(Error::invalid(format!("{}: nothing to parse", id.into())));
        }
        let chain = DepTree::new((0..n).collect(), None).expect("a chain is a tree");
        ParseInstance::new(id, appearance, geometry, chain)
    }

    /// An expression of a prepared algebra dataset: HoG as appearance, its box geometry.
    pub fn from_expression(e: &Expression, hog_dim: usize) -> Result<Self> {
        let rows = e
            .symbols
            .iter()
            .map(|s| (s.features.as_slice(), &s.geometry));
        let (appearance, geometry) = feature_arrays(&e.id, rows, hog_dim)?;
        ParseInstance::new(e.id.clone(), appearance, Some(geometry), e.tree.clone())?.with_ink(
            ink_array(&e.id, e.symbols.iter().map(|s| s.ink.as_slice()))?,
        )
    }
}

/// Appearance (the first `hog_dim` stored features) and geometry matrices from per-symbol
/// rows, as both prepared datasets and raw ink provide them.
pub fn feature_arrays<'a>(
    id: &str,
    rows: impl ExactSizeIterator<Item = (&'a [f32], &'a [f32; GEOMETRY_DIM])>,
    hog_dim: usize,
) -> Result<(Array2<f32>, Array2<f32>)> {
    let n = rows.len();
    let mut appearance = Array2::zeros((n, hog_dim));
    let mut geometry = Array2::zeros((n, GEOMETRY_DIM));
    for (i, (features, geo)) in rows.enumerate() {
        if features.len() < hog_dim {
            return Err(Error::invalid(format!(
                "{id}: symbol {} has {} features, fewer than the {hog_dim} HoG values",
                i + 1,
                features.len()
            )));
        }
        appearance
            .row_mut(i)
            .assign(&ArrayView1::from(&features[..hog_dim]));
        geometry.row_mut(i).assign(&ArrayView1::from(&geo[..]));
    }
    Ok((appearance, geometry))
}

/// Per-symbol online feature rows as a matrix (zero columns when the rows are empty).
pub fn ink_array<'a>(
    id: &str,
    rows: impl ExactSizeIterator<Item = &'a [f32]>,
) -> Result<Array2<f32>> {
    let n = rows.len();
    let mut values = Vec::new();
    let mut width = None;
    for (i, r) in rows.enumerate() {
        if *width.get_or_insert(r.len()) != r.len() {
            return Err(Error::invalid(format!(
                "{id}: symbol {} has {} online features, symbol 1 has {}",
                i + 1,
                r.len(),
                width.unwrap_or(0)
            )));
        }
        values.extend_from_slice(r);
    }
    Array2::from_shape_vec((n, width.unwrap_or(0)), values)
        .map_err(|e| Error::invalid(format!("{id}: {e}")))
}

/// The sentences of one split of a prepared algebra dataset.
pub fn instances(ds: &Dataset, split: Split) -> Result<Vec<ParseInstance>> {
    ds.split(split)
        .map(|e| ParseInstance::from_expression(e, ds.meta.hog_dim))
        .collect()
}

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
    fn pointer_count(&self) -> usize {
        if self.pointers {
            self.slots() + if self.tree { TREE_SLOTS } else { 0 }
        } else {
            0
        }
    }

    fn slots(&self) -> usize {
        self.stack + self.buffer + self.arcs
    }
}

/// Config `[features]`, beyond the paper: changes to the feature set `--features` picks (the
/// item counts of the paper's or of ours, and whether the transition taken last is read).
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

/// The arc-eager parsing task over a set of sentences.
#[derive(Clone)]
pub struct ParsingTask {
    system: ArcEager,
    instances: Vec<ParseInstance>,
    oracles: Vec<DynamicOracle>,
    /// Encoder input per sentence: appearance (and geometry) of every token.
    contexts: Vec<Array2<f32>>,
    features: FeatureSet,
    appearance_dim: usize,
    /// Width of one item slot: presence flag, appearance, geometry, arc direction.
    slot_dim: usize,
    obs_dim: usize,
    /// Action table index -> transition, precomputed.
    transitions: Vec<Transition>,
    /// Per-episode random perturbation of the geometry (training roll-ins only).
    jitter: Option<GeometryJitter>,
    /// Per-episode resampling of the symbols' appearance (training roll-ins only).
    resample: Option<Arc<AppearanceResample>>,
}

/// Beyond the paper: each episode reads its sentence's geometry perturbed as another writer
/// might have laid it out: the whole expression stretched by `exp(u j)` horizontally and,
/// independently, vertically, and each symbol resized by `exp(u j / 2)` about its centre and
/// moved by `u j / 2` median symbol heights along each axis (every `u` uniform in [-1, 1],
/// drawn from the episode's seed). The appearance, the gold tree and the oracle are unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometryJitter {
    pub scale: f32,
}

impl GeometryJitter {
    /// `geometry` perturbed, from `seed`.
    pub fn apply(&self, geometry: &Array2<f32>, seed: u64) -> Array2<f32> {
        let j = self.scale;
        let mut rng = StdRng::seed_from_u64(seed);
        let mut u = move || rng.random_range(-1.0f32..=1.0);
        let (sx, sy) = ((u() * j).exp(), (u() * j).exp());
        let mut out = geometry.clone();
        for mut row in out.rows_mut() {
            let (r, dx, dy) = ((u() * j / 2.0).exp(), u() * j / 2.0, u() * j / 2.0);
            let cx = row[X_MIN] + row[WIDTH] / 2.0;
            let w = row[WIDTH] * sx * r;
            row[X_MIN] = sx * cx + dx - w / 2.0;
            row[WIDTH] = w;
            let yc = sy * row[Y_CENTRE] + dy;
            let above = (row[Y_CENTRE] - row[Y_MIN]) * sy * r;
            row[Y_MIN] = yc - above;
            row[Y_CENTRE] = yc;
            row[HEIGHT] *= sy * r;
        }
        out
    }
}

/// Beyond the paper: each episode reads each symbol's appearance, with probability `p`, from
/// a symbol of the same gold class drawn from all the task's sentences (from the episode's
/// seed), as the recognizer saw another writing of it. The parser fits the training split's
/// appearance closely (with HoG beside the posteriors it fits the training writers, and loses
/// on new ones); these episodes show it the recognition errors of other writings. Geometry, the
/// gold tree and the oracle are unchanged.
#[derive(Clone, Debug)]
pub struct AppearanceResample {
    p: f32,
    /// Each sentence's gold class per token.
    classes: Vec<Vec<usize>>,
    /// Each class's symbols: (sentence, token row).
    pool: Vec<Vec<(u32, u32)>>,
}

/// Keeps the resampling's draws apart from the geometry jitter's, which use the seed as it is.
const RESAMPLE_STREAM: u64 = 0x5EED_A99E_A4A4_CE01;

impl AppearanceResample {
    /// Sentence `i`'s appearance with its symbols resampled, from `seed`.
    fn apply(&self, instances: &[ParseInstance], i: usize, seed: u64) -> Array2<f32> {
        let mut rng = StdRng::seed_from_u64(seed ^ RESAMPLE_STREAM);
        let mut out = instances[i].appearance.clone();
        for (t, &c) in self.classes[i].iter().enumerate() {
            if rng.random::<f32>() < self.p {
                let pool = &self.pool[c];
                let (j, r) = pool[rng.random_range(0..pool.len())];
                out.row_mut(t)
                    .assign(&instances[j as usize].appearance.row(r as usize));
            }
        }
        out
    }
}

/// An episode's own perturbed geometry and appearance (each `None`: the sentence's own) and
/// the encoder input built from them.
#[derive(Debug)]
pub struct Perturbed {
    geometry: Option<Array2<f32>>,
    appearance: Option<Array2<f32>>,
    context: Array2<f32>,
}

/// A parser in the middle of a sentence.
#[derive(Clone, Debug)]
pub struct ParseState {
    pub instance: usize,
    pub config: Config,
    /// Gold arcs lost so far (the sum of the costs of the actions taken).
    pub lost: u32,
    /// The episode's perturbed geometry and appearance, under [`ParsingTask::with_jitter`] or
    /// [`ParsingTask::with_resampled_appearance`].
    pub perturbed: Option<Arc<Perturbed>>,
    /// The action taken last (none at the first step).
    pub last: Option<usize>,
}

impl ParsingTask {
    /// Checks the instances (same appearance width; geometry present if the feature set asks
    /// for it) and indexes their gold trees for the oracle. A non-projective gold tree is
    /// lifted (pseudo-projective) for the oracle, while scores count against the original.
    pub fn new(
        system: ArcEager,
        instances: Vec<ParseInstance>,
        features: FeatureSet,
    ) -> Result<Self> {
        let first = instances
            .first()
            .ok_or_else(|| Error::invalid("a parsing task needs at least one sentence"))?;
        let appearance_dim = first.appearance.ncols();
        if features.slots() == 0 {
            return Err(Error::invalid(
                "the feature set reads no stack, buffer or arc item",
            ));
        }
        let mut oracles = Vec::with_capacity(instances.len());
        for inst in &instances {
            if inst.appearance.ncols() != appearance_dim {
                return Err(Error::invalid(format!(
                    "{}: appearance features of width {}, the first sentence has {appearance_dim}",
                    inst.id,
                    inst.appearance.ncols()
                )));
            }
            if features.geometry && inst.geometry.nrows() == 0 {
                return Err(Error::invalid(format!(
                    "{}: the feature set asks for geometry and the sentence has none",
                    inst.id
                )));
            }
            let lifted;
            let target = if inst.gold.is_projective() {
                &inst.gold
            } else {
                lifted = inst.gold.lift();
                &lifted
            };
            let oracle = DynamicOracle::new(&system, target)
                .map_err(|e| Error::invalid(format!("{}: {e}", inst.id)))?;
            oracles.push(oracle);
        }
        let geo = if features.geometry { GEOMETRY_DIM } else { 0 };
        let slot_dim = 1 + appearance_dim + geo;
        let mut obs_dim = features.pointer_count() + features.slots() * slot_dim + features.arcs;
        if features.geometry {
            obs_dim += RELATIVE_DIM + STRUCTURAL_DIM;
        }
        if features.tree {
            obs_dim += TREE_SLOTS * slot_dim;
            if features.geometry {
                obs_dim += 2 * RELATIVE_DIM;
            }
        }
        if features.previous_action {
            obs_dim += system.num_actions();
        }
        if features.labels {
            if !system.is_labelled() {
                return Err(Error::invalid(
                    "the feature set reads arc labels and the transition system has none",
                ));
            }
            obs_dim += (features.stack + features.arcs) * system.num_labels();
        }
        let contexts = instances
            .iter()
            .map(|inst| context_of(&inst.appearance, &inst.geometry, features))
            .collect();
        let transitions = (0..system.num_actions())
            .map(|a| system.transition(a).expect("in the table"))
            .collect();
        Ok(ParsingTask {
            system,
            instances,
            oracles,
            contexts,
            features,
            appearance_dim,
            slot_dim,
            obs_dim,
            transitions,
            jitter: None,
            resample: None,
        })
    }

    /// Every episode started from now on reads its sentence's geometry perturbed by `jitter`
    /// (see [`GeometryJitter`]); for a training task: evaluation tasks read the data as it is.
    pub fn with_jitter(mut self, jitter: GeometryJitter) -> Result<Self> {
        if !(jitter.scale.is_finite() && jitter.scale > 0.0) {
            return Err(Error::invalid(format!(
                "the geometry jitter must be finite and > 0, got {}",
                jitter.scale
            )));
        }
        if !self.features.geometry {
            return Err(Error::invalid(
                "the geometry jitter needs features that read the geometry",
            ));
        }
        self.jitter = Some(jitter);
        Ok(self)
    }

    /// Every episode started from now on reads each symbol's appearance, with probability
    /// `p`, from another symbol of its class (see [`AppearanceResample`]); `classes` gives each
    /// sentence's gold class per token. For a training task, as the jitter.
    pub fn with_resampled_appearance(mut self, p: f32, classes: Vec<Vec<usize>>) -> Result<Self> {
        if !(p > 0.0 && p <= 1.0) {
            return Err(Error::invalid(format!(
                "the appearance resampling probability must be in (0, 1], got {p}"
            )));
        }
        if classes.len() != self.instances.len() {
            return Err(Error::invalid(format!(
                "classes for {} sentences, the task has {}",
                classes.len(),
                self.instances.len()
            )));
        }
        let mut pool: Vec<Vec<(u32, u32)>> = Vec::new();
        for (i, (inst, cs)) in self.instances.iter().zip(&classes).enumerate() {
            if cs.len() != inst.len() {
                return Err(Error::invalid(format!(
                    "{}: classes for {} tokens, the sentence has {}",
                    inst.id,
                    cs.len(),
                    inst.len()
                )));
            }
            for (t, &c) in cs.iter().enumerate() {
                if pool.len() <= c {
                    pool.resize_with(c + 1, Vec::new);
                }
                pool[c].push((i as u32, t as u32));
            }
        }
        self.resample = Some(Arc::new(AppearanceResample { p, classes, pool }));
        Ok(self)
    }

    /// Episodes started from now on read the data as it is.
    pub fn unperturbed(mut self) -> Self {
        self.jitter = None;
        self.resample = None;
        self
    }

    pub fn system(&self) -> &ArcEager {
        &self.system
    }

    pub fn instances(&self) -> &[ParseInstance] {
        &self.instances
    }

    pub fn features(&self) -> FeatureSet {
        self.features
    }

    /// The tree of a finished episode.
    pub fn tree(&self, s: &ParseState) -> Result<DepTree> {
        self.system.tree(&s.config)
    }

    pub fn transition(&self, action: usize) -> Transition {
        self.transitions[action]
    }

    /// The geometry episode `s` reads.
    fn geometry<'a>(&'a self, s: &'a ParseState) -> &'a Array2<f32> {
        match s.perturbed.as_deref().and_then(|p| p.geometry.as_ref()) {
            Some(g) => g,
            None => &self.instances[s.instance].geometry,
        }
    }

    /// The appearance episode `s` reads.
    fn appearance<'a>(&'a self, s: &'a ParseState) -> &'a Array2<f32> {
        match s.perturbed.as_deref().and_then(|p| p.appearance.as_ref()) {
            Some(a) => a,
            None => &self.instances[s.instance].appearance,
        }
    }

    /// Writes one item slot: presence, appearance, geometry (and nothing for an absent item).
    fn write_slot(
        &self,
        appearance: &Array2<f32>,
        geometry: &Array2<f32>,
        token: Option<u32>,
        out: &mut [f32],
    ) {
        out.fill(0.0);
        let Some(t) = token else { return };
        let row = t as usize - 1;
        out[0] = 1.0;
        let a = self.appearance_dim;
        ArrayViewMut1::from(&mut out[1..1 + a]).assign(&appearance.row(row));
        if self.features.geometry {
            ArrayViewMut1::from(&mut out[1 + a..1 + a + GEOMETRY_DIM]).assign(&geometry.row(row));
        }
    }
}

/// The encoder input of a sentence: appearance, and geometry when the features read it.
fn context_of(
    appearance: &Array2<f32>,
    geometry: &Array2<f32>,
    features: FeatureSet,
) -> Array2<f32> {
    if features.geometry {
        ndarray::concatenate(ndarray::Axis(1), &[appearance.view(), geometry.view()])
            .expect("rows agree")
    } else {
        appearance.clone()
    }
}

/// Relative geometry of a left item and a right item: horizontal gap, vertical offset of the
/// centres and of the tops, log height ratio, presence flag (all zero when either is absent).
fn relative(g: &Array2<f32>, left: Option<u32>, right: Option<u32>, rel: &mut [f32]) {
    rel.fill(0.0);
    let (Some(l), Some(r)) = (left, right) else {
        return;
    };
    let (lr, rr) = (l as usize - 1, r as usize - 1);
    rel[0] = g[[rr, X_MIN]] - (g[[lr, X_MIN]] + g[[lr, WIDTH]]);
    rel[1] = g[[rr, Y_CENTRE]] - g[[lr, Y_CENTRE]];
    rel[2] = g[[rr, Y_MIN]] - g[[lr, Y_MIN]];
    rel[3] = ((g[[rr, HEIGHT]] + 1e-3) / (g[[lr, HEIGHT]] + 1e-3)).ln();
    rel[4] = 1.0;
}

impl Task for ParsingTask {
    type State = ParseState;

    fn len(&self) -> usize {
        self.instances.len()
    }

    fn num_actions(&self) -> usize {
        self.system.num_actions()
    }

    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn pointers(&self) -> usize {
        self.features.pointer_count()
    }

    fn context_dim(&self) -> usize {
        self.contexts[0].ncols()
    }

    fn reset(&self, i: usize, seed: u64) -> ParseState {
        let inst = &self.instances[i];
        let perturbed = (self.jitter.is_some() || self.resample.is_some()).then(|| {
            let geometry = self.jitter.map(|j| j.apply(&inst.geometry, seed));
            let appearance = self
                .resample
                .as_ref()
                .map(|r| r.apply(&self.instances, i, seed));
            let context = context_of(
                appearance.as_ref().unwrap_or(&inst.appearance),
                geometry.as_ref().unwrap_or(&inst.geometry),
                self.features,
            );
            Arc::new(Perturbed {
                geometry,
                appearance,
                context,
            })
        });
        ParseState {
            instance: i,
            config: Config::new(inst.len()),
            lost: 0,
            perturbed,
            last: None,
        }
    }

    fn context<'a>(&'a self, s: &'a ParseState) -> Option<ArrayView2<'a, f32>> {
        Some(match &s.perturbed {
            Some(p) => p.context.view(),
            None => self.contexts[s.instance].view(),
        })
    }

    fn observe(&self, s: &ParseState, out: &mut [f32]) {
        assert_eq!(
            out.len(),
            self.obs_dim,
            "observation buffer of the wrong width"
        );
        let geo = self.geometry(s);
        let look = self.appearance(s);
        let c = &s.config;
        let f = self.features;
        let d = self.slot_dim;
        let np = f.pointer_count();
        let (pointers, out) = out.split_at_mut(np);
        let mut pointed = 0;
        let mut point = |tok: Option<u32>| {
            if pointed < np {
                pointers[pointed] = tok.map_or(-1.0, |t| (t - 1) as f32);
                pointed += 1;
            }
        };
        let mut at = 0;
        let stack = c.stack();
        for k in 0..f.stack {
            let tok = stack.len().checked_sub(k + 1).map(|i| stack[i]);
            point(tok);
            self.write_slot(look, geo, tok, &mut out[at..at + d]);
            at += d;
        }
        for k in 0..f.buffer {
            let tok = c.front().map(|b| b + k as u32).filter(|&t| c.in_buffer(t));
            point(tok);
            self.write_slot(look, geo, tok, &mut out[at..at + d]);
            at += d;
        }
        let arcs = c.arcs();
        for k in 0..f.arcs {
            let dep = arcs.len().checked_sub(k + 1).map(|i| arcs[i]);
            point(dep);
            self.write_slot(look, geo, dep, &mut out[at..at + d]);
            at += d;
            // Direction of the arc: 1 when the head is to the left of the dependent.
            out[at] = dep.map_or(0.0, |t| (c.head(t).unwrap_or(0) < t) as u8 as f32);
            at += 1;
        }
        if f.geometry {
            relative(geo, c.top(), c.front(), &mut out[at..at + RELATIVE_DIM]);
            at += RELATIVE_DIM;
            let n = c.len().max(1) as f32;
            out[at] = stack.len() as f32 / n;
            out[at + 1] = c.buffer_len() as f32 / n;
            out[at + 2] = c.top().is_some_and(|t| c.has_head(t)) as u8 as f32;
            out[at + 3] = (stack.len() >= 2) as u8 as f32;
            at += STRUCTURAL_DIM;
        }
        if f.tree {
            let s0 = c.top();
            let (mut s0_left, mut s0_right, mut b0_left) = (None, None, None);
            for &dep in c.arcs() {
                let h = c.head(dep);
                if h.is_some() && h == s0 {
                    s0_left = Some(s0_left.map_or(dep, |l: u32| l.min(dep)));
                    s0_right = Some(s0_right.map_or(dep, |r: u32| r.max(dep)));
                }
                if h.is_some() && h == c.front() {
                    b0_left = Some(b0_left.map_or(dep, |l: u32| l.min(dep)));
                }
            }
            let s0_head = s0.and_then(|t| c.head(t)).filter(|&h| h > 0);
            for tok in [s0_head, s0_left, s0_right, b0_left] {
                point(tok);
                self.write_slot(look, geo, tok, &mut out[at..at + d]);
                at += d;
            }
            if f.geometry {
                let s1 = stack.len().checked_sub(2).map(|i| stack[i]);
                relative(geo, s1, c.front(), &mut out[at..at + RELATIVE_DIM]);
                at += RELATIVE_DIM;
                relative(geo, s0_head, c.front(), &mut out[at..at + RELATIVE_DIM]);
                at += RELATIVE_DIM;
            }
        }
        if f.previous_action {
            let n = self.system.num_actions();
            out[at..at + n].fill(0.0);
            if let Some(a) = s.last {
                out[at + a] = 1.0;
            }
            at += n;
        }
        if f.labels {
            let nl = self.system.num_labels();
            let stack_items =
                (0..f.stack).map(|k| stack.len().checked_sub(k + 1).map(|i| stack[i]));
            let arc_items = (0..f.arcs).map(|k| arcs.len().checked_sub(k + 1).map(|i| arcs[i]));
            for tok in stack_items.chain(arc_items) {
                out[at..at + nl].fill(0.0);
                if let Some(l) = tok.and_then(|t| c.label(t)) {
                    out[at + l as usize] = 1.0;
                }
                at += nl;
            }
        }
        debug_assert_eq!(np + at, self.obs_dim);
        debug_assert_eq!(pointed, np);
    }

    fn legal(&self, s: &ParseState, out: &mut [bool]) {
        self.system.mask_into(&s.config, out);
    }

    fn is_done(&self, s: &ParseState) -> bool {
        s.config.is_terminal()
    }

    fn step(&self, s: &mut ParseState, action: usize) -> f64 {
        let t = self.transitions[action];
        let cost = self.oracles[s.instance]
            .costs(&s.config)
            .cost(t)
            .unwrap_or_else(|| {
                panic!("illegal action {t:?} taken: learners must respect the mask")
            });
        self.system.apply(&mut s.config, t).expect("legal");
        s.last = Some(action);
        s.lost += cost;
        cost as f64
    }

    fn expert_action(&self, s: &ParseState) -> usize {
        let t = self.oracles[s.instance]
            .best(&s.config)
            .expect("a non-terminal configuration has a zero-cost action");
        self.system.action_index(t)
    }

    fn expert_q(&self, s: &ParseState, out: &mut [f32]) {
        self.oracles[s.instance]
            .costs(&s.config)
            .fill(&self.system, out);
        let lost = s.lost as f32;
        for q in out.iter_mut() {
            *q += lost;
        }
    }

    fn outcome(&self, s: &ParseState) -> Outcome {
        let inst = &self.instances[s.instance];
        let tree = self.system.tree(&s.config).expect("finished episode");
        let (right, n) = tree.correct_heads(&inst.gold);
        Outcome {
            cost: (n - right) as f64,
            size: n as f64,
        }
    }

    fn metric_name(&self) -> &'static str {
        "uas"
    }

    fn metric(&self, outcomes: &[Outcome]) -> f64 {
        // Correct heads over tokens, computed as `eval` computes UAS (the same float).
        let (wrong, n) = outcomes
            .iter()
            .fold((0.0, 0.0), |(w, n), o| (w + o.cost, n + o.size));
        if n == 0.0 {
            0.0
        } else {
            (n - wrong) / n
        }
    }
}
