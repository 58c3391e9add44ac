//! Attachment scores of predicted trees against gold ones, as the CoNLL 2018 shared task's
//! scorer (conll18_ud_eval.py, v1.2) defines them for gold tokenisation: UAS, LAS, CLAS, MLAS
//! and BLEX, plus exact match.

use crate::error::{Error, Result};
use crate::parsing::conllu::{Sentence, Token};
use crate::parsing::tree::Roots;
use serde::Serialize;

/// The scorer's content relations: CLAS, MLAS and BLEX count a word only when the universal
/// part of its relation is one of these. For UD's 37 relations that leaves out exactly aux,
/// case, cc, clf, cop, det, mark and punct; a relation outside UD (`arg`, `ROOT`) is no content.
pub const CONTENT_RELATIONS: [&str; 29] = [
    "nsubj",
    "obj",
    "iobj",
    "csubj",
    "ccomp",
    "xcomp",
    "obl",
    "vocative",
    "expl",
    "dislocated",
    "advcl",
    "advmod",
    "discourse",
    "nmod",
    "appos",
    "nummod",
    "acl",
    "amod",
    "conj",
    "fixed",
    "flat",
    "compound",
    "list",
    "parataxis",
    "orphan",
    "goeswith",
    "reparandum",
    "root",
    "dep",
];

/// Function-word relations: MLAS compares a content word's children attached by these.
pub const FUNCTION_RELATIONS: [&str; 7] = ["aux", "cop", "mark", "det", "clf", "case", "cc"];

/// The features MLAS compares: the scorer's list of 2018; later universal features (`ExtPos`,
/// `NumForm`) and language-specific ones are dropped.
const UNIVERSAL_FEATURES: [&str; 21] = [
    "PronType", "NumType", "Poss", "Reflex", "Foreign", "Abbr", "Gender", "Animacy", "Number",
    "Case", "Definite", "Degree", "VerbForm", "Mood", "Tense", "Aspect", "Voice", "Evident",
    "Polarity", "Person", "Polite",
];

/// One score on each of an experiment's three splits, as model files record it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct SplitScores {
    pub train: f64,
    pub validation: f64,
    pub test: f64,
}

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

/// How relations are compared in every labelled score (LAS, CLAS, MLAS, BLEX, labelled exact
/// match). Which words are content words is decided by the universal part either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Relations {
    /// The universal part only (`nsubj:pass` counts as `nsubj`): the CoNLL 2018 definition.
    Universal,
    /// Whole relations, subtypes included (`nsubj:pass` is not `nsubj`).
    Whole,
}

impl Relations {
    pub fn describe(self) -> &'static str {
        match self {
            Relations::Universal => "universal part only, as CoNLL 2018 (nsubj:pass = nsubj)",
            Relations::Whole => "whole relations, subtypes included (nsubj:pass != nsubj)",
        }
    }

    /// The part of `deprel` that is compared.
    fn compared(self, deprel: &str) -> &str {
        match self {
            Relations::Universal => universal(deprel),
            Relations::Whole => deprel,
        }
    }
}

/// `nsubj` of `nsubj:pass`: what the scorer keeps of a relation.
pub fn universal(deprel: &str) -> &str {
    deprel.split_once(':').map_or(deprel, |(u, _)| u)
}

/// Whether CLAS, MLAS and BLEX count a word with this relation.
pub fn is_content(deprel: &str) -> bool {
    CONTENT_RELATIONS.contains(&universal(deprel))
}

fn is_function(deprel: &str) -> bool {
    FUNCTION_RELATIONS.contains(&universal(deprel))
}

/// FEATS reduced to the universal features, sorted, as the scorer compares them.
fn universal_feats(feats: &str) -> String {
    let mut kept: Vec<&str> = feats
        .split('|')
        .filter(|f| UNIVERSAL_FEATURES.contains(&f.split('=').next().unwrap_or_default()))
        .collect();
    kept.sort_unstable();
    kept.join("|")
}

/// Scores over a corpus. LAS and UAS are over all counted tokens (gold tokenisation: precision
/// = recall = F1). CLAS, MLAS and BLEX are F1 scores over content words as the scorer counts
/// them: recall over gold content words, precision over predicted ones (by the predicted
/// relation), so they differ when a prediction turns a content word into a function word or
/// back. MLAS also needs UPOS, universal FEATS and the function-word children right, BLEX the
/// lemma (unless the gold one is `_`). Exact match: the fraction of sentences whose counted
/// tokens all have the gold head (unlabelled) or the gold head and relation (labelled).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scores {
    pub uas: f64,
    pub las: f64,
    pub clas: f64,
    pub clas_precision: f64,
    pub clas_recall: f64,
    pub mlas: f64,
    pub blex: f64,
    pub exact_match: f64,
    pub labelled_exact_match: f64,
    pub tokens: usize,
    pub sentences: usize,
    /// Counted tokens with a content relation in the gold file, and in the predicted one.
    pub content_tokens: usize,
    pub content_tokens_pred: usize,
    pub correct: Correct,
}

