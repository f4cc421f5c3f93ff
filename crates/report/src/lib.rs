//! # drivelab-report
//!
//! Self-contained HTML reports of one or more runs: the summary table (runs side by side with
//! deltas to the first), time charts (speed vs target, engine speed, gear, acceleration,
//! engine torque, clutch state, fuel rate; converter, shift phase and drive shaft where the
//! vehicle has them) with runs overlaid and every shift marked on the time axis (a line at its
//! start in the run's colour: solid up, dashed down), the BSFC map with its iso-lines and the
//! engine's operating points or a heat map of time or fuel per cell ([`engine_map`]), and the
//! energy audit as a waterfall ([`audit`]).
//!
//! **Key design decision:** the page is one file with everything inside — the data as JSON,
//! the uPlot charting library (MIT, `assets/`) for the time charts, and a few lines of canvas
//! drawing for the map and the audit — so it opens in any browser, offline, years later.
//! Rendering is a pure function of the runs; writing the file is `drivelab-io`'s job.

pub mod audit;
pub mod decimate;
pub mod derived;
pub mod engine_map;
pub mod units;

use drivelab_core::trace::Trace;
use drivelab_sim::VehicleParams;
use engine_map::BsfcGrid;
use serde_json::{json, Value};

const UPLOT_JS: &str = include_str!("../assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../assets/uPlot.min.css");
/// Most points per series in a chart (longer traces are decimated by stride).
pub const MAX_POINTS: usize = 4000;

/// One run as the report sees it.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Label (the run folder's name).
    pub name: String,
    /// Its `summary.json`.
    pub summary: Value,
    /// Its `timeseries.csv`.
    pub trace: Trace,
    /// The vehicle it drove (`vehicle.toml`), for the BSFC map.
    pub vehicle: Option<VehicleParams>,
}

/// The time charts: (title, signal, unit).
const CHARTS: &[(&str, &str, &str)] = &[
    ("Vehicle speed", "Vehicle_Speed_kmh", "km/h"),
    ("Engine speed", "Engine_Speed_rpm", "rpm"),
    ("Gear", "Gearbox_Gear_1", "-"),
    ("Vehicle acceleration", "Vehicle_Accel_mps2", "m/s²"),
    ("Engine torque", "Engine_Torque_Nm", "N·m"),
    (
        "Clutch state (0 open, 1 slipping, 2 locked)",
        "Clutch_State_1",
        "-",
    ),
    ("Fuel rate", "Engine_FuelRate_gps", "g/s"),
    (
        "Torque converter speed ratio (automatics)",
        "TorqueConverter_SpeedRatio_1",
        "-",
    ),
    (
        "Shift phase (automatics: 1 fill, 2 torque, 3 inertia, 4 release, 5 apply)",
        "Tcu_ShiftPhase_1",
        "-",
    ),
    ("Drive shaft torque", "DriveShaft_Torque_Nm", "N·m"),
    ("Road grade", "Road_Grade_pct", "%"),
    ("Battery state of charge (hybrids)", "Battery_Soc_pct", "%"),
    ("Machine torque (hybrids)", "Em_Torque_Nm", "N·m"),
    (
        "Engine firing (hybrids: start/stop)",
        "Engine_Running_bool",
        "-",
    ),
    (
        "Hybrid mode (0 electric, 1 starting, 2 syncing, 3 closing, 4 hybrid)",
        "Hcu_Mode_1",
        "-",
    ),
];

/// Energy audit categories (key in `energy_kwh`, label).
const AUDIT: &[(&str, &str)] = &[
    ("auxiliaries", "auxiliaries"),
    ("clutch", "clutch slip"),
    ("gearbox", "gearbox"),
    ("final_drive", "axle"),
    ("retarder", "retarder"),
    ("torque_converter", "torque converter"),
    ("shift_elements", "shift elements"),
    ("drive_shaft", "drive shaft"),
    ("brakes", "brakes"),
    ("aero", "aero"),
    ("rolling", "rolling"),
    ("grade", "grade"),
    ("kinetic_change", "kinetic change"),
    ("drive_shaft_twist", "drive shaft twist (stored)"),
    ("battery_losses", "battery losses"),
    ("machine_losses", "machine losses"),
    ("electric_auxiliaries", "electric auxiliaries"),
    ("engine_negative", "engine braking"),
    ("starter_losses", "starter losses"),
    ("residual", "residual"),
];

