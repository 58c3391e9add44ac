//! Parsers deciding together, and the scores of parses.

use super::model::ParsingModel;
use super::tasks::posteriors_of;
use crate::algebra::dataset::{Dataset, Split};
use crate::algebra::recognize::most_probable;
use crate::error::{Error, Result};
use crate::imitation::ensemble::{EnsembleActor, StackedTask};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout, rollout_batched, Record, RollIn, Trajectory};
use crate::imitation::task::prelude::*;
use crate::parsing::eval::{Outcome, Scores, Tally};
use crate::parsing::tree::DepTree;
use crate::parsing::{ParseInstance, ParsingTask};
use ndarray::Array2;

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

    /// Whether a member's recognizer reads symbol rasters (instances must carry them).
    pub fn reads_rasters(&self) -> bool {
        self.members
            .iter()
            .filter_map(|m| m.training.recognizer.as_ref())
            .any(|c| c.raster() > 0)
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
                    inst.raster.view(),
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

    /// Each member's recognizer's posteriors of every symbol of `instances`, one array per
    /// instance (`None` for a member without a recognizer), the network run over all symbols
    /// at once ([`posteriors_of`]): the values the per-instance [`Self::task_for`] computes.
    pub fn posteriors(&self, instances: &[ParseInstance]) -> Result<Vec<Option<Vec<Array2<f32>>>>> {
        self.members
            .iter()
            .map(|m| {
                m.training
                    .recognizer
                    .as_ref()
                    .map(|clf| posteriors_of(instances, clf))
                    .transpose()
            })
            .collect()
    }

    /// [`Self::recognized`] from the members' [`Self::posteriors`]: the most probable class
    /// by the first member's recognizer that reads one, as its `predict` picks it.
    pub fn recognized_from(
        &self,
        posteriors: &[Option<Vec<Array2<f32>>>],
    ) -> Option<Vec<Vec<String>>> {
        let (m, post) = self
            .members
            .iter()
            .zip(posteriors)
            .find_map(|(m, p)| Some((m, p.as_ref()?)))?;
        let clf = m.training.recognizer.as_ref()?;
        Some(
            post.iter()
                .map(|p| {
                    most_probable(p.view())
                        .into_iter()
                        .map(|c| clf.classes[c].clone())
                        .collect()
                })
                .collect(),
        )
    }

    /// [`Self::task_for`] with each member's posteriors given ([`Self::posteriors`]).
    pub fn task_from(
        &self,
        instances: Vec<ParseInstance>,
        posteriors: Vec<Option<Vec<Array2<f32>>>>,
    ) -> Result<StackedTask<ParsingTask>> {
        if posteriors.len() != self.members.len() {
            return Err(Error::invalid(format!(
                "posteriors of {} members for an ensemble of {}",
                posteriors.len(),
                self.members.len()
            )));
        }
        let last = self.members.len() - 1;
        let mut instances = Some(instances);
        let mut tasks = Vec::with_capacity(self.members.len());
        for (k, (m, p)) in self.members.iter().zip(posteriors).enumerate() {
            // The last member takes the instances themselves, the others copies.
            let own = if k == last {
                instances.take().expect("taken once")
            } else {
                instances.clone().expect("not taken yet")
            };
            tasks.push(m.task_from(own, p)?);
        }
        StackedTask::new(tasks)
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
    /// Greedy decoding steps one batch per thread (of `threads`).
    pub fn parse(
        &self,
        task: &StackedTask<ParsingTask>,
        threads: usize,
        beam: usize,
    ) -> Result<Vec<DepTree>> {
        self.decode(task, threads, beam, |actor, all, roll_in, seed| {
            rollout(
                task,
                Some(actor),
                all,
                roll_in,
                Record::default(),
                seed,
                threads,
            )
        })
    }

    /// [`Self::parse`], greedy decoding in lockstep batches of `batch` sentences spread over
    /// Rayon's threads (the caller's pool; `threads` is the beam search's): the same parses,
    /// batch 1 decoding each sentence alone. A beam search decodes each sentence alone.
    pub fn parse_batched(
        &self,
        task: &StackedTask<ParsingTask>,
        threads: usize,
        beam: usize,
        batch: usize,
    ) -> Result<Vec<DepTree>> {
        self.decode(task, threads, beam, |actor, all, roll_in, seed| {
            let lengths = |i: usize| task.members()[0].instances()[i].len();
            let record = Record::default();
            rollout_batched(
                task,
                Some(actor),
                all,
                roll_in,
                record,
                seed,
                batch,
                lengths,
            )
        })
    }

    /// The parses of a beam search, or of the greedy roll-out `greedy(actor, instances,
    /// roll-in, seed)` runs.
    fn decode(
        &self,
        task: &StackedTask<ParsingTask>,
        threads: usize,
        beam: usize,
        greedy: impl FnOnce(
            &EnsembleActor<'_, NnActor<'_>>,
            &[usize],
            RollIn,
            u64,
        ) -> Result<Vec<Trajectory>>,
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
            .find(|m| m.training.config.train.algo() == crate::imitation::Algo::Random);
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
                crate::imitation::train::eval_roll_in(self.members[0].training.config.train.algo());
            let seed = random.map_or(0, |m| {
                crate::imitation::train::eval_seed(m.training.config.train.seed)
            });
            greedy(&actor, &all, roll_in, seed)?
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
                    first.step(&mut s, a)?;
                }
                first.tree(&s)
            })
            .collect()
    }
}

/// UAS, exact match over parses against their gold trees. Heads only: the algebra relations
/// (`arg`, `Sup`, `ROOT`, ...) have no subtypes, so neither LAS definition would change a
/// score, and none is a UD content relation, so CLAS, MLAS and BLEX have nothing to count.
pub fn score_parses(task: &ParsingTask, parses: &[DepTree]) -> Scores {
    let mut tally = Tally::default();
    for (inst, p) in task.instances().iter().zip(parses) {
        tally.add((1..=inst.len()).map(|d| Outcome::head_only(p.head(d) == inst.gold.head(d))));
    }
    tally.scores()
}
