//! Dependency parsing as a [`Task`]: arc-eager over a sequence of token feature vectors, with
//! the exact dynamic oracle as the expert.
//!
//! Observations follow the paper (the appearance features of the most recent items of stack,
//! buffer and arcs, zero-padded with a presence flag) and, beyond it, the geometry of those
//! items, the relative geometry of stack top and buffer front, and a few structural features.
//! With `FeatureSet::pointers`, each observation starts with the items' positions in the
//! sentence, for a policy that reads its encoder there (`Task::pointers`).

use super::augment::{AppearanceResample, GeometryJitter, WordDropout};
use super::features::{FeatureSet, TREE_SLOTS};
use super::instance::{ParseInstance, GEOMETRY_DIM, HEIGHT, WIDTH, X_MIN, Y_CENTRE, Y_MIN};
use crate::error::{Error, Result};
use crate::imitation::task::{Episodes, Expert, Observation, Outcome, Score};
use crate::parsing::tree::{base_label, DepTree, Roots, REATTACHED_LABEL};
use crate::parsing::{ArcEager, Config, DynamicOracle, Transition};
use ndarray::{Array2, ArrayView2, ArrayViewMut1};
use std::sync::Arc;

/// Relative features of (stack top, buffer front): horizontal gap, vertical offset of the
/// centres and of the tops, log height ratio, and a presence flag.
const RELATIVE_DIM: usize = 5;
/// Stack size / n, buffer size / n, stack top has a head, stack has a second item.
const STRUCTURAL_DIM: usize = 4;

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
    /// Per-episode word dropout (training roll-ins only).
    dropout: Option<Arc<WordDropout>>,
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
                lifted = known_lifts(&system, inst.gold.lift());
                &lifted
            };
            let oracle = DynamicOracle::new(&system, target)
                .map_err(|e| Error::invalid(format!("{}: {e}", inst.id)))?;
            oracles.push(oracle);
        }
        if features.encoder_only && !features.pointers {
            return Err(Error::invalid(
                "items without their appearance need pointers for the encoder to read them at",
            ));
        }
        let geo = if features.geometry { GEOMETRY_DIM } else { 0 };
        let slot_appearance = if features.encoder_only {
            0
        } else {
            appearance_dim
        };
        let slot_dim = 1 + slot_appearance + geo;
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
            dropout: None,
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
        let resample = AppearanceResample::new(p, &self.instances, classes)?;
        self.resample = Some(Arc::new(resample));
        Ok(self)
    }

    /// Every episode started from now on reads word ids dropped to the unknown id (see
    /// [`WordDropout`]); for a training task, as the jitter.
    pub fn with_word_dropout(mut self, dropout: WordDropout) -> Self {
        self.dropout = Some(Arc::new(dropout));
        self
    }

    /// Episodes started from now on read the data as it is.
    pub fn unperturbed(mut self) -> Self {
        self.jitter = None;
        self.resample = None;
        self.dropout = None;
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

    /// The tree of a finished episode, with one root: the arc-eager forest (every headless
    /// token on the root) made single-rooted by [`DepTree::single_rooted`], as UD requires
    /// of what `parse` writes. Training's costs stay those of the forest (the oracle's).
    /// A labelled parse of lifted relations (`dep||head-label`) is lowered back first.
    pub fn tree(&self, s: &ParseState) -> Result<DepTree> {
        let tree = self.system.tree(&s.config)?;
        let tree = if self.system.is_labelled() {
            tree.lower()
        } else {
            tree
        };
        Ok(tree.single_rooted(REATTACHED_LABEL))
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
        let a = if self.features.encoder_only {
            0
        } else {
            self.appearance_dim
        };
        ArrayViewMut1::from(&mut out[1..1 + a]).assign(&appearance.slice(ndarray::s![row, ..a]));
        if self.features.geometry {
            ArrayViewMut1::from(&mut out[1 + a..1 + a + GEOMETRY_DIM]).assign(&geometry.row(row));
        }
    }
}

/// `lifted` with each lifted relation (`dep||head`) the labelled `system` does not list read
/// as its own relation `dep`: the arc is still lifted for the oracle, and the parser, which
/// cannot mark it, leaves it lifted at output (as an unlabelled parser does).
fn known_lifts(system: &ArcEager, lifted: DepTree) -> DepTree {
    let Some(labels) = lifted.labels().filter(|_| system.is_labelled()) else {
        return lifted;
    };
    if labels.iter().all(|l| system.label_id(l).is_some()) {
        return lifted;
    }
    let labels = labels
        .iter()
        .map(|l| match system.label_id(l) {
            Some(_) => l.clone(),
            None => base_label(l).to_string(),
        })
        .collect();
    DepTree::with_roots(lifted.heads().to_vec(), Some(labels), Roots::Multiple)
        .expect("the heads of a tree")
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

impl Episodes for ParsingTask {
    type State = ParseState;

    fn len(&self) -> usize {
        self.instances.len()
    }

    fn num_actions(&self) -> usize {
        self.system.num_actions()
    }

    fn reset(&self, i: usize, seed: u64) -> ParseState {
        let inst = &self.instances[i];
        let perturbed = (self.jitter.is_some()
            || self.resample.is_some()
            || self.dropout.is_some())
        .then(|| {
            let geometry = self.jitter.map(|j| j.apply(&inst.geometry, seed));
            let resampled = self
                .resample
                .as_ref()
                .map(|r| r.apply(&self.instances, i, seed));
            let appearance = match &self.dropout {
                Some(d) => Some(d.apply(resampled.as_ref().unwrap_or(&inst.appearance), seed)),
                None => resampled,
            };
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

    fn legal(&self, s: &ParseState, out: &mut [bool]) {
        self.system.mask_into(&s.config, out);
    }

    fn is_done(&self, s: &ParseState) -> bool {
        s.config.is_terminal()
    }

    fn step(&self, s: &mut ParseState, action: usize) -> Result<f64> {
        let Some(&t) = self.transitions.get(action) else {
            return Err(Error::invalid(format!(
                "{}: action {action} is outside the table of {}",
                self.instances[s.instance].id,
                self.transitions.len()
            )));
        };
        let Some(cost) = self.oracles[s.instance].costs(&s.config).cost(t) else {
            return Err(Error::invalid(format!(
                "{}: illegal transition {t:?} with stack {:?} and buffer front {:?}",
                self.instances[s.instance].id,
                s.config.stack(),
                s.config.front()
            )));
        };
        self.system.apply(&mut s.config, t)?;
        s.last = Some(action);
        s.lost += cost;
        Ok(cost as f64)
    }
}

impl Observation for ParsingTask {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn pointers(&self) -> usize {
        self.features.pointer_count()
    }

    fn context_dim(&self) -> usize {
        self.contexts[0].ncols()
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
}

impl Expert for ParsingTask {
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
}

impl Score for ParsingTask {
    fn outcome(&self, s: &ParseState) -> Outcome {
        let inst = &self.instances[s.instance];
        // The tree `parse` writes and `eval` scores, so that training's UAS is theirs.
        let tree = self.tree(s).expect("finished episode");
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
