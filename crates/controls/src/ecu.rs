//! Engine control unit: pedal map, idle governor, speed synchronisation, brakes.
//!
//! # Torque request
//! `T_pedal = map(pedal, ω)` — **indicated** torque (above motoring) from a 2-D table over
//! accelerator pedal × engine speed (seed 004 §2.1; seed 003 App. C.1 `pedalmap_*`), limited to
//! `[0, max_torque_nm]`. A released pedal is therefore fuel cut; the engine subtracts its
//! friction.
//!
//! # Idle governor: PI with anti-windup by external reset (seed 004)
//! `u = K_p·(ω* − ω) + I`, where the reset state `I` is a first-order filter of the torque
//! actually applied, `I⁺ = I + (1 − e^{−h/T_i})·(T_applied − I)`, `T_i = K_p/K_i`. While the
//! governor's output is what the engine gets this is exactly a PI controller
//! (`I = (K_i/s)·e`); when the pedal asks for more, or the output saturates, the reset follows
//! the applied torque and cannot wind up. The governor acts as a floor, `T = max(T_pedal, u)`,
//! so it holds idle when the driver is off the pedal and the clutch loads the engine, and falls
//! to fuel cut above idle. The reset starts from the torque measured at the first step
//! (bumpless start). Seed 003's gains are per rpm (its model works in rpm); on the bus's
//! 2.1 kg·m² engine they give a governor damped at ζ ≈ 0.5.
//!
//! # Speed synchronisation
//! During a gear change the TCU asks for the new gear's input speed; the same governor then
//! controls the engine to that speed alone (the pedal is ignored), with the TCU's torque limit
//! applied on re-engagement.
//!
//! # Vehicle speed limiter (EU Directive 92/6/EEC: 90 km/h for trucks, 100 km/h for buses)
//! With `speed_limit_kmh` set, the torque request is capped as the vehicle nears the limit:
//! `T ≤ T_max · clamp((v_lim − v) / Δv, 0, 1)` over a proportional band `Δv` of
//! [`SPEED_LIMIT_BAND_KMH`]. The speed settles where the capped torque meets the road load,
//! inside the band below the limit, never above it on the level; downhill the limiter only
//! removes traction (it does not brake), as a real limiter does.
//!
//! # Brakes, exhaust brake, ignition
//! Service brake torque `= brake pedal × max_brake_torque_nm`. The exhaust brake is requested
//! while braking with the accelerator released (it acts under fuel cut only). Ignition is
//! requested on; the command is a bus signal like any other, so start/stop can be driven by
//! an override or a replacement controller.

use drivelab_core::controller::{Controller, SignalDecl};
use drivelab_core::lag::CachedLagGain;
use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::table::{Extrapolation, Table2D};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use drivelab_models::params::check_min;

/// The pedal map: requested torque over pedal × speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PedalMapParams {
    pub pedal_pct: Vec<f64>,
    pub speed_rpm: Vec<f64>,
    /// One row per pedal position, one value per speed, N·m.
    pub torque_nm: Vec<Vec<f64>>,
}

impl PedalMapParams {
    /// Validates into a table over (pedal fraction 0–1, rad/s).
    pub fn build(&self) -> Result<Table2D, CoreError> {
        Ok(Table2D::named(
            "ecu.pedal_map",
            ["pedal_pct", "speed_rpm"],
            self.pedal_pct.clone(),
            self.speed_rpm.clone(),
            self.torque_nm.clone(),
            Extrapolation::Clamp,
        )?
        .scaled(0.01, RPM_TO_RADPS, 1.0))
    }
}

