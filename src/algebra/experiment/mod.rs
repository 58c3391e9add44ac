//! Parsing experiments on handwritten algebra end to end: a prepared dataset to the three
//! parsing tasks ([`tasks`]), with a symbol recognizer's posteriors as the appearance
//! ([`recognition`]); a run trained from its config ([`training`]) into a self-describing model
//! file ([`model`]), models back to parses, alone or together ([`ensemble`]), of new data end
//! to end ([`parse`]); where the heads of parses go wrong ([`heads`]).

pub mod ensemble;
pub mod heads;
pub mod model;
pub mod parse;
pub mod recognition;
pub mod tasks;
pub mod training;

pub use ensemble::{score_parses, ParsingEnsemble};
pub use heads::{expression_heads, ExpressionHeads, HeadBreakdown, HeadCount, RecognitionHeads};
pub use model::{parsing_model, ParsingModel, ParsingTraining, PARSING_TASK};
pub use recognition::Recognition;
pub use tasks::{
    instance, instances, parsing_splits, split_task, system, with_rasters, ParsingSplits,
};
pub use training::{train_parser, CheckedParserConfig, ParserConfig};

use crate::imitation::policy::PolicyKind;
use crate::parsing::FeatureSet;
use clap::ValueEnum;
use serde::{Deserialize, Serialize};

/// Which observation features a parser reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Features {
    /// The paper's: HoG of the latest stack, buffer and arc items.
    Paper,
    /// Beyond the paper: per-item geometry, relative geometry of s and b, structure, and three
    /// items per structure for every policy.
    Geometry,
    /// Geometry plus the partial tree around the decision: head and outermost dependents of
    /// the stack top, leftmost dependent of the buffer front.
    Tree,
    /// The paper's items (the latest of each for the seq2seq decoder, three for the MLP) with
    /// their geometry and structure, as `geometry` adds them: what the geometry alone adds to
    /// the paper's inputs.
    PaperGeometry,
}

impl Features {
    /// The feature set for a policy. The paper's: three items per structure for reactive
    /// policies, the latest item for the seq2seq decoder (which is to remember the rest). Ours
    /// read three items for every policy: the decoder's memory of past observations does not
    /// tell it what the second stack item is now, and three items parse better
    /// (docs/results.md). The bilstm policy reads the same items, with their positions first.
    pub fn set(self, policy: &PolicyKind) -> FeatureSet {
        let base = match (self, policy) {
            (
                Features::Paper | Features::PaperGeometry,
                PolicyKind::Seq2Seq { .. } | PolicyKind::Bilstm { .. },
            ) => FeatureSet::paper_seq2seq(),
            _ => FeatureSet::paper_mlp(),
        };
        let set = match self {
            Features::Paper => base,
            Features::Geometry | Features::PaperGeometry => base.with_geometry(),
            Features::Tree => base.with_geometry().with_tree(),
        };
        match policy {
            PolicyKind::Bilstm { .. } => set.with_pointers(),
            _ => set,
        }
    }
}

/// What a token's appearance vector is. Orthogonal to [`Features`], which picks the items.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Appearance {
    /// The paper's: the symbol's HoG.
    #[default]
    Hog,
    /// The class posterior of a symbol recognizer trained on the training split.
    Posterior,
    /// HoG followed by the class posterior.
    Both,
    /// One-hot gold class: a diagnostic upper bound (perfect recognition), not a parser: it
    /// reads the labels of the split it parses, and cannot parse raw ink.
    Gold,
}

impl Appearance {
    /// Whether this appearance reads a symbol recognizer's posteriors.
    pub fn needs_recognizer(self) -> bool {
        matches!(self, Appearance::Posterior | Appearance::Both)
    }
}

/// What a run's parser read: the items (`--features`) and each symbol's appearance
/// (`--appearance`). Named `features` in run names, `+appearance` appended unless HoG.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Inputs {
    pub features: Features,
    pub appearance: Appearance,
}

impl From<Features> for Inputs {
    fn from(features: Features) -> Inputs {
        Inputs {
            features,
            appearance: Appearance::Hog,
        }
    }
}

impl Inputs {
    /// The paper's inputs: HoG of the latest items.
    pub const PAPER: Inputs = Inputs {
        features: Features::Paper,
        appearance: Appearance::Hog,
    };

    pub fn name(&self) -> String {
        match self.appearance {
            Appearance::Hog => features_name(self.features).to_string(),
            a => format!(
                "{}+{}",
                features_name(self.features),
                a.to_possible_value()
                    .expect("no skipped variants")
                    .get_name()
            ),
        }
    }

    pub fn parse(s: &str) -> Option<Inputs> {
        let (f, a) = s.split_once('+').unwrap_or((s, "hog"));
        Some(Inputs {
            features: <Features as ValueEnum>::from_str(f, false).ok()?,
            appearance: <Appearance as ValueEnum>::from_str(a, false).ok()?,
        })
    }

    /// Table label, e.g. "HoG + geometry", "posterior + geometry + tree".
    pub fn label(&self) -> String {
        let appearance = match self.appearance {
            Appearance::Hog => "HoG",
            Appearance::Posterior => "recognizer posterior",
            Appearance::Both => "HoG + recognizer posterior",
            Appearance::Gold => "gold class (diagnostic)",
        };
        match self.features {
            Features::Paper if self.appearance == Appearance::Hog => "HoG (paper)".into(),
            Features::Paper => appearance.into(),
            Features::Geometry => format!("{appearance} + geometry"),
            Features::PaperGeometry => format!("{appearance} + geometry, the paper's items"),
            Features::Tree => format!("{appearance} + geometry + tree"),
        }
    }

    /// Row order within an (algorithm, policy): ours first, the paper's inputs last.
    pub fn rank(&self) -> usize {
        let a = match self.appearance {
            Appearance::Posterior => 0,
            Appearance::Both => 1,
            Appearance::Hog => 2,
            Appearance::Gold => 3,
        };
        let f = match self.features {
            Features::Tree => 0,
            Features::Geometry => 1,
            Features::PaperGeometry => 2,
            Features::Paper => 3,
        };
        if *self == Inputs::PAPER {
            100
        } else {
            a * 4 + f
        }
    }
}

pub fn features_name(f: Features) -> &'static str {
    match f {
        Features::Paper => "paper",
        Features::Geometry => "geometry",
        Features::Tree => "tree",
        Features::PaperGeometry => "paper-geometry",
    }
}

#[cfg(test)]
mod tests;
