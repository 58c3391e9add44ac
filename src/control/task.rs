//! The control task: a discrete-action environment as a [`Task`], with a DQN expert whose
//! network gives Q*(s, a), so that the learners that parse also control, unchanged.
//!
//! An instance is a start state (the environment reset with the instance's seed). The
//! learner observes [`Env::observation`], the expert [`Env::expert_observation`] (the full
//! state on Acrobot-POMDP). Costs are −rewards. Q*(s, a) is the cost so far minus the
//! expert's Q(s, a): the expert's discounted cost-to-go, the paper's Q* for its control
//! experiments (the advantages the learners read are differences across actions, where the
//! cost so far cancels).

use crate::control::dqn::DqnExpert;
use crate::control::{Action, ActionSpace, Env};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout, score, Record, RollIn};
use crate::imitation::task::{Episodes, Expert, Observation, Outcome, Score};
use crate::imitation::train::{train, IterationRecord, Splits, TrainOptions, TrainOutcome};
use crate::imitation::{CheckedConfig, PolicyKind};
use crate::nn::Model;
use crate::{Error, Result};
use ndarray::ArrayView2;
use std::sync::Arc;

/// Seeds of each split's start states, apart from each other and from DQN's episodes.
pub const TRAIN_SEEDS: u64 = 0x7a11_0000_0000;
pub const VALIDATION_SEEDS: u64 = 0x7a12_0000_0000;
pub const TEST_SEEDS: u64 = 0x7a13_0000_0000;

pub struct ControlTask<E> {
    env: E,
    expert: Arc<DqnExpert>,
    seeds: Vec<u64>,
    actions: usize,
    obs_dim: usize,
}

/// An episode in progress.
#[derive(Clone)]
pub struct ControlState<E> {
    env: E,
    cost: f64,
    done: bool,
}

impl<E: Env + Clone + Sync> ControlTask<E> {
    /// `instances` start states from seeds `first, first + 1, ...`; the expert must have been
    /// trained on this environment.
    pub fn new(env: E, expert: Arc<DqnExpert>, first: u64, instances: usize) -> Result<Self> {
        let actions = match env.action_space() {
            ActionSpace::Discrete { n } => n,
            ActionSpace::Continuous { .. } => {
                return Err(Error::invalid(format!(
                    "{}: the control task needs discrete actions",
                    env.name()
                )))
            }
        };
        if expert.env != env.name() {
            return Err(Error::invalid(format!(
                "the expert was trained on {}, not {}",
                expert.env,
                env.name()
            )));
        }
        if expert.actions != actions {
            return Err(Error::invalid(format!(
                "the expert has {} actions, {} has {actions}",
                expert.actions,
                env.name()
            )));
        }
        if instances == 0 {
            return Err(Error::invalid("a control task needs at least one instance"));
        }
        let mut probe = env.clone();
        probe.reset(first);
        if probe.expert_observation().len() != expert.obs_dim {
            return Err(Error::invalid(format!(
                "the expert reads {} values, {} gives its expert {}",
                expert.obs_dim,
                env.name(),
                probe.expert_observation().len()
            )));
        }
        let obs_dim = probe.observation_dim();
        Ok(ControlTask {
            env,
            expert,
            seeds: (0..instances as u64).map(|i| first + i).collect(),
            actions,
            obs_dim,
        })
    }
}

impl<E: Env + Clone + Sync> Episodes for ControlTask<E> {
    type State = ControlState<E>;

    fn len(&self) -> usize {
        self.seeds.len()
    }

    fn num_actions(&self) -> usize {
        self.actions
    }

    /// Instance `i` always starts from the same state: its own seed decides it.
    fn reset(&self, i: usize, _seed: u64) -> Self::State {
        let mut env = self.env.clone();
        env.reset(self.seeds[i]);
        ControlState {
            env,
            cost: 0.0,
            done: false,
        }
    }

    fn legal(&self, _s: &Self::State, out: &mut [bool]) {
        out.fill(true);
    }

    fn is_done(&self, s: &Self::State) -> bool {
        s.done
    }

    fn step(&self, s: &mut Self::State, action: usize) -> Result<f64> {
        if s.done {
            return Err(Error::invalid("a step after the end of the episode"));
        }
        if action >= self.actions {
            return Err(Error::invalid(format!(
                "action {action} is outside the {} of the environment",
                self.actions
            )));
        }
        let step = s.env.step(Action::Discrete(action))?;
        s.cost += step.cost;
        s.done = step.terminated || step.truncated;
        Ok(step.cost)
    }
}

impl<E: Env + Clone + Sync> Observation for ControlTask<E> {
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn context_dim(&self) -> usize {
        0
    }

    fn context<'a>(&'a self, _s: &'a Self::State) -> Option<ArrayView2<'a, f32>> {
        None
    }

