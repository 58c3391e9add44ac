//! Parsing experiments end to end: a prepared algebra dataset to the three parsing tasks, a
//! trained policy to a self-describing model file, and a model back to parses.

use crate::algebra::convert::{DEP_LABELS, ROOT};
use crate::algebra::dataset::{Dataset, Expression, Split};
use crate::algebra::recognize::{self, ExtraData, RecognizerConfig, SymbolClassifier, Temperature};
use crate::error::{Error, Result};
use crate::imitation::config::CheckedConfig;
use crate::imitation::ensemble::{EnsembleActor, StackedTask};
use crate::imitation::policy::{NnActor, PolicyKind};
use crate::imitation::rollout::{rollout, Record};
use crate::imitation::task::Task;
use crate::imitation::train::{
    sample_indices, train, with_threads, IterationRecord, Splits, TrainOptions, TrainOutcome,
};
use crate::nn::{Model, Policy};
use crate::parsing::eval::{Scores, Tally};
use crate::parsing::task::{instances, FeatureSet, GeometryJitter, ParseInstance, ParsingTask};
use crate::parsing::tree::DepTree;
use crate::parsing::ArcEager;
use ndarray::{Array2, ArrayView2, Axis};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{HashMap, HashSet};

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
    /// tell it what the second stack item is now (on crohme-equations, seq2seq AggreVaTeD at
    /// 250 iterations: 0.859 / 0.819 test UAS from one item, 0.887 / 0.884 from three, seeds 1
    /// and 2). The bilstm policy reads the same items, with their positions first.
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

/// A symbol recognizer for a dataset, and the out-of-fold posteriors of its training split.
///
/// The parser trains on out-of-fold posteriors (each writer's from a recognizer that never saw
/// that writer), so that it learns how much to trust posteriors as wrong as the ones it will
/// get on new writers; in-sample posteriors of the training split are near-perfect.
#[derive(Serialize, Deserialize)]
pub struct Recognition {
    pub classifier: SymbolClassifier,
    train_posteriors: HashMap<String, Array2<f32>>,
}

/// Feeds what a fit or a parse of `e` depends on into a fingerprint: its id, writer, and each
/// symbol's class, features, geometry and online features.
pub(crate) fn hash_expression(h: &mut sha2::Sha256, e: &Expression) {
    use sha2::Digest;
    h.update(e.id.as_bytes());
    h.update(e.writer.as_bytes());
    for s in &e.symbols {
        h.update(s.class_id.to_le_bytes());
        for v in s.features.iter().chain(&s.geometry).chain(&s.ink) {
            h.update(v.to_le_bytes());
        }
    }
}

/// A [`Recognition`] on disk with the fingerprint of what it was fitted from.
#[derive(Serialize, Deserialize)]
struct RecognitionFile {
    key: String,
    recognition: Recognition,
}

impl Recognition {
    /// Fingerprint of everything a fit depends on: the training split (ids, writers, classes,
    /// features, online features), the class list, the settings and the seed.
    /// With `extra_data`, also the pool's expressions it may lend (`extra`, opened for `ds`).
    pub fn key(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        extra: Option<&ExtraData>,
        seed: u64,
    ) -> String {
        use sha2::{Digest, Sha256};
        let mut h = Sha256::new();
        let cfg = cfg.fit_settings();
        h.update(serde_json::to_vec(&(&cfg, seed, &ds.meta.classes)).expect("serialisable"));
        for e in ds.split(Split::Train) {
            hash_expression(&mut h, e);
        }
        if let Some(extra) = extra {
            for (e, in_ds) in extra.candidates() {
                hash_expression(&mut h, e);
                h.update([in_ds as u8]);
            }
        }
        format!("{:x}", h.finalize())
    }

