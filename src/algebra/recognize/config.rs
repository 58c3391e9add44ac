//! The recognizer's hyperparameters ([`RecognizerConfig`], read from a run's TOML) and how its
//! posteriors are tempered ([`Temperature`]), with their checks.

use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::imitation::KeyError;

/// Hyperparameters of [`SymbolClassifier::fit`](super::SymbolClassifier::fit), validated there.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecognizerConfig {
    pub hidden: Vec<usize>,
    pub epochs: usize,
    pub batch: usize,
    pub lr: f64,
    /// Decoupled weight decay per step, times `lr`.
    pub weight_decay: f64,
    /// Writer folds for the out-of-fold posteriors of the training split.
    pub folds: usize,
    /// Networks fitted from different seeds whose posteriors are averaged (bagging by seed):
    /// the parser's UAS moves between two recognizers of one configuration that differ only in
    /// their seed.
    pub members: usize,
    /// Read the online pen features beside HoG (the dataset must have them). Off by default:
    /// they make the recognizer more accurate, but of the parsers built on its posteriors
    /// bilstm lost on the validation split and seq2seq gained under writer cross-validation on
    /// two seeds of three (docs/results.md): a candidate default, not yet tried in the table.
    pub ink: bool,
    /// A prepared dataset whose symbols join the training data: every symbol of a class the
    /// parser's dataset knows, in an expression that dataset does not hold, by a writer whose
    /// own expressions there the fit trains on (or who wrote none there). So no fit sees a
    /// writer it is scored or out-of-fold on. Rendering, HoG and online features must match.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub extra_data: Option<String>,
    /// Posteriors the parser reads are p^(1/T), renormalised: T > 1 softens a recognizer that
    /// puts all its mass on one class, right or wrong, so that the parser can tell a confident
    /// posterior from an unsure one. A number, or `"auto"`: the T that fits the training
    /// split's out-of-fold posteriors best ([`fit_temperature`](super::fit_temperature)). The
    /// fit does not depend on it (caches are shared). "auto" is the default, as it raised the
    /// parsers' UAS under writer cross-validation (docs/results.md); `temperature = 1` reads
    /// the posteriors as they are.
    #[serde(skip_serializing_if = "Temperature::is_default")]
    pub temperature: Temperature,
    /// Read the symbol's neighbours' geometry beside its own
    /// ([`context_rows`](super::context_rows)).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub context: bool,
    /// A second stage that reads each symbol's class again from the posteriors of the symbol
    /// and its neighbours ([`NeighbourStage`](super::NeighbourStage)), fitted on the training
    /// split's out-of-fold posteriors (`folds` more first-stage fits).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub neighbours: bool,
    /// A convolutional network over each symbol's raster, its features joined with the rows
    /// above (HoG, box shape, pen features) before the `hidden` layers; `None`: the MLP alone.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub conv: Option<ConvSettings>,
}

/// The convolutional recognizer's blocks (`[recognizer.conv]`): conv, ReLU, 2x2 max pool each.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ConvSettings {
    /// Output channels of each block; each block halves the raster.
    pub channels: Vec<usize>,
    /// Odd kernel side.
    pub kernel: usize,
    /// Strength of the seeded affine distortion of each training raster (0: none; 1: up to
    /// 0.15 rad rotation, 12% scale, 0.15 shear, 1.5 px shift).
    pub augment: f64,
    /// Output channels of each block of a 1-D convolutional encoder of the resampled pen path
    /// (conv along the path, ReLU, max pool by 2), joined with the raster's features; empty:
    /// none. Needs `ink = true`.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub pen: Vec<usize>,
    /// Odd kernel length of the pen encoder, in path points.
    pub pen_kernel: usize,
}

impl Default for ConvSettings {
    fn default() -> Self {
        ConvSettings {
            channels: vec![16, 32, 64],
            kernel: 3,
            augment: 1.0,
            pen: Vec::new(),
            pen_kernel: 5,
        }
    }
}