/// Longest list of records [`flatten`] spells out row by row.
pub const LIST_ROWS: usize = 8;

/// Flattens a JSON value into (dotted key, value) pairs (a list of more than [`LIST_ROWS`]
/// records becomes one row counting them).
pub fn flatten(v: &Value, prefix: &str) -> Vec<(String, Value)> {
    let key = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        Value::Object(m) => m.iter().flat_map(|(k, x)| flatten(x, &key(k))).collect(),
        Value::Array(xs) if xs.iter().all(Value::is_number) => vec![(
            prefix.to_string(),
            Value::String(
                xs.iter()
                    .map(|x| x.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            ),
        )],
        // A long list of records (every shift of a run) is one row in a table of metrics: the
        // records themselves are in summary.json (and on the charts).
        Value::Array(xs) if xs.len() > LIST_ROWS => vec![(
            prefix.to_string(),
            Value::String(format!("{} entries (in summary.json)", xs.len())),
        )],
        Value::Array(xs) => xs
            .iter()
            .enumerate()
            .flat_map(|(i, x)| flatten(x, &key(&i.to_string())))
            .collect(),
        other => vec![(prefix.to_string(), other.clone())],
    }
}

/// Linear interpolation of a trace column at `t` (None outside the trace).
fn sample(time: &[f64], y: &[f64], t: f64) -> Option<f64> {
    if time.is_empty() || t < time[0] || t > time[time.len() - 1] {
        return None;
    }
    let i = time.partition_point(|&x| x <= t).clamp(1, time.len() - 1);
    let f = (t - time[i - 1]) / (time[i] - time[i - 1]);
    Some(y[i - 1] + f * (y[i] - y[i - 1]))
}

/// Signals of several runs on one axis ([`derived::Axis`]): the axis's points and, per
/// signal, each run's values there (None where it has none).
#[derive(Debug, Clone, PartialEq)]
pub struct Aligned {
    /// s, or km on the distance axis.
    pub x: Vec<f64>,
    pub x_label: &'static str,
    /// `series[signal][run][point]`.
    pub series: Vec<Vec<Vec<Option<f64>>>>,
}

