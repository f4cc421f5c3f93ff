//! AMT shift controller: when to change gear, and the clutch/engine choreography of a shift.
//!
//! # Shift rules (engine-speed thresholds, seed 003 App. C.1 and §8.1)
//! With the clutch locked and no shift under way:
//! * **upshift** to `g+1` when `ω_in ≥ ω_up` and the new gear's speed `ω_out·i_{g+1}` stays
//!   above `ω_down + margin`;
//! * **downshift** to `g−1` when `ω_in ≤ ω_down` and `ω_out·i_{g−1}` stays below
//!   `ω_up − margin`;
//! * with the clutch open or slipping and the vehicle too slow for the current gear
//!   (`ω_out·i_g < ω_idle`), go straight to the start gear.
//!
//! **Load-dependent shift speeds** (optional, like VECTO's shift polygons): with
//! `full_load_upshift_rpm` / `full_load_downshift_rpm` given, both thresholds rise linearly
//! with the engine load `λ = T_engine/T_full-load` from their part-load values at `λ ≤ 0.5` to
//! the full-load values at `λ = 1`, so a loaded truck on a grade shifts down to where the engine
//! has power and does not shift up out of it, while at part load it shifts early for economy.
//!
//! **Hybrids:** while a hybrid controller reports electric drive (`Hcu_ElectricDrive_bool`)
//! the machine drives the gearbox input with the clutch open; above idle speed the rules then
//! apply as if the clutch were locked.
//!
//! **External gear control:** while `GearboxCmd_Gear_1` is overridden (an external controller
//! over the link, or `--override`), the overriding value decides the gear and the TCU only
//! choreographs the clutch and the engine synchronisation around each change.
//!
//! **Anti-hunting:** the margin check means a shift never lands in the band that would trigger
//! the opposite shift, and `min_time_between_shifts_s` must pass after each shift.
//!
//! # A shift (torque interruption)
//! 1. the clutch opens and the gear command changes (the gearbox goes to neutral for its
//!    shift time); the ECU synchronises the engine to the target gear's input speed;
//! 2. when the gearbox reports the new gear, the clutch closes over `clutch_close_time_s` while
//!    the engine torque limit rises from zero at `torque_ramp_nm_per_s`;
//! 3. the driver's own clutch engagement applies again.

use drivelab_core::controller::{Controller, SignalDecl};
use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use drivelab_models::params::check_min;

/// Shift controller parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TcuParams {
    /// Rate the controller runs at, Hz (100 Hz: a typical ECU task and controller-link rate).
    #[serde(default = "crate::default_rate_hz")]
    pub rate_hz: f64,
    /// Upshift at this gearbox input speed, rpm.
    pub upshift_rpm: f64,
    /// Downshift at this gearbox input speed, rpm.
    pub downshift_rpm: f64,
    /// Minimum distance of the new gear's speed from the opposite threshold, rpm.
    #[serde(default = "margin")]
    pub hysteresis_rpm: f64,
    /// Minimum time between two shifts, s.
    #[serde(default = "min_gap")]
    pub min_time_between_shifts_s: f64,
    /// Clutch closing time after a gear engages, s.
    #[serde(default = "close_time")]
    pub clutch_close_time_s: f64,
    /// Gear used to start from rest.
    #[serde(default = "start_gear")]
    pub start_gear: usize,
    /// Rate at which the engine torque limit rises while the clutch closes, N·m/s.
    #[serde(default = "ramp")]
    pub torque_ramp_nm_per_s: f64,
    /// Upshift speed at full load, rpm (none: `upshift_rpm` at every load).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub full_load_upshift_rpm: Option<f64>,
    /// Downshift speed at full load, rpm (none: `downshift_rpm` at every load).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub full_load_downshift_rpm: Option<f64>,
}

fn ramp() -> f64 {
    10_000.0
}

fn margin() -> f64 {
    100.0
}
fn min_gap() -> f64 {
    2.0
}
fn close_time() -> f64 {
    0.2
}
fn start_gear() -> usize {
    1
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Driving,
    Neutral { target: usize },
    Closing { elapsed: f64 },
}

