//! Parsing model files: the best policy of a run with what it was trained on and how, and the
//! model loaded back into a task for new data.

use super::tasks::{recognized, split_task_with, system, with_posteriors};
use super::training::{CheckedParserConfig, ParserConfig};
use super::{Appearance, Recognition};
use crate::algebra::convert::ROOT;
use crate::algebra::dataset::{Dataset, Split};
use crate::algebra::recognize::SymbolClassifier;
use crate::error::{Error, Result};
use crate::imitation::task::prelude::*;
use crate::imitation::train::TrainOutcome;
use crate::nn::{Model, Policy};
use crate::parsing::eval::SplitScores;
use crate::parsing::tree::DepTree;
use crate::parsing::{FeatureSet, ParseInstance, ParsingTask};
use ndarray::Array2;
use serde::{Deserialize, Serialize};

/// The task name in parsing model files.
pub const PARSING_TASK: &str = "arc-eager";

/// What a parsing model file records about its training, beside the architecture.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ParsingTraining {
    pub dataset: String,
    pub features: FeatureSet,
    /// HoG values per symbol in the data (the recognizer's input, with geometry).
    pub appearance_dim: usize,
    #[serde(default)]
    pub appearance: Appearance,
    /// The recognizer behind posterior appearance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub recognizer: Option<SymbolClassifier>,
    pub config: ParserConfig,
    /// The training dataset's classes in its order: what the units of gold-class appearance
    /// mean, matched by name on other data. Absent in model files before session 24.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub classes: Vec<String>,
    pub best_iteration: usize,
    pub uas: SplitScores,
    // No wall-clock seconds (model files before session 24 have them; serde passes over
    // them): the same run writes the same bytes, its times go to `M.timings.csv`.
}

/// The names of a system's actions, as model files list them.
fn action_names(system: &crate::parsing::ArcEager) -> Vec<String> {
    (0..system.num_actions())
        .map(|a| format!("{:?}", system.transition(a).expect("in the table")))
        .collect()
}

/// Packs the best policy of a run into a model file's contents.
pub fn parsing_model(
    policy: &dyn Policy<f32>,
    outcome: &TrainOutcome,
    cfg: &CheckedParserConfig,
    ds: &Dataset,
    features: FeatureSet,
    appearance: Appearance,
    recognition: Option<&Recognition>,
) -> Result<Model> {
    let actions = action_names(&system(features));
    let training = ParsingTraining {
        dataset: ds.meta.name.clone(),
        features,
        appearance_dim: ds.meta.hog_dim,
        appearance,
        recognizer: recognition
            .filter(|_| appearance.needs_recognizer())
            .map(|r| r.classifier.clone()),
        config: cfg.unchecked(),
        classes: ds.meta.classes.clone(),
        best_iteration: outcome.best_iteration,
        uas: SplitScores {
            train: outcome.train,
            validation: outcome.validation,
            test: outcome.test,
        },
    };
    let json = serde_json::to_value(&training).map_err(|e| Error::invalid(e.to_string()))?;
    Model::new(
        policy,
        outcome.best_params.clone(),
        PARSING_TASK,
        actions,
        json,
    )
}

/// A parsing model loaded back: its policy, parameters and feature set.
pub struct ParsingModel {
    pub model: Model,
    pub policy: Box<dyn Policy<f32>>,
    pub training: ParsingTraining,
}

impl ParsingModel {
    pub fn load(path: &std::path::Path) -> Result<ParsingModel> {
        let model = Model::load(path)?;
        if model.header.task != PARSING_TASK {
            return Err(Error::invalid(format!(
                "{}: a model of task '{}', not a parser ({PARSING_TASK})",
                path.display(),
                model.header.task
            )));
        }
        let training: ParsingTraining = serde_json::from_value(model.header.training.clone())
            .map_err(|e| {
                Error::invalid(format!("{}: not a parsing model ({e})", path.display()))
            })?;
        let policy = model.policy()?;
        Ok(ParsingModel {
            model,
            policy,
            training,
        })
    }

    /// The task of `split` of `ds`, built as the model was trained; shapes are checked.
    pub fn task(&self, ds: &Dataset, split: Split) -> Result<ParsingTask> {
        if ds.meta.hog_dim != self.training.appearance_dim {
            return Err(Error::invalid(format!(
                "dataset {} has {} HoG values per symbol, the model was trained on {}",
                ds.meta.name, ds.meta.hog_dim, self.training.appearance_dim
            )));
        }
        let t = &self.training;
        let classes = self.gold_classes(ds)?;
        let task = split_task_with(
            ds,
            split,
            t.features,
            t.appearance,
            t.recognizer.as_ref(),
            None,
            classes,
        )?;
        self.check_actions(&task)?;
        self.model.check_dims(task.obs_dim(), task.num_actions())?;
        if let Some(c) = self.policy.context_dim() {
            if c != task.context_dim() {
                return Err(Error::invalid(format!(
                    "the model reads {c}-wide input sequences, the data gives {}",
                    task.context_dim()
                )));
            }
        }
        Ok(task)
    }

