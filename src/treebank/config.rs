//! A treebank run's config: the training keys at the top, `[parsing]` (the feature changes),
//! and `[words]` (the lexicon and the embedding widths). Its defaults for a treebank are the
//! preset `configs/ud/default.toml`, built in.

use crate::error::{Error, Result};
use crate::imitation::{Algo, CheckedConfig, ConfigFile, ConfigSource, KeyError, TrainConfig};
use crate::parsing::ParsingConfig;
use serde::{Deserialize, Serialize};

/// The preset a treebank run starts from when no `--config` is given.
pub const PRESET: &str = include_str!("../../configs/ud/default.toml");
pub const PRESET_NAME: &str = "configs/ud/default.toml";

/// Config `[words]`: which ids each word gets and how wide their embeddings are.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WordsConfig {
    /// A training word seen fewer times is the unknown word.
    pub min_count: u32,
    /// Characters of the prefix and of the suffix read.
    pub prefix: usize,
    pub suffix: usize,
    pub word_dim: usize,
    pub affix_dim: usize,
    pub shape_dim: usize,
    /// Read the UPOS column (gold in a treebank, absent in new text; off by default).
    pub upos: bool,
    pub upos_dim: usize,
    /// Word dropout's alpha: a word seen `c` times reads as unknown with probability
    /// `alpha / (alpha + c)` in training episodes (Kiperwasser & Goldberg 2016); 0: none.
    pub dropout_alpha: f64,
}

impl Default for WordsConfig {
    fn default() -> Self {
        WordsConfig {
            min_count: 2,
            prefix: 2,
            suffix: 3,
            word_dim: 100,
            affix_dim: 32,
            shape_dim: 16,
            upos: false,
            upos_dim: 16,
            dropout_alpha: 0.25,
        }
    }
}

impl WordsConfig {
    pub fn checked(&self) -> std::result::Result<(), KeyError> {
        let bad = |key: &str, m: String| Err(KeyError::new(format!("words.{key}"), m));
        for (key, v) in [
            ("min_count", self.min_count as usize),
            ("prefix", self.prefix),
            ("suffix", self.suffix),
            ("word_dim", self.word_dim),
            ("affix_dim", self.affix_dim),
            ("shape_dim", self.shape_dim),
            ("upos_dim", self.upos_dim),
        ] {
            if v == 0 {
                return bad(key, format!("{key} must be at least 1"));
            }
            // Wider than this is a typo, and would allocate tables of that width per word.
            if v > 4096 {
                return bad(key, format!("{key} must be at most 4096, got {v}"));
            }
        }
        if !(self.dropout_alpha.is_finite() && self.dropout_alpha >= 0.0) {
            let m = format!(
                "dropout_alpha must be finite and >= 0, got {}",
                self.dropout_alpha
            );
            return bad("dropout_alpha", m);
        }
        Ok(())
    }
}

/// A treebank run's whole config.
#[derive(Clone, Debug, PartialEq)]
pub struct TreebankConfig {
    pub train: TrainConfig,
    pub parsing: ParsingConfig,
    pub words: WordsConfig,
}

impl TreebankConfig {
    /// Reads a config (see [`ConfigFile::train_config`] for `algo`).
    pub fn from_file(mut file: ConfigFile, algo: Option<Algo>) -> Result<TreebankConfig> {
        let parsing = file.take_section("parsing")?;
        let words = file.take_section("words")?;
        let train = file.train_config(algo)?;
        Ok(TreebankConfig {
            train,
            parsing,
            words,
        })
    }

    /// The built-in preset as a config file, to which `--set` applies.
    pub fn preset_file() -> Result<ConfigFile> {
        ConfigFile::parse(PRESET_NAME, PRESET)
    }

    /// Validates every section once; errors name where the key was given.
    pub fn check_in(self, source: &ConfigSource) -> Result<CheckedTreebankConfig> {
        let checked = || -> std::result::Result<CheckedTreebankConfig, KeyError> {
            self.parsing.checked()?;
            self.words.checked()?;
            Ok(CheckedTreebankConfig {
                train: self.train.clone().checked()?,
                parsing: self.parsing.clone(),
                words: self.words.clone(),
            })
        };
        checked().map_err(|e| source.place(e))
    }

    /// The config as a file lays it out: training keys, `parsing`, `words`.
    pub fn to_json(&self) -> Result<serde_json::Value> {
        crate::imitation::config::layout::to_json(&self.train, &self.sections())
    }

    fn sections(&self) -> [crate::imitation::config::layout::Section<'_>; 2] {
        [("parsing", &self.parsing), ("words", &self.words)]
    }

    /// Reads [`Self::to_json`]'s layout back.
    pub fn from_json(mut v: serde_json::Value) -> Result<TreebankConfig> {
        let bad = |m: String| Error::invalid(format!("treebank config: {m}"));
        let map = v
            .as_object_mut()
            .ok_or_else(|| bad("not an object".into()))?;
        let parsing = map.remove("parsing").unwrap_or(serde_json::json!({}));
        let words = map.remove("words").unwrap_or(serde_json::json!({}));
        Ok(TreebankConfig {
            parsing: serde_json::from_value(parsing).map_err(|e| bad(format!("parsing: {e}")))?,
            words: serde_json::from_value(words).map_err(|e| bad(format!("words: {e}")))?,
            train: serde_json::from_value(v).map_err(|e| bad(e.to_string()))?,
        })
    }

    /// The config as a TOML file that reads back as itself (`train --print-config`).
    pub fn to_toml(&self) -> Result<String> {
        crate::imitation::config::layout::to_toml(&self.train, &self.sections())
    }
}

/// A validated [`TreebankConfig`].
#[derive(Clone, Debug)]
pub struct CheckedTreebankConfig {
    pub train: CheckedConfig,
    pub parsing: ParsingConfig,
    pub words: WordsConfig,
}

impl CheckedTreebankConfig {
    pub fn unchecked(&self) -> TreebankConfig {
        TreebankConfig {
            train: self.train.get().clone(),
            parsing: self.parsing.clone(),
            words: self.words.clone(),
        }
    }
}
