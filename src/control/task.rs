//! The control task: an environment as a [`Task`], so that the learners that parse also
//! control, unchanged. A discrete environment's expert is a DQN whose network gives Q*(s, a);
//! a continuous one's (Hopper, Walker) a Gaussian policy whose mean is its action, and the
//! imitation core estimates Q* by rolling it out ([`crate::imitation::monte_carlo`]).
//!
//! An instance is a start state (the environment reset with the instance's seed). The
//! learner observes [`Env::observation`], the expert [`Env::expert_observation`] (the full
//! state on Acrobot-POMDP). Costs are −rewards. An episode ends where the environment ends it
//! or at the task's horizon H, whichever comes first (the paper imitates over H = 500 steps on
//! CartPole, 200 on Acrobot, 100 on Hopper and Walker: [`paper_horizon`]). A DQN's Q*(s, a) is
//! the cost so far minus the expert's Q(s, a): the expert's discounted cost-to-go, the paper's
//! Q* for its discrete control experiments (the advantages the learners read are differences
//! across actions, where the cost so far cancels).

pub use crate::control::expert::{ContinuousExpert, ControlExpert};
use crate::control::learned_expert::cost_to_go;
use crate::control::{Action, ActionSpace, Env};
use crate::imitation::policy::NnActor;
use crate::imitation::rollout::{rollout, score, Record, RollIn, Trajectory};
use crate::imitation::task::{
    ActionSpace as TaskActions, Episodes, Expert, Observation, Outcome, Score,
};
use crate::imitation::train::{train, IterationRecord, Splits, TrainOptions, TrainOutcome};
use crate::imitation::{CheckedConfig, PolicyKind};
use crate::nn::Model;
use crate::{Error, Result};
use ndarray::ArrayView2;

/// Seeds of each split's start states, apart from each other and from DQN's episodes.
pub const TRAIN_SEEDS: u64 = 0x7a11_0000_0000;
pub const VALIDATION_SEEDS: u64 = 0x7a12_0000_0000;
pub const TEST_SEEDS: u64 = 0x7a13_0000_0000;

/// The paper's imitation horizon H for an environment (its Sec. 6.1): 500 on CartPole (and
/// its partially observed variant, Appendix K), 200
/// on Acrobot and Acrobot-POMDP, 100 on Hopper and Walker; `None` for an unknown name.
pub fn paper_horizon(env: &str) -> Option<usize> {
    Some(match env {
        "CartPole-v1" | "CartPole-POMDP" => 500,
        "Acrobot-v1" | "Acrobot-POMDP" => 200,
        "Hopper" | "Walker" => 100,
        _ => return None,
    })
}

pub struct ControlTask<E> {
    env: E,
    expert: ControlExpert,
    seeds: Vec<u64>,
    space: TaskActions,
    obs_dim: usize,
    horizon: usize,
}

/// An episode in progress.
#[derive(Clone)]
pub struct ControlState<E> {
    env: E,
    cost: f64,
    steps: usize,
    done: bool,
}

impl<E: Env> ControlState<E> {
    /// The environment as the episode left it.
    pub fn env(&self) -> &E {
        &self.env
    }

    /// The episode's summed cost so far.
    pub fn cost(&self) -> f64 {
        self.cost
    }
}

