//! Where a row's heads go wrong on the test split: head accuracy per gold relation, and for
//! parsers that read a recognizer's posteriors, how much of the error falls on symbols the
//! recognizer got wrong.
//!
//! Why: a row's UAS alone cannot say whether the parser or its recognizer is short. On
//! crohme-equations most wrong heads of AggreVaTeD seq2seq are at symbols the recognizer got
//! right (structure: flat juxtaposition chains, the operator a bracket attaches to), which no
//! better recognizer would mend.
//!
//! Input: the same `evals/<run>.test.json` as [`super::uncertainty`], with the
//! `per_relation` and `recognition` keys of `eval --json`; runs whose evaluation lacks them
//! (written before `eval` had them) are left out.

use super::aggregate::Row;
use super::runs::{RowId, Run};
use super::uncertainty::read_eval;
use crate::algebra::experiment::{HeadCount, RecognitionHeads};
use crate::error::{Error, Result};
use serde::Deserialize;
use std::collections::BTreeMap;

/// One run's (or, summed, one row's) breakdown.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Breakdown {
    pub per_relation: BTreeMap<String, HeadCount>,
    /// Heads split by whether the recognizer got the symbol right.
    pub recognition: Option<RecognitionHeads>,
}

impl Breakdown {
    pub fn total(&self) -> HeadCount {
        let mut t = HeadCount::default();
        for h in self.per_relation.values() {
            t.merge(*h);
        }
        t
    }

    fn merge(&mut self, o: &Breakdown) {
        for (k, h) in &o.per_relation {
            self.per_relation.entry(k.clone()).or_default().merge(*h);
        }
        self.recognition = match (self.recognition, o.recognition) {
            (Some(mut a), Some(b)) => {
                a.merge(b);
                Some(a)
            }
            _ => None,
        };
    }
}

#[derive(Deserialize)]
struct Count {
    symbols: usize,
    uas: f64,
}

impl Count {
    fn heads(&self) -> HeadCount {
        HeadCount {
            symbols: self.symbols,
            correct: (self.uas * self.symbols as f64).round() as usize,
        }
    }
}

#[derive(Deserialize)]
struct Recognition {
    recognized: Count,
    misrecognized: Count,
}

#[derive(Deserialize)]
struct EvalFile {
    uas: f64,
    symbols: usize,
    #[serde(default)]
    per_relation: Option<BTreeMap<String, Count>>,
    #[serde(default)]
    recognition: Option<Recognition>,
}

/// The breakdown of `run`'s test evaluation; `None` when it has no evaluation or one without
/// `per_relation`. An error when the counts do not add up to the evaluation's own.
pub fn read_breakdown(run: &Run) -> Result<Option<Breakdown>> {
    let Some((path, f)) = read_eval::<EvalFile>(run, "with per-relation counts")? else {
        return Ok(None);
    };
    let Some(relations) = f.per_relation else {
        return Ok(None);
    };
    let b = Breakdown {
        per_relation: relations.into_iter().map(|(k, c)| (k, c.heads())).collect(),
        recognition: f.recognition.map(|r| RecognitionHeads {
            recognized: r.recognized.heads(),
            misrecognized: r.misrecognized.heads(),
        }),
    };
    let total = b.total();
    let right = (f.uas * f.symbols as f64).round() as usize;
    let bad = |what: &str, h: HeadCount| {
        Err(Error::parse(
            path.display(),
            1,
            format!(
                "{what} count {} symbols with {} correct heads, the evaluation {} with {right}",
                h.symbols, h.correct, f.symbols
            ),
        ))
    };
    if total
        != (HeadCount {
            symbols: f.symbols,
            correct: right,
        })
    {
        return bad("per_relation's", total);
    }
    if let Some(r) = b.recognition {
        if r.total() != total {
            return bad("recognition's", r.total());
        }
    }
    Ok(Some(b))
}

/// A row's breakdown, summed over its seeds.
#[derive(Clone, Debug, PartialEq)]
pub struct RowBreakdown {
    pub row: RowId,
    pub breakdown: Breakdown,
}

impl RowBreakdown {
    /// Whether this is the breakdown of `row`.
    pub fn of(&self, row: &Row) -> bool {
        self.row == row.id
    }
}

/// Each row's breakdown, summed over its seeds, for rows whose every run has one. `found[i]`
/// belongs to `runs[i]`.
pub fn row_breakdowns(
    rows: &[Row],
    runs: &[Run],
    found: &[Option<Breakdown>],
) -> Vec<RowBreakdown> {
    rows.iter()
        .filter_map(|row| {
            let mut sum: Option<Breakdown> = None;
            for (_, b) in runs.iter().zip(found).filter(|(r, _)| row.includes(&r.key)) {
                let b = b.as_ref()?;
                match &mut sum {
                    None => sum = Some(b.clone()),
                    Some(s) => s.merge(b),
                }
            }
            Some(RowBreakdown {
                row: row.id.clone(),
                breakdown: sum?,
            })
        })
        .collect()
}
