//! Dependency parsing of real text: Universal Dependencies treebanks read from CoNLL-U
//! ([`files`]), each word as ids into learned embedding tables ([`lexicon`]), the same
//! arc-eager task and learners as the algebra parser ([`sentences`], [`training`]), a model
//! file that parses new CoNLL-U or tokenised text ([`model`]).
//!
//! Nothing here is specific to a language: words are lowercased and their digits folded by
//! Unicode's rules, affixes are counted in characters, the shape reads Unicode categories.

pub mod config;
pub mod files;
pub mod lexicon;
pub mod model;
pub mod sentences;
pub mod training;

pub use config::{CheckedTreebankConfig, TreebankConfig, WordsConfig};
pub use files::{Treebank, TreebankFiles};
pub use lexicon::Lexicon;
pub use model::{TreebankModel, TreebankTraining, TREEBANK_TASK};
pub use training::{train_treebank, TreebankRun};
