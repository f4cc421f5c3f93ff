//! Distance-based missions (VECTO mission profiles): target speed, grade and stops over
//! distance, driven with acceleration and deceleration limits and braking anticipation.
//!
//! # Reading a mission (as VECTO reads it)
//! Row `i` holds target speed `v_i` and grade `g_i` from `s_i` up to `s_{i+1}` (step-wise). A
//! row with `stop_s > 0` (and `v = 0`) is a standstill of that many seconds at `s_i`; after the
//! stop the next row's speed applies.
//!
//! # The reference speed a driver follows
//! Each step the scenario publishes a reference speed `v_ref` for the speed-tracking driver:
//! * it rises no faster than the acceleration limit `a_max(v)` (VECTO's truck `.vacc`);
//! * it never exceeds the current row's target;
//! * it anticipates every lower target and every stop ahead with the deceleration limit
//!   `d(v)`: `v_ref ≤ √(v_env,j² + 2·d·(s_j − s))`, where the **braking envelope**
//!   `v_env,j = min(v_j, √(v_env,j+1² + 2·d(v_env,j+1)·(s_{j+1} − s_j)))` is computed once,
//!   backwards over the whole mission (0 at stop rows). So each step is O(1), however far the
//!   next stop is.
//!
//! The reference is a driver's view of the road: it is updated at the driver's rate (every
//! [`Simulation`](crate::simulation) target period, 10 ms), the grade every step
//! ([`MissionState::grade`]). Per row, `v_env,j²` and `2·d(v_env,j)` are tabulated once.
//!
//! A stop is served when the vehicle stands (below 0.1 m/s) within 3 m of it or past it; the
//! reference is then held at 0 for `stop_s`, and the envelope of that stop is released. The
//! mission ends when the vehicle passes the last row with every stop served; a time limit
//! (twice the time at target speed plus the stops, plus 5 minutes) ends a vehicle that cannot.

use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_core::CoreError;

/// A validated distance-based mission in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Mission {
    pub name: String,
    distance: Vec<f64>,
    speed: Vec<f64>,
    grade_pct: Vec<f64>,
    stop_s: Vec<f64>,
}

/// Driver acceleration and deceleration limits over speed (VECTO `.vacc`).
#[derive(Debug, Clone, PartialEq)]
pub struct AccelLimits {
    /// Largest acceleration over speed (m/s → m/s²).
    pub accel: Table1D,
    /// Largest deceleration over speed, as a positive number (m/s → m/s²).
    pub decel: Table1D,
}

/// The rows (speed km/h, acceleration m/s², deceleration m/s²) of VECTO's declaration
/// `Truck.vacc`, for tests and benchmarks that run without the file reader; `drivelab-io` reads
/// the embedded file itself, and its tests check that both agree.
pub const VECTO_TRUCK_VACC_ROWS: [(f64, f64, f64); 5] = [
    (0.0, 1.0, -1.0),
    (25.0, 1.0, -1.0),
    (50.0, 0.642857143, -1.0),
    (60.0, 0.5, -0.5),
    (120.0, 0.5, -0.5),
];

impl AccelLimits {
    /// Builds limits from rows of (speed km/h, acceleration m/s², deceleration m/s² ≤ 0).
    pub fn from_rows(what: &str, rows: &[(f64, f64, f64)]) -> Result<Self, CoreError> {
        let v: Vec<f64> = rows.iter().map(|r| r.0 / 3.6).collect();
        for (i, r) in rows.iter().enumerate() {
            if !(r.1 > 0.0 && r.2 < 0.0) {
                return Err(CoreError::param(
                    format!("{what} row {}", i + 1),
                    format!("acc {} dec {}", r.1, r.2),
                    "an acceleration > 0 and a deceleration < 0 m/s²",
                ));
            }
        }
        let accel = Table1D::named(
            what,
            "speed",
            v.clone(),
            "acc",
            rows.iter().map(|r| r.1).collect(),
            Extrapolation::Clamp,
        )?;
        let decel = Table1D::named(
            what,
            "speed",
            v,
            "dec",
            rows.iter().map(|r| -r.2).collect(),
            Extrapolation::Clamp,
        )?;
        Ok(Self { accel, decel })
    }

    /// The limits a vehicle's driver plans with: its own table (`driver.accel_limits`), or
    /// `default` where it has none.
    pub fn of_driver(
        driver: &drivelab_controls::driver::DriverParams,
        default: Self,
    ) -> Result<Self, CoreError> {
        match &driver.accel_limits {
            Some(rows) => Self::from_rows("driver.accel_limits", rows),
            None => Ok(default),
        }
    }
}

