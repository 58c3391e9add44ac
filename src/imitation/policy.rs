//! The bridge between `nn` policies and the learners: rolling a policy out step by step, and
//! packing recorded trajectories into the padded batches its backward pass reads.

use super::rollout::{Actor, Trajectory};
use super::task::{ActionSpace, Task};
use crate::error::{Error, Result};
use crate::nn::{
    Action, Actions, Architecture, Context, DistBatch, Episode, EpisodeBatch, HeadConfig,
    MlpPolicyConfig, Policy, RecurrentPolicyConfig, Seq2SeqConfig, StepState,
};
use ndarray::{Array2, Array3, ArrayView2};

/// A policy with its current parameters, as a rollout [`Actor`].
pub struct NnActor<'a> {
    pub policy: &'a dyn Policy<f32>,
    pub params: &'a [f32],
}

impl Actor for NnActor<'_> {
    type Memory = StepState<f32>;

    fn start(&self, contexts: &[Option<ArrayView2<'_, f32>>]) -> Result<StepState<f32>> {
        let ctx = match self.policy.context_dim() {
            Some(_) => {
                let seqs = contexts
                    .iter()
                    .map(|c| {
                        c.ok_or_else(|| {
                            Error::invalid("this policy needs an input sequence per episode")
                        })
                    })
                    .collect::<Result<Vec<_>>>()?;
                Some(Context::new(&seqs)?)
            }
            None => None,
        };
        self.policy.start(self.params, contexts.len(), ctx.as_ref())
    }

    fn probs(
        &self,
        memory: &mut StepState<f32>,
        obs: ArrayView2<'_, f32>,
        legal: ArrayView2<'_, bool>,
    ) -> Result<Array2<f32>> {
        match self.policy.step(self.params, memory, obs, Some(legal))? {
            DistBatch::Categorical { probs, .. } => Ok(probs.index_axis_move(ndarray::Axis(0), 0)),
            DistBatch::Gaussian { .. } => {
                Err(Error::invalid("a discrete task needs a categorical policy"))
            }
        }
    }

    fn select(&self, memory: &StepState<f32>, rows: &[usize]) -> Result<StepState<f32>> {
        if let Some(&r) = rows.iter().find(|&&r| r >= memory.batch) {
            return Err(Error::invalid(format!(
                "row {r} of a batch of {}",
                memory.batch
            )));
        }
        Ok(StepState {
            batch: rows.len(),
            hc: memory.hc.as_ref().map(|(h, c)| {
                (
                    h.select(ndarray::Axis(0), rows),
                    c.select(ndarray::Axis(0), rows),
                )
            }),
            memory: memory.memory.as_ref().map(|(m, lengths)| {
                (
                    m.select(ndarray::Axis(1), rows),
                    rows.iter().map(|&r| lengths[r]).collect(),
                )
            }),
        })
    }

    fn gaussian(
        &self,
        memory: &mut StepState<f32>,
        obs: ArrayView2<'_, f32>,
    ) -> Result<(Array2<f32>, Vec<f32>)> {
        match self.policy.step(self.params, memory, obs, None)? {
            DistBatch::Gaussian { mean, log_std } => {
                Ok((mean.index_axis_move(ndarray::Axis(0), 0), log_std.to_vec()))
            }
            DistBatch::Categorical { .. } => Err(Error::invalid(
                "a continuous task needs a Gaussian policy, not a categorical one",
            )),
        }
    }
}

/// The Gaussian head's initial log-standard deviation on a continuous task (the paper's
/// policies start from a behaviour-cloned mean; an initial std of e^-0.5 explores around it).
pub const INIT_LOG_STD: f64 = -0.5;

/// The architectures a parsing (or any discrete) task can be trained with.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum PolicyKind {
    /// The paper's dual-LSTM: an encoder over the input sequence initialises the decoder.
    /// `attention` (beyond the paper): the decoder also attends over the encoder's states.
    Seq2Seq {
        hidden: usize,
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        attention: bool,
    },
    /// Beyond the paper: the dual-LSTM with a bidirectional encoder, whose states at the
    /// positions of the observed items the decoder reads (Kiperwasser & Goldberg 2016);
    /// `attention` as for seq2seq, over both encoders' states.
    Bilstm {
        hidden: usize,
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        attention: bool,
    },
    /// Reactive MLP with ReLU hidden layers.
    Mlp { hidden: Vec<usize> },
    /// One LSTM over the observation history, a linear head on its state: for partial
    /// observations (the paper's Acrobot-POMDP policy, 32 units).
    Lstm { hidden: usize },
    /// One GRU over the observation history, a linear head on its state (the paper's
    /// partially observable CartPole policy, Appendix K).
    Gru { hidden: usize },
    /// A linear softmax classifier (no hidden layer).
    Linear,
}

