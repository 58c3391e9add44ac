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

use rapier2d::prelude::*;

/// Density of every geom (MuJoCo's default and the models' value).
pub const DENSITY: f64 = 1000.0;
/// MuJoCo timestep of both models.
pub const TIMESTEP: f64 = 0.002;
/// MuJoCo steps per environment step.
pub const FRAME_SKIP: usize = 4;
/// Projected Gauss-Seidel sweeps over the constraint rows (at most) and the stopping
/// tolerance on the largest acceleration change of a sweep (m/s² or rad/s²).
const PGS_ITERATIONS: usize = 200;
const PGS_TOLERANCE: f64 = 1e-9;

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
    /// Contacts of the geoms with the floor (MuJoCo's mixed `solref` / `solimp` of the pair).
    pub contact: Soft,
    /// MuJoCo's contact margin of a geom-floor pair (the sum of the two geoms' margins): a
    /// contact exists, and its impedance is measured, from that distance on.
    pub contact_margin: f64,
    /// Joint limits (the joints' `solref` / `solimp`; margin 0).
    pub limit: Soft,
    /// rapier integration substeps per MuJoCo timestep.
    pub substeps: usize,
}

/// MuJoCo's soft-constraint parameters: `solref = (timeconst, dampratio)` and
/// `solimp = (dmin, dmax, width, midpoint, power)` (standard, positive format).
#[derive(Clone, Copy, Debug)]
pub struct Soft {
    pub solref: (f64, f64),
    pub solimp: [f64; 5],
}

impl Soft {
    /// MuJoCo's defaults: `solref = (0.02, 1)`, `solimp = (0.9, 0.95, 0.001, 0.5, 2)`.
    pub const MUJOCO_DEFAULT: Soft = Soft {
        solref: (0.02, 1.0),
        solimp: [0.9, 0.95, 0.001, 0.5, 2.0],
    };

    /// Impedance `d(r)` at constraint violation `r = dist − margin` (MuJoCo's `getimpedance`).
    pub fn impedance(&self, r: f64) -> f64 {
        let [d0, d1, width, mid, power] = self.solimp;
        if d0 == d1 || width <= 1e-15 {
            return 0.5 * (d0 + d1);
        }
        let x = (r / width).abs();
        if x >= 1.0 {
            return d1;
        }
        let y = if power == 1.0 {
            x
        } else if x <= mid {
            x.powf(power) / mid.powf(power - 1.0)
        } else {
            1.0 - (1.0 - x).powf(power) / (1.0 - mid).powf(power - 1.0)
        };
        d0 + y * (d1 - d0)
    }

    /// Reference-acceleration stiffness and damping `(K, B)`: `aref = −B v − K d(r) r`.
    pub fn stiffness_damping(&self) -> (f64, f64) {
        let (tc, ratio) = self.solref;
        let dmax = self.solimp[1];
        (
            1.0 / (dmax * dmax * tc * tc * ratio * ratio),
            2.0 / (dmax * tc),
        )
    }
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
    /// Generalized force applied in the last timestep (motors and constraints), to turn the
    /// multibody's last free acceleration into the current one; `None` right after a reset.
    applied: Option<Vec<f64>>,
}

