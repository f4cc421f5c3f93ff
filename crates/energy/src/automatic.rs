//! The torque converter and the automatic gearbox, quasi-statically.
//!
//! # The converter over a step
//! With the turbine (gearbox input) at its mid-step speed `ω_t` and the road needing `T_req`
//! there, the converter's own model ([`drivelab_models::torque_converter`]) gives the pump
//! speed: the `ω_p` at which its turbine torque `T_t(ω_p, ω_t) = TR(ν)·MP(ν)·(ω_p/ω_ref)² −
//! T_drag(ω_t)` (with `ν = ω_t/ω_p`) is what the road needs. `T_t` rises with `ω_p` at a fixed
//! turbine speed, so the root is bracketed between idle and the engine's top speed:
//! * **drive** (`T_req` above what the converter gives at idle): the engine turns at that
//!   `ω_p` and delivers the pump torque `T_p`; the converter dissipates `T_p·ω_p − T_t·ω_t`;
//! * **creep and coasting** (below it): the engine idles; the converter's turbine torque at
//!   idle is more than the road needs and the service brakes take the rest (a vehicle held at a
//!   standstill in gear loads its engine with the stall torque at idle, as on the road). Where the
//!   turbine would drive the pump beyond the engine's drag with fuel cut, the pump runs up to the
//!   speed where the two balance;
//! * beyond the top speed the step is short of torque, which the time loop treats as full load.
//!
//! The engine's speed follows the pump from step to step; the change in its kinetic energy is
//! the engine's work (speeding up, with its fuel) or the converter's loss (slowing down), as a
//! gear change's synchronisation is for a clutch.
//!
//! # Lock-up and gears
//! The automatic TCU's own rules ([`drivelab_controls::automatic_tcu::AutomaticTcu`]): the
//! lock-up closes and opens at its speeds with their hysteresis, and the gear follows its shift
//! schedule or VECTO's shift polygons, with the engine's load standing in for the pedal of a
//! two-parameter schedule. Locked, the converter turns as one shaft (the dry clutch's locked
//! case). Shifts are instantaneous: the power shift's torque and inertia phases, which the
//! forward mode steps, are below a one-second step; the turbine's jump in speed at a shift is
//! dissipated in the shift elements (`Gearbox_ShiftLoss_J`).
//!
//! **Key decision:** the pump speed is solved, not stepped: the converter's slip dynamics
//! (seconds at a launch) are fast against a fleet study's step and slow against its cost.

use drivelab_controls::automatic_tcu::AutomaticTcu;
use drivelab_core::CoreError;
use drivelab_models::automatic_gearbox::AutomaticGearbox;
use drivelab_models::torque_converter::{ConverterTorques, TorqueConverter};
use drivelab_sim::VehicleParams;

/// Iterations of the pump-speed search.
const ITER: usize = 80;
/// Its tolerance, rad/s.
const W_TOL: f64 = 1e-10;

/// An automatic transmission as the energy mode uses it.
#[derive(Debug, Clone)]
pub struct Automatic {
    pub gearbox: AutomaticGearbox,
    pub tcu: AutomaticTcu,
    pub converter: TorqueConverter,
}

/// The converter's operating point over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Slip {
    /// Pump (engine) speed, rad/s.
    pub w_pump: f64,
    pub torques: ConverterTorques,
    /// Turbine torque the converter could not give at the engine's top speed, N·m.
    pub short_nm: f64,
}

impl Automatic {
    /// Builds the converter, gearbox and TCU of a vehicle with an automatic transmission;
    /// `None` for one without.
    pub fn new(p: &VehicleParams) -> Result<Option<Self>, CoreError> {
        let (converter, gearbox, tcu) = match p.transmission()? {
            drivelab_sim::vehicle::Transmission::Automatic {
                converter,
                gearbox,
                tcu,
            } => (converter, gearbox, tcu),
            drivelab_sim::vehicle::Transmission::Stepped { .. } => return Ok(None),
        };
        let gearbox = gearbox.build()?;
        let tcu = tcu.build(
            gearbox.ratios(),
            gearbox.shift_table(),
            gearbox.element_count(),
        )?;
        Ok(Some(Self {
            converter: converter.build()?,
            gearbox,
            tcu,
        }))
    }

    /// Pump and turbine inertia, kg·m².
    pub fn inertias(&self) -> (f64, f64) {
        (self.converter.pump_inertia, self.converter.turbine_inertia)
    }

    /// The pump speed at which the turbine, at `w_t`, gives `t_req` — between `w_idle` and
    /// `w_top`; at `w_idle` where the converter gives more even there, and there the pump
    /// runs up to where `drag(ω_p)` (the engine's torque to spin with fuel cut, friction and
    /// auxiliaries) balances the pump torque if that is faster.
    pub fn slip(
        &self,
        w_t: f64,
        t_req: f64,
        w_idle: f64,
        w_top: f64,
        drag: impl Fn(f64) -> f64,
    ) -> Slip {
        let tc = &self.converter;
        let at = |w: f64| Slip {
            w_pump: w,
            torques: tc.torques(w, w_t),
            short_nm: 0.0,
        };
        let lo = at(w_idle);
        if lo.torques.turbine >= t_req {
            // Idling, or driven by the turbine beyond the engine's drag.
            let over = |s: &Slip| -(s.torques.pump + drag(s.w_pump));
            if over(&lo) <= 0.0 || w_t <= w_idle {
                return lo;
            }
            let hi = at(w_t);
            if over(&hi) > 0.0 {
                return hi;
            }
            return bisect(lo, hi, |s| -over(s), at);
        }
        let hi = at(w_top);
        if hi.torques.turbine < t_req {
            return Slip {
                short_nm: t_req - hi.torques.turbine,
                ..hi
            };
        }
        // The root, to the search's tolerance: the turbine gives what the road needs.
        let mut s = bisect(lo, hi, |s| s.torques.turbine - t_req, at);
        s.torques.turbine = t_req;
        s
    }
}

/// The point between `lo` (`f < 0`) and `hi` (`f ≥ 0`) where `f` changes sign, by bisection on
/// the pump speed (`T_t` is monotonic there but its slope changes with the table's knots).
fn bisect(mut lo: Slip, mut hi: Slip, f: impl Fn(&Slip) -> f64, at: impl Fn(f64) -> Slip) -> Slip {
    for _ in 0..ITER {
        if hi.w_pump - lo.w_pump <= W_TOL {
            break;
        }
        let mid = at(0.5 * (lo.w_pump + hi.w_pump));
        if f(&mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}