impl Mission {
    /// Builds a mission; distances strictly increasing, speeds ≥ 0 (m/s), stop times ≥ 0 s.
    pub fn new(
        name: &str,
        distance_m: Vec<f64>,
        speed_mps: Vec<f64>,
        grade_pct: Vec<f64>,
        stop_s: Vec<f64>,
    ) -> Result<Self, CoreError> {
        let n = distance_m.len();
        let err = |f: String, v: String, e: &str| {
            Err(CoreError::param(format!("mission {name}: {f}"), v, e))
        };
        if n < 2 {
            return err("rows".into(), n.to_string(), "at least 2 rows");
        }
        if speed_mps.len() != n || grade_pct.len() != n || stop_s.len() != n {
            return err(
                "columns".into(),
                "unequal".into(),
                "one value per row in each column",
            );
        }
        crate::cycle::validate_schedule(
            &format!("mission {name}"),
            "distance",
            &distance_m,
            &speed_mps,
        )?;
        for i in 0..n {
            if !grade_pct[i].is_finite() || grade_pct[i].abs() > 50.0 {
                return err(
                    format!("grade[{i}]"),
                    grade_pct[i].to_string(),
                    "a grade within ±50 %",
                );
            }
            if !(stop_s[i].is_finite() && stop_s[i] >= 0.0) {
                return err(
                    format!("stop[{i}]"),
                    stop_s[i].to_string(),
                    "a stop time ≥ 0 s",
                );
            }
        }
        Ok(Self {
            name: name.into(),
            distance: distance_m,
            speed: speed_mps,
            grade_pct,
            stop_s,
        })
    }

    /// Length of the mission, m.
    pub fn length(&self) -> f64 {
        self.distance[self.distance.len() - 1] - self.distance[0]
    }

    /// The target points: (distance m, speed m/s).
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + '_ {
        self.distance
            .iter()
            .copied()
            .zip(self.speed.iter().copied())
    }

    /// Number of stops.
    pub fn stops(&self) -> usize {
        self.stop_s.iter().filter(|s| **s > 0.0).count()
    }

    /// Time at target speed plus the stops, s (a lower bound of the driving time).
    pub fn nominal_time(&self) -> f64 {
        let mut t: f64 = self.stop_s.iter().sum();
        for i in 0..self.distance.len() - 1 {
            let v = self.row_speed(i).max(1.0);
            t += (self.distance[i + 1] - self.distance[i]) / v;
        }
        t
    }

    /// Target speed while in row `i` (a stop row drives on at the next row's speed).
    fn row_speed(&self, i: usize) -> f64 {
        if self.stop_s[i] > 0.0 {
            self.speed.get(i + 1).copied().unwrap_or(0.0)
        } else {
            self.speed[i]
        }
    }
}

/// The moving state of a mission being driven.
#[derive(Debug, Clone, PartialEq)]
pub struct MissionState {
    mission: Mission,
    limits: AccelLimits,
    /// Braking envelope per row (0 at stops).
    envelope: Vec<f64>,
    /// Per row: `(v_env², 2·d(v_env))`.
    reach_terms: Vec<(f64, f64)>,
    row: usize,
    /// Rows before this one are stops already served (or not stops).
    next_stop: Option<usize>,
    dwell_left: f64,
    v_ref: f64,
    done: bool,
    stops_served: usize,
}

impl MissionState {
    /// Prepares a mission for driving from its first row.
    pub fn new(mission: Mission, limits: AccelLimits) -> Self {
        let n = mission.distance.len();
        let mut env = vec![0.0; n];
        env[n - 1] = if mission.stop_s[n - 1] > 0.0 {
            0.0
        } else {
            mission.speed[n - 1]
        };
        for j in (0..n - 1).rev() {
            let own = if mission.stop_s[j] > 0.0 {
                0.0
            } else {
                mission.speed[j]
            };
            let d = limits.decel.eval(env[j + 1]);
            let reach = (env[j + 1] * env[j + 1]
                + 2.0 * d * (mission.distance[j + 1] - mission.distance[j]))
                .sqrt();
            env[j] = own.min(reach);
        }
        let next_stop = (0..n).find(|&i| mission.stop_s[i] > 0.0);
        let reach_terms = env
            .iter()
            .map(|&e| (e * e, 2.0 * limits.decel.eval(e)))
            .collect();
        Self {
            mission,
            limits,
            envelope: env,
            reach_terms,
            row: 0,
            next_stop,
            dwell_left: 0.0,
            v_ref: 0.0,
            done: false,
            stops_served: 0,
        }
    }

    /// The mission.
    pub fn mission(&self) -> &Mission {
        &self.mission
    }
    /// Whether the mission has been completed.
    pub fn done(&self) -> bool {
        self.done
    }
    /// Stops served so far.
    pub fn stops_served(&self) -> usize {
        self.stops_served
    }

    /// The road grade at distance `s` from the start, %, advancing the row (cheap: for every
    /// model step between reference updates).
    #[inline]
    pub fn grade(&mut self, s: f64) -> f64 {
        let m = &self.mission;
        let s = s + m.distance[0];
        let n = m.distance.len();
        while self.row + 1 < n && s >= m.distance[self.row + 1] {
            self.row += 1;
        }
        m.grade_pct[self.row]
    }

