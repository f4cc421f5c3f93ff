//! Hybrid control unit: engine start/stop, the torque split between engine and machine,
//! regenerative braking blended with the service brakes.
//!
//! # Place in the loop (seed 003 §7.1.2: a controller behind interface blocks)
//! The conventional controllers run first and state what the driver wants: the ECU's indicated
//! torque request and service-brake torque, the TCU's gear, clutch and synchronisation
//! commands. The HCU reads them with the measurements (state of charge as the BMS estimates
//! it, machine limits, speeds) and writes what a hybrid plant obeys: `HcuCmd_EngineTorque_Nm`,
//! `HcuCmd_Ignition_bool`, `HcuCmd_ClutchEngage_pct`, `HcuCmd_BrakeTorque_Nm` and the machine's
//! `EmCmd_*`. Any of these can be overridden, or the whole HCU replaced by an external
//! controller writing the same names.
//!
//! # Modes
//! * **Electric** — engine off, clutch open; the machine delivers the demand
//!   `T_dem = T_pedal(pedal, ω_in) − T_fr(ω_in)` (what the engine would have given at the
//!   gearbox input speed), referred to its shaft. The TCU shifts as usual; during a shift the
//!   machine synchronises the gearbox input in speed mode.
//! * **Starting** — ignition on, the starter cranks; once the engine fires:
//! * **Syncing** — a PI brings the engine to the gearbox input speed (skipped near standstill,
//!   where the driver's clutch launches as in a conventional vehicle);
//! * **Closing** — the clutch closes over `clutch_close_time_s`;
//! * **Hybrid** — engine and machine share the demand `T_dem = T_ECU − T_fr(ω)`.
//!
//! Electric drive is chosen while `v < ev_max_speed_kmh`, SOC > `ev_min_soc_pct` and the demand
//! fits `ev_max_torque_share` of the machine's limit; the engine starts when one fails, and
//! stops again, after at least `engine_min_on_s`, when braking, at a standstill, or when
//! electric drive is possible with margins (4 km/h below the speed limit, 2 %-SOC above the
//! SOC limit, 60 % of the torque limit) so it does not start and stop in a loop.
//!
//! # Split in hybrid mode (machine torque at the gearbox input, `T_m`)
//! * **Rule-based** (charge-sustaining): `T_m = −k_cs·(SOC* − SOC)/ω_in` (charge below the
//!   target, give back above it, at most `max_charge_power_w`), plus torque assist
//!   `T_dem − a·T_max(ω)` above the assist load `a` while SOC is above the band's floor.
//! * **ECMS**: `T_m = argmin ṁ_f(ω, T_dem − T_m)·H_l + s(SOC)·P_el(T_m)` over 21 candidates
//!   between the machine's (derated, battery-limited) limits, with the equivalence factor
//!   `s(SOC) = s₀·(1 + k·(SOC* − SOC)/(SOC_high − SOC_low))`, so electric energy is dear when the
//!   battery is low and cheap when it is full.
//!
//! The engine then gets `T_ECU − T_m` (indicated) and the sum at the gearbox input is what the
//! driver asked for. Charging needs a firing engine: at fuel cut (`T_ECU = 0`) the split is off
//! and braking energy comes from the blending below.
//!
//! # Regenerative braking
//! With a gear engaged, no shift under way and `v > regen_min_speed_kmh`, the machine takes
//! `min(T_brake, T_gen,max·k_m)` of the ECU's brake torque at the wheels (`k_m`: the machine's
//! ratio to the wheels), within the battery's charge limit; the service brakes take the rest.

use drivelab_core::controller::{Controller, SignalDecl};
use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::table::Table2D;
use drivelab_core::units::{NewtonMeters, RadPerSec, RPM_TO_RADPS};
use drivelab_core::CoreError;
use drivelab_models::electric_machine::{ElectricMachine, MachinePosition};
use drivelab_models::engine::Engine;
use drivelab_models::params::{check_min, check_range};
use serde::{Deserialize, Serialize};

use crate::ecu::EcuParams;

/// How the demand is split in hybrid mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Strategy {
    RuleBased,
    Ecms,
}

