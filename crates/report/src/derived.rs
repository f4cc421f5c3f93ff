//! What the report derives from a trace: the altitude from the road grade, the cumulative
//! fuel, the time share of each gear, and runs aligned by the distance driven or by their
//! stops.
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
//! - **Aligned by stops** (events): a stop is a stretch below 0.5 km/h for at least 1 s.
//!   Two runs' stops are the same stop where they lie within 50 m of each other, matched in
//!   order (a stop only one run makes is skipped). The starts and each matched stop's
//!   arrival and departure are anchors `(t_a, t_b)`; between anchors time maps linearly,
//!   `t_b = t_b,k + (t − t_a,k)·(t_b,k+1 − t_b,k)/(t_a,k+1 − t_a,k)`, after the last one
//!   with slope 1. So each stretch between two stops is compared from end to end whatever
//!   the pace; `compare --align stops` gives each leg's duration, distance and fuel.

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

/// The vehicle speed signal, km/h.
pub const SPEED: &str = "Vehicle_Speed_kmh";
/// Below this speed, km/h, for at least [`STOP_MIN_S`], a vehicle is stopped.
pub const STOP_KMH: f64 = 0.5;
/// The shortest stop, s (a crawl through zero is no stop).
pub const STOP_MIN_S: f64 = 1.0;
/// Two runs' stops this close to each other, m, are the same stop.
pub const SAME_STOP_M: f64 = 50.0;

/// A stop of a run: when the vehicle arrived and departed (s) and where (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stop {
    pub arrive_s: f64,
    pub depart_s: f64,
    pub at_m: f64,
}

/// The run's stops, in order (None without speed and distance traces). A stop that lasts to
/// the run's end departs at its end.
pub fn stops(t: &Trace) -> Option<Vec<Stop>> {
    let (v, s) = (t.column(SPEED)?, t.column(DISTANCE)?);
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for i in 0..=v.len().min(t.time.len()) {
        let still = i < v.len() && i < t.time.len() && v[i].abs() < STOP_KMH;
        match (still, start) {
            (true, None) => start = Some(i),
            (false, Some(a)) => {
                let b = i - 1;
                if t.time[b] - t.time[a] >= STOP_MIN_S {
                    out.push(Stop {
                        arrive_s: t.time[a],
                        depart_s: t.time[b],
                        at_m: s[a],
                    });
                }
                start = None;
            }
            _ => {}
        }
    }
    Some(out)
}

/// The stops two runs make at the same place: pairs (index in `a`, index in `b`), in order,
/// each within [`SAME_STOP_M`]. A stop only one run makes (a driver's extra stop, a stop the
/// other rolled through) is left out.
pub fn match_stops(a: &[Stop], b: &[Stop]) -> Vec<(usize, usize)> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        let d = a[i].at_m - b[j].at_m;
        if d.abs() <= SAME_STOP_M {
            out.push((i, j));
            i += 1;
            j += 1;
        } else if d < 0.0 {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

/// The stops of `base` that every run of `others` makes too, each with its index in every
/// other run (None where a run has no speed or distance trace).
pub fn common_stops(base: &Trace, others: &[&Trace]) -> Option<Vec<(usize, Vec<usize>)>> {
    let sb = stops(base)?;
    let maps = others
        .iter()
        .map(|o| Some(match_stops(&sb, &stops(o)?)))
        .collect::<Option<Vec<_>>>()?;
    Some(
        (0..sb.len())
            .filter_map(|i| {
                let js = maps
                    .iter()
                    .map(|m| m.iter().find(|(a, _)| *a == i).map(|(_, j)| *j))
                    .collect::<Option<Vec<_>>>()?;
                Some((i, js))
            })
            .collect(),
    )
}

/// Time anchors (base run's time, other run's time): both starts, then the arrival and the
/// departure at each stop both make, strictly increasing in both.
pub fn stop_anchors(base: &Trace, run: &Trace) -> Option<Vec<(f64, f64)>> {
    let (sa, sb) = (stops(base)?, stops(run)?);
    let mut anchors = vec![(*base.time.first()?, *run.time.first()?)];
    for (i, j) in match_stops(&sa, &sb) {
        for p in [
            (sa[i].arrive_s, sb[j].arrive_s),
            (sa[i].depart_s, sb[j].depart_s),
        ] {
            let last = anchors[anchors.len() - 1];
            if p.0 > last.0 && p.1 > last.1 {
                anchors.push(p);
            }
        }
    }
    Some(anchors)
}

/// **Aligned by stops**: the other run's time at each base time of `grid`, linear between
/// the anchors ([`stop_anchors`]) and, after the last, the same time elapsed since it; None
/// before the other run's start or beyond its end (`run_end`).
pub fn times_at_base_times(anchors: &[(f64, f64)], run_end: f64, grid: &[f64]) -> Vec<Option<f64>> {
    let Some(&first) = anchors.first() else {
        return vec![None; grid.len()];
    };
    grid.iter()
        .map(|&t| {
            if t < first.0 {
                return None;
            }
            let k = anchors.partition_point(|a| a.0 <= t);
            let tr = match anchors.get(k) {
                Some(&b) => {
                    let a = anchors[k - 1];
                    a.1 + (t - a.0) * (b.1 - a.1) / (b.0 - a.0)
                }
                None => {
                    let a = anchors[k - 1];
                    a.1 + (t - a.0)
                }
            };
            (tr <= run_end).then_some(tr)
        })
        .collect()
}

/// A stretch between two stops (or from the start, or to the end) as one run drove it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Leg {
    pub duration_s: f64,
    pub distance_m: f64,
    /// None without a fuel rate.
    pub fuel_g: Option<f64>,
}