/// How the posteriors a parser reads are tempered (see [`temper`](super::temper)).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum Temperature {
    /// This T; 1 leaves the posteriors as they are.
    Fixed(f64),
    /// The T of least negative log-likelihood on the training split's out-of-fold posteriors:
    /// the best T differs between recognizers (with `ink` and `extra_data` it is higher than
    /// without), and these posteriors are the held-out ones the parser trains on.
    #[default]
    Auto,
}

impl Temperature {
    /// The posteriors as the recognizer gives them (the default before "auto").
    pub const UNTEMPERED: Temperature = Temperature::Fixed(1.0);

    fn is_default(&self) -> bool {
        *self == Temperature::default()
    }
}

impl Serialize for Temperature {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Temperature::Fixed(t) => s.serialize_f64(*t),
            Temperature::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Temperature {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f64),
            Name(String),
        }
        match Raw::deserialize(d)? {
            Raw::Number(t) => Ok(Temperature::Fixed(t)),
            Raw::Name(n) if n == "auto" => Ok(Temperature::Auto),
            Raw::Name(n) => Err(serde::de::Error::custom(format!(
                "temperature is a number or \"auto\", got \"{n}\""
            ))),
        }
    }
}

impl Default for RecognizerConfig {
    fn default() -> Self {
        RecognizerConfig {
            hidden: vec![512],
            epochs: 60,
            batch: 64,
            lr: 1e-3,
            weight_decay: 1e-2,
            folds: 5,
            members: 1,
            ink: false,
            extra_data: None,
            temperature: Temperature::default(),
            conv: None,
            context: false,
            neighbours: false,
        }
    }
}

impl RecognizerConfig {
    /// The settings a fit depends on: all but the temperature, which applies after it. Cache
    /// keys hash these, so fits that differ only in temperature share one cache.
    pub fn fit_settings(&self) -> RecognizerConfig {
        RecognizerConfig {
            temperature: Temperature::default(),
            ..self.clone()
        }
    }

    pub fn validate(&self) -> Result<()> {
        self.checked().map_err(KeyError::unplaced)
    }

