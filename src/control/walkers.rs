//! Hopper and Walker: gymnasium Hopper-v4 / Walker2d-v4 semantics (the MuJoCo models' capsule
//! geometry, masses and inertias from density 1000, hinge ranges, damping, armature and gears;
//! timestep 0.002 with frame skip 4; reward = forward velocity + 1 − 1e-3 |a|²; healthy-state
//! termination; uniform ±0.005 reset noise on qpos and qvel) simulated with rapier2d.

use super::planar::{
    Capsule, LinkSpec, Planar, PlanarState, RobotSpec, Soft, FRAME_SKIP, TIMESTEP,
};
use super::{continuous_action, rng_from_seed, Action, ActionSpace, Clock, Env, Step};
use crate::Result;
use rand::RngExt;

pub const MAX_EPISODE_STEPS: usize = 1000;
pub const RESET_NOISE_SCALE: f64 = 5e-3;
pub const CTRL_COST_WEIGHT: f64 = 1e-3;
pub const HEALTHY_REWARD: f64 = 1.0;
/// Seconds per environment step.
pub const DT: f64 = TIMESTEP * FRAME_SKIP as f64;
/// Torso centre height at the reference pose (MuJoCo's `init_qpos[1]`).
pub const INIT_Z: f64 = 1.25;

/// rapier integration substeps per 0.002 s step (contacts and limits are our own MuJoCo-style
/// soft constraints, evaluated once per 0.002 s step; rapier only integrates the multibody).
const SUBSTEPS: usize = 4;

fn hinge(
    name: &'static str,
    capsule: Capsule,
    parent: usize,
    at: [f64; 2],
    range_deg: [f64; 2],
    (armature, damping, gear): (f64, f64, f64),
) -> LinkSpec {
    LinkSpec {
        name,
        capsule,
        hinge: Some((parent, at)),
        range_deg,
        armature,
        damping,
        gear,
    }
}

fn cap(a: [f64; 2], b: [f64; 2], radius: f64, friction: f64) -> Capsule {
    Capsule {
        a,
        b,
        radius,
        friction,
    }
}

fn torso() -> LinkSpec {
    LinkSpec {
        name: "torso",
        capsule: cap([0.0, 1.45], [0.0, 1.05], 0.05, 0.9),
        hinge: None,
        range_deg: [0.0, 0.0],
        armature: 0.0,
        damping: 0.0,
        gear: 0.0,
    }
}

