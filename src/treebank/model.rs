//! Treebank parser model files: the best policy of a run with its lexicon and relations, and
//! the model parsing new sentences (CoNLL-U, or tokenised text) into CoNLL-U.

use super::lexicon::Lexicon;
use super::sentences::to_parse;
use crate::error::{Error, Result};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout_batched, Record, RollIn};
use crate::imitation::task::prelude::*;
use crate::nn::{Model, Policy};
use crate::parsing::conllu::{Row, Sentence, Token};
use crate::parsing::eval::SplitScores;
use crate::parsing::{ArcEager, FeatureSet, ParsingTask};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The task name in treebank model files.
pub const TREEBANK_TASK: &str = "arc-eager-ud";

/// What a treebank model file records beside the architecture.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TreebankTraining {
    /// The treebank's name (the stem of its file names).
    pub treebank: String,
    pub features: FeatureSet,
    pub lexicon: Lexicon,
    /// The system's relations, sorted (with lifted ones `dep||head`), and the root's.
    pub relations: Vec<String>,
    pub root_relation: String,
    /// The run's whole config ([`super::TreebankConfig::to_json`]'s layout).
    pub config: serde_json::Value,
    pub best_iteration: usize,
    pub uas: SplitScores,
    pub las: SplitScores,
}

/// A treebank parser loaded back.
pub struct TreebankModel {
    pub model: Model,
    pub policy: Box<dyn Policy<f32>>,
    pub training: TreebankTraining,
    system: ArcEager,
}

impl TreebankModel {
    /// The model of a run: its policy, parameters and what it was trained with.
    pub fn new(
        policy: &dyn Policy<f32>,
        params: Vec<f32>,
        training: TreebankTraining,
    ) -> Result<Self> {
        let json = serde_json::to_value(&training).map_err(|e| Error::invalid(e.to_string()))?;
        let system = ArcEager::labelled(training.relations.clone(), &training.root_relation);
        let actions = action_names(&system);
        let model = Model::new(policy, params, TREEBANK_TASK, actions, json)?;
        TreebankModel::from_model(model, "the run's model")
    }

    pub fn load(path: &Path) -> Result<TreebankModel> {
        TreebankModel::from_model(Model::load(path)?, &path.display().to_string())
    }

    /// `model` read as a treebank parser; `name` names it in errors.
    pub fn from_model(model: Model, name: &str) -> Result<TreebankModel> {
        if model.header.task != TREEBANK_TASK {
            return Err(Error::invalid(format!(
                "{name}: a model of task '{}', not a treebank parser ({TREEBANK_TASK})",
                model.header.task
            )));
        }
        let mut training: TreebankTraining = serde_json::from_value(model.header.training.clone())
            .map_err(|e| {
                Error::invalid(format!("{name}: training: not a treebank parser's ({e})"))
            })?;
        training.lexicon.reindex();
        let system = ArcEager::labelled(training.relations.clone(), &training.root_relation);
        if system.labels() != training.relations.as_slice() {
            return Err(Error::invalid(format!(
                "{name}: training.relations: not sorted and distinct, or without the root relation"
            )));
        }
        if model.header.actions != action_names(&system) {
            return Err(Error::invalid(format!(
                "{name}: actions: they are not the transitions of the relations it lists"
            )));
        }
        let policy = model.policy()?;
        Ok(TreebankModel {
            model,
            policy,
            training,
            system,
        })
    }

    /// The model with its scores on the three files recorded, in its training record and in
    /// the file's header.
    pub fn with_scores(mut self, uas: SplitScores, las: SplitScores) -> Result<Self> {
        self.training.uas = uas;
        self.training.las = las;
        self.model.header.training =
            serde_json::to_value(&self.training).map_err(|e| Error::invalid(e.to_string()))?;
        Ok(self)
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        self.model.save(path)
    }

    pub fn system(&self) -> &ArcEager {
        &self.system
    }

    /// `sentences` with HEAD and DEPREL of every word set by the parser (whatever they held);
    /// sentences without words, multiword-token lines, empty nodes and comments pass through.
    /// Greedy, in lockstep batches of `batch` sentences spread over the caller's threads (the
    /// same parses whatever `batch`).
    pub fn parse(
        &self,
        sentences: &[Sentence],
        source: &str,
        batch: usize,
    ) -> Result<Vec<Sentence>> {
        let lex = &self.training.lexicon;
        let instances = to_parse(sentences, lex, &self.system, source)?;
        if instances.is_empty() {
            return Ok(sentences.to_vec());
        }
        let lengths: Vec<usize> = instances.iter().map(|i| i.len()).collect();
        let task = ParsingTask::new(self.system.clone(), instances, self.training.features)?;
        self.model.check_dims(task.obs_dim(), task.num_actions())?;
        let actor = NnActor {
            policy: self.policy.as_ref(),
            params: &self.model.params,
        };
        let all: Vec<usize> = (0..task.len()).collect();
        let trajectories = rollout_batched(
            &task,
            Some(&actor),
            &all,
            RollIn::Greedy,
            Record::default(),
            0,
            batch,
            |i| lengths[i],
        )?;
        let mut out = sentences.to_vec();
        let mut parsed = trajectories.iter();
        for s in out.iter_mut().filter(|s| !s.is_empty()) {
            let t = parsed
                .next()
                .expect("one trajectory per sentence with words");
            let mut state = task.reset(t.instance, t.reset_seed);
            for &a in &t.actions {
                task.step(&mut state, a)?;
            }
            s.set_tree(&task.tree(&state)?)?;
        }
        Ok(out)
    }
}

/// The names of a system's actions, as model files list them.
fn action_names(system: &ArcEager) -> Vec<String> {
    (0..system.num_actions())
        .map(|a| format!("{:?}", system.transition(a).expect("in the table")))
        .collect()
}

/// Pre-tokenised text as sentences to parse: one sentence a line, tokens separated by white
/// space, blank lines skipped; each sentence with its `# text` and a `# sent_id` of its line.
pub fn sentences_of_text(text: &str) -> Vec<Sentence> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| Sentence {
            comments: vec![
                format!("# sent_id = {}", i + 1),
                format!(
                    "# text = {}",
                    l.split_whitespace().collect::<Vec<_>>().join(" ")
                ),
            ],
            rows: l
                .split_whitespace()
                .enumerate()
                .map(|(k, form)| {
                    Row::Word(Token {
                        id: k + 1,
                        form: form.to_string(),
                        lemma: "_".into(),
                        upos: "_".into(),
                        xpos: "_".into(),
                        feats: "_".into(),
                        head: 0,
                        deprel: "_".into(),
                        deps: "_".into(),
                        misc: "_".into(),
                        line: i + 1,
                    })
                })
                .collect(),
            line: i + 1,
        })
        .collect()
}
