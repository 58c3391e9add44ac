//! Parsers deciding together, and the scores of parses.

use super::model::ParsingModel;
use crate::algebra::dataset::{Dataset, Split};
use crate::error::{Error, Result};
use crate::imitation::ensemble::{EnsembleActor, StackedTask};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout, Record};
use crate::imitation::task::prelude::*;
use crate::parsing::eval::{Scores, Tally};
use crate::parsing::tree::DepTree;
use crate::parsing::{ParseInstance, ParsingTask};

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
                    first.step(&mut s, a)?;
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