    /// [`Recognition::fit`], reusing `cache` when it holds a fit of the same data, settings
    /// and seed, and writing it (atomically) otherwise. Runs that differ only in the learner
    /// share one recognizer this way.
    pub fn fit_cached(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        seed: u64,
        cache: Option<&std::path::Path>,
    ) -> Result<Recognition> {
        let extra = ExtraData::open(ds, cfg)?;
        let untempered = match cache {
            None => Recognition::fit_with(ds, cfg, extra.as_ref(), seed)?,
            Some(path) => Recognition::cached(ds, cfg, extra.as_ref(), seed, path)?,
        };
        let t = match cfg.temperature {
            Temperature::Fixed(t) => t,
            Temperature::Auto => untempered.fit_temperature(ds)?,
        };
        Ok(untempered.tempered(t))
    }

    /// The temperature of least negative log-likelihood on the training split's out-of-fold
    /// posteriors (see [`recognize::fit_temperature`]).
    pub fn fit_temperature(&self, ds: &Dataset) -> Result<f64> {
        let (p, y) = self.out_of_fold(ds)?;
        recognize::fit_temperature(p.view(), &y)
    }

    /// The training split's out-of-fold posteriors, stacked in split order, and their classes.
    pub fn out_of_fold(&self, ds: &Dataset) -> Result<(Array2<f32>, Vec<usize>)> {
        let mut rows = Vec::new();
        let mut y = Vec::new();
        for e in ds.split(Split::Train) {
            let p = self.train_posteriors.get(&e.id).ok_or_else(|| {
                Error::invalid(format!(
                    "recognizer: no out-of-fold posteriors for training expression {}",
                    e.id
                ))
            })?;
            rows.push(p.view());
            y.extend(e.symbols.iter().map(|s| s.class_id));
        }
        let p = ndarray::concatenate(Axis(0), &rows).map_err(|e| Error::invalid(e.to_string()))?;
        if p.nrows() != y.len() {
            return Err(Error::invalid(format!(
                "recognizer: {} out-of-fold posterior rows for {} training symbols",
                p.nrows(),
                y.len()
            )));
        }
        Ok((p, y))
    }

    /// The untempered fit in `path` when its key matches, else a new one written there.
    fn cached(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        extra: Option<&ExtraData>,
        seed: u64,
        path: &std::path::Path,
    ) -> Result<Recognition> {
        let key = Recognition::key(ds, cfg, extra, seed);
        if path.exists() {
            let text = std::fs::read(path).map_err(|e| Error::io(path, e))?;
            let file: RecognitionFile = serde_json::from_slice(&text).map_err(|e| {
                Error::parse(
                    path.display(),
                    e.line().max(1),
                    format!("not a recognizer cache: {e}"),
                )
            })?;
            if file.key == key {
                return Ok(file.recognition);
            }
        }
        let recognition = Recognition::fit_with(ds, cfg, extra, seed)?;
        let file = RecognitionFile { key, recognition };
        let bytes = serde_json::to_vec(&file).map_err(|e| Error::invalid(e.to_string()))?;
        crate::io::write_atomic(path, &bytes)?;
        Ok(file.recognition)
    }

    /// Posteriors of the classifier and of the training split tempered by `t` (see
    /// [`recognize::temper`]); a cache holds them untempered.
    fn tempered(mut self, t: f64) -> Recognition {
        for p in self.train_posteriors.values_mut() {
            recognize::temper(p, t);
        }
        self.classifier = self.classifier.with_temperature(t);
        self
    }

    /// Fits `cfg.folds` recognizers on writer folds of the training split, and one on all of it.
    /// With `extra_data`, each fit adds the pool's symbols by its own training writers (and by
    /// writers `ds` does not hold).
    pub fn fit(ds: &Dataset, cfg: &RecognizerConfig, seed: u64) -> Result<Recognition> {
        Recognition::fit_cached(ds, cfg, seed, None)
    }

