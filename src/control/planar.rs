//! Planar articulated robots (MuJoCo's Hopper / Walker2d models) on rapier2d.
//!
//! MuJoCo's x-z plane maps to rapier's x-y plane. The robot is one multibody: a free root (the
//! torso: MuJoCo's rootx / rootz slides and rooty hinge) and revolute children. MuJoCo's hinges
//! turn about −y, which is rapier's counter-clockwise positive angle, so joint angles carry over
//! unchanged; rooty turns about +y and is the negated rapier angle of the torso.

use rapier2d::prelude::*;

/// Density of every geom (MuJoCo's default and the models' value).
pub const DENSITY: f64 = 1000.0;
/// MuJoCo timestep of both models.
pub const TIMESTEP: f64 = 0.002;
/// MuJoCo steps per environment step.
pub const FRAME_SKIP: usize = 4;

/// A capsule geom in world coordinates at the reference pose (MuJoCo's `qpos0`).
#[derive(Clone, Copy, Debug)]
pub struct Capsule {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub radius: f64,
    pub friction: f64,
}

impl Capsule {
    fn center(&self) -> [f64; 2] {
        [(self.a[0] + self.b[0]) / 2.0, (self.a[1] + self.b[1]) / 2.0]
    }

    fn length(&self) -> f64 {
        ((self.b[0] - self.a[0]).powi(2) + (self.b[1] - self.a[1]).powi(2)).sqrt()
    }

    /// Mass and inertia about an axis perpendicular to the capsule through its centre, as
    /// MuJoCo's compiler computes them (`inertiafromgeom`): a cylinder plus two hemispheres
    /// whose inertia is approximated with the sphere's moved to the cylinder ends.
    pub fn mass_inertia(&self) -> (f64, f64) {
        let pi = std::f64::consts::PI;
        let (r, h) = (self.radius, self.length());
        let m_cyl = DENSITY * pi * r * r * h;
        let m_sph = DENSITY * 4.0 / 3.0 * pi * r * r * r;
        let i_cyl = m_cyl * (3.0 * r * r + h * h) / 12.0;
        let i_sph = m_sph * (2.0 * r * r / 5.0 + h * h / 4.0 + 3.0 * h * r / 8.0);
        (m_cyl + m_sph, i_cyl + i_sph)
    }
}

/// One body of the robot: its geom and, for all but the root, the hinge to its parent.
#[derive(Clone, Debug)]
pub struct LinkSpec {
    pub name: &'static str,
    pub capsule: Capsule,
    /// `(parent index, hinge position in world coordinates at qpos0)`; `None` for the root.
    pub hinge: Option<(usize, [f64; 2])>,
    /// Hinge range in degrees.
    pub range_deg: [f64; 2],
    pub armature: f64,
    pub damping: f64,
    /// Motor gear: torque = gear × clipped control.
    pub gear: f64,
}

/// A whole robot.
#[derive(Clone, Debug)]
pub struct RobotSpec {
    /// Links in parent-before-child order; link 0 is the torso (the free root).
    pub links: Vec<LinkSpec>,
    pub floor_friction: f64,
    /// Contact spring (natural frequency in Hz, damping ratio) against the floor.
    pub contact: (f64, f64),
    /// Joint-limit spring (natural frequency in Hz, damping ratio).
    pub limit: (f64, f64),
    /// rapier solver substeps per MuJoCo timestep.
    pub substeps: usize,
}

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
}

fn v(p: [f64; 2]) -> Vector {
    Vector::new(p[0] as Real, p[1] as Real)
}

