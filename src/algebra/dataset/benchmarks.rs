//! The named benchmarks over a CROHME import and how each selects and splits its expressions.

use std::collections::BTreeSet;

use super::featurize::featurize;
use super::splits::SplitScheme;
use super::{Dataset, Split};
use crate::algebra::crohme::CrohmeImport;
use crate::algebra::features::Featurizer;
use crate::algebra::InkExpression;
use crate::{Error, Result};

/// Named benchmarks over a CROHME import.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Benchmark {
    /// Every expression that was read.
    CrohmeAll,
    /// Strictly projective, contains `=`, only Right/Sup/Sub (the paper's algebra equations).
    CrohmeEquations,
    /// Projective as the reference files count it (no crossing arcs): 1578 expressions. The 5
    /// whose tree is not strictly projective are lifted for the oracle by the parsing task and
    /// scored against their original trees.
    CrohmeProjective,
    /// crohme-equations with more training data: its validation and test splits unchanged
    /// (same writers, same expressions), its training split plus every other strictly
    /// projective Right/Sup/Sub expression (no `=`) whose writer is not in validation or test.
    CrohmeAlgebra,
}

impl Benchmark {
    pub const ALL: [Benchmark; 4] = [
        Benchmark::CrohmeAll,
        Benchmark::CrohmeEquations,
        Benchmark::CrohmeProjective,
        Benchmark::CrohmeAlgebra,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Benchmark::CrohmeAll => "crohme-all",
            Benchmark::CrohmeEquations => "crohme-equations",
            Benchmark::CrohmeProjective => "crohme-projective",
            Benchmark::CrohmeAlgebra => "crohme-algebra",
        }
    }

    pub fn from_name(s: &str) -> Result<Benchmark> {
        Benchmark::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| {
                Error::invalid(format!(
                "unknown benchmark {s:?}; known: crohme-all, crohme-equations, crohme-projective, \
                 crohme-algebra"
            ))
            })
    }

    pub fn selects(self, e: &InkExpression) -> bool {
        match self {
            Benchmark::CrohmeAll => true,
            Benchmark::CrohmeEquations => e.is_algebra_equation(),
            Benchmark::CrohmeProjective => e.reference_projective(),
            Benchmark::CrohmeAlgebra => e.is_algebra_expression(),
        }
    }
}

/// A named benchmark over a CROHME import, split by writer with `seed`.
pub fn from_crohme(
    imp: &CrohmeImport,
    benchmark: Benchmark,
    source: &str,
    (seed, scheme): (u64, SplitScheme),
    fz: &Featurizer,
    progress: bool,
) -> Result<Dataset> {
    let chosen: Vec<InkExpression> = imp
        .expressions
        .iter()
        .filter(|e| benchmark.selects(e))
        .cloned()
        .collect();
    if chosen.is_empty() {
        return Err(Error::invalid(format!(
            "benchmark {} selects no expression",
            benchmark.name()
        )));
    }
    let (chosen, splits) = match benchmark {
        Benchmark::CrohmeAlgebra => equations_split_plus_training(chosen, seed, scheme),
        _ => {
            let splits = split_of(&chosen, seed, scheme);
            (chosen, splits)
        }
    };
    let mut ds = featurize(
        benchmark.name(),
        source,
        seed,
        &chosen,
        &splits,
        fz,
        progress,
    )?;
    ds.meta.split_scheme = scheme;
    Ok(ds)
}

fn split_of(expressions: &[InkExpression], seed: u64, scheme: SplitScheme) -> Vec<Split> {
    let ids: Vec<&str> = expressions.iter().map(|e| e.id.as_str()).collect();
    let writers: Vec<&str> = expressions.iter().map(|e| e.writer.as_str()).collect();
    scheme.split(&ids, &writers, seed)
}

/// crohme-algebra's split: the equations split exactly as crohme-equations splits them, the
/// other expressions into training unless their writer has validation or test equations (those
/// are dropped, so that validation and test stay writer-disjoint from training).
fn equations_split_plus_training(
    chosen: Vec<InkExpression>,
    seed: u64,
    scheme: SplitScheme,
) -> (Vec<InkExpression>, Vec<Split>) {
    let (equations, others): (Vec<_>, Vec<_>) =
        chosen.into_iter().partition(|e| e.is_algebra_equation());
    let mut splits = split_of(&equations, seed, scheme);
    let held_out: BTreeSet<String> = equations
        .iter()
        .zip(&splits)
        .filter(|(_, s)| **s != Split::Train)
        .map(|(e, _)| e.writer.clone())
        .collect();
    let mut out = equations;
    for e in others {
        if !held_out.contains(&e.writer) {
            out.push(e);
            splits.push(Split::Train);
        }
    }
    (out, splits)
}
