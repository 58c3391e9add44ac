//! Each word as ids into the policy's embedding tables: its normalised form (a training word
//! seen at least `min_count` times, else the unknown id 0), its prefix and suffix of a few
//! characters, its shape, and optionally its UPOS tag. The affixes and the shape are what the
//! parser reads of a word it has not seen (after spaCy's hashed NORM / PREFIX / SUFFIX / SHAPE
//! embeddings); every vocabulary is the training file's, id 0 standing for the unseen.

use super::config::WordsConfig;
use crate::error::{Error, Result};
use crate::nn::{EmbeddingConfig, TableConfig};
use crate::parsing::conllu::{Sentence, Token};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// A vocabulary: id 0 unknown, `items[i]` has id `i + 1`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vocabulary {
    pub items: Vec<String>,
    /// Training frequency of each item (same order).
    pub counts: Vec<u32>,
    #[serde(skip)]
    index: HashMap<String, u32>,
}

impl Vocabulary {
    /// The items counted at least `min_count` times, most frequent first (ties in sort order).
    fn from_counts(counts: HashMap<String, u32>, min_count: u32) -> Vocabulary {
        let mut kept: Vec<(String, u32)> = counts
            .into_iter()
            .filter(|(_, c)| *c >= min_count)
            .collect();
        kept.sort_by(|a, b| b.1.cmp(&a.1).then_with(|| a.0.cmp(&b.0)));
        let (items, counts) = kept.into_iter().unzip();
        let mut v = Vocabulary {
            items,
            counts,
            index: HashMap::new(),
        };
        v.reindex();
        v
    }

    fn reindex(&mut self) {
        self.index = self
            .items
            .iter()
            .enumerate()
            .map(|(i, w)| (w.clone(), i as u32 + 1))
            .collect();
    }

    pub fn id(&self, item: &str) -> u32 {
        self.index.get(item).copied().unwrap_or(0)
    }

    /// Rows of its embedding table: the items and the unknown.
    pub fn rows(&self) -> usize {
        self.items.len() + 1
    }
}

/// The vocabularies a parser was trained with, and how words are cut into them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lexicon {
    pub words: Vocabulary,
    pub prefixes: Vocabulary,
    pub suffixes: Vocabulary,
    pub shapes: Vocabulary,
    /// UPOS tags, when the parser reads them (empty otherwise).
    #[serde(default)]
    pub upos: Vocabulary,
    pub prefix_len: usize,
    pub suffix_len: usize,
    pub reads_upos: bool,
}

impl Lexicon {
    /// The vocabularies of the training sentences.
    pub fn build(train: &[Sentence], cfg: &WordsConfig) -> Result<Lexicon> {
        let mut counts: [HashMap<String, u32>; 5] = Default::default();
        for t in train.iter().flat_map(|s| s.words()) {
            let norm = normalise(&t.form);
            for (i, key) in [
                prefix(&norm, cfg.prefix),
                suffix(&norm, cfg.suffix),
                shape(&t.form),
                t.upos.clone(),
            ]
            .into_iter()
            .enumerate()
            {
                *counts[i + 1].entry(key).or_default() += 1;
            }
            *counts[0].entry(norm).or_default() += 1;
        }
        let [words, prefixes, suffixes, shapes, upos] = counts;
        if words.is_empty() {
            return Err(Error::invalid("the training file has no words"));
        }
        let mut lex = Lexicon {
            words: Vocabulary::from_counts(words, cfg.min_count),
            prefixes: Vocabulary::from_counts(prefixes, 1),
            suffixes: Vocabulary::from_counts(suffixes, 1),
            shapes: Vocabulary::from_counts(shapes, 1),
            upos: if cfg.upos {
                Vocabulary::from_counts(upos, 1)
            } else {
                Vocabulary::default()
            },
            prefix_len: cfg.prefix,
            suffix_len: cfg.suffix,
            reads_upos: cfg.upos,
        };
        lex.reindex();
        Ok(lex)
    }

    /// Rebuilds the lookup indices (after reading the lexicon from a model file).
    pub fn reindex(&mut self) {
        for v in [
            &mut self.words,
            &mut self.prefixes,
            &mut self.suffixes,
            &mut self.shapes,
            &mut self.upos,
        ] {
            v.reindex();
        }
    }

