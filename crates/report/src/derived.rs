//! What the report derives from a trace: the altitude from the road grade, the cumulative
//! fuel, the time share of each gear, and runs aligned by the distance driven.
//!
//! # Equations
//! - Altitude: `z(s) = Σ (grade_i / 100) · Δs_i` over the distance driven (`Vehicle_Distance_m`),
//!   the grade held over each recorded interval (tan θ ≈ sin θ: within 0.5 % of the climb up to
//!   10 % grade), starting at 0 m.
//! - Cumulative fuel: `m(t) = ∫ ṁ dt` by the trapezoid rule over the recorded fuel rate
//!   (`Engine_FuelRate_gps`, g/s), in kg.
//! - Gear share: the time between two samples counts for the gear of the first.
//! - **Aligned by distance**: a run's signal at distance `d` is its value when it first
//!   reached `d` (the time found by linear interpolation of its distance trace), so a heavier
//!   bus that falls behind on a mission is compared with the lighter one at the same place,
//!   not the same second. Beyond a run's last distance the value is missing (null).

use drivelab_core::trace::Trace;

/// The distance signal, m.
pub const DISTANCE: &str = "Vehicle_Distance_m";
/// The road grade signal, %.
pub const GRADE: &str = "Road_Grade_pct";
/// The fuel rate signal, g/s.
pub const FUEL_RATE: &str = "Engine_FuelRate_gps";
/// The engaged gear.
pub const GEAR: &str = "Gearbox_Gear_1";

/// Altitude over the run, m (None without distance and grade).
pub fn altitude_m(t: &Trace) -> Option<Vec<f64>> {
    let (s, g) = (t.column(DISTANCE)?, t.column(GRADE)?);
    let mut z = Vec::with_capacity(s.len());
    let mut acc = 0.0;
    for i in 0..s.len() {
        if i > 0 {
            acc += g[i - 1] / 100.0 * (s[i] - s[i - 1]);
        }
        z.push(acc);
    }
    Some(z)
}

/// Fuel used since the start, kg (None without a fuel rate).
pub fn cumulative_fuel_kg(t: &Trace) -> Option<Vec<f64>> {
    let f = t.column(FUEL_RATE)?;
    let mut m = Vec::with_capacity(f.len());
    let mut acc = 0.0;
    for i in 0..f.len() {
        if i > 0 {
            acc += 0.5 * (f[i] + f[i - 1]) * (t.time[i] - t.time[i - 1]) / 1000.0;
        }
        m.push(acc);
    }
    Some(m)
}

/// Each gear engaged and its share of the run's time, %, in gear order.
pub fn gear_share_pct(t: &Trace) -> Vec<(i64, f64)> {
    let Some(g) = t.column(GEAR) else {
        return Vec::new();
    };
    let total = match (t.time.first(), t.time.last()) {
        (Some(a), Some(b)) if b > a => b - a,
        _ => return Vec::new(),
    };
    let mut share: Vec<(i64, f64)> = Vec::new();
    for i in 1..t.time.len() {
        let gear = g[i - 1].round() as i64;
        let dt = t.time[i] - t.time[i - 1];
        match share.iter_mut().find(|(k, _)| *k == gear) {
            Some((_, s)) => *s += dt,
            None => share.push((gear, dt)),
        }
    }
    share.sort_by_key(|(k, _)| *k);
    share
        .into_iter()
        .map(|(k, s)| (k, 100.0 * s / total))
        .collect()
}

/// The time at which a run first reached each distance of `grid` (None beyond its end).
pub fn times_at_distances(t: &Trace, grid: &[f64]) -> Option<Vec<Option<f64>>> {
    let s = t.column(DISTANCE)?;
    let end = *s.last()?;
    Some(
        grid.iter()
            .map(|&d| {
                if d > end || t.time.is_empty() {
                    return None;
                }
                // First sample at or beyond d; distance never decreases by more than rounding.
                let i = s.partition_point(|&x| x < d);
                if i == 0 {
                    return Some(t.time[0]);
                }
                let (s0, s1) = (s[i - 1], s[i]);
                let f = if s1 > s0 { (d - s0) / (s1 - s0) } else { 0.0 };
                Some(t.time[i - 1] + f * (t.time[i] - t.time[i - 1]))
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trace(time: Vec<f64>, cols: Vec<(&str, Vec<f64>)>) -> Trace {
        Trace {
            time,
            names: cols.iter().map(|(n, _)| n.to_string()).collect(),
            columns: cols.into_iter().map(|(_, c)| c).collect(),
        }
    }

    #[test]
    fn a_steady_climb_gains_grade_times_distance() {
        let s: Vec<f64> = (0..=100).map(|i| i as f64 * 10.0).collect();
        let t = trace(
            (0..=100).map(f64::from).collect(),
            vec![(DISTANCE, s), (GRADE, vec![2.0; 101])],
        );
        let z = altitude_m(&t).unwrap();
        assert!((z[100] - 20.0).abs() < 1e-9);
    }

    #[test]
    fn fuel_is_the_rates_integral() {
        let t = trace(
            vec![0.0, 10.0, 20.0],
            vec![(FUEL_RATE, vec![1.0, 3.0, 3.0])],
        );
        let m = cumulative_fuel_kg(&t).unwrap();
        assert_eq!(m, vec![0.0, 0.02, 0.05]);
    }

    #[test]
    fn gear_shares_add_up_to_the_whole_run() {
        let t = trace(
            vec![0.0, 1.0, 3.0, 6.0, 10.0],
            vec![(GEAR, vec![0.0, 1.0, 2.0, 1.0, 1.0])],
        );
        let s = gear_share_pct(&t);
        assert_eq!(s, vec![(0, 10.0), (1, 60.0), (2, 30.0)]);
        let total: f64 = s.iter().map(|(_, p)| p).sum();
        assert!((total - 100.0).abs() < 1e-12);
    }

    #[test]
    fn a_slower_run_aligned_by_distance_is_met_at_the_same_place() {
        // Run b drives the same 100 m at half the speed: by distance, each is met where it is.
        let a = trace(
            (0..=10).map(f64::from).collect(),
            vec![(DISTANCE, (0..=10).map(|i| i as f64 * 10.0).collect())],
        );
        let b = trace(
            (0..=20).map(f64::from).collect(),
            vec![(DISTANCE, (0..=20).map(|i| i as f64 * 5.0).collect())],
        );
        let grid = [0.0, 25.0, 50.0, 100.0, 120.0];
        let ta = times_at_distances(&a, &grid).unwrap();
        let tb = times_at_distances(&b, &grid).unwrap();
        assert_eq!(ta, vec![Some(0.0), Some(2.5), Some(5.0), Some(10.0), None]);
        assert_eq!(tb, vec![Some(0.0), Some(5.0), Some(10.0), Some(20.0), None]);
    }

    #[test]
    fn standing_still_is_met_when_it_arrives() {
        let t = trace(
            vec![0.0, 1.0, 2.0, 3.0, 4.0],
            vec![(DISTANCE, vec![0.0, 10.0, 10.0, 10.0, 20.0])],
        );
        let at = times_at_distances(&t, &[10.0, 15.0]).unwrap();
        assert_eq!(at, vec![Some(1.0), Some(3.5)]);
    }
}
