//! Parsing new data end to end, as `parse` and `bench parse` run it: prepared datasets or
//! segmented InkML files to the expressions to parse ([`ToParse`]), their symbols recognized
//! and their sentences decoded by a model or an ensemble, the parses as CoNLL-U sentences.
//!
//! Two ways to the same parses ([`Decoding`]): in lockstep batches (the recognizer over all
//! symbols at once, the decoder over many sentences per step), or each expression alone.

use super::ParsingEnsemble;
use crate::algebra::convert::{xmin_order, BBox};
use crate::algebra::dataset::{symbol_features, Dataset, Split};
use crate::algebra::features::Featurizer;
use crate::algebra::inkml::read_inkml;
use crate::algebra::recognize::conv::{raster_row, raster_rows};
use crate::error::{Error, Result};
use crate::parsing::conllu::{Row, Sentence, Token};
use crate::parsing::instance::{feature_arrays, ink_array};
use crate::parsing::tree::DepTree;
use crate::parsing::ParseInstance;
use ndarray::Array2;
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// One expression to parse: what its sentence says of it, and its features.
pub struct ToParse {
    pub meta: SentenceMeta,
    pub instance: ParseInstance,
}

/// An expression's id, comment (its LaTeX) and symbol classes (FORM).
pub struct SentenceMeta {
    pub id: String,
    pub comment: Option<String>,
    pub forms: Vec<String>,
}

/// The expressions of a prepared dataset (of `split`, else all), with their symbols' rasters
/// when `rasters` (a convolutional recognizer reads them: decoding every image costs more
/// than the rest of the loading). Built on Rayon's threads, in the dataset's order.
pub fn from_dataset(ds: &Dataset, split: Option<Split>, rasters: bool) -> Result<Vec<ToParse>> {
    let chosen: Vec<_> = ds
        .expressions
        .iter()
        .filter(|e| split.is_none_or(|s| e.split == s))
        .collect();
    chosen
        .par_iter()
        .map(|e| {
            let gold_free = super::instance(e, ds.meta.hog_dim)?;
            let mut instance = ParseInstance::to_parse(
                e.id.clone(),
                gold_free.appearance,
                Some(gold_free.geometry),
            )?
            .with_ink(gold_free.ink)?;
            if rasters {
                instance = instance.with_raster(raster_rows(ds, [*e], |_| true)?)?;
            }
            Ok(ToParse {
                meta: SentenceMeta {
                    id: e.id.clone(),
                    comment: Some(format!("# latex = {}", e.latex)),
                    forms: e.symbols.iter().map(|s| s.class.clone()).collect(),
                },
                instance,
            })
        })
        .collect()
}

/// An InkML file whose symbols are segmented, featurised as `data prepare` featurises.
pub fn from_inkml(path: &Path, fz: &Featurizer) -> Result<ToParse> {
    let ink = read_inkml(path)?;
    let name = path.display().to_string();
    if ink.symbols.is_empty() {
        return Err(Error::invalid(format!(
            "{name}: no symbol segmentation (traceGroup) to parse"
        )));
    }
    let mut strokes = Vec::with_capacity(ink.symbols.len());
    let mut boxes = Vec::with_capacity(ink.symbols.len());
    let mut first = Vec::with_capacity(ink.symbols.len());
    for (k, s) in ink.symbols.iter().enumerate() {
        let mut pts: Vec<Vec<[f64; 2]>> = Vec::new();
        let mut order = usize::MAX;
        for t in &s.trace_ids {
            let tr = ink.trace(t).ok_or_else(|| {
                Error::invalid(format!(
                    "{name}: symbol {} uses trace {t}, which is not in the file",
                    k + 1
                ))
            })?;
            order = order.min(ink.trace_order(t).unwrap_or(usize::MAX));
            pts.push(tr.points.clone());
        }
        let bbox = BBox::of_points(pts.iter().flatten())
            .ok_or_else(|| Error::invalid(format!("{name}: symbol {} has no ink", k + 1)))?;
        strokes.push(pts);
        boxes.push(bbox);
        first.push(order);
    }
    let order = xmin_order(&boxes.iter().map(|b| b.x_min).collect::<Vec<_>>(), &first);
    let strokes: Vec<&[Vec<[f64; 2]>]> = order.iter().map(|&i| strokes[i].as_slice()).collect();
    let boxes: Vec<BBox> = order.iter().map(|&i| boxes[i]).collect();
    let feats = symbol_features(fz, &strokes, &boxes)?;
    let rows = feats.iter().map(|f| (f.features.as_slice(), &f.geometry));
    let (appearance, geometry) = feature_arrays(&name, rows, fz.hog_dim())?;
    let pen = ink_array(&name, feats.iter().map(|f| f.ink.as_slice()))?;
    let size = fz.render.size as usize;
    let raster = Array2::from_shape_vec(
        (feats.len(), size * size),
        feats.iter().flat_map(|f| raster_row(&f.image)).collect(),
    )
    .map_err(|e| Error::invalid(format!("{name}: {e}")))?;
    let id = ink.ui.clone().unwrap_or_else(|| name.clone());
    Ok(ToParse {
        meta: SentenceMeta {
            id: id.clone(),
            comment: ink.latex.as_ref().map(|l| format!("# latex = {l}")),
            forms: order
                .iter()
                .map(|&i| ink.symbols[i].class.clone())
                .collect(),
        },
        instance: ParseInstance::to_parse(id, appearance, Some(geometry))?
            .with_ink(pen)?
            .with_raster(raster)?,
    })
}

