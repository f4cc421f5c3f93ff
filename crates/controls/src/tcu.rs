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
//! **Traction checks** (VECTO's AMT rules; on by default, each can be turned off):
//! * an upshift needs the new gear to pull: at full load there the vehicle must still
//!   accelerate by `upshift_min_accel_mps2` (VECTO's `UpshiftMinAcceleration`, 0.1 m/s²).
//!   The TCU estimates that from what it measures, as a real one does: the acceleration now
//!   `a`, plus the change of tractive force between the torque now and the new gear's full
//!   load, `a_j = a + (T_fl(ω_out·i_j)·i_j − T_e·i_g)·ω_out/(v·m)` (gearbox-output torque
//!   times `ω_out/v` is the force at the wheels; `m` the vehicle's mass). A loaded bus on a
//!   steep grade so stays in the gear that climbs instead of hunting between two;
//! * **skip gears** (`skip_gears`): an upshift goes on to the gear after where that gear is
//!   still clear of the downshift speed, keeps `torque_reserve_pct` of its full-load torque
//!   in reserve for the torque asked now (VECTO's `TqReserve`, 20 %) and pulls as above;
//! * **downshift when slowing at full load** (`downshift_when_slowing`): at 95 % load or more
//!   with the vehicle losing speed (below −0.05 m/s²), change down as soon as the lower gear's
//!   speed stays below the upshift speed, without waiting for the downshift speed.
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
use drivelab_core::table::Table1D;
use drivelab_core::units::{KMH_TO_MPS, RPM_TO_RADPS};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use drivelab_models::params::{check_min, check_range};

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
    /// Acceleration the new gear must still give at full load for an upshift, m/s² (VECTO's
    /// `UpshiftMinAcceleration`; a negative value allows upshifts into a gear that slows the
    /// vehicle by up to that much).
    #[serde(default = "min_accel")]
    pub upshift_min_accel_mps2: f64,
    /// Whether an upshift may skip gears (VECTO's `SkipGears`).
    #[serde(default = "yes")]
    pub skip_gears: bool,
    /// Share of the full-load torque a skipped-to gear keeps in reserve, % (VECTO's
    /// `TqReserve`).
    #[serde(default = "reserve")]
    pub torque_reserve_pct: f64,
    /// Downshift at full load while the vehicle loses speed, before the downshift speed.
    #[serde(default = "yes")]
    pub downshift_when_slowing: bool,
}

fn min_accel() -> f64 {
    0.1
}
fn reserve() -> f64 {
    20.0
}
fn yes() -> bool {
    true
}

/// Engine load from which the TCU counts as at full load, for the slowing downshift.
const FULL_LOAD: f64 = 0.95;
/// Acceleration below which the vehicle counts as losing speed, m/s².
const SLOWING_MPS2: f64 = -0.05;
/// Speed below which the traction checks do not apply (force from torque is ill-defined), m/s.
const TRACTION_MIN_SPEED_MPS: f64 = 0.5;

/// What the traction checks need of the vehicle: the engine's full load (N·m over rad/s)
/// and the vehicle's mass.
#[derive(Debug, Clone)]
pub struct Traction {
    pub full_load: Table1D,
    pub mass_kg: f64,
}

/// What the shift rules read: the controller's measurements (module doc).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Measured {
    /// Engaged gear (0: neutral).
    pub gear: usize,
    /// Gearbox input and output speeds, rad/s.
    pub w_in: f64,
    pub w_out: f64,
    /// Whether the clutch is locked.
    pub locked: bool,
    /// Engine load `T_e/T_full-load`, and the engine torque `T_e`, N·m.
    pub load: f64,
    pub t_engine: f64,
    /// Vehicle speed, m/s, and acceleration, m/s².
    pub speed_mps: f64,
    pub accel_mps2: f64,
    /// Time since the last shift, s.
    pub since_shift_s: f64,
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
    /// Vehicle speed and acceleration (without them the traction checks are off).
    motion: Option<(SignalId, SignalId)>,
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
    traction: Traction,
    min_accel: f64,
    skip_gears: bool,
    /// `1 − TqReserve`: the share of full load a skipped-to gear may use.
    usable: f64,
    slowing_downshift: bool,
    phase: Phase,
    since_shift: f64,
    ids: Option<Ids>,
}