    /// A task over sentences given as instances (e.g. [`ParseInstance::to_parse`]).
    pub fn task_for(&self, instances: Vec<ParseInstance>) -> Result<ParsingTask> {
        self.task_from(instances, None)
    }

    /// [`Self::task_for`], with the posteriors of the model's recognizer for each instance
    /// when given (computed over many instances at once), else computed per instance.
    pub fn task_from(
        &self,
        instances: Vec<ParseInstance>,
        posteriors: Option<Vec<Array2<f32>>>,
    ) -> Result<ParsingTask> {
        if posteriors
            .as_ref()
            .is_some_and(|p| p.len() != instances.len())
        {
            return Err(Error::invalid(
                "posteriors given for another number of instances",
            ));
        }
        if let Some(i) = instances
            .iter()
            .find(|i| i.appearance.ncols() != self.training.appearance_dim)
        {
            return Err(Error::invalid(format!(
                "{}: {} appearance features per token, the model was trained on {}",
                i.id,
                i.appearance.ncols(),
                self.training.appearance_dim
            )));
        }
        let t = &self.training;
        let instances =
            match (t.appearance, &t.recognizer) {
                (Appearance::Hog, _) => instances,
                (Appearance::Gold, _) => return Err(Error::invalid(
                    "a gold-class diagnostic model cannot parse: it needs the gold symbol classes",
                )),
                (a, Some(_)) if posteriors.is_some() => instances
                    .into_iter()
                    .zip(posteriors.expect("given"))
                    .map(|(inst, p)| with_posteriors(inst, p.view(), a))
                    .collect::<Result<_>>()?,
                (a, Some(clf)) => instances
                    .into_iter()
                    .map(|inst| recognized(inst, clf, a))
                    .collect::<Result<_>>()?,
                (_, None) => {
                    return Err(Error::invalid(
                        "the model reads symbol posteriors and holds no recognizer",
                    ))
                }
            };
        let system = system(t.features);
        let instances = if system.is_labelled() {
            // The stand-in gold trees of sentences to parse carry no labels; a labelled
            // oracle needs some (its costs are meaningless here anyway).
            instances
                .into_iter()
                .map(|mut inst| {
                    if inst.gold.labels().is_none() {
                        let root = vec![ROOT.to_string(); inst.len()];
                        inst.gold = DepTree::new(inst.gold.heads().to_vec(), Some(root))
                            .map_err(|e| Error::invalid(format!("{}: {e}", inst.id)))?;
                    }
                    Ok(inst)
                })
                .collect::<Result<_>>()?
        } else {
            instances
        };
        let task = ParsingTask::new(system, instances, t.features)?;
        self.check_actions(&task)?;
        self.model.check_dims(task.obs_dim(), task.num_actions())?;
        Ok(task)
    }

    /// The classes gold-class appearance is one-hot over: the model's own. A model file from
    /// before they were recorded is refused: even a dataset of its training dataset's name may
    /// list its classes otherwise, and nothing says which list its inputs meant.
    fn gold_classes(&self, ds: &Dataset) -> Result<Option<&[String]>> {
        let t = &self.training;
        if t.appearance != Appearance::Gold {
            return Ok(None);
        }
        if !t.classes.is_empty() {
            return Ok(Some(&t.classes));
        }
        Err(Error::invalid(format!(
            "the gold-class model records no class list (written before session 24), so its \
             inputs cannot be matched to dataset {}'s classes by name; retrain it (on {})",
            ds.meta.name, t.dataset
        )))
    }

    /// The model's actions (transitions, with the relations of a labelled parser) are the
    /// task's, by name: another relation list would read every output as another relation.
    fn check_actions(&self, task: &ParsingTask) -> Result<()> {
        let names = action_names(task.system());
        let theirs = &self.model.header.actions;
        if theirs.is_empty() || *theirs == names {
            return Ok(());
        }
        let at = theirs.iter().zip(&names).position(|(a, b)| a != b);
        Err(Error::invalid(match at {
            Some(i) => format!(
                "the model's action {i} is {}, this build's {} (another relation list)",
                theirs[i], names[i]
            ),
            None => format!(
                "the model has {} actions, this build's parser {}",
                theirs.len(),
                names.len()
            ),
        }))
    }
}
