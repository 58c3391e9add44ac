//! The config's `[parsing]` section: changes to the feature set `--features` picks, and the
//! perturbations of training episodes (beyond the paper; evaluation reads the data as it is).

use super::augment::GeometryJitter;
use super::features::{FeatureOverrides, FeatureSet};
use crate::error::Result;
use crate::imitation::KeyError;
use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParsingConfig {
    /// `[parsing.features]`: other item counts, the transition taken last, a labelled parser.
    #[serde(skip_serializing_if = "FeatureOverrides::is_empty")]
    pub features: FeatureOverrides,
    /// Each training episode reads its sentence's geometry perturbed by this scale
    /// ([`GeometryJitter`]), as another writer might have laid it out. 0: none.
    #[serde(skip_serializing_if = "is_zero")]
    pub geometry_jitter: f64,
    /// Each training episode reads each symbol's appearance, with this probability, from a
    /// training symbol of the same gold class ([`super::augment::AppearanceResample`]): the
    /// parser otherwise sees the same appearance of a sentence in every episode, and fits it.
    /// 0: none.
    #[serde(skip_serializing_if = "is_zero")]
    pub appearance_resample: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl ParsingConfig {
    pub fn validate(&self) -> Result<()> {
        self.checked().map_err(KeyError::unplaced)
    }

    /// [`Self::validate`], its error by key (`parsing.geometry_jitter`), to be placed where the
    /// key was given.
    pub fn checked(&self) -> std::result::Result<(), KeyError> {
        let bad = |key: &str, m: String| Err(KeyError::new(format!("parsing.{key}"), m));
        let f = self.features;
        for (name, n) in [("stack", f.stack), ("buffer", f.buffer), ("arcs", f.arcs)] {
            if let Some(n) = n.filter(|&n| n > FeatureOverrides::MAX_ITEMS) {
                let m = format!(
                    "features.{name} must be at most {}, got {n}",
                    FeatureOverrides::MAX_ITEMS
                );
                return bad(&format!("features.{name}"), m);
            }
        }
        if !(self.geometry_jitter.is_finite() && self.geometry_jitter >= 0.0) {
            let m = format!(
                "geometry_jitter must be finite and >= 0, got {}",
                self.geometry_jitter
            );
            return bad("geometry_jitter", m);
        }
        if !(0.0..=1.0).contains(&self.appearance_resample) {
            let m = format!(
                "appearance_resample must be a probability in [0, 1], got {}",
                self.appearance_resample
            );
            return bad("appearance_resample", m);
        }
        Ok(())
    }

    /// `set` with the section's feature changes.
    pub fn feature_set(&self, set: FeatureSet) -> FeatureSet {
        self.features.apply(set)
    }

    /// The geometry jitter of training episodes, if any.
    pub fn jitter(&self) -> Option<GeometryJitter> {
        (self.geometry_jitter > 0.0).then_some(GeometryJitter {
            scale: self.geometry_jitter as f32,
        })
    }
}
