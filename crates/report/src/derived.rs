//! What the report derives from a trace: the altitude from the road grade, the cumulative
//! fuel, the time share of each gear, and runs aligned by the distance driven, by their
//! stops or by their gear shifts.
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
//! - **Aligned by shifts** (events): a shift is a change of the engaged gear
//!   (`Gearbox_Gear_1`, rounded; neutral in between is passed over), at the first sample in
//!   the new gear. Two runs' shifts are
//!   the same shift where they go between the same gears within 100 m of each other,
//!   matched in order (a shift only one run makes, a skipped gear, a hunt, is left out).
//!   The starts and each matched shift's time are the anchors, mapped as for stops; `compare
//!   --align shifts` gives where, when and at what speed each run makes each shift.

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

/// Events of two runs matched in order by place: pairs (index in `a`, index in `b`) of
/// events of the same kind (`same`) within `within_m` of each other. Where two events do not
/// match, the one further back is skipped.
fn match_in_order(
    a: &[f64],
    b: &[f64],
    within_m: f64,
    same: impl Fn(usize, usize) -> bool,
) -> Vec<(usize, usize)> {
    let (mut i, mut j, mut out) = (0, 0, Vec::new());
    while i < a.len() && j < b.len() {
        let d = a[i] - b[j];
        if d.abs() <= within_m && same(i, j) {
            out.push((i, j));
            i += 1;
            j += 1;
        } else if d <= 0.0 {
            i += 1;
        } else {
            j += 1;
        }
    }
    out
}

/// The stops two runs make at the same place: pairs (index in `a`, index in `b`), in order,
/// each within [`SAME_STOP_M`]. A stop only one run makes (a driver's extra stop, a stop the
/// other rolled through) is left out.
pub fn match_stops(a: &[Stop], b: &[Stop]) -> Vec<(usize, usize)> {
    let at = |x: &[Stop]| x.iter().map(|s| s.at_m).collect::<Vec<_>>();
    match_in_order(&at(a), &at(b), SAME_STOP_M, |_, _| true)
}

/// The events of the base run that every other run has too, each with its index in every
/// other run (`pair`: [`match_stops`], [`match_shifts`]).
pub fn common_to_all<E>(
    base: &[E],
    others: &[Vec<E>],
    pair: impl Fn(&[E], &[E]) -> Vec<(usize, usize)>,
) -> Vec<(usize, Vec<usize>)> {
    let maps: Vec<_> = others.iter().map(|o| pair(base, o)).collect();
    (0..base.len())
        .filter_map(|i| {
            let js = maps
                .iter()
                .map(|m| m.iter().find(|(a, _)| *a == i).map(|(_, j)| *j))
                .collect::<Option<Vec<_>>>()?;
            Some((i, js))
        })
        .collect()
}

/// The stops of `base` that every run of `others` makes too, each with its index in every
/// other run (None where a run has no speed or distance trace).
pub fn common_stops(base: &Trace, others: &[&Trace]) -> Option<Vec<(usize, Vec<usize>)>> {
    let sb = stops(base)?;
    let so = others
        .iter()
        .map(|o| stops(o))
        .collect::<Option<Vec<_>>>()?;
    Some(common_to_all(&sb, &so, match_stops))
}

/// Two runs' shifts between the same gears this close to each other, m, are the same shift.
pub const SAME_SHIFT_M: f64 = 100.0;

/// A gear shift of a run: when and where the new gear was first recorded, and the gears.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shift {
    pub at_s: f64,
    pub at_m: f64,
    pub from: i64,
    pub to: i64,
}

/// The run's gear shifts, in order (None without gear and distance traces): each change of
/// the engaged gear, at the first sample in the new one. Neutral (gear 0) is passed over, so
/// an AMT's 1 → 0 → 2 is one shift 1→2, and a stop in neutral between two stretches in 1st is
/// none.
pub fn shifts(t: &Trace) -> Option<Vec<Shift>> {
    let (g, s) = (t.column(GEAR)?, t.column(DISTANCE)?);
    let n = g.len().min(s.len()).min(t.time.len());
    let mut engaged: Option<i64> = None;
    let mut out = Vec::new();
    for i in 0..n {
        let gear = g[i].round() as i64;
        if gear == 0 {
            continue;
        }
        match engaged {
            Some(from) if from != gear => out.push(Shift {
                at_s: t.time[i],
                at_m: s[i],
                from,
                to: gear,
            }),
            _ => {}
        }
        engaged = Some(gear);
    }
    Some(out)
}