impl Planar {
    pub fn new(spec: RobotSpec) -> Planar {
        let mut state = PlanarState {
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::default(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
        };
        let robot =
            InteractionGroups::new(Group::GROUP_1, Group::GROUP_2, InteractionTestMode::And);
        let ground =
            InteractionGroups::new(Group::GROUP_2, Group::GROUP_1, InteractionTestMode::And);

        let floor = state.bodies.insert(RigidBodyBuilder::fixed());
        state.colliders.insert_with_parent(
            ColliderBuilder::halfspace(rapier2d::na::Unit::new_unchecked(Vector::Y))
                .friction(spec.floor_friction as Real)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(ground),
            floor,
            &mut state.bodies,
        );

        let mut handles = Vec::with_capacity(spec.links.len());
        for link in &spec.links {
            let c = link.capsule;
            let center = c.center();
            let (mass, inertia) = c.mass_inertia();
            // Body origin at the centre of mass; colliders carry no mass of their own.
            let body = RigidBodyBuilder::dynamic()
                .translation(v(center))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    mass as Real,
                    inertia as Real,
                ))
                .can_sleep(false)
                .build();
            let h = state.bodies.insert(body);
            let local = |p: [f64; 2]| v([p[0] - center[0], p[1] - center[1]]);
            state.colliders.insert_with_parent(
                ColliderBuilder::capsule_from_endpoints(local(c.a), local(c.b), c.radius as Real)
                    .density(0.0)
                    .friction(c.friction as Real)
                    .friction_combine_rule(CoefficientCombineRule::Max)
                    .collision_groups(robot),
                h,
                &mut state.bodies,
            );
            handles.push(h);
        }
        let mut first_joint = None;
        for (i, link) in spec.links.iter().enumerate() {
            let Some((parent, at)) = link.hinge else {
                continue;
            };
            let pc = spec.links[parent].capsule.center();
            let cc = link.capsule.center();
            let deg = std::f64::consts::PI / 180.0;
            let joint = RevoluteJointBuilder::new()
                .local_anchor1(v([at[0] - pc[0], at[1] - pc[1]]))
                .local_anchor2(v([at[0] - cc[0], at[1] - cc[1]]))
                .limits([
                    (link.range_deg[0] * deg) as Real,
                    (link.range_deg[1] * deg) as Real,
                ])
                .softness(SpringCoefficients::new(
                    spec.limit.0 as Real,
                    spec.limit.1 as Real,
                ))
                .contacts_enabled(false);
            let h = state
                .multibody_joints
                .insert(handles[parent], handles[i], joint, true)
                .expect("a tree of links");
            first_joint.get_or_insert(h);
        }

        let mut params = IntegrationParameters {
            dt: TIMESTEP as Real,
            num_solver_iterations: spec.substeps,
            ..IntegrationParameters::default()
        };
        let contact = SpringCoefficients::new(spec.contact.0 as Real, spec.contact.1 as Real);
        params.contact_softness = contact;
        params.static_contact_softness = contact;