    fn fit_with(
        ds: &Dataset,
        cfg: &RecognizerConfig,
        extra: Option<&ExtraData>,
        seed: u64,
    ) -> Result<Recognition> {
        cfg.validate()?;
        let train: Vec<&Expression> = ds.split(Split::Train).collect();
        let mut writers: Vec<&str> = train.iter().map(|e| e.writer.as_str()).collect();
        writers.sort();
        writers.dedup();
        if writers.len() < cfg.folds {
            return Err(Error::invalid(format!(
                "recognizer: {} training writers for {} folds",
                writers.len(),
                cfg.folds
            )));
        }
        let order = sample_indices(writers.len(), writers.len(), seed ^ 0xf01d);
        let fold: HashMap<&str, usize> = order
            .iter()
            .enumerate()
            .map(|(k, &w)| (writers[w], k % cfg.folds))
            .collect();
        let ink_dim = recognize::ink_dim_for(ds, cfg)?;
        let rows = |es: &[&Expression]| symbol_rows(es, ds.meta.hog_dim, ink_dim);
        let classes = ds.meta.classes.clone();
        let fit = |es: &[&Expression], salt: u64| -> Result<SymbolClassifier> {
            let (mut x, mut y) = rows(es)?;
            if let Some(extra) = extra {
                let writers: HashSet<&str> = es.iter().map(|e| e.writer.as_str()).collect();
                (x, y) = extra.extend(x, y, &writers, ink_dim)?;
            }
            SymbolClassifier::fit(x.view(), &y, classes.clone(), ink_dim, cfg, seed ^ salt)
        };
        // The folds' recognizers and the full one are independent: fit them in parallel.
        let fitted: Vec<(SymbolClassifier, Vec<&Expression>)> = (0..=cfg.folds)
            .into_par_iter()
            .map(|f| {
                if f == cfg.folds {
                    return Ok((fit(&train, 0)?, Vec::new()));
                }
                let (inside, outside): (Vec<&Expression>, Vec<&Expression>) =
                    train.iter().partition(|e| fold[e.writer.as_str()] == f);
                Ok((fit(&outside, 1 + f as u64)?, inside))
            })
            .collect::<Result<_>>()?;
        let mut train_posteriors = HashMap::new();
        for (clf, inside) in &fitted {
            for e in inside {
                let (x, _) = rows(&[e])?;
                train_posteriors.insert(e.id.clone(), clf.posteriors(x.view())?);
            }
        }
        let classifier = fitted.into_iter().next_back().expect("the full fit").0;
        Ok(Recognition {
            classifier,
            train_posteriors,
        })
    }
}

fn symbol_rows(
    es: &[&Expression],
    hog_dim: usize,
    ink_dim: usize,
) -> Result<(Array2<f32>, Vec<usize>)> {
    recognize::symbol_rows(es.iter().flat_map(|e| &e.symbols), hog_dim, ink_dim)
}

impl Appearance {
    /// Whether this appearance reads a symbol recognizer's posteriors.
    pub fn needs_recognizer(self) -> bool {
        matches!(self, Appearance::Posterior | Appearance::Both)
    }
}

/// `inst` with the appearance `clf`'s posteriors of its symbols (from its HoG and geometry) give.
fn recognized(
    inst: ParseInstance,
    clf: &SymbolClassifier,
    appearance: Appearance,
) -> Result<ParseInstance> {
    let x = clf.inputs_for(
        inst.appearance.view(),
        inst.geometry.view(),
        inst.ink.view(),
    )?;
    let post = clf.posteriors(x.view())?;
    with_posteriors(inst, post.view(), appearance)
}

/// Replaces or extends an instance's appearance (HoG) with class posteriors.
fn with_posteriors(
    mut inst: ParseInstance,
    posteriors: ArrayView2<f32>,
    appearance: Appearance,
) -> Result<ParseInstance> {
    inst.appearance = match appearance {
        Appearance::Hog | Appearance::Gold => return Ok(inst),
        Appearance::Posterior => posteriors.to_owned(),
        Appearance::Both => ndarray::concatenate(Axis(1), &[inst.appearance.view(), posteriors])
            .map_err(|e| Error::invalid(format!("{}: {e}", inst.id)))?,
    };
    Ok(inst)
}