/// One parsed expression: FORM is the symbol's class as the input gives it, XPOS the class
/// the parser's recognizer saw (`_` for parsers that read no posteriors), DEPREL the relation
/// a labelled parser chose (`_` for unlabelled ones).
pub fn sentence(item: &SentenceMeta, tree: &DepTree, recognized: Option<&[String]>) -> Sentence {
    let mut comments = vec![format!("# sent_id = {}", item.id)];
    comments.extend(item.comment.clone());
    let rows = item
        .forms
        .iter()
        .enumerate()
        .map(|(i, form)| {
            Row::Word(Token {
                id: i + 1,
                form: form.replace(char::is_whitespace, "_"),
                lemma: "_".into(),
                upos: "_".into(),
                xpos: recognized.map_or("_".into(), |r| r[i].replace(char::is_whitespace, "_")),
                feats: "_".into(),
                head: tree.head(i + 1),
                deprel: tree.label(i + 1).unwrap_or("_").into(),
                deps: "_".into(),
                misc: "_".into(),
                line: 0,
            })
        })
        .collect();
    Sentence {
        comments,
        rows,
        line: 0,
    }
}

/// How the expressions are recognized and decoded; both give the same parses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decoding {
    /// The recognizer over all symbols at once, greedy decoding in lockstep batches of this
    /// many sentences, both spread over Rayon's threads.
    Batched(usize),
    /// Each expression recognized alone, one after another, and decoded alone (batches of
    /// one spread over the threads): the reference the batched path must reproduce.
    Single,
}

/// Seconds spent recognizing (posteriors, observations, the tasks) and decoding (the roll-outs
/// and the trees) in [`parse_items`].
#[derive(Clone, Copy, Debug, Default)]
pub struct ParseTimes {
    pub recognise: f64,
    pub decode: f64,
}

/// The parses of `items` as CoNLL-U sentences, in order, decoded greedily (`beam` 1) or by a
/// beam search of width `beam` (each expression alone either way; `threads` is its).
pub fn parse_items(
    model: &ParsingEnsemble,
    items: Vec<ToParse>,
    decoding: Decoding,
    beam: usize,
    threads: usize,
) -> Result<(Vec<Sentence>, ParseTimes)> {
    if items.is_empty() {
        return Err(Error::invalid("nothing to parse"));
    }
    let started = Instant::now();
    // The instances go to the tasks whole (no copy); the rest stays for the sentences.
    let (items, instances): (Vec<SentenceMeta>, Vec<ParseInstance>) =
        items.into_iter().map(|i| (i.meta, i.instance)).unzip();
    let (recognized, task) = match decoding {
        Decoding::Batched(_) => {
            let posteriors = model.posteriors(&instances)?;
            let recognized = model.recognized_from(&posteriors);
            (recognized, model.task_from(instances, posteriors)?)
        }
        Decoding::Single => {
            let recognized = model.recognized(&instances)?;
            (recognized, model.task_for(instances)?)
        }
    };
    let recognise = started.elapsed().as_secs_f64();
    let started = Instant::now();
    let batch = match decoding {
        Decoding::Batched(b) => b,
        Decoding::Single => 1,
    };
    let trees = model.parse_batched(&task, threads, beam, batch)?;
    let sentences = items
        .iter()
        .zip(&trees)
        .enumerate()
        .map(|(k, (i, t))| sentence(i, t, recognized.as_ref().map(|r| r[k].as_slice())))
        .collect();
    let decode = started.elapsed().as_secs_f64();
    Ok((sentences, ParseTimes { recognise, decode }))
}
