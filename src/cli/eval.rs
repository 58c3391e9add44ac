//! `aggrevated eval`: attachment scores of predicted CoNLL-U against gold CoNLL-U
//! (`--gold G --pred P`), or of a trained parser on a prepared dataset (`--model M --data D`).

use crate::algebra::dataset::{Dataset, Split};
use crate::algebra::experiment::instances;
use crate::algebra::experiment::{expression_heads, score_parses, HeadCount, ParsingEnsemble};
use crate::error::{Error, Result};
use crate::parsing::conllu;
use crate::parsing::eval::{evaluate, Punct, Relations};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Gold CoNLL-U file.
    #[arg(long, requires = "pred", conflicts_with_all = ["model", "data"])]
    pub gold: Option<PathBuf>,
    /// Predicted CoNLL-U file, same sentences and words.
    #[arg(long, requires = "gold")]
    pub pred: Option<PathBuf>,
    /// A trained parser (`aggrevated train`); repeat it to parse with an ensemble, which picks
    /// each transition by the mean of the members' log-probabilities.
    #[arg(long, requires = "data")]
    pub model: Vec<PathBuf>,
    /// A prepared dataset directory, or `synthetic`.
    #[arg(long, requires = "model")]
    pub data: Option<String>,
    /// Which split to parse with `--model`.
    #[arg(long, default_value = "test")]
    pub split: String,
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// Decode by a beam search of this width (1: greedy, as training scored the policy).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub beam: u64,
    /// Whether punctuation (gold UPOS PUNCT) counts.
    #[arg(long, value_enum, default_value_t = Punct::Include)]
    pub punct: Punct,
    /// Compare whole relations, subtypes included (`nsubj:pass` is not `nsubj`), instead of
    /// their universal part as the CoNLL 2018 scorer does.
    #[arg(long)]
    pub whole_relations: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: Args) -> Result<()> {
    if let (false, Some(data)) = (args.model.is_empty(), &args.data) {
        return eval_model(&args.model, data, &args);
    }
    let (Some(gold_path), Some(pred_path)) = (&args.gold, &args.pred) else {
        return Err(Error::invalid(
            "give --gold and --pred, or --model and --data",
        ));
    };
    let gold_name = gold_path.display().to_string();
    let pred_name = pred_path.display().to_string();
    let gold = conllu::read_file(gold_path)?;
    let pred = conllu::read_file(pred_path)?;
    let relations = if args.whole_relations {
        Relations::Whole
    } else {
        Relations::Universal
    };
    let s = evaluate(&gold, &pred, args.punct, relations, &gold_name, &pred_name)?;
    if args.json {
        let mut v = serde_json::to_value(&s).expect("scores serialize");
        v["punct"] = serde_json::to_value(args.punct).expect("serializes");
        v["relations"] = serde_json::to_value(relations).expect("serializes");
        outln!("{v}");
    } else {
        outln!(
            "{pred_name} against {gold_name}: {} sentences, {} tokens scored, {} content words",
            s.sentences,
            s.tokens,
            s.content_tokens
        );
        outln!("  punctuation: {}", args.punct.describe());
        outln!("  relations: {}", relations.describe());
        outln!("  UAS {:.4}   LAS {:.4}", s.uas, s.las);
        outln!(
            "  CLAS {:.4} (precision {:.4}, recall {:.4})   MLAS {:.4}   BLEX {:.4}",
            s.clas,
            s.clas_precision,
            s.clas_recall,
            s.mlas,
            s.blex
        );
        outln!(
            "  exact match {:.4} (all heads)   labelled exact match {:.4}",
            s.exact_match,
            s.labelled_exact_match
        );
    }
    Ok(())
}

fn eval_model(models: &[PathBuf], data: &str, args: &Args) -> Result<()> {
    let split = Split::from_name(&args.split).ok_or_else(|| {
        Error::invalid(format!(
            "unknown split '{}' (train, validation, test)",
            args.split
        ))
    })?;
    let ensemble = ParsingEnsemble::load(models)?;
    let ds = Dataset::open(data)?;
    let task = ensemble.task(&ds, split)?;
    let parses = ensemble.parse(&task, args.threads, args.beam as usize)?;
    let s = score_parses(&task.members()[0], &parses);
    // Head accuracy per symbol class, per gold relation and by whether the recognizer got the
    // symbol right, and correct heads per expression (what a bootstrap over the split's
    // expressions needs); instances follow the split's expression order.
    let plain = instances(&ds, split)?;
    let plain = if ensemble.reads_rasters() {
        crate::algebra::experiment::with_rasters(&ds, split, plain)?
    } else {
        plain
    };
    let recognized = ensemble.recognized(&plain)?;
    let b = expression_heads(&ds, split, &parses, recognized.as_deref());
    let counts = |m: &std::collections::BTreeMap<&str, HeadCount>| {
        m.iter()
            .map(|(k, c)| {
                (
                    k.to_string(),
                    serde_json::json!({"symbols": c.symbols, "uas": c.uas()}),
                )
            })
            .collect::<serde_json::Map<String, serde_json::Value>>()
    };
    if args.json {
        let mut v = serde_json::json!({
            "uas": s.uas,
            "exact_match": s.exact_match,
            "symbols": s.tokens,
            "expressions": s.sentences,
            "split": split.as_str(),
            "per_class": counts(&b.per_class),
            "per_relation": counts(&b.per_relation),
            "per_expression": b.per_expression,
            "members": models.len(),
            "beam": args.beam,
            "models": models,
        });
        if let Some(r) = b.recognition {
            let (hit, miss) = (r.recognized, r.misrecognized);
            v["recognition"] = serde_json::json!({
                "accuracy": r.accuracy(),
                "recognized": {"symbols": hit.symbols, "uas": hit.uas()},
                "misrecognized": {"symbols": miss.symbols, "uas": miss.uas()},
            });
        }
        outln!("{v}");
    } else {
        outln!(
            "{} on {} ({}): {} expressions, {} symbols: UAS {:.4}, exact match {:.4}",
            match models {
                [one] => one.display().to_string(),
                many => format!("an ensemble of {} parsers", many.len()),
            },
            ds.meta.name,
            split.as_str(),
            s.sentences,
            s.tokens,
            s.uas,
            s.exact_match
        );
        if let Some(r) = b.recognition {
            let (hit, miss) = (r.recognized, r.misrecognized);
            outln!(
                "  recognizer: {} of {} symbols right ({:.3}); head accuracy {:.3} where right, \
                 {:.3} where wrong; wrong heads: {} at recognized symbols, {} at misrecognized",
                hit.symbols,
                r.total().symbols,
                r.accuracy(),
                hit.uas(),
                miss.uas(),
                hit.wrong(),
                miss.wrong()
            );
        }
        outln!("  head accuracy per gold relation (symbols):");
        for (relation, c) in &b.per_relation {
            outln!("    {relation:<12} {:.3} ({})", c.uas(), c.symbols);
        }
        outln!("  head accuracy per symbol class (symbols):");
        for (class, c) in &b.per_class {
            outln!("    {class:<12} {:.3} ({})", c.uas(), c.symbols);
        }
    }
    Ok(())
}
