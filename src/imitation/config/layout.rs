//! A run's whole config as files lay it out: the training keys at the top and each
//! application's sections (`parsing`, `recognizer`, `words`) beside them.

use super::TrainConfig;
use crate::error::{Error, Result};

/// One application section: its key and its value.
pub type Section<'a> = (&'a str, &'a dyn erased::Section);

/// Object-safe serialisation of a section to both layouts.
pub mod erased {
    pub trait Section {
        fn json(&self) -> Result<serde_json::Value, String>;
        fn toml(&self) -> Result<toml::Value, String>;
    }

    impl<T: serde::Serialize> Section for T {
        fn json(&self) -> Result<serde_json::Value, String> {
            serde_json::to_value(self).map_err(|e| e.to_string())
        }
        fn toml(&self) -> Result<toml::Value, String> {
            toml::Value::try_from(self).map_err(|e| e.to_string())
        }
    }
}

fn err(e: impl std::fmt::Display) -> Error {
    Error::invalid(format!("config: {e}"))
}

/// The config as JSON: `train`'s keys with `sections` inserted.
pub fn to_json(train: &TrainConfig, sections: &[Section<'_>]) -> Result<serde_json::Value> {
    let mut v = serde_json::to_value(train).map_err(err)?;
    let map = v.as_object_mut().ok_or_else(|| err("not an object"))?;
    for (key, s) in sections {
        map.insert(key.to_string(), s.json().map_err(err)?);
    }
    Ok(v)
}

/// The config as a TOML file that reads back as itself (`train --print-config`).
pub fn to_toml(train: &TrainConfig, sections: &[Section<'_>]) -> Result<String> {
    let mut t = toml::Table::try_from(train).map_err(err)?;
    for (key, s) in sections {
        t.insert(key.to_string(), s.toml().map_err(err)?);
    }
    toml::to_string(&t).map_err(err)
}
