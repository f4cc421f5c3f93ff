//! The driver: follows a target speed with the accelerator and brake pedals, launches with the
//! clutch, and holds the vehicle at stops (seed 003 §6.4.3, App. A.3).
//!
//! # Speed tracking
//! A PI controller with feed-forward on the error `e = v_ref − v`:
//! `u = K_p·e + K_i·∫e dt + K_ff·a_ref`, where `a_ref` is the target trace's slope just ahead
//! (the driver reads the road ahead; published by the scenario). `u > 0` is accelerator
//! `min(u, 1)`; `u < 0` is brake `min(−u·k_brake, 1)`. Seed 003 gives `K_p = 0.4`, `K_i = 0.01`
//! (pedal fraction per m/s and per m); the feed-forward term and brake gain are drivelab's,
//! because a pure PI with those gains trails a bus cycle's accelerations by several km/h.
//!
//! **Anti-windup:** conditional integration — the integrator holds while the pedal is
//! saturated in the direction the error pushes, and is reset at every stop.
//!
//! # Stops
//! With the target at zero and the vehicle below `stop_speed_mps`, the driver holds the brake at
//! `hold_brake_pct` and the accelerator at zero.
//!
//! # Clutch (launch)
//! The engagement rises with engine speed, `c = clamp((ω_e − ω_s)/(ω_f − ω_s), 0, 1)`, the way a
//! driver slips the clutch and lets the engine pull — so at idle it is open, under load it slips
//! near `ω_s…ω_f`, and it locks when the vehicle catches up. The bite point moves up with the
//! accelerator, `ω_s = ω_s0 + pedal·(ω_s1 − ω_s0)` (width `ω_f − ω_s` fixed): a gentle start
//! bites just above idle, a full-throttle start lets the engine rev to where it has torque. Once locked with the gearbox input
//! above `ω_s` it is held fully closed. Off the accelerator with the gearbox input below
//! `1.25·ω_s` (braking to a stop) the driver declutches, so the wheels never drag the engine
//! below idle.

use drivelab_core::controller::{Controller, SignalDecl};
use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use drivelab_models::params::{check_min, check_range};

/// Driver parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriverParams {
    /// Rate the controller runs at, Hz (100 Hz: a typical ECU task and controller-link rate).
    #[serde(default = "crate::default_rate_hz")]
    pub rate_hz: f64,
    /// Proportional gain, pedal fraction per m/s of speed error.
    pub kp_per_mps: f64,
    /// Integral gain, pedal fraction per m of accumulated error.
    pub ki_per_m: f64,
    /// Feed-forward gain on the target acceleration, pedal fraction per m/s².
    pub kff_per_mps2: f64,
    /// Brake pedal per unit of negative controller output.
    pub brake_gain: f64,
    /// Below this speed with a zero target the driver holds the vehicle, m/s.
    pub stop_speed_mps: f64,
    /// Brake pedal while holding at a stop, %.
    pub hold_brake_pct: f64,
    /// Clutch engagement starts at this engine speed with a light foot, rpm.
    pub clutch_engage_start_rpm: f64,
    /// Clutch fully engaged at this engine speed with a light foot, rpm.
    pub clutch_engage_full_rpm: f64,
    /// Clutch engagement starts at this engine speed at full accelerator (a harder launch
    /// lets the engine rev to where it has torque), rpm.
    pub clutch_engage_start_full_pedal_rpm: f64,
    /// On distance-based missions, the largest acceleration and deceleration the driver
    /// plans with over speed: rows of (speed km/h, acceleration m/s² > 0, deceleration
    /// m/s² < 0), a VECTO `.vacc` table (a job's own is read by the VECTO import). Absent:
    /// VECTO's declaration truck limits (`Truck.vacc`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub accel_limits: Option<Vec<(f64, f64, f64)>>,
}

impl DriverParams {
    /// The driver an importer writes for an engine idling at `idle_rpm` (VECTO, FASTSim): the
    /// speed loop's gains of drivelab's presets, clutch engagement from 50 rpm above idle to
    /// `full_above_idle_rpm` above it, and from `start_full_pedal_rpm` at full accelerator.
    pub fn imported(idle_rpm: f64, full_above_idle_rpm: f64, start_full_pedal_rpm: f64) -> Self {
        Self {
            rate_hz: 100.0,
            kp_per_mps: 0.4,
            ki_per_m: 0.3,
            kff_per_mps2: 0.3,
            brake_gain: 0.3,
            stop_speed_mps: 0.3,
            hold_brake_pct: 30.0,
            clutch_engage_start_rpm: idle_rpm + 50.0,
            clutch_engage_full_rpm: idle_rpm + full_above_idle_rpm,
            clutch_engage_start_full_pedal_rpm: start_full_pedal_rpm,
            accel_limits: None,
        }
    }