impl<E: Env + Clone + Sync> ControlTask<E> {
    /// `instances` start states from seeds `first, first + 1, ...`, over the environment's own
    /// time limit (see [`with_horizon`](Self::with_horizon)); the expert must have been
    /// trained on this environment (or on the fully observed one under it).
    pub fn new(
        env: E,
        expert: impl Into<ControlExpert>,
        first: u64,
        instances: usize,
    ) -> Result<Self> {
        let expert = expert.into();
        if !super::expert_serves(expert.env_name(), env.name()) {
            return Err(Error::invalid(format!(
                "the expert was trained on {}, not {}",
                expert.env_name(),
                env.name()
            )));
        }
        let space = match (env.action_space(), &expert) {
            (ActionSpace::Discrete { n }, ControlExpert::Dqn(e)) if e.actions == n => {
                TaskActions::Discrete(n)
            }
            (ActionSpace::Discrete { n }, ControlExpert::Learned(e)) if e.actions() == n => {
                TaskActions::Discrete(n)
            }
            (ActionSpace::Discrete { n }, ControlExpert::Dqn(_) | ControlExpert::Learned(_)) => {
                let has = match &expert {
                    ControlExpert::Dqn(e) => e.actions,
                    ControlExpert::Learned(e) => e.actions(),
                    ControlExpert::Continuous(_) => unreachable!("matched as discrete"),
                };
                return Err(Error::invalid(format!(
                    "the expert has {has} actions, {} has {n}",
                    env.name()
                )));
            }
            (ActionSpace::Continuous { low, high }, ControlExpert::Continuous(e))
                if e.action_dim() == low.len() =>
            {
                TaskActions::Continuous {
                    low: low.iter().map(|&v| v as f32).collect(),
                    high: high.iter().map(|&v| v as f32).collect(),
                }
            }
            (ActionSpace::Continuous { low, .. }, ControlExpert::Continuous(e)) => {
                return Err(Error::invalid(format!(
                    "the expert's actions have {} components, {}'s {}",
                    e.action_dim(),
                    env.name(),
                    low.len()
                )))
            }
            (space, _) => {
                return Err(Error::invalid(format!(
                    "{}'s actions are {}, its expert's are not",
                    env.name(),
                    if matches!(space, ActionSpace::Continuous { .. }) {
                        "continuous"
                    } else {
                        "discrete"
                    }
                )))
            }
        };
        if instances == 0 {
            return Err(Error::invalid("a control task needs at least one instance"));
        }
        let mut probe = env.clone();
        probe.reset(first);
        if probe.expert_observation().len() != expert.obs_dim() {
            return Err(Error::invalid(format!(
                "the expert reads {} values, {} gives its expert {}",
                expert.obs_dim(),
                env.name(),
                probe.expert_observation().len()
            )));
        }
        let obs_dim = probe.observation_dim();
        Ok(ControlTask {
            horizon: env.max_episode_steps(),
            env,
            expert,
            seeds: (0..instances as u64).map(|i| first + i).collect(),
            space,
            obs_dim,
        })
    }

    /// Ends every episode after at most `horizon` steps (the environment may end it sooner).
    pub fn with_horizon(mut self, horizon: usize) -> Result<Self> {
        if horizon == 0 {
            return Err(Error::invalid("the horizon must be at least one step"));
        }
        self.horizon = horizon;
        Ok(self)
    }

    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Takes one environment step and keeps the episode's books.
    fn advance(&self, s: &mut ControlState<E>, action: Action<'_>) -> Result<f64> {
        if s.done {
            return Err(Error::invalid("a step after the end of the episode"));
        }
        let step = s.env.step(action)?;
        s.cost += step.cost;
        s.steps += 1;
        s.done = step.terminated || step.truncated || s.steps >= self.horizon;
        Ok(step.cost)
    }
}

impl<E: Env + Clone + Sync> Episodes for ControlTask<E> {
    type State = ControlState<E>;

    fn len(&self) -> usize {
        self.seeds.len()
    }

    fn num_actions(&self) -> usize {
        match self.space {
            TaskActions::Discrete(n) => n,
            TaskActions::Continuous { .. } => 0,
        }
    }

    fn action_space(&self) -> TaskActions {
        self.space.clone()
    }

