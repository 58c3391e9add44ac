//! `aggrevated train --data <UD treebank directory>`: train a parser of real text on the
//! treebank's training file, select it on the dev file, score it on all three.

use super::train::{apply_flags, config_file, model_path, train_options, Args, Progress};
use crate::error::Result;
use crate::treebank::{train_treebank, Treebank, TreebankConfig};
use std::path::Path;

/// The config: the preset `configs/ud/default.toml` (or `--config`), `--set`, then the flags.
fn treebank_config(args: &Args) -> Result<(TreebankConfig, crate::imitation::ConfigSource)> {
    let file = config_file(&args.run, TreebankConfig::preset_file()?)?;
    let mut source = file.source().clone();
    let mut c = TreebankConfig::from_file(file, args.run.algo)?;
    apply_flags(&args.run, &mut c.train, &mut source)?;
    Ok((c, source))
}

pub fn run(args: &Args) -> Result<()> {
    let (cfg, source) = treebank_config(args)?;
    if args.print_config {
        out!("{}", cfg.to_toml()?);
        return Ok(());
    }
    let cfg = cfg.check_in(&source)?;
    let tb = Treebank::open(Path::new(&args.run.data))?;
    let out = model_path(args, &cfg.train, &format!("{}-", tb.files.name))?;
    // A resume against other files would continue another run's parameters on them.
    let inputs = serde_json::json!({
        "treebank": tb.files.name,
        "sentences": [tb.train.len(), tb.dev.len(), tb.test.len()],
    });
    let options = train_options(args, &out, Some(inputs))?;
    let mut progress = Progress::new(args, &cfg.train, &out, "UAS", 4);
    let run = train_treebank(&tb, &cfg, &options, |r| progress.record(r))?;
    progress.finish()?;
    run.model.save(&out)?;
    let c = cfg.train.get();
    let o = &run.outcome;
    let (tr, va, te) = (&run.train, &run.validation, &run.test);
    if args.json {
        let v = serde_json::json!({
            "algo": c.algo().name(),
            "policy": c.policy.name(),
            "iterations": c.iterations,
            "treebank": tb.files.name,
            "inputs": if cfg.words.upos { "words+upos" } else { "words" },
            "best_iteration": o.best_iteration,
            "uas": {"train": tr.uas, "validation": va.uas, "test": te.uas},
            "las": {"train": tr.las, "validation": va.las, "test": te.las},
            "clas": {"train": tr.clas, "validation": va.clas, "test": te.clas},
            "seconds": o.seconds,
            "config": cfg.unchecked().to_json()?,
        });
        outln!("{v}");
    } else {
        outln!(
            "{} {} on {}: best iteration {} of {}: UAS / LAS train {:.4} / {:.4} dev {:.4} / {:.4} test {:.4} / {:.4} ({:.1} s) -> {}",
            c.algo().name(),
            c.policy.name(),
            tb.files.name,
            o.best_iteration,
            c.iterations,
            tr.uas,
            tr.las,
            va.uas,
            va.las,
            te.uas,
            te.las,
            o.seconds,
            out.display()
        );
    }
    Ok(())
}