impl PolicyKind {
    pub fn name(&self) -> &'static str {
        match self {
            PolicyKind::Seq2Seq { .. } => "seq2seq",
            PolicyKind::Bilstm { .. } => "bilstm",
            PolicyKind::Mlp { .. } => "mlp",
            PolicyKind::Lstm { .. } => "lstm",
            PolicyKind::Gru { .. } => "gru",
            PolicyKind::Linear => "linear",
        }
    }

    /// The default settings of the policy `train --policy NAME` picks: 64 LSTM units, the
    /// paper's 1000 ReLU units for the MLP, its 32 units for the recurrent control policies.
    pub fn named(name: &str) -> Option<PolicyKind> {
        Some(match name {
            "seq2seq" => PolicyKind::Seq2Seq {
                hidden: 64,
                attention: false,
            },
            "bilstm" => PolicyKind::Bilstm {
                hidden: 64,
                attention: false,
            },
            "mlp" => PolicyKind::Mlp { hidden: vec![1000] },
            "lstm" => PolicyKind::Lstm { hidden: 32 },
            "gru" => PolicyKind::Gru { hidden: 32 },
            "linear" => PolicyKind::Linear,
            _ => return None,
        })
    }

    /// The architecture for `task`'s dimensions.
    pub fn architecture<T: Task>(&self, task: &T) -> Result<Architecture> {
        let head = match task.action_space() {
            ActionSpace::Discrete(actions) => HeadConfig::Categorical { actions },
            ActionSpace::Continuous { low, .. } => HeadConfig::Gaussian {
                dim: low.len(),
                init_log_std: INIT_LOG_STD,
            },
        };
        Ok(match self {
            PolicyKind::Seq2Seq { hidden, attention }
            | PolicyKind::Bilstm { hidden, attention } => {
                if task.context_dim() == 0 {
                    return Err(Error::invalid(
                        "a seq2seq policy needs a task with an input sequence",
                    ));
                }
                let pointers = match self {
                    PolicyKind::Bilstm { .. } if task.pointers() == 0 => {
                        return Err(Error::invalid(
                            "a bilstm policy needs a task whose observations give the items' \
                             positions",
                        ))
                    }
                    PolicyKind::Bilstm { .. } => task.pointers(),
                    _ => 0,
                };
                Architecture::Seq2Seq(Seq2SeqConfig {
                    context_dim: task.context_dim(),
                    obs_dim: task.obs_dim(),
                    hidden: *hidden,
                    head,
                    pointers,
                    attention: *attention,
                    embedding: None,
                })
            }
            PolicyKind::Mlp { hidden } => Architecture::Mlp(MlpPolicyConfig {
                obs_dim: task.obs_dim(),
                hidden: hidden.clone(),
                activation: crate::nn::Activation::Relu,
                head,
            }),
            PolicyKind::Lstm { hidden } => Architecture::Lstm(RecurrentPolicyConfig {
                obs_dim: task.obs_dim(),
                hidden: *hidden,
                head,
            }),
            PolicyKind::Gru { hidden } => Architecture::Gru(RecurrentPolicyConfig {
                obs_dim: task.obs_dim(),
                hidden: *hidden,
                head,
            }),
            PolicyKind::Linear => Architecture::Mlp(MlpPolicyConfig {
                obs_dim: task.obs_dim(),
                hidden: Vec::new(),
                activation: crate::nn::Activation::Relu,
                head,
            }),
        })
    }
}

/// Pads trajectories into a batch; `context` when the policy reads input sequences.
pub fn episode_batch(trajectories: &[&Trajectory], context: bool) -> Result<EpisodeBatch<f32>> {
    let episodes: Vec<Episode<f32>> = trajectories
        .iter()
        .map(|t| Episode {
            context: if context { t.context.clone() } else { None },
            obs: t.obs.clone(),
            // A continuous task has no legal mask (a Gaussian head takes none).
            legal: (!t.is_continuous()).then(|| t.legal.clone()),
        })
        .collect();
    EpisodeBatch::new(&episodes)
}

/// Actions per trajectory, padded to the batch; `labels` picks which (taken or expert).
pub fn actions(trajectories: &[&Trajectory], expert: bool) -> Result<Actions<f32>> {
    let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
    let eps: Vec<Vec<Action<f32>>> = trajectories
        .iter()
        .map(|t| {
            if t.is_continuous() {
                let v = if expert {
                    t.expert_vectors
                        .as_ref()
                        .ok_or_else(|| Error::invalid("expert actions were not recorded"))?
                } else {
                    t.vectors.as_ref().expect("a continuous trajectory")
                };
                return Ok(v
                    .rows()
                    .into_iter()
                    .map(|r| Action::Continuous(r.to_vec()))
                    .collect());
            }
            let a = if expert {
                t.expert_actions
                    .as_ref()
                    .ok_or_else(|| Error::invalid("expert actions were not recorded"))?
            } else {
                &t.actions
            };
            Ok(a.iter().map(|&k| Action::Discrete(k)).collect())
        })
        .collect::<Result<_>>()?;
    Actions::from_episodes(&eps, t_max)
}