/// `signals` of every run on `axis`, at most `max_points` points: on the time axis a uniform
/// grid from the earliest start to the latest end; on the distance axis one from 0 to the
/// farthest distance; on the event axes the first run's samples (decimated), every other run
/// at its own time aligned at the events they share. A run without a signal, or without
/// what the axis needs, is an error (its index and the reason).
pub fn aligned(
    runs: &[&Trace],
    signals: &[&str],
    axis: derived::Axis,
    max_points: usize,
) -> Result<Aligned, (usize, String)> {
    use derived::Axis;
    let n = max_points.max(2);
    let uniform = |a: f64, b: f64| -> Vec<f64> {
        (0..n)
            .map(|k| a + (b - a) * k as f64 / (n - 1) as f64)
            .collect()
    };
    let span = |f: fn(&Trace) -> Option<f64>, pick: fn(f64, f64) -> f64, init: f64| {
        runs.iter().filter_map(|t| f(t)).fold(init, pick)
    };
    let grid = match axis {
        Axis::Time => uniform(
            span(|t| t.time.first().copied(), f64::min, f64::INFINITY),
            span(|t| t.time.last().copied(), f64::max, f64::NEG_INFINITY),
        ),
        Axis::Distance => uniform(
            0.0,
            span(
                |t| t.column(derived::DISTANCE)?.last().copied(),
                f64::max,
                0.0,
            ),
        ),
        Axis::Stops | Axis::Shifts => {
            let base = runs.first().map_or(&[][..], |t| &t.time[..]);
            let stride = base.len().div_ceil(n).max(1);
            base.iter().step_by(stride).copied().collect()
        }
    };
    let needs = match axis {
        Axis::Time => "",
        Axis::Distance => derived::DISTANCE,
        Axis::Stops => "Vehicle_Speed_kmh and Vehicle_Distance_m",
        Axis::Shifts => "Gearbox_Gear_1 and Vehicle_Distance_m",
    };
    let times = derived::run_times(axis, runs, &grid);
    let series = signals
        .iter()
        .map(|signal| {
            runs.iter()
                .zip(&times)
                .enumerate()
                .map(|(k, (t, at))| {
                    let col = t
                        .column(signal)
                        .ok_or_else(|| (k, format!("no signal {signal} in its trace")))?;
                    let at = at.as_ref().ok_or_else(|| {
                        (
                            k,
                            format!("the {} axis needs {needs} in its trace", axis.name()),
                        )
                    })?;
                    Ok(at
                        .iter()
                        .map(|x| x.and_then(|x| sample(&t.time, col, x)))
                        .collect())
                })
                .collect::<Result<Vec<Vec<Option<f64>>>, _>>()
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (x, x_label) = match axis {
        Axis::Time => (grid, "time s"),
        Axis::Distance => (grid.iter().map(|d| d / 1000.0).collect(), "distance km"),
        Axis::Stops => (grid, "time s (first run, aligned at stops)"),
        Axis::Shifts => (grid, "time s (first run, aligned at shifts)"),
    };
    Ok(Aligned { x, x_label, series })
}

/// Derived charts: (title, unit, how a run's column is made).
type Derive = fn(&Trace) -> Option<Vec<f64>>;
const DERIVED: &[(&str, &str, Derive)] = &[
    ("Altitude (from the road grade)", "m", derived::altitude_m),
    ("Cumulative fuel", "kg", derived::cumulative_fuel_kg),
];

/// A chart's columns: each run's own samples (on its own time), with a label and dash.
struct Lines<'a> {
    title: &'a str,
    unit: &'a str,
    lines: Vec<(String, std::borrow::Cow<'a, [f64]>, &'a Trace, bool)>,
}

fn chart_lines(runs: &[RunData]) -> Vec<Lines<'_>> {
    let mut out = Vec::new();
    for (title, signal, unit) in CHARTS {
        let mut lines = Vec::new();
        for r in runs {
            if let Some(col) = r.trace.column(signal) {
                lines.push((r.name.clone(), col.into(), &r.trace, false));
            }
            if *signal == "Vehicle_Speed_kmh" {
                if let Some(col) = r.trace.column("Cycle_TargetSpeed_kmh") {
                    lines.push((format!("{} target", r.name), col.into(), &r.trace, true));
                }
            }
        }
        out.push(Lines { title, unit, lines });
    }
    for (title, unit, derive) in DERIVED {
        let lines = runs
            .iter()
            .filter_map(|r| derive(&r.trace).map(|c| (r.name.clone(), c.into(), &r.trace, false)))
            .collect();
        out.push(Lines { title, unit, lines });
    }
    out.retain(|l| !l.lines.is_empty());
    out
}