    /// Instance `i` always starts from the same state: its own seed decides it.
    fn reset(&self, i: usize, _seed: u64) -> Self::State {
        let mut env = self.env.clone();
        env.reset(self.seeds[i]);
        ControlState {
            env,
            cost: 0.0,
            steps: 0,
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
        let n = self.num_actions();
        if action >= n {
            return Err(Error::invalid(format!(
                "action {action} is outside the {n} of the environment"
            )));
        }
        self.advance(s, Action::Discrete(action))
    }

    fn step_continuous(&self, s: &mut Self::State, action: &[f32]) -> Result<f64> {
        if !self.space.is_continuous() {
            return Err(Error::invalid(format!(
                "{}'s actions are discrete",
                self.env.name()
            )));
        }
        let a: Vec<f64> = action.iter().map(|&v| v as f64).collect();
        self.advance(s, Action::Continuous(&a))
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
    /// The DQN's greedy action; a continuous task has no action table, and the core asks its
    /// expert through [`expert_continuous`](Expert::expert_continuous) only (0 here).
    fn expert_action(&self, s: &Self::State) -> usize {
        match &self.expert {
            ControlExpert::Dqn(e) => e.act(&s.env.expert_observation()),
            // Validated at load against the environment's observation, so it cannot fail;
            // were it to, an out-of-range action makes the step an error.
            ControlExpert::Learned(e) => e.act(&s.env.expert_observation()).unwrap_or(usize::MAX),
            ControlExpert::Continuous(_) => 0,
        }
    }

    /// The DQN's Q-values as costs, or a learned expert's measured cost-to-go; a continuous
    /// task's `out` is empty.
    fn expert_q(&self, s: &Self::State, out: &mut [f32]) {
        match &self.expert {
            ControlExpert::Dqn(e) => {
                let q = e.q(&s.env.expert_observation());
                for (o, v) in out.iter_mut().zip(q) {
                    *o = s.cost as f32 - v;
                }
            }
            ControlExpert::Learned(e) => {
                for (a, o) in out.iter_mut().enumerate() {
                    // NaN where the roll-out fails, which the learners' finiteness checks stop.
                    *o = cost_to_go(self, e, s, a).map_or(f32::NAN, |c| c as f32);
                }
            }
            ControlExpert::Continuous(_) => {}
        }
    }

    fn expert_continuous(&self, s: &Self::State, out: &mut [f32]) -> Result<()> {
        let ControlExpert::Continuous(e) = &self.expert else {
            return Err(Error::invalid(format!(
                "{}'s expert answers discrete actions",
                self.env.name()
            )));
        };
        let a = e.act(&s.env.expert_observation());
        if a.len() != out.len() {
            return Err(Error::invalid(format!(
                "the expert gave {} action components, the task takes {}",
                a.len(),
                out.len()
            )));
        }
        if let Some(i) = a.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "the expert's action component {i} is {}",
                a[i]
            )));
        }
        for (o, v) in out.iter_mut().zip(a) {
            *o = v as f32;
        }
        Ok(())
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

/// The three splits of one environment, each over `horizon` steps (`None`: the
/// environment's own limit).
pub fn control_splits<E: Env + Clone + Sync>(
    env: &E,
    expert: impl Into<ControlExpert>,
    sizes: ControlSplitSizes,
    horizon: Option<usize>,
) -> Result<[ControlTask<E>; 3]> {
    let expert = expert.into();
    let split = |first, n| -> Result<ControlTask<E>> {
        let t = ControlTask::new(env.clone(), expert.clone(), first, n)?;
        match horizon {
            Some(h) => t.with_horizon(h),
            None => Ok(t),
        }
    };
    Ok([
        split(TRAIN_SEEDS, sizes.train)?,
        split(VALIDATION_SEEDS, sizes.validation)?,
        split(TEST_SEEDS, sizes.test)?,
    ])
}

/// The expert's own episodes on a split (its greedy action at every step).
fn expert_episodes<E: Env + Clone + Sync>(
    task: &ControlTask<E>,
    threads: usize,
) -> Result<Vec<Trajectory>> {
    let all: Vec<usize> = (0..task.len()).collect();
    rollout::<_, NnActor>(
        task,
        None,
        &all,
        RollIn::Mixture { alpha: 1.0 },
        Record::default(),
        0,
        threads,
    )
}

