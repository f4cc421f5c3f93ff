//! FASTSim 3 vehicle files (`.yaml`) → drivelab vehicle files (`drivelab import fastsim`).
//!
//! FASTSim models a conventional vehicle by power alone: a fuel converter with an efficiency
//! over its output power as a fraction of its maximum, one driveline efficiency from the
//! converter to the wheels, and a constant auxiliary load drawn through an alternator. It
//! has no engine speed, gears or clutch. The conversions:
//! * **fuel map** — fuel flow `ṁ = (P/η(P/P_max) + P_idle,fuel)/LHV` with `P = T·ω`, tabulated
//!   over engine speed (every [`SPEED_STEP_RPM`] rpm from [`IDLE_RPM`] − 100 to [`MAX_RPM`])
//!   × net torque (every [`TORQUE_STEP_NM`] N·m up to the full load): the map depends on
//!   power only, as FASTSim's does;
//! * **full load** — `T_max(ω) = min(P_max/ω_corner, P_max/ω)` with the corner at
//!   [`CORNER_RPM`]: FASTSim's maximum power above it; no friction (FASTSim's converter
//!   absorbs nothing: the brakes take every negative power) and no exhaust brake;
//! * **driveline** — FASTSim's single efficiency is each gear's, the final drive's is 1;
//! * **chassis** — total mass, `CdA = drag_coef·frontal_area`, rolling coefficient, the wheel
//!   inertia × number of wheels, air density 1.2 kg/m³ (FASTSim's constant default);
//! * **auxiliaries** — `pwr_aux_base_watts / alt_eff` on the engine;
//! * **fuel** — FASTSim's specific energy as the lower heating value.
//!
//! What FASTSim does not have is drivelab's choice, tagged `[dl]` in the file's header: a
//! 6-speed gearbox and final drive, engine and gear inertias, idle speed, shift speeds,
//! clutch, brakes, driver and ECU gains. FASTSim's power ramp (`pwr_ramp_lag_seconds`) is not
//! carried over. Hybrids and electric vehicles are refused by name (not yet mapped).

use std::collections::BTreeMap;
use std::path::Path;

use drivelab_controls::driver::DriverParams;
use drivelab_controls::ecu::{EcuParams, PedalMapParams};
use drivelab_controls::tcu::TcuParams;
use drivelab_models::auxiliaries::AuxiliariesParams;
use drivelab_models::brakes::BrakesParams;
use drivelab_models::chassis::ChassisParams;
use drivelab_models::clutch::ClutchParams;
use drivelab_models::engine::{EngineParams, FuelMapParams, ThermalParams, TorqueBuildUpParams};
use drivelab_models::final_drive::FinalDriveParams;
use drivelab_models::gearbox::GearboxParams;
use drivelab_models::params::SpeedTorqueCurve;
use drivelab_models::wheel::WheelParams;
use drivelab_sim::vehicle::FuelParams;
use drivelab_sim::VehicleParams;
use serde::Deserialize;

use crate::error::IoError;

/// Idle speed of the imported engine, rpm [dl].
pub const IDLE_RPM: f64 = 700.0;
/// Highest engine speed, rpm [dl].
pub const MAX_RPM: f64 = 6200.0;
/// Speed from which the engine delivers FASTSim's maximum power, rpm [dl].
pub const CORNER_RPM: f64 = 4000.0;
/// Fuel-map grid steps.
pub const SPEED_STEP_RPM: f64 = 100.0;
pub const TORQUE_STEP_NM: f64 = 2.0;
/// A typical 6-speed car gearbox and final drive [dl] (FASTSim has no gears; the map depends
/// on power alone, so they change only the full-load limit and launches).
const RATIOS: [f64; 6] = [4.584, 2.964, 1.912, 1.446, 1.0, 0.746];
const FINAL_DRIVE: f64 = 3.07;

#[derive(Debug, Deserialize)]
struct FsVehicle {
    name: String,
    pt_type: BTreeMap<String, serde_yaml_ng::Value>,
    chassis: FsChassis,
    mass_kilograms: Option<f64>,
    pwr_aux_base_watts: f64,
}

