//! Building the rapier multibody of a [`RobotSpec`]: bodies at the capsules' centres of mass,
//! revolute joints, the model's damping and armature, and MuJoCo's inverse weights at the
//! reference pose.

use rapier2d::prelude::*;

use super::spec::RobotSpec;
use super::{v, Planar, PlanarState, TIMESTEP};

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
}
