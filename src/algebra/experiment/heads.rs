//! Where the heads of a split's parses are right: per expression, per gold class, per gold
//! relation, and split by whether the recognizer was right.

use crate::algebra::dataset::{Dataset, Split};

use crate::parsing::tree::DepTree;
use serde::{Deserialize, Serialize};

/// Correct heads of one parsed expression.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExpressionHeads {
    pub id: String,
    pub correct: usize,
    pub symbols: usize,
}

/// Symbols and correct heads among them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HeadCount {
    pub symbols: usize,
    pub correct: usize,
}

impl HeadCount {
    fn add(&mut self, ok: bool) {
        self.symbols += 1;
        self.correct += ok as usize;
    }

    /// Correct heads / symbols (0 with no symbols).
    pub fn uas(&self) -> f64 {
        if self.symbols == 0 {
            0.0
        } else {
            self.correct as f64 / self.symbols as f64
        }
    }

    pub fn wrong(&self) -> usize {
        self.symbols - self.correct
    }

    /// Adds another count's symbols and heads (another seed's, another split's).
    pub fn merge(&mut self, o: HeadCount) {
        self.symbols += o.symbols;
        self.correct += o.correct;
    }
}

/// Heads of the symbols a recognizer got right, and of those it got wrong.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecognitionHeads {
    pub recognized: HeadCount,
    pub misrecognized: HeadCount,
}

impl RecognitionHeads {
    /// Every symbol's heads, whatever the recognizer made of it.
    pub fn total(&self) -> HeadCount {
        let mut t = self.recognized;
        t.merge(self.misrecognized);
        t
    }

    /// The recognizer's symbol accuracy.
    pub fn accuracy(&self) -> f64 {
        self.recognized.symbols as f64 / self.total().symbols.max(1) as f64
    }

    /// Share of the wrong heads that are at misrecognized symbols.
    pub fn wrong_at_misrecognized(&self) -> f64 {
        self.misrecognized.wrong() as f64 / self.total().wrong().max(1) as f64
    }

    pub fn merge(&mut self, o: RecognitionHeads) {
        self.recognized.merge(o.recognized);
        self.misrecognized.merge(o.misrecognized);
    }
}

/// Where the heads of a split's parses are right: per expression (in split order, what a
/// bootstrap over expressions needs), per gold symbol class, per gold relation, and, given
/// the class each symbol was recognized as, split by whether the recognizer was right.
#[derive(Clone, Debug, Default)]
pub struct HeadBreakdown<'a> {
    pub per_expression: Vec<ExpressionHeads>,
    pub per_class: std::collections::BTreeMap<&'a str, HeadCount>,
    pub per_relation: std::collections::BTreeMap<&'a str, HeadCount>,
    /// Heads split by whether the recognizer got the symbol right.
    pub recognition: Option<RecognitionHeads>,
}

/// The [`HeadBreakdown`] of `parses` of `split`; `recognized` holds, per expression in split
/// order, the class each symbol was recognized as (`None` for parsers without a recognizer).
pub fn expression_heads<'a>(
    ds: &'a Dataset,
    split: Split,
    parses: &[DepTree],
    recognized: Option<&[Vec<String>]>,
) -> HeadBreakdown<'a> {
    let mut out = HeadBreakdown {
        recognition: recognized.map(|_| Default::default()),
        ..Default::default()
    };
    for (k, (e, p)) in ds.split(split).zip(parses).enumerate() {
        let mut right = 0;
        for (i, sym) in e.symbols.iter().enumerate() {
            let ok = p.head(i + 1) == e.tree.head(i + 1);
            out.per_class.entry(sym.class.as_str()).or_default().add(ok);
            let relation = e.tree.label(i + 1).unwrap_or("_");
            out.per_relation.entry(relation).or_default().add(ok);
            if let (Some(h), Some(r)) = (&mut out.recognition, recognized) {
                if r[k][i] == sym.class {
                    h.recognized.add(ok)
                } else {
                    h.misrecognized.add(ok)
                }
            }
            right += ok as usize;
        }
        out.per_expression.push(ExpressionHeads {
            id: e.id.clone(),
            correct: right,
            symbols: e.len(),
        });
    }
    out
}