/// ECU parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EcuParams {
    /// Rate the controller runs at, Hz (100 Hz: a typical ECU task and controller-link rate).
    #[serde(default = "crate::default_rate_hz")]
    pub rate_hz: f64,
    /// Idle speed set point, rpm.
    pub idle_speed_rpm: f64,
    /// Governor proportional gain, N·m per rpm of speed error.
    pub idle_kp_nm_per_rpm: f64,
    /// Governor integral gain, N·m per rpm of error per second.
    pub idle_ki_nm_per_rpm_s: f64,
    /// Largest torque the ECU requests, N·m.
    pub max_torque_nm: f64,
    /// Service brake torque at full pedal, N·m.
    pub max_brake_torque_nm: f64,
    /// Brake pedal above which the exhaust brake is requested, %.
    #[serde(default = "eb_threshold")]
    pub exhaust_brake_pedal_pct: f64,
    pub pedal_map: PedalMapParams,
    /// Vehicle speed limiter set speed, km/h; none: no limiter.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_limit_kmh: Option<f64>,
}

/// Proportional band of the speed limiter below its set speed, km/h.
pub const SPEED_LIMIT_BAND_KMH: f64 = 2.0;

fn eb_threshold() -> f64 {
    5.0
}

#[derive(Debug, Clone, Copy)]
struct Ids {
    accel: SignalId,
    brake: SignalId,
    engine_speed: SignalId,
    engine_torque: SignalId,
    sync: SignalId,
    limit: SignalId,
    torque_cmd: SignalId,
    ignition: SignalId,
    exhaust: SignalId,
    brake_cmd: SignalId,
    vehicle_speed: SignalId,
}

/// The runtime ECU.
#[derive(Debug, Clone)]
pub struct Ecu {
    period: f64,
    idle: f64,
    kp: f64,
    ti: f64,
    max_torque: f64,
    max_brake: f64,
    eb_threshold: f64,
    pedal_map: Table2D,
    /// Speed limiter set speed, km/h (infinite: none).
    speed_limit: f64,
    /// External-reset state of the governor, N·m.
    reset: f64,
    reset_gain: CachedLagGain,
    syncing: bool,
    started: bool,
    ids: Option<Ids>,
}

impl EcuParams {
    /// Idle-governor gains (`idle_kp_nm_per_rpm`, `idle_ki_nm_per_rpm_s`) for an engine of
    /// `inertia_kgm2`: the city bus's 2 N·m/rpm and 20 N·m/(rpm·s) at its 2.1 kg·m², scaled by
    /// inertia (the same closed-loop bandwidth), to three decimals.
    pub fn idle_gains_for_inertia(inertia_kgm2: f64) -> (f64, f64) {
        let j = inertia_kgm2 / 2.1;
        let round3 = |x: f64| (x * 1000.0).round() / 1000.0;
        (round3(2.0 * j), round3(20.0 * j))
    }

    /// Validates into a runtime ECU.
    pub fn build(&self) -> Result<Ecu, CoreError> {
        check_min("ecu.idle_speed_rpm", self.idle_speed_rpm, 0.0, false)?;
        check_min(
            "ecu.idle_kp_nm_per_rpm",
            self.idle_kp_nm_per_rpm,
            0.0,
            false,
        )?;
        check_min(
            "ecu.idle_ki_nm_per_rpm_s",
            self.idle_ki_nm_per_rpm_s,
            0.0,
            false,
        )?;
        check_min("ecu.max_torque_nm", self.max_torque_nm, 0.0, false)?;
        check_min(
            "ecu.max_brake_torque_nm",
            self.max_brake_torque_nm,
            0.0,
            false,
        )?;
        let pedal_map = self.pedal_map.build()?;
        if let Some(v) = self.speed_limit_kmh {
            drivelab_models::params::check_range("ecu.speed_limit_kmh", v, 5.0, 300.0, false)?;
        }
        Ok(Ecu {
            speed_limit: self.speed_limit_kmh.unwrap_or(f64::INFINITY),
            period: crate::period("ecu.rate_hz", self.rate_hz)?,
            idle: self.idle_speed_rpm * RPM_TO_RADPS,
            kp: self.idle_kp_nm_per_rpm / RPM_TO_RADPS,
            ti: self.idle_kp_nm_per_rpm / self.idle_ki_nm_per_rpm_s,
            max_torque: self.max_torque_nm,
            max_brake: self.max_brake_torque_nm,
            eb_threshold: self.exhaust_brake_pedal_pct,
            pedal_map,
            reset: 0.0,
            reset_gain: CachedLagGain::default(),
            syncing: false,
            started: false,
            ids: None,
        })
    }
}

