//! Actions, one ([`Action`]) or a padded batch ([`Actions`]).

use ndarray::{Array2, Array3, ArrayView1};

use crate::nn::real::Real;
use crate::{Error, Result};

/// One action: an index for a categorical head, a vector for a Gaussian.
#[derive(Debug, Clone, PartialEq)]
pub enum Action<F> {
    Discrete(usize),
    Continuous(Vec<F>),
}

/// The actions of a batch, padded time-major.
#[derive(Debug, Clone, PartialEq)]
pub enum Actions<F> {
    /// `(T, B)` action indices.
    Discrete(Array2<usize>),
    /// `(T, B, D)` action vectors.
    Continuous(Array3<F>),
}

impl<F: Real> Actions<F> {
    /// Pads per-episode action sequences (episode `b` has `lengths[b]` actions) to `t_max`.
    pub fn from_episodes(episodes: &[Vec<Action<F>>], t_max: usize) -> Result<Self> {
        let b = episodes.len();
        let first = episodes
            .iter()
            .flat_map(|e| e.first())
            .next()
            .ok_or_else(|| Error::invalid("no actions"))?;
        match first {
            Action::Discrete(_) => {
                let mut a = Array2::zeros((t_max, b));
                for (e, ep) in episodes.iter().enumerate() {
                    if ep.len() > t_max {
                        return Err(Error::invalid(format!(
                            "episode {e} has more than {t_max} actions"
                        )));
                    }
                    for (t, act) in ep.iter().enumerate() {
                        match act {
                            Action::Discrete(i) => a[[t, e]] = *i,
                            Action::Continuous(_) => {
                                return Err(Error::invalid("mixed discrete and continuous actions"))
                            }
                        }
                    }
                }
                Ok(Actions::Discrete(a))
            }
            Action::Continuous(v) => {
                let d = v.len();
                let mut a = Array3::zeros((t_max, b, d));
                for (e, ep) in episodes.iter().enumerate() {
                    if ep.len() > t_max {
                        return Err(Error::invalid(format!(
                            "episode {e} has more than {t_max} actions"
                        )));
                    }
                    for (t, act) in ep.iter().enumerate() {
                        match act {
                            Action::Continuous(v) if v.len() == d => a
                                .slice_mut(ndarray::s![t, e, ..])
                                .assign(&ArrayView1::from(&v[..])),
                            Action::Continuous(v) => {
                                return Err(Error::invalid(format!(
                                    "episode {e} step {t}: action has {} dimensions, expected {d}",
                                    v.len()
                                )))
                            }
                            Action::Discrete(_) => {
                                return Err(Error::invalid("mixed discrete and continuous actions"))
                            }
                        }
                    }
                }
                Ok(Actions::Continuous(a))
            }
        }
    }
}
