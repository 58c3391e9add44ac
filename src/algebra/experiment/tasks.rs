//! The parsing tasks of a prepared algebra dataset's splits, with the appearance a run asks for:
//! HoG, gold classes, or a recognizer's posteriors (out-of-fold on the training split).

use super::recognition::Recognition;
use super::Appearance;
use crate::algebra::convert::{DEP_LABELS, ROOT};
use crate::algebra::dataset::{Dataset, Expression, Split};
use crate::algebra::recognize::conv::raster_rows;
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

/// `instances` of `split` (in [`instances`]' order) with their symbols' rasters, for a
/// convolutional recognizer.
pub fn with_rasters(
    ds: &Dataset,
    split: Split,
    instances: Vec<ParseInstance>,
) -> Result<Vec<ParseInstance>> {
    instances
        .into_iter()
        .zip(ds.split(split))
        .map(|(inst, e)| with_raster_of(ds, e, inst))
        .collect()
}

/// `inst` with the rasters of `e`, its expression.
fn with_raster_of(ds: &Dataset, e: &Expression, inst: ParseInstance) -> Result<ParseInstance> {
    inst.with_raster(raster_rows(ds, [e], |_| true)?)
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
        inst.raster.view(),
    )?;
    let post = clf.posteriors(x.view())?;
    with_posteriors(inst, post.view(), appearance)
}

/// The posteriors `clf` gives every symbol of `instances`, one array per instance. Inputs are
/// built per instance (a recognizer may read a symbol's neighbours); the network runs over
/// all their symbols at once, in chunks spread over Rayon's threads, where one instance's few
/// rows would leave its matrix products mostly overhead. Rows never mix, so each instance's
/// values are those [`recognized`] computes for it alone.
pub(crate) fn posteriors_of(
    instances: &[ParseInstance],
    clf: &SymbolClassifier,
) -> Result<Vec<Array2<f32>>> {
    use rayon::prelude::*;
    const CHUNK: usize = 1024;
    let inputs: Vec<Array2<f32>> = instances
        .par_iter()
        .map(|inst| {
            clf.inputs_for(
                inst.appearance.view(),
                inst.geometry.view(),
                inst.ink.view(),
                inst.raster.view(),
            )
        })
        .collect::<Result<_>>()?;
    let Some(width) = inputs.first().map(|x| x.ncols()) else {
        return Ok(Vec::new());
    };
    let views: Vec<ArrayView2<f32>> = inputs.iter().map(|x| x.view()).collect();
    let x = ndarray::concatenate(Axis(0), &views)
        .map_err(|e| Error::invalid(format!("recognizer inputs of width {width}: {e}")))?;
    drop(inputs);
    let starts: Vec<usize> = (0..x.nrows()).step_by(CHUNK).collect();
    let parts: Vec<Array2<f32>> = starts
        .par_iter()
        .map(|&at| clf.row_posteriors(x.slice(ndarray::s![at..(at + CHUNK).min(x.nrows()), ..])))
        .collect::<Result<_>>()?;
    let views: Vec<ArrayView2<f32>> = parts.iter().map(|p| p.view()).collect();
    let all = ndarray::concatenate(Axis(0), &views)
        .map_err(|e| Error::invalid(format!("recognizer posteriors: {e}")))?;
    let lengths: Vec<usize> = instances.iter().map(|inst| inst.len()).collect();
    clf.finish_each(all.view(), &lengths)
}

/// Replaces or extends an instance's appearance (HoG) with class posteriors.
pub(crate) fn with_posteriors(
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

/// The one-hot gold classes of `e`'s symbols over `classes` (a model's, matched by name: a
/// dataset's own indices would shift every class after a difference onto its neighbour).
fn gold_one_hot(e: &Expression, classes: &[String]) -> Result<Array2<f32>> {
    let index: HashMap<&str, usize> = classes
        .iter()
        .enumerate()
        .map(|(i, c)| (c.as_str(), i))
        .collect();
    let mut a = Array2::zeros((e.len(), classes.len()));
    for (i, s) in e.symbols.iter().enumerate() {
        // An error rather than an all-zero row: the policy never read one, and a diagnostic
        // of perfect recognition has no honest input for a class it never saw.
        let &c = index.get(s.class.as_str()).ok_or_else(|| {
            Error::invalid(format!(
                "{}: symbol {} is of class {:?}, not one of the {} classes the gold-class \
                 appearance was trained with",
                e.id,
                i + 1,
                s.class,
                classes.len()
            ))
        })?;
        a[[i, c]] = 1.0;
    }
    Ok(a)
}

/// The instances of `split` with the appearance a run asks for: HoG, gold classes (one-hot
/// over `gold_classes`, by default the dataset's own), or the posteriors of `classifier`,
/// except for instances `out_of_fold` holds posteriors of (the training split's, from
/// [`Recognition`]).
fn split_instances(
    ds: &Dataset,
    split: Split,
    appearance: Appearance,
    classifier: Option<&SymbolClassifier>,
    out_of_fold: Option<&HashMap<String, Array2<f32>>>,
    gold_classes: Option<&[String]>,
) -> Result<Vec<ParseInstance>> {
    let plain = instances(ds, split)?;
    match appearance {
        Appearance::Hog => return Ok(plain),
        Appearance::Gold => {
            let classes = gold_classes.unwrap_or(&ds.meta.classes);
            return plain
                .into_iter()
                .zip(ds.split(split))
                .map(|(mut inst, e)| {
                    inst.appearance = gold_one_hot(e, classes)?;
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
        .zip(ds.split(split))
        .map(
            |(inst, e)| match out_of_fold.and_then(|m| m.get(&inst.id)) {
                Some(p) if split == Split::Train => {
                    let p = p.clone();
                    with_posteriors(inst, p.view(), appearance)
                }
                // Only the instances recognized here read their images (the training split's come
                // with out-of-fold posteriors, from a fit that read them already).
                _ if clf.raster() > 0 => recognized(with_raster_of(ds, e, inst)?, clf, appearance),
                _ => recognized(inst, clf, appearance),
            },
        )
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
    split_task_with(ds, split, features, Appearance::Hog, None, None, None)
}

pub(crate) fn split_task_with(
    ds: &Dataset,
    split: Split,
    features: FeatureSet,
    appearance: Appearance,
    classifier: Option<&SymbolClassifier>,
    out_of_fold: Option<&HashMap<String, Array2<f32>>>,
    gold_classes: Option<&[String]>,
) -> Result<ParsingTask> {
    let inst = split_instances(ds, split, appearance, classifier, out_of_fold, gold_classes)?;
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
            None,
        )
    };
    Ok(ParsingSplits {
        train: task(Split::Train)?,
        validation: task(Split::Validation)?,
        test: task(Split::Test)?,
    })
}
