//! Steering manoeuvres and the driver that holds the speed through them.
//!
//! - `step-steer` (ISO 7401; seed 000 §7.1: 33° at 90 km/h after 1 s): a ramp to the final
//!   steering-wheel angle in `ramp_s`, held;
//! - `sine-steer` (seed 000 §7.2: 33°, 5 s period at 90 km/h): `A·sin(2π(t − t_s)/T)`;
//! - `sine-with-dwell` (FMVSS 126): 0.7 Hz sine whose second (negative) peak dwells 0.5 s;
//!   BOS at the start, COS 1.9286 s later; the throttle is released at BOS, as the rule asks;
//! - `steady-circle` (ISO 4138, constant speed): the steering-wheel angle rises slowly from zero;
//! - `straight`: no steering (static loads, coast and cruise checks);
//! - `upshift` (seed 000 §6): 3→4 at 50 km/h with 50 % load, scripted clutch and pedal: the
//!   clutch-in shows the front (driven) wheels' speed spike from tyre slip.
//!
//! The speed is held by a PI controller on the load request (seed 000 §5), started from the
//! load that holds the initial speed, so the lead-in before the steering starts is quiet.

use serde::Serialize;

/// One manoeuvre with its settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Manoeuvre {
    StepSteer {
        speed_kmh: f64,
        steering_wheel_deg: f64,
        start_s: f64,
        ramp_s: f64,
        duration_s: f64,
    },
    SineSteer {
        speed_kmh: f64,
        steering_wheel_deg: f64,
        start_s: f64,
        period_s: f64,
        duration_s: f64,
    },
    SineWithDwell {
        speed_kmh: f64,
        steering_wheel_deg: f64,
        start_s: f64,
        duration_s: f64,
    },
    SteadyCircle {
        speed_kmh: f64,
        rate_deg_per_s: f64,
        max_deg: f64,
        duration_s: f64,
    },
    Straight {
        speed_kmh: f64,
        duration_s: f64,
    },
    /// Seed 000 §6: an upshift from `from_gear` (1-based) at `speed_kmh` with `load_pct`,
    /// scripted clutch and pedal from `start_s`, straight ahead.
    Upshift {
        speed_kmh: f64,
        load_pct: f64,
        from_gear: usize,
        start_s: f64,
        duration_s: f64,
    },
}

/// The names `drivelab handling --manoeuvre` accepts.
pub const NAMES: [&str; 6] = [
    "step-steer",
    "sine-steer",
    "sine-with-dwell",
    "steady-circle",
    "straight",
    "upshift",
];

/// The upshift's script, from its start: clutch out and pedal up over 0.1 s, the gear
/// changes at 0.15 s, clutch in and pedal back over 0.3 s from 0.2 s (a brisk shift: the
/// engine is still above the new gear's speed when the clutch bites).
const SHIFT_OPEN_S: f64 = 0.10;
const SHIFT_GEAR_S: f64 = 0.15;
const SHIFT_CLOSE_FROM_S: f64 = 0.20;
const SHIFT_CLOSE_S: f64 = 0.30;

/// FMVSS 126: 0.7 Hz, dwell 0.5 s.
const SWD_FREQ_HZ: f64 = 0.7;
const SWD_DWELL_S: f64 = 0.5;

impl Manoeuvre {
    /// The manoeuvre `name` with its defaults, changed by the options given.
    pub fn named(
        name: &str,
        speed_kmh: Option<f64>,
        steer_deg: Option<f64>,
        duration_s: Option<f64>,
    ) -> Result<Self, String> {
        let m = match name {
            "step-steer" => Manoeuvre::StepSteer {
                speed_kmh: speed_kmh.unwrap_or(90.0),
                steering_wheel_deg: steer_deg.unwrap_or(33.0),
                start_s: 1.0,
                ramp_s: 0.1,
                duration_s: duration_s.unwrap_or(6.0),
            },
            "sine-steer" => Manoeuvre::SineSteer {
                speed_kmh: speed_kmh.unwrap_or(90.0),
                steering_wheel_deg: steer_deg.unwrap_or(33.0),
                start_s: 1.0,
                period_s: 5.0,
                duration_s: duration_s.unwrap_or(12.0),
            },
            "sine-with-dwell" => Manoeuvre::SineWithDwell {
                speed_kmh: speed_kmh.unwrap_or(80.0),
                steering_wheel_deg: steer_deg.unwrap_or(120.0),
                start_s: 1.0,
                duration_s: duration_s.unwrap_or(6.0),
            },
            "steady-circle" => Manoeuvre::SteadyCircle {
                speed_kmh: speed_kmh.unwrap_or(80.0),
                rate_deg_per_s: 3.0,
                max_deg: steer_deg.unwrap_or(60.0),
                duration_s: duration_s.unwrap_or(0.0),
            },
            "straight" => Manoeuvre::Straight {
                speed_kmh: speed_kmh.unwrap_or(90.0),
                duration_s: duration_s.unwrap_or(5.0),
            },
            "upshift" => Manoeuvre::Upshift {
                speed_kmh: speed_kmh.unwrap_or(50.0),
                load_pct: 50.0,
                from_gear: 3,
                start_s: 1.0,
                duration_s: duration_s.unwrap_or(4.0),
            },
            other => {
                return Err(format!(
                    "manoeuvre `{other}`: expected one of {}",
                    NAMES.join(", ")
                ));
            }
        };
        m.validate()?;
        Ok(m)
    }

