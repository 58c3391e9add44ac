//! Joint limits and floor contacts as MuJoCo's soft constraints: the constraint rows, their
//! reference accelerations and regularisers, solved by projected Gauss-Seidel.

use rapier2d::prelude::*;

use super::{v, Planar};

/// Projected Gauss-Seidel sweeps over the constraint rows (at most) and the stopping
/// tolerance on the largest acceleration change of a sweep (m/s² or rad/s²).
const PGS_ITERATIONS: usize = 200;
const PGS_TOLERANCE: f64 = 1e-9;

/// One scalar soft constraint row (a joint limit or a pyramid edge of a contact), MuJoCo's
/// `efc_*` arrays.
pub(super) struct Row {
    /// Jacobian over rapier's generalized velocities.
    pub(super) jac: Vec<f64>,
    /// Reference acceleration `−B v − K d r`.
    pub(super) aref: f64,
    /// Regulariser `R`.
    pub(super) reg: f64,
    /// Where the force acts: `None` for a joint limit (a generalized force), else the link and
    /// the contact point with the force direction per unit row force.
    pub(super) at: Option<(usize, [f64; 2], [f64; 2])>,
}

impl Planar {
    /// MuJoCo's constraint forces at the current state for the hinge torques `motor`
    /// (generalized): joint limits and pyramidal-cone floor contacts as soft constraints,
    /// `(A + R) f = aref − a0` with `f ≥ 0` (A = J M⁻¹ Jᵀ, a0 = J × the unconstrained
    /// acceleration), solved by projected Gauss-Seidel. Returns the generalized constraint
    /// force, the rows and their forces.
    pub(super) fn constraint_forces(&mut self, motor: &[f64]) -> (Vec<f64>, Vec<Row>, Vec<f64>) {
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
}
