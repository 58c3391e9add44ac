//! Ensembles: several trained policies deciding together, each reading its own view of the
//! same episodes.
//!
//! Members may read different observations of one problem (parsers trained with different
//! symbol recognizers, feature sets or architectures), so the ensemble is two pieces written
//! against the task interface, not against parsing:
//! - [`StackedTask`] runs its member tasks in lockstep over the same instances and actions; its
//!   observation (and input sequence) is the members' side by side;
//! - [`EnsembleActor`] hands each member policy its own columns and combines their action
//!   distributions by the mean of their log-probabilities (a product of experts, renormalised
//!   over the legal actions), so one confident member is not outvoted by averaging noise.
//!
//! Both plug into [`super::rollout::rollout`] unchanged, so greedy decoding, evaluation and
//! parsing serve an ensemble exactly as they serve one policy.

use super::rollout::Actor;
use super::task::{Episodes, Expert, Observation, Outcome, Score, Task};
use crate::error::{Error, Result};
use ndarray::{s, Array2, ArrayView2};

/// Member tasks over the same instances, stepped together with the same actions. Legality,
/// costs, the expert and outcomes are the first member's (they agree: the members differ only
/// in what they observe).
///
/// The members' input sequences are joined once, at construction, from each instance's start
/// state: a member task's input sequence must depend on the instance only (true of parsing,
/// where it is the sentence).
pub struct StackedTask<T: Task> {
    members: Vec<T>,
    /// Column where each member's observation starts, and the total (`members.len() + 1`).
    obs_offsets: Vec<usize>,
    context_offsets: Vec<usize>,
    contexts: Vec<Option<Array2<f32>>>,
}

/// Start offsets of consecutive blocks of these widths, and their total.
fn offsets(widths: impl Iterator<Item = usize>) -> Vec<usize> {
    let mut out = vec![0];
    for w in widths {
        out.push(out.last().unwrap() + w);
    }
    out
}

impl<T: Task> StackedTask<T> {
    pub fn new(members: Vec<T>) -> Result<Self> {
        let first = members
            .first()
            .ok_or_else(|| Error::invalid("an ensemble needs at least one member"))?;
        for (k, m) in members.iter().enumerate() {
            if m.len() != first.len() || m.num_actions() != first.num_actions() {
                return Err(Error::invalid(format!(
                    "ensemble member {k}: {} instances and {} actions, member 0 has {} and {}",
                    m.len(),
                    m.num_actions(),
                    first.len(),
                    first.num_actions()
                )));
            }
        }
        let obs_offsets = offsets(members.iter().map(|m| m.obs_dim()));
        let context_offsets = offsets(members.iter().map(|m| m.context_dim()));
        let with_context = *context_offsets.last().unwrap() > 0;
        let mut contexts = Vec::with_capacity(first.len());
        for i in 0..first.len() {
            if !with_context {
                contexts.push(None);
                continue;
            }
            let mut rows = None;
            let mut parts = Vec::with_capacity(members.len());
            for (k, m) in members.iter().enumerate() {
                let s = m.reset(i, 0);
                let c = m.context(&s);
                let n = c.map_or(0, |c| c.nrows());
                if m.context_dim() > 0 && *rows.get_or_insert(n) != n {
                    return Err(Error::invalid(format!(
                        "ensemble member {k}: instance {i} has an input sequence of {n} rows, \
                         another member's has {}",
                        rows.unwrap()
                    )));
                }
                parts.push(c.map(|c| c.to_owned()));
            }
            let rows = rows.unwrap_or(0);
            let mut joined = Array2::zeros((rows, *context_offsets.last().unwrap()));
            for (k, p) in parts.iter().enumerate() {
                if let Some(p) = p {
                    joined
                        .slice_mut(s![.., context_offsets[k]..context_offsets[k + 1]])
                        .assign(p);
                }
            }
            contexts.push(Some(joined));
        }
        Ok(StackedTask {
            members,
            obs_offsets,
            context_offsets,
            contexts,
        })
    }

    pub fn members(&self) -> &[T] {
        &self.members
    }

    /// Columns of member `k`'s observation within the stacked one.
    pub fn obs_columns(&self, k: usize) -> std::ops::Range<usize> {
        self.obs_offsets[k]..self.obs_offsets[k + 1]
    }

    /// Columns of member `k`'s input sequence within the stacked one.
    pub fn context_columns(&self, k: usize) -> std::ops::Range<usize> {
        self.context_offsets[k]..self.context_offsets[k + 1]
    }
}

/// The members' states of one episode, and its instance (which keys the joined input).
#[derive(Clone, Debug)]
pub struct StackedState<S> {
    pub instance: usize,
    pub members: Vec<S>,
}

impl<T: Task> Episodes for StackedTask<T> {
    type State = StackedState<T::State>;

    fn len(&self) -> usize {
        self.members[0].len()
    }

    fn num_actions(&self) -> usize {
        self.members[0].num_actions()
    }

    fn reset(&self, i: usize, seed: u64) -> Self::State {
        StackedState {
            instance: i,
            members: self.members.iter().map(|m| m.reset(i, seed)).collect(),
        }
    }

    fn legal(&self, s: &Self::State, out: &mut [bool]) {
        self.members[0].legal(&s.members[0], out)
    }

    fn is_done(&self, s: &Self::State) -> bool {
        self.members[0].is_done(&s.members[0])
    }