/// The instances of `split` with the appearance a run asks for: HoG, gold classes, or the
/// posteriors of `classifier`, except for instances `out_of_fold` holds posteriors of (the
/// training split's, from [`Recognition`]).
fn split_instances(
    ds: &Dataset,
    split: Split,
    appearance: Appearance,
    classifier: Option<&SymbolClassifier>,
    out_of_fold: Option<&HashMap<String, Array2<f32>>>,
) -> Result<Vec<ParseInstance>> {
    let plain = instances(ds, split)?;
    match appearance {
        Appearance::Hog => return Ok(plain),
        Appearance::Gold => {
            let c = ds.meta.classes.len();
            return plain
                .into_iter()
                .zip(ds.split(split))
                .map(|(mut inst, e)| {
                    inst.appearance = Array2::zeros((e.len(), c));
                    for (i, s) in e.symbols.iter().enumerate() {
                        inst.appearance[[i, s.class_id]] = 1.0;
                    }
                    Ok(inst)
                })
                .collect();
        }
        Appearance::Posterior | Appearance::Both => {}
    }
    let clf = classifier
        .ok_or_else(|| Error::invalid("posterior appearance needs a symbol recognizer"))?;
    plain
        .into_iter()
        .map(|inst| match out_of_fold.and_then(|m| m.get(&inst.id)) {
            Some(p) if split == Split::Train => {
                let p = p.clone();
                with_posteriors(inst, p.view(), appearance)
            }
            _ => recognized(inst, clf, appearance),
        })
        .collect()
}

/// The parsing tasks of the three splits.
pub struct ParsingSplits {
    pub train: ParsingTask,
    pub validation: ParsingTask,
    pub test: ParsingTask,
}

/// The task of one split (unlabelled arc-eager: the experiments score heads).
pub fn split_task(ds: &Dataset, split: Split, features: FeatureSet) -> Result<ParsingTask> {
    split_task_with(ds, split, features, Appearance::Hog, None, None)
}

fn split_task_with(
    ds: &Dataset,
    split: Split,
    features: FeatureSet,
    appearance: Appearance,
    classifier: Option<&SymbolClassifier>,
    out_of_fold: Option<&HashMap<String, Array2<f32>>>,
) -> Result<ParsingTask> {
    let inst = split_instances(ds, split, appearance, classifier, out_of_fold)?;
    if inst.is_empty() {
        return Err(Error::invalid(format!(
            "dataset {}: the {} split is empty",
            ds.meta.name,
            split.as_str()
        )));
    }
    ParsingTask::new(system(features), inst, features)
}

/// The transition system a feature set parses with: unlabelled arc-eager (the experiments score
/// heads), or labelled with the algebra conversion's relations when it reads labels.
pub fn system(features: FeatureSet) -> ArcEager {
    if features.labels {
        ArcEager::labelled(DEP_LABELS, ROOT)
    } else {
        ArcEager::unlabelled()
    }
}