/// The learner's proposed action vectors of continuous trajectories, padded to the batch (see
/// [`Trajectory::proposals`]).
pub fn proposals(trajectories: &[&Trajectory]) -> Result<Actions<f32>> {
    let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
    let eps: Vec<Vec<Action<f32>>> = trajectories
        .iter()
        .map(|t| {
            let p = t.proposals.as_ref().ok_or_else(|| {
                Error::invalid("the learner's proposals were not recorded (a mixture roll-in)")
            })?;
            Ok(p.rows()
                .into_iter()
                .map(|r| Action::Continuous(r.to_vec()))
                .collect())
        })
        .collect::<Result<_>>()?;
    Actions::from_episodes(&eps, t_max)
}

/// Advantages A*(s, a) of every action, `(T, B, A)`, zero on padding and illegal actions.
///
/// With `entropy` tau > 0, tau log pi(a|s) is added to each legal action's advantage: the
/// gradient of sum_a pi(a|s) (A(s, a) + tau log pi(a|s)) with the bracket held fixed equals the
/// gradient of sum_a pi A - tau H(pi), so this adds an entropy bonus to Eq. 7 without another
/// pass. It keeps the softmax from saturating on a wrong action, where the expected-advantage
/// gradient pi (1 - pi) vanishes (measured: `tests/learn_train.rs`).
pub fn advantages(
    trajectories: &[&Trajectory],
    actions: usize,
    entropy: f32,
) -> Result<Array3<f32>> {
    let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
    let mut out = Array3::zeros((t_max, trajectories.len(), actions));
    for (b, t) in trajectories.iter().enumerate() {
        let mut a = t
            .advantages()
            .ok_or_else(|| Error::invalid("expert Q values were not recorded"))?;
        if entropy > 0.0 {
            let p = t.probs.as_ref().ok_or_else(|| {
                Error::invalid("an entropy bonus needs the learner's probabilities")
            })?;
            ndarray::Zip::from(&mut a)
                .and(p)
                .and(&t.legal)
                .for_each(|a, &p, &l| {
                    if l && p > 0.0 {
                        *a += entropy * p.ln();
                    }
                });
        }
        out.slice_mut(ndarray::s![..t.len(), b, ..]).assign(&a);
    }
    Ok(out)
}

/// A `(T, B)` array from per-trajectory step values, zero on padding.
pub fn per_step(trajectories: &[&Trajectory], values: &[Vec<f32>]) -> Array2<f32> {
    let t_max = trajectories.iter().map(|t| t.len()).max().unwrap_or(0);
    let mut out = Array2::zeros((t_max, trajectories.len()));
    for (b, v) in values.iter().enumerate() {
        for (t, &x) in v.iter().enumerate() {
            out[[t, b]] = x;
        }
    }
    out
}

/// Inverted dropout of rate `p` on `batch`'s input features, in place: each value of the
/// observations (past the leading pointer positions of a seq2seq policy, which index the
/// encoder and are not features) and of the encoder's input sequence (past its leading
/// embedding ids, likewise) is zeroed with probability `p`, the rest scaled by `1 / (1 - p)`.
/// Seeded; `p = 0` leaves it as it is.
pub fn input_dropout(policy: &dyn Policy<f32>, batch: &mut EpisodeBatch<f32>, p: f64, seed: u64) {
    use rand::{RngExt, SeedableRng};
    if p <= 0.0 {
        return;
    }
    let (pointers, ids) = match policy.architecture() {
        Architecture::Seq2Seq(c) => (c.pointers, c.embedding.map_or(0, |e| e.tables.len())),
        _ => (0, 0),
    };
    let keep = 1.0 / (1.0 - p) as f32;
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut drop = |v: &mut f32| {
        *v = if rng.random_bool(p) { 0.0 } else { *v * keep };
    };
    batch
        .obs
        .slice_mut(ndarray::s![.., .., pointers..])
        .iter_mut()
        .for_each(&mut drop);
    if let Some(c) = batch.context.as_mut() {
        // A context narrower than the ids is the forward pass's error to report, not a panic.
        let ids = ids.min(c.seq.dim().2);
        c.seq
            .slice_mut(ndarray::s![.., .., ids..])
            .iter_mut()
            .for_each(&mut drop);
    }
}
