//! The parsing tasks of a prepared algebra dataset's splits, with the appearance a run asks for:
//! HoG, gold classes, or a recognizer's posteriors (out-of-fold on the training split).

use super::recognition::Recognition;
use super::Appearance;
use crate::algebra::convert::{DEP_LABELS, ROOT};
use crate::algebra::dataset::{Dataset, Expression, Split};
use crate::algebra::recognize::SymbolClassifier;
use crate::error::{Error, Result};
use crate::parsing::instance::{feature_arrays, ink_array};
use crate::parsing::{ArcEager, FeatureSet, ParseInstance, ParsingTask};
use ndarray::{Array2, ArrayView2, Axis};
use std::collections::HashMap;

/// An expression of a prepared algebra dataset as a sentence to parse: HoG as appearance, its
/// box geometry, its online pen features.
pub fn instance(e: &Expression, hog_dim: usize) -> Result<ParseInstance> {
    let rows = e
        .symbols
        .iter()
        .map(|s| (s.features.as_slice(), &s.geometry));
    let (appearance, geometry) = feature_arrays(&e.id, rows, hog_dim)?;
    ParseInstance::new(e.id.clone(), appearance, Some(geometry), e.tree.clone())?.with_ink(
        ink_array(&e.id, e.symbols.iter().map(|s| s.ink.as_slice()))?,
    )
}

/// The sentences of one split of a prepared algebra dataset.
pub fn instances(ds: &Dataset, split: Split) -> Result<Vec<ParseInstance>> {
    ds.split(split)
        .map(|e| instance(e, ds.meta.hog_dim))
        .collect()
}

/// `inst` with the appearance `clf`'s posteriors of its symbols (from its HoG and geometry) give.
pub(crate) fn recognized(
    inst: ParseInstance,
    clf: &SymbolClassifier,
    appearance: Appearance,
) -> Result<ParseInstance> {
    let x = clf.inputs_for(
        inst.appearance.view(),
        inst.geometry.view(),
        inst.ink.view(),
    )?;
    let post = clf.posteriors(x.view())?;
    with_posteriors(inst, post.view(), appearance)
}

/// Replaces or extends an instance's appearance (HoG) with class posteriors.
fn with_posteriors(
    mut inst: ParseInstance,
    posteriors: ArrayView2<f32>,
    appearance: Appearance,
) -> Result<ParseInstance> {
    inst.appearance = match appearance {
        Appearance::Hog | Appearance::Gold => return Ok(inst),
        Appearance::Posterior => posteriors.to_owned(),
        Appearance::Both => ndarray::concatenate(Axis(1), &[inst.appearance.view(), posteriors])
            .map_err(|e| Error::invalid(format!("{}: {e}", inst.id)))?,
    };
    Ok(inst)
}

/// The instances of `split` with the appearance a run asks for: HoG, gold classes, or the
/// posteriors of `classifier`, except for instances `out_of_fold` holds posteriors of (the
/// training split's, from [`Recognition`]).
fn split_instances(
    ds: &Dataset,
    split: Split,
    appearance: Appearance,
    classifier: Option<&SymbolClassifier>,
    out_of_fold: Option<&HashMap<String, Array2<f32>>>,
) -> Result<Vec<ParseInstance>> {
    let plain = instances(ds, split)?;
    match appearance {
        Appearance::Hog => return Ok(plain),
        Appearance::Gold => {
            let c = ds.meta.classes.len();
            return plain
                .into_iter()
                .zip(ds.split(split))
                .map(|(mut inst, e)| {
                    inst.appearance = Array2::zeros((e.len(), c));
                    for (i, s) in e.symbols.iter().enumerate() {
                        inst.appearance[[i, s.class_id]] = 1.0;
                    }
                    Ok(inst)
                })
                .collect();
        }
        Appearance::Posterior | Appearance::Both => {}
    }
    let clf = classifier
        .ok_or_else(|| Error::invalid("posterior appearance needs a symbol recognizer"))?;
    plain
        .into_iter()
        .map(|inst| match out_of_fold.and_then(|m| m.get(&inst.id)) {
            Some(p) if split == Split::Train => {
                let p = p.clone();
                with_posteriors(inst, p.view(), appearance)
            }
            _ => recognized(inst, clf, appearance),
        })
        .collect()
}

/// The parsing tasks of the three splits.
pub struct ParsingSplits {
    pub train: ParsingTask,
    pub validation: ParsingTask,
    pub test: ParsingTask,
}

/// The task of one split (unlabelled arc-eager: the experiments score heads).
pub fn split_task(ds: &Dataset, split: Split, features: FeatureSet) -> Result<ParsingTask> {
    split_task_with(ds, split, features, Appearance::Hog, None, None)
}

pub(crate) fn split_task_with(
    ds: &Dataset,
    split: Split,
    features: FeatureSet,
    appearance: Appearance,
    classifier: Option<&SymbolClassifier>,
    out_of_fold: Option<&HashMap<String, Array2<f32>>>,
) -> Result<ParsingTask> {
    let inst = split_instances(ds, split, appearance, classifier, out_of_fold)?;
    if inst.is_empty() {
        return Err(Error::invalid(format!(
            "dataset {}: the {} split is empty",
            ds.meta.name,
            split.as_str()
        )));
    }
    ParsingTask::new(system(features), inst, features)
}

/// The transition system a feature set parses with: unlabelled arc-eager (the experiments score
/// heads), or labelled with the algebra conversion's relations when it reads labels.
pub fn system(features: FeatureSet) -> ArcEager {
    if features.labels {
        ArcEager::labelled(DEP_LABELS, ROOT)
    } else {
        ArcEager::unlabelled()
    }
}

/// The three tasks; with posterior appearance, `recognition` must be given.
pub fn parsing_splits(
    ds: &Dataset,
    features: FeatureSet,
    appearance: Appearance,
    recognition: Option<&Recognition>,
) -> Result<ParsingSplits> {
    let task = |split| {
        split_task_with(
            ds,
            split,
            features,
            appearance,
            recognition.map(|r| &r.classifier),
            recognition.map(|r| &r.train_posteriors),
        )
    };
    Ok(ParsingSplits {
        train: task(Split::Train)?,
        validation: task(Split::Validation)?,
        test: task(Split::Test)?,
    })
}