/// The three tasks; with posterior appearance, `recognition` must be given.
pub fn parsing_splits(
    ds: &Dataset,
    features: FeatureSet,
    appearance: Appearance,
    recognition: Option<&Recognition>,
) -> Result<ParsingSplits> {
    let task = |split| {
        split_task_with(
            ds,
            split,
            features,
            appearance,
            recognition.map(|r| &r.classifier),
            recognition.map(|r| &r.train_posteriors),
        )
    };
    Ok(ParsingSplits {
        train: task(Split::Train)?,
        validation: task(Split::Validation)?,
        test: task(Split::Test)?,
    })
}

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
    pub config: crate::imitation::config::TrainConfig,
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
    appearance: Appearance,
    recognition: Option<&Recognition>,
) -> Result<Model> {
    let system = system(features);
    let actions = (0..system.num_actions())
        .map(|a| format!("{:?}", system.transition(a).expect("in the table")))
        .collect();
    let training = ParsingTraining {
        dataset: ds.meta.name.clone(),
        features,
        appearance_dim: ds.meta.hog_dim,
        appearance,
        recognizer: recognition
            .filter(|_| appearance.needs_recognizer())
            .map(|r| r.classifier.clone()),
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
        let t = &self.training;
        let task = split_task_with(
            ds,
            split,
            t.features,
            t.appearance,
            t.recognizer.as_ref(),
            None,
        )?;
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
        let t = &self.training;
        let instances =
            match (t.appearance, &t.recognizer) {
                (Appearance::Hog, _) => instances,
                (Appearance::Gold, _) => return Err(Error::invalid(
                    "a gold-class diagnostic model cannot parse: it needs the gold symbol classes",
                )),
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
        self.model.check_dims(task.obs_dim(), task.num_actions())?;
        Ok(task)
    }
}

/// Several parsers deciding together ([`crate::imitation::ensemble`]): the mean of their log-probabilities
/// picks each transition. Each member reads the data as it was trained to (its own features,
/// appearance and recognizer); one member parses exactly as that model alone.
pub struct ParsingEnsemble {
    pub members: Vec<ParsingModel>,
}

impl ParsingEnsemble {
    pub fn load(paths: &[std::path::PathBuf]) -> Result<ParsingEnsemble> {
        if paths.is_empty() {
            return Err(Error::invalid("give at least one --model"));
        }
        let members = paths
            .iter()
            .map(|p| ParsingModel::load(p))
            .collect::<Result<Vec<_>>>()?;
        let actions = &members[0].model.header.actions;
        if let Some(k) = members
            .iter()
            .position(|m| &m.model.header.actions != actions)
        {
            return Err(Error::invalid(format!(
                "{}: its actions {:?} differ from {}'s {actions:?}",
                paths[k].display(),
                members[k].model.header.actions,
                paths[0].display()
            )));
        }
        Ok(ParsingEnsemble { members })
    }

    /// The members' tasks of `split` of `ds`, stacked.
    pub fn task(&self, ds: &Dataset, split: Split) -> Result<StackedTask<ParsingTask>> {
        StackedTask::new(
            self.members
                .iter()
                .map(|m| m.task(ds, split))
                .collect::<Result<_>>()?,
        )
    }

    /// The class each symbol of `instances` is recognized as, by the recognizer of the first
    /// member that reads one (the instances' appearance is HoG, as for [`Self::task_for`]);
    /// `None` when no member reads posteriors.
    pub fn recognized(&self, instances: &[ParseInstance]) -> Result<Option<Vec<Vec<String>>>> {
        let Some(clf) = self
            .members
            .iter()
            .find_map(|m| m.training.recognizer.as_ref())
        else {
            return Ok(None);
        };
        instances
            .iter()
            .map(|inst| {
                let x = clf.inputs_for(
                    inst.appearance.view(),
                    inst.geometry.view(),
                    inst.ink.view(),
                )?;
                Ok(clf
                    .predict(x.view())?
                    .into_iter()
                    .map(|c| clf.classes[c].clone())
                    .collect())
            })
            .collect::<Result<Vec<_>>>()
            .map(Some)
    }

    /// The members' tasks over sentences given as instances, stacked.
    pub fn task_for(&self, instances: Vec<ParseInstance>) -> Result<StackedTask<ParsingTask>> {
        StackedTask::new(
            self.members
                .iter()
                .map(|m| m.task_for(instances.clone()))
                .collect::<Result<_>>()?,
        )
    }

    /// Parses of every sentence of `task`, in order: greedy with `beam` 1 (uniform for the
    /// random baseline), else by a beam search of that width ([`crate::imitation::beam`]).
    pub fn parse(
        &self,
        task: &StackedTask<ParsingTask>,
        threads: usize,
        beam: usize,
    ) -> Result<Vec<DepTree>> {
        let actors: Vec<NnActor> = self
            .members
            .iter()
            .map(|m| NnActor {
                policy: m.policy.as_ref(),
                params: &m.model.params,
            })
            .collect();
        let actor = EnsembleActor::new(task, actors.iter().collect())?;
        let all: Vec<usize> = (0..task.len()).collect();
        // Decode as the run scored its policy: the random baseline by uniform legal actions
        // from its run's evaluation seed, so that its model reproduces the run.
        let random = self
            .members
            .iter()
            .find(|m| m.training.config.algo == crate::imitation::Algo::Random);
        if random.is_some() && self.members.len() > 1 {
            return Err(Error::invalid(
                "a random baseline's model cannot decide in an ensemble",
            ));
        }
        let actions: Vec<(usize, u64, Vec<usize>)> = if beam > 1 {
            if random.is_some() {
                return Err(Error::invalid(
                    "a random baseline's model parses by uniform legal actions: it has no beam",
                ));
            }
            let starts: Vec<(usize, u64)> = all.iter().map(|&i| (i, 0)).collect();
            crate::imitation::beam::beam_decode(task, &actor, &starts, beam, threads)?
                .into_iter()
                .zip(&starts)
                .map(|(a, &(i, seed))| (i, seed, a))
                .collect()
        } else {
            let roll_in =
                crate::imitation::train::eval_roll_in(self.members[0].training.config.algo);
            let seed = random.map_or(0, |m| {
                crate::imitation::train::eval_seed(m.training.config.seed)
            });
            rollout(
                task,
                Some(&actor),
                &all,
                roll_in,
                Record::default(),
                seed,
                threads,
            )?
            .into_iter()
            .map(|t| (t.instance, t.reset_seed, t.actions))
            .collect()
        };
        let first = &task.members()[0];
        actions
            .iter()
            .map(|(i, seed, acts)| {
                let mut s = first.reset(*i, *seed);
                for &a in acts {
                    first.step(&mut s, a);
                }
                first.tree(&s)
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

/// One parser trained end to end: the recognizer (when the appearance needs one), the three
/// tasks, the learner, all within `threads` threads; `on_record` sees every iteration's record
/// as it is logged.
pub fn train_parser(
    ds: &Dataset,
    cfg: &CheckedConfig,
    features: Features,
    appearance: Appearance,
    recognizer_cache: Option<&std::path::Path>,
    options: &TrainOptions,
    on_record: impl FnMut(&IterationRecord) + Send,
) -> Result<(TrainOutcome, Model)> {
    with_threads(cfg.get().threads, move || {
        let c = cfg.get();
        let mut set = c.features.apply(features.set(&c.policy));
        if c.algo == crate::imitation::Algo::Random {
            // The random baseline draws uniformly over the unlabelled transitions: labels would
            // only change how often it draws an arc (and it reads no observation).
            set.labels = false;
        }
        let recognition = if appearance.needs_recognizer() {
            Some(Recognition::fit_cached(
                ds,
                &c.recognizer,
                c.seed,
                recognizer_cache,
            )?)
        } else {
            None
        };
        let splits = parsing_splits(ds, set, appearance, recognition.as_ref())?;
        let policy = c.policy.architecture(&splits.train)?.build::<f32>()?;
        let init = policy.init_params(c.seed);
        // Training episodes read the geometry jittered and the appearance resampled; the
        // training UAS reported is of the training data as it is.
        let perturbed = if c.geometry_jitter > 0.0 || c.appearance_resample > 0.0 {
            let mut t = splits.train.clone();
            if c.geometry_jitter > 0.0 {
                t = t.with_jitter(GeometryJitter {
                    scale: c.geometry_jitter as f32,
                })?;
            }
            if c.appearance_resample > 0.0 {
                let classes = ds
                    .split(Split::Train)
                    .map(|e| e.symbols.iter().map(|s| s.class_id).collect())
                    .collect();
                t = t.with_resampled_appearance(c.appearance_resample as f32, classes)?;
            }
            Some(t)
        } else {
            None
        };
        let outcome = train(
            cfg,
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

/// Correct heads of one parsed expression.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExpressionHeads {
    pub id: String,
    pub correct: usize,
    pub symbols: usize,
}

/// Symbols and correct heads among them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct HeadCount {
    pub symbols: usize,
    pub correct: usize,
}

impl HeadCount {
    fn add(&mut self, ok: bool) {
        self.symbols += 1;
        self.correct += ok as usize;
    }

    /// Correct heads / symbols (0 with no symbols).
    pub fn uas(&self) -> f64 {
        if self.symbols == 0 {
            0.0
        } else {
            self.correct as f64 / self.symbols as f64
        }
    }

    pub fn wrong(&self) -> usize {
        self.symbols - self.correct
    }

    /// Adds another count's symbols and heads (another seed's, another split's).
    pub fn merge(&mut self, o: HeadCount) {
        self.symbols += o.symbols;
        self.correct += o.correct;
    }
}

/// Heads of the symbols a recognizer got right, and of those it got wrong.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecognitionHeads {
    pub recognized: HeadCount,
    pub misrecognized: HeadCount,
}

impl RecognitionHeads {
    /// Every symbol's heads, whatever the recognizer made of it.
    pub fn total(&self) -> HeadCount {
        let mut t = self.recognized;
        t.merge(self.misrecognized);
        t
    }

    /// The recognizer's symbol accuracy.
    pub fn accuracy(&self) -> f64 {
        self.recognized.symbols as f64 / self.total().symbols.max(1) as f64
    }

    /// Share of the wrong heads that are at misrecognized symbols.
    pub fn wrong_at_misrecognized(&self) -> f64 {
        self.misrecognized.wrong() as f64 / self.total().wrong().max(1) as f64
    }

    pub fn merge(&mut self, o: RecognitionHeads) {
        self.recognized.merge(o.recognized);
        self.misrecognized.merge(o.misrecognized);
    }
}

/// Where the heads of a split's parses are right: per expression (in split order, what a
/// bootstrap over expressions needs), per gold symbol class, per gold relation, and, given
/// the class each symbol was recognized as, split by whether the recognizer was right.
#[derive(Clone, Debug, Default)]
pub struct HeadBreakdown<'a> {
    pub per_expression: Vec<ExpressionHeads>,
    pub per_class: std::collections::BTreeMap<&'a str, HeadCount>,
    pub per_relation: std::collections::BTreeMap<&'a str, HeadCount>,
    /// Heads split by whether the recognizer got the symbol right.
    pub recognition: Option<RecognitionHeads>,
}

/// The [`HeadBreakdown`] of `parses` of `split`; `recognized` holds, per expression in split
/// order, the class each symbol was recognized as (`None` for parsers without a recognizer).
pub fn expression_heads<'a>(
    ds: &'a Dataset,
    split: Split,
    parses: &[DepTree],
    recognized: Option<&[Vec<String>]>,
) -> HeadBreakdown<'a> {
    let mut out = HeadBreakdown {
        recognition: recognized.map(|_| Default::default()),
        ..Default::default()
    };
    for (k, (e, p)) in ds.split(split).zip(parses).enumerate() {
        let mut right = 0;
        for (i, sym) in e.symbols.iter().enumerate() {
            let ok = p.head(i + 1) == e.tree.head(i + 1);
            out.per_class.entry(sym.class.as_str()).or_default().add(ok);
            let relation = e.tree.label(i + 1).unwrap_or("_");
            out.per_relation.entry(relation).or_default().add(ok);
            if let (Some(h), Some(r)) = (&mut out.recognition, recognized) {
                if r[k][i] == sym.class {
                    h.recognized.add(ok)
                } else {
                    h.misrecognized.add(ok)
                }
            }
            right += ok as usize;
        }
        out.per_expression.push(ExpressionHeads {
            id: e.id.clone(),
            correct: right,
            symbols: e.len(),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::imitation::train::{eval_seed, evaluate};
    use crate::imitation::{PolicyKind, TrainConfig};

    #[test]
    fn paper_geometry_adds_geometry_to_the_papers_items() {
        let seq2seq = PolicyKind::named("seq2seq").unwrap();
        let mlp = PolicyKind::named("mlp").unwrap();
        let s = Features::PaperGeometry.set(&seq2seq);
        assert_eq!(s, Features::Paper.set(&seq2seq).with_geometry());
        assert_eq!((s.stack, s.buffer, s.arcs, s.geometry), (1, 1, 1, true));
        let m = Features::PaperGeometry.set(&mlp);
        assert_eq!(m, Features::Geometry.set(&mlp));
        assert_eq!((m.stack, m.buffer, m.arcs), (3, 3, 3));
        let bilstm = Features::PaperGeometry.set(&PolicyKind::named("bilstm").unwrap());
        assert_eq!(bilstm, s.with_pointers());
    }

    /// Under geometry jitter the training UAS reported is of the training split as it is (the
    /// jittered split is what training reads, not what it is scored on).
    #[test]
    fn jittered_training_reports_the_clean_training_uas() {
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic"));
        let ds = Dataset::load(dir).unwrap();
        let cfg = TrainConfig {
            iterations: 3,
            episodes: 8,
            threads: 1,
            geometry_jitter: 0.3,
            policy: PolicyKind::Mlp { hidden: vec![16] },
            ..TrainConfig::default()
        }
        .check()
        .unwrap();
        let (features, appearance) = (Features::Geometry, Appearance::Gold);
        let options = TrainOptions::default();
        let (outcome, _) =
            train_parser(&ds, &cfg, features, appearance, None, &options, |_| {}).unwrap();
        let splits = parsing_splits(&ds, features.set(&cfg.policy), appearance, None).unwrap();
        let policy = cfg.policy.architecture(&splits.train).unwrap();
        let policy = policy.build::<f32>().unwrap();
        let score = |task: &ParsingTask| {
            let p = &outcome.best_params;
            evaluate(task, policy.as_ref(), p, cfg.algo, eval_seed(1), 1).unwrap()
        };
        assert_eq!(outcome.train, score(&splits.train));
        let jittered = splits
            .train
            .clone()
            .with_jitter(GeometryJitter { scale: 0.3 })
            .unwrap();
        assert_ne!(outcome.train, score(&jittered));
    }

    #[test]
    fn labels_widen_the_actions_except_for_the_random_baseline() {
        let dir = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic"));
        let ds = Dataset::load(dir).unwrap();
        let labels = crate::parsing::FeatureOverrides {
            labels: true,
            ..Default::default()
        };
        let actions = |algo| {
            let cfg = TrainConfig {
                algo,
                iterations: 1,
                episodes: 4,
                threads: 1,
                features: labels,
                policy: PolicyKind::Mlp { hidden: vec![8] },
                ..TrainConfig::default()
            }
            .check()
            .unwrap();
            let options = TrainOptions::default();
            let (_, model) = train_parser(
                &ds,
                &cfg,
                Features::Geometry,
                Appearance::Gold,
                None,
                &options,
                |_| {},
            )
            .unwrap();
            model.header.actions.len()
        };
        let n = system(labels.apply(Features::Geometry.set(&PolicyKind::Mlp { hidden: vec![8] })))
            .num_actions();
        assert_eq!(n, 2 + 2 * DEP_LABELS.len());
        assert_eq!(actions(crate::imitation::Algo::Sl), n);
        assert_eq!(
            actions(crate::imitation::Algo::Random),
            4,
            "uniform over the unlabelled ones"
        );
    }
}
