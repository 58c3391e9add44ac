//! What each policy is made of: its config (every dimension, as a model file stores it) and
//! [`Architecture`], the choice among them.
//!
//! These are plain data below the [`Policy`](super::policy::Policy) trait, which names
//! [`Architecture`] in [`Policy::architecture`](super::policy::Policy::architecture). Each
//! config's `build` lives with the policy it builds ([`super::mlp_policy`],
//! [`super::recurrent_policy`], [`super::seq2seq`]), and [`Architecture::build`], which needs all
//! three, with the model files in [`super::model`].

use serde::{Deserialize, Serialize};

use super::embedding::EmbeddingConfig;
use super::heads::HeadConfig;
use super::layers::Activation;

/// A policy's architecture with every dimension.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Architecture {
    Mlp(MlpPolicyConfig),
    Lstm(RecurrentPolicyConfig),
    Gru(RecurrentPolicyConfig),
    Seq2Seq(Seq2SeqConfig),
    /// A weighted mixture of copies of one base policy (conservative policy iteration's; see
    /// [`super::mixture`]).
    Mixture(MixtureConfig),
}

/// `slots` copies of `base` mixed by weights stored with the parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MixtureConfig {
    pub base: Box<Architecture>,
    pub slots: usize,
    #[serde(default)]
    pub combine: Combine,
}

/// How a mixture combines its slots' distributions.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Combine {
    /// `pi = sum_i w_i pi_i`, the weights a probability vector (conservative policy iteration).
    #[default]
    Probabilities,
    /// `pi ∝ exp(sum_i w_i log pi_i)`: the softmax of the weighted sum of the slots' logits,
    /// weights finite and >= 0 (policy boosting's `exp(-sum_i eta A_i)`).
    Logits,
}

/// Reactive policy: observation -> MLP -> action distribution.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MlpPolicyConfig {
    pub obs_dim: usize,
    /// Hidden layer widths (the paper: `[1000]` for parsing, `[16]` CartPole/Acrobot, `[64]` Hopper/Walker).
    pub hidden: Vec<usize>,
    pub activation: Activation,
    pub head: HeadConfig,
}

/// Recurrent policy: one LSTM or GRU (the [`Architecture`] variant says which) over the
/// observation history, a linear head on its state (the paper: an LSTM of 32 units for
/// Acrobot with partial observations, a GRU for CartPole with partial observations).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecurrentPolicyConfig {
    pub obs_dim: usize,
    pub hidden: usize,
    pub head: HeadConfig,
}

/// The paper's parsing policy, an encoder and a decoder LSTM (see [`super::seq2seq`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Seq2SeqConfig {
    /// Width of one input-sequence element as the task gives it (e.g. one HoG vector per
    /// symbol; with `embedding`, its ids and then its dense values).
    pub context_dim: usize,
    /// Width of the per-step observation.
    pub obs_dim: usize,
    /// Hidden units of both LSTMs.
    pub hidden: usize,
    pub head: HeadConfig,
    /// Leading observation values that are positions in the input sequence (see
    /// [`super::seq2seq`]); 0, the paper's policy, reads the observation as it is.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub pointers: usize,
    /// Attention of the decoder over the encoder states (see [`super::seq2seq`]).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub attention: bool,
    /// Tables for the first `tables.len()` values of each input-sequence element, which are
    /// ids (see [`super::embedding`]); left out of written configs when absent, so that model
    /// files from before it read and write unchanged.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub embedding: Option<EmbeddingConfig>,
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}