impl TcuParams {
    /// Validates into a runtime controller for a gearbox of `ratios`, an engine idling at
    /// `idle_rpm` and the vehicle `traction` describes.
    pub fn build(
        &self,
        ratios: &[f64],
        idle_rpm: f64,
        traction: Traction,
    ) -> Result<Tcu, CoreError> {
        check_min("tcu.downshift_rpm", self.downshift_rpm, 0.0, false)?;
        check_range(
            "tcu.upshift_min_accel_mps2",
            self.upshift_min_accel_mps2,
            -10.0,
            10.0,
            false,
        )?;
        check_range(
            "tcu.torque_reserve_pct",
            self.torque_reserve_pct,
            0.0,
            99.0,
            false,
        )?;
        check_min(
            "vehicle mass (tcu traction checks)",
            traction.mass_kg,
            0.0,
            false,
        )?;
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
            traction,
            min_accel: self.upshift_min_accel_mps2,
            skip_gears: self.skip_gears,
            usable: 1.0 - self.torque_reserve_pct / 100.0,
            slowing_downshift: self.downshift_when_slowing,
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
    /// The shift rules alone (module doc), as a function of what the controller measures.
    /// The gear to change to, if any. The energy mode takes its gears from here.
    pub fn rule(&self, m: &Measured) -> Option<usize> {
        let (gear, w_in, w_out) = (m.gear, m.w_in, m.w_out);
        let n = self.ratios.len();
        if gear == 0 {
            return Some(self.start_gear);
        }
        if !m.locked {
            if gear != self.start_gear && w_out * self.ratios[gear - 1] < self.idle {
                return Some(self.start_gear);
            }
            return None;
        }
        if m.since_shift_s < self.min_gap {
            return None;
        }
        let s = ((m.load - 0.5) * 2.0).clamp(0.0, 1.0);
        let (up, down) = (self.up + s * self.up_rise, self.down + s * self.down_rise);
        // Gear `j` is clear of the downshift band / of the upshift band at this output speed.
        let above_down = |j: usize| w_out * self.ratios[j - 1] >= down + self.margin;
        let below_up = |j: usize| w_out * self.ratios[j - 1] <= up - self.margin;
        if w_in >= up && gear < n && above_down(gear + 1) && self.pulls(gear + 1, m) {
            let mut target = gear + 1;
            while self.skip_gears
                && target < n
                && above_down(target + 1)
                && self.in_reserve(target + 1, m)
                && self.pulls(target + 1, m)
            {
                target += 1;
            }
            return Some(target);
        }
        if gear > 1 && below_up(gear - 1) && (w_in <= down || self.slowing_at_full_load(m)) {
            return Some(gear - 1);
        }
        None
    }

    /// Whether the traction checks apply to `m` (a measured speed to divide by).
    fn traction_known(&self, m: &Measured) -> bool {
        m.speed_mps >= TRACTION_MIN_SPEED_MPS
    }

    /// The acceleration gear `j` would give at full load (module doc), m/s².
    fn accel_at_full_load(&self, j: usize, m: &Measured) -> f64 {
        let (i_j, i_g) = (self.ratios[j - 1], self.ratios[m.gear - 1]);
        let t_full = self.traction.full_load.eval(m.w_out * i_j).max(0.0);
        let d_out = t_full * i_j - m.t_engine * i_g;
        m.accel_mps2 + d_out * m.w_out / (m.speed_mps * self.traction.mass_kg)
    }

    /// Gear `j` still accelerates the vehicle by the minimum at full load.
    fn pulls(&self, j: usize, m: &Measured) -> bool {
        !self.traction_known(m) || self.accel_at_full_load(j, m) >= self.min_accel
    }

    /// Gear `j` gives the torque asked now and keeps the reserve.
    fn in_reserve(&self, j: usize, m: &Measured) -> bool {
        let (i_j, i_g) = (self.ratios[j - 1], self.ratios[m.gear - 1]);
        let t_full = self.traction.full_load.eval(m.w_out * i_j);
        m.t_engine * i_g <= self.usable * t_full * i_j
    }

    /// At full load and losing speed (module doc).
    fn slowing_at_full_load(&self, m: &Measured) -> bool {
        self.slowing_downshift
            && self.traction_known(m)
            && m.load >= FULL_LOAD
            && m.accel_mps2 < SLOWING_MPS2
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
            motion: r
                .find("Vehicle_Speed_kmh")
                .zip(r.find("Vehicle_Accel_mps2")),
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
                let t_engine = bus.get(id.engine_torque);
                let load = if t_max > 0.0 { t_engine / t_max } else { 0.0 };
                // Without a measured motion the traction checks stand aside (speed 0).
                let (speed_mps, accel_mps2) = id
                    .motion
                    .map_or((0.0, 0.0), |(v, a)| (bus.get(v) * KMH_TO_MPS, bus.get(a)));
                let measured = Measured {
                    gear,
                    w_in,
                    w_out,
                    locked,
                    load,
                    t_engine,
                    speed_mps,
                    accel_mps2,
                    since_shift_s: self.since_shift,
                };
                if let Some(target) = self.rule(&measured) {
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

#[cfg(test)]
mod tests {
    use super::*;

    const RATIOS: [f64; 6] = [3.4, 2.6, 2.1, 1.5, 1.2, 1.0];
    const MASS: f64 = 10_000.0;
    const T_FULL: f64 = 1000.0;

    fn params() -> TcuParams {
        toml::from_str("upshift_rpm = 2000.0\ndownshift_rpm = 1000.0").unwrap()
    }

    fn tcu(p: &TcuParams) -> Tcu {
        let traction = Traction {
            full_load: Table1D::constant(T_FULL),
            mass_kg: MASS,
        };
        p.build(&RATIOS, 600.0, traction).unwrap()
    }

    /// In `gear` with the input at `rpm`, the engine giving `t_engine`, at 6 m/s and `accel`.
    fn at(gear: usize, rpm: f64, t_engine: f64, accel: f64) -> Measured {
        let w_in = rpm * RPM_TO_RADPS;
        Measured {
            gear,
            w_in,
            w_out: w_in / RATIOS[gear - 1],
            locked: true,
            load: t_engine / T_FULL,
            t_engine,
            speed_mps: 6.0,
            accel_mps2: accel,
            since_shift_s: 10.0,
        }
    }

    /// The estimate is `a + (T_fl·i_j − T_e·i_g)·ω_out/(v·m)`; an upshift at full load waits
    /// until the next gear would still give 0.1 m/s², to either side of the boundary.
    #[test]
    fn an_upshift_needs_the_next_gear_to_pull() {
        let t = tcu(&params());
        let m = at(1, 2050.0, T_FULL, 0.0);
        let drop = (T_FULL * RATIOS[1] - T_FULL * RATIOS[0]) * m.w_out / (6.0 * MASS);
        let expected = 0.3 + drop;
        let got = t.accel_at_full_load(
            2,
            &Measured {
                accel_mps2: 0.3,
                ..m
            },
        );
        assert!((got - expected).abs() < 1e-12, "{got} vs {expected}");
        let boundary = 0.1 - drop;
        let ask = |a: f64| t.rule(&Measured { accel_mps2: a, ..m });
        assert_eq!(ask(boundary + 1e-6), Some(2));
        assert_eq!(ask(boundary - 1e-6), None);
        // Below the traction checks' speed the rule is the plain speed threshold.
        let slow = Measured {
            speed_mps: 0.4,
            accel_mps2: -1.0,
            ..m
        };
        assert_eq!(t.rule(&slow), Some(2));
        // Turned off, it upshifts into a gear that slows the vehicle.
        let off = tcu(&TcuParams {
            upshift_min_accel_mps2: -10.0,
            ..params()
        });
        assert_eq!(
            off.rule(&Measured {
                accel_mps2: 0.0,
                ..m
            }),
            Some(2)
        );
    }

    /// At light load an upshift goes on to the gear after, as long as that one is clear of
    /// the downshift speed and keeps the torque reserve; not with `skip_gears` off.
    #[test]
    fn a_light_upshift_skips_a_gear() {
        let m = at(1, 2050.0, 100.0, 0.2);
        // 3rd is at 1266 rpm (clear of 1000 + 100), 4th at 904 rpm (not).
        assert_eq!(tcu(&params()).rule(&m), Some(3));
        let no_skip = TcuParams {
            skip_gears: false,
            ..params()
        };
        assert_eq!(tcu(&no_skip).rule(&m), Some(2));
        // The torque asked now needs more than 80 % of 3rd's full load: no skip.
        let t_reserve = 0.8 * T_FULL * RATIOS[2] / RATIOS[0];
        let m = at(1, 2050.0, t_reserve + 1.0, 2.0);
        assert_eq!(tcu(&params()).rule(&m), Some(2));
        let m = at(1, 2050.0, t_reserve - 1.0, 2.0);
        assert_eq!(tcu(&params()).rule(&m), Some(3));
    }

    /// At full load and losing speed the TCU changes down before the downshift speed, as soon
    /// as the lower gear stays below the upshift speed; holding speed, or at part load, not.
    #[test]
    fn slowing_at_full_load_changes_down_early() {
        let t = tcu(&params());
        // 3rd at 1500 rpm: 2nd would be at 1857 rpm, below 2000 − 100.
        assert_eq!(t.rule(&at(3, 1500.0, T_FULL, -0.2)), Some(2));
        assert_eq!(t.rule(&at(3, 1500.0, T_FULL, 0.0)), None);
        assert_eq!(t.rule(&at(3, 1500.0, 0.9 * T_FULL, -0.2)), None);
        // 3rd at 1600 rpm: 2nd would be at 1981 rpm, too close to the upshift speed.
        assert_eq!(t.rule(&at(3, 1600.0, T_FULL, -0.2)), None);
        let off = tcu(&TcuParams {
            downshift_when_slowing: false,
            ..params()
        });
        assert_eq!(off.rule(&at(3, 1500.0, T_FULL, -0.2)), None);
    }

    /// Values outside their ranges are refused with the field's name.
    #[test]
    fn bad_traction_settings_are_refused() {
        for (p, field) in [
            (
                TcuParams {
                    torque_reserve_pct: 100.0,
                    ..params()
                },
                "tcu.torque_reserve_pct",
            ),
            (
                TcuParams {
                    upshift_min_accel_mps2: f64::NAN,
                    ..params()
                },
                "tcu.upshift_min_accel_mps2",
            ),
        ] {
            let traction = Traction {
                full_load: Table1D::constant(T_FULL),
                mass_kg: MASS,
            };
            let e = p.build(&RATIOS, 600.0, traction).unwrap_err().to_string();
            assert!(e.contains(field), "{e}");
        }
    }
}