/// HCU parameters as written in a vehicle file (`[hybrid]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HybridParams {
    pub strategy: Strategy,
    #[serde(default = "crate::default_rate_hz")]
    pub rate_hz: f64,
    /// Charge-sustaining target, %.
    pub soc_target_pct: f64,
    /// Charge-sustaining band, %: the strategies act to stay within it.
    pub soc_low_pct: f64,
    pub soc_high_pct: f64,
    /// Electric drive below this vehicle speed, km/h.
    pub ev_max_speed_kmh: f64,
    /// Electric drive above this SOC, %.
    pub ev_min_soc_pct: f64,
    /// Share of the machine's torque limit electric drive may ask for.
    #[serde(default = "ev_share")]
    pub ev_max_torque_share: f64,
    /// Shortest time the engine runs once started, s.
    #[serde(default = "min_on")]
    pub engine_min_on_s: f64,
    /// Torque assist above this engine load (share of full load).
    #[serde(default = "assist")]
    pub assist_load: f64,
    /// Rule-based charging power per %-point below the target, W.
    #[serde(default = "k_cs")]
    pub charge_power_w_per_pct: f64,
    /// Largest charging power of the split, W.
    pub max_charge_power_w: f64,
    /// No regeneration below this speed, km/h.
    #[serde(default = "regen_min")]
    pub regen_min_speed_kmh: f64,
    /// Engine and gearbox input speeds closer than this close the clutch, rpm.
    #[serde(default = "sync_tol")]
    pub sync_tolerance_rpm: f64,
    /// Clutch closing time after synchronisation, s.
    #[serde(default = "close")]
    pub clutch_close_time_s: f64,
    /// ECMS equivalence factor at the target SOC.
    #[serde(default = "s0")]
    pub ecms_equivalence: f64,
    /// ECMS equivalence-factor slope over the band.
    #[serde(default = "ks")]
    pub ecms_soc_gain: f64,
}

fn ev_share() -> f64 {
    0.9
}
fn min_on() -> f64 {
    5.0
}
fn assist() -> f64 {
    0.9
}
fn k_cs() -> f64 {
    2000.0
}
fn regen_min() -> f64 {
    3.0
}
fn sync_tol() -> f64 {
    60.0
}
fn close() -> f64 {
    0.3
}
fn s0() -> f64 {
    2.5
}
fn ks() -> f64 {
    2.0
}