const WRITES: &[SignalDecl] = &[
    (
        "EngineCmd_Torque_Nm",
        "indicated engine torque requested (above motoring; 0 = fuel cut)",
    ),
    ("EngineCmd_Ignition_bool", "ignition on"),
    ("EngineCmd_ExhaustBrake_bool", "exhaust brake requested"),
    (
        "BrakesCmd_Torque_Nm",
        "service brake torque requested at the wheels",
    ),
];

impl Controller for Ecu {
    fn name(&self) -> &'static str {
        "ecu"
    }
    fn writes(&self) -> &'static [SignalDecl] {
        WRITES
    }
    fn connect(&mut self, r: &Registry) -> Result<(), CoreError> {
        let [accel, brake, engine_speed, engine_torque, sync, limit, torque_cmd, ignition, exhaust, brake_cmd, vehicle_speed] =
            crate::ids(
                r,
                [
                    "Driver_AccelPedal_pct",
                    "Driver_BrakePedal_pct",
                    "Engine_Speed_radps",
                    "Engine_IndicatedTorque_Nm",
                    "TcuCmd_SyncSpeed_radps",
                    "TcuCmd_TorqueLimit_Nm",
                    "EngineCmd_Torque_Nm",
                    "EngineCmd_Ignition_bool",
                    "EngineCmd_ExhaustBrake_bool",
                    "BrakesCmd_Torque_Nm",
                    "Vehicle_Speed_kmh",
                ],
            )?;
        self.ids = Some(Ids {
            accel,
            brake,
            engine_speed,
            engine_torque,
            sync,
            limit,
            torque_cmd,
            ignition,
            exhaust,
            brake_cmd,
            vehicle_speed,
        });
        Ok(())
    }
    fn step(&mut self, bus: &mut Bus, _t: f64, h: f64) {
        let Some(id) = self.ids else { return };
        let pedal = bus.get(id.accel) * 0.01;
        let brake = bus.get(id.brake);
        let w = bus.get(id.engine_speed);
        let sync = bus.get(id.sync);
        let limit = bus.get(id.limit);
        if !self.started {
            // Bumpless start from whatever the engine delivers at the first step.
            self.reset = bus.get(id.engine_torque);
            self.started = true;
        }
        // A shift interrupts torque: speed synchronisation starts from zero torque rather than
        // bumplessly from the driving torque, or the free engine would flare.
        if sync > 0.0 && !self.syncing {
            self.reset = 0.0;
        }
        self.syncing = sync > 0.0;
        let target = if sync > 0.0 { sync } else { self.idle };
        let governor = self.kp * (target - w) + self.reset;
        let requested = if sync > 0.0 {
            governor
        } else {
            self.pedal_map
                .eval(pedal, w)
                .min(self.max_torque)
                .max(governor)
        };
        let mut applied = requested.min(limit).clamp(0.0, self.max_torque);
        if self.speed_limit.is_finite() && sync <= 0.0 {
            let v = bus.get(id.vehicle_speed);
            let share = ((self.speed_limit - v) / SPEED_LIMIT_BAND_KMH).clamp(0.0, 1.0);
            applied = applied.min(share * self.max_torque);
        }
        // External reset: the integrator state follows the torque the engine really delivered
        // (its measurement from the last step), so neither the engine's limits nor its turbo
        // lag can wind the governor up.
        let delivered = bus.get(id.engine_torque);
        self.reset += self.reset_gain.get(h, self.ti) * (delivered - self.reset);
        bus.set(id.torque_cmd, applied);
        bus.set(id.ignition, 1.0);
        bus.set(
            id.exhaust,
            if brake > self.eb_threshold && pedal <= 0.0 {
                1.0
            } else {
                0.0
            },
        );
        bus.set(id.brake_cmd, brake * 0.01 * self.max_brake);
    }
    fn period_s(&self) -> f64 {
        self.period
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