    /// Validates into a runtime driver.
    pub fn build(&self) -> Result<Driver, CoreError> {
        check_min("driver.kp_per_mps", self.kp_per_mps, 0.0, false)?;
        check_min("driver.ki_per_m", self.ki_per_m, 0.0, true)?;
        check_min("driver.kff_per_mps2", self.kff_per_mps2, 0.0, true)?;
        check_min("driver.brake_gain", self.brake_gain, 0.0, false)?;
        check_min("driver.stop_speed_mps", self.stop_speed_mps, 0.0, true)?;
        check_range(
            "driver.hold_brake_pct",
            self.hold_brake_pct,
            0.0,
            100.0,
            false,
        )?;
        check_min(
            "driver.clutch_engage_start_rpm",
            self.clutch_engage_start_rpm,
            0.0,
            false,
        )?;
        if self.clutch_engage_start_full_pedal_rpm < self.clutch_engage_start_rpm {
            return Err(CoreError::param(
                "driver.clutch_engage_start_full_pedal_rpm",
                self.clutch_engage_start_full_pedal_rpm,
                format!(
                    "at least driver.clutch_engage_start_rpm ({})",
                    self.clutch_engage_start_rpm
                ),
            ));
        }
        if self.clutch_engage_full_rpm <= self.clutch_engage_start_rpm {
            return Err(CoreError::param(
                "driver.clutch_engage_full_rpm",
                self.clutch_engage_full_rpm,
                format!(
                    "above driver.clutch_engage_start_rpm ({})",
                    self.clutch_engage_start_rpm
                ),
            ));
        }
        let period = crate::period("driver.rate_hz", self.rate_hz)?;
        Ok(Driver {
            p: self.clone(),
            period,
            integral: 0.0,
            ids: None,
        })
    }
}

#[derive(Debug, Clone, Copy)]
struct Ids {
    target: SignalId,
    target_accel: SignalId,
    speed: SignalId,
    engine_speed: SignalId,
    /// Gearbox input speed and clutch state, where the vehicle has a dry clutch the driver
    /// works (a torque converter needs no pedal).
    dry_clutch: Option<(SignalId, SignalId)>,
    accel: SignalId,
    brake: SignalId,
    clutch: SignalId,
}

/// The runtime driver.
#[derive(Debug, Clone)]
pub struct Driver {
    p: DriverParams,
    period: f64,
    integral: f64,
    ids: Option<Ids>,
}

const WRITES: &[SignalDecl] = &[
    (
        "Driver_AccelPedal_pct",
        "accelerator pedal position, 0–100 %",
    ),
    ("Driver_BrakePedal_pct", "brake pedal position, 0–100 %"),
    (
        "Driver_ClutchEngage_pct",
        "clutch engagement the driver asks for, 0 open – 100 closed",
    ),
];

impl Controller for Driver {
    fn name(&self) -> &'static str {
        "driver"
    }
    fn writes(&self) -> &'static [SignalDecl] {
        WRITES
    }
    fn connect(&mut self, r: &Registry) -> Result<(), CoreError> {
        let [target, target_accel, speed, engine_speed, accel, brake, clutch] = crate::ids(
            r,
            [
                "Cycle_TargetSpeed_mps",
                "Cycle_TargetAccel_mps2",
                "Vehicle_Speed_mps",
                "Engine_Speed_radps",
                "Driver_AccelPedal_pct",
                "Driver_BrakePedal_pct",
                "Driver_ClutchEngage_pct",
            ],
        )?;
        self.ids = Some(Ids {
            target,
            target_accel,
            speed,
            engine_speed,
            dry_clutch: r
                .lookup("Clutch_State_1")
                .ok()
                .map(|state| r.lookup("Gearbox_InSpeed_radps").map(|w| (w, state)))
                .transpose()?,
            accel,
            brake,
            clutch,
        });
        Ok(())
    }
    fn step(&mut self, bus: &mut Bus, _t: f64, h: f64) {
        let Some(id) = self.ids else { return };
        let p = &self.p;
        let v_ref = bus.get(id.target);
        let a_ref = bus.get(id.target_accel);
        let v = bus.get(id.speed);
        let (accel, brake);
        if v_ref <= 0.0 && a_ref <= 0.0 && v < p.stop_speed_mps {
            self.integral = 0.0;
            accel = 0.0;
            brake = p.hold_brake_pct / 100.0;
        } else {
            let e = v_ref - v;
            let u_free = p.kp_per_mps * e + p.kff_per_mps2 * a_ref;
            let u = u_free + p.ki_per_m * self.integral;
            let saturated_up = u >= 1.0 && e > 0.0;
            let saturated_down = -u * p.brake_gain >= 1.0 && e < 0.0;
            if !(saturated_up || saturated_down) {
                self.integral += e * h;
            }
            if u >= 0.0 {
                accel = u.min(1.0);
                brake = 0.0;
            } else {
                accel = 0.0;
                brake = (-u * p.brake_gain).min(1.0);
            }
        }
        bus.set(id.accel, 100.0 * accel);
        bus.set(id.brake, 100.0 * brake);
        // The clutch follows the pedal as it really is (an override of the pedal counts).
        let Some((gb_in_speed, clutch_state)) = id.dry_clutch else {
            bus.set(id.clutch, 100.0);
            return;
        };
        let pedal = bus.get(id.accel) * 0.01;
        let we = bus.get(id.engine_speed);
        let w_in = bus.get(gb_in_speed);
        let ws0 = p.clutch_engage_start_rpm * RPM_TO_RADPS;
        let ws = (p.clutch_engage_start_rpm
            + pedal.clamp(0.0, 1.0)
                * (p.clutch_engage_start_full_pedal_rpm - p.clutch_engage_start_rpm))
            * RPM_TO_RADPS;
        let wf = ws + (p.clutch_engage_full_rpm - p.clutch_engage_start_rpm) * RPM_TO_RADPS;
        let locked = bus.get(clutch_state) >= 2.0;
        let coasting_down = pedal <= 0.0 && w_in < 1.25 * ws0;
        let engage = if coasting_down {
            0.0
        } else if locked && w_in >= ws0 {
            1.0
        } else {
            ((we - ws) / (wf - ws)).clamp(0.0, 1.0)
        };
        bus.set(id.clutch, 100.0 * engage);
    }
    fn period_s(&self) -> f64 {
        self.period
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