    /// Every member steps, on a copy that replaces the state only when all of them could: the
    /// state is unchanged after an error.
    fn step(&self, s: &mut Self::State, action: usize) -> Result<f64> {
        let mut next = s.members.clone();
        let mut cost = 0.0;
        for (k, (m, ms)) in self.members.iter().zip(&mut next).enumerate() {
            let c = m.step(ms, action)?;
            if k == 0 {
                cost = c;
            }
        }
        s.members = next;
        Ok(cost)
    }
}

impl<T: Task> Observation for StackedTask<T> {
    fn obs_dim(&self) -> usize {
        *self.obs_offsets.last().unwrap()
    }

    fn context_dim(&self) -> usize {
        *self.context_offsets.last().unwrap()
    }

    fn context<'a>(&'a self, s: &'a Self::State) -> Option<ArrayView2<'a, f32>> {
        self.contexts[s.instance].as_ref().map(|c| c.view())
    }

    fn observe(&self, s: &Self::State, out: &mut [f32]) {
        for (k, (m, ms)) in self.members.iter().zip(&s.members).enumerate() {
            m.observe(ms, &mut out[self.obs_columns(k)]);
        }
    }
}

impl<T: Task> Expert for StackedTask<T> {
    fn expert_action(&self, s: &Self::State) -> usize {
        self.members[0].expert_action(&s.members[0])
    }

    fn expert_q(&self, s: &Self::State, out: &mut [f32]) {
        self.members[0].expert_q(&s.members[0], out)
    }
}

impl<T: Task> Score for StackedTask<T> {
    fn outcome(&self, s: &Self::State) -> Outcome {
        self.members[0].outcome(&s.members[0])
    }

    fn metric_name(&self) -> &'static str {
        self.members[0].metric_name()
    }

    fn metric(&self, outcomes: &[Outcome]) -> f64 {
        self.members[0].metric(outcomes)
    }
}

/// Member actors, each reading its own columns of a stacked observation and input sequence.
pub struct EnsembleActor<'a, A: Actor> {
    members: Vec<(&'a A, std::ops::Range<usize>, std::ops::Range<usize>)>,
}

/// Floor of a member's log-probability: a member that gives a legal action probability 0
/// vetoes it without making the mean -infinity for every action.
const LOG_FLOOR: f32 = -30.0;

impl<'a, A: Actor> EnsembleActor<'a, A> {
    /// `members[k]` reads `task.obs_columns(k)` and `task.context_columns(k)`.
    pub fn new<T: Task>(task: &StackedTask<T>, members: Vec<&'a A>) -> Result<Self> {
        if members.len() != task.members().len() {
            return Err(Error::invalid(format!(
                "{} ensemble policies for {} member tasks",
                members.len(),
                task.members().len()
            )));
        }
        Ok(EnsembleActor {
            members: members
                .into_iter()
                .enumerate()
                .map(|(k, a)| (a, task.obs_columns(k), task.context_columns(k)))
                .collect(),
        })
    }
}

impl<A: Actor> Actor for EnsembleActor<'_, A> {
    type Memory = Vec<A::Memory>;

    fn start(&self, contexts: &[Option<ArrayView2<'_, f32>>]) -> Result<Self::Memory> {
        self.members
            .iter()
            .map(|(a, _, cols)| {
                let own: Vec<Option<ArrayView2<'_, f32>>> = contexts
                    .iter()
                    .map(|c| {
                        c.and_then(|c| {
                            (!cols.is_empty()).then(|| c.slice_move(s![.., cols.clone()]))
                        })
                    })
                    .collect();
                a.start(&own)
            })
            .collect()
    }

    fn probs(
        &self,
        memory: &mut Self::Memory,
        obs: ArrayView2<'_, f32>,
        legal: ArrayView2<'_, bool>,
    ) -> Result<Array2<f32>> {
        if let ([(a, cols, _)], [m]) = (self.members.as_slice(), memory.as_mut_slice()) {
            // One member decides alone, bit for bit.
            return a.probs(m, obs.slice(s![.., cols.clone()]), legal);
        }
        let mut logp = Array2::<f32>::zeros(legal.dim());
        for ((a, cols, _), m) in self.members.iter().zip(memory.iter_mut()) {
            let p = a.probs(m, obs.slice(s![.., cols.clone()]), legal)?;
            logp.zip_mut_with(&p, |l, &p| *l += p.ln().max(LOG_FLOOR));
        }
        let k = self.members.len() as f32;
        let mut out = Array2::zeros(legal.dim());
        for ((mut o, l), legal) in out
            .rows_mut()
            .into_iter()
            .zip(logp.rows())
            .zip(legal.rows())
        {
            let max = l
                .iter()
                .zip(legal)
                .filter(|(_, &ok)| ok)
                .map(|(&v, _)| v)
                .fold(f32::NEG_INFINITY, f32::max);
            if !max.is_finite() {
                continue;
            }
            let mut total = 0.0;
            for ((o, &v), &ok) in o.iter_mut().zip(l).zip(legal) {
                if ok {
                    *o = ((v - max) / k).exp();
                    total += *o;
                }
            }
            o.mapv_inplace(|v| v / total);
        }
        Ok(out)
    }

    fn select(&self, memory: &Self::Memory, rows: &[usize]) -> Result<Self::Memory> {
        self.members
            .iter()
            .zip(memory)
            .map(|((a, _, _), m)| a.select(m, rows))
            .collect()
    }
}