/// Each chart on four common axes: the time grid of the longest run (decimated); a
/// distance grid (km) on which every run is sampled where it first reached each distance
/// ([`derived::times_at_distances`]; null where a run has no distance trace or ended before);
/// and twice the same time grid as the first run's clock, every other run sampled at its own
/// time aligned at the stops both make, or at the shifts both make
/// ([`derived::times_at_base_times`]).
fn charts(runs: &[RunData]) -> Value {
    let longest = runs
        .iter()
        .max_by(|a, b| a.trace.time.len().cmp(&b.trace.time.len()));
    let Some(base) = longest else {
        return json!([]);
    };
    let stride = base.trace.time.len().div_ceil(MAX_POINTS).max(1);
    let grid: Vec<f64> = base.trace.time.iter().step_by(stride).copied().collect();
    let far = runs
        .iter()
        .filter_map(|r| {
            r.trace
                .column(derived::DISTANCE)
                .and_then(|s| s.last().copied())
        })
        .fold(0.0, f64::max);
    let n_d = grid.len().clamp(2, MAX_POINTS);
    let dgrid: Vec<f64> = (0..n_d)
        .map(|k| far * k as f64 / (n_d - 1) as f64)
        .collect();
    let traces: Vec<&Trace> = runs.iter().map(|r| &r.trace).collect();
    let at_d = derived::run_times(derived::Axis::Distance, &traces, &dgrid);
    let at_e = derived::run_times(derived::Axis::Stops, &traces, &grid);
    let at_s = derived::run_times(derived::Axis::Shifts, &traces, &grid);
    let index_of = |tr: &Trace| runs.iter().position(|r| std::ptr::eq(&r.trace, tr));
    let at_of = |tr: &Trace| index_of(tr).and_then(|i| at_d[i].as_ref());
    let at_e_of = |tr: &Trace| index_of(tr).and_then(|i| at_e[i].as_ref());
    let at_s_of = |tr: &Trace| index_of(tr).and_then(|i| at_s[i].as_ref());
    let num = |v: Option<f64>| v.map_or(Value::Null, |v| json!(v));
    let out: Vec<Value> = chart_lines(runs)
        .into_iter()
        .map(|c| {
            let series: Vec<Value> = c
                .lines
                .iter()
                .map(|(label, col, tr, dash)| {
                    let ys: Vec<Value> =
                        grid.iter().map(|&t| num(sample(&tr.time, col, t))).collect();
                    // The run's values at its own times of an aligned axis (null without).
                    let at_times = |times: Option<&Vec<Option<f64>>>, len: usize| -> Vec<Value> {
                        match times {
                            Some(times) => times
                                .iter()
                                .map(|t| num(t.and_then(|t| sample(&tr.time, col, t))))
                                .collect(),
                            None => vec![Value::Null; len],
                        }
                    };
                    let yd = at_times(at_of(tr), dgrid.len());
                    // The first run is the clock of the event axes: its values there are its
                    // own (null: the page draws `data`), which halves a single run's page.
                    if index_of(tr) == Some(0) {
                        return json!({"label": label, "data": ys, "data_d": yd, "data_e": null, "data_s": null, "dash": dash});
                    }
                    let ye = at_times(at_e_of(tr), grid.len());
                    let ysh = at_times(at_s_of(tr), grid.len());
                    json!({"label": label, "data": ys, "data_d": yd, "data_e": ye, "data_s": ysh, "dash": dash})
                })
                .collect();
            json!({"title": c.title, "unit": c.unit, "x": grid, "xd": dgrid.iter().map(|d| d / 1000.0).collect::<Vec<_>>(), "series": series})
        })
        .collect();
    Value::Array(out)
}

/// Engine operating points of a run (decimated), where the engine delivers torque.
fn operating_points(r: &RunData) -> Value {
    let (Some(n), Some(t)) = (
        r.trace.column("Engine_Speed_rpm"),
        r.trace.column("Engine_Torque_Nm"),
    ) else {
        return json!([]);
    };
    let stride = n.len().div_ceil(MAX_POINTS).max(1);
    let pts: Vec<[f64; 2]> = n
        .iter()
        .zip(t)
        .step_by(stride)
        .filter(|(_, t)| **t > 0.0)
        .map(|(n, t)| [(n * 10.0).round() / 10.0, (t * 10.0).round() / 10.0])
        .collect();
    json!(pts)
}