    /// Advances the reference over a step `h` for a vehicle at distance `s` (from the start)
    /// moving at `v`; returns (reference speed, reference acceleration, grade %).
    #[inline]
    pub fn step(&mut self, s: f64, v: f64, h: f64) -> (f64, f64, f64) {
        let m = &self.mission;
        let s = s + m.distance[0];
        let n = m.distance.len();
        while self.row + 1 < n && s >= m.distance[self.row + 1] {
            self.row += 1;
        }
        let grade = m.grade_pct[self.row];
        let old = self.v_ref;
        // Stops: dwell when standing at (or past) the next one.
        if let Some(k) = self.next_stop {
            let ds = m.distance[k] - s;
            if self.dwell_left > 0.0 {
                self.dwell_left -= h;
                if self.dwell_left <= 0.0 {
                    self.dwell_left = 0.0;
                    self.stops_served += 1;
                    self.next_stop = (k + 1..n).find(|&i| m.stop_s[i] > 0.0);
                }
                self.v_ref = 0.0;
                return (0.0, (0.0 - old) / h, grade);
            }
            if v < 0.1 && ds < 3.0 && self.v_ref <= 0.5 {
                self.dwell_left = m.stop_s[k];
                self.v_ref = 0.0;
                return (0.0, (0.0 - old) / h, grade);
            }
        }
        // The next constraint: the row after this one, or after the stop just served.
        let mut cap = m.row_speed(self.row);
        let j = self.row + 1;
        if let Some(k) = self.next_stop {
            if k <= self.row {
                // Passed a stop that still has to be served: stop here.
                cap = 0.0;
            }
        }
        if j < n {
            let ds = (m.distance[j] - s).max(0.0);
            let (e2, two_d) = self.reach_terms[j];
            let reach = (e2 + two_d * ds).sqrt();
            // A stop row just ahead that is already served no longer constrains.
            let served = self.next_stop.is_none_or(|k| k > j) && m.stop_s[j] > 0.0;
            if !served {
                cap = cap.min(reach);
            }
        } else if self.next_stop.is_none() {
            self.done = true;
        }
        let rise = old + self.limits.accel.eval(old) * h;
        self.v_ref = rise.min(cap).max(0.0);
        (self.v_ref, (self.v_ref - old) / h, grade)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> AccelLimits {
        AccelLimits::from_rows("Truck.vacc", &VECTO_TRUCK_VACC_ROWS).unwrap()
    }

    fn m() -> Mission {
        Mission::new(
            "t",
            vec![0.0, 100.0, 400.0, 401.0, 600.0],
            vec![10.0, 20.0, 0.0, 10.0, 10.0],
            vec![0.0; 5],
            vec![0.0, 0.0, 5.0, 0.0, 0.0],
        )
        .unwrap()
    }

    #[test]
    fn envelope_brakes_to_the_stop_and_respects_limits() {
        let st = MissionState::new(m(), limits());
        // Row targets where nothing lower follows closely; 0 at the stop.
        assert_eq!(st.envelope, vec![10.0, 20.0, 0.0, 10.0, 10.0]);
        // Approaching the stop at 400 m with 1 m/s²: at 300 m the reference is capped at √200.
        let mut st = MissionState::new(m(), limits());
        st.v_ref = 20.0;
        st.row = 1;
        let (vr, _, _) = st.step(300.0, 20.0, 1e-3);
        assert!((vr - 200.0f64.sqrt()).abs() < 1e-9, "{vr}");
        assert!(Mission::new(
            "bad",
            vec![0.0, 0.0],
            vec![1.0, 1.0],
            vec![0.0; 2],
            vec![0.0; 2]
        )
        .is_err());
    }

    /// A point mass following the reference exactly drives the mission: speeds stay within
    /// the targets and limits, the stop is served for its time, and the mission completes.
    #[test]
    fn an_ideal_follower_completes_the_mission() {
        let mut st = MissionState::new(m(), limits());
        let (mut s, mut v, h) = (0.0, 0.0, 0.01);
        let mut t = 0.0;
        let mut stood = 0.0;
        while !st.done() && t < 400.0 {
            let (vr, _, _) = st.step(s, v, h);
            assert!(vr <= 20.0 + 1e-9);
            assert!(vr - v <= 1.0 * h + 1e-9, "acceleration limit");
            v = vr;
            s += v * h;
            if v == 0.0 && s > 300.0 {
                stood += h;
            }
            t += h;
        }
        assert!(st.done(), "mission not completed by t = {t}");
        assert_eq!(st.stops_served(), 1);
        assert!(stood >= 5.0 - 0.02, "stood {stood} s at the 5 s stop");
        assert!(s >= 600.0);
    }
}