    fn validate(&self) -> Result<(), String> {
        let speed = self.speed_kmh();
        if !(speed.is_finite() && (5.0..=250.0).contains(&speed)) {
            return Err(format!(
                "--speed-kmh {speed}: expected a speed in [5, 250] km/h"
            ));
        }
        let sw = self.max_steering_deg();
        if !sw.is_finite() {
            return Err(format!("--steer-deg {sw}: expected a finite angle"));
        }
        let d = self.duration_s();
        if !(d.is_finite() && d > 0.0 && d <= 600.0) {
            return Err(format!(
                "--duration-s {d}: expected a duration in (0, 600] s"
            ));
        }
        if let Manoeuvre::StepSteer { start_s, .. }
        | Manoeuvre::SineSteer { start_s, .. }
        | Manoeuvre::SineWithDwell { start_s, .. }
        | Manoeuvre::Upshift { start_s, .. } = self
        {
            if d <= *start_s + 0.5 {
                return Err(format!(
                    "--duration-s {d}: expected more than the steering start ({start_s} s) + 0.5 s"
                ));
            }
        }
        Ok(())
    }

    pub fn name(&self) -> &'static str {
        match self {
            Manoeuvre::StepSteer { .. } => "step-steer",
            Manoeuvre::SineSteer { .. } => "sine-steer",
            Manoeuvre::SineWithDwell { .. } => "sine-with-dwell",
            Manoeuvre::SteadyCircle { .. } => "steady-circle",
            Manoeuvre::Straight { .. } => "straight",
            Manoeuvre::Upshift { .. } => "upshift",
        }
    }

    pub fn speed_kmh(&self) -> f64 {
        match *self {
            Manoeuvre::StepSteer { speed_kmh, .. }
            | Manoeuvre::SineSteer { speed_kmh, .. }
            | Manoeuvre::SineWithDwell { speed_kmh, .. }
            | Manoeuvre::SteadyCircle { speed_kmh, .. }
            | Manoeuvre::Straight { speed_kmh, .. }
            | Manoeuvre::Upshift { speed_kmh, .. } => speed_kmh,
        }
    }

    /// Simulated time, s.
    pub fn duration_s(&self) -> f64 {
        match *self {
            Manoeuvre::SteadyCircle {
                rate_deg_per_s,
                max_deg,
                duration_s,
                ..
            } => {
                if duration_s > 0.0 {
                    duration_s
                } else {
                    2.0 + max_deg / rate_deg_per_s
                }
            }
            Manoeuvre::StepSteer { duration_s, .. }
            | Manoeuvre::SineSteer { duration_s, .. }
            | Manoeuvre::SineWithDwell { duration_s, .. }
            | Manoeuvre::Straight { duration_s, .. }
            | Manoeuvre::Upshift { duration_s, .. } => duration_s,
        }
    }

    /// Largest steering-wheel angle the manoeuvre asks for, deg.
    pub fn max_steering_deg(&self) -> f64 {
        match *self {
            Manoeuvre::StepSteer {
                steering_wheel_deg, ..
            }
            | Manoeuvre::SineSteer {
                steering_wheel_deg, ..
            }
            | Manoeuvre::SineWithDwell {
                steering_wheel_deg, ..
            } => steering_wheel_deg.abs(),
            Manoeuvre::SteadyCircle { max_deg, .. } => max_deg.abs(),
            Manoeuvre::Straight { .. } | Manoeuvre::Upshift { .. } => 0.0,
        }
    }

    /// Begin and completion of steer of the sine with dwell, s.
    pub fn bos_cos(&self) -> Option<(f64, f64)> {
        match *self {
            Manoeuvre::SineWithDwell { start_s, .. } => {
                Some((start_s, start_s + 1.0 / SWD_FREQ_HZ + SWD_DWELL_S))
            }
            _ => None,
        }
    }

    /// Steering-wheel angle at time t, deg.
    #[inline]
    pub fn steering_deg(&self, t: f64) -> f64 {
        match *self {
            Manoeuvre::StepSteer {
                steering_wheel_deg,
                start_s,
                ramp_s,
                ..
            } => {
                if t <= start_s {
                    0.0
                } else if ramp_s > 0.0 && t < start_s + ramp_s {
                    steering_wheel_deg * (t - start_s) / ramp_s
                } else {
                    steering_wheel_deg
                }
            }
            Manoeuvre::SineSteer {
                steering_wheel_deg,
                start_s,
                period_s,
                ..
            } => {
                if t <= start_s {
                    0.0
                } else {
                    steering_wheel_deg * (std::f64::consts::TAU * (t - start_s) / period_s).sin()
                }
            }
            Manoeuvre::SineWithDwell {
                steering_wheel_deg,
                start_s,
                ..
            } => {
                let tau = t - start_s;
                let w = std::f64::consts::TAU * SWD_FREQ_HZ;
                let trough = 0.75 / SWD_FREQ_HZ;
                if tau <= 0.0 {
                    0.0
                } else if tau < trough {
                    steering_wheel_deg * (w * tau).sin()
                } else if tau < trough + SWD_DWELL_S {
                    -steering_wheel_deg
                } else if tau < 1.0 / SWD_FREQ_HZ + SWD_DWELL_S {
                    steering_wheel_deg * (w * (tau - SWD_DWELL_S)).sin()
                } else {
                    0.0
                }
            }
            Manoeuvre::SteadyCircle {
                rate_deg_per_s,
                max_deg,
                ..
            } => ((t - 1.0).max(0.0) * rate_deg_per_s).min(max_deg),
            Manoeuvre::Straight { .. } | Manoeuvre::Upshift { .. } => 0.0,
        }
    }

    /// A scripted manoeuvre's pedal load (0–1), clutch command (0–1) and gear (1-based) at
    /// time t; `None` where the speed controller drives.
    pub fn script(&self, t: f64) -> Option<(f64, f64, usize)> {
        let Manoeuvre::Upshift {
            load_pct,
            from_gear,
            start_s,
            ..
        } = *self
        else {
            return None;
        };
        let load = load_pct / 100.0;
        let tau = t - start_s;
        let gear = if tau >= SHIFT_GEAR_S {
            from_gear + 1
        } else {
            from_gear
        };
        let (l, c) = if tau < 0.0 {
            (load, 1.0)
        } else if tau < SHIFT_OPEN_S {
            let f = 1.0 - tau / SHIFT_OPEN_S;
            (load * f, f)
        } else if tau < SHIFT_CLOSE_FROM_S {
            (0.0, 0.0)
        } else if tau < SHIFT_CLOSE_FROM_S + SHIFT_CLOSE_S {
            let f = (tau - SHIFT_CLOSE_FROM_S) / SHIFT_CLOSE_S;
            (load * f, f)
        } else {
            (load, 1.0)
        };
        Some((l, c, gear))
    }

    /// When the scripted clutch starts to close again, s.
    pub fn reengage_s(&self) -> Option<f64> {
        match *self {
            Manoeuvre::Upshift { start_s, .. } => Some(start_s + SHIFT_CLOSE_FROM_S),
            _ => None,
        }
    }

    /// Whether the driver holds the speed at time t (false: throttle released).
    pub fn holds_speed(&self, t: f64) -> bool {
        match self.bos_cos() {
            Some((bos, _)) => t < bos,
            None => true,
        }
    }
}

