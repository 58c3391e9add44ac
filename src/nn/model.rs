//! Versioned, self-describing policy files: format name and version, architecture and
//! dimensions, action table, the training config, and the parameters.
//!
//! A `.json` path gets one JSON document (fine for small models). Any other path gets the
//! compact binary form: the magic line `AGGREVATED-POLICY\n`, the header length as u64 LE,
//! the JSON header (everything but the parameters), then the parameters as f32 LE. Writes go
//! to a temporary file in the same directory that is then renamed over the target.
//!
//! Version 2 adds `"sha256": {"header": .., "parameters": ..}` to the header: the SHA-256 of
//! the header's compact JSON without it, and of the parameters as f32 LE, checked at load so a
//! corrupt file names its corrupt part. Version 1 (no checksums) still loads.
//!
//! The top of the neural core: a model file rebuilds its policy from the [`Architecture`]
//! (defined in [`super::architecture`], re-exported here), so [`Architecture::build`], which
//! needs every policy, is here too.

use std::path::Path;

use serde::{Deserialize, Serialize};

pub use super::architecture::Architecture;
use super::json_path;
use super::policy::Policy;
use super::real::Real;
use super::recurrent_policy::Cell;
use crate::checksum::{sha256_hex, verify};
use crate::{Error, Result};

pub const MODEL_FORMAT: &str = "aggrevated-policy";
pub const MODEL_VERSION: u32 = 2;
/// The oldest version read: 1, the same without checksums.
const OLDEST_VERSION: u32 = 1;
const MAGIC: &[u8] = b"AGGREVATED-POLICY\n";

// Here rather than with the type (in `architecture.rs`, below the `Policy` trait): building
// needs every policy, and the model files are the layer above them all.
impl Architecture {
    /// Validates the dimensions and builds the policy.
    pub fn build<F: Real>(&self) -> Result<Box<dyn Policy<F>>> {
        Ok(match self {
            Architecture::Mlp(c) => Box::new(c.build()?),
            Architecture::Lstm(c) => Box::new(c.build(Cell::Lstm)?),
            Architecture::Gru(c) => Box::new(c.build(Cell::Gru)?),
            Architecture::Seq2Seq(c) => Box::new(c.build()?),
            Architecture::Mixture(c) => Box::new(c.build::<F>()?),
        })
    }
}

/// Everything in a model file except the parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelHeader {
    pub format: String,
    pub version: u32,
    pub architecture: Architecture,
    pub num_params: usize,
    /// The task the policy was trained for (e.g. "parse-crohme", "cartpole").
    pub task: String,
    /// Names of the discrete actions (or of the continuous action dimensions).
    pub actions: Vec<String>,
    /// The config that produced the model (free-form, owned by the learner).
    pub training: serde_json::Value,
}

/// A trained policy as stored on disk.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    pub header: ModelHeader,
    pub params: Vec<f32>,
}

#[derive(Deserialize)]
struct JsonModel {
    #[serde(flatten)]
    header: ModelHeader,
    params: Vec<f32>,
}

/// The checksums a version-2 file stores beside its header.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Checksums {
    header: String,
    parameters: String,
}

impl Checksums {
    fn of(header: &ModelHeader, params: &[f32]) -> Result<Checksums> {
        let head = serde_json::to_vec(header)
            .map_err(|e| Error::invalid(format!("cannot encode model: {e}")))?;
        let bytes: Vec<u8> = params.iter().flat_map(|v| v.to_le_bytes()).collect();
        Ok(Checksums {
            header: sha256_hex(&[&head]),
            parameters: sha256_hex(&[&bytes]),
        })
    }
}

/// A header as written: with its checksums.
#[derive(Serialize)]
struct StoredHeader<'a> {
    #[serde(flatten)]
    header: &'a ModelHeader,
    sha256: &'a Checksums,
}

#[derive(Serialize)]
struct StoredJson<'a> {
    #[serde(flatten)]
    header: &'a ModelHeader,
    params: &'a [f32],
    sha256: &'a Checksums,
}