/// The powertrain the HCU controls (what it needs to know of it).
#[derive(Debug, Clone)]
pub struct HybridPlantData {
    pub engine: Engine,
    pub machine: ElectricMachine,
    pub gear_ratios: Vec<f64>,
    pub final_drive_ratio: f64,
    pub fuel_lhv_j_per_kg: f64,
    pub idle_rpm: f64,
    /// Nominal pack open-circuit voltage and resistance (ECMS's battery loss estimate).
    pub battery_voltage_v: f64,
    pub battery_resistance_ohm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Mode {
    Electric,
    Starting,
    Syncing { within: f64 },
    Closing { elapsed: f64 },
    Hybrid,
}

impl Mode {
    fn code(self) -> f64 {
        match self {
            Mode::Electric => 0.0,
            Mode::Starting => 1.0,
            Mode::Syncing { .. } => 2.0,
            Mode::Closing { .. } => 3.0,
            Mode::Hybrid => 4.0,
        }
    }
}

const READS: [&str; 17] = [
    "Driver_AccelPedal_pct",
    "EngineCmd_Torque_Nm",
    "BrakesCmd_Torque_Nm",
    "ClutchCmd_Engage_pct",
    "TcuCmd_SyncSpeed_radps",
    "TcuCmd_TorqueLimit_Nm",
    "Engine_Speed_radps",
    "Engine_Running_bool",
    "Gearbox_InSpeed_radps",
    "Gearbox_Gear_1",
    "Vehicle_Speed_mps",
    "Bms_SocEstimate_pct",
    "Battery_MaxDischargePower_W",
    "Battery_MaxChargePower_W",
    "Em_Speed_radps",
    "Em_MaxMotorTorque_Nm",
    "Em_MaxGenTorque_Nm",
];

const WRITES: &[SignalDecl] = &[
    (
        "HcuCmd_EngineTorque_Nm",
        "indicated engine torque the hybrid controller asks for",
    ),
    ("HcuCmd_Ignition_bool", "engine on (start/stop)"),
    (
        "HcuCmd_ClutchEngage_pct",
        "clutch engagement, 0 open – 100 closed",
    ),
    (
        "HcuCmd_BrakeTorque_Nm",
        "service brake torque at the wheels after regeneration",
    ),
    ("EmCmd_Torque_Nm", "machine reference torque (torque mode)"),
    (
        "EmCmd_SpeedMode_bool",
        "machine in speed control (1) or torque control (0)",
    ),
    ("EmCmd_Speed_radps", "machine reference speed (speed mode)"),
    (
        "Hcu_Mode_1",
        "0 electric, 1 starting, 2 syncing, 3 clutch closing, 4 hybrid",
    ),
    (
        "Hcu_ElectricDrive_bool",
        "machine drives with the engine decoupled",
    ),
    (
        "Hcu_RegenTorque_Nm",
        "braking torque at the wheels taken by the machine",
    ),
];

/// The runtime HCU.
#[derive(Debug, Clone)]
pub struct Hcu {
    p: HybridParams,
    period: f64,
    plant: HybridPlantData,
    pedal_map: Table2D,
    kp: f64,
    ki: f64,
    integ: f64,
    mode: Mode,
    on_time: f64,
    ids: Option<([SignalId; 17], [SignalId; 10])>,
}

impl HybridParams {
    /// Validates into a runtime HCU for `plant`, using the ECU's pedal map and governor gains.
    pub fn build(&self, ecu: &EcuParams, plant: HybridPlantData) -> Result<Hcu, CoreError> {
        let pct = |f: &str, v: f64| check_range(f, v, 0.0, 100.0, false);
        pct("hybrid.soc_low_pct", self.soc_low_pct)?;
        pct("hybrid.soc_high_pct", self.soc_high_pct)?;
        if self.soc_low_pct >= self.soc_high_pct {
            return Err(CoreError::param(
                "hybrid.soc_high_pct",
                self.soc_high_pct,
                format!(
                    "above hybrid.soc_low_pct ({}): the charge-sustaining band is inverted",
                    self.soc_low_pct
                ),
            ));
        }
        check_range(
            "hybrid.soc_target_pct",
            self.soc_target_pct,
            self.soc_low_pct,
            self.soc_high_pct,
            false,
        )?;
        pct("hybrid.ev_min_soc_pct", self.ev_min_soc_pct)?;
        check_min("hybrid.ev_max_speed_kmh", self.ev_max_speed_kmh, 0.0, true)?;
        check_range(
            "hybrid.ev_max_torque_share",
            self.ev_max_torque_share,
            0.0,
            1.0,
            false,
        )?;
        check_min("hybrid.engine_min_on_s", self.engine_min_on_s, 0.0, true)?;
        check_range("hybrid.assist_load", self.assist_load, 0.0, 1.0, true)?;
        check_min(
            "hybrid.charge_power_w_per_pct",
            self.charge_power_w_per_pct,
            0.0,
            true,
        )?;
        check_min(
            "hybrid.max_charge_power_w",
            self.max_charge_power_w,
            0.0,
            true,
        )?;
        check_min(
            "hybrid.regen_min_speed_kmh",
            self.regen_min_speed_kmh,
            0.0,
            true,
        )?;
        check_min(
            "hybrid.sync_tolerance_rpm",
            self.sync_tolerance_rpm,
            0.0,
            false,
        )?;
        check_min(
            "hybrid.clutch_close_time_s",
            self.clutch_close_time_s,
            0.0,
            true,
        )?;
        check_min("hybrid.ecms_equivalence", self.ecms_equivalence, 0.0, false)?;
        check_min("hybrid.ecms_soc_gain", self.ecms_soc_gain, 0.0, true)?;
        let pedal_map = ecu.pedal_map.build()?;
        Ok(Hcu {
            p: self.clone(),
            period: crate::period("hybrid.rate_hz", self.rate_hz)?,
            plant,
            pedal_map,
            kp: ecu.idle_kp_nm_per_rpm / RPM_TO_RADPS,
            ki: ecu.idle_ki_nm_per_rpm_s / RPM_TO_RADPS,
            integ: 0.0,
            mode: Mode::Electric,
            on_time: 0.0,
            ids: None,
        })
    }
}

impl HybridParams {
    /// Whether electric drive is possible at `v_kmh`, `soc_pct` for a `demand` against the
    /// machine's `limit` (both at the gearbox input, N·m) in gear `gear` (0: neutral). Staying
    /// electric (`stay`): within the limits; going electric again: with margins (4 km/h,
    /// 2 %-SOC, 40 % of the torque), so the engine does not start and stop in a loop.
    pub fn electric_ok(
        &self,
        stay: bool,
        v_kmh: f64,
        soc_pct: f64,
        demand: f64,
        limit: f64,
        gear: usize,
    ) -> bool {
        let (dv, ds, share) = if stay {
            (0.0, 0.0, 1.0)
        } else {
            (4.0, 2.0, 0.6)
        };
        v_kmh < self.ev_max_speed_kmh - dv
            && soc_pct > self.ev_min_soc_pct + ds
            && demand <= limit * share
            && (gear > 0 || v_kmh < 1.0)
    }