/// One scalar soft constraint row (a joint limit or a pyramid edge of a contact), MuJoCo's
/// `efc_*` arrays.
struct Row {
    /// Jacobian over rapier's generalized velocities.
    jac: Vec<f64>,
    /// Reference acceleration `−B v − K d r`.
    aref: f64,
    /// Regulariser `R`.
    reg: f64,
    /// Where the force acts: `None` for a joint limit (a generalized force), else the link and
    /// the contact point with the force direction per unit row force.
    at: Option<(usize, [f64; 2], [f64; 2])>,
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
            applied: None,
        };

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
            // No colliders: contacts and joint limits are MuJoCo's soft constraints, solved
            // in `constraint_forces` and applied as forces.
            let h = state.bodies.insert(body);
            // Make the mass effective now (rapier would at the first step): the inverse
            // weights below are read before any step.
            state.bodies[h].recompute_mass_properties_from_colliders(&state.colliders);
            handles.push(h);
        }
        let mut first_joint = None;
        for (i, link) in spec.links.iter().enumerate() {
            let Some((parent, at)) = link.hinge else {
                continue;
            };
            let pc = spec.links[parent].capsule.center();
            let cc = link.capsule.center();
            let joint = RevoluteJointBuilder::new()
                .local_anchor1(v([at[0] - pc[0], at[1] - pc[1]]))
                .local_anchor2(v([at[0] - cc[0], at[1] - cc[1]]))
                .contacts_enabled(false);
            let h = state
                .multibody_joints
                .insert(handles[parent], handles[i], joint, true)
                .expect("a tree of links");
            first_joint.get_or_insert(h);
        }

        let params = IntegrationParameters {
            dt: TIMESTEP as Real,
            num_solver_iterations: spec.substeps,
            ..IntegrationParameters::default()
        };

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
            dof_invweight0: Vec::new(),
            body_invweight0: Vec::new(),
        };
        planar.finish_multibody();
        planar.invweights();
        planar.template = planar.state.clone();
        planar
    }

    /// MuJoCo's `dof_invweight0` and `body_invweight0` (translational) at the reference pose:
    /// they scale the constraint regularisers `R`.
    fn invweights(&mut self) {
        let s = &mut self.state;
        let (mb, _) = s.multibody_joints.get_mut(self.joint).expect("multibody");
        self.dof_invweight0 = mb
            .dof_inverse_inertia(&s.bodies)
            .iter()
            .map(|&x| x as f64)
            .collect();
        let n = mb.ndofs();
        self.body_invweight0 = self
            .link_ids
            .iter()
            .map(|&id| {
                let jac = mb.body_jacobian(id);
                // Rows vx, vy of the link's centre of mass; MuJoCo's third, out-of-plane row is
                // zero but still counts in the average.
                let mut trace = 0.0;
                for r in 0..2 {
                    let mut w = DVector::from_fn(n, |k, _| jac[(r, k)]);
                    mb.inv_augmented_mass().solve_mut(&mut w);
                    trace += (0..n)
                        .map(|k| jac[(r, k)] as f64 * w[k] as f64)
                        .sum::<f64>();
                }
                trace / 3.0
            })
            .collect();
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
        let n = self.spec.links.len() + 2;
        let mut motor = vec![0.0; n];
        for (i, link) in self.spec.links.iter().enumerate().skip(1) {
            motor[self.dof[i]] = link.gear * control[i - 1].clamp(-1.0, 1.0);
        }
        for _ in 0..FRAME_SKIP {
            let (generalized, rows, forces) = self.constraint_forces(&motor);
            let s = &mut self.state;
            for &h in &self.handles {
                let rb = &mut s.bodies[h];
                rb.reset_torques(false);
                rb.reset_forces(false);
            }
            let mut hinge = motor.clone();
            for (row, &f) in rows.iter().zip(&forces) {
                match row.at {
                    None => {
                        for (h, j) in hinge.iter_mut().zip(&row.jac) {
                            *h += j * f;
                        }
                    }
                    Some((link, p, dir)) => {
                        s.bodies[self.handles[link]].add_force_at_point(
                            Vector::new((dir[0] * f) as Real, (dir[1] * f) as Real),
                            Vector::new(p[0] as Real, p[1] as Real),
                            true,
                        );
                    }
                }
            }
            for (i, link) in self.spec.links.iter().enumerate().skip(1) {
                let (parent, _) = link.hinge.unwrap();
                let tau = hinge[self.dof[i]] as Real;
                // Equal and opposite couple: a generalized force on this hinge only.
                s.bodies[self.handles[i]].add_torque(tau, true);
                s.bodies[self.handles[parent]].add_torque(-tau, true);
            }
            let mut applied = motor.clone();
            for (a, g) in applied.iter_mut().zip(&generalized) {
                *a += g;
            }
            s.applied = Some(applied);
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

    /// MuJoCo's constraint forces at the current state for the hinge torques `motor`
    /// (generalized): joint limits and pyramidal-cone floor contacts as soft constraints,
    /// `(A + R) f = aref − a0` with `f ≥ 0` (A = J M⁻¹ Jᵀ, a0 = J × the unconstrained
    /// acceleration), solved by projected Gauss-Seidel. Returns the generalized constraint
    /// force, the rows and their forces.
    fn constraint_forces(&mut self, motor: &[f64]) -> (Vec<f64>, Vec<Row>, Vec<f64>) {
        let n = motor.len();
        let s = &mut self.state;
        let (mb, _) = s.multibody_joints.get(self.joint).expect("multibody");
        let qdot: Vec<f64> = mb
            .generalized_velocity()
            .iter()
            .map(|&x| x as f64)
            .collect();
        let mut rows = Vec::new();
        let deg = std::f64::consts::PI / 180.0;
        let (k_lim, b_lim) = self.spec.limit.stiffness_damping();
        for (i, link) in self.spec.links.iter().enumerate().skip(1) {
            let j = self.dof[i];
            let q = mb.link(self.link_ids[i]).expect("link").joint().coords()[2] as f64;
            for (sign, dist) in [
                (1.0, q - link.range_deg[0] * deg),
                (-1.0, link.range_deg[1] * deg - q),
            ] {
                if dist < 0.0 {
                    let imp = self.spec.limit.impedance(dist);
                    let mut jac = vec![0.0; n];
                    jac[j] = sign;
                    rows.push(Row {
                        jac,
                        aref: -b_lim * sign * qdot[j] - k_lim * imp * dist,
                        reg: (1.0 - imp) / imp * self.dof_invweight0[j],
                        at: None,
                    });
                }
            }
        }
        let (k_con, b_con) = self.spec.contact.stiffness_damping();
        let margin = self.spec.contact_margin;
        for (i, link) in self.spec.links.iter().enumerate() {
            let rb = &s.bodies[self.handles[i]];
            let c = link.capsule;
            let center = c.center();
            let com = rb.translation();
            let rot = rb.rotation();
            for end in [c.a, c.b] {
                let e = *rot * v([end[0] - center[0], end[1] - center[1]]) + com;
                let (ex, ey) = (e.x as f64, e.y as f64);
                let dist = ey - c.radius;
                if dist >= margin {
                    continue;
                }
                // MuJoCo's plane-sphere contact point: midway between the surfaces.
                let p = [ex, ey - c.radius - dist / 2.0];
                let (rx, ry) = (p[0] - com.x as f64, p[1] - com.y as f64);
                let jac = mb.body_jacobian(self.link_ids[i]);
                let jx: Vec<f64> = (0..n)
                    .map(|k| jac[(0, k)] as f64 - ry * jac[(2, k)] as f64)
                    .collect();
                let jy: Vec<f64> = (0..n)
                    .map(|k| jac[(1, k)] as f64 + rx * jac[(2, k)] as f64)
                    .collect();
                let mu = c.friction.max(self.spec.floor_friction);
                let r = dist - margin;
                let imp = self.spec.contact.impedance(r);
                let diag = self.body_invweight0[i] * (1.0 + mu * mu);
                let r_py = 2.0 * mu * mu * (1.0 - imp) / imp * diag;
                // Pyramid edges n ± μ t along the plane, and the two edges n ± μ t2 across it,
                // whose t2 part vanishes in the plane: one row with half the regulariser.
                for (t, reg) in [(mu, r_py), (-mu, r_py), (0.0, r_py / 2.0)] {
                    let jrow: Vec<f64> = jy.iter().zip(&jx).map(|(y, x)| y + t * x).collect();
                    let vel: f64 = jrow.iter().zip(&qdot).map(|(a, b)| a * b).sum();
                    rows.push(Row {
                        jac: jrow,
                        aref: -b_con * vel - k_con * imp * r,
                        reg,
                        at: Some((i, p, [t, 1.0])),
                    });
                }
            }
        }
        if rows.is_empty() {
            return (vec![0.0; n], rows, Vec::new());
        }
        // M⁻¹ at the current configuration, and the unconstrained acceleration: rapier's free
        // acceleration of the last substep, with the last timestep's applied generalized force
        // swapped for this one's motor torques.
        let (mb, _) = s.multibody_joints.get_mut(self.joint).expect("multibody");
        let acc: Vec<f64> = mb
            .generalized_acceleration()
            .iter()
            .map(|&x| x as f64)
            .collect();
        if s.applied.is_none() {
            // Fresh state: no factorised mass matrix from a last substep yet.
            mb.dof_inverse_inertia(&s.bodies);
        }
        let minv = |x: &[f64]| -> Vec<f64> {
            let mut w = DVector::from_fn(n, |k, _| x[k] as Real);
            mb.inv_augmented_mass().solve_mut(&mut w);
            w.iter().map(|&x| x as f64).collect()
        };
        let a0 = match &s.applied {
            Some(prev) => {
                let delta: Vec<f64> = motor.iter().zip(prev).map(|(m, p)| m - p).collect();
                acc.iter().zip(minv(&delta)).map(|(a, d)| a + d).collect()
            }
            None => {
                // Fresh state: gravity and the motors, no velocity-dependent terms.
                let mut force = motor.to_vec();
                for (i, link) in self.spec.links.iter().enumerate() {
                    let (m, _) = link.capsule.mass_inertia();
                    let jac = mb.body_jacobian(self.link_ids[i]);
                    for (k, f) in force.iter_mut().enumerate() {
                        *f += m * self.gravity.y as f64 * jac[(1, k)] as f64;
                    }
                }
                minv(&force)
            }
        };
        let w: Vec<Vec<f64>> = rows.iter().map(|r| minv(&r.jac)).collect();
        let m = rows.len();
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let a: Vec<Vec<f64>> = rows
            .iter()
            .map(|r| w.iter().map(|wk| dot(&r.jac, wk)).collect())
            .collect();
        let b: Vec<f64> = rows.iter().map(|r| r.aref - dot(&r.jac, &a0)).collect();
        let mut f = vec![0.0; m];
        for _ in 0..PGS_ITERATIONS {
            let mut change: f64 = 0.0;
            for i in 0..m {
                let res = dot(&a[i], &f) + rows[i].reg * f[i] - b[i];
                let new = (f[i] - res / (a[i][i] + rows[i].reg)).max(0.0);
                change = change.max((new - f[i]).abs() * (a[i][i] + rows[i].reg));
                f[i] = new;
            }
            if change < PGS_TOLERANCE {
                break;
            }
        }
        let mut generalized = vec![0.0; n];
        for (r, &fi) in rows.iter().zip(&f) {
            for (g, j) in generalized.iter_mut().zip(&r.jac) {
                *g += j * fi;
            }
        }
        (generalized, rows, f)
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
    fn soft_constraint_parameters_are_mujocos() {
        // MuJoCo 4.0.1's efc_KBIP for solref (0.02, 1): K = 2770.08, B = 105.26 with dmax 0.95;
        // the Hopper's contacts (dmax 0.8): 3906.25, 125.
        let (k, b) = Soft::MUJOCO_DEFAULT.stiffness_damping();
        assert!(
            (k - 2770.0831).abs() < 1e-3 && (b - 105.26316).abs() < 1e-4,
            "{k} {b}"
        );
        let (k, b) = hopper_spec().contact.stiffness_damping();
        assert!(
            (k - 3906.25).abs() < 1e-9 && (b - 125.0).abs() < 1e-9,
            "{k} {b}"
        );
        let d = |r: f64| Soft::MUJOCO_DEFAULT.impedance(r);
        assert_eq!((d(0.0), d(-0.002), d(0.5)), (0.9, 0.95, 0.95));
        assert!((d(-0.0005) - 0.925).abs() < 1e-12 && (d(-0.00025) - 0.90625).abs() < 1e-12);
        assert_eq!(hopper_spec().contact.impedance(-0.003), 0.8);
    }

    #[test]
    fn inverse_weights_are_mujocos() {
        // MuJoCo's dof_invweight0 and body_invweight0[:, 0] for Walker2d-v4 (walker2d.xml).
        let p = Planar::new(walker_spec());
        let dof = [
            6.02491, 12.10615, 9.59529, 18.21142, 12.10615, 9.59529, 18.21142,
        ];
        // The root: MuJoCo's rootx, rootz, rooty are rapier's x, y and (negated) angle.
        for (k, want) in [0.20743, 0.04852].into_iter().chain(dof).enumerate() {
            let got = if k < 3 {
                p.dof_invweight0[k]
            } else {
                p.dof_invweight0[p.dof[k - 2]]
            };
            assert!((got - want).abs() < 2e-4 * want, "dof {k}: {got} vs {want}");
        }
        let body = [0.08532, 0.06052, 0.063, 0.13475, 0.06052, 0.063, 0.13475];
        for (i, want) in body.into_iter().enumerate() {
            let got = p.body_invweight0[i];
            assert!((got - want).abs() < 2e-4, "body {i}: {got} vs {want}");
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
