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
//! The starter's work is a source of its own (`E_starter`, the low-voltage battery's).
//!
//! **Hybrids** add the electric side, whose meters close by construction in the model:
//! `E_stored = E_battery,losses + E_machine,losses + E_electric aux + W_machine + W_starter`
//! (stored energy given by the battery, net; its ohmic, coulombic and self-discharge losses;
//! machine and inverter losses; electric auxiliaries), so the audit of the whole vehicle is
//! `E_engine,pos − E_engine,neg + E_stored − E_battery,losses − E_machine,losses − E_electric aux
//!  = E_aux + driveline + road + ΔE_kin + residual` (the machine's and starter's work cancel).
//!
//! **Roles, not names.** Every component declares its meters with a role — source, loss,
//! storage, internal — and a key ([`drivelab_core::component::MeterSpec`]); the audit is
//! `Σ sources − Σ losses − Σ Δstorage = residual` over whatever meters the vehicle has, so a new
//! component's loss (a torque converter, a shift element, a compliant shaft) is in the audit,
//! and in `energy_kwh` under its key, with no edit here. The keys above keep their places;
//! `driveline_losses` sums the meters of the `driveline` group.
//!
//! The model charges each torque's work with the mid-step speed, so the balance closes to
//! rounding; a residual above 0.1 % of the engine's positive work flags a modelling error.

use std::collections::BTreeMap;

use drivelab_core::component::{MeterSpec, Role};
use drivelab_core::trace::Trace;
use drivelab_core::units::J_PER_KWH;
use serde::Serialize;

use crate::delta;

/// Energies over a run, kWh.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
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
    /// Every meter of the `driveline` group (clutch, gearbox, final drive, retarder, torque
    /// converter, shift elements, shafts …).
    pub driveline_losses: f64,
    pub brakes: f64,
    pub aero: f64,
    pub rolling: f64,
    pub grade: f64,
    pub kinetic_change: f64,
    /// Work of the starter motor.
    pub starter: f64,
    /// Hybrids: stored energy the battery gave (net; negative when it ended fuller).
    pub battery_stored: f64,
    /// Hybrids: battery losses (ohmic, coulombic, self-discharge).
    pub battery_losses: f64,
    /// Hybrids: machine and inverter losses.
    pub machine_losses: f64,
    /// Hybrids: net mechanical work of the machine (positive: it drove more than it braked).
    pub machine_work: f64,
    /// Hybrids: electric auxiliaries.
    pub electric_auxiliaries: f64,
    /// The vehicle's other meters, by key (a torque converter's loss, a shaft's stored energy).
    #[serde(flatten)]
    pub other: BTreeMap<String, f64>,
    /// The keys of `other` that are driveline losses (the rest store energy or belong
    /// elsewhere), in key order.
    #[serde(skip)]
    pub other_driveline_losses: Vec<String>,
    pub residual: f64,
}

impl EnergyAudit {
    /// The named field of a meter key, if it has one.
    fn slot(&mut self, key: &str) -> Option<&mut f64> {
        Some(match key {
            "engine_positive" => &mut self.engine_positive,
            "engine_negative" => &mut self.engine_negative,
            "auxiliaries" => &mut self.auxiliaries,
            "clutch" => &mut self.clutch,
            "gearbox" => &mut self.gearbox,
            "final_drive" => &mut self.final_drive,
            "retarder" => &mut self.retarder,
            "brakes" => &mut self.brakes,
            "aero" => &mut self.aero,
            "rolling" => &mut self.rolling,
            "grade" => &mut self.grade,
            "kinetic_change" => &mut self.kinetic_change,
            "starter" => &mut self.starter,
            "battery_stored" => &mut self.battery_stored,
            "battery_losses" => &mut self.battery_losses,
            "machine_losses" => &mut self.machine_losses,
            "machine_work" => &mut self.machine_work,
            "electric_auxiliaries" => &mut self.electric_auxiliaries,
            _ => return None,
        })
    }

    /// Energy of a meter key, kWh (0 when the vehicle has no such meter).
    pub fn get(&self, key: &str) -> f64 {
        let mut c = self.clone();
        match c.slot(key) {
            Some(v) => *v,
            None => self.other.get(key).copied().unwrap_or(0.0),
        }
    }
}

/// Audits a trace that recorded the vehicle's energy meters (every run records all of them).
pub fn energy_audit(trace: &Trace, meters: &[MeterSpec]) -> EnergyAudit {
    let mut a = EnergyAudit::default();
    let (mut sources, mut losses, mut storage) = (0.0, 0.0, 0.0);
    for m in meters {
        let e = delta(trace, &m.signal) / J_PER_KWH;
        match m.role {
            Role::Source => sources += e,
            Role::Loss => losses += e,
            Role::Storage => storage += e,
            Role::Internal => {}
        }
        if m.role == Role::Loss && m.group == "driveline" {
            a.driveline_losses += e;
        }
        match a.slot(&m.key) {
            Some(v) => *v = e,
            None => {
                a.other.insert(m.key.clone(), e);
                if m.role == Role::Loss && m.group == "driveline" {
                    a.other_driveline_losses.push(m.key.clone());
                }
            }
        }
    }
    a.other_driveline_losses.sort();
    a.residual = sources - losses - storage;
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meter(signal: &str, role: Role, key: &str, group: &str) -> MeterSpec {
        MeterSpec {
            signal: signal.into(),
            role,
            key: key.into(),
            group: group.into(),
        }
    }

    #[test]
    fn residual_is_what_the_meters_do_not_explain() {
        let names = [
            "Engine_PositiveWork_J",
            "Chassis_AeroWork_J",
            "Brakes_Work_J",
            "Tc_Loss_J",
        ];
        let tr = Trace {
            time: vec![0.0, 1.0],
            names: names.iter().map(|s| s.to_string()).collect(),
            columns: vec![
                vec![0.0, 10.0 * J_PER_KWH],
                vec![0.0, 6.0 * J_PER_KWH],
                vec![0.0, 2.0 * J_PER_KWH],
                vec![0.0, 1.0 * J_PER_KWH],
            ],
        };
        let meters = [
            meter(names[0], Role::Source, "engine_positive", "engine"),
            meter(names[1], Role::Loss, "aero", "road"),
            meter(names[2], Role::Loss, "brakes", "road"),
            // A component the audit has never heard of: its loss counts, under its key.
            meter(names[3], Role::Loss, "torque_converter", "driveline"),
        ];
        let a = energy_audit(&tr, &meters);
        assert!((a.residual - 1.0).abs() < 1e-12);
        assert!((a.other["torque_converter"] - 1.0).abs() < 1e-12);
        assert!((a.driveline_losses - 1.0).abs() < 1e-12);
        assert_eq!(a.get("torque_converter"), a.other["torque_converter"]);
    }
}