/// Whether `bytes` are a model file's (either form), by its magic line or its JSON `format`:
/// how a file named where another kind of file may go (`train --expert`) is told apart.
pub fn is_model_file(bytes: &[u8]) -> bool {
    #[derive(Deserialize)]
    struct Format {
        format: String,
    }
    bytes.starts_with(MAGIC)
        || serde_json::from_slice::<Format>(bytes).is_ok_and(|f| f.format == MODEL_FORMAT)
}

impl Model {
    /// Packs a policy's parameters with its architecture, task, action table and training
    /// config.
    pub fn new(
        policy: &dyn Policy<f32>,
        params: Vec<f32>,
        task: &str,
        actions: Vec<String>,
        training: serde_json::Value,
    ) -> Result<Self> {
        let m = Model {
            header: ModelHeader {
                format: MODEL_FORMAT.into(),
                version: MODEL_VERSION,
                architecture: policy.architecture(),
                num_params: policy.num_params(),
                task: task.into(),
                actions,
                training,
            },
            params,
        };
        m.validate()?;
        Ok(m)
    }

    /// Rebuilds the policy, checking that dimensions and parameter count agree.
    pub fn policy(&self) -> Result<Box<dyn Policy<f32>>> {
        // Each message names the part of the file at fault (the header's field, or the
        // parameters), which `load` prefixes with the file.
        let p = self
            .header
            .architecture
            .build::<f32>()
            .map_err(|e| Error::invalid(format!("header: architecture: {e}")))?;
        if self.params.len() != p.num_params() {
            return Err(Error::invalid(format!(
                "parameters: {} values, the architecture has {}",
                self.params.len(),
                p.num_params()
            )));
        }
        if self.header.num_params != p.num_params() {
            return Err(Error::invalid(format!(
                "header: num_params: {} parameters, the architecture has {}",
                self.header.num_params,
                p.num_params()
            )));
        }
        Ok(p)
    }

    /// Error unless the policy reads `obs_dim`-wide observations and has `actions` outputs.
    pub fn check_dims(&self, obs_dim: usize, actions: usize) -> Result<()> {
        let p = self.policy()?;
        let out = p.head().config.out_dim();
        if p.obs_dim() != obs_dim || out != actions {
            return Err(Error::invalid(format!(
                "model reads {}-wide observations with {out} actions, the task has {obs_dim} and {actions}",
                p.obs_dim()
            )));
        }
        Ok(())
    }

    fn validate(&self) -> Result<()> {
        let h = &self.header;
        if h.format != MODEL_FORMAT {
            return Err(Error::invalid(format!(
                "header: format: not a policy file (format {:?})",
                h.format
            )));
        }
        if !(OLDEST_VERSION..=MODEL_VERSION).contains(&h.version) {
            return Err(Error::invalid(format!(
                "header: version: policy file version {} is not supported (this build reads versions {OLDEST_VERSION} to {MODEL_VERSION})",
                h.version
            )));
        }
        let p = self.policy()?;
        let out = p.head().config.out_dim();
        if !h.actions.is_empty() && h.actions.len() != out {
            return Err(Error::invalid(format!(
                "header: actions: action table has {} names for {out} actions",
                h.actions.len()
            )));
        }
        if let Some(i) = self.params.iter().position(|v| !v.is_finite()) {
            let layout = p.layout().blocks();
            let block = layout
                .iter()
                .find(|b| (b.offset..b.offset + b.len()).contains(&i));
            let name = block.map_or("?", |b| b.name.as_str());
            return Err(Error::invalid(format!(
                "parameter {i} (block {name}) is not finite"
            )));
        }
        Ok(())
    }

