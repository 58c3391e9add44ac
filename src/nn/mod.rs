//! The neural core: policies on one flat `f32` parameter vector with hand-written backward
//! passes, their optimizers, and the natural gradient.
//!
//! - [`params`]: the flat vector's named [`Block`]s and the [`Reduce`] modes of gradients.
//! - [`layers`], [`mlp`], [`lstm`]: Linear, ReLU/tanh, MLP, LSTM with BPTT.
//! - [`heads`]: masked categorical and diagonal Gaussian distributions and the AggreVaTeD
//!   objectives (Eq. 7, Eq. 8/9).
//! - [`policy`]: the [`Policy`] trait (reactive MLP, recurrent LSTM, dual-LSTM seq2seq).
//! - [`optim`]: SGD, Adam, clipping. [`natural`]: Fisher solves (plain CG, CG in the span of
//!   the scores, Woodbury), KL-bounded step size.
//! - [`model`]: versioned model files. [`gradcheck`]: central finite differences.
//!
//! Networks are generic over [`Real`] (`f32` for training, `f64` for gradient checks).

pub mod attention;
mod common;
pub mod gradcheck;
pub mod heads;
pub mod layers;
pub mod lstm;
pub mod mlp;
pub mod model;
pub mod natural;
pub mod optim;
pub mod params;
pub mod policy;
pub mod real;
pub mod seq2seq;

pub use heads::{Action, Actions, DistBatch, Head, HeadConfig, HeadGrad};
pub use layers::{Activation, Linear};
pub use lstm::{Lstm, LstmPolicy, LstmPolicyConfig};
pub use mlp::{Mlp, MlpPolicy, MlpPolicyConfig};
pub use model::{Architecture, Model, ModelHeader, MODEL_FORMAT, MODEL_VERSION};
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
pub use seq2seq::{Seq2SeqConfig, Seq2SeqPolicy};