/// The run's legs between the given stops (its own, in order): start → first stop's arrival,
/// each departure → the next arrival, the last departure → the run's end.
pub fn legs(t: &Trace, at: &[Stop]) -> Option<Vec<Leg>> {
    let s = t.column(DISTANCE)?;
    let fuel = cumulative_fuel_kg(t);
    let value = |col: &[f64], x: f64| {
        let i = t.time.partition_point(|&ti| ti < x).min(col.len() - 1);
        if i == 0 || t.time[i] == x {
            return col[i];
        }
        let (t0, t1) = (t.time[i - 1], t.time[i]);
        col[i - 1] + (col[i] - col[i - 1]) * (x - t0) / (t1 - t0)
    };
    let (t_start, t_end) = (*t.time.first()?, *t.time.last()?);
    let mut bounds = vec![t_start];
    for st in at {
        bounds.push(st.arrive_s);
        bounds.push(st.depart_s);
    }
    bounds.push(t_end);
    Some(
        bounds
            .chunks_exact(2)
            .map(|w| Leg {
                duration_s: w[1] - w[0],
                distance_m: value(s, w[1]) - value(s, w[0]),
                fuel_g: fuel
                    .as_ref()
                    .map(|m| 1000.0 * (value(m, w[1]) - value(m, w[0]))),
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

    /// A run at 1 Hz: (speed km/h) per second; distance integrated from it.
    fn drive(speeds: &[f64]) -> Trace {
        let mut s = vec![0.0];
        for w in speeds.windows(2) {
            let last = s[s.len() - 1];
            s.push(last + 0.5 * (w[0] + w[1]) / 3.6);
        }
        let fuel = speeds.iter().map(|v| 0.5 + v / 10.0).collect();
        trace(
            (0..speeds.len()).map(|i| i as f64).collect(),
            vec![(SPEED, speeds.to_vec()), (DISTANCE, s), (FUEL_RATE, fuel)],
        )
    }

    /// Rest, `n` s at 36 km/h, rest for `dwell` s.
    fn leg(n: usize, dwell: usize) -> Vec<f64> {
        let mut v = vec![36.0; n];
        v.extend(vec![0.0; dwell]);
        v
    }

    #[test]
    fn stops_are_found_where_and_when_the_vehicle_rests() {
        // Rest 3 s, 10 s at 10 m/s (100 m), rest 5 s, 20 s on, rest to the end.
        let mut v = vec![0.0; 3];
        v.extend(leg(10, 5));
        v.extend(leg(20, 4));
        let st = stops(&drive(&v)).unwrap();
        assert_eq!(st.len(), 3, "{st:?}");
        assert_eq!((st[0].arrive_s, st[0].depart_s), (0.0, 2.0));
        assert_eq!((st[1].arrive_s, st[1].depart_s), (13.0, 17.0));
        // The ramp into and out of each stop is half a second at 36 km/h each way.
        assert!((st[1].at_m - 100.0).abs() < 1e-9, "{}", st[1].at_m);
        assert_eq!(st[2].depart_s, 41.0);
        // A touch of zero is no stop.
        let st = stops(&drive(&[36.0, 0.0, 36.0, 36.0])).unwrap();
        assert!(st.is_empty(), "{st:?}");
    }

    #[test]
    fn a_slower_run_with_an_extra_stop_is_aligned_at_the_stops_both_make() {
        // Base: 100 m, stop 5 s, 200 m, stop. Slow: same places at half the speed, and an
        // extra stop of its own half way along the second stretch.
        let mut a = vec![0.0; 2];
        a.extend(leg(10, 5));
        a.extend(leg(20, 5));
        let mut b = vec![0.0; 2];
        b.extend(vec![18.0; 20]);
        b.extend(vec![0.0; 8]);
        b.extend(vec![18.0; 20]);
        b.extend(vec![0.0; 3]);
        b.extend(vec![18.0; 20]);
        b.extend(vec![0.0; 5]);
        let (ta, tb) = (drive(&a), drive(&b));
        let (sa, sb) = (stops(&ta).unwrap(), stops(&tb).unwrap());
        assert_eq!((sa.len(), sb.len()), (3, 4));
        let m = match_stops(&sa, &sb);
        assert_eq!(m, vec![(0, 0), (1, 1), (2, 3)], "{sa:?} {sb:?}");
        let anchors = stop_anchors(&ta, &tb).unwrap();
        // Each anchor is a matched arrival or departure.
        for &(x, y) in &anchors[1..] {
            let base = sa.iter().any(|s| s.arrive_s == x || s.depart_s == x);
            let other = sb.iter().any(|s| s.arrive_s == y || s.depart_s == y);
            assert!(base && other, "({x}, {y})");
        }
        // Met at the second stop's arrival, half way between, and past the last anchor.
        let grid = [
            sa[1].arrive_s,
            0.5 * (sa[1].depart_s + sa[2].arrive_s),
            100.0,
        ];
        let end = *tb.time.last().unwrap();
        let t = times_at_base_times(&anchors, end, &grid);
        assert_eq!(t[0], Some(sb[1].arrive_s));
        let mid = 0.5 * (sb[1].depart_s + sb[3].arrive_s);
        assert!((t[1].unwrap() - mid).abs() < 1e-9, "{t:?}");
        assert_eq!(t[2], None, "beyond the slow run's end");
        // The same run against itself is the identity.
        let own = stop_anchors(&ta, &ta).unwrap();
        let grid: Vec<f64> = (0..40).map(|i| i as f64 + 0.25).collect();
        let t = times_at_base_times(&own, *ta.time.last().unwrap(), &grid);
        for (g, t) in grid.iter().zip(&t) {
            assert!((t.unwrap() - g).abs() < 1e-12);
        }
    }

    #[test]
    fn legs_add_up_to_the_run() {
        let mut v = vec![0.0; 2];
        v.extend(leg(10, 5));
        v.extend(leg(20, 5));
        let t = drive(&v);
        let st = stops(&t).unwrap();
        let l = legs(&t, &st).unwrap();
        assert_eq!(l.len(), st.len() + 1);
        let s = t.column(DISTANCE).unwrap();
        let dist: f64 = l.iter().map(|x| x.distance_m).sum();
        assert!((dist - s[s.len() - 1]).abs() < 1e-9);
        let moving: f64 = l.iter().map(|x| x.duration_s).sum();
        let resting: f64 = st.iter().map(|x| x.depart_s - x.arrive_s).sum();
        assert!((moving + resting - t.time[t.time.len() - 1]).abs() < 1e-12);
        let fuel: f64 = l.iter().map(|x| x.fuel_g.unwrap()).sum::<f64>()
            + st.iter()
                .map(|x| 0.5 * (x.depart_s - x.arrive_s) * 1.0)
                .sum::<f64>();
        let total = 1000.0 * cumulative_fuel_kg(&t).unwrap().last().unwrap();
        assert!((fuel - total).abs() < 1e-9, "{fuel} vs {total}");
        // The 100 m stretch is the second leg (the first is the rest at the start).
        assert!((l[1].distance_m - 100.0).abs() < 1e-9, "{l:?}");
    }
}