#[derive(Debug, Clone, Copy)]
struct Ids {
    engine_torque: SignalId,
    max_torque: SignalId,
    gear: SignalId,
    out_speed: SignalId,
    in_speed: SignalId,
    clutch_state: SignalId,
    driver_clutch: SignalId,
    gear_cmd: SignalId,
    clutch_cmd: SignalId,
    sync: SignalId,
    limit: SignalId,
    /// A hybrid's electric-drive flag, where there is one.
    electric: Option<SignalId>,
}

/// The runtime shift controller.
#[derive(Debug, Clone)]
pub struct Tcu {
    period: f64,
    up: f64,
    down: f64,
    /// Full-load thresholds minus part-load ones (0: not load-dependent), rad/s.
    up_rise: f64,
    down_rise: f64,
    margin: f64,
    min_gap: f64,
    close_time: f64,
    start_gear: usize,
    ramp: f64,
    idle: f64,
    /// Ratios of the gears it controls (the gearbox's), 1st first.
    ratios: Vec<f64>,
    phase: Phase,
    since_shift: f64,
    ids: Option<Ids>,
}

impl TcuParams {
    /// Validates into a runtime controller for a gearbox of `ratios` and an engine idling at
    /// `idle_rpm`.
    pub fn build(&self, ratios: &[f64], idle_rpm: f64) -> Result<Tcu, CoreError> {
        check_min("tcu.downshift_rpm", self.downshift_rpm, 0.0, false)?;
        check_min("tcu.hysteresis_rpm", self.hysteresis_rpm, 0.0, true)?;
        if self.upshift_rpm <= self.downshift_rpm + 2.0 * self.hysteresis_rpm {
            return Err(CoreError::param(
                "tcu.upshift_rpm",
                self.upshift_rpm,
                format!(
                    "above downshift_rpm + 2·hysteresis_rpm = {} so shifts cannot hunt",
                    self.downshift_rpm + 2.0 * self.hysteresis_rpm
                ),
            ));
        }
        check_min(
            "tcu.min_time_between_shifts_s",
            self.min_time_between_shifts_s,
            0.0,
            true,
        )?;
        check_min(
            "tcu.clutch_close_time_s",
            self.clutch_close_time_s,
            0.0,
            true,
        )?;
        check_min(
            "tcu.torque_ramp_nm_per_s",
            self.torque_ramp_nm_per_s,
            0.0,
            false,
        )?;
        let up1 = self.full_load_upshift_rpm.unwrap_or(self.upshift_rpm);
        let down1 = self.full_load_downshift_rpm.unwrap_or(self.downshift_rpm);
        if up1 < self.upshift_rpm || !up1.is_finite() {
            return Err(CoreError::param(
                "tcu.full_load_upshift_rpm",
                up1,
                format!("at least upshift_rpm = {}", self.upshift_rpm),
            ));
        }
        if down1 < self.downshift_rpm || !down1.is_finite() {
            return Err(CoreError::param(
                "tcu.full_load_downshift_rpm",
                down1,
                format!("at least downshift_rpm = {}", self.downshift_rpm),
            ));
        }
        if up1 <= down1 + 2.0 * self.hysteresis_rpm {
            return Err(CoreError::param(
                "tcu.full_load_upshift_rpm",
                up1,
                format!(
                    "above full_load_downshift_rpm + 2·hysteresis_rpm = {} so shifts cannot hunt",
                    down1 + 2.0 * self.hysteresis_rpm
                ),
            ));
        }
        if self.start_gear == 0 || self.start_gear > ratios.len() {
            return Err(CoreError::param(
                "tcu.start_gear",
                self.start_gear,
                format!("a gear from 1 to {}", ratios.len()),
            ));
        }
        Ok(Tcu {
            period: crate::period("tcu.rate_hz", self.rate_hz)?,
            up: self.upshift_rpm * RPM_TO_RADPS,
            down: self.downshift_rpm * RPM_TO_RADPS,
            up_rise: (up1 - self.upshift_rpm) * RPM_TO_RADPS,
            down_rise: (down1 - self.downshift_rpm) * RPM_TO_RADPS,
            margin: self.hysteresis_rpm * RPM_TO_RADPS,
            min_gap: self.min_time_between_shifts_s,
            close_time: self.clutch_close_time_s,
            start_gear: self.start_gear,
            ramp: self.torque_ramp_nm_per_s,
            idle: idle_rpm * RPM_TO_RADPS,
            ratios: ratios.to_vec(),
            phase: Phase::Driving,
            since_shift: f64::INFINITY,
            ids: None,
        })
    }
}

