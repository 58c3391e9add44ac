//! Attachment scores: UAS, LAS and exact match of predicted trees against gold ones.

use crate::error::{Error, Result};
use crate::parsing::conllu::Sentence;
use serde::Serialize;

/// Which tokens count.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Punct {
    /// Every token counts (CoNLL 2018 shared task convention).
    Include,
    /// Tokens whose gold UPOS is PUNCT are left out.
    Exclude,
}

impl Punct {
    pub fn describe(self) -> &'static str {
        match self {
            Punct::Include => "all tokens count, punctuation included (CoNLL 2018)",
            Punct::Exclude => "tokens with gold UPOS PUNCT are excluded",
        }
    }
}

/// Scores over a corpus. Exact match: the fraction of sentences whose counted tokens all have
/// the gold head (unlabelled) or the gold head and label (labelled).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scores {
    pub uas: f64,
    pub las: f64,
    pub exact_match: f64,
    pub labelled_exact_match: f64,
    pub tokens: usize,
    pub sentences: usize,
}

/// Heads and labels accumulated sentence by sentence.
#[derive(Clone, Debug, Default)]
pub struct Tally {
    tokens: usize,
    heads: usize,
    arcs: usize,
    sentences: usize,
    exact: usize,
    labelled_exact: usize,
}

impl Tally {
    /// Adds one sentence: per counted token, (head correct, label correct).
    pub fn add(&mut self, tokens: impl IntoIterator<Item = (bool, bool)>) {
        let (mut all_heads, mut all_arcs) = (true, true);
        for (head, label) in tokens {
            self.tokens += 1;
            self.heads += head as usize;
            self.arcs += (head && label) as usize;
            all_heads &= head;
            all_arcs &= head && label;
        }
        self.sentences += 1;
        self.exact += all_heads as usize;
        self.labelled_exact += all_arcs as usize;
    }

    pub fn scores(&self) -> Scores {
        let frac = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        Scores {
            uas: frac(self.heads, self.tokens),
            las: frac(self.arcs, self.tokens),
            exact_match: frac(self.exact, self.sentences),
            labelled_exact_match: frac(self.labelled_exact, self.sentences),
            tokens: self.tokens,
            sentences: self.sentences,
        }
    }
}

/// Scores `pred` against `gold`, which must hold the same sentences with the same words
/// (the file names are for error messages). Labels are compared whole (`nsubj:pass` is not
/// `nsubj`).
pub fn evaluate(
    gold: &[Sentence],
    pred: &[Sentence],
    punct: Punct,
    gold_name: &str,
    pred_name: &str,
) -> Result<Scores> {
    for (i, (g, p)) in gold.iter().zip(pred).enumerate() {
        if g.len() != p.len() {
            return Err(Error::parse(
                pred_name,
                p.line,
                format!(
                    "sentence {} {} has {} tokens, but the gold sentence ({gold_name}:{}) has {}",
                    i + 1,
                    p.describe(),
                    p.len(),
                    g.line,
                    g.len()
                ),
            ));
        }
    }
    if gold.len() != pred.len() {
        let i = gold.len().min(pred.len());
        let (name, line) = if pred.len() > gold.len() {
            (pred_name, pred[i].line)
        } else {
            (gold_name, gold[i].line)
        };
        return Err(Error::parse(
            name,
            line,
            format!(
                "sentence {} is in only one file: {gold_name} has {} sentences, {pred_name} {}",
                i + 1,
                gold.len(),
                pred.len()
            ),
        ));
    }
    let mut tally = Tally::default();
    for (g, p) in gold.iter().zip(pred) {
        tally.add(
            g.words()
                .zip(p.words())
                .filter(|(gw, _)| punct == Punct::Include || gw.upos != "PUNCT")
                .map(|(gw, pw)| (gw.head == pw.head, gw.deprel == pw.deprel)),
        );
    }
    Ok(tally.scores())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parsing::conllu::read_str;

    const GOLD: &str = "1\tx\t_\tSYM\t_\t_\t2\targ\t_\t_\n2\t+\t_\tSYM\t_\t_\t0\troot\t_\t_\n3\t1\t_\tNUM\t_\t_\t2\targ\t_\t_\n4\t.\t_\tPUNCT\t_\t_\t2\tpunct\t_\t_\n\n";

    #[test]
    fn scores_and_punctuation() {
        let gold = read_str(GOLD, "g").unwrap();
        // Token 3: right head, wrong label; token 4: wrong head.
        let pred_text = GOLD
            .replace("2\targ\t_\t_\n4", "2\tjuxt\t_\t_\n4")
            .replace("2\tpunct", "3\tpunct");
        let pred = read_str(&pred_text, "p").unwrap();
        let all = evaluate(&gold, &pred, Punct::Include, "g", "p").unwrap();
        assert_eq!((all.uas, all.las, all.exact_match), (0.75, 0.5, 0.0));
        let nop = evaluate(&gold, &pred, Punct::Exclude, "g", "p").unwrap();
        assert_eq!(nop.tokens, 3);
        assert_eq!(
            (nop.uas, nop.exact_match, nop.labelled_exact_match),
            (1.0, 1.0, 0.0)
        );
    }

    #[test]
    fn mismatches_name_the_sentence() {
        let gold = read_str(GOLD, "g").unwrap();
        let short = read_str("1\tx\t_\tSYM\t_\t_\t0\troot\t_\t_\n\n", "p").unwrap();
        let e = evaluate(&gold, &short, Punct::Include, "g", "p")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "p:1: sentence 1 at line 1 has 1 tokens, but the gold sentence (g:1) has 4"
        );
        let two = read_str(&format!("{GOLD}{GOLD}"), "p").unwrap();
        let e = evaluate(&gold, &two, Punct::Include, "g", "p")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "p:6: sentence 2 is in only one file: g has 1 sentences, p 2"
        );
    }
}
