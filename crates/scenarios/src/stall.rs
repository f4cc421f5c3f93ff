//! Converter stall test: brakes applied, accelerator floored, in drive.
//!
//! # The test
//! The vehicle stands with the service brakes fully applied and the accelerator at 100 %,
//! the gearbox in its top gear (the stall speed does not depend on the gear, and the brakes
//! hold the converter's torque times the smallest ratio on any vehicle; in 1st the stall
//! torque at the wheels of a bus exceeds its service brakes). The turbine is held still
//! (`ν = 0`), the lock-up open; the engine runs up until the pump absorbs all it gives.
//!
//! # The closed form
//! At stall the engine's net full-load torque (flywheel torque less the auxiliaries') equals
//! the pump torque at `ν = 0`:
//! `T_max(ω) − T_aux(ω) = MP(0)·(ω/ω_ref)²` — solved by bisection for `ω_stall`. The
//! turbine then gives `TR(0)` times it. The scenario reports both, simulated (the mean over
//! the last second of the run) and closed-form, and their difference.

use drivelab_core::signal::Override;
use drivelab_core::units::RadPerSec;
use drivelab_core::CoreError;
use drivelab_sim::vehicle::Transmission;
use drivelab_sim::{RunConfig, Vehicle, VehicleParams};
use serde_json::json;

use crate::{constant_cycle, r6, simulation, Outcome};

/// Stall test settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stall {
    /// Length of the test, s (the engine settles within a few seconds).
    pub duration_s: f64,
}

impl Default for Stall {
    fn default() -> Self {
        Self { duration_s: 8.0 }
    }
}

/// The closed-form stall point of a vehicle: engine speed (rad/s), pump and turbine torque.
pub fn closed_form(params: &VehicleParams) -> Result<(f64, f64, f64), CoreError> {
    let Transmission::Automatic { converter, .. } = params.transmission()? else {
        return Err(CoreError::param(
            "scenario",
            "stall",
            "a vehicle with a torque converter ([torque_converter]): a stall test holds the turbine while the converter absorbs the engine's full load",
        ));
    };
    let tc = converter.build()?;
    let engine = params.engine.build()?;
    let v = Vehicle::build(params)?;
    let net = |w: f64| (engine.max_torque(RadPerSec(w)) - v.aux_torque(RadPerSec(w))).0;
    let excess = |w: f64| net(w) - tc.torques(w, 0.0).pump;
    let curve = engine.full_load_curve();
    let (mut a, mut b) = (engine.idle_speed.0, *curve.xs().last().unwrap_or(&0.0));
    if !(excess(a) > 0.0 && excess(b) < 0.0) {
        return Err(CoreError::param(
            "torque_converter.input_torque_nm",
            format!(
                "pump torque at stall {:.0} N·m at idle, {:.0} N·m at the top of the full-load curve",
                tc.torques(a, 0.0).pump,
                tc.torques(b, 0.0).pump
            ),
            "a converter that stalls the engine between idle and its highest full-load speed",
        ));
    }
    for _ in 0..200 {
        let mid = 0.5 * (a + b);
        if excess(mid) > 0.0 {
            a = mid;
        } else {
            b = mid;
        }
    }
    let w = 0.5 * (a + b);
    let t = tc.torques(w, 0.0);
    Ok((w, t.pump, t.turbine))
}

/// Runs the stall test.
pub fn run(params: &VehicleParams, s: &Stall, base: &RunConfig) -> Result<Outcome, CoreError> {
    if !(s.duration_s >= 3.0 && s.duration_s <= 60.0) {
        return Err(CoreError::param(
            "duration-s",
            s.duration_s,
            "a stall test of 3 to 60 s",
        ));
    }
    let (w_cf, pump_cf, turbine_cf) = closed_form(params)?;
    let top = params.gear_ratios()?.len();
    let cycle = constant_cycle("stall", 0.0, 0.0, s.duration_s)?;
    let mut cfg = base.clone();
    cfg.record = base.record.with(&[
        "Engine_Speed_rpm",
        "Engine_Torque_Nm",
        "TorqueConverter_PumpTorque_Nm",
        "TorqueConverter_TurbineTorque_Nm",
        "TorqueConverter_SpeedRatio_1",
        "Vehicle_Speed_kmh",
        "Gearbox_Gear_1",
    ]);
    let overrides = [
        ("Driver_AccelPedal_pct", Override::Constant(100.0)),
        ("Driver_BrakePedal_pct", Override::Constant(100.0)),
        ("GearboxCmd_Gear_1", Override::Constant(top as f64)),
    ];
    let run = simulation(params, cycle.clone(), &cfg, &overrides)?.run();
    let tr = &run.trace;
    let t_end = tr.time.last().copied().unwrap_or(0.0);
    let i0 = tr.time.partition_point(|&x| x < t_end - 1.0);
    let mean = |name: &str| {
        let c = tr.column(name).unwrap_or(&[]);
        let tail = &c[i0.min(c.len())..];
        tail.iter().sum::<f64>() / tail.len().max(1) as f64
    };
    let rpm = mean("Engine_Speed_rpm");
    let rpm_cf = RadPerSec(w_cf).rpm();
    let creep = tr
        .column("Vehicle_Speed_kmh")
        .unwrap_or(&[])
        .iter()
        .fold(0.0_f64, |m, v| m.max(v.abs()));
    let section = json!({
        "gear": top,
        "engine_rpm": r6(rpm),
        "pump_torque_nm": r6(mean("TorqueConverter_PumpTorque_Nm")),
        "turbine_torque_nm": r6(mean("TorqueConverter_TurbineTorque_Nm")),
        "torque_ratio": r6(mean("TorqueConverter_TurbineTorque_Nm") / mean("TorqueConverter_PumpTorque_Nm")),
        "speed_ratio": r6(mean("TorqueConverter_SpeedRatio_1")),
        "closed_form_engine_rpm": r6(rpm_cf),
        "closed_form_pump_torque_nm": r6(pump_cf),
        "closed_form_turbine_torque_nm": r6(turbine_cf),
        "engine_rpm_error_pct": r6(100.0 * (rpm - rpm_cf) / rpm_cf),
        "max_creep_kmh": r6(creep),
        "duration_s": s.duration_s,
    });
    Ok(Outcome {
        name: "stall",
        run,
        cycle,
        section,
        also: Vec::new(),
    })
}
