//! SGD and Adam over flat parameter vectors, with gradient-norm clipping; hyperparameters are
//! validated once into a checked optimizer before training.

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// L2 norm, accumulated in f64 so that a million-entry f32 gradient keeps its precision.
pub fn l2_norm(v: &[f32]) -> f64 {
    v.iter()
        .map(|x| (*x as f64) * (*x as f64))
        .sum::<f64>()
        .sqrt()
}

/// Scales `grad` in place so that its L2 norm is at most `max_norm`; returns the norm before.
pub fn clip_grad_norm(grad: &mut [f32], max_norm: f64) -> f64 {
    let n = l2_norm(grad);
    if n > max_norm {
        let s = (max_norm / n) as f32;
        grad.iter_mut().for_each(|g| *g *= s);
    }
    n
}

fn check_lr(lr: f64) -> Option<(&'static str, String)> {
    let bad = !(lr.is_finite() && lr > 0.0);
    bad.then(|| {
        (
            "lr",
            format!("learning rate must be finite and > 0, got {lr}"),
        )
    })
}

fn check_clip(c: Option<f64>) -> Option<(&'static str, String)> {
    match c {
        Some(c) if !(c.is_finite() && c > 0.0) => Some((
            "clip_norm",
            format!("clip norm must be finite and > 0, got {c}"),
        )),
        _ => None,
    }
}

/// Plain (optionally momentum) SGD settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SgdConfig {
    pub lr: f64,
    /// Heavy-ball momentum in [0, 1).
    pub momentum: f64,
    pub clip_norm: Option<f64>,
}

impl SgdConfig {
    /// Validates and builds an optimizer for `d` parameters.
    pub fn build(&self, d: usize) -> Result<Sgd> {
        let momentum = (!(0.0..1.0).contains(&self.momentum)).then(|| {
            (
                "momentum",
                format!("momentum must be in [0, 1), got {}", self.momentum),
            )
        });
        if let Some((_, m)) = check_lr(self.lr)
            .or(momentum)
            .or_else(|| check_clip(self.clip_norm))
        {
            return Err(Error::invalid(m));
        }
        Ok(Sgd {
            config: self.clone(),
            velocity: vec![0.0; d],
        })
    }
}

/// What one optimizer step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Gradient norm before clipping.
    pub grad_norm: f64,
    pub clipped: bool,
}

fn prepare(grad: &[f32], d: usize, clip: Option<f64>) -> Result<(Vec<f32>, StepInfo)> {
    if grad.len() != d {
        return Err(Error::invalid(format!(
            "gradient has {} entries, the optimizer {d}",
            grad.len()
        )));
    }
    if let Some(i) = grad.iter().position(|g| !g.is_finite()) {
        return Err(Error::invalid(format!("gradient entry {i} is not finite")));
    }
    let mut g = grad.to_vec();
    let (grad_norm, clipped) = match clip {
        Some(c) => {
            let n = clip_grad_norm(&mut g, c);
            (n, n > c)
        }
        None => (l2_norm(&g), false),
    };
    Ok((g, StepInfo { grad_norm, clipped }))
}

/// Checked SGD; see [`SgdConfig`].
#[derive(Debug, Clone)]
pub struct Sgd {
    config: SgdConfig,
    velocity: Vec<f32>,
}

impl Sgd {
    /// `params -= lr * (momentum-averaged, clipped) grad`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) -> Result<StepInfo> {
        let d = self.velocity.len();
        if params.len() != d {
            return Err(Error::invalid(format!(
                "parameters have {} entries, the optimizer {d}",
                params.len()
            )));
        }
        let (g, info) = prepare(grad, d, self.config.clip_norm)?;
        let (lr, mu) = (self.config.lr as f32, self.config.momentum as f32);
        for ((p, v), g) in params.iter_mut().zip(self.velocity.iter_mut()).zip(g) {
            *v = mu * *v + g;
            *p -= lr * *v;
        }
        Ok(info)
    }
}

/// Adam settings (Kingma & Ba 2015, bias-corrected).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
    pub clip_norm: Option<f64>,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            clip_norm: None,
        }
    }
}

impl AdamConfig {
    /// The first invalid setting, by its key, and what is wrong with it: a config's error
    /// names the key (`algo.adam.beta2`).
    pub fn invalid_field(&self) -> Option<(&'static str, String)> {
        if let Some(e) = check_lr(self.lr) {
            return Some(e);
        }
        for (name, b) in [("beta1", self.beta1), ("beta2", self.beta2)] {
            if !(0.0..1.0).contains(&b) {
                return Some((name, format!("{name} must be in [0, 1), got {b}")));
            }
        }
        if !(self.eps.is_finite() && self.eps > 0.0) {
            return Some((
                "eps",
                format!("eps must be finite and > 0, got {}", self.eps),
            ));
        }
        check_clip(self.clip_norm)
    }

    /// Validates and builds an optimizer for `d` parameters.
    pub fn build(&self, d: usize) -> Result<Adam> {
        if let Some((_, m)) = self.invalid_field() {
            return Err(Error::invalid(m));
        }
        Ok(Adam {
            config: self.clone(),
            m: vec![0.0; d],
            v: vec![0.0; d],
            t: 0,
        })
    }
}

/// Checked Adam; see [`AdamConfig`]. Serializable so that training can resume exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    config: AdamConfig,
    #[serde(with = "crate::io::f32_base64")]
    m: Vec<f32>,
    #[serde(with = "crate::io::f32_base64")]
    v: Vec<f32>,
    t: u64,
}

impl Adam {
    /// One bias-corrected Adam step on `params` with gradient `grad` (minimisation).
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) -> Result<StepInfo> {
        self.step_scaled(params, grad, 1.0)
    }

    /// [`Adam::step`] with the learning rate times `lr_scale` (a schedule's factor).
    pub fn step_scaled(
        &mut self,
        params: &mut [f32],
        grad: &[f32],
        lr_scale: f64,
    ) -> Result<StepInfo> {
        let d = self.m.len();
        if params.len() != d {
            return Err(Error::invalid(format!(
                "parameters have {} entries, the optimizer {d}",
                params.len()
            )));
        }
        let (g, info) = prepare(grad, d, self.config.clip_norm)?;
        self.t += 1;
        let c = &self.config;
        let bc1 = 1.0 - c.beta1.powi(self.t as i32);
        let bc2 = 1.0 - c.beta2.powi(self.t as i32);
        let (b1, b2) = (c.beta1 as f32, c.beta2 as f32);
        let step = (c.lr * lr_scale / bc1) as f32;
        let inv_bc2 = (1.0 / bc2) as f32;
        let eps = c.eps as f32;
        for i in 0..d {
            self.m[i] = b1 * self.m[i] + (1.0 - b1) * g[i];
            self.v[i] = b2 * self.v[i] + (1.0 - b2) * g[i] * g[i];
            params[i] -= step * self.m[i] / ((self.v[i] * inv_bc2).sqrt() + eps);
        }
        Ok(info)
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.t
    }
}
