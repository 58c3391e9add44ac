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
