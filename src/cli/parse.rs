//! `aggrevated parse --model M INPUT... --out FILE.conllu`: parse prepared datasets, or raw
//! InkML files whose symbols are segmented, into CoNLL-U (FORM = symbol class).

use crate::algebra::dataset::{Dataset, Split};
use crate::algebra::experiment::parse::{from_dataset, from_inkml, parse_items, Decoding};
use crate::algebra::experiment::ParsingEnsemble;
use crate::algebra::features::Featurizer;
use crate::error::{Error, Result};
use crate::parsing::conllu;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A trained parser (`aggrevated train`); repeat it to parse with an ensemble (the mean of
    /// the members' log-probabilities picks each transition).
    #[arg(long, required = true)]
    pub model: Vec<PathBuf>,
    /// Prepared dataset directories (or `synthetic`), or `.inkml` files with a symbol
    /// segmentation; for a treebank parser (`train --data <UD treebank>`), `.conllu` files
    /// (their HEAD and DEPREL replaced) or text files of one tokenised sentence a line
    /// (tokens separated by spaces).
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
    /// Greedy decoding steps this many expressions at once (the same parses whatever it is;
    /// 1: each alone).
    #[arg(long, default_value_t = DEFAULT_BATCH, value_parser = clap::value_parser!(u64).range(1..))]
    pub batch: u64,
}

/// Expressions decoded in one lockstep batch by default (measured on crohme-all: see
/// `bench parse`).
pub const DEFAULT_BATCH: u64 = 64;

pub fn run(args: Args) -> Result<()> {
    let split = match &args.split {
        Some(s) => Some(
            Split::from_name(s).ok_or_else(|| Error::invalid(format!("unknown split '{s}'")))?,
        ),
        None => None,
    };
    // Refused before the parsing rather than after it.
    crate::io::check_replaceable(&args.out)?;
    if let [path] = args.model.as_slice() {
        let model = crate::nn::Model::load(path)?;
        if model.header.task == crate::treebank::TREEBANK_TASK {
            return parse_text(&args, model, path);
        }
    }
    let sentences = crate::imitation::train::with_threads(args.threads, || {
        let model = ParsingEnsemble::load(&args.model)?;
        let fz = Featurizer::default();
        let mut items = Vec::new();
        for input in &args.inputs {
            if input.ends_with(".inkml") {
                items.push(from_inkml(Path::new(input), &fz)?);
            } else {
                let ds = Dataset::open(input)?;
                items.extend(from_dataset(&ds, split, model.reads_rasters())?);
            }
        }
        let decoding = Decoding::Batched(args.batch as usize);
        Ok(parse_items(&model, items, decoding, args.beam as usize, args.threads)?.0)
    })?;
    conllu::write_file(&args.out, &sentences)?;
    outln!(
        "parsed {} expressions into {}",
        sentences.len(),
        args.out.display()
    );
    Ok(())
}

/// `parse` with a treebank parser: CoNLL-U files and tokenised text into one CoNLL-U file.
fn parse_text(args: &Args, model: crate::nn::Model, path: &Path) -> Result<()> {
    use crate::treebank::model::{sentences_of_text, TreebankModel};
    if args.split.is_some() || args.beam > 1 {
        return Err(Error::invalid(
            "a treebank parser decodes greedily over whole files: --split and --beam apply to \
             algebra parsers",
        ));
    }
    let model = TreebankModel::from_model(model, &path.display().to_string())?;
    let sentences = crate::imitation::train::with_threads(args.threads, || {
        let mut out = Vec::new();
        for input in &args.inputs {
            let p = Path::new(input);
            let read = if input.ends_with(".conllu") {
                conllu::read_file(p)?
            } else {
                let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                sentences_of_text(&text)
            };
            out.extend(model.parse(&read, input, args.batch as usize)?);
        }
        Ok(out)
    })?;
    conllu::write_file(&args.out, &sentences)?;
    let words: usize = sentences.iter().map(|s| s.len()).sum();
    outln!(
        "parsed {} sentences ({words} words) into {}",
        sentences.len(),
        args.out.display()
    );
    Ok(())
}
