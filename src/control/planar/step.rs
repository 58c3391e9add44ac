//! The state in MuJoCo's generalized coordinates (`qpos` / `qvel`) and the environment step:
//! motor couples and constraint forces applied, then rapier's integration.

use rapier2d::prelude::*;

use super::{Planar, FRAME_SKIP};

impl Planar {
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::walkers::{hopper_spec, walker_spec};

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
