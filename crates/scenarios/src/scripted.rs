//! Scripted manoeuvres: driver inputs given as time tables.
//!
//! Each input is a time table that overrides one bus signal for the whole run — the same
//! mechanism HIL and fault injection use. Short names map to the signals a driver works:
//! `accel_pct` → `Driver_AccelPedal_pct`, `brake_pct` → `Driver_BrakePedal_pct`,
//! `clutch_pct` → `ClutchCmd_Engage_pct` (0 pedal down/open … 100 released/closed),
//! `gear` → `GearboxCmd_Gear_1` (the gear lever); any full signal name works as well. A
//! vehicle may start rolling at `from_kmh` in `gear`. The run lasts as long as the longest table.
//! Example: the 3→4 upshift of seed 000 Fig. 3 — accelerator 50 % → 0 %, clutch open, lever
//! from 3 to 4, clutch closed, accelerator back to 50 %.

use drivelab_core::signal::Override;
use drivelab_core::table::Table1D;
use drivelab_core::units::KMH_TO_MPS;
use drivelab_core::CoreError;
use drivelab_sim::{RunConfig, VehicleParams};
use serde_json::json;

use crate::{constant_cycle, r6, simulation, Outcome};

/// Scripted-manoeuvre settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Scripted {
    /// (column name, time table) of each input.
    pub inputs: Vec<(String, Table1D)>,
    /// Initial speed, km/h.
    pub from_kmh: f64,
    /// Initial gear when starting rolling (0: the shift controller's choice).
    pub gear: usize,
}

/// The signal an input column drives.
pub fn signal_for(column: &str) -> &str {
    match column {
        "accel_pct" => "Driver_AccelPedal_pct",
        "brake_pct" => "Driver_BrakePedal_pct",
        "clutch_pct" => "ClutchCmd_Engage_pct",
        "gear" => "GearboxCmd_Gear_1",
        other => other,
    }
}

/// Runs the manoeuvre.
pub fn run(params: &VehicleParams, s: &Scripted, base: &RunConfig) -> Result<Outcome, CoreError> {
    if s.inputs.is_empty() {
        return Err(CoreError::param(
            "inputs",
            "no columns",
            "at least one input column (accel_pct, brake_pct, clutch_pct, gear or a signal name)",
        ));
    }
    if !(s.from_kmh >= 0.0 && s.from_kmh < 200.0) {
        return Err(CoreError::param(
            "from-kmh",
            s.from_kmh,
            "a start speed in [0, 200) km/h",
        ));
    }
    let gears = params.gear_ratios()?.len();
    if s.gear > gears {
        return Err(CoreError::param(
            "gear",
            s.gear,
            format!("a gear from 0 to {gears}"),
        ));
    }
    let end = s
        .inputs
        .iter()
        .map(|(_, t)| *t.xs().last().unwrap_or(&0.0))
        .fold(0.0, f64::max);
    if end <= 0.0 {
        return Err(CoreError::param(
            "inputs",
            end,
            "time tables that end after t = 0",
        ));
    }
    let v0 = s.from_kmh * KMH_TO_MPS;
    let cycle = constant_cycle("scripted", v0, 0.0, end)?;
    let overrides: Vec<(&str, Override)> = s
        .inputs
        .iter()
        .map(|(c, t)| (signal_for(c), Override::TimeTable(t.clone())))
        .collect();
    let mut sim = simulation(params, cycle.clone(), base, &overrides)?;
    if v0 > 0.0 {
        let g = if s.gear == 0 {
            crate::wot::gear_for_speed(params, v0)
        } else {
            s.gear
        };
        sim.start_rolling(g, v0)?;
    }
    let run = sim.run();
    let tr = &run.trace;
    let v = tr.column("Vehicle_Speed_kmh").unwrap_or(&[]);
    let gears = tr.column("Gearbox_Gear_1").unwrap_or(&[]);
    let section = json!({
        "duration_s": r6(end),
        "inputs": s.inputs.iter().map(|(c, _)| json!({"column": c, "signal": signal_for(c)})).collect::<Vec<_>>(),
        "initial_speed_kmh": s.from_kmh,
        "final_speed_kmh": r6(v.last().copied().unwrap_or(0.0)),
        "max_speed_kmh": r6(v.iter().copied().fold(0.0, f64::max)),
        "final_gear": gears.last().copied().unwrap_or(0.0),
    });
    Ok(Outcome {
        name: "scripted",
        run,
        cycle,
        section,
        also: Vec::new(),
    })
}
