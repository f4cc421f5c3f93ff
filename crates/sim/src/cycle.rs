//! Time-based drive cycles: target speed (and grade) over time.
//!
//! The schedule is read as linear between points (the usual reading of EPA/WVU schedules). The
//! scenario publishes, each step, the target speed `v_ref(t)` and the slope of the trace just
//! ahead, `a_ref = (v_ref(t + t_p) − v_ref(t))/t_p` with the preview time `t_p` (what a driver
//! sees coming), and the grade. A cursor makes each look-up O(1) as time advances.

use drivelab_core::CoreError;

/// A validated time-based cycle in SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveCycle {
    pub name: String,
    time: Vec<f64>,
    speed: Vec<f64>,
    grade_pct: Vec<f64>,
    /// `1/(t_{i+1} − t_i)` per segment.
    inv_dt: Vec<f64>,
}

impl DriveCycle {
    /// Builds a cycle: at least two points, time strictly increasing, speeds ≥ 0 (m/s),
    /// grades finite (%). `grade_pct` may be empty (flat road).
    pub fn new(
        name: &str,
        time: Vec<f64>,
        speed_mps: Vec<f64>,
        grade_pct: Vec<f64>,
    ) -> Result<Self, CoreError> {
        let err = |field: String, value: String, expected: &str| {
            Err(CoreError::param(
                format!("cycle {name}: {field}"),
                value,
                expected,
            ))
        };
        if time.len() < 2 {
            return err("points".into(), time.len().to_string(), "at least 2 points");
        }
        if speed_mps.len() != time.len() || (!grade_pct.is_empty() && grade_pct.len() != time.len())
        {
            return err(
                "columns".into(),
                format!(
                    "{} times, {} speeds, {} grades",
                    time.len(),
                    speed_mps.len(),
                    grade_pct.len()
                ),
                "one value per time in each column",
            );
        }
        for i in 0..time.len() {
            if !time[i].is_finite() || (i > 0 && time[i] <= time[i - 1]) {
                return err(
                    format!("time[{i}]"),
                    time[i].to_string(),
                    "finite and strictly increasing",
                );
            }
            if !(speed_mps[i].is_finite() && speed_mps[i] >= 0.0) {
                return err(
                    format!("speed[{i}]"),
                    speed_mps[i].to_string(),
                    "a finite speed ≥ 0",
                );
            }
            if !grade_pct.is_empty() && !grade_pct[i].is_finite() {
                return err(
                    format!("grade[{i}]"),
                    grade_pct[i].to_string(),
                    "a finite grade in %",
                );
            }
        }
        let grade_pct = if grade_pct.is_empty() {
            vec![0.0; time.len()]
        } else {
            grade_pct
        };
        let inv_dt = time.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        Ok(Self {
            name: name.into(),
            time,
            speed: speed_mps,
            grade_pct,
            inv_dt,
        })
    }

    /// First time of the schedule, s.
    pub fn start_time(&self) -> f64 {
        self.time[0]
    }
    /// Last time of the schedule, s.
    pub fn end_time(&self) -> f64 {
        *self.time.last().unwrap_or(&0.0)
    }
    /// Duration, s.
    pub fn duration(&self) -> f64 {
        self.end_time() - self.start_time()
    }
    /// Distance of the schedule (trapezoidal integral), m.
    pub fn distance(&self) -> f64 {
        self.time
            .windows(2)
            .zip(self.speed.windows(2))
            .map(|(t, v)| 0.5 * (v[0] + v[1]) * (t[1] - t[0]))
            .sum()
    }
    /// Highest target speed, m/s.
    pub fn max_speed(&self) -> f64 {
        self.speed.iter().copied().fold(0.0, f64::max)
    }
    /// Number of points.
    pub fn len(&self) -> usize {
        self.time.len()
    }
    /// Never empty once built.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }
    /// The points as (time s, speed m/s, grade %).
    pub fn points(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        (0..self.time.len()).map(|i| (self.time[i], self.speed[i], self.grade_pct[i]))
    }
}

/// A monotone look-up position in a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Cursor {
    i: usize,
}

impl Cursor {
    /// Speed only at `t` (the driver's look-ahead), moving the cursor.
    #[inline]
    pub fn speed_at(&mut self, c: &DriveCycle, t: f64) -> f64 {
        self.seek(c, t);
        let f = ((t - c.time[self.i]) * c.inv_dt[self.i]).clamp(0.0, 1.0);
        c.speed[self.i] + f * (c.speed[self.i + 1] - c.speed[self.i])
    }

    #[inline]
    fn seek(&mut self, c: &DriveCycle, t: f64) {
        let n = c.time.len();
        while self.i + 2 < n && t >= c.time[self.i + 1] {
            self.i += 1;
        }
        while self.i > 0 && t < c.time[self.i] {
            self.i -= 1;
        }
    }

    /// Speed and grade at `t`, moving the cursor forwards (or back, if `t` went back).
    #[inline]
    pub fn at(&mut self, c: &DriveCycle, t: f64) -> (f64, f64) {
        self.seek(c, t);
        let f = ((t - c.time[self.i]) * c.inv_dt[self.i]).clamp(0.0, 1.0);
        let v = c.speed[self.i] + f * (c.speed[self.i + 1] - c.speed[self.i]);
        let g = c.grade_pct[self.i] + f * (c.grade_pct[self.i + 1] - c.grade_pct[self.i]);
        (v, g)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validates_and_interpolates() {
        assert!(DriveCycle::new("c", vec![0.0, 1.0, 1.0], vec![0.0; 3], vec![]).is_err());
        assert!(DriveCycle::new("c", vec![0.0, 1.0], vec![0.0, -1.0], vec![]).is_err());
        let c = DriveCycle::new("c", vec![0.0, 10.0, 20.0], vec![0.0, 10.0, 0.0], vec![]).unwrap();
        assert_eq!(c.distance(), 100.0);
        let mut cur = Cursor::default();
        assert_eq!(cur.at(&c, 5.0).0, 5.0);
        assert_eq!(cur.at(&c, 15.0).0, 5.0);
        assert_eq!(cur.at(&c, 2.0).0, 2.0);
        assert_eq!(cur.at(&c, 30.0).0, 0.0);
    }
}
