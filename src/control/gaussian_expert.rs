//! The experts of the continuous control tasks (Hopper, Walker): a Gaussian MLP policy trained
//! by TRPO ([`super::trpo`]), stored as JSON. The expert acts deterministically, with the
//! Gaussian's mean.
//!
//! The network reads the observation through a fixed normalisation ([`ObsNorm`], the running
//! mean and deviation of the training samples when the policy was kept). It is the learners'
//! own reactive policy ([`MlpPolicyConfig`] with a tanh hidden
//! layer and [`HeadConfig::Gaussian`]), so that TRPO's gradients, score vectors and KL are the
//! same code the imitation learners use, and an expert's parameters could seed a learner.

use super::trpo::{Evaluation, TrpoConfig};
use super::{with_env, Action, ActionSpace, Env, EnvId, EnvVisitor, RolloutStats};
use crate::io::write_atomic;
use crate::nn::{HeadConfig, MlpPolicy, MlpPolicyConfig};
use crate::{Error, Result};
use ndarray::ArrayView3;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::OnceLock;

pub const GAUSSIAN_FORMAT: &str = "aggrevated-gaussian-expert";
pub const GAUSSIAN_VERSION: u32 = 1;

/// The fixed affine map in front of the network: `clip((obs - mean) / std, -CLIP, CLIP)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObsNorm {
    pub mean: Vec<f32>,
    pub std: Vec<f32>,
}

impl ObsNorm {
    /// Normalised observations are clipped to `[-CLIP, CLIP]` (as OpenAI baselines does).
    pub const CLIP: f32 = 5.0;

    /// The identity on `dim` values.
    pub fn identity(dim: usize) -> Self {
        ObsNorm {
            mean: vec![0.0; dim],
            std: vec![1.0; dim],
        }
    }

    /// The network's input for an observation of `mean.len()` values (f32 or f64).
    pub fn apply<T: Copy + Into<f64>>(&self, obs: &[T]) -> Vec<f32> {
        obs.iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(&x, (&m, &s))| ((x.into() as f32 - m) / s).clamp(-Self::CLIP, Self::CLIP))
            .collect()
    }

    fn check(&self, dim: usize) -> Result<()> {
        if self.mean.len() != dim || self.std.len() != dim {
            return Err(Error::invalid(format!(
                "obs_norm has {} means and {} deviations, expected {dim} of each",
                self.mean.len(),
                self.std.len()
            )));
        }
        if self.mean.iter().any(|v| !v.is_finite())
            || self.std.iter().any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(Error::invalid(
                "obs_norm needs finite means and finite positive deviations",
            ));
        }
        Ok(())
    }
}

/// A trained Gaussian policy for one environment, as stored on disk (JSON).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct GaussianExpert {
    pub format: String,
    pub version: u32,
    /// The environment's name (`EnvId::name`).
    pub env: String,
    /// Width of the (expert) observation the network reads.
    pub obs_dim: usize,
    pub action_dim: usize,
    /// The configuration it was trained with.
    pub config: TrpoConfig,
    pub seed: u64,
    /// The evaluation of the policy kept (the best mean-action return).
    pub best: Evaluation,
    /// Every evaluation, in order.
    pub history: Vec<Evaluation>,
    /// Wall time of the training; not stored, so that the same config and seed write the same
    /// bytes (`control expert --json` prints it).
    #[serde(skip)]
    pub seconds: f64,
    /// The observation normalisation in front of the network.
    pub obs_norm: ObsNorm,
    /// The policy's flat parameters (the MLP's, then the head's log-std).
    #[serde(with = "crate::io::f32_base64")]
    pub params: Vec<f32>,
    #[serde(skip)]
    net: OnceLock<MlpPolicy>,
}

/// The policy network of an expert: `obs_dim -> hidden (activation) -> action_dim` means and
/// a state-independent log-std.
pub fn gaussian_policy(
    obs_dim: usize,
    action_dim: usize,
    config: &TrpoConfig,
) -> Result<MlpPolicy> {
    MlpPolicyConfig {
        obs_dim,
        hidden: config.hidden.clone(),
        activation: config.activation,
        head: HeadConfig::Gaussian {
            dim: action_dim,
            init_log_std: config.init_log_std,
        },
    }
    .build()
}

/// Observation and action widths of an environment.
struct Dims;

impl EnvVisitor<(usize, Option<usize>)> for Dims {
    fn visit<E: Env>(self, mut env: E) -> (usize, Option<usize>) {
        env.reset(0);
        let actions = match env.action_space() {
            ActionSpace::Continuous { low, .. } => Some(low.len()),
            ActionSpace::Discrete { .. } => None,
        };
        (env.expert_observation().len(), actions)
    }
}