    /// Whether a running engine may stop (hybrid → electric, outside a shift): it has run
    /// `engine_min_on_s`, the battery is above `ev_min_soc_pct`, and electric drive is possible
    /// with margins (`electric_ok`), or the driver brakes, or the vehicle stands.
    pub fn may_stop_engine(
        &self,
        on_time: f64,
        soc_pct: f64,
        electric_ok: bool,
        braking: bool,
        v_kmh: f64,
    ) -> bool {
        on_time >= self.engine_min_on_s
            && soc_pct > self.ev_min_soc_pct
            && (electric_ok || braking || v_kmh < 0.5)
    }
}

/// What one HCU decision writes.
#[derive(Debug, Clone, Copy, Default)]
struct Out {
    engine: f64,
    ignition: bool,
    clutch: f64,
    brake: f64,
    em_torque: f64,
    speed_mode: bool,
    em_speed: f64,
    regen: f64,
}

impl Hcu {
    /// Machine ratio to the wheels and the engine's (gear × axle), for gear `g`.
    fn ratios(&self, g: usize) -> (f64, f64) {
        let pl = &self.plant;
        let k_e = if g > 0 {
            pl.gear_ratios[g - 1] * pl.final_drive_ratio
        } else {
            0.0
        };
        let r = pl.machine.join_ratio;
        let k_m = match pl.machine.position {
            MachinePosition::P2 => k_e * r,
            MachinePosition::P3 => pl.final_drive_ratio * r,
            MachinePosition::P4 => r,
        };
        (k_e, k_m)
    }

    /// The ECMS split: machine torque at the gearbox input for a demand `t_dem` (net, at the
    /// gearbox input) at engine speed `w` (machine speed `w_m`, `to_m` machine torque per N·m
    /// at the gearbox input), within `[lo, hi]`, at state of charge `soc` (0–1).
    fn ecms(
        &self,
        t_dem: f64,
        (w, w_m, to_m): (f64, f64, f64),
        (lo, hi): (f64, f64),
        soc: f64,
    ) -> f64 {
        let pl = &self.plant;
        let e = &pl.engine;
        let (fr, tmax) = (e.friction(RadPerSec(w)).0, e.max_torque(RadPerSec(w)).0);
        let band = (self.p.soc_high_pct - self.p.soc_low_pct) * 0.01;
        let s = (self.p.ecms_equivalence
            * (1.0 + self.p.ecms_soc_gain * (self.p.soc_target_pct * 0.01 - soc) / band))
            .max(0.0);
        let (u, r) = (pl.battery_voltage_v, pl.battery_resistance_ohm);
        let mut best = (f64::INFINITY, 0.0);
        const N: usize = 21;
        for k in 0..N {
            let t_m = lo + (hi - lo) * k as f64 / (N - 1) as f64;
            let t_e = t_dem - t_m;
            if t_e > tmax || t_e < -fr {
                continue;
            }
            let fuel = if t_e > -fr {
                e.fuel_rate(RadPerSec(w), NewtonMeters(t_e)).0.max(0.0)
            } else {
                0.0
            };
            let p_el = pl
                .machine
                .electric_power(RadPerSec(w_m), NewtonMeters(t_m * to_m))
                .0;
            let i = p_el / u;
            let p_batt = p_el + r * i * i;
            let cost = fuel * pl.fuel_lhv_j_per_kg + s * p_batt;
            if cost < best.0 {
                best = (cost, t_m);
            }
        }
        best.1
    }

