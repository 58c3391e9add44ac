//! Checkpoints: everything a run needs to continue exactly where it stopped, written
//! atomically, with the SHA-256 of their contents (`sha256`: of the compact JSON without it),
//! checked at load.

use super::config::TrainConfig;
use super::log::IterationRecord;
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format of checkpoint files.
pub const CHECKPOINT_FORMAT: &str = "aggrevated-checkpoint";
/// 2: the config with its `[algo]` section. 3: no wall-clock seconds (they went to the
/// timings file), so that a checkpoint is the same bytes for the same run; a checksum.
pub const CHECKPOINT_VERSION: u32 = 3;
/// The oldest version still read: 2 differs by its `seconds` and has no checksum.
const OLDEST_VERSION: u32 = 2;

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
    /// What the policy's inputs mean, as the run's task describes them (a parser: its
    /// dataset's classes); a resume on inputs described otherwise is refused.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inputs: Option<serde_json::Value>,
    /// A version-2 checkpoint's run time, the resumed run's start when there is no timings
    /// file; never written.
    #[serde(default, rename = "seconds", skip_serializing)]
    pub legacy_seconds: Option<f64>,
}

/// A checkpoint as written: with the checksum of the rest.
#[derive(Serialize)]
struct Stored<'a> {
    #[serde(flatten)]
    checkpoint: &'a Checkpoint,
    sha256: String,
}

/// The checksum field of a checkpoint file (none before version 3).
#[derive(Deserialize)]
struct StoredSum {
    sha256: Option<String>,
}

/// Where two JSON values first differ, as `path: A against B` (`None` when equal).
pub fn first_difference(a: &serde_json::Value, b: &serde_json::Value) -> Option<String> {
    use serde_json::Value;
    fn walk(a: &Value, b: &Value, path: &str) -> Option<String> {
        match (a, b) {
            _ if a == b => None,
            (Value::Object(x), Value::Object(y)) => {
                x.keys()
                    .chain(y.keys())
                    .find_map(|k| match (x.get(k), y.get(k)) {
                        (Some(p), Some(q)) => walk(p, q, &format!("{path}.{k}")),
                        (p, q) => Some(format!("{path}.{k}: {p:?} against {q:?}")),
                    })
            }
            (Value::Array(x), Value::Array(y)) => x
                .iter()
                .zip(y)
                .enumerate()
                .find_map(|(i, (p, q))| walk(p, q, &format!("{path}[{i}]")))
                .or_else(|| Some(format!("{path}: {} entries against {}", x.len(), y.len()))),
            _ => Some(format!("{path}: {a} against {b}")),
        }
    }
    walk(a, b, "").map(|s| s.trim_start_matches('.').to_string())
}

impl Checkpoint {
    /// The SHA-256 of the checkpoint's compact JSON (what a file holds beside `sha256`).
    fn checksum(&self) -> Result<String> {
        let bytes =
            serde_json::to_vec(self).map_err(|e| Error::invalid(format!("checkpoint: {e}")))?;
        Ok(crate::checksum::sha256_hex(&[&bytes]))
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let stored = Stored {
            checkpoint: self,
            sha256: self.checksum()?,
        };
        let bytes =
            serde_json::to_vec(&stored).map_err(|e| Error::invalid(format!("checkpoint: {e}")))?;
        crate::io::write_atomic(path, &bytes)
    }

    pub fn load(path: &Path) -> Result<Checkpoint> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let not_one = |e: serde_json::Error| {
            let at = crate::nn::json_path::describe(&bytes, &e);
            Error::parse(path.display(), e.line(), format!("not a checkpoint: {at}"))
        };
        let c: Checkpoint = serde_json::from_slice(&bytes).map_err(not_one)?;
        let sum: StoredSum = serde_json::from_slice(&bytes).map_err(not_one)?;
        if c.format != CHECKPOINT_FORMAT
            || !(OLDEST_VERSION..=CHECKPOINT_VERSION).contains(&c.version)
        {
            return Err(Error::invalid(format!(
                "{}: checkpoint format {} version {}, expected {CHECKPOINT_FORMAT} version {OLDEST_VERSION} to {CHECKPOINT_VERSION}",
                path.display(),
                c.format,
                c.version
            )));
        }
        match sum.sha256 {
            Some(expected) => crate::checksum::verify(path, None, &expected, &c.checksum()?)?,
            None if c.version == OLDEST_VERSION => {}
            None => {
                return Err(Error::invalid(format!(
                    "{}: no sha256 checksum (version {} has one)",
                    path.display(),
                    c.version
                )))
            }
        }
        Ok(c)
    }
}