/// Correctly attached tokens per score (the scorer's `--counts`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Correct {
    pub uas: usize,
    pub las: usize,
    pub clas: usize,
    pub mlas: usize,
    pub blex: usize,
}

/// What one counted token got right.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Outcome {
    pub head: bool,
    /// The relation, as compared (the head aside).
    pub label: bool,
    /// The gold relation, and the predicted one, is a content relation.
    pub gold_content: bool,
    pub pred_content: bool,
    /// Head and relation right, and UPOS, universal FEATS and function-word children too.
    pub mlas: bool,
    /// Head and relation right, and the lemma too.
    pub blex: bool,
}

impl Outcome {
    /// A token of a tree whose relations are not scored: only its head counts, and it is no
    /// content word (LAS equals UAS, CLAS has nothing to count).
    pub fn head_only(head: bool) -> Outcome {
        Outcome {
            head,
            label: true,
            ..Outcome::default()
        }
    }
}

/// Outcomes accumulated sentence by sentence.
#[derive(Clone, Debug, Default)]
pub struct Tally {
    tokens: usize,
    sentences: usize,
    exact: usize,
    labelled_exact: usize,
    content_gold: usize,
    content_pred: usize,
    correct: Correct,
}

impl Tally {
    /// Adds one sentence: one outcome per counted token.
    pub fn add(&mut self, tokens: impl IntoIterator<Item = Outcome>) {
        let (mut all_heads, mut all_arcs) = (true, true);
        for o in tokens {
            let arc = o.head && o.label;
            self.tokens += 1;
            self.correct.uas += o.head as usize;
            self.correct.las += arc as usize;
            self.content_gold += o.gold_content as usize;
            self.content_pred += o.pred_content as usize;
            // The scorer counts a content word correct by its gold relation alone.
            self.correct.clas += (o.gold_content && arc) as usize;
            self.correct.mlas += (o.gold_content && arc && o.mlas) as usize;
            self.correct.blex += (o.gold_content && arc && o.blex) as usize;
            all_heads &= o.head;
            all_arcs &= arc;
        }
        self.sentences += 1;
        self.exact += all_heads as usize;
        self.labelled_exact += all_arcs as usize;
    }

    pub fn scores(&self) -> Scores {
        let frac = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
        // The scorer's F1, 2c / (gold + predicted), written as it computes it.
        let f1 = |c: usize| frac(2 * c, self.content_gold + self.content_pred);
        let c = self.correct;
        Scores {
            uas: frac(c.uas, self.tokens),
            las: frac(c.las, self.tokens),
            clas: f1(c.clas),
            clas_precision: frac(c.clas, self.content_pred),
            clas_recall: frac(c.clas, self.content_gold),
            mlas: f1(c.mlas),
            blex: f1(c.blex),
            exact_match: frac(self.exact, self.sentences),
            labelled_exact_match: frac(self.labelled_exact, self.sentences),
            tokens: self.tokens,
            sentences: self.sentences,
            content_tokens: self.content_gold,
            content_tokens_pred: self.content_pred,
            correct: c,
        }
    }
}

/// Scores `pred` against `gold`, which must hold the same sentences with the same words
/// (the file names are for error messages), comparing relations as `relations` says. Both
/// files must hold trees as the CoNLL 2018 scorer requires (heads in range, no cycle or
/// self-loop, exactly one root): a forest would be scored as if it parsed. Multiword-token
/// lines and empty nodes are not words and are not scored, as by the scorer.
pub fn evaluate(
    gold: &[Sentence],
    pred: &[Sentence],
    punct: Punct,
    relations: Relations,
    gold_name: &str,
    pred_name: &str,
) -> Result<Scores> {
    validate(gold, gold_name)?;
    validate(pred, pred_name)?;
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
        let g = Words::new(g, relations);
        let p = Words::new(p, relations);
        tally.add(
            (0..g.words.len())
                .filter(|&i| punct == Punct::Include || g.words[i].upos != "PUNCT")
                .map(|i| g.outcome(&p, i)),
        );
    }
    Ok(tally.scores())
}

/// One sentence's words with what MLAS compares of them, precomputed.
struct Words<'a> {
    words: Vec<&'a Token>,
    relations: Relations,
    feats: Vec<String>,
    /// Per word, the positions of its children attached by a function relation, in order.
    function_children: Vec<Vec<usize>>,
}

