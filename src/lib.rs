//! aggrevated: structured prediction by imitation learning.
//!
//! The layout follows the architecture: [`tree`] and [`conllu`] hold dependency trees and
//! their file format, [`parse`] the arc-eager transition system and its exact dynamic oracle,
//! [`eval`] the attachment scores every experiment reports, and [`cli`] one module per
//! subcommand of the `aggrevated` tool.

pub mod algebra;
pub mod cli;
pub mod conllu;
pub mod control;
pub mod error;
pub mod eval;
pub mod io;
pub mod learn;
pub mod nn;
pub mod parse;
pub mod process;
pub mod report;
pub mod tree;

pub use error::{Error, Result};
