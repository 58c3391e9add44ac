//! Planar articulated robots (MuJoCo's Hopper / Walker2d models) on rapier2d.
//!
//! MuJoCo's x-z plane maps to rapier's x-y plane. The robot is one multibody: a free root (the
//! torso: MuJoCo's rootx / rootz slides and rooty hinge) and revolute children. MuJoCo's hinges
//! turn about −y, which is rapier's counter-clockwise positive angle, so joint angles carry over
//! unchanged; rooty turns about +y and is the negated rapier angle of the torso.
//!
//! rapier only integrates the multibody (motor couples, gravity, damping, armature). Joint
//! limits and floor contacts are MuJoCo's soft constraints, solved here once per 0.002 s
//! timestep and applied as forces: MuJoCo's Walker violates its limits by up to 0.24 rad and
//! sinks its feet 3 cm into the floor (its constraint accelerations leak 5–10 % of the
//! unconstrained ones and relax at 8 Hz), which rapier's near-rigid limits and contacts did not
//! follow (the Walker fell at step 26 of the fixture, MuJoCo's did not). Each constraint row has
//! MuJoCo's reference acceleration `aref = −B v − K d(r) r` (solref, solimp), regulariser
//! `R = (1 − d)/d × diagApprox` (dof_invweight0 for limits, 2μ²(1 + μ²) body_invweight0 for the
//! edges of a pyramidal friction cone), and `(A + R) f = aref − a0`, `f ≥ 0`.
//!
//! The simulator, one file per part: `spec` (the robot description and MuJoCo's soft-constraint
//! parameters), `build` (the rapier multibody of a spec and MuJoCo's inverse weights),
//! `constraints` (joint limits and floor contacts solved as MuJoCo's soft constraints) and
//! `step` (MuJoCo-convention `qpos` / `qvel` and the environment step). This file holds the
//! simulator's state.

mod build;
mod constraints;
mod spec;
mod step;

pub use spec::{Capsule, LinkSpec, RobotSpec, Soft};

use rapier2d::prelude::*;

/// MuJoCo timestep of both models.
pub const TIMESTEP: f64 = 0.002;
/// MuJoCo steps per environment step.
pub const FRAME_SKIP: usize = 4;

/// The simulated state: every rapier set that a step reads or writes. Cloning it and stepping
/// the clone continues bit-identically.
#[derive(Clone)]
pub struct PlanarState {
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    /// Generalized force applied in the last timestep (motors and constraints), to turn the
    /// multibody's last free acceleration into the current one; `None` right after a reset.
    applied: Option<Vec<f64>>,
}

/// A robot in a world with a floor.
pub struct Planar {
    spec: RobotSpec,
    state: PlanarState,
    pipeline: PhysicsPipeline,
    params: IntegrationParameters,
    gravity: Vector,
    handles: Vec<RigidBodyHandle>,
    /// Any joint of the robot's multibody (all links share one), to look the multibody up.
    joint: MultibodyJointHandle,
    /// Link index -> index of its first DoF in rapier's generalized vector.
    dof: Vec<usize>,
    /// Link index -> rapier's link id inside the multibody.
    link_ids: Vec<usize>,
    /// The reference pose, restored by every reset.
    template: PlanarState,
    /// MuJoCo's `dof_invweight0`: diag(M⁻¹) at the reference pose, per generalized DoF.
    dof_invweight0: Vec<f64>,
    /// MuJoCo's translational `body_invweight0` per link: a third of the trace of the
    /// translational block of J M⁻¹ Jᵀ at the link's centre of mass, at the reference pose.
    body_invweight0: Vec<f64>,
}

/// A copy that continues bit-identically: the state and the constants, with a fresh pipeline
/// (rapier's pipeline keeps only scratch buffers between steps, which a snapshot's
/// bit-identical restore already relies on).
impl Clone for Planar {
    fn clone(&self) -> Self {
        Planar {
            spec: self.spec.clone(),
            state: self.state.clone(),
            pipeline: PhysicsPipeline::new(),
            params: self.params,
            gravity: self.gravity,
            handles: self.handles.clone(),
            joint: self.joint,
            dof: self.dof.clone(),
            link_ids: self.link_ids.clone(),
            template: self.template.clone(),
            dof_invweight0: self.dof_invweight0.clone(),
            body_invweight0: self.body_invweight0.clone(),
        }
    }
}

fn v(p: [f64; 2]) -> Vector {
    Vector::new(p[0] as Real, p[1] as Real)
}

impl Planar {
    pub fn spec(&self) -> &RobotSpec {
        &self.spec
    }

    fn multibody(&self) -> &Multibody {
        self.state
            .multibody_joints
            .get(self.joint)
            .expect("multibody")
            .0
    }

    pub fn state(&self) -> &PlanarState {
        &self.state
    }

    pub fn set_state(&mut self, state: &PlanarState) {
        self.state = state.clone();
    }
}
