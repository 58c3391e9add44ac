//! A policy's head: which distribution it emits ([`HeadConfig`]), its own parameters (a
//! Gaussian's log-std), and the distribution for given network outputs.

use ndarray::Array3;
use serde::{Deserialize, Serialize};

use super::dist::{categorical, DistBatch};
use crate::nn::params::{Block, Layout};
use crate::nn::real::Real;
use crate::{Error, Result};

/// Which distribution a policy emits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum HeadConfig {
    /// Softmax over `actions` discrete actions (optionally masked per step).
    Categorical { actions: usize },
    /// Diagonal Gaussian over `dim` continuous actions; the log-std is a parameter vector
    /// initialised to `init_log_std`.
    Gaussian { dim: usize, init_log_std: f64 },
}

impl HeadConfig {
    pub fn validate(&self) -> Result<()> {
        match *self {
            HeadConfig::Categorical { actions: 0 } => {
                Err(Error::invalid("categorical head needs at least one action"))
            }
            HeadConfig::Gaussian { dim: 0, .. } => Err(Error::invalid(
                "Gaussian head needs at least one action dimension",
            )),
            HeadConfig::Gaussian { init_log_std, .. } if !init_log_std.is_finite() => {
                Err(Error::invalid("Gaussian head: init_log_std must be finite"))
            }
            _ => Ok(()),
        }
    }

    /// Width of the network output feeding the head (logits or means).
    pub fn out_dim(&self) -> usize {
        match *self {
            HeadConfig::Categorical { actions } => actions,
            HeadConfig::Gaussian { dim, .. } => dim,
        }
    }
}

/// The head of a policy: its config and, for a Gaussian, the log-std block.
#[derive(Debug, Clone, PartialEq)]
pub struct Head {
    pub config: HeadConfig,
    pub log_std: Option<Block>,
}

impl Head {
    /// Adds the head's own parameters (a Gaussian's `head.log_std`) to `layout`.
    pub fn new(layout: &mut Layout, config: HeadConfig) -> Self {
        let log_std = match config {
            HeadConfig::Gaussian { dim, .. } => Some(layout.add("head.log_std", 1, dim)),
            HeadConfig::Categorical { .. } => None,
        };
        Head { config, log_std }
    }

    pub fn init<F: Real>(&self, flat: &mut [F]) {
        if let (Some(b), HeadConfig::Gaussian { init_log_std, .. }) = (&self.log_std, &self.config)
        {
            b.slice_mut(flat)
                .iter_mut()
                .for_each(|v| *v = F::c(*init_log_std));
        }
    }

    /// The distribution given the network outputs `(T, B, out_dim)`.
    pub fn dist<F: Real>(
        &self,
        flat: &[F],
        out: Array3<F>,
        legal: Option<&Array3<bool>>,
        lengths: &[usize],
    ) -> Result<DistBatch<F>> {
        match &self.config {
            HeadConfig::Categorical { .. } => categorical(out, legal, lengths),
            HeadConfig::Gaussian { .. } => {
                if legal.is_some() {
                    return Err(Error::invalid(
                        "a legal-action mask needs a categorical head",
                    ));
                }
                let ls = self
                    .log_std
                    .as_ref()
                    .expect("Gaussian head has log_std")
                    .vector(flat)
                    .to_owned();
                Ok(DistBatch::Gaussian {
                    mean: out,
                    log_std: ls,
                })
            }
        }
    }
}