const WRITES: &[SignalDecl] = &[
    ("GearboxCmd_Gear_1", "gear commanded (0 = neutral)"),
    (
        "ClutchCmd_Engage_pct",
        "clutch engagement commanded, 0 open – 100 closed",
    ),
    (
        "TcuCmd_SyncSpeed_radps",
        "engine speed asked of the ECU during a shift (0 = none)",
    ),
    (
        "TcuCmd_TorqueLimit_Nm",
        "engine torque limit during a shift",
    ),
];

const NO_LIMIT: f64 = 1.0e9;

impl Tcu {
    fn decide(&self, gear: usize, w_in: f64, w_out: f64, locked: bool, load: f64) -> Option<usize> {
        self.rule(gear, w_in, w_out, locked, load, self.since_shift)
    }

    /// The shift rules alone (module doc), as a function of what the controller measures:
    /// the engaged gear (0 neutral), gearbox input and output speeds (rad/s), whether the
    /// clutch is locked, the engine load `T/T_full-load` and the time since the last shift.
    /// The gear to change to, if any. The energy mode takes its gears from here.
    pub fn rule(
        &self,
        gear: usize,
        w_in: f64,
        w_out: f64,
        locked: bool,
        load: f64,
        since_shift_s: f64,
    ) -> Option<usize> {
        let n = self.ratios.len();
        if gear == 0 {
            return Some(self.start_gear);
        }
        if !locked {
            if gear != self.start_gear && w_out * self.ratios[gear - 1] < self.idle {
                return Some(self.start_gear);
            }
            return None;
        }
        if since_shift_s < self.min_gap {
            return None;
        }
        let s = ((load - 0.5) * 2.0).clamp(0.0, 1.0);
        let (up, down) = (self.up + s * self.up_rise, self.down + s * self.down_rise);
        if w_in >= up && gear < n && w_out * self.ratios[gear] >= down + self.margin {
            return Some(gear + 1);
        }
        if w_in <= down && gear > 1 && w_out * self.ratios[gear - 2] <= up - self.margin {
            return Some(gear - 1);
        }
        None
    }
}

impl Tcu {
    /// The gear a start from rest uses.
    pub fn start_gear(&self) -> usize {
        self.start_gear
    }
    /// The upshift speed at full load, rad/s (the highest speed the rules let a gear reach).
    pub fn full_load_upshift_radps(&self) -> f64 {
        self.up + self.up_rise
    }
}