    /// Ids per word: word, prefix, suffix, shape (and UPOS).
    pub fn width(&self) -> usize {
        4 + self.reads_upos as usize
    }

    /// The ids of a word with form `form` and tag `upos` (`None`: text without tags, which a
    /// parser that reads UPOS refuses).
    pub fn ids(&self, form: &str, upos: Option<&str>, out: &mut Vec<f32>) -> Result<()> {
        let norm = normalise(form);
        out.push(self.words.id(&norm) as f32);
        out.push(self.prefixes.id(&prefix(&norm, self.prefix_len)) as f32);
        out.push(self.suffixes.id(&suffix(&norm, self.suffix_len)) as f32);
        out.push(self.shapes.id(&shape(form)) as f32);
        if self.reads_upos {
            let tag = upos.ok_or_else(|| {
                Error::invalid("the parser reads UPOS tags and the text has none")
            })?;
            out.push(self.upos.id(tag) as f32);
        }
        Ok(())
    }

    /// The ids of a CoNLL-U word.
    pub fn token_ids(&self, t: &Token, out: &mut Vec<f32>) -> Result<()> {
        let upos = (t.upos != "_").then_some(t.upos.as_str());
        self.ids(&t.form, upos, out)
    }

    /// The embedding tables the ids index, in column order, with the config's widths.
    pub fn embedding(&self, cfg: &WordsConfig) -> EmbeddingConfig {
        let table = |name: &str, rows: usize, dim: usize| TableConfig {
            name: name.to_string(),
            rows,
            dim,
        };
        let mut tables = vec![
            table("word", self.words.rows(), cfg.word_dim),
            table("prefix", self.prefixes.rows(), cfg.affix_dim),
            table("suffix", self.suffixes.rows(), cfg.affix_dim),
            table("shape", self.shapes.rows(), cfg.shape_dim),
        ];
        if self.reads_upos {
            tables.push(table("upos", self.upos.rows(), cfg.upos_dim));
        }
        EmbeddingConfig { tables }
    }

    /// Training frequency per word id (0 for the unknown): word dropout's input.
    pub fn word_counts(&self) -> Vec<u32> {
        std::iter::once(0)
            .chain(self.words.counts.iter().copied())
            .collect()
    }
}

/// The form the word table is keyed by: lowercase, every numeric character folded to 0 (numbers
/// are many and rarely repeat; their shape and length carry what the parser needs).
pub fn normalise(form: &str) -> String {
    form.chars()
        .flat_map(char::to_lowercase)
        .map(|c| if c.is_numeric() { '0' } else { c })
        .collect()
}

/// The first `n` characters (the whole word when shorter).
fn prefix(s: &str, n: usize) -> String {
    s.chars().take(n).collect()
}

/// The last `n` characters.
fn suffix(s: &str, n: usize) -> String {
    let k = s.chars().count();
    s.chars().skip(k.saturating_sub(n)).collect()
}

/// The word's shape by Unicode category: `X` upper case, `x` other letters, `d` digits, any
/// other character itself; a run of one class longer than 3 is cut to 3 (spaCy's convention,
/// at 4), so that `Washington` and `Mississippi` share `Xxxx`.
pub fn shape(form: &str) -> String {
    let mut out = String::new();
    let (mut last, mut run) = (None, 0);
    for c in form.chars() {
        let k = if c.is_uppercase() {
            'X'
        } else if c.is_alphabetic() {
            'x'
        } else if c.is_numeric() {
            'd'
        } else {
            c
        };
        run = if Some(k) == last { run + 1 } else { 1 };
        last = Some(k);
        if run <= 3 {
            out.push(k);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes_and_affixes_read_characters_not_bytes() {
        assert_eq!(shape("Washington"), "Xxxx");
        assert_eq!(shape("U.S."), "X.X.");
        assert_eq!(shape("1,234"), "d,ddd");
        assert_eq!(shape("Ärger"), "Xxxx");
        assert_eq!(normalise("Nº 42"), "nº 00");
        assert_eq!(suffix("süß", 2), "üß");
        assert_eq!(prefix("a", 3), "a");
    }
}
