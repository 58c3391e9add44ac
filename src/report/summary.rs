//! Reading the one-line JSON summary that `train --json` prints (saved by the script).

use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::Path;

/// The summary of a run: the policy chosen on validation and its scores.
#[derive(Clone, Debug, PartialEq)]
pub struct Summary {
    pub algo: String,
    pub policy: String,
    pub iterations: usize,
    pub best_iteration: usize,
    pub train: f64,
    pub validation: f64,
    pub test: f64,
    pub seconds: f64,
    /// The parser's inputs as run names spell them (`geometry+posterior`), when recorded.
    pub inputs: Option<String>,
    /// The run's whole config, when recorded ([`super::settings`]).
    pub config: Option<serde_json::Value>,
}

#[derive(Deserialize)]
struct Raw {
    algo: String,
    policy: String,
    iterations: usize,
    best_iteration: usize,
    uas: RawUas,
    seconds: f64,
    #[serde(default)]
    inputs: Option<String>,
    #[serde(default)]
    config: Option<serde_json::Value>,
}

// serde_json writes a NaN score as null: accept the null here, reject it below with a message.
#[derive(Deserialize)]
struct RawUas {
    train: Option<f64>,
    validation: Option<f64>,
    test: Option<f64>,
}

pub fn read_summary(path: &Path) -> Result<Summary> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    parse_summary(&path.display().to_string(), &text)
}

/// [`read_summary`] on text already read; `file` is the name errors carry.
pub fn parse_summary(file: &str, text: &str) -> Result<Summary> {
    let raw: Raw = serde_json::from_str(text).map_err(|e| {
        Error::parse(
            file,
            e.line().max(1),
            format!("not a `train --json` summary: {e}"),
        )
    })?;
    let score = |name: &str, v: Option<f64>| match v {
        Some(v) if (0.0..=1.0).contains(&v) => Ok(v),
        Some(v) => Err(Error::parse(
            file,
            1,
            format!("uas.{name} {v} is not in [0, 1]"),
        )),
        None => Err(Error::parse(file, 1, format!("uas.{name} is null"))),
    };
    if !(raw.seconds.is_finite() && raw.seconds >= 0.0) {
        return Err(Error::parse(
            file,
            1,
            format!("seconds {} is not a time", raw.seconds),
        ));
    }
    Ok(Summary {
        train: score("train", raw.uas.train)?,
        validation: score("validation", raw.uas.validation)?,
        test: score("test", raw.uas.test)?,
        algo: raw.algo,
        policy: raw.policy,
        iterations: raw.iterations,
        best_iteration: raw.best_iteration,
        seconds: raw.seconds,
        inputs: raw.inputs,
        config: raw.config,
    })
}
