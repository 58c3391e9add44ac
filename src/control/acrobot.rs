//! Acrobot-v1 as in gymnasium 1.4.0 (`gymnasium/envs/classic_control/acrobot.py`, "book"
//! dynamics, one RK4 step of 0.2 s), with the same order of floating-point operations so that a
//! replayed trajectory matches bit for bit; and Acrobot-POMDP, whose learner observes only the
//! link angles while the expert sees the full observation.

use super::{discrete_action, rng_from_seed, Action, ActionSpace, ClassicState, Env, Step};
use crate::Result;
use rand::RngExt;
use std::f64::consts::PI;

pub const DT: f64 = 0.2;
pub const LINK_LENGTH_1: f64 = 1.0;
pub const LINK_MASS_1: f64 = 1.0;
pub const LINK_MASS_2: f64 = 1.0;
pub const LINK_COM_POS_1: f64 = 0.5;
pub const LINK_COM_POS_2: f64 = 0.5;
pub const LINK_MOI: f64 = 1.0;
pub const MAX_VEL_1: f64 = 4.0 * PI;
pub const MAX_VEL_2: f64 = 9.0 * PI;
/// Torque on the second joint for actions 0, 1, 2.
pub const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];
pub const GRAVITY: f64 = 9.8;
pub const MAX_EPISODE_STEPS: usize = 500;
/// Reset draws every state component uniformly from `[-RESET_BOUND, RESET_BOUND)`.
pub const RESET_BOUND: f64 = 0.1;

/// `x**2` in Python and on numpy float64 scalars calls libm `pow`, which is not always the correctly
/// rounded `x*x`; `black_box` keeps LLVM from folding `pow(x, 2)` into a multiplication.
#[inline]
fn sq(x: f64) -> f64 {
    x.powf(std::hint::black_box(2.0))
}

/// `_dsdt` for the state `s = [theta1, theta2, dtheta1, dtheta2]` and torque `a`.
fn dsdt(s: &[f64; 4], a: f64) -> [f64; 4] {
    let (m1, m2, l1) = (LINK_MASS_1, LINK_MASS_2, LINK_LENGTH_1);
    let (lc1, lc2) = (LINK_COM_POS_1, LINK_COM_POS_2);
    let (i1, i2) = (LINK_MOI, LINK_MOI);
    let g = GRAVITY;
    let [theta1, theta2, dtheta1, dtheta2] = *s;
    let d1 = m1 * sq(lc1) + m2 * (sq(l1) + sq(lc2) + 2.0 * l1 * lc2 * theta2.cos()) + i1 + i2;
    let d2 = m2 * (sq(lc2) + l1 * lc2 * theta2.cos()) + i2;
    let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
    let phi1 = -m2 * l1 * lc2 * sq(dtheta2) * theta2.sin()
        - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * theta2.sin()
        + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
        + phi2;
    let ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * sq(dtheta1) * theta2.sin() - phi2)
        / (m2 * sq(lc2) + i2 - sq(d2) / d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2]
}