/// One leg below the torso (link 0): thigh, leg, foot, with the foot capsule from
/// `foot_x[0]` to `foot_x[1]` at height 0.1.
fn leg(
    names: [&'static str; 3],
    first: usize,
    foot_x: [f64; 2],
    foot_friction: f64,
    joint: (f64, f64, f64),
) -> Vec<LinkSpec> {
    vec![
        hinge(
            names[0],
            cap([0.0, 1.05], [0.0, 0.6], 0.05, 0.9),
            0,
            [0.0, 1.05],
            [-150.0, 0.0],
            joint,
        ),
        hinge(
            names[1],
            cap([0.0, 0.6], [0.0, 0.1], 0.04, 0.9),
            first,
            [0.0, 0.6],
            [-150.0, 0.0],
            joint,
        ),
        hinge(
            names[2],
            cap([foot_x[0], 0.1], [foot_x[1], 0.1], 0.06, foot_friction),
            first + 1,
            [0.0, 0.1],
            [-45.0, 45.0],
            joint,
        ),
    ]
}

/// The Hopper-v4 model (`hopper.xml`): armature 1, damping 1, gear 200, floor friction 1.
pub fn hopper_spec() -> RobotSpec {
    let mut links = vec![torso()];
    links.extend(leg(
        ["thigh", "leg", "foot"],
        1,
        [-0.13, 0.26],
        2.0,
        (1.0, 1.0, 200.0),
    ));
    RobotSpec {
        links,
        floor_friction: 1.0,
        // hopper.xml: every geom has solimp (0.8, 0.8, 0.01), solref (0.02, 1), margin 0.001.
        contact: Soft {
            solref: (0.02, 1.0),
            solimp: [0.8, 0.8, 0.01, 0.5, 2.0],
        },
        contact_margin: 0.002,
        limit: Soft::MUJOCO_DEFAULT,
        substeps: SUBSTEPS,
    }
}

/// The Walker2d-v4 model (`walker2d.xml`): armature 0.01, damping 0.1, gear 100, floor
/// friction 0.7, left foot friction 1.9; MuJoCo's default `solref` / `solimp` on contacts
/// and limits, margin 0.
pub fn walker_spec() -> RobotSpec {
    let joint = (0.01, 0.1, 100.0);
    let mut links = vec![torso()];
    links.extend(leg(["thigh", "leg", "foot"], 1, [0.0, 0.2], 0.9, joint));
    links.extend(leg(
        ["thigh_left", "leg_left", "foot_left"],
        4,
        [0.0, 0.2],
        1.9,
        joint,
    ));
    RobotSpec {
        links,
        floor_friction: 0.7,
        contact: Soft::MUJOCO_DEFAULT,
        contact_margin: 0.0,
        limit: Soft::MUJOCO_DEFAULT,
        substeps: SUBSTEPS,
    }
}

/// What differs between the two robots besides the model.
#[derive(Clone, Copy, Debug)]
struct Health {
    z: (f64, f64),
    angle: (f64, f64),
    /// Bound on |qpos[2..]| and |qvel| (Hopper only).
    state: Option<f64>,
}

/// gymnasium's observation: `qpos[1..]` then `qvel` clipped to ±10.
fn observe(qpos: &[f64], qvel: &[f64]) -> Vec<f64> {
    let mut o = Vec::with_capacity(qpos.len() + qvel.len() - 1);
    o.extend_from_slice(&qpos[1..]);
    o.extend(qvel.iter().map(|v| v.clamp(-10.0, 10.0)));
    o
}

/// Shared implementation of both robots.
#[derive(Clone)]
struct Locomotion {
    name: &'static str,
    sim: Planar,
    health: Health,
    clock: Clock,
}

/// A copy of a Hopper / Walker state.
#[derive(Clone)]
pub struct LocomotionSnapshot {
    state: PlanarState,
    clock: Clock,
}

impl Locomotion {
    fn new(name: &'static str, spec: RobotSpec, health: Health) -> Self {
        Locomotion {
            name,
            sim: Planar::new(spec),
            health,
            clock: Clock::new(MAX_EPISODE_STEPS),
        }
    }

    fn nq(&self) -> usize {
        self.sim.spec().links.len() + 2
    }

    fn n_act(&self) -> usize {
        self.sim.spec().links.len() - 1
    }

    fn reference_qpos(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.nq()];
        q[1] = INIT_Z;
        q
    }

    fn reset(&mut self, seed: u64) {
        let mut rng = rng_from_seed(seed);
        let mut noise = || rng.random_range(-RESET_NOISE_SCALE..RESET_NOISE_SCALE);
        let qpos: Vec<f64> = self.reference_qpos().iter().map(|q| q + noise()).collect();
        let qvel: Vec<f64> = (0..self.nq()).map(|_| noise()).collect();
        self.sim.set_qpos_qvel(&qpos, &qvel);
        self.clock.start();
    }

    fn set_qpos_qvel(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<()> {
        let n = self.nq();
        if qpos.len() != n || qvel.len() != n {
            return Err(crate::Error::invalid(format!(
                "{}: qpos and qvel need {n} values each, got {} and {}",
                self.name,
                qpos.len(),
                qvel.len()
            )));
        }
        if qpos.iter().chain(qvel).any(|v| !v.is_finite()) {
            return Err(crate::Error::invalid(format!(
                "{}: qpos / qvel must be finite",
                self.name
            )));
        }
        self.sim.set_qpos_qvel(qpos, qvel);
        self.clock.start();
        Ok(())
    }

    fn observation(&self) -> Vec<f64> {
        observe(&self.sim.qpos(), &self.sim.qvel())
    }

    fn is_healthy(&self, qpos: &[f64], qvel: &[f64]) -> bool {
        let (z, angle) = (qpos[1], qpos[2]);
        let h = self.health;
        let open = |x: f64, (lo, hi): (f64, f64)| lo < x && x < hi;
        let state_ok = match h.state {
            None => true,
            Some(b) => qpos[2..].iter().chain(qvel).all(|&v| -b < v && v < b),
        };
        state_ok && open(z, h.z) && open(angle, h.angle)
    }

    fn step(&mut self, action: Action<'_>) -> Result<Step> {
        self.clock.check_live(self.name)?;
        let a = continuous_action(self.name, action, self.n_act())?;
        let x_before = self.sim.qpos()[0];
        self.sim.step(a);
        let (qpos, qvel) = (self.sim.qpos(), self.sim.qvel());
        let x_velocity = (qpos[0] - x_before) / DT;
        let ctrl_cost = CTRL_COST_WEIGHT * a.iter().map(|v| v * v).sum::<f64>();
        let reward = x_velocity + HEALTHY_REWARD - ctrl_cost;
        let terminated = !self.is_healthy(&qpos, &qvel);
        let truncated = self.clock.tick(terminated);
        Ok(Step {
            observation: observe(&qpos, &qvel),
            cost: -reward,
            terminated,
            truncated,
        })
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-1.0; self.n_act()],
            high: vec![1.0; self.n_act()],
        }
    }

    fn snapshot(&self) -> LocomotionSnapshot {
        LocomotionSnapshot {
            state: self.sim.state().clone(),
            clock: self.clock,
        }
    }

    fn restore(&mut self, s: &LocomotionSnapshot) {
        self.sim.set_state(&s.state);
        self.clock = s.clock;
    }
}

