//! The neural core: policies on one flat `f32` parameter vector with hand-written backward
//! passes, their optimizers, and the natural gradient.
//!
//! The files form layers, each importing only those below it:
//!
//! 1. [`real`], [`params`]: the float type and the flat vector's named [`Block`]s and the
//!    [`Reduce`] modes of gradients.
//! 2. Building blocks, each with the cache its backward pass reads: [`layers`] (Linear,
//!    ReLU/tanh), [`embedding`] (id lookup tables), [`mlp`] (MLP), [`lstm`] (LSTM with BPTT), [`gru`] (GRU with BPTT), [`attention`] (the decoder's
//!    attention over the encoder), the pointer encoder's memory (`pointer.rs`); and
//!    [`heads`]: masked categorical and diagonal Gaussian distributions and the AggreVaTeD
//!    objectives (Eq. 7, Eq. 8/9).
//! 3. [`architecture`]: each policy's config and the [`Architecture`] enum over them (data).
//! 4. [`policy`]: the [`Policy`] trait and the batch types it reads; its traces hold the
//!    building blocks' caches.
//! 5. The policies: [`mlp_policy`] (reactive MLP), [`recurrent_policy`] (LSTM or GRU),
//!    [`seq2seq`] (dual-LSTM seq2seq), with the pieces they share in `common.rs`.
//! 6. [`model`]: versioned model files, and building a policy from its [`Architecture`].
//!
//! Beside them: [`optim`]: SGD, Adam, clipping. [`natural`]: the Fisher and its solves (plain
//! CG, CG in the span of the scores, Woodbury), the KL-bounded step size and line search.
//! [`gradcheck`]: central finite differences.
//!
//! Networks are generic over [`Real`] (`f32` for training, `f64` for gradient checks).

pub mod architecture;
pub mod attention;
mod common;
pub mod conv;
pub mod convnet;
pub mod embedding;
pub mod gemm;
pub mod gradcheck;
pub mod gru;
pub mod heads;
pub mod json_path;
pub mod layers;
pub mod lstm;
pub mod mixture;
pub mod mlp;
pub mod mlp_policy;
pub mod model;
pub mod natural;
pub mod optim;
pub mod params;
mod pointer;
pub mod policy;
pub mod real;
pub mod recurrent_policy;
pub mod seq2seq;

pub use architecture::{
    Architecture, Combine, MixtureConfig, MlpPolicyConfig, RecurrentPolicyConfig, Seq2SeqConfig,
};
pub use embedding::{Embedding, EmbeddingConfig, TableConfig};
pub use gru::Gru;
pub use heads::{Action, Actions, DistBatch, Head, HeadConfig, HeadGrad};
pub use layers::{Activation, Linear};
pub use lstm::Lstm;
pub use mlp::Mlp;
pub use mlp_policy::MlpPolicy;
pub use model::{Model, ModelHeader, MODEL_FORMAT, MODEL_VERSION};
pub use natural::{
    conjugate_gradient, conjugate_gradient_gram, woodbury, Damping, Fisher, NaturalConfig,
    NaturalGradient, NaturalStep, Solver,
};
pub use optim::{Adam, AdamConfig, Sgd, SgdConfig, StepInfo};
pub use params::{Block, Layout, Reduce};
pub use policy::{
    Channel, Context, Episode, EpisodeBatch, GradOut, Gradients, Objective, Policy, StepState,
    Trace,
};
pub use real::Real;
pub use recurrent_policy::{Cell, RecurrentPolicy};
pub use seq2seq::Seq2SeqPolicy;
