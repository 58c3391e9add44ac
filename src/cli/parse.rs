//! `aggrevated parse --model M INPUT... --out FILE.conllu`: parse prepared datasets, or raw
//! InkML files whose symbols are segmented, into CoNLL-U (FORM = symbol class).

use crate::algebra::convert::{xmin_order, BBox};
use crate::algebra::dataset::{symbol_features, Dataset, Split};
use crate::algebra::experiment::ParsingEnsemble;
use crate::algebra::features::Featurizer;
use crate::algebra::inkml::read_inkml;
use crate::algebra::recognize::conv::{raster_row, raster_rows};
use crate::error::{Error, Result};
use crate::parsing::conllu::{self, Row, Sentence, Token};
use crate::parsing::instance::{feature_arrays, ink_array};
use crate::parsing::tree::DepTree;
use crate::parsing::ParseInstance;
use ndarray::Array2;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A trained parser (`aggrevated train`); repeat it to parse with an ensemble (the mean of
    /// the members' log-probabilities picks each transition).
    #[arg(long, required = true)]
    pub model: Vec<PathBuf>,
    /// Prepared dataset directories (or `synthetic`), or `.inkml` files with a symbol
    /// segmentation.
    #[arg(required = true)]
    pub inputs: Vec<String>,
    /// Only this split of prepared datasets (default: every expression).
    #[arg(long)]
    pub split: Option<String>,
    /// The CoNLL-U file to write.
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Decode by a beam search of this width (1: greedy, as training scored the policy).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub beam: u64,
}

/// One expression to parse: its id, symbol classes (FORM) and features.
struct Item {
    id: String,
    comment: Option<String>,
    forms: Vec<String>,
    instance: ParseInstance,
}

fn from_dataset(name: &str, split: Option<Split>) -> Result<Vec<Item>> {
    let ds = Dataset::open(name)?;
    ds.expressions
        .iter()
        .filter(|e| split.is_none_or(|s| e.split == s))
        .map(|e| {
            let gold_free = crate::algebra::experiment::instance(e, ds.meta.hog_dim)?;
            Ok(Item {
                id: e.id.clone(),
                comment: Some(format!("# latex = {}", e.latex)),
                forms: e.symbols.iter().map(|s| s.class.clone()).collect(),
                instance: ParseInstance::to_parse(
                    e.id.clone(),
                    gold_free.appearance,
                    Some(gold_free.geometry),
                )?
                .with_ink(gold_free.ink)?
                .with_raster(raster_rows(&ds, [e], |_| true)?)?,
            })
        })
        .collect()
}

fn from_inkml(path: &Path, fz: &Featurizer) -> Result<Item> {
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
    Ok(Item {
        id: id.clone(),
        comment: ink.latex.as_ref().map(|l| format!("# latex = {l}")),
        forms: order
            .iter()
            .map(|&i| ink.symbols[i].class.clone())
            .collect(),
        instance: ParseInstance::to_parse(id, appearance, Some(geometry))?
            .with_ink(pen)?
            .with_raster(raster)?,
    })
}

/// One parsed expression: FORM is the symbol's class as the input gives it, XPOS the class
/// the parser's recognizer saw (`_` for parsers that read no posteriors), DEPREL the relation
/// a labelled parser chose (`_` for unlabelled ones).
fn sentence(item: &Item, tree: &DepTree, recognized: Option<&[String]>) -> Sentence {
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

pub fn run(args: Args) -> Result<()> {
    let split = match &args.split {
        Some(s) => Some(
            Split::from_name(s).ok_or_else(|| Error::invalid(format!("unknown split '{s}'")))?,
        ),
        None => None,
    };
    // Refused before the parsing rather than after it.
    crate::io::check_replaceable(&args.out)?;
    let model = ParsingEnsemble::load(&args.model)?;
    let fz = Featurizer::default();
    let mut items = Vec::new();
    for input in &args.inputs {
        if input.ends_with(".inkml") {
            items.push(from_inkml(Path::new(input), &fz)?);
        } else {
            items.extend(from_dataset(input, split)?);
        }
    }
    if items.is_empty() {
        return Err(Error::invalid("nothing to parse"));
    }
    let instances: Vec<ParseInstance> = items.iter().map(|i| i.instance.clone()).collect();
    let recognized = model.recognized(&instances)?;
    let task = model.task_for(instances)?;
    let trees = model.parse(&task, args.threads, args.beam as usize)?;
    let sentences: Vec<Sentence> = items
        .iter()
        .zip(&trees)
        .enumerate()
        .map(|(k, (i, t))| sentence(i, t, recognized.as_ref().map(|r| r[k].as_slice())))
        .collect();
    conllu::write_file(&args.out, &sentences)?;
    outln!(
        "parsed {} expressions into {}",
        sentences.len(),
        args.out.display()
    );
    Ok(())
}
