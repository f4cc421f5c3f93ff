//! Mechanical ports: the interface between rotating components (seed 003, Appendix A).
//!
//! A port carries **forward** (from the source towards the wheels) the torque a component
//! delivers and the inertia it reflects, and **backward** (from the wheels towards the source)
//! the speed and angle it is turned at.
//!
//! Sign convention: positive torque drives the vehicle forwards; positive speed turns the shaft
//! in the forward-driving direction. A rigid gear of ratio `i` (input speed / output speed) and
//! efficiency `η` maps the forward quantities as `T_out = T_in·i·η` (power flowing forwards),
//! `J_out = J_in·i²`, and the backward quantities as `ω_in = ω_out·i`, `φ_in = φ_out·i`
//! (seed 003 eqs 6.18–6.20).

use crate::units::{KgM2, NewtonMeters, RadPerSec, Radians};

/// What a port passes forwards: torque and reflected inertia.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MechForward {
    pub torque: NewtonMeters,
    pub inertia: KgM2,
}

/// What a port passes backwards: speed and angle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MechBackward {
    pub speed: RadPerSec,
    pub angle: Radians,
}

impl MechForward {
    /// Through a rigid gear of ratio `i` and efficiency `eta` (seed 003 eqs 6.19–6.20; the
    /// efficiency applies in the direction the power flows).
    pub fn through_gear(self, ratio: f64, eta: f64) -> Self {
        let t = self.torque.0 * ratio;
        let t = if t >= 0.0 { t * eta } else { t / eta };
        MechForward {
            torque: NewtonMeters(t),
            inertia: KgM2(self.inertia.0 * ratio * ratio),
        }
    }
}

impl MechBackward {
    /// Back through a rigid gear of ratio `i`: the input side turns `i` times faster.
    pub fn through_gear(self, ratio: f64) -> Self {
        MechBackward {
            speed: RadPerSec(self.speed.0 * ratio),
            angle: Radians(self.angle.0 * ratio),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gear_maps_torque_inertia_and_speed() {
        let f = MechForward {
            torque: NewtonMeters(100.0),
            inertia: KgM2(2.0),
        }
        .through_gear(3.0, 0.9);
        assert!((f.torque.0 - 270.0).abs() < 1e-12);
        assert!((f.inertia.0 - 18.0).abs() < 1e-12);
        // Power flowing backwards (engine braking): the loss is charged on the other side.
        let r = MechForward {
            torque: NewtonMeters(-100.0),
            inertia: KgM2(0.0),
        }
        .through_gear(3.0, 0.9);
        assert!((r.torque.0 + 300.0 / 0.9).abs() < 1e-9);
        let b = MechBackward {
            speed: RadPerSec(10.0),
            angle: Radians(1.0),
        }
        .through_gear(3.0);
        assert_eq!(b.speed, RadPerSec(30.0));
    }
}
