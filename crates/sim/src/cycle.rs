//! Time-based drive cycles: target speed (and grade) over time.
//!
//! The schedule is read as linear between points (the usual reading of EPA/WVU schedules). The
//! scenario publishes, each step, the target speed `v_ref(t)` and the slope of the trace just
//! ahead, `a_ref = (v_ref(t + t_p) − v_ref(t))/t_p` with the preview time `t_p` (what a driver
//! sees coming), and the grade. A cursor makes each look-up O(1) as time advances.

use drivelab_core::CoreError;

/// Checks a schedule's axis (finite, strictly increasing) and speeds (finite, ≥ 0); shared by
/// time-based cycles and distance-based missions.
pub(crate) fn validate_schedule(
    name: &str,
    axis_name: &str,
    axis: &[f64],
    speed_mps: &[f64],
) -> Result<(), CoreError> {
    for i in 0..axis.len() {
        if !axis[i].is_finite() || (i > 0 && axis[i] <= axis[i - 1]) {
            return Err(CoreError::param(
                format!("{name}: {axis_name}[{i}]"),
                axis[i],
                "finite and strictly increasing",
            ));
        }
        if !(speed_mps.get(i).is_some_and(|v| v.is_finite() && *v >= 0.0)) {
            return Err(CoreError::param(
                format!("{name}: speed[{i}]"),
                speed_mps.get(i).copied().unwrap_or(f64::NAN),
                "a finite speed ≥ 0",
            ));
        }
    }
    Ok(())
}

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
        validate_schedule(&format!("cycle {name}"), "time", &time, &speed_mps)?;
        for i in 0..time.len() {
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

/// A monotone look-up position in a cycle, caching its current segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cursor {
    i: usize,
    /// Current segment `[t0, t1)` with its start values and slopes (empty when unset).
    seg: Segment,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    t0: f64,
    t1: f64,
    v0: f64,
    dv: f64,
    g0: f64,
    dg: f64,
}

impl Default for Cursor {
    fn default() -> Self {
        Self {
            i: 0,
            seg: Segment {
                t0: f64::INFINITY,
                t1: f64::NEG_INFINITY,
                v0: 0.0,
                dv: 0.0,
                g0: 0.0,
                dg: 0.0,
            },
        }
    }
}

impl Cursor {
    /// Speed and grade at `t` inside the cached segment, or `None`.
    #[inline(always)]
    fn cached(&self, t: f64) -> Option<(f64, f64)> {
        let s = &self.seg;
        if t >= s.t0 && t < s.t1 {
            let d = t - s.t0;
            Some((s.v0 + d * s.dv, s.g0 + d * s.dg))
        } else {
            None
        }
    }

    /// Looks the segment of `t` up and caches it (ends of the schedule hold their values).
    fn refill(&mut self, c: &DriveCycle, t: f64) -> (f64, f64) {
        self.seek(c, t);
        let i = self.i;
        let k = c.inv_dt[i];
        self.seg = Segment {
            t0: c.time[i],
            t1: c.time[i + 1],
            v0: c.speed[i],
            dv: (c.speed[i + 1] - c.speed[i]) * k,
            g0: c.grade_pct[i],
            dg: (c.grade_pct[i + 1] - c.grade_pct[i]) * k,
        };
        // Before the first point or after the last, hold the end values (the cache covers
        // only the segment's interior, so those times always come here).
        let f = ((t - c.time[i]) * k).clamp(0.0, 1.0);
        let v = c.speed[i] + f * (c.speed[i + 1] - c.speed[i]);
        let g = c.grade_pct[i] + f * (c.grade_pct[i + 1] - c.grade_pct[i]);
        (v, g)
    }

    /// Speed only at `t` (the driver's look-ahead), moving the cursor.
    #[inline]
    pub fn speed_at(&mut self, c: &DriveCycle, t: f64) -> f64 {
        self.at(c, t).0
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
        match self.cached(t) {
            Some(vg) => vg,
            None => self.refill(c, t),
        }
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
        assert_eq!(cur.at(&c, -5.0).0, 0.0);
    }

    /// The cached-segment path gives what a fresh look-up gives, forwards and backwards.
    #[test]
    fn cursor_cache_matches_fresh_lookups() {
        let c = DriveCycle::new(
            "c",
            vec![0.0, 1.0, 2.5, 4.0],
            vec![0.0, 3.0, 1.0, 1.0],
            vec![0.0, 2.0, -1.0, 0.0],
        )
        .unwrap();
        let mut cur = Cursor::default();
        let mut t = -1.0;
        while t < 5.0 {
            let mut fresh = Cursor::default();
            let (a, b) = (cur.at(&c, t), fresh.at(&c, t));
            assert!(
                (a.0 - b.0).abs() < 1e-12 && (a.1 - b.1).abs() < 1e-12,
                "t={t}: {a:?} vs {b:?}"
            );
            t += 0.01;
        }
        for &t in &[3.0, 0.5, 2.6, -0.5, 4.5, 1.2] {
            let mut fresh = Cursor::default();
            assert_eq!(cur.at(&c, t), fresh.at(&c, t));
        }
    }
}
