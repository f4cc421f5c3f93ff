//! The energy audit: every kWh from the flywheel to the road, with a residual.
//!
//! `E_fuel = E_engine,losses + E_engine,pos` (fuel mass × lower heating value; the engine's
//! losses are what the fuel gave that did not reach the flywheel), and
//! `E_engine,pos − E_engine,neg = E_aux + E_clutch + E_gearbox + E_axle + E_retarder + E_brakes
//!  + E_aero + E_rolling + E_grade + ΔE_kin + residual`
//!
//! * `E_engine,pos` — positive work at the flywheel; `E_engine,neg` — work absorbed by the
//!   engine when motored (friction, exhaust brake);
//! * driveline losses — clutch slip, gear meshes plus synchroniser impacts, axle, retarder
//!   (idle losses and braking);
//! * road — service brakes, aerodynamic drag, rolling resistance, climbing (negative downhill);
//! * `ΔE_kin` — change in kinetic energy of the vehicle and every rotating body.
//!
//! The model charges each torque's work with the mid-step speed, so the balance closes to
//! rounding; a residual above 0.1 % of the engine's positive work flags a modelling error.

use drivelab_core::trace::Trace;
use drivelab_core::units::J_PER_KWH;
use serde::Serialize;

use crate::delta;

/// Energies over a run, kWh.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct EnergyAudit {
    /// Chemical energy of the fuel burnt (mass × lower heating value).
    pub fuel: f64,
    /// Engine thermal and friction losses while firing: fuel energy − positive work.
    pub engine_losses: f64,
    pub engine_positive: f64,
    pub engine_negative: f64,
    pub auxiliaries: f64,
    pub clutch: f64,
    pub gearbox: f64,
    pub final_drive: f64,
    pub retarder: f64,
    /// Clutch + gearbox + final drive + retarder.
    pub driveline_losses: f64,
    pub brakes: f64,
    pub aero: f64,
    pub rolling: f64,
    pub grade: f64,
    pub kinetic_change: f64,
    pub residual: f64,
}

/// Audits a trace that recorded the energy meters (`drivelab_sim::signals::ALWAYS_RECORDED`).
pub fn energy_audit(trace: &Trace) -> EnergyAudit {
    let k = |n: &str| delta(trace, n) / J_PER_KWH;
    let mut a = EnergyAudit {
        engine_positive: k("Engine_PositiveWork_J"),
        engine_negative: k("Engine_NegativeWork_J"),
        auxiliaries: k("Aux_Work_J"),
        clutch: k("Clutch_Loss_J"),
        gearbox: k("Gearbox_Loss_J"),
        final_drive: k("FinalDrive_Loss_J"),
        retarder: k("Retarder_Loss_J"),
        brakes: k("Brakes_Work_J"),
        aero: k("Chassis_AeroWork_J"),
        rolling: k("Chassis_RollingWork_J"),
        grade: k("Chassis_GradeWork_J"),
        kinetic_change: k("Driveline_KineticEnergy_J"),
        ..Default::default()
    };
    a.driveline_losses = a.clutch + a.gearbox + a.final_drive + a.retarder;
    a.residual = a.engine_positive
        - a.engine_negative
        - a.auxiliaries
        - a.driveline_losses
        - a.brakes
        - a.aero
        - a.rolling
        - a.grade
        - a.kinetic_change;
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_is_what_the_meters_do_not_explain() {
        let names = [
            "Engine_PositiveWork_J",
            "Chassis_AeroWork_J",
            "Brakes_Work_J",
        ];
        let tr = Trace {
            time: vec![0.0, 1.0],
            names: names.iter().map(|s| s.to_string()).collect(),
            columns: vec![
                vec![0.0, 10.0 * J_PER_KWH],
                vec![0.0, 6.0 * J_PER_KWH],
                vec![0.0, 3.0 * J_PER_KWH],
            ],
        };
        let a = energy_audit(&tr);
        assert!((a.residual - 1.0).abs() < 1e-12);
    }
}
