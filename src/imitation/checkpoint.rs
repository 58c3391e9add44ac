//! Checkpoints: everything a run needs to continue exactly where it stopped, written
//! atomically.

use super::config::TrainConfig;
use super::log::IterationRecord;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format of checkpoint files.
pub const CHECKPOINT_FORMAT: &str = "aggrevated-checkpoint";
/// 2: the config with its `[algo]` section.
pub const CHECKPOINT_VERSION: u32 = 2;

/// Everything needed to continue a run exactly where it stopped.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub version: u32,
    pub config: TrainConfig,
    /// Last completed iteration.
    pub iteration: usize,
    #[serde(with = "crate::io::f32_base64")]
    pub params: Vec<f32>,
    pub best_iteration: usize,
    pub best_validation: Option<f64>,
    pub best_test: Option<f64>,
    #[serde(with = "crate::io::f32_base64")]
    pub best_params: Vec<f32>,
    /// The moving average of the iterates, with `average` > 0.
    #[serde(default, with = "crate::io::f32_base64::option")]
    pub averaged: Option<Vec<f32>>,
    pub history: Vec<IterationRecord>,
    pub learner: serde_json::Value,
    pub seconds: f64,
}

impl Checkpoint {
    pub fn save(&self, path: &Path) -> Result<()> {
        let bytes =
            serde_json::to_vec(self).map_err(|e| Error::invalid(format!("checkpoint: {e}")))?;
        crate::io::write_atomic(path, &bytes)
    }

    pub fn load(path: &Path) -> Result<Checkpoint> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let c: Checkpoint = serde_json::from_slice(&bytes).map_err(|e| {
            let at = crate::nn::json_path::describe(&bytes, &e);
            Error::parse(path.display(), e.line(), format!("not a checkpoint: {at}"))
        })?;
        if c.format != CHECKPOINT_FORMAT || c.version != CHECKPOINT_VERSION {
            return Err(Error::invalid(format!(
                "{}: checkpoint format {} version {}, expected {CHECKPOINT_FORMAT} version {CHECKPOINT_VERSION}",
                path.display(),
                c.format,
                c.version
            )));
        }
        Ok(c)
    }
}
