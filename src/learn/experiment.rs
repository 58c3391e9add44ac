//! Parsing experiments end to end: a prepared algebra dataset to the three parsing tasks, a
//! trained policy to a self-describing model file, and a model back to parses.

use super::config::CheckedConfig;
use super::parsing::{instances, FeatureSet, ParseInstance, ParsingTask};
use super::policy::{NnActor, PolicyKind};
use super::rollout::{rollout, Record, RollIn};
use super::task::Task;
use super::train::TrainOutcome;
use crate::algebra::dataset::{Dataset, Split};
use crate::error::{Error, Result};
use crate::eval::{Scores, Tally};
use crate::nn::{Model, Policy};
use crate::parse::ArcEager;
use crate::tree::DepTree;
use serde::{Deserialize, Serialize};

/// Which observation features a parser reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Features {
    /// The paper's: HoG of the latest stack, buffer and arc items.
    Paper,
    /// The paper's plus per-item geometry, relative geometry of s and b, structure.
    Geometry,
}

impl Features {
    /// The feature set for a policy: three items per structure for reactive policies, the
    /// latest item for the seq2seq decoder (which remembers the rest), as in the paper.
    pub fn set(self, policy: &PolicyKind) -> FeatureSet {
        let base = match policy {
            PolicyKind::Seq2Seq { .. } => FeatureSet::paper_seq2seq(),
            _ => FeatureSet::paper_mlp(),
        };
        match self {
            Features::Paper => base,
            Features::Geometry => base.with_geometry(),
        }
    }
}

/// The parsing tasks of the three splits.
pub struct ParsingSplits {
    pub train: ParsingTask,
    pub validation: ParsingTask,
    pub test: ParsingTask,
}

/// The task of one split (unlabelled arc-eager: the experiments score heads).
pub fn split_task(ds: &Dataset, split: Split, features: FeatureSet) -> Result<ParsingTask> {
    let inst = instances(ds, split)?;
    if inst.is_empty() {
        return Err(Error::invalid(format!(
            "dataset {}: the {} split is empty",
            ds.meta.name,
            split.as_str()
        )));
    }
    ParsingTask::new(ArcEager::unlabelled(), inst, features)
}

pub fn parsing_splits(ds: &Dataset, features: FeatureSet) -> Result<ParsingSplits> {
    Ok(ParsingSplits {
        train: split_task(ds, Split::Train, features)?,
        validation: split_task(ds, Split::Validation, features)?,
        test: split_task(ds, Split::Test, features)?,
    })
}

/// The task name in parsing model files.
pub const PARSING_TASK: &str = "arc-eager";

/// What a parsing model file records about its training, beside the architecture.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ParsingTraining {
    pub dataset: String,
    pub features: FeatureSet,
    pub appearance_dim: usize,
    pub config: super::config::TrainConfig,
    pub best_iteration: usize,
    pub uas: UasTriple,
    pub seconds: f64,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct UasTriple {
    pub train: f64,
    pub validation: f64,
    pub test: f64,
}

/// Packs the best policy of a run into a model file's contents.
pub fn parsing_model(
    policy: &dyn Policy<f32>,
    outcome: &TrainOutcome,
    cfg: &CheckedConfig,
    ds: &Dataset,
    features: FeatureSet,
) -> Result<Model> {
    let system = ArcEager::unlabelled();
    let actions = (0..system.num_actions())
        .map(|a| format!("{:?}", system.transition(a).expect("in the table")))
        .collect();
    let training = ParsingTraining {
        dataset: ds.meta.name.clone(),
        features,
        appearance_dim: ds.meta.hog_dim,
        config: cfg.get().clone(),
        best_iteration: outcome.best_iteration,
        uas: UasTriple {
            train: outcome.train,
            validation: outcome.validation,
            test: outcome.test,
        },
        seconds: outcome.seconds,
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
        let task = split_task(ds, split, self.training.features)?;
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
        let task = ParsingTask::new(ArcEager::unlabelled(), instances, self.training.features)?;
        self.model.check_dims(task.obs_dim(), task.num_actions())?;
        Ok(task)
    }

    /// Greedy parses of every sentence of `task`, in order.
    pub fn parse(&self, task: &ParsingTask, threads: usize) -> Result<Vec<DepTree>> {
        let all: Vec<usize> = (0..task.len()).collect();
        let actor = NnActor {
            policy: self.policy.as_ref(),
            params: &self.model.params,
        };
        let trajs = rollout(
            task,
            Some(&actor),
            &all,
            RollIn::Greedy,
            Record::default(),
            0,
            threads,
        )?;
        trajs
            .iter()
            .map(|t| {
                let mut s = task.reset(t.instance, t.reset_seed);
                for &a in &t.actions {
                    task.step(&mut s, a);
                }
                task.tree(&s)
            })
            .collect()
    }
}

/// UAS, exact match over parses against their gold trees.
pub fn score_parses(task: &ParsingTask, parses: &[DepTree]) -> Scores {
    let mut tally = Tally::default();
    for (inst, p) in task.instances().iter().zip(parses) {
        tally.add((1..=inst.len()).map(|d| (p.head(d) == inst.gold.head(d), true)));
    }
    tally.scores()
}