impl<'a> Words<'a> {
    fn new(s: &'a Sentence, relations: Relations) -> Words<'a> {
        let words: Vec<&Token> = s.words().collect();
        let mut function_children = vec![Vec::new(); words.len()];
        for (i, w) in words.iter().enumerate() {
            // Heads are in range: both files passed `validate`.
            if w.head > 0 && is_function(&w.deprel) {
                function_children[w.head - 1].push(i);
            }
        }
        let feats = words.iter().map(|w| universal_feats(&w.feats)).collect();
        Words {
            words,
            relations,
            feats,
            function_children,
        }
    }

    fn relation(&self, i: usize) -> &str {
        self.relations.compared(&self.words[i].deprel)
    }

    /// Relation, UPOS and universal FEATS of word `i` here and in `other` agree.
    fn same_word(&self, other: &Words, i: usize) -> bool {
        self.relation(i) == other.relation(i)
            && self.words[i].upos == other.words[i].upos
            && self.feats[i] == other.feats[i]
    }

    /// How the word at position `i` of `pred` fares against this (gold) sentence.
    fn outcome(&self, pred: &Words, i: usize) -> Outcome {
        let (g, p) = (self.words[i], pred.words[i]);
        let (gc, pc) = (&self.function_children[i], &pred.function_children[i]);
        let children = gc.len() == pc.len()
            && gc
                .iter()
                .zip(pc)
                .all(|(&a, &b)| a == b && self.same_word(pred, a));
        Outcome {
            head: g.head == p.head,
            label: self.relation(i) == pred.relation(i),
            gold_content: is_content(&g.deprel),
            pred_content: is_content(&p.deprel),
            mlas: self.same_word(pred, i) && children,
            blex: g.lemma == "_" || g.lemma == p.lemma,
        }
    }
}

/// Every sentence a single-rooted tree; the error names the file, the line of the token at
/// fault and the sentence. What `eval --gold --pred` requires of both files.
pub fn validate(sentences: &[Sentence], name: &str) -> Result<()> {
    for s in sentences {
        s.tree(name, Roots::Single)?;
    }
    Ok(())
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
        let all = evaluate(&gold, &pred, Punct::Include, Relations::Universal, "g", "p").unwrap();
        assert_eq!((all.uas, all.las, all.exact_match), (0.75, 0.5, 0.0));
        let nop = evaluate(&gold, &pred, Punct::Exclude, Relations::Universal, "g", "p").unwrap();
        assert_eq!(nop.tokens, 3);
        assert_eq!(
            (nop.uas, nop.exact_match, nop.labelled_exact_match),
            (1.0, 1.0, 0.0)
        );
    }

    #[test]
    fn predictions_that_are_not_trees_are_refused_with_their_place() {
        let gold = read_str(GOLD, "g").unwrap();
        // GOLD with each token's HEAD replaced as `heads` says (token, head).
        let refused = |heads: &[(usize, usize)]| {
            let mut lines: Vec<String> = GOLD.lines().map(str::to_string).collect();
            for &(d, h) in heads {
                let mut cols: Vec<String> = lines[d - 1].split('\t').map(str::to_string).collect();
                cols[6] = h.to_string();
                lines[d - 1] = cols.join("\t");
            }
            let pred = read_str(&format!("# sent_id = s1\n{}\n", lines.join("\n")), "p").unwrap();
            evaluate(&gold, &pred, Punct::Include, Relations::Universal, "g", "p")
                .unwrap_err()
                .to_string()
        };
        // Token 3 hangs from the root too: two roots, the second named.
        assert_eq!(
            refused(&[(3, 0)]),
            "p:4: sentence 's1': 2 tokens are attached to the root (2, 3); exactly one is required"
        );
        assert_eq!(
            refused(&[(1, 3), (3, 1)]),
            "p:2: sentence 's1': token 1 is on a cycle"
        );
        assert_eq!(
            refused(&[(4, 4)]),
            "p:5: sentence 's1': token 4 is its own head"
        );
        // The gold file is held to the same rules.
        let pred = read_str(GOLD, "p").unwrap();
        let bad_gold =
            read_str(&GOLD.replace("\t2\targ\t_\t_\n2", "\t0\targ\t_\t_\n2"), "g").unwrap();
        let e = evaluate(
            &bad_gold,
            &pred,
            Punct::Include,
            Relations::Universal,
            "g",
            "p",
        )
        .unwrap_err();
        assert!(
            e.to_string()
                .starts_with("g:2: sentence at line 1: 2 tokens"),
            "{e}"
        );
    }

    #[test]
    fn mismatches_name_the_sentence() {
        let gold = read_str(GOLD, "g").unwrap();
        let short = read_str("1\tx\t_\tSYM\t_\t_\t0\troot\t_\t_\n\n", "p").unwrap();
        let e = evaluate(
            &gold,
            &short,
            Punct::Include,
            Relations::Universal,
            "g",
            "p",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(
            e,
            "p:1: sentence 1 at line 1 has 1 tokens, but the gold sentence (g:1) has 4"
        );
        let two = read_str(&format!("{GOLD}{GOLD}"), "p").unwrap();
        let e = evaluate(&gold, &two, Punct::Include, Relations::Universal, "g", "p")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "p:6: sentence 2 is in only one file: g has 1 sentences, p 2"
        );
    }
}
