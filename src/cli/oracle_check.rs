//! `aggrevated oracle-check FILE.conllu`: replays the static and dynamic oracles on a treebank.

use crate::error::{Error, Result};
use crate::parsing::check::{oracle_check, OracleReport};
use crate::parsing::conllu;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A CoNLL-U file.
    pub file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Seed of the exploration walk.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Probability of a random action in the exploration walk.
    #[arg(long, default_value_t = 0.3)]
    pub explore: f64,
}

pub fn run(args: Args) -> Result<()> {
    let source = args.file.display().to_string();
    let sentences = conllu::read_file(&args.file)?;
    let r = oracle_check(&sentences, &source, args.seed, args.explore)?;
    if args.json {
        outln!(
            "{}",
            serde_json::to_string(&r).expect("a report serializes")
        );
    } else {
        print_text(&source, &r)?;
    }
    if r.passed() {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "{source}: the oracle check failed (oracle UAS on projective sentences {}, static {}, {} inconsistent exploration walks)",
            r.oracle_uas_projective, r.static_uas_projective, r.exploration_mismatches
        )))
    }
}

fn print_text(source: &str, r: &OracleReport) -> Result<()> {
    outln!("{source}");
    outln!(
        "  sentences {}   tokens {}   non-projective {} (crossing arcs; {} once the root's arcs count)",
        r.sentences, r.tokens, r.non_projective, r.non_projective_rooted
    );
    outln!(
        "  labels {} after lifting ({} actions)",
        r.labels,
        r.actions
    );
    outln!(
        "  oracle UAS, projective sentences: dynamic {:.6}  static {:.6}",
        r.oracle_uas_projective,
        r.static_uas_projective
    );
    outln!(
        "  after lift / oracle parse / lower, all sentences: UAS {:.6}  LAS {:.6}  ({} of {} trees restored exactly by lift then lower)",
        r.oracle_uas_all, r.oracle_las_all, r.lift_lower_restored, r.sentences
    );
    outln!(
        "  exploration (random actions mixed in): {} steps, {} sentences whose summed costs differ from the final loss",
        r.exploration_steps, r.exploration_mismatches
    );
    outln!(
        "  cost query: {:.1} ns (all actions, compact)   {:.1} ns expanded to a dense vector",
        r.ns_per_cost_query,
        r.ns_per_cost_vector
    );
    Ok(())
}