/// The shifts two runs make between the same gears at about the same place: pairs (index in
/// `a`, index in `b`), in order, each within [`SAME_SHIFT_M`].
pub fn match_shifts(a: &[Shift], b: &[Shift]) -> Vec<(usize, usize)> {
    let at = |x: &[Shift]| x.iter().map(|s| s.at_m).collect::<Vec<_>>();
    match_in_order(&at(a), &at(b), SAME_SHIFT_M, |i, j| {
        (a[i].from, a[i].to) == (b[j].from, b[j].to)
    })
}

/// The shifts of `base` that every run of `others` makes too, each with its index in every
/// other run (None where a run has no gear or distance trace).
pub fn common_shifts(base: &Trace, others: &[&Trace]) -> Option<Vec<(usize, Vec<usize>)>> {
    let sb = shifts(base)?;
    let so = others
        .iter()
        .map(|o| shifts(o))
        .collect::<Option<Vec<_>>>()?;
    Some(common_to_all(&sb, &so, match_shifts))
}

/// Adds an anchor if it is strictly later than the last in both runs.
fn push_anchor(anchors: &mut Vec<(f64, f64)>, p: (f64, f64)) {
    let last = anchors[anchors.len() - 1];
    if p.0 > last.0 && p.1 > last.1 {
        anchors.push(p);
    }
}

/// Time anchors aligned by shifts: both starts, then the time of each shift both make.
pub fn shift_anchors(base: &Trace, run: &Trace) -> Option<Vec<(f64, f64)>> {
    let (sa, sb) = (shifts(base)?, shifts(run)?);
    let mut anchors = vec![(*base.time.first()?, *run.time.first()?)];
    for (i, j) in match_shifts(&sa, &sb) {
        push_anchor(&mut anchors, (sa[i].at_s, sb[j].at_s));
    }
    Some(anchors)
}

/// Time anchors (base run's time, other run's time): both starts, then the arrival and the
/// departure at each stop both make, strictly increasing in both.
pub fn stop_anchors(base: &Trace, run: &Trace) -> Option<Vec<(f64, f64)>> {
    let (sa, sb) = (stops(base)?, stops(run)?);
    let mut anchors = vec![(*base.time.first()?, *run.time.first()?)];
    for (i, j) in match_stops(&sa, &sb) {
        push_anchor(&mut anchors, (sa[i].arrive_s, sb[j].arrive_s));
        push_anchor(&mut anchors, (sa[i].depart_s, sb[j].depart_s));
    }
    Some(anchors)
}

/// **Aligned by events**: the other run's time at each base time of `grid`, linear between
/// the anchors ([`stop_anchors`], [`shift_anchors`]) and, after the last, the same time elapsed since it; None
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

/// An axis runs are drawn on together.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    /// Each run's own clock.
    Time,
    /// The distance driven.
    Distance,
    /// The first run's clock, the others aligned at the stops they share.
    Stops,
    /// The first run's clock, the others aligned at the shifts they share.
    Shifts,
}

impl Axis {
    /// The axis as the user names it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Time => "time",
            Self::Distance => "distance",
            Self::Stops => "stops",
            Self::Shifts => "shifts",
        }
    }
}

impl std::str::FromStr for Axis {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Ok(match s {
            "time" => Self::Time,
            "distance" => Self::Distance,
            "stops" => Self::Stops,
            "shifts" => Self::Shifts,
            _ => {
                return Err(format!(
                    "axis \"{s}\": expected time, distance, stops or shifts"
                ))
            }
        })
    }
}