    /// Writes atomically (temporary file, then rename); `.json` paths get JSON.
    pub fn save(&self, path: &Path) -> Result<()> {
        self.validate()?;
        // A model loaded from a version-1 file is written as the current version.
        let mut header = self.header.clone();
        header.version = MODEL_VERSION;
        let sums = Checksums::of(&header, &self.params)?;
        let bytes = if is_json(path) {
            serde_json::to_vec(&StoredJson {
                header: &header,
                params: &self.params,
                sha256: &sums,
            })
            .map_err(|e| Error::invalid(format!("{}: cannot encode model: {e}", path.display())))?
        } else {
            let head = serde_json::to_vec(&StoredHeader {
                header: &header,
                sha256: &sums,
            })
            .map_err(|e| Error::invalid(format!("{}: cannot encode model: {e}", path.display())))?;
            let mut b = Vec::with_capacity(MAGIC.len() + 8 + head.len() + 4 * self.params.len());
            b.extend_from_slice(MAGIC);
            b.extend_from_slice(&(head.len() as u64).to_le_bytes());
            b.extend_from_slice(&head);
            for v in &self.params {
                b.extend_from_slice(&v.to_le_bytes());
            }
            b
        };
        crate::io::write_atomic(path, &bytes)
    }

    /// Reads and validates a model file (either form).
    pub fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
        let bad = |msg: String| Error::invalid(format!("{}: {msg}", path.display()));
        // The binary form's parameters come with its header's bytes, read again below.
        type Binary<'a> = Option<(Vec<f32>, &'a [u8])>;
        let (header_json, params): (serde_json::Value, Binary) = if bytes.starts_with(MAGIC) {
            let rest = &bytes[MAGIC.len()..];
            if rest.len() < 8 {
                return Err(bad("truncated policy file".into()));
            }
            let n = u64::from_le_bytes(rest[..8].try_into().expect("8 bytes")) as usize;
            let rest = &rest[8..];
            if rest.len() < n {
                return Err(bad("header: truncated policy header".into()));
            }
            let head = &rest[..n];
            let v = serde_json::from_slice(head)
                .map_err(|e| bad(format!("header: {}", json_path::describe(head, &e))))?;
            let body = &rest[n..];
            let p = crate::io::f32s_from_le_bytes(body)
                .ok_or_else(|| bad("parameters: not a whole number of f32".into()))?;
            (v, Some((p, head)))
        } else {
            let v = serde_json::from_slice(&bytes)
                .map_err(|e| bad(format!("not a policy file: {e}")))?;
            (v, None)
        };
        // Check format and version before the rest, so an old or foreign file gets that message.
        let format = header_json
            .get("format")
            .and_then(|v| v.as_str())
            .unwrap_or("");
        if format != MODEL_FORMAT {
            return Err(bad(format!(
                "header: format: not a policy file (format {format:?})"
            )));
        }
        let version = header_json.get("version").and_then(|v| v.as_u64());
        if !version.is_some_and(|v| (OLDEST_VERSION as u64..=MODEL_VERSION as u64).contains(&v)) {
            return Err(bad(format!(
                "header: version: policy file version {} is not supported (this build reads versions {OLDEST_VERSION} to {MODEL_VERSION})",
                version.map(|v| v.to_string()).unwrap_or_else(|| "?".into())
            )));
        }
        let stored: Option<Checksums> = match header_json.get("sha256") {
            Some(v) => Some(
                serde_json::from_value(v.clone())
                    .map_err(|e| bad(format!("header: sha256: {e}")))?,
            ),
            None if version == Some(1) => None,
            None => {
                return Err(bad(
                    "header: sha256: no sha256 checksums (version 2 has them)".into(),
                ))
            }
        };
        // Read from the text, not the value, so that an error has a position to name the JSON
        // path of (`header: architecture.hidden: ...`).
        let model = match params {
            Some((p, head)) => Model {
                header: serde_json::from_slice(head)
                    .map_err(|e| bad(format!("header: {}", json_path::describe(head, &e))))?,
                params: p,
            },
            None => {
                let j: JsonModel = serde_json::from_slice(&bytes)
                    .map_err(|e| bad(json_path::describe(&bytes, &e)))?;
                Model {
                    header: j.header,
                    params: j.params,
                }
            }
        };
        // Before validation: a corrupt file is named as corrupt, not by what its bits now say.
        if let Some(stored) = stored {
            let got = Checksums::of(&model.header, &model.params)?;
            verify(path, Some("header"), &stored.header, &got.header)?;
            verify(
                path,
                Some("parameters"),
                &stored.parameters,
                &got.parameters,
            )?;
        }
        model.validate().map_err(|e| bad(e.to_string()))?;
        Ok(model)
    }
}

fn is_json(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
}