    /// The hybrid-mode split: machine torque at the gearbox input for a net demand `t_dem`
    /// there (engine speed `w`, machine speed `w_m`, `to_m` machine torque per N·m at the
    /// gearbox input), before the clamp to `[lo, hi]`, at state of charge `soc_pct`.
    pub fn split(
        &self,
        t_dem: f64,
        (w, w_m, to_m): (f64, f64, f64),
        (lo, hi): (f64, f64),
        soc_pct: f64,
    ) -> f64 {
        let p = &self.p;
        match p.strategy {
            Strategy::RuleBased => {
                let p_cs = (p.charge_power_w_per_pct * (p.soc_target_pct - soc_pct))
                    .clamp(-p.max_charge_power_w, p.max_charge_power_w);
                let tmax = self.plant.engine.max_torque(RadPerSec(w)).0;
                // Assist only while the battery is above the band's floor.
                let assist = if soc_pct > p.soc_low_pct {
                    (t_dem - p.assist_load * tmax).max(0.0)
                } else {
                    0.0
                };
                -p_cs / w.max(1.0) + assist
            }
            Strategy::Ecms => self.ecms(t_dem, (w, w_m, to_m), (lo, hi), soc_pct * 0.01),
        }
    }

    /// The parameters it was built from.
    pub fn params(&self) -> &HybridParams {
        &self.p
    }