/// The expert's own mean return on a split (its greedy action at every step).
pub fn expert_return<E: Env + Clone + Sync>(task: &ControlTask<E>, threads: usize) -> Result<f64> {
    Ok(score(task, &expert_episodes(task, threads)?))
}

/// The mean forward distance of the torso over recorded episodes, for the locomotion robots
/// (`None` elsewhere): each episode is replayed from its start to read the robot's position.
pub fn mean_distance<E: Env + Clone + Sync>(
    task: &ControlTask<E>,
    trajectories: &[Trajectory],
) -> Result<Option<f64>> {
    let mut total = 0.0;
    for t in trajectories {
        let mut s = task.reset(t.instance, t.reset_seed);
        let Some(x0) = s.env.forward_position() else {
            return Ok(None);
        };
        for step in 0..t.len() {
            match &t.vectors {
                Some(v) => task.step_continuous(&mut s, v.row(step).as_slice().expect("rows"))?,
                None => task.step(&mut s, t.actions[step])?,
            };
        }
        total += s.env.forward_position().unwrap_or(x0) - x0;
    }
    Ok(Some(total / trajectories.len().max(1) as f64))
}

/// What [`train_control`] returns beside the training outcome.
pub struct ControlRun {
    pub outcome: TrainOutcome,
    pub model: Model,
    /// The task's horizon H.
    pub horizon: usize,
    /// The expert's return on the validation and test starts.
    pub expert_validation: f64,
    pub expert_test: f64,
    /// Mean forward distance on the test starts of the policy kept and of the expert (the
    /// locomotion robots: their alive bonus compresses returns).
    pub distance_test: Option<(f64, f64)>,
}

/// Trains a policy for `env` by `cfg`'s learner with `expert` as the expert, on the default
/// splits over `horizon` steps (`None`: the paper's for the environment); the model file
/// records the environment, the horizon and the config.
pub fn train_control<E: Env + Clone + Sync>(
    env: &E,
    expert: impl Into<ControlExpert>,
    horizon: Option<usize>,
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
    let horizon = horizon.or_else(|| paper_horizon(env.name()));
    let [train_task, validation, test] =
        control_splits(env, expert, ControlSplitSizes::default(), horizon)?;
    let policy = cfg
        .algo
        .trained_architecture(cfg.policy.architecture(&train_task)?, cfg.iterations)
        .build::<f32>()?;
    crate::imitation::memory::check_training_memory(cfg, policy.num_params())?;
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
    let actions = match train_task.action_space() {
        TaskActions::Discrete(n) => (0..n).map(|a| a.to_string()).collect(),
        TaskActions::Continuous { low, .. } => (0..low.len()).map(|d| format!("a{d}")).collect(),
    };
    let training = serde_json::json!({
        "env": env.name(),
        "horizon": train_task.horizon(),
        "config": cfg.get(),
    });
    let model = Model::new(
        policy.as_ref(),
        outcome.best_params.clone(),
        &format!("control-{}", env.name()),
        actions,
        training,
    )?;
    let expert_test_episodes = expert_episodes(&test, cfg.threads)?;
    let learner_test_episodes = {
        let all: Vec<usize> = (0..test.len()).collect();
        let actor = NnActor {
            policy: policy.as_ref(),
            params: &outcome.best_params,
        };
        rollout(
            &test,
            Some(&actor),
            &all,
            RollIn::Greedy,
            Record::default(),
            0,
            cfg.threads,
        )?
    };
    let distance_test = match (
        mean_distance(&test, &learner_test_episodes)?,
        mean_distance(&test, &expert_test_episodes)?,
    ) {
        (Some(l), Some(e)) => Some((l, e)),
        _ => None,
    };
    Ok(ControlRun {
        horizon: train_task.horizon(),
        expert_validation: expert_return(&validation, cfg.threads)?,
        expert_test: score(&test, &expert_test_episodes),
        distance_test,
        outcome,
        model,
    })
}
