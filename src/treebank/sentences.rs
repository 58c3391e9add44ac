//! Treebank sentences as parsing instances: each word's ids ([`Lexicon`]) as its appearance,
//! no geometry, the gold tree from HEAD and DEPREL; and the feature set a treebank parser reads.

use super::lexicon::Lexicon;
use crate::error::{Error, Result};
use crate::parsing::conllu::Sentence;
use crate::parsing::eval::universal;
use crate::parsing::tree::{base_label, DepTree, Roots};
use crate::parsing::{ArcEager, FeatureSet, ParseInstance};
use ndarray::Array2;

/// The items a treebank parser reads: three of the stack, two of the buffer, the latest arc,
/// the partial tree around the decision (Kiperwasser & Goldberg 2016's extended set: s0-s2,
/// b0, and the outermost dependents), each at its place in the bidirectional encoder; the
/// relations of the stack and arc items, one-hot. No item slot holds ids: only the encoder's
/// embeddings read them.
pub fn feature_set() -> FeatureSet {
    FeatureSet {
        stack: 3,
        buffer: 2,
        arcs: 1,
        geometry: false,
        tree: true,
        pointers: true,
        previous_action: false,
        labels: true,
        encoder_only: true,
    }
}

/// The ids of every word of `s`, one row each.
pub fn ids(s: &Sentence, lex: &Lexicon, source: &str) -> Result<Array2<f32>> {
    let mut flat = Vec::with_capacity(s.len() * lex.width());
    for t in s.words() {
        lex.token_ids(t, &mut flat)
            .map_err(|e| Error::parse(source, t.line, e.to_string()))?;
    }
    Array2::from_shape_vec((s.len(), lex.width()), flat)
        .map_err(|e| Error::invalid(format!("{source}: {e}")))
}

/// The sentences of a file with words (a sentence of none is left out of training and scores
/// and written back unchanged by `parse`), as instances with their gold trees.
pub fn instances(
    sentences: &[Sentence],
    lex: &Lexicon,
    source: &str,
) -> Result<Vec<ParseInstance>> {
    sentences
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.is_empty())
        .map(|(i, s)| {
            let gold = s.tree(source, Roots::Multiple)?;
            let id = s
                .sent_id()
                .map_or_else(|| format!("{source}#{}", i + 1), str::to_string);
            ParseInstance::new(id, ids(s, lex, source)?, None, gold)
        })
        .collect()
}

/// Sentences to parse, whatever their HEAD column holds: a chain labelled with the system's
/// root relation stands in for the gold tree (the task's oracle needs one; its costs are
/// meaningless here).
pub fn to_parse(
    sentences: &[Sentence],
    lex: &Lexicon,
    system: &ArcEager,
    source: &str,
) -> Result<Vec<ParseInstance>> {
    let root = system.label_name(system.root_label()).to_string();
    sentences
        .iter()
        .enumerate()
        .filter(|(_, s)| !s.is_empty())
        .map(|(i, s)| {
            let n = s.len();
            let chain = DepTree::new((0..n).collect(), Some(vec![root.clone(); n]))
                .map_err(|e| Error::invalid(format!("{source}: {e}")))?;
            let id = s
                .sent_id()
                .map_or_else(|| format!("{source}#{}", i + 1), str::to_string);
            ParseInstance::new(id, ids(s, lex, source)?, None, chain)
        })
        .collect()
}

/// The labelled system over the relations of the training trees as the oracle sees them:
/// non-projective trees lifted, their lifted arcs relabelled `dep||head-relation`.
pub fn system(train: &[ParseInstance]) -> ArcEager {
    let lifted: Vec<DepTree> = train
        .iter()
        .map(|i| {
            if i.gold.is_projective() {
                i.gold.clone()
            } else {
                i.gold.lift()
            }
        })
        .collect();
    ArcEager::for_trees(lifted.iter())
}

/// `instances` with every relation the system does not know replaced by its universal part
/// when the system knows that, else by the root relation: the oracle of a dev or test file
/// needs known relations, and its scores compare heads (LAS is scored on the files).
pub fn with_known_relations(
    system: &ArcEager,
    instances: Vec<ParseInstance>,
) -> Result<Vec<ParseInstance>> {
    let root = system.label_name(system.root_label()).to_string();
    instances
        .into_iter()
        .map(|mut inst| {
            let Some(labels) = inst.gold.labels() else {
                return Ok(inst);
            };
            if labels.iter().all(|l| system.label_id(l).is_some()) {
                return Ok(inst);
            }
            let known = labels
                .iter()
                .map(|l| {
                    let base = universal(base_label(l));
                    if system.label_id(l).is_some() {
                        l.clone()
                    } else if system.label_id(base).is_some() {
                        base.to_string()
                    } else {
                        root.clone()
                    }
                })
                .collect();
            inst.gold =
                DepTree::with_roots(inst.gold.heads().to_vec(), Some(known), Roots::Multiple)
                    .map_err(|e| Error::invalid(format!("{}: {e}", inst.id)))?;
            Ok(inst)
        })
        .collect()
}