    fn observe(&self, s: &Self::State, out: &mut [f32]) {
        for (o, v) in out.iter_mut().zip(s.env.observation()) {
            *o = v as f32;
        }
    }
}

impl<E: Env + Clone + Sync> Expert for ControlTask<E> {
    fn expert_action(&self, s: &Self::State) -> usize {
        self.expert.act(&s.env.expert_observation())
    }

    fn expert_q(&self, s: &Self::State, out: &mut [f32]) {
        let q = self.expert.q(&s.env.expert_observation());
        for (o, v) in out.iter_mut().zip(q) {
            *o = s.cost as f32 - v;
        }
    }
}

impl<E: Env + Clone + Sync> Score for ControlTask<E> {
    fn outcome(&self, s: &Self::State) -> Outcome {
        Outcome {
            cost: s.cost,
            size: 1.0,
        }
    }

    fn metric_name(&self) -> &'static str {
        "return"
    }

    /// Mean undiscounted return (−cost) per episode.
    fn metric(&self, outcomes: &[Outcome]) -> f64 {
        if outcomes.is_empty() {
            return f64::NAN;
        }
        -outcomes.iter().map(|o| o.cost).sum::<f64>() / outcomes.len() as f64
    }
}

/// Start states per split: training episodes draw from `train`, the policy kept is the best on
/// `validation`, and `test` reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ControlSplitSizes {
    pub train: usize,
    pub validation: usize,
    pub test: usize,
}

impl Default for ControlSplitSizes {
    fn default() -> Self {
        ControlSplitSizes {
            train: 500,
            validation: 20,
            test: 100,
        }
    }
}

/// The three splits of one environment.
pub fn control_splits<E: Env + Clone + Sync>(
    env: &E,
    expert: Arc<DqnExpert>,
    sizes: ControlSplitSizes,
) -> Result<[ControlTask<E>; 3]> {
    Ok([
        ControlTask::new(env.clone(), expert.clone(), TRAIN_SEEDS, sizes.train)?,
        ControlTask::new(
            env.clone(),
            expert.clone(),
            VALIDATION_SEEDS,
            sizes.validation,
        )?,
        ControlTask::new(env.clone(), expert, TEST_SEEDS, sizes.test)?,
    ])
}

/// The expert's own mean return on a split (its greedy action at every step).
pub fn expert_return<E: Env + Clone + Sync>(task: &ControlTask<E>, threads: usize) -> Result<f64> {
    let all: Vec<usize> = (0..task.len()).collect();
    let t = rollout::<_, NnActor>(
        task,
        None,
        &all,
        RollIn::Mixture { alpha: 1.0 },
        Record::default(),
        0,
        threads,
    )?;
    Ok(score(task, &t))
}

/// What [`train_control`] returns beside the training outcome.
pub struct ControlRun {
    pub outcome: TrainOutcome,
    pub model: Model,
    /// The expert's return on the validation and test starts.
    pub expert_validation: f64,
    pub expert_test: f64,
}

/// Trains a policy for `env` by `cfg`'s learner with `expert` as the expert, on the default
/// splits; the model file records the environment and the config.
pub fn train_control<E: Env + Clone + Sync>(
    env: &E,
    expert: Arc<DqnExpert>,
    cfg: &CheckedConfig,
    options: &TrainOptions,
    on_record: impl FnMut(&IterationRecord),
) -> Result<ControlRun> {
    if matches!(
        cfg.policy,
        PolicyKind::Seq2Seq { .. } | PolicyKind::Bilstm { .. }
    ) {
        return Err(Error::invalid(format!(
            "{}: a control task has no input sequence for a {} policy (use --policy mlp or linear)",
            env.name(),
            cfg.policy.name()
        )));
    }
    let [train_task, validation, test] = control_splits(env, expert, ControlSplitSizes::default())?;
    let policy = cfg.policy.architecture(&train_task)?.build::<f32>()?;
    let init = policy.init_params(cfg.seed);
    let outcome = train(
        cfg,
        policy.as_ref(),
        init,
        Splits {
            train: &train_task,
            train_scored: &train_task,
            validation: &validation,
            test: &test,
        },
        options,
        on_record,
    )?;
    let actions = (0..train_task.num_actions())
        .map(|a| a.to_string())
        .collect();
    let training = serde_json::json!({
        "env": env.name(),
        "config": cfg.get(),
    });
    let model = Model::new(
        policy.as_ref(),
        outcome.best_params.clone(),
        &format!("control-{}", env.name()),
        actions,
        training,
    )?;
    Ok(ControlRun {
        expert_validation: expert_return(&validation, cfg.threads)?,
        expert_test: expert_return(&test, cfg.threads)?,
        outcome,
        model,
    })
}