impl Controller for Tcu {
    fn name(&self) -> &'static str {
        "tcu"
    }
    fn writes(&self) -> &'static [SignalDecl] {
        WRITES
    }
    fn connect(&mut self, r: &Registry) -> Result<(), CoreError> {
        let [engine_torque, max_torque, gear, out_speed, in_speed, clutch_state, driver_clutch, gear_cmd, clutch_cmd, sync, limit] =
            crate::ids(
                r,
                [
                    "Engine_Torque_Nm",
                    "Engine_MaxTorque_Nm",
                    "Gearbox_Gear_1",
                    "Gearbox_OutSpeed_radps",
                    "Gearbox_InSpeed_radps",
                    "Clutch_State_1",
                    "Driver_ClutchEngage_pct",
                    "GearboxCmd_Gear_1",
                    "ClutchCmd_Engage_pct",
                    "TcuCmd_SyncSpeed_radps",
                    "TcuCmd_TorqueLimit_Nm",
                ],
            )?;
        self.ids = Some(Ids {
            engine_torque,
            max_torque,
            gear,
            out_speed,
            in_speed,
            clutch_state,
            driver_clutch,
            gear_cmd,
            clutch_cmd,
            sync,
            limit,
            electric: r.find("Hcu_ElectricDrive_bool"),
        });
        Ok(())
    }
    fn step(&mut self, bus: &mut Bus, _t: f64, h: f64) {
        let Some(id) = self.ids else { return };
        self.since_shift += h;
        // A measured gear that is no gear of this box (an override, a link's frame): no
        // decision can be taken from it; the commands on the bus stand.
        let Some(gear) = crate::gear_on_bus(bus.get(id.gear), self.ratios.len()) else {
            return;
        };
        let w_out = bus.get(id.out_speed);
        let w_in = bus.get(id.in_speed);
        // In a hybrid's electric drive the machine turns the gearbox input with the clutch
        // open: once moving, the gearbox is driven as if the clutch were locked.
        let electric = id.electric.is_some_and(|e| bus.get(e) >= 0.5) && w_in >= self.idle;
        let locked = bus.get(id.clutch_state) >= 2.0 || electric;
        let driver = bus.get(id.driver_clutch);
        let (mut gear_cmd, mut clutch, mut sync, mut limit) =
            (bus.get(id.gear_cmd), driver, 0.0, NO_LIMIT);
        // An external controller holding the gear command (an override: HIL/SIL link) decides
        // the gears; the TCU still opens the clutch for each change it asks for and closes it
        // after, as for its own shifts.
        // (A command that is no gear of the box is read as neutral: the gearbox does so too.)
        let external = bus
            .is_overridden(id.gear_cmd)
            .then(|| crate::gear_on_bus(bus.get(id.gear_cmd), self.ratios.len()).unwrap_or(0));
        if let (Some(want), Phase::Neutral { target }) = (external, self.phase) {
            if want > 0 && want != target {
                self.phase = Phase::Neutral { target: want };
            }
        }
        match self.phase {
            Phase::Driving if external.is_some() => {
                let want = external.unwrap_or(0);
                if want > 0 && want != gear {
                    self.phase = Phase::Neutral { target: want };
                    self.since_shift = 0.0;
                    clutch = 0.0;
                    sync = w_out * self.ratios[want - 1];
                }
                gear_cmd = want as f64;
            }
            Phase::Driving => {
                let t_max = bus.get(id.max_torque);
                let load = if t_max > 0.0 {
                    bus.get(id.engine_torque) / t_max
                } else {
                    0.0
                };
                if let Some(target) = self.decide(gear, w_in, w_out, locked, load) {
                    self.phase = Phase::Neutral { target };
                    self.since_shift = 0.0;
                    gear_cmd = target as f64;
                    clutch = 0.0;
                    sync = w_out * self.ratios[target - 1];
                } else {
                    gear_cmd = gear as f64;
                }
            }
            Phase::Neutral { target } => {
                gear_cmd = target as f64;
                clutch = 0.0;
                sync = w_out * self.ratios[target - 1];
                if gear == target {
                    self.phase = Phase::Closing { elapsed: 0.0 };
                }
            }
            Phase::Closing { elapsed } => {
                let e = elapsed + h;
                let f = if self.close_time > 0.0 {
                    (e / self.close_time).min(1.0)
                } else {
                    1.0
                };
                clutch = driver.min(100.0 * f);
                limit = if f < 1.0 { e * self.ramp } else { NO_LIMIT };
                self.phase = if f >= 1.0 {
                    Phase::Driving
                } else {
                    Phase::Closing { elapsed: e }
                };
            }
        }
        // Sync only makes sense for a moving output; at rest the ECU idles.
        if sync < self.idle {
            sync = 0.0;
        }
        bus.set(id.gear_cmd, gear_cmd);
        bus.set(id.clutch_cmd, clutch);
        bus.set(id.sync, sync);
        bus.set(id.limit, limit);
    }
    fn period_s(&self) -> f64 {
        self.period
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