macro_rules! locomotion_env {
    ($(#[$doc:meta])* $ty:ident, $name:literal, $spec:expr, $health:expr, $obs:literal) => {
        $(#[$doc])*
        #[derive(Clone)]
        pub struct $ty {
            inner: Locomotion,
        }

        impl Default for $ty {
            fn default() -> Self {
                Self::new()
            }
        }

        impl $ty {
            /// An environment that must be `reset` (or given a state) before the first step.
            pub fn new() -> Self {
                $ty {
                    inner: Locomotion::new($name, $spec, $health),
                }
            }

            /// Starts a new episode from MuJoCo-convention `qpos = [x, z, rooty, hinges...]`
            /// and `qvel`; the reference pose is `qpos = [0, 1.25, 0, ...]`, `qvel = 0`.
            pub fn set_qpos_qvel(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<()> {
                self.inner.set_qpos_qvel(qpos, qvel)
            }

            /// Advances the physics by one environment step with no episode bookkeeping
            /// (no reward, no termination, no time limit): for validating the model against
            /// MuJoCo beyond the point where an episode would have ended.
            pub fn simulate(&mut self, control: &[f64]) -> Result<()> {
                let n = self.inner.n_act();
                let a = continuous_action($name, Action::Continuous(control), n)?;
                self.inner.sim.step(a);
                Ok(())
            }

            pub fn qpos(&self) -> Vec<f64> {
                self.inner.sim.qpos()
            }

            pub fn qvel(&self) -> Vec<f64> {
                self.inner.sim.qvel()
            }

            /// Mass and inertia about the hinge axis of each body, by name.
            pub fn body_inertias(&self) -> Vec<(&'static str, f64, f64)> {
                self.inner
                    .sim
                    .spec()
                    .links
                    .iter()
                    .map(|l| {
                        let (m, i) = l.capsule.mass_inertia();
                        (l.name, m, i)
                    })
                    .collect()
            }
        }

        impl Env for $ty {
            type Snapshot = LocomotionSnapshot;

            fn name(&self) -> &'static str {
                $name
            }

            fn observation_dim(&self) -> usize {
                $obs
            }

            fn action_space(&self) -> ActionSpace {
                self.inner.action_space()
            }

            fn max_episode_steps(&self) -> usize {
                MAX_EPISODE_STEPS
            }

            fn reset(&mut self, seed: u64) -> Vec<f64> {
                self.inner.reset(seed);
                self.inner.observation()
            }

            /// `qpos[1..]` followed by `qvel` clipped to ±10.
            fn observation(&self) -> Vec<f64> {
                self.inner.observation()
            }

            fn step(&mut self, action: Action<'_>) -> Result<Step> {
                self.inner.step(action)
            }

            fn snapshot(&self) -> LocomotionSnapshot {
                self.inner.snapshot()
            }

            fn restore(&mut self, snapshot: &LocomotionSnapshot) {
                self.inner.restore(snapshot)
            }

            fn forward_position(&self) -> Option<f64> {
                Some(self.inner.sim.qpos()[0])
            }
        }
    };
}

locomotion_env!(
    /// Hopper-v4 on rapier2d: 11-dimensional observation, 3 torques in [−1, 1]. Unhealthy
    /// (terminated) when the torso height leaves (0.7, ∞), its angle (−0.2, 0.2), or any of
    /// `qpos[2..]`, `qvel` leaves (−100, 100).
    Hopper,
    "Hopper",
    hopper_spec(),
    Health {
        z: (0.7, f64::INFINITY),
        angle: (-0.2, 0.2),
        state: Some(100.0),
    },
    11
);

locomotion_env!(
    /// Walker2d-v4 on rapier2d: 17-dimensional observation, 6 torques in [−1, 1]. Unhealthy
    /// (terminated) when the torso height leaves (0.8, 2) or its angle (−1, 1).
    Walker,
    "Walker",
    walker_spec(),
    Health {
        z: (0.8, 2.0),
        angle: (-1.0, 1.0),
        state: None,
    },
    17
);