/// gymnasium's `rk4(derivs, y0, [0, dt])`: one classic Runge-Kutta step. The torque rides
/// along as a fifth state component with zero derivative, which leaves it unchanged.
fn rk4(y0: &[f64; 4], a: f64) -> [f64; 4] {
    let dt = DT - 0.0;
    let dt2 = dt / 2.0;
    let axpy = |y: &[f64; 4], h: f64, k: &[f64; 4]| -> [f64; 4] {
        std::array::from_fn(|i| y[i] + h * k[i])
    };
    let k1 = dsdt(y0, a);
    let k2 = dsdt(&axpy(y0, dt2, &k1), a);
    let k3 = dsdt(&axpy(y0, dt2, &k2), a);
    let k4 = dsdt(&axpy(y0, dt, &k3), a);
    let h = dt / 6.0;
    std::array::from_fn(|i| y0[i] + h * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
}

fn wrap(mut x: f64, m: f64, big_m: f64) -> f64 {
    let diff = big_m - m;
    while x > big_m {
        x -= diff;
    }
    while x < m {
        x += diff;
    }
    x
}

/// Python's `min(max(x, m), M)`.
fn bound(x: f64, m: f64, big_m: f64) -> f64 {
    let lo = if m > x { m } else { x };
    if big_m < lo {
        big_m
    } else {
        lo
    }
}

/// State `[theta1, theta2, dtheta1, dtheta2]`; actions apply torque −1, 0, +1 on the second
/// joint; reward −1 per step until the tip rises one link length above the pivot (reward 0 on
/// that step), so the cost is 1 per step and 0 on the terminating one.
#[derive(Clone, Debug)]
pub struct Acrobot {
    s: ClassicState,
}

/// A copy of an [`Acrobot`]'s state and episode clock.
pub type AcrobotSnapshot = ClassicState;

impl Default for Acrobot {
    fn default() -> Self {
        Self::new()
    }
}

impl Acrobot {
    /// An environment that must be `reset` (or given a state) before the first step.
    pub fn new() -> Self {
        Acrobot {
            s: ClassicState::new(MAX_EPISODE_STEPS),
        }
    }

    /// Starts a new episode from the given state (e.g. one recorded from gymnasium).
    pub fn set_state(&mut self, state: [f64; 4]) -> Result<()> {
        self.s.start_from("Acrobot-v1", state)
    }

    /// The full internal state (gymnasium's `env.unwrapped.state`).
    pub fn state(&self) -> [f64; 4] {
        self.s.state
    }

    /// Steps taken in the current episode.
    pub fn elapsed_steps(&self) -> usize {
        self.s.clock.elapsed
    }

    fn terminal(&self) -> bool {
        let s = &self.s.state;
        -s[0].cos() - (s[1] + s[0]).cos() > 1.0
    }

    fn dynamics(&mut self, action: usize) -> bool {
        let mut ns = rk4(&self.s.state, AVAIL_TORQUE[action]);
        ns[0] = wrap(ns[0], -PI, PI);
        ns[1] = wrap(ns[1], -PI, PI);
        ns[2] = bound(ns[2], -MAX_VEL_1, MAX_VEL_1);
        ns[3] = bound(ns[3], -MAX_VEL_2, MAX_VEL_2);
        self.s.state = ns;
        self.terminal()
    }

    fn full_observation(&self) -> Vec<f64> {
        let s = &self.s.state;
        [s[0].cos(), s[0].sin(), s[1].cos(), s[1].sin(), s[2], s[3]]
            .iter()
            .map(|&v| v as f32 as f64)
            .collect()
    }

    fn do_step(&mut self, name: &str, action: Action<'_>) -> Result<(bool, bool)> {
        self.s.clock.check_live(name)?;
        let a = discrete_action(name, action, 3)?;
        let terminated = self.dynamics(a);
        let truncated = self.s.clock.tick(terminated);
        Ok((terminated, truncated))
    }

    fn do_reset(&mut self, seed: u64) {
        let mut rng = rng_from_seed(seed);
        // gymnasium stores the reset state as float32.
        self.s.start(std::array::from_fn(|_| {
            rng.random_range(-RESET_BOUND..RESET_BOUND) as f32 as f64
        }));
    }
}

impl Env for Acrobot {
    type Snapshot = AcrobotSnapshot;

    fn name(&self) -> &'static str {
        "Acrobot-v1"
    }

    fn observation_dim(&self) -> usize {
        6
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete { n: 3 }
    }

    fn max_episode_steps(&self) -> usize {
        MAX_EPISODE_STEPS
    }

    fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.do_reset(seed);
        self.observation()
    }

    /// `[cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2]` rounded to `f32`, as gymnasium returns it.
    fn observation(&self) -> Vec<f64> {
        self.full_observation()
    }

    fn step(&mut self, action: Action<'_>) -> Result<Step> {
        let (terminated, truncated) = self.do_step("Acrobot-v1", action)?;
        Ok(Step {
            observation: self.observation(),
            cost: if terminated { 0.0 } else { 1.0 },
            terminated,
            truncated,
        })
    }

    fn snapshot(&self) -> AcrobotSnapshot {
        self.s
    }

    fn restore(&mut self, snapshot: &AcrobotSnapshot) {
        self.s = *snapshot;
    }
}

/// Acrobot-v1 whose learner observes only `[cos θ1, sin θ1, cos θ2, sin θ2]` (no velocities);
/// [`Env::expert_observation`] is the full six-value Acrobot-v1 observation ("the expert
/// cheats"). Dynamics, costs and episodes are those of [`Acrobot`].
#[derive(Clone, Debug, Default)]
pub struct AcrobotPomdp {
    inner: Acrobot,
}

impl AcrobotPomdp {
    pub fn new() -> Self {
        AcrobotPomdp {
            inner: Acrobot::new(),
        }
    }

    /// The fully observed environment underneath.
    pub fn inner(&self) -> &Acrobot {
        &self.inner
    }

    /// Starts a new episode from the given state.
    pub fn set_state(&mut self, state: [f64; 4]) -> Result<()> {
        self.inner.set_state(state)
    }
}

impl Env for AcrobotPomdp {
    type Snapshot = AcrobotSnapshot;

    fn name(&self) -> &'static str {
        "Acrobot-POMDP"
    }

    fn observation_dim(&self) -> usize {
        4
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete { n: 3 }
    }

    fn max_episode_steps(&self) -> usize {
        MAX_EPISODE_STEPS
    }

    fn reset(&mut self, seed: u64) -> Vec<f64> {
        self.inner.do_reset(seed);
        self.observation()
    }

    fn observation(&self) -> Vec<f64> {
        let mut o = self.inner.full_observation();
        o.truncate(4);
        o
    }

    fn expert_observation(&self) -> Vec<f64> {
        self.inner.full_observation()
    }

    fn step(&mut self, action: Action<'_>) -> Result<Step> {
        let (terminated, truncated) = self.inner.do_step("Acrobot-POMDP", action)?;
        Ok(Step {
            observation: self.observation(),
            cost: if terminated { 0.0 } else { 1.0 },
            terminated,
            truncated,
        })
    }

    fn snapshot(&self) -> AcrobotSnapshot {
        self.inner.snapshot()
    }

    fn restore(&mut self, snapshot: &AcrobotSnapshot) {
        self.inner.restore(snapshot);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_is_libm_pow_like_numpy() {
        // numpy: np.float64(-3.8386940241115504)**2 == 14.735571810749727, one ulp below x*x.
        let x = -3.8386940241115504_f64;
        assert_eq!(sq(x), 14.735571810749727);
        assert_eq!(x * x, 14.735571810749729);
    }

    #[test]
    fn wrap_and_bound_follow_gymnasium() {
        assert_eq!(wrap(3.5, -PI, PI), 3.5 - 2.0 * PI);
        assert_eq!(wrap(-7.0, -PI, PI), -7.0 + 2.0 * PI);
        assert_eq!(bound(20.0, -MAX_VEL_1, MAX_VEL_1), MAX_VEL_1);
        assert_eq!(bound(-0.5, -1.0, 1.0), -0.5);
    }
}