#[derive(Debug, Deserialize)]
struct FsChassis {
    drag_coef: f64,
    frontal_area_square_meters: f64,
    wheel_rr_coef: f64,
    wheel_inertia_kilogram_square_meters: f64,
    num_wheels: f64,
    wheel_radius_meters: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct FsConv {
    fs: FsFuelStorage,
    fc: FsFuelConverter,
    transmission: FsTransmission,
    #[serde(default = "one")]
    alt_eff: f64,
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
struct FsFuelStorage {
    specific_energy_joules_per_kilogram: Option<f64>,
}

#[derive(Debug, Deserialize)]
struct FsFuelConverter {
    pwr_out_max_watts: f64,
    eff_interp_from_pwr_out: FsInterp,
    #[serde(default)]
    pwr_idle_fuel_watts: f64,
}

#[derive(Debug, Deserialize)]
struct FsInterp {
    data: FsInterpData,
}

#[derive(Debug, Deserialize)]
struct FsInterpData {
    grid: Vec<Vec<f64>>,
    values: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct FsTransmission {
    eff_interp: serde_yaml_ng::Value,
}

/// An imported vehicle and what the import did.
#[derive(Debug, Clone)]
pub struct Imported {
    pub params: VehicleParams,
    pub notes: Vec<String>,
}

/// Reads a FASTSim 3 vehicle file.
pub fn import_file(path: &Path, name: Option<&str>) -> Result<Imported, IoError> {
    let text = crate::error::read_input_text(path)?;
    import_str(&text, &path.display().to_string(), name)
}

/// Reads a FASTSim 3 vehicle from its YAML text (`source` names it in messages).
pub fn import_str(text: &str, source: &str, name: Option<&str>) -> Result<Imported, IoError> {
    let bad = |m: String| IoError::content(source.to_string(), m);
    let v: FsVehicle = serde_yaml_ng::from_str(text).map_err(|e| bad(e.to_string()))?;
    let (kind, pt) = v
        .pt_type
        .iter()
        .next()
        .ok_or_else(|| bad("pt_type: expected one powertrain (Conv, HEV or BEV)".into()))?;
    if kind != "Conv" {
        return Err(bad(format!(
            "pt_type: {kind}: expected Conv (a conventional vehicle; FASTSim's hybrids and electric vehicles are not imported yet)"
        )));
    }
    let conv: FsConv =
        serde_yaml_ng::from_value(pt.clone()).map_err(|e| bad(format!("pt_type.Conv: {e}")))?;
    let positive = |field: &str, x: f64| -> Result<f64, IoError> {
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(bad(format!("{field} = {x}: expected a number > 0")))
        }
    };
    let mass = positive(
        "mass_kilograms",
        v.mass_kilograms.ok_or_else(|| {
            bad(
                "mass_kilograms: missing; FASTSim derives it from component masses, give the total"
                    .into(),
            )
        })?,
    )?;
    let c = &v.chassis;
    let radius = positive(
        "chassis.wheel_radius_meters",
        c.wheel_radius_meters.unwrap_or(f64::NAN),
    )?;
    let p_max = positive(
        "pt_type.Conv.fc.pwr_out_max_watts",
        conv.fc.pwr_out_max_watts,
    )?;
    let lhv = positive(
        "pt_type.Conv.fs.specific_energy_joules_per_kilogram",
        conv.fs
            .specific_energy_joules_per_kilogram
            .unwrap_or(f64::NAN),
    )?;
    let alt = positive("pt_type.Conv.alt_eff", conv.alt_eff)?;
    let eta_trans = match &conv.transmission.eff_interp {
        serde_yaml_ng::Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
        _ => {
            return Err(bad(
                "pt_type.Conv.transmission.eff_interp: expected a constant efficiency (a curve is not imported yet)".into(),
            ))
        }
    };
    if !(eta_trans > 0.0 && eta_trans <= 1.0) {
        return Err(bad(format!(
            "pt_type.Conv.transmission.eff_interp = {eta_trans}: expected an efficiency in (0, 1]"
        )));
    }
    let grid = &conv.fc.eff_interp_from_pwr_out.data;
    let fractions = grid.grid.first().cloned().unwrap_or_default();
    let effs = grid.values.clone();
    if fractions.len() < 2
        || fractions.len() != effs.len()
        || fractions.windows(2).any(|w| w[1] <= w[0])
        || effs.iter().any(|e| !(*e > 0.0 && *e <= 1.0))
    {
        return Err(bad(
            "pt_type.Conv.fc.eff_interp_from_pwr_out: expected increasing power fractions and as many efficiencies in (0, 1]".into(),
        ));
    }
    let eff_at = |f: f64| -> f64 {
        let f = f.clamp(fractions[0], *fractions.last().unwrap_or(&1.0));
        let k = fractions
            .windows(2)
            .position(|w| f <= w[1])
            .unwrap_or(fractions.len() - 2);
        let (x0, x1) = (fractions[k], fractions[k + 1]);
        effs[k] + (effs[k + 1] - effs[k]) * (f - x0) / (x1 - x0)
    };
    let rpm = std::f64::consts::PI / 30.0;
    let t_cap = (p_max / (CORNER_RPM * rpm) * 10.0).floor() / 10.0;
    let full_load_at = |n: f64| -> f64 {
        if n <= 0.0 {
            t_cap
        } else {
            t_cap.min(p_max / (n * rpm))
        }
    };
    let mut fl_speeds: Vec<f64> = vec![IDLE_RPM - 100.0, CORNER_RPM];
    let mut n = CORNER_RPM + 500.0;
    while n <= MAX_RPM {
        fl_speeds.push(n);
        n += 500.0;
    }
    if *fl_speeds.last().unwrap_or(&0.0) < MAX_RPM {
        fl_speeds.push(MAX_RPM);
    }
    let round1 = |x: f64| (x * 10.0).round() / 10.0;
    let fl_torques: Vec<f64> = fl_speeds.iter().map(|&n| round1(full_load_at(n))).collect();
    let speeds: Vec<f64> = {
        let mut v = Vec::new();
        let mut n = IDLE_RPM - 100.0;
        while n <= MAX_RPM + 1e-9 {
            v.push(n);
            n += SPEED_STEP_RPM;
        }
        v
    };
    let torques: Vec<f64> = {
        let mut v = Vec::new();
        let mut t = 0.0;
        while t < t_cap + TORQUE_STEP_NM {
            v.push(t);
            t += TORQUE_STEP_NM;
        }
        v
    };
    let idle_fuel = conv.fc.pwr_idle_fuel_watts.max(0.0);
    let fuel: Vec<Vec<f64>> = speeds
        .iter()
        .map(|&n| {
            torques
                .iter()
                .map(|&t| {
                    let p = t * n * rpm;
                    let p_fuel = if p > 0.0 {
                        p / eff_at(p / p_max) + idle_fuel
                    } else {
                        idle_fuel
                    };
                    (p_fuel / lhv * 3.6e6 * 10.0).round() / 10.0
                })
                .collect()
        })
        .collect();
    let aux_w = (v.pwr_aux_base_watts / alt).max(0.0);
    let g = 9.81;
    let brake_nm = (g * mass * radius).round();
    let engine_j = 0.15;
    let idle_gains = EcuParams::idle_gains_for_inertia(engine_j);
    let notes = vec![
        format!(
            "fuel map: FASTSim's efficiency over power fraction ({} points, {:.0} kW max) as fuel flow over speed x torque, {SPEED_STEP_RPM} rpm x {TORQUE_STEP_NM} N m grid; lower heating value {:.2} MJ/kg; idle fuel power {idle_fuel} W added everywhere",
            fractions.len(),
            p_max / 1e3,
            lhv / 1e6
        ),
        format!(
            "full load: {t_cap} N m up to {CORNER_RPM} rpm, then FASTSim's {:.0} kW to {MAX_RPM} rpm [dl corner and speed range]; no friction, no exhaust brake (FASTSim's converter absorbs nothing)",
            p_max / 1e3
        ),
        format!("driveline: FASTSim's efficiency {eta_trans} in every gear, final drive 1.0"),
        format!(
            "gearbox: 6 speeds {RATIOS:?}, final drive {FINAL_DRIVE} [dl: a typical car gearbox; FASTSim has no gears]"
        ),
        format!(
            "inertias: engine {engine_j} kg m2, gears and clutch disc 0.01 kg m2 [dl: FASTSim has none]; wheels {} x {} kg m2",
            c.num_wheels, c.wheel_inertia_kilogram_square_meters
        ),
        format!("auxiliaries: {} W / alternator efficiency {alt} = {aux_w} W", v.pwr_aux_base_watts),
        "chassis: air density 1.2 kg/m3 (FASTSim's constant), gravity 9.81 m/s2".into(),
        "not carried over: FASTSim's power ramp lag (pwr_out_max_init_watts, pwr_ramp_lag_seconds), its deceleration fuel cut-off setting (drivelab's engine always cuts fuel when motored)".into(),
        format!(
            "[dl] idle {IDLE_RPM} rpm, shift speeds 2200/1100 rpm (4500/2500 at full load), brakes {brake_nm} N m (1 g), gasoline density 0.745 kg/l and 3.17 kg CO2/kg"
        ),
    ];
    let params = VehicleParams {
        name: name
            .map(str::to_string)
            .unwrap_or_else(|| crate::vecto::import::slug(&v.name)),
        description: format!(
            "{} from FASTSim 3: {:.0} kW, driveline efficiency {eta_trans}",
            v.name,
            p_max / 1e3
        ),
        chassis: ChassisParams {
            mass_kg: mass,
            payload_kg: 0.0,
            cda_m2: c.drag_coef * c.frontal_area_square_meters,
            cda_speed_factor: None,
            cross_wind: None,
            air_density_kg_per_m3: 1.2,
            rolling_coeff: c.wheel_rr_coef,
            rolling_speed_coeff_s_per_m: 0.0,
            gravity_mps2: g,
        },
        wheels: WheelParams {
            radius_m: radius,
            inertia_kgm2: c.wheel_inertia_kilogram_square_meters * c.num_wheels,
        },
        final_drive: FinalDriveParams {
            ratio: FINAL_DRIVE,
            efficiency: 1.0,
            loss_map: None,
        },
        gearbox: Some(GearboxParams {
            ratios: RATIOS.to_vec(),
            efficiencies: vec![eta_trans; RATIOS.len()],
            inertias_kgm2: vec![0.01; RATIOS.len()],
            shift_time_s: 0.3,
            gear_loss_maps: Vec::new(),
            loss_maps: BTreeMap::new(),
        }),
        clutch: Some(ClutchParams {
            max_torque_nm: (2.0 * t_cap).round(),
            static_factor: 1.0,
            disc_inertia_kgm2: 0.01,
        }),
        torque_converter: None,
        automatic_gearbox: None,
        drive_shaft: None,
        engine: EngineParams {
            inertia_kgm2: engine_j,
            idle_speed_rpm: IDLE_RPM,
            stall_speed_rpm: 300.0,
            start_speed_rpm: 450.0,
            starter_torque_nm: 60.0,
            full_load: SpeedTorqueCurve {
                speed_rpm: fl_speeds.clone(),
                torque_nm: fl_torques.clone(),
            },
            friction: SpeedTorqueCurve {
                speed_rpm: vec![0.0, MAX_RPM],
                torque_nm: vec![0.0, 0.0],
            },
            exhaust_brake: SpeedTorqueCurve {
                speed_rpm: vec![0.0, MAX_RPM],
                torque_nm: vec![0.0, 0.0],
            },
            torque_build_up: TorqueBuildUpParams {
                speed_rpm: vec![0.0, MAX_RPM],
                time_constant_s: vec![0.0, 0.0],
                instant_speed_rpm: fl_speeds,
                instant_torque_nm: fl_torques,
            },
            fuel_map: FuelMapParams {
                speed_rpm: speeds,
                torque_nm: torques,
                fuel_g_per_h: fuel,
            },
            thermal: ThermalParams {
                time_constant_s: 50.0,
                nominal_temp_k: 363.0,
                ambient_temp_k: 298.0,
                initial_temp_k: 363.0,
            },
            emissions: None,
        },
        auxiliaries: AuxiliariesParams {
            power_w: aux_w,
            torque_nm: 0.0,
            min_speed_rpm: 300.0,
            electric_power_w: 0.0,
        },
        brakes: BrakesParams {
            max_torque_nm: brake_nm,
        },
        retarder: None,
        electric_machine: None,
        battery: None,
        hybrid: None,
        fuel: FuelParams {
            name: "gasoline".into(),
            density_kg_per_l: 0.745,
            co2_kg_per_kg: 3.17,
            lower_heating_value_mj_per_kg: lhv / 1e6,
        },
        driver: DriverParams::imported(IDLE_RPM, 400.0, 1500.0),
        ecu: EcuParams {
            rate_hz: 100.0,
            idle_speed_rpm: IDLE_RPM,
            idle_kp_nm_per_rpm: idle_gains.0,
            idle_ki_nm_per_rpm_s: idle_gains.1,
            max_torque_nm: t_cap,
            max_brake_torque_nm: brake_nm,
            exhaust_brake_pedal_pct: 5.0,
            pedal_map: PedalMapParams {
                pedal_pct: vec![0.0, 100.0],
                speed_rpm: vec![0.0, MAX_RPM],
                torque_nm: vec![vec![0.0, 0.0], vec![t_cap, t_cap]],
            },
            speed_limit_kmh: None,
        },
        tcu: Some(TcuParams {
            rate_hz: 100.0,
            upshift_rpm: 2200.0,
            downshift_rpm: 1100.0,
            hysteresis_rpm: 100.0,
            min_time_between_shifts_s: 2.0,
            clutch_close_time_s: 0.2,
            start_gear: 1,
            torque_ramp_nm_per_s: 5_000.0,
            full_load_upshift_rpm: Some(4500.0),
            full_load_downshift_rpm: Some(2500.0),
        }),
        automatic_tcu: None,
        topology: Default::default(),
    };
    params
        .validate()
        .map_err(|e| bad(format!("the imported vehicle is not valid: {e}")))?;
    Ok(Imported { params, notes })
}

impl Imported {
    /// The vehicle file: the source, its licence and every conversion, then the parameters.
    pub fn to_toml(&self, source: &str) -> Result<String, IoError> {
        crate::vehicle_file::to_toml_with_notes(
            &format!(
                "# drivelab vehicle imported from a FASTSim 3 vehicle file: {source}\n# `drivelab import fastsim` wrote this file. FASTSim's vehicle files are (c) Alliance for\n# Energy Innovation, LLC, licensed under the Apache License 2.0. Units are in the key names.\n# What the import did ([dl]: drivelab's choice where FASTSim declares nothing):\n"
            ),
            &self.notes,
            &self.params,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FUSION: &str = include_str!("../../../data/fastsim-source/2012_Ford_Fusion.yaml");

    #[test]
    fn the_fusion_imports_with_fastsims_numbers() {
        let imp = import_str(FUSION, "fusion.yaml", None).unwrap();
        let p = &imp.params;
        assert_eq!(p.name, "2012-ford-fusion");
        assert!((p.chassis.mass_kg - 1644.2724500334996).abs() < 1e-9);
        assert!((p.chassis.cda_m2 - 0.393 * 2.12).abs() < 1e-12);
        assert_eq!(p.chassis.rolling_coeff, 0.007);
        assert!((p.wheels.inertia_kgm2 - 4.0 * 0.82).abs() < 1e-12);
        assert_eq!(p.auxiliaries.power_w, 700.0);
        assert_eq!(p.fuel.lower_heating_value_mj_per_kg, 43.2);
        assert!(p
            .gearbox
            .as_ref()
            .unwrap()
            .efficiencies
            .iter()
            .all(|&e| e == 0.875));
        // The map at a grid point is FASTSim's curve: 40 kW (0.3065 of 130.5 kW) at 3000 rpm.
        let m = &p.engine.fuel_map;
        let i = m.speed_rpm.iter().position(|&n| n == 3000.0).unwrap();
        let t = 128.0;
        let j = m.torque_nm.iter().position(|&x| x == t).unwrap();
        let pw = t * 3000.0 * std::f64::consts::PI / 30.0;
        let f = pw / 130_500.0;
        // Between the 0.2 and 0.4 points: 0.36 → 0.35.
        let eff = 0.36 + (0.35 - 0.36) * (f - 0.2) / 0.2;
        let want = pw / eff / 43.2e6 * 3.6e6;
        assert!(
            (m.fuel_g_per_h[i][j] - want).abs() <= 0.05,
            "{} vs {want}",
            m.fuel_g_per_h[i][j]
        );
        // Full load: FASTSim's power above the corner speed.
        let fl = &p.engine.full_load;
        let k = fl.speed_rpm.iter().position(|&n| n == 5000.0).unwrap();
        let pk = fl.torque_nm[k] * 5000.0 * std::f64::consts::PI / 30.0;
        assert!((pk - 130_500.0).abs() < 50.0, "{pk}");
        // The file round-trips through the vehicle reader.
        let text = imp.to_toml("fusion.yaml").unwrap();
        let back = crate::vehicle_file::parse_vehicle(&text, "fusion.toml").unwrap();
        assert_eq!(&back, p);
    }

    #[test]
    fn what_is_not_a_conventional_fastsim_vehicle_is_refused_by_name() {
        let hev = FUSION.replacen("  Conv:", "  HEV:", 1);
        let e = import_str(&hev, "hev.yaml", None).unwrap_err().to_string();
        assert!(
            e.contains("hev.yaml") && e.contains("pt_type: HEV") && e.contains("Conv"),
            "{e}"
        );
        let no_mass = FUSION.replace("mass_kilograms: 1644.2724500334996", "mass_kilograms: ~");
        let e = import_str(&no_mass, "m.yaml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("mass_kilograms"), "{e}");
        let bad_eff = FUSION.replacen("eff_interp: 0.875", "eff_interp: 1.5", 1);
        let e = import_str(&bad_eff, "e.yaml", None)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("eff_interp = 1.5") && e.contains("(0, 1]"),
            "{e}"
        );
        let e = import_str("name: [", "broken.yaml", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("broken.yaml"), "{e}");
    }
}