    fn decide(&mut self, x: &[f64; 17], h: f64) -> Out {
        let [pedal, ecu_req, brake_w, tcu_clutch, sync, limit, w_e, running, w_in, gear, v, soc_pct, p_dis, p_chg, w_m, mot, gen] =
            *x;
        let p = &self.p;
        let pedal = pedal * 0.01;
        let v_kmh = v * 3.6;
        // A measured gear that is no gear of the box (an override, a link's frame) is taken
        // as neutral: no ratio to split the torque through.
        let g = crate::gear_on_bus(gear, self.plant.gear_ratios.len()).unwrap_or(0);
        let (k_e, k_m) = self.ratios(g);
        // Machine torque per N·m at the gearbox input (the engine's shaft), and back.
        let to_m = if k_m > 0.0 { k_e / k_m } else { 0.0 };
        let from_m = if k_e > 0.0 { k_m / k_e } else { 0.0 };
        let running = running >= 0.5;
        let shifting = sync > 0.0 || limit < 1.0e8;
        let fr_in = self.plant.engine.friction(RadPerSec(w_in)).0;
        let ev_demand = if pedal > 0.0 {
            (self.pedal_map.eval(pedal, w_in) - fr_in).max(0.0)
        } else {
            0.0
        };
        let ev_limit = mot * from_m * p.ev_max_torque_share;
        let soc = soc_pct;
        let ev_ok = |stay: bool| p.electric_ok(stay, v_kmh, soc, ev_demand, ev_limit, g);
        let braking = brake_w > 0.0 && pedal <= 0.0;
        // Mode transitions.
        self.mode = match self.mode {
            // While braking the engine stays off at any speed: the machine regenerates.
            Mode::Electric if !(ev_ok(true) || braking) => Mode::Starting,
            Mode::Starting if running => {
                if w_in < self.plant.idle_rpm * RPM_TO_RADPS * 1.05 {
                    Mode::Hybrid
                } else {
                    self.integ = 0.0;
                    Mode::Syncing { within: 0.0 }
                }
            }
            Mode::Syncing { within } => {
                let tol = p.sync_tolerance_rpm * RPM_TO_RADPS;
                let w = if (w_e - w_in).abs() < tol {
                    within + h
                } else {
                    0.0
                };
                if !running {
                    Mode::Starting
                } else if w >= 0.05 {
                    Mode::Closing { elapsed: 0.0 }
                } else {
                    Mode::Syncing { within: w }
                }
            }
            Mode::Closing { elapsed } => {
                if elapsed + h >= p.clutch_close_time_s {
                    Mode::Hybrid
                } else {
                    Mode::Closing {
                        elapsed: elapsed + h,
                    }
                }
            }
            Mode::Hybrid
                if !shifting
                    && p.may_stop_engine(self.on_time, soc, ev_ok(false), braking, v_kmh) =>
            {
                Mode::Electric
            }
            m => m,
        };
        let mode = self.mode;
        self.on_time = if matches!(mode, Mode::Electric) {
            0.0
        } else {
            self.on_time + h
        };
        let mut o = Out {
            ignition: !matches!(mode, Mode::Electric),
            brake: brake_w,
            ..Default::default()
        };
        let em_lo = -gen * from_m;
        let em_hi = mot * from_m;
        // Battery limits at the gearbox input (machine power ≈ T·ω; losses leave margin).
        let w_em = w_m.abs().max(1.0);
        let (lo, hi) = (
            em_lo.max(-p_chg / w_em * from_m),
            em_hi.min(p_dis / w_em * from_m),
        );
        let mut t_in = 0.0;
        match mode {
            Mode::Electric | Mode::Starting | Mode::Syncing { .. } => {
                o.clutch = 0.0;
                if sync > 0.0
                    && k_m > 0.0
                    && matches!(self.plant.machine.position, MachinePosition::P2)
                {
                    o.speed_mode = true;
                    o.em_speed = sync * self.plant.machine.join_ratio;
                } else if !shifting {
                    t_in = ev_demand.min(hi.max(0.0));
                }
                if let Mode::Syncing { .. } = mode {
                    let e = w_in - w_e;
                    self.integ = (self.integ + self.ki * e * h).clamp(-200.0, 200.0);
                    let fr = self.plant.engine.friction(RadPerSec(w_e)).0;
                    o.engine = (self.kp * e + self.integ + fr).max(0.0);
                } else {
                    o.engine = ecu_req;
                }
            }
            Mode::Closing { elapsed } => {
                let f = if p.clutch_close_time_s > 0.0 {
                    (elapsed / p.clutch_close_time_s).min(1.0)
                } else {
                    1.0
                };
                o.clutch = tcu_clutch.min(100.0 * f);
                t_in = ev_demand.min(hi.max(0.0)) * (1.0 - f);
                o.engine = (ecu_req - t_in).max(0.0);
            }
            Mode::Hybrid => {
                o.clutch = tcu_clutch;
                o.engine = ecu_req;
                if !shifting && ecu_req > 0.0 && running && k_e > 0.0 {
                    let fr = self.plant.engine.friction(RadPerSec(w_e)).0;
                    let t_m = self.split(ecu_req - fr, (w_e, w_m, to_m), (lo, hi), soc);
                    t_in = t_m.clamp(lo.min(0.0), hi.max(0.0));
                    // The engine takes the rest of the demand; what it cannot, the machine
                    // does not ask for.
                    let ind = (ecu_req - t_in).max(0.0);
                    t_in = ecu_req - ind;
                    o.engine = ind;
                }
            }
        }
        if limit < 1.0e8 {
            t_in = t_in.min(limit);
        }
        // Regenerative braking blended before the service brakes.
        if braking && g > 0 && !shifting && v_kmh > p.regen_min_speed_kmh && k_m > 0.0 {
            let cap = (-lo * k_e).max(0.0); // at the wheels
            let regen = brake_w.min(cap);
            o.regen = regen;
            o.brake = brake_w - regen;
            t_in = -regen / k_e.max(1e-9);
            if matches!(
                self.plant.machine.position,
                MachinePosition::P3 | MachinePosition::P4
            ) {
                t_in = -regen / k_m * from_m;
            }
        }
        if !o.speed_mode {
            o.em_torque = t_in * to_m;
        }
        o
    }
}

impl Controller for Hcu {
    fn name(&self) -> &'static str {
        "hcu"
    }
    fn writes(&self) -> &'static [SignalDecl] {
        WRITES
    }
    fn connect(&mut self, r: &Registry) -> Result<(), CoreError> {
        let reads = crate::ids(r, READS)?;
        let mut w = [SignalId(0); 10];
        for (o, (n, _)) in w.iter_mut().zip(WRITES) {
            *o = r.lookup(n)?;
        }
        self.ids = Some((reads, w));
        Ok(())
    }
    fn step(&mut self, bus: &mut Bus, _t: f64, h: f64) {
        let Some((reads, w)) = self.ids else { return };
        let mut x = [0.0; 17];
        for (v, id) in x.iter_mut().zip(reads) {
            *v = bus.get(id);
        }
        let o = self.decide(&x, h);
        let b = |v: bool| if v { 1.0 } else { 0.0 };
        let vals = [
            o.engine,
            b(o.ignition),
            o.clutch,
            o.brake,
            o.em_torque,
            b(o.speed_mode),
            o.em_speed,
            self.mode.code(),
            b(matches!(
                self.mode,
                Mode::Electric | Mode::Starting | Mode::Syncing { .. }
            )),
            o.regen,
        ];
        for (id, v) in w.iter().zip(vals) {
            bus.set(*id, v);
        }
    }
    fn period_s(&self) -> f64 {
        self.period
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