/// The summary rows: every key of any run, each run's value (with the delta to the first run).
fn summary_rows(runs: &[RunData]) -> Value {
    let flat: Vec<Vec<(String, Value)>> = runs.iter().map(|r| flatten(&r.summary, "")).collect();
    let mut keys: Vec<String> = Vec::new();
    for f in &flat {
        for (k, _) in f {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    let rows: Vec<Value> = keys
        .iter()
        .map(|k| {
            let vals: Vec<Value> = flat
                .iter()
                .map(|f| {
                    f.iter()
                        .find(|(x, _)| x == k)
                        .map(|(_, v)| v.clone())
                        .unwrap_or(Value::Null)
                })
                .collect();
            json!({"key": k, "unit": units::unit_of(k), "values": vals})
        })
        .collect();
    Value::Array(rows)
}

/// Renders the report page.
pub fn render(runs: &[RunData]) -> String {
    let falls: Vec<Vec<audit::Step>> = runs
        .iter()
        .map(|r| audit::waterfall(&r.summary["energy_kwh"], AUDIT))
        .collect();
    let audit: Vec<Value> = runs
        .iter()
        .zip(&falls)
        .map(|(r, w)| json!({"run": r.name, "steps": audit::to_json(w)}))
        .collect();
    let grid = runs
        .iter()
        .find_map(|r| r.vehicle.as_ref().and_then(|p| BsfcGrid::of(p, 48, 36)));
    let payload = json!({
        "runs": runs.iter().map(|r| r.name.clone()).collect::<Vec<_>>(),
        "summary": summary_rows(runs),
        "charts": charts(runs),
        "bsfc": grid.as_ref().map(BsfcGrid::to_json),
        // Time and fuel per map cell, per run (on the first vehicle's map).
        "heat": runs.iter().map(|r| json!({"run": r.name, "cells": grid.as_ref().and_then(|g| g.residence(&r.trace)).map(|h| h.to_json())})).collect::<Vec<_>>(),
        "points": runs.iter().map(|r| json!({"run": r.name, "points": operating_points(r)})).collect::<Vec<_>>(),
        "audit": audit,
        "audit_rows": audit::rows(&falls, AUDIT),
        "shifts": runs.iter().map(|r| json!({"run": r.name, "shifts": shift_marks(&r.summary)})).collect::<Vec<_>>(),
        "gears": runs.iter().map(|r| json!({"run": r.name, "share_pct": derived::gear_share_pct(&r.trace)})).collect::<Vec<_>>(),
        // Missions are laid out by distance; cycles and scenarios by time.
        "axis": if !runs.is_empty() && runs.iter().all(|r| r.summary.get("mission").is_some()) { "distance" } else { "time" },
    });
    let data = payload.to_string().replace("</", "<\\/");
    let title = runs
        .iter()
        .map(|r| r.name.as_str())
        .collect::<Vec<_>>()
        .join(" vs ");
    PAGE.replace("{{TITLE}}", &html_escape(&title))
        .replace("{{UPLOT_CSS}}", UPLOT_CSS)
        .replace("{{UPLOT_JS}}", UPLOT_JS)
        .replace("{{DATA}}", &data)
}

/// Each shift of a run's summary as `[start_s, up]`, for the markers on the time axis.
fn shift_marks(summary: &Value) -> Value {
    summary["shifts"]["per_shift"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|s| json!([s["start_s"], s["up"]]))
                .collect::<Vec<_>>()
        })
        .map(Value::Array)
        .unwrap_or_else(|| json!([]))
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const PAGE: &str = include_str!("page.html");

/// `x` to 4 significant digits, without trailing zeros.
pub fn round4(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    if x.fract() == 0.0 && x.abs() < 1e9 {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor() as i32;
    if !(-3..9).contains(&mag) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - mag).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(name: &str, speeds: &[f64]) -> RunData {
        let n = speeds.len();
        RunData {
            name: name.into(),
            summary: json!({"fuel_kg": 1.0, "energy_kwh": {"engine_positive": 2.0, "aero": 1.0}, "wot": {"t_0_50_s": 10.0}}),
            trace: Trace {
                time: (0..n).map(|i| i as f64).collect(),
                names: vec![
                    "Vehicle_Speed_kmh".into(),
                    "Engine_Speed_rpm".into(),
                    "Engine_Torque_Nm".into(),
                ],
                columns: vec![speeds.to_vec(), vec![1000.0; n], vec![500.0; n]],
            },
            vehicle: None,
        }
    }

    #[test]
    fn page_embeds_library_data_and_every_run() {
        let html = render(&[run("a", &[0.0, 10.0, 20.0]), run("b", &[0.0, 5.0])]);
        assert!(html.contains("uPlot") && html.contains("\"runs\":[\"a\",\"b\"]"));
        assert!(html.contains("wot.t_0_50_s"));
        assert!(!html.contains("{{"), "all placeholders filled");
        // The shorter run is null beyond its end on the common grid.
        assert!(
            html.contains("[0.0,5.0,null]"),
            "overlay on the longest run's grid"
        );
    }

    #[test]
    fn a_slower_run_is_drawn_at_its_own_stop_on_the_stops_axis() {
        // Run a: 10 s at 36 km/h, 5 s at rest (its stop at 100 m), on. Run b: the same 100 m
        // at 18 km/h, so it arrives 10 s later; on the stops axis its speed is zero exactly
        // where run a's is.
        let with_distance = |mut r: RunData| {
            let v = r.trace.columns[0].clone();
            let mut s = vec![0.0];
            for w in v.windows(2) {
                let last = s[s.len() - 1];
                s.push(last + 0.5 * (w[0] + w[1]) / 3.6);
            }
            r.trace.names.push(derived::DISTANCE.into());
            r.trace.columns.push(s);
            r
        };
        let mut va = vec![0.0, 0.0];
        va.extend([36.0; 10]);
        va.extend([0.0; 5]);
        va.extend([36.0; 10]);
        let mut vb = vec![0.0, 0.0];
        vb.extend([18.0; 20]);
        vb.extend([0.0; 5]);
        vb.extend([18.0; 20]);
        let runs = [with_distance(run("a", &va)), with_distance(run("b", &vb))];
        let c = charts(&runs);
        let speed = &c[0];
        assert_eq!(speed["title"], "Vehicle speed");
        let x: Vec<f64> = speed["x"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let series = speed["series"].as_array().unwrap();
        let col = |i: usize, key: &str| -> Vec<Option<f64>> {
            series[i][key]
                .as_array()
                .unwrap()
                .iter()
                .map(Value::as_f64)
                .collect()
        };
        // The first run is the clock: on the stops axis it is drawn from its own data.
        assert!(series[0]["data_e"].is_null() && series[0]["data_s"].is_null());
        let (a, b_time, b_stops) = (col(0, "data"), col(1, "data"), col(1, "data_e"));
        // Run a's stop, 13–16 s on its clock: run b is at rest there on the stops axis,
        // not on the time axis (it is still driving then).
        for (k, &t) in x.iter().enumerate() {
            if (13.0..=16.0).contains(&t) {
                assert_eq!(a[k], Some(0.0), "t = {t}");
                assert_eq!(b_stops[k], Some(0.0), "t = {t}");
                assert_eq!(b_time[k], Some(18.0), "t = {t}");
            }
        }
    }

    #[test]
    fn a_slower_run_is_drawn_in_its_own_gear_on_the_shifts_axis() {
        // Run a at 36 km/h shifts 1→2 at 50 m (5 s) and 2→3 at 120 m (12 s); run b at
        // 18 km/h makes the same shifts at the same places, at 10 s and 24 s.
        let geared = |name: &str, v: f64, n: usize, at: [usize; 2]| {
            let mut r = run(name, &vec![v; n]);
            let gear = (0..n)
                .map(|i| 1.0 + f64::from(u8::from(i >= at[0]) + u8::from(i >= at[1])))
                .collect();
            r.trace.names.push(derived::GEAR.into());
            r.trace.columns.push(gear);
            r.trace.names.push(derived::DISTANCE.into());
            r.trace
                .columns
                .push((0..n).map(|i| i as f64 * v / 3.6).collect());
            r
        };
        let runs = [
            geared("a", 36.0, 20, [5, 12]),
            geared("b", 18.0, 40, [10, 24]),
        ];
        let c = charts(&runs);
        let gear = c
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["title"] == "Gear")
            .unwrap();
        let x = gear["x"].as_array().unwrap();
        let b = &gear["series"].as_array().unwrap()[1];
        for (k, t) in x.iter().enumerate() {
            let t = t.as_f64().unwrap();
            let (own, aligned) = (b["data"][k].as_f64(), b["data_s"][k].as_f64());
            let a_gear = 1.0 + f64::from(u8::from(t >= 5.0) + u8::from(t >= 12.0));
            // Past a's last shift b runs on at its own pace: it ends 15 s after it, at 27 s.
            let expect = (t <= 27.0).then_some(a_gear);
            assert_eq!(aligned, expect, "t = {t}: b in a's gear on the shifts axis");
            if (5.0..10.0).contains(&t) {
                assert_eq!(own, Some(1.0), "t = {t}: still in 1st on its own clock");
            }
        }
    }

    #[test]
    fn aligned_puts_every_run_on_one_axis_and_names_what_is_missing() {
        // a: 20 s at 36 km/h; b: 40 s at 18 km/h (the same 200 m).
        let with_s = |mut r: RunData, v: f64| {
            let n = r.trace.time.len();
            r.trace.names.push(derived::DISTANCE.into());
            r.trace
                .columns
                .push((0..n).map(|i| i as f64 * v / 3.6).collect());
            r
        };
        let (a, b) = (
            with_s(run("a", &[36.0; 21]), 36.0),
            with_s(run("b", &[18.0; 41]), 18.0),
        );
        let runs = [&a.trace, &b.trace];
        let speed = ["Vehicle_Speed_kmh"];
        let t = aligned(&runs, &speed, derived::Axis::Time, 5).unwrap();
        assert_eq!(t.x, vec![0.0, 10.0, 20.0, 30.0, 40.0], "both runs' span");
        assert_eq!(
            t.series[0][0],
            vec![Some(36.0), Some(36.0), Some(36.0), None, None]
        );
        assert_eq!(t.series[0][1], vec![Some(18.0); 5]);
        let two = ["Vehicle_Speed_kmh", "Engine_Speed_rpm"];
        let d = aligned(&runs, &two, derived::Axis::Distance, 3).unwrap();
        assert_eq!(d.x, vec![0.0, 0.1, 0.2], "km");
        assert_eq!(d.x_label, "distance km");
        assert_eq!(d.series.len(), 2);
        assert_eq!(d.series[1][1], vec![Some(1000.0); 3], "engine speed of b");
        assert!(d
            .series
            .iter()
            .flatten()
            .all(|s| s.iter().all(Option::is_some)));
        let e = aligned(&runs, &["Engine_Oops"], derived::Axis::Time, 5).unwrap_err();
        assert_eq!(e.0, 0);
        assert!(e.1.contains("Engine_Oops"), "{}", e.1);
        let e = aligned(&runs, &speed, derived::Axis::Shifts, 5).unwrap_err();
        assert!(e.1.contains("shifts axis needs Gearbox_Gear_1"), "{}", e.1);
        assert!("sideways".parse::<derived::Axis>().is_err());
    }

    #[test]
    fn flatten_names_nested_keys() {
        let f = flatten(&json!({"a": {"b": 1, "c": [1, 2]}, "d": [{"e": 3}]}), "");
        let keys: Vec<&str> = f.iter().map(|(k, _)| k.as_str()).collect();
        assert_eq!(keys, vec!["a.b", "a.c", "d.0.e"]);
        let many: Vec<_> = (0..20).map(|i| json!({"gear": i})).collect();
        let f = flatten(&json!({"shifts": {"count": 20, "per_shift": many}}), "");
        assert_eq!(f.len(), 2);
        assert_eq!(
            f[1],
            (
                "shifts.per_shift".to_string(),
                json!("20 entries (in summary.json)")
            )
        );
    }
}
