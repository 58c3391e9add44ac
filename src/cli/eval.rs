//! `aggrevated eval --gold G.conllu --pred P.conllu`: attachment scores.

use crate::conllu;
use crate::error::Result;
use crate::eval::{evaluate, Punct};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Gold CoNLL-U file.
    #[arg(long)]
    pub gold: PathBuf,
    /// Predicted CoNLL-U file, same sentences and words.
    #[arg(long)]
    pub pred: PathBuf,
    /// Whether punctuation (gold UPOS PUNCT) counts.
    #[arg(long, value_enum, default_value_t = Punct::Include)]
    pub punct: Punct,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    let gold_name = args.gold.display().to_string();
    let pred_name = args.pred.display().to_string();
    let gold = conllu::read_file(&args.gold)?;
    let pred = conllu::read_file(&args.pred)?;
    let s = evaluate(&gold, &pred, args.punct, &gold_name, &pred_name)?;
    if args.json {
        let mut v = serde_json::to_value(&s).expect("scores serialize");
        v["punct"] = serde_json::to_value(args.punct).expect("serializes");
        println!("{v}");
    } else {
        println!(
            "{pred_name} against {gold_name}: {} sentences, {} tokens scored",
            s.sentences, s.tokens
        );
        println!("  punctuation: {}", args.punct.describe());
        println!(
            "  UAS {:.4}   LAS {:.4} (labels compared whole)",
            s.uas, s.las
        );
        println!(
            "  exact match {:.4} (all heads)   labelled exact match {:.4}",
            s.exact_match, s.labelled_exact_match
        );
    }
    Ok(())
}
