//! One parser trained end to end from its config: the recognizer when the appearance needs
//! one, the three tasks, the perturbed training task, the learner.

use super::model::parsing_model;
use super::tasks::parsing_splits;
use super::{Appearance, Features, Recognition};
use crate::algebra::dataset::{Dataset, Split};
use crate::algebra::recognize::RecognizerConfig;
use crate::error::Result;
use crate::imitation::train::{
    train, with_threads, IterationRecord, Splits, TrainOptions, TrainOutcome,
};
use crate::imitation::{Algo, CheckedConfig, ConfigFile, ConfigSource, KeyError, TrainConfig};
use crate::nn::Model;
use crate::parsing::ParsingConfig;

/// A parsing run's whole config: the training config, the parser's `[parsing]` section and
/// the recognizer's `[recognizer]`. In a file and in JSON the training keys sit at the top with
/// the two sections beside them.
#[derive(Clone, Debug, PartialEq)]
pub struct ParserConfig {
    pub train: TrainConfig,
    pub parsing: ParsingConfig,
    pub recognizer: RecognizerConfig,
}

impl Default for ParserConfig {
    fn default() -> Self {
        ParserConfig::for_algo(Algo::Aggrevated)
    }
}

impl ParserConfig {
    /// The defaults with `algo`'s settings.
    pub fn for_algo(algo: Algo) -> ParserConfig {
        ParserConfig {
            train: TrainConfig::for_algo(algo),
            parsing: ParsingConfig::default(),
            recognizer: RecognizerConfig::default(),
        }
    }

    /// Reads a config (see [`ConfigFile::train_config`] for `algo`).
    pub fn from_file(mut file: ConfigFile, algo: Option<Algo>) -> Result<ParserConfig> {
        let parsing = file.take_section("parsing")?;
        let recognizer = file.take_section("recognizer")?;
        let train = file.train_config(algo)?;
        Ok(ParserConfig {
            train,
            parsing,
            recognizer,
        })
    }

    /// Validates every section once, before training; errors name the key at fault.
    pub fn check(self) -> Result<CheckedParserConfig> {
        self.checked().map_err(KeyError::unplaced)
    }

    /// [`Self::check`] for a config read from `source`: errors name where the key was given.
    pub fn check_in(self, source: &ConfigSource) -> Result<CheckedParserConfig> {
        self.checked().map_err(|e| source.place(e))
    }

    fn checked(self) -> std::result::Result<CheckedParserConfig, KeyError> {
        self.parsing.checked()?;
        self.recognizer.checked()?;
        Ok(CheckedParserConfig {
            train: self.train.checked()?,
            parsing: self.parsing,
            recognizer: self.recognizer,
        })
    }

    /// The config as the file lays it out: training keys, `parsing`, `recognizer`.
    pub fn to_json(&self) -> Result<serde_json::Value> {
        crate::imitation::config::layout::to_json(&self.train, &self.sections())
    }

    /// The config as a TOML file that reads back as itself (`train --print-config`).
    pub fn to_toml(&self) -> Result<String> {
        crate::imitation::config::layout::to_toml(&self.train, &self.sections())
    }

    fn sections(&self) -> [crate::imitation::config::layout::Section<'_>; 2] {
        [("parsing", &self.parsing), ("recognizer", &self.recognizer)]
    }

    /// Reads [`Self::to_json`]'s layout back.
    pub fn from_json(mut v: serde_json::Value) -> std::result::Result<ParserConfig, String> {
        let map = v.as_object_mut().ok_or("the config is not an object")?;
        let parsing = map.remove("parsing").unwrap_or_default();
        let recognizer = map.remove("recognizer").unwrap_or_default();
        let section = |v: serde_json::Value| {
            if v.is_null() {
                serde_json::json!({})
            } else {
                v
            }
        };
        Ok(ParserConfig {
            parsing: serde_json::from_value(section(parsing))
                .map_err(|e| format!("parsing: {e}"))?,
            recognizer: serde_json::from_value(section(recognizer))
                .map_err(|e| format!("recognizer: {e}"))?,
            train: serde_json::from_value(v).map_err(|e| e.to_string())?,
        })
    }
}

impl serde::Serialize for ParserConfig {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        self.to_json()
            .map_err(serde::ser::Error::custom)?
            .serialize(s)
    }
}

impl<'de> serde::Deserialize<'de> for ParserConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        ParserConfig::from_json(v).map_err(serde::de::Error::custom)
    }
}

/// A validated [`ParserConfig`].
#[derive(Clone, Debug)]
pub struct CheckedParserConfig {
    pub train: CheckedConfig,
    pub parsing: ParsingConfig,
    pub recognizer: RecognizerConfig,
}

impl CheckedParserConfig {
    pub fn unchecked(&self) -> ParserConfig {
        ParserConfig {
            train: self.train.get().clone(),
            parsing: self.parsing.clone(),
            recognizer: self.recognizer.clone(),
        }
    }
}

/// One parser trained end to end: the recognizer (when the appearance needs one), the three
/// tasks, the learner, all within `threads` threads; `on_record` sees every iteration's record
/// as it is logged.
pub fn train_parser(
    ds: &Dataset,
    cfg: &CheckedParserConfig,
    features: Features,
    appearance: Appearance,
    recognizer_cache: Option<&std::path::Path>,
    options: &TrainOptions,
    on_record: impl FnMut(&IterationRecord) + Send,
) -> Result<(TrainOutcome, Model)> {
    with_threads(cfg.train.threads, move || {
        let c = cfg.train.get();
        let mut set = cfg.parsing.feature_set(features.set(&c.policy));
        if c.algo() == Algo::Random {
            // The random baseline draws uniformly over the unlabelled transitions: labels would
            // only change how often it draws an arc (and it reads no observation).
            set.labels = false;
        }
        let recognition = if appearance.needs_recognizer() {
            Some(Recognition::fit_cached(
                ds,
                &cfg.recognizer,
                c.seed,
                recognizer_cache,
            )?)
        } else {
            None
        };
        let splits = parsing_splits(ds, set, appearance, recognition.as_ref())?;
        let policy = c
            .algo
            .trained_architecture(c.policy.architecture(&splits.train)?, c.iterations)
            .build::<f32>()?;
        crate::imitation::memory::check_training_memory(c, policy.num_params())?;
        let init = policy.init_params(c.seed);
        // Training episodes read the geometry jittered and the appearance resampled; the
        // training UAS reported is of the training data as it is.
        let p = &cfg.parsing;
        let perturbed = if p.geometry_jitter > 0.0 || p.appearance_resample > 0.0 {
            let mut t = splits.train.clone();
            if let Some(jitter) = p.jitter() {
                t = t.with_jitter(jitter)?;
            }
            if p.appearance_resample > 0.0 {
                let classes = ds
                    .split(Split::Train)
                    .map(|e| e.symbols.iter().map(|s| s.class_id).collect())
                    .collect();
                t = t.with_resampled_appearance(p.appearance_resample as f32, classes)?;
            }
            Some(t)
        } else {
            None
        };
        let outcome = train(
            &cfg.train,
            policy.as_ref(),
            init,
            Splits {
                train: perturbed.as_ref().unwrap_or(&splits.train),
                train_scored: &splits.train,
                validation: &splits.validation,
                test: &splits.test,
            },
            options,
            on_record,
        )?;
        let model = parsing_model(
            policy.as_ref(),
            &outcome,
            cfg,
            ds,
            set,
            appearance,
            recognition.as_ref(),
        )?;
        Ok((outcome, model))
    })
}
