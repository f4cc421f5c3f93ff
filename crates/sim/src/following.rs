//! Trace following: how closely the vehicle kept to its cycle, watched at every model step.
//!
//! The speed error `e = v − v_target` (km/h) is taken at each step, so its RMSE and largest
//! value do not depend on the recording rate (the trace may be recorded at 0.1 Hz or 100 Hz).
//! A run **did not follow** its cycle when
//! * it **rolled back**: the vehicle moved backwards faster than [`ROLLBACK_KMH`] (a cycle
//!   never asks for reverse: the grade was more than the vehicle could hold), or
//!   (a hill start rolls back a little; a vehicle that cannot hold the grade rolls away), or
//! * it **fell behind** a time-based cycle: the speed stayed more than [`BEHIND_KMH`] below
//!   the target for longer than [`BEHIND_S`] in one stretch (power- or grip-limited; a vehicle
//!   meeting a cycle's accelerations dips below the target for a few seconds at most). A
//!   distance-based mission's target is the driver's desired speed: a loaded truck climbing
//!   below it at full load is what VECTO's driver does too, so on a mission only standing
//!   still while asked to move counts ([`STUCK_S`]).
//!
//! Such a run's results are written and its summary says so (`following.status` and its
//! reason), so fuel per distance is not read as the cycle's.

use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::trace::Following;

/// A speed below the target by more than this counts as behind, km/h.
pub const BEHIND_KMH: f64 = 5.0;
/// Longest stretch behind that still counts as following, s.
pub const BEHIND_S: f64 = 10.0;
/// A vehicle moving backwards faster than this rolled back, km/h.
pub const ROLLBACK_KMH: f64 = 5.0;
/// Longest time at a standstill (below 1 km/h) while the target asks for more than
/// [`BEHIND_KMH`], s.
pub const STUCK_S: f64 = 30.0;

/// Watches the speed error at every step.
#[derive(Debug, Clone)]
pub struct FollowMonitor {
    target: SignalId,
    speed: SignalId,
    stats: FollowStats,
}

impl FollowMonitor {
    /// A monitor for a vehicle with a target speed on its bus (`mission`: distance-based).
    pub fn connect(r: &Registry, mission: bool) -> Option<Self> {
        Some(Self {
            target: r.find("Cycle_TargetSpeed_kmh")?,
            speed: r.find("Vehicle_Speed_kmh")?,
            stats: FollowStats::new(mission),
        })
    }

    /// Looks at the bus after the step that ended at `t`.
    #[inline]
    pub fn sample(&mut self, bus: &Bus, t: f64) {
        self.stats
            .observe(t, bus.get(self.target), bus.get(self.speed));
    }

    /// The verdict and the figures.
    pub fn finish(&self) -> Following {
        self.stats.finish()
    }
}

/// The speed error's statistics and the verdict's evidence, from target and actual speeds
/// (km/h) after each step — the same rules whichever solver produced them.
#[derive(Debug, Clone)]
pub struct FollowStats {
    n: u64,
    sum_sq: f64,
    max_abs: f64,
    min_speed: (f64, f64),
    behind_since: Option<f64>,
    longest_behind: (f64, f64, f64),
    worst_behind: f64,
    /// Distance-based (a mission): only standing still counts as falling behind.
    mission: bool,
    stuck_since: Option<f64>,
    longest_stuck: (f64, f64),
}

impl FollowStats {
    /// Empty statistics (`mission`: distance-based).
    pub fn new(mission: bool) -> Self {
        Self {
            n: 0,
            sum_sq: 0.0,
            max_abs: 0.0,
            min_speed: (f64::INFINITY, 0.0),
            behind_since: None,
            longest_behind: (0.0, 0.0, 0.0),
            worst_behind: 0.0,
            mission,
            stuck_since: None,
            longest_stuck: (0.0, 0.0),
        }
    }

    /// Takes the target and actual speed (km/h) after the step that ended at `t`.
    #[inline]
    pub fn observe(&mut self, t: f64, target: f64, v: f64) {
        let e = v - target;
        self.n += 1;
        self.sum_sq += e * e;
        self.max_abs = self.max_abs.max(e.abs());
        if v < self.min_speed.0 {
            self.min_speed = (v, t);
        }
        if -e > BEHIND_KMH {
            let since = *self.behind_since.get_or_insert(t);
            self.worst_behind = self.worst_behind.max(-e);
            if t - since > self.longest_behind.0 {
                self.longest_behind = (t - since, since, self.worst_behind);
            }
        } else if self.behind_since.is_some() {
            self.behind_since = None;
            self.worst_behind = 0.0;
        }
        if v < 1.0 && target > BEHIND_KMH {
            let since = *self.stuck_since.get_or_insert(t);
            if t - since > self.longest_stuck.0 {
                self.longest_stuck = (t - since, since);
            }
        } else {
            self.stuck_since = None;
        }
    }

