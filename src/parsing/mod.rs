//! Dependency parsing as an application of the imitation core: trees and their CoNLL-U
//! files, attachment scores, the arc-eager system with its static and exact dynamic oracles,
//! and the parsing task (what the learner observes, the oracle as the expert).

pub mod arc_eager;
pub mod augment;
pub mod check;
pub mod config;
pub mod conllu;
pub mod eval;
pub mod features;
pub mod instance;
pub mod oracle;
pub mod task;
pub mod tree;

pub use arc_eager::{ArcEager, Config, Guide, Kind, Label, Legal, Transition};
pub use augment::{AppearanceResample, GeometryJitter, WordDropout};
pub use config::ParsingConfig;
pub use features::{FeatureOverrides, FeatureSet};
pub use instance::{ParseInstance, GEOMETRY_DIM};
pub use oracle::{ActionCosts, DynamicOracle, StaticOracle};
pub use task::{ParseState, ParsingTask};

use crate::error::Result;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// Uniformly random legal transitions (labels uniform too): the "random" baseline, and the
/// explorer of the oracle tests.
#[derive(Debug)]
pub struct RandomGuide {
    rng: StdRng,
}

impl RandomGuide {
    pub fn new(seed: u64) -> RandomGuide {
        RandomGuide {
            rng: StdRng::seed_from_u64(seed),
        }
    }
}

impl Guide for RandomGuide {
    fn choose(&mut self, system: &ArcEager, c: &Config) -> Result<Transition> {
        let legal = system.legal(c);
        let kinds: Vec<Kind> = [Kind::Shift, Kind::Reduce, Kind::LeftArc, Kind::RightArc]
            .into_iter()
            .filter(|&k| legal.allows(k))
            .collect();
        if kinds.is_empty() {
            return Err(crate::Error::invalid(
                "no legal transition: the configuration is terminal",
            ));
        }
        let label = self.rng.random_range(0..system.num_labels()) as Label;
        Ok(match kinds[self.rng.random_range(0..kinds.len())] {
            Kind::Shift => Transition::Shift,
            Kind::Reduce => Transition::Reduce,
            Kind::LeftArc => Transition::LeftArc(label),
            Kind::RightArc => Transition::RightArc(label),
        })
    }
}