impl GaussianExpert {
    /// Assembles a trained expert (its network built and checked against the parameters).
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn new(
        env: &str,
        obs_dim: usize,
        action_dim: usize,
        config: TrpoConfig,
        seed: u64,
        (best, history): (Evaluation, Vec<Evaluation>),
        seconds: f64,
        (obs_norm, params): (ObsNorm, Vec<f32>),
    ) -> Result<Self> {
        let e = GaussianExpert {
            format: GAUSSIAN_FORMAT.into(),
            version: GAUSSIAN_VERSION,
            env: env.into(),
            obs_dim,
            action_dim,
            config,
            seed,
            best,
            history,
            seconds,
            obs_norm,
            params,
            net: OnceLock::new(),
        };
        e.check_network()?;
        Ok(e)
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// The environment the expert was trained on.
    pub fn env_id(&self) -> Result<EnvId> {
        self.env.parse()
    }

    /// Builds the network and checks the parameters against it (count, finiteness).
    fn check_network(&self) -> Result<&MlpPolicy> {
        if let Some(p) = self.net.get() {
            return Ok(p);
        }
        let policy = gaussian_policy(self.obs_dim, self.action_dim, &self.config)?;
        if policy.layout().len() != self.params.len() {
            return Err(Error::invalid(format!(
                "{} parameters, the network ({} -> {:?} -> {}) needs {}",
                self.params.len(),
                self.obs_dim,
                self.config.hidden,
                self.action_dim,
                policy.layout().len()
            )));
        }
        if let Some(i) = self.params.iter().position(|p| !p.is_finite()) {
            return Err(Error::invalid(format!("parameter {i} is not finite")));
        }
        self.obs_norm.check(self.obs_dim)?;
        let _ = self.net.set(policy);
        Ok(self.net.get().expect("just set"))
    }

    /// The Gaussian's mean for the expert observation `obs`, or an error when `obs` does not
    /// have `obs_dim` values or the parameters do not fit the network.
    pub fn try_act(&self, obs: &[f64]) -> Result<Vec<f64>> {
        if obs.len() != self.obs_dim {
            return Err(Error::invalid(format!(
                "{} expert: observation has {} values, expected {}",
                self.env,
                obs.len(),
                self.obs_dim
            )));
        }
        let policy = self.check_network()?;
        let x = self.obs_norm.apply(obs);
        let view = ArrayView3::from_shape((1, 1, x.len()), &x[..]).expect("1 x 1 x obs_dim");
        let (mean, _) = policy.mlp.forward(&self.params, view);
        Ok(mean.iter().map(|&v| v as f64).collect())
    }

    /// The expert's action for the expert observation `obs`: the Gaussian's mean (the expert
    /// acts deterministically). An observation of the wrong width gives an action of NaN,
    /// which every environment refuses; [`GaussianExpert::try_act`] says what is wrong.
    pub fn act(&self, obs: &[f64]) -> Vec<f64> {
        self.try_act(obs)
            .unwrap_or_else(|_| vec![f64::NAN; self.action_dim])
    }

    /// Runs `episodes` episodes of the mean-action policy on `env` (episode `i` resets with
    /// `seed + i`), each to the environment's end or after `max_steps` steps: mean return,
    /// length and (Hopper, Walker) forward distance.
    pub fn rollout<E: Env>(
        &self,
        env: &mut E,
        episodes: usize,
        seed: u64,
        max_steps: Option<usize>,
    ) -> Result<RolloutStats> {
        if !super::expert_serves(&self.env, env.name()) {
            return Err(Error::invalid(format!(
                "the expert was trained on {}, not {}",
                self.env,
                env.name()
            )));
        }
        super::run_episodes(env, episodes, seed, max_steps, |env| {
            let a = self.try_act(&env.expert_observation())?;
            env.step(Action::Continuous(&a))
        })
    }

    /// Writes the expert to `path` atomically (a temporary name, then a rename).
    pub fn save(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self).map_err(|e| Error::invalid(e.to_string()))?;
        write_atomic(path, text.as_bytes())
    }

    /// Reads an expert file, checking its format and version, its configuration, that the
    /// environment exists with these dimensions and that the parameters fit the network.
    pub fn load(path: &Path) -> Result<GaussianExpert> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        crate::io::check_json_format(path, &text, GAUSSIAN_FORMAT, "a Gaussian expert")?;
        let e: GaussianExpert = serde_json::from_str(&text).map_err(|err| {
            Error::parse(
                path.display(),
                err.line(),
                format!(
                    "not a Gaussian expert: {}",
                    crate::nn::json_path::describe(text.as_bytes(), &err)
                ),
            )
        })?;
        let at = |m: String| Error::invalid(format!("{}: {m}", path.display()));
        if e.format != GAUSSIAN_FORMAT || e.version != GAUSSIAN_VERSION {
            return Err(at(format!(
                "format {} version {}, expected {GAUSSIAN_FORMAT} version {GAUSSIAN_VERSION}",
                e.format, e.version
            )));
        }
        e.config.check().map_err(|err| at(err.to_string()))?;
        let id = e.env_id().map_err(|err| at(err.to_string()))?;
        let (obs, actions) = with_env(id, Dims);
        if actions != Some(e.action_dim) || obs != e.obs_dim {
            return Err(at(format!(
                "obs_dim {} and action_dim {} do not match {} (observations of {obs}, {})",
                e.obs_dim,
                e.action_dim,
                id.name(),
                match actions {
                    Some(a) => format!("{a} continuous actions"),
                    None => "discrete actions".into(),
                }
            )));
        }
        e.check_network().map_err(|err| at(err.to_string()))?;
        Ok(e)
    }
}

/// The control task reads a continuous expert through this trait (`control::task`).
impl super::task::ContinuousExpert for GaussianExpert {
    fn env_name(&self) -> &str {
        &self.env
    }

    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    fn action_dim(&self) -> usize {
        self.action_dim
    }

    fn act(&self, obs: &[f64]) -> Vec<f64> {
        GaussianExpert::act(self, obs)
    }
}