    /// The verdict and the figures.
    pub fn finish(&self) -> Following {
        let rmse = if self.n > 0 {
            (self.sum_sq / self.n as f64).sqrt()
        } else {
            0.0
        };
        let min_speed = if self.n > 0 { self.min_speed.0 } else { 0.0 };
        let (longest, from, worst) = self.longest_behind;
        let (status, reason) = if min_speed < -ROLLBACK_KMH {
            (
                "rolled_back",
                format!(
                    "the vehicle rolled backwards (down to {:.1} km/h at t = {:.1} s): it could not hold the grade; fuel per distance is not the cycle's",
                    min_speed, self.min_speed.1
                ),
            )
        } else if self.longest_stuck.0 > STUCK_S {
            (
                "fell_behind",
                format!(
                    "the vehicle stood still for {:.1} s from t = {:.1} s while the cycle asked to move: it could not start (grade, grip or power)",
                    self.longest_stuck.0, self.longest_stuck.1
                ),
            )
        } else if longest > BEHIND_S && !self.mission {
            (
                "fell_behind",
                format!(
                    "the vehicle fell behind the cycle: more than {BEHIND_KMH} km/h below the target for {longest:.1} s from t = {from:.1} s (up to {worst:.1} km/h below); power- or grip-limited"
                ),
            )
        } else {
            ("followed", String::new())
        };
        Following {
            status,
            reason,
            rmse_kmh: rmse,
            max_error_kmh: self.max_abs,
            min_speed_kmh: min_speed,
            longest_behind_s: longest,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn monitor() -> (FollowMonitor, Bus, SignalId, SignalId) {
        let mut r = Registry::new();
        let t = r.register("Cycle_TargetSpeed_kmh", "test", "").unwrap();
        let v = r.register("Vehicle_Speed_kmh", "test", "").unwrap();
        let bus = Bus::new(&r);
        (FollowMonitor::connect(&r, false).unwrap(), bus, t, v)
    }

    /// A constant error gives that RMSE at any step count; a short dip is following, a long one
    /// falling behind, a negative speed rolling back.
    #[test]
    fn verdicts_and_figures() {
        let (mut m, mut bus, t, v) = monitor();
        for k in 0..1000 {
            bus.set(t, 50.0);
            bus.set(v, if k < 500 { 48.0 } else { 52.0 });
            m.sample(&bus, k as f64 * 0.01);
        }
        let f = m.finish();
        assert!((f.rmse_kmh - 2.0).abs() < 1e-12 && f.max_error_kmh == 2.0);
        assert_eq!(f.status, "followed");
        // 8 s at 10 km/h below: still following; 12 s: fell behind.
        for (secs, want) in [(8.0, "followed"), (12.0, "fell_behind")] {
            let (mut m, mut bus, t, v) = monitor();
            let steps = (secs * 100.0) as usize + 200;
            for k in 0..steps {
                bus.set(t, 50.0);
                bus.set(
                    v,
                    if k >= 100 && k < 100 + (secs * 100.0) as usize {
                        40.0
                    } else {
                        50.0
                    },
                );
                m.sample(&bus, k as f64 * 0.01);
            }
            let f = m.finish();
            assert_eq!(f.status, want, "{secs} s: {f:?}");
        }
        let (mut m, mut bus, t, v) = monitor();
        for (k, s) in [0.0, -0.5, -7.0, 0.0].iter().enumerate() {
            bus.set(t, 10.0);
            bus.set(v, *s);
            m.sample(&bus, k as f64);
        }
        let f = m.finish();
        assert_eq!(f.status, "rolled_back");
        assert!(f.reason.contains("-7.0 km/h at t = 2.0 s"), "{}", f.reason);
        // A hill start's small roll back is following; on a mission a long climb below the
        // target is too, standing still is not.
        let (mut m, mut bus, t, v) = monitor();
        bus.set(t, 10.0);
        bus.set(v, -2.0);
        m.sample(&bus, 1.0);
        assert_eq!(m.finish().status, "followed");
        let mut r = Registry::new();
        let (t, v) = (
            r.register("Cycle_TargetSpeed_kmh", "test", "").unwrap(),
            r.register("Vehicle_Speed_kmh", "test", "").unwrap(),
        );
        for (speed, want) in [(20.0, "followed"), (0.0, "fell_behind")] {
            let mut m = FollowMonitor::connect(&r, true).unwrap();
            let mut bus = Bus::new(&r);
            for k in 0..400 {
                bus.set(t, 40.0);
                bus.set(v, speed);
                m.sample(&bus, k as f64 * 0.1);
            }
            assert_eq!(m.finish().status, want, "{speed} km/h");
        }
    }
}