    /// [`Self::validate`], its error by key (`recognizer.members`), to be placed where the key
    /// was given.
    pub fn checked(&self) -> std::result::Result<(), KeyError> {
        // The key names the section: the message says only what is wrong with it (it read
        // `config: recognizer: recognizer: ...` when both said so).
        let bad =
            |key: &'static str| move |m: String| KeyError::new(format!("recognizer.{key}"), m);
        let fail = |key: &'static str, m: String| Err(bad(key)(m));
        if self.hidden.contains(&0) {
            return fail("hidden", "hidden layer widths must be positive".into());
        }
        use crate::imitation::config::{check_size, check_widths, MAX_WIDTH, WIDTH_WHY};
        check_widths("hidden", &self.hidden).map_err(bad("hidden"))?;
        check_size("members", self.members, 1000, "a network each").map_err(bad("members"))?;
        check_size("folds", self.folds, 1000, "a network each").map_err(bad("folds"))?;
        check_size("batch", self.batch, 1 << 20, "a batch is held in memory")
            .map_err(bad("batch"))?;
        if self.epochs == 0 || self.batch == 0 {
            let key = if self.epochs == 0 { "epochs" } else { "batch" };
            return fail(key, "epochs and batch must be positive".into());
        }
        if !(self.lr.is_finite() && self.lr > 0.0) {
            return fail("lr", format!("lr must be finite and > 0, got {}", self.lr));
        }
        if !(self.weight_decay.is_finite() && self.weight_decay >= 0.0) {
            let m = format!(
                "weight_decay must be finite and >= 0, got {}",
                self.weight_decay
            );
            return fail("weight_decay", m);
        }
        if self.members == 0 {
            return fail("members", "members must be at least 1".into());
        }
        if let Temperature::Fixed(t) = self.temperature {
            if !(t.is_finite() && t > 0.0) {
                let m = format!("temperature must be finite and > 0, got {t}");
                return fail("temperature", m);
            }
        }
        if let Some(c) = &self.conv {
            let key = "conv.channels";
            if c.channels.is_empty() || c.channels.len() > 6 {
                let m = format!("1 to 6 blocks, got {}", c.channels.len());
                return fail(key, m);
            }
            for &w in &c.channels {
                if w == 0 {
                    return fail(key, "channels must be positive".into());
                }
                check_size("channels", w, MAX_WIDTH, WIDTH_WHY).map_err(bad(key))?;
            }
            if c.kernel.is_multiple_of(2) || c.kernel > 9 {
                let m = format!("kernel must be odd and at most 9, got {}", c.kernel);
                return fail("conv.kernel", m);
            }
            if !(c.augment.is_finite() && (0.0..=4.0).contains(&c.augment)) {
                let m = format!("augment must be in 0..=4, got {}", c.augment);
                return fail("conv.augment", m);
            }
            let key = "conv.pen";
            if c.pen.len() > 4 || c.pen.contains(&0) {
                let m = format!("0 to 4 positive widths, got {:?}", c.pen);
                return fail(key, m);
            }
            for &w in &c.pen {
                check_size("pen", w, MAX_WIDTH, WIDTH_WHY).map_err(bad(key))?;
            }
            if !c.pen.is_empty() && !self.ink {
                return fail(
                    key,
                    "the pen encoder reads the online features: set ink = true".into(),
                );
            }
            if c.pen_kernel.is_multiple_of(2) || c.pen_kernel > 9 {
                let m = format!("pen_kernel must be odd and at most 9, got {}", c.pen_kernel);
                return fail("conv.pen_kernel", m);
            }
        }
        if self.folds < 2 {
            return fail(
                "folds",
                format!("folds must be at least 2, got {}", self.folds),
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temperature_reads_a_number_or_auto() {
        let read = |text: &str| toml::from_str::<RecognizerConfig>(text);
        assert_eq!(
            read("temperature = 2.5").unwrap().temperature,
            Temperature::Fixed(2.5)
        );
        assert_eq!(
            read("temperature = 3").unwrap().temperature,
            Temperature::Fixed(3.0)
        );
        assert_eq!(
            read("temperature = \"auto\"").unwrap().temperature,
            Temperature::Auto
        );
        let err = read("temperature = \"hot\"").unwrap_err().to_string();
        assert!(err.contains("a number or \"auto\""), "{err}");
        let auto = RecognizerConfig {
            temperature: Temperature::Auto,
            ..RecognizerConfig::default()
        };
        let json = serde_json::to_string(&auto).unwrap();
        assert_eq!(
            serde_json::from_str::<RecognizerConfig>(&json).unwrap(),
            auto
        );
        assert!(auto.validate().is_ok());
        assert_eq!(auto.fit_settings(), RecognizerConfig::default());
        // "auto" is the default: a config without the key reads as it, and the default is
        // left out when written, so cache keys of fits made before it are unchanged. A given
        // T, 1 included, is written out and read back, and shares the fit settings.
        assert_eq!(read("epochs = 3").unwrap().temperature, Temperature::Auto);
        let default = serde_json::to_string(&RecognizerConfig::default()).unwrap();
        assert!(!default.contains("temperature"), "{default}");
        for (t, written) in [(2.5, "2.5"), (1.0, "1.0")] {
            let fixed = RecognizerConfig {
                temperature: Temperature::Fixed(t),
                ..RecognizerConfig::default()
            };
            let json = serde_json::to_string(&fixed).unwrap();
            assert!(
                json.contains(&format!("\"temperature\":{written}")),
                "{json}"
            );
            let back: RecognizerConfig = serde_json::from_str(&json).unwrap();
            assert_eq!(back, fixed);
            assert_eq!(fixed.fit_settings(), RecognizerConfig::default());
        }
        assert_eq!(Temperature::UNTEMPERED, Temperature::Fixed(1.0));
    }
}