/// PI speed controller on the load request (seed 000 §5), with anti-windup by clamping.
#[derive(Debug, Clone, Copy)]
pub struct SpeedController {
    pub kp: f64,
    pub ki: f64,
    pub integral: f64,
}

impl SpeedController {
    /// Gains per m/s of speed error; `load0` is the load that holds the initial speed.
    pub fn new(load0: f64) -> Self {
        SpeedController {
            kp: 0.5,
            ki: 0.5,
            integral: load0,
        }
    }

    /// Load request for a speed error `e` [m/s] over a step `dt`.
    #[inline]
    pub fn update(&mut self, e: f64, dt: f64) -> f64 {
        let raw = self.kp * e + self.integral + self.ki * e * dt;
        if (0.0..=1.0).contains(&raw) {
            self.integral += self.ki * e * dt;
        }
        raw.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_with_dwell_profile_has_the_rule_s_timing() {
        let m = Manoeuvre::named("sine-with-dwell", None, Some(100.0), None).unwrap();
        let (bos, cos) = m.bos_cos().unwrap();
        assert!((cos - bos - 1.9286).abs() < 1e-4);
        assert!((m.steering_deg(bos + 1.0 / 2.8) - 100.0).abs() < 1e-9);
        assert!((m.steering_deg(bos + 1.0714 + 0.25) + 100.0).abs() < 1e-9);
        assert!(m.steering_deg(cos - 1e-3).abs() < 1.0 && m.steering_deg(cos + 0.1) == 0.0);
        // Continuous at the dwell's end.
        let end = bos + 1.0714286 + 0.5;
        assert!((m.steering_deg(end - 1e-6) - m.steering_deg(end + 1e-6)).abs() < 1e-3);
    }

    #[test]
    fn bad_settings_are_refused_by_flag() {
        assert!(Manoeuvre::named("slalom", None, None, None)
            .unwrap_err()
            .contains("step-steer"));
        assert!(Manoeuvre::named("step-steer", Some(-3.0), None, None)
            .unwrap_err()
            .contains("--speed-kmh"));
        assert!(Manoeuvre::named("step-steer", None, None, Some(1.2))
            .unwrap_err()
            .contains("--duration-s"));
    }
}
