//! The robot description (capsule geoms, hinges, gears) and MuJoCo's soft-constraint
//! parameters (`solref` / `solimp`, impedance, reference-acceleration gains).

/// Density of every geom (MuJoCo's default and the models' value).
pub const DENSITY: f64 = 1000.0;

/// A capsule geom in world coordinates at the reference pose (MuJoCo's `qpos0`).
#[derive(Clone, Copy, Debug)]
pub struct Capsule {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub radius: f64,
    pub friction: f64,
}

impl Capsule {
    pub(super) fn center(&self) -> [f64; 2] {
        [(self.a[0] + self.b[0]) / 2.0, (self.a[1] + self.b[1]) / 2.0]
    }

    pub(super) fn length(&self) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::walkers::hopper_spec;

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
}