/// Each run's own time at each point of `grid` on `axis` (s, or m on the distance axis; the
/// first run is the base of the event axes). None for a run without the signals the axis
/// needs; None at a point where the run has no such time.
pub fn run_times(axis: Axis, runs: &[&Trace], grid: &[f64]) -> Vec<Option<Vec<Option<f64>>>> {
    runs.iter()
        .map(|r| {
            let end = r.time.last().copied()?;
            let mapped = |anchors: Option<Vec<(f64, f64)>>| {
                anchors.map(|a| times_at_base_times(&a, end, grid))
            };
            match axis {
                Axis::Time => Some(grid.iter().map(|&t| Some(t)).collect()),
                Axis::Distance => times_at_distances(r, grid),
                Axis::Stops => mapped(stop_anchors(runs.first()?, r)),
                Axis::Shifts => mapped(shift_anchors(runs.first()?, r)),
            }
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

    /// A run at 1 Hz at 10 m/s, in the gears given per second.
    fn geared(gears: &[f64]) -> Trace {
        let n = gears.len();
        trace(
            (0..n).map(|i| i as f64).collect(),
            vec![
                (GEAR, gears.to_vec()),
                (DISTANCE, (0..n).map(|i| 10.0 * i as f64).collect()),
                (SPEED, vec![36.0; n]),
            ],
        )
    }

    #[test]
    fn shifts_are_changes_of_the_engaged_gear_at_its_first_sample() {
        // Neutral first (no shift into the first gear), an AMT's 1 → 0 → 2, 2 → 3, 3 → 2,
        // then a stop in neutral and on in 2nd (no shift).
        let sh = shifts(&geared(&[0.0, 1.0, 1.0, 0.0, 2.0, 3.0, 2.0, 0.0, 0.0, 2.0])).unwrap();
        assert_eq!(
            sh,
            vec![
                Shift {
                    at_s: 4.0,
                    at_m: 40.0,
                    from: 1,
                    to: 2
                },
                Shift {
                    at_s: 5.0,
                    at_m: 50.0,
                    from: 2,
                    to: 3
                },
                Shift {
                    at_s: 6.0,
                    at_m: 60.0,
                    from: 3,
                    to: 2
                },
            ]
        );
        assert!(shifts(&drive(&[0.0, 1.0])).is_none(), "no gear trace");
    }

    #[test]
    fn shifts_match_by_gears_and_place_and_map_the_time_between_them() {
        // a: 1→2 at 20 m, 2→3 at 60 m, 3→4 at 150 m (1 s each 10 m).
        let mut ga = vec![1.0; 2];
        ga.extend(vec![2.0; 4]);
        ga.extend(vec![3.0; 9]);
        ga.extend(vec![4.0; 10]);
        let a = geared(&ga);
        // b: half the pace (5 m/s); 1→2 at 30 m, a 2→4 skip at 70 m that a does not make, 4→3
        // at 100 m, 3→4 at 180 m (more than 100 m from a's 2→3, within it of a's 3→4).
        let mut gb = vec![1.0; 6];
        gb.extend(vec![2.0; 8]);
        gb.extend(vec![4.0; 6]);
        gb.extend(vec![3.0; 16]);
        gb.extend(vec![4.0; 10]);
        let n = gb.len();
        let b = trace(
            (0..n).map(|i| i as f64).collect(),
            vec![
                (GEAR, gb),
                (DISTANCE, (0..n).map(|i| 5.0 * i as f64).collect()),
            ],
        );
        let (sa, sb) = (shifts(&a).unwrap(), shifts(&b).unwrap());
        assert_eq!(sb.len(), 4);
        // 1→2 (20 m vs 30 m) and 3→4 (150 m vs 180 m) match; b's 2→4 and 4→3 and a's 2→3
        // do not.
        assert_eq!(match_shifts(&sa, &sb), vec![(0, 0), (2, 3)]);
        let anchors = shift_anchors(&a, &b).unwrap();
        assert_eq!(anchors, vec![(0.0, 0.0), (2.0, 6.0), (15.0, 36.0)]);
        let tb = times_at_base_times(&anchors, 45.0, &[2.0, 8.5, 15.0, 20.0, 30.0]);
        assert_eq!(
            tb,
            vec![Some(6.0), Some(21.0), Some(36.0), Some(41.0), None]
        );
        // Against itself every shift matches, and the mapping is the identity.
        let own = shift_anchors(&a, &a).unwrap();
        assert_eq!(own.len(), 1 + sa.len());
        let grid: Vec<f64> = (0..25).map(f64::from).collect();
        let back = times_at_base_times(&own, 24.0, &grid);
        assert!(grid.iter().zip(&back).all(|(t, u)| Some(*t) == *u));
        // The shifts both make, with the index in the other run.
        assert_eq!(
            common_shifts(&a, &[&b]).unwrap(),
            vec![(0, vec![0]), (2, vec![3])]
        );
    }
}
