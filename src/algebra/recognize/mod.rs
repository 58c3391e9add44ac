//! A symbol classifier whose class posteriors a parser can read beside (or instead of) HoG.
//!
//! Why: recognising the symbol is most of what the parser's network has to learn from 321
//! training equations (given every symbol's gold class as its appearance, AggreVaTeD's MLP
//! parser does far better than from HoG; the figures are in docs/results.md). A classifier
//! trained on every training symbol at once learns it from ten times more examples than the
//! parser's per-decision gradient sees.
//!
//! Input per symbol: HoG, box width and height and log aspect ratio (in median symbol heights),
//! and optionally the online pen features of [`super::ink`], standardised with the training
//! mean and spread. Network: ReLU MLP, softmax over the classes,
//! cross-entropy, Adam with decoupled weight decay, seeded minibatches.
//!
//! # Modules
//! - [`config`]: the hyperparameters ([`RecognizerConfig`], [`Temperature`]) and their checks.
//! - [`inputs`](mod@inputs): the classifier's input rows from a dataset's symbols.
//! - [`classifier`]: the network and its posteriors ([`SymbolClassifier`]); [`mlp_fit`]:
//!   the MLP's training.
//! - [`conv`]: the convolutional network's rasters and fit ([`ConvSettings`]); [`augment`]:
//!   the seeded distortions of its training rasters.
//! - [`neighbours`]: the second stage over each symbol's neighbours' posteriors
//!   ([`NeighbourStage`]).
//! - [`scoring`]: most probable classes and accuracy.
//! - [`temperature`]: tempering posteriors and fitting the temperature.
//! - [`extra_data`]: symbols another prepared dataset lends the training ([`ExtraData`]).
//!
//! Everything public is re-exported here, so `recognize::X` names every item.

pub mod augment;
pub mod classifier;
pub mod config;
pub mod conv;
pub mod extra_data;
pub mod inputs;
pub mod mlp_fit;
pub mod neighbours;
pub mod scoring;
pub mod temperature;

pub use classifier::{accuracy, SymbolClassifier};
pub use config::{ConvSettings, RecognizerConfig, Temperature};
pub use extra_data::ExtraData;
pub use inputs::{
    columns_for, context_rows, expression_rows, ink_dim_for, inputs, inputs_with, split_rows,
    symbol_rows, Columns, CONTEXT_DIM, SHAPE_DIM,
};
pub use neighbours::NeighbourStage;
pub use scoring::{fraction_right, most_probable};
pub use temperature::{fit_temperature, temper, tempered_nll, TEMPERATURE_RANGE};
