//! aggrevated: structured prediction by imitation learning.
//!
//! The layout follows the architecture: a task-agnostic core, the applications beside it, and
//! the tools on top. Dependencies point down this list only.
//!
//! - [`cli`]: one module per subcommand of the `aggrevated` tool (`main.rs` only dispatches).
//! - [`report`]: Table 1, Figure 3 and summaries from the logs that training writes.
//! - [`bench`](mod@bench): the speed benchmarks behind `aggrevated bench`.
//! - [`algebra`]: handwritten algebra: ink, label graphs, conversion to dependency trees,
//!   rendering, HoG, the synthetic writer, prepared datasets, the symbol recognizer, and parser
//!   experiments on algebra datasets.
//! - [`treebank`]: parsing real text: Universal Dependencies treebanks, words as learned
//!   embeddings, the parser trained and run on CoNLL-U and tokenised text.
//! - [`control`]: control environments, the DQN expert and the control task.
//! - [`parsing`]: dependency trees, CoNLL-U, attachment scores, arc-eager with its oracles, and
//!   the parsing task.
//! - [`theory`]: the paper's Section 5 on tabular MDPs: the tree MDP, exact Q*, AggreVaTe,
//!   AggreVaTeD with weighted majority and RL baselines, their exact regrets.
//! - [`imitation`]: the task interface, roll-outs, the learners and the training loop.
//! - [`nn`]: policies on one flat parameter vector, optimizers, the natural gradient.
//! - [`io`], [`error`], [`process`], [`checksum`]: atomic files, the error type, process
//!   settings, payload checksums.

pub mod algebra;
pub mod bench;
pub mod checksum;
pub mod cli;
pub mod control;
pub mod error;
pub mod fuzz;
pub mod imitation;
pub mod io;
pub mod nn;
pub mod parsing;
pub mod process;
pub mod report;
pub mod theory;
pub mod treebank;

pub use error::{Error, Result};