        let mut planar = Planar {
            spec,
            template: state.clone(),
            state,
            joint: first_joint.expect("a robot with joints"),
            pipeline: PhysicsPipeline::new(),
            params,
            gravity: Vector::new(0.0, -9.81),
            handles,
            dof: Vec::new(),
            link_ids: Vec::new(),
        };
        planar.finish_multibody();
        planar.template = planar.state.clone();
        planar
    }

    /// Makes the root free, then overwrites rapier's default damping (0.1 on every angular DoF,
    /// the root's included) and armature with the model's.
    fn finish_multibody(&mut self) {
        let s = &mut self.state;
        let (mb, _) = s.multibody_joints.get_mut(self.joint).expect("multibody");
        mb.forward_kinematics(&s.bodies, true);
        let (mut dof, mut link_ids) = (Vec::new(), Vec::new());
        for (i, &h) in self.handles.iter().enumerate() {
            let id = s.multibody_joints.rigid_body_link(h).expect("link").id;
            link_ids.push(id);
            let (mb, _) = s.multibody_joints.get(self.joint).expect("multibody");
            let link = mb.link(id).expect("link");
            debug_assert_eq!(i == 0, link.is_root());
            dof.push(link.assembly_id());
        }
        let (mb, _) = s.multibody_joints.get_mut(self.joint).expect("multibody");
        assert_eq!(mb.ndofs(), 3 + self.spec.links.len() - 1);
        mb.damping_mut().fill(0.0);
        mb.armature_mut().fill(0.0);
        for (i, link) in self.spec.links.iter().enumerate().skip(1) {
            mb.damping_mut()[dof[i]] = link.damping as Real;
            mb.armature_mut()[dof[i]] = link.armature as Real;
        }
        self.dof = dof;
        self.link_ids = link_ids;
    }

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

    /// Restores the reference pose and sets MuJoCo-convention `qpos` / `qvel` on top of
    /// it: `qpos = [x, z, rooty, hinges...]` with `x = 0, z = 1.25` (the torso centre at qpos0)
    /// and all angles 0 at the reference pose.
    pub fn set_qpos_qvel(&mut self, qpos: &[f64], qvel: &[f64]) {
        let n = self.spec.links.len() + 2;
        assert!(qpos.len() == n && qvel.len() == n);
        self.state = self.template.clone();
        let c0 = self.spec.links[0].capsule.center();
        let to_rapier = |q: &[f64], ref_x: f64, ref_z: f64| -> Vec<Real> {
            let mut out: Vec<Real> = vec![0.0; n];
            out[0] = (q[0] - ref_x) as Real;
            out[1] = (q[1] - ref_z) as Real;
            out[2] = -q[2] as Real;
            out
        };
        let mut disp = to_rapier(qpos, 0.0, c0[1]);
        let mut vel = to_rapier(qvel, 0.0, 0.0);
        for i in 1..self.spec.links.len() {
            disp[self.dof[i]] = qpos[i + 2] as Real;
            vel[self.dof[i]] = qvel[i + 2] as Real;
        }
        let root = self.joint;
        let s = &mut self.state;
        let (mb, _) = s.multibody_joints.get_mut(root).expect("multibody");
        mb.apply_displacements(&disp);
        mb.forward_kinematics(&s.bodies, false);
        mb.update_rigid_bodies(&mut s.bodies, true);
        mb.generalized_velocity_mut().copy_from_slice(&vel);
        // The step reads the links' rigid-body velocities too: make them agree.
        for (&h, &id) in self.handles.iter().zip(&self.link_ids) {
            let (mb, _) = s.multibody_joints.get(root).expect("multibody");
            let body_vel = mb.body_jacobian(id) * mb.generalized_velocity();
            let rb = &mut s.bodies[h];
            rb.set_linvel(Vector::new(body_vel[0], body_vel[1]), true);
            rb.set_angvel(body_vel[2], true);
        }
    }

    /// MuJoCo-convention generalized positions `[x, z, rooty, hinge angles...]`.
    pub fn qpos(&self) -> Vec<f64> {
        let mb = self.multibody();
        let torso = &self.state.bodies[self.handles[0]];
        let t = torso.translation();
        let mut q = vec![t.x as f64, t.y as f64, -(torso.rotation().angle() as f64)];
        for &id in &self.link_ids[1..] {
            q.push(mb.link(id).expect("link").joint().coords()[2] as f64);
        }
        q
    }

    /// MuJoCo-convention generalized velocities `[vx, vz, rooty rate, hinge rates...]`.
    pub fn qvel(&self) -> Vec<f64> {
        let gv = self.multibody().generalized_velocity();
        let mut q = vec![gv[0] as f64, gv[1] as f64, -(gv[2] as f64)];
        for i in 1..self.spec.links.len() {
            q.push(gv[self.dof[i]] as f64);
        }
        q
    }

    /// One environment step: `FRAME_SKIP` MuJoCo timesteps with the hinge torques
    /// `gear × clip(control, −1, 1)`.
    pub fn step(&mut self, control: &[f64]) {
        let s = &mut self.state;
        for &h in &self.handles {
            s.bodies[h].reset_torques(false);
        }
        for (i, link) in self.spec.links.iter().enumerate().skip(1) {
            let (parent, _) = link.hinge.unwrap();
            let tau = (link.gear * control[i - 1].clamp(-1.0, 1.0)) as Real;
            // Equal and opposite couple: a generalized force on this hinge only.
            s.bodies[self.handles[i]].add_torque(tau, true);
            s.bodies[self.handles[parent]].add_torque(-tau, true);
        }
        for _ in 0..FRAME_SKIP {
            self.pipeline.step(
                self.gravity,
                &self.params,
                &mut s.islands,
                &mut s.broad_phase,
                &mut s.narrow_phase,
                &mut s.bodies,
                &mut s.colliders,
                &mut s.impulse_joints,
                &mut s.multibody_joints,
                &mut s.soft_bodies,
                &mut s.ccd,
                &(),
                &(),
            );
        }
    }

    pub fn state(&self) -> &PlanarState {
        &self.state
    }

    pub fn set_state(&mut self, state: &PlanarState) {
        self.state = state.clone();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::walkers::{hopper_spec, walker_spec};

    #[test]
    fn dof_damping_and_armature_are_the_models_root_included() {
        for spec in [hopper_spec(), walker_spec()] {
            let p = Planar::new(spec.clone());
            let mb = p.multibody();
            assert_eq!(mb.ndofs(), spec.links.len() + 2);
            for k in 0..3 {
                assert_eq!(
                    (mb.damping()[k], mb.armature()[k]),
                    (0.0, 0.0),
                    "root DoF {k}"
                );
            }
            for (i, link) in spec.links.iter().enumerate().skip(1) {
                assert_eq!(mb.damping()[p.dof[i]], link.damping as Real);
                assert_eq!(mb.armature()[p.dof[i]], link.armature as Real);
            }
        }
    }

    #[test]
    fn qpos_qvel_round_trip_through_rapier() {
        let mut p = Planar::new(walker_spec());
        let qpos = [0.1, 1.2, 0.05, -0.3, -0.2, 0.1, -0.4, -0.1, 0.2];
        let qvel = [0.5, -0.2, 1.0, -2.0, 0.3, 0.7, -0.1, 0.4, -0.6];
        p.set_qpos_qvel(&qpos, &qvel);
        for (a, b) in p.qpos().iter().zip(qpos) {
            assert!((a - b).abs() < 1e-5, "{:?}", p.qpos());
        }
        for (a, b) in p.qvel().iter().zip(qvel) {
            assert!((a - b).abs() < 1e-5, "{:?}", p.qvel());
        }
    }

    #[test]
    fn hinge_torques_are_internal() {
        // In free flight gravity exerts no torque about the centre of mass, so the motor
        // couples must leave the angular momentum about it at zero. A torque on the child
        // alone would add 200 N·m × 0.008 s = 1.6 kg·m²/s per unit control.
        let spec = hopper_spec();
        let mut p = Planar::new(spec.clone());
        let mut qpos = vec![0.0; 6];
        qpos[1] = 3.0;
        p.set_qpos_qvel(&qpos, &[0.0; 6]);
        p.step(&[1.0, -1.0, 1.0]);
        let mut b = Vec::new();
        for (i, &h) in p.handles.iter().enumerate() {
            let (m, inertia) = spec.links[i].capsule.mass_inertia();
            let rb = &p.state.bodies[h];
            let (c, v) = (rb.center_of_mass(), rb.linvel());
            let w = rb.angvel() as f64;
            b.push((
                m, inertia, c.x as f64, c.y as f64, v.x as f64, v.y as f64, w,
            ));
        }
        let mt: f64 = b.iter().map(|t| t.0).sum();
        type Body = (f64, f64, f64, f64, f64, f64, f64);
        let avg = |f: fn(&Body) -> f64| b.iter().map(|t| t.0 * f(t)).sum::<f64>() / mt;
        let (cx, cy, vx, vy) = (avg(|t| t.2), avg(|t| t.3), avg(|t| t.4), avg(|t| t.5));
        let l: f64 = b
            .iter()
            .map(|&(m, i, x, y, u, v, w)| i * w + m * ((x - cx) * (v - vy) - (y - cy) * (u - vx)))
            .sum();
        let spin: f64 = b.iter().map(|t| (t.1 * t.6).abs()).sum();
        assert!(spin > 0.1, "the torques did act: {spin}");
        assert!(
            l.abs() < 1e-2,
            "angular momentum about the COM: {l} (spin {spin})"
        );
    }
}
