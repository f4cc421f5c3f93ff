//! `drivelab compare RUN…`: the summaries of runs side by side, one column per run.
//!
//! Rows are grouped (the run, fuel and CO₂, following the cycle, energy, shifts, then each
//! scenario's own section and the settings), with the unit read from the key's suffix
//! (`_kmh` → km/h, `energy_kwh.*` → kWh …). The table rounds to 4 significant digits and
//! gives each run's difference to the first in %; `--format csv` and `--format json` give the
//! full-precision values for other tools. What only describes how a run was computed — wall
//! time, run id, file sizes, the raw operating-point histogram, every shift one by one — is
//! left out unless `--all`.

use drivelab_core::trace::Trace;
use drivelab_report::{derived, round4};
use std::path::PathBuf;

use clap::ValueEnum;
use serde_json::Value;

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Aligned text: rounded values and the difference to the first run.
    Table,
    /// group,key,unit, then one column per run (full precision).
    Csv,
    /// {"runs": […], "rows": [{"group", "key", "unit", "values"}]}.
    Json,
}

/// How `--align` lines the runs up beside their summaries.
#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Align {
    /// Leg by leg between the stops all runs make at the same place.
    Stops,
    /// Shift by shift: where, when and at what speed each run makes each shift all make.
    Shifts,
}

/// Keys (dotted prefixes) that describe the computation, not the vehicle.
const NOISE: &[&str] = &[
    "wall_time_s",
    "realtime_factor",
    "run_id",
    "files",
    "operating_points",
    "shifts.per_shift",
    "sim_steps",
];

/// The group of a top-level key, in display order.
fn group(key: &str) -> (usize, String) {
    let head = key.split('.').next().unwrap_or(key);
    let named = |i: usize, s: &str| (i, s.to_string());
    match head {
        "vehicle" | "cycle" | "scenario" | "duration_s" | "step_s" | "distance_km"
        | "cycle_distance_km" | "distance_error_pct" | "average_speed_kmh" => named(0, "run"),
        _ if head.starts_with("fuel") || head.starts_with("co2") => named(1, "fuel and CO2"),
        "following" | "trace_rmse_kmh" | "trace_max_error_kmh" => named(2, "following"),
        "energy_kwh" | "energy_residual_pct" => named(3, "energy"),
        "shifts" | "gearshifts" | "gearshifts_per_100km" => named(4, "shifts"),
        "settings" => named(9, "settings"),
        _ if key.contains('.') => named(6, head),
        _ => named(5, "other"),
    }
}

/// The unit of a key, from its suffix (the report's reading of summary keys).
pub fn unit(key: &str) -> &'static str {
    drivelab_report::units::unit_of(key)
}

fn text(v: &Value) -> String {
    match v {
        Value::Null => "—".into(),
        Value::String(s) => s.clone(),
        Value::Number(n) => n.as_f64().map_or(n.to_string(), round4),
        other => other.to_string(),
    }
}

pub struct Row {
    pub group: String,
    pub key: String,
    pub unit: &'static str,
    pub values: Vec<Option<Value>>,
}

impl Row {
    /// A row of `group`, its unit from the key.
    fn new(group: &str, key: String, values: Vec<Option<Value>>) -> Self {
        Row {
            group: group.to_string(),
            unit: unit(&key),
            key,
            values,
        }
    }
}

/// The rows of the runs' summaries, grouped, in each group in the first run's order.
pub fn rows(summaries: &[Value], all: bool) -> Vec<Row> {
    let flat: Vec<Vec<(String, Value)>> = summaries
        .iter()
        .map(|s| drivelab_report::flatten(s, ""))
        .collect();
    let mut keys: Vec<String> = Vec::new();
    for f in &flat {
        for (k, _) in f {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
    }
    let noise = |k: &str| {
        NOISE
            .iter()
            .any(|n| k == *n || k.starts_with(&format!("{n}.")))
    };
    let mut rows: Vec<(usize, usize, Row)> = keys
        .into_iter()
        .enumerate()
        .filter(|(_, k)| all || !noise(k))
        .map(|(order, k)| {
            let (g, name) = group(&k);
            let values = flat
                .iter()
                .map(|f| f.iter().find(|(x, _)| *x == k).map(|(_, v)| v.clone()))
                .collect();
            (
                g,
                order,
                Row {
                    group: name,
                    unit: unit(&k),
                    key: k,
                    values,
                },
            )
        })
        .collect();
    rows.sort_by(|a, b| (a.0, &a.2.group, a.1).cmp(&(b.0, &b.2.group, b.1)));
    rows.into_iter().map(|(_, _, r)| r).collect()
}

/// Column titles: each run's folder name, with its parent where names repeat.
fn titles(runs: &[PathBuf]) -> Vec<String> {
    let name = |p: &PathBuf| {
        p.file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("run")
            .to_string()
    };
    runs.iter()
        .map(|r| {
            let n = name(r);
            if runs.iter().filter(|o| name(o) == n).count() > 1 {
                let parent = r
                    .parent()
                    .and_then(|p| p.file_name())
                    .and_then(|p| p.to_str())
                    .unwrap_or("");
                format!("{parent}/{n}")
            } else {
                n
            }
        })
        .collect()
}

/// The comparison of `runs` (folders with a summary.json) as `format` writes it.
/// `extra` rows (the legs of `--align stops`) come after the summaries' own.
pub fn render(
    runs: &[PathBuf],
    summaries: &[Value],
    extra: Vec<Row>,
    format: Format,
    all: bool,
) -> String {
    let mut rows = rows(summaries, all);
    rows.extend(extra);
    let titles = titles(runs);
    match format {
        Format::Json => {
            let rows: Vec<Value> = rows
                .iter()
                .map(|r| {
                    serde_json::json!({
                        "group": r.group, "key": r.key, "unit": r.unit,
                        "values": r.values.iter().map(|v| v.clone().unwrap_or(Value::Null)).collect::<Vec<_>>(),
                    })
                })
                .collect();
            let mut s = serde_json::to_string_pretty(&serde_json::json!({
                "runs": runs.iter().map(|r| r.display().to_string()).collect::<Vec<_>>(),
                "rows": rows,
            }))
            .unwrap_or_default();
            s.push('\n');
            s
        }
        Format::Csv => {
            let mut w = csv::Writer::from_writer(Vec::new());
            let mut head = vec!["group".to_string(), "key".into(), "unit".into()];
            head.extend(titles.iter().cloned());
            let _ = w.write_record(&head);
            for r in &rows {
                let mut rec = vec![r.group.clone(), r.key.clone(), r.unit.to_string()];
                rec.extend(r.values.iter().map(|v| match v {
                    None | Some(Value::Null) => String::new(),
                    Some(Value::String(s)) => s.clone(),
                    Some(other) => other.to_string(),
                }));
                let _ = w.write_record(&rec);
            }
            String::from_utf8(w.into_inner().unwrap_or_default()).unwrap_or_default()
        }
        Format::Table => {
            let cells: Vec<Vec<String>> = rows
                .iter()
                .map(|r| {
                    let base = r.values[0].as_ref().and_then(Value::as_f64);
                    r.values
                        .iter()
                        .enumerate()
                        .map(|(i, v)| {
                            let Some(v) = v else {
                                return "—".to_string();
                            };
                            let t = text(v);
                            match (i, base, v.as_f64()) {
                                (0, ..) | (_, None, _) | (_, _, None) => t,
                                (_, Some(b), Some(x)) if x == b => t,
                                (_, Some(b), Some(x)) if b != 0.0 => {
                                    format!("{t} ({:+.1} %)", 100.0 * (x - b) / b.abs())
                                }
                                (_, Some(b), Some(x)) => format!("{t} ({})", round4(x - b)),
                            }
                        })
                        .collect()
                })
                .collect();
            let kw = rows
                .iter()
                .map(|r| r.key.chars().count() + r.unit.chars().count() + 3)
                .max()
                .unwrap_or(0);
            let widths: Vec<usize> = (0..titles.len())
                .map(|i| {
                    cells
                        .iter()
                        .map(|c| c[i].chars().count())
                        .chain(std::iter::once(titles[i].chars().count()))
                        .max()
                        .unwrap_or(0)
                        .min(40)
                })
                .collect();
            let mut out = format!("{:kw$}", "");
            for (t, w) in titles.iter().zip(&widths) {
                out += &format!("  {t:>w$}");
            }
            out.push('\n');
            let mut last_group = String::new();
            for (r, c) in rows.iter().zip(&cells) {
                if r.group != last_group {
                    out += &format!("{}\n", r.group);
                    last_group = r.group.clone();
                }
                let label = if r.unit.is_empty() {
                    format!("  {}", r.key)
                } else {
                    format!("  {} [{}]", r.key, r.unit)
                };
                out += &format!("{label:kw$}");
                for (cell, w) in c.iter().zip(&widths) {
                    let cell: String = cell.chars().take(40).collect();
                    out += &format!("  {cell:>w$}");
                }
                out.push('\n');
            }
            out
        }
    }
}

/// Pairs (index in one run, index in the other) of the same event.
type Pairs = Vec<(usize, usize)>;
/// The first run's events every run has: (its index, the index in each other run).
type Common = Vec<(usize, Vec<usize>)>;

/// Each run's events (`find`: stops or shifts) and the events of the first run that every
/// run has, with their index in each other run. Each run's events are found once. A run
/// without the two `signals` they need is an error naming it.
fn events_of_all<E>(
    names: &[String],
    traces: &[Trace],
    align: &str,
    signals: [&str; 2],
    find: fn(&Trace) -> Option<Vec<E>>,
    pair: fn(&[E], &[E]) -> Pairs,
) -> Result<(Vec<Vec<E>>, Common), String> {
    let own = traces
        .iter()
        .enumerate()
        .map(|(i, t)| {
            find(t).ok_or_else(|| {
                format!(
                    "run `{}`: --align {align} needs the signals {} and {} in its timeseries (record them)",
                    names.get(i).map_or("?", String::as_str),
                    signals[0],
                    signals[1]
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let common = match own.split_first() {
        Some((base, others)) => derived::common_to_all(base, others, pair),
        None => Vec::new(),
    };
    Ok((own, common))
}

/// The legs between the stops every run makes at the same place (`--align stops`): each
/// leg's duration, distance and fuel in every run, so runs that drive a route at different
/// paces are compared stretch by stretch. `ends_at_m` is where each run made the stop that
/// ends the leg; a stop only some runs make ends no leg. Fails where a run has no speed or
/// distance trace.
pub fn leg_rows(names: &[String], traces: &[Trace]) -> Result<Vec<Row>, String> {
    if traces.is_empty() {
        return Ok(Vec::new());
    }
    let (own, common) = events_of_all(
        names,
        traces,
        "stops",
        [derived::SPEED, derived::DISTANCE],
        derived::stops,
        derived::match_stops,
    )?;
    let mut per_run = Vec::new();
    let mut ends = Vec::new();
    for (r, t) in traces.iter().enumerate() {
        let at: Vec<derived::Stop> = common
            .iter()
            .map(|(i, js)| {
                if r == 0 {
                    own[0][*i]
                } else {
                    own[r][js[r - 1]]
                }
            })
            .collect();
        let missing = || {
            format!(
                "run `{}`: no distance trace",
                names.get(r).map_or("?", String::as_str)
            )
        };
        per_run.push(derived::legs(t, &at).ok_or_else(missing)?);
        ends.push(at);
    }
    let group = "legs between the stops all runs make".to_string();
    let mut rows = Vec::new();
    let mut shown = 0;
    for k in 0..=common.len() {
        // A run that starts at rest begins with a leg of no length (to its first stop's
        // arrival at the start), one that ends at rest ends with one: left out.
        if per_run.iter().all(|l| l[k].duration_s <= 0.0) {
            continue;
        }
        shown += 1;
        let key = |what: &str| format!("leg_{shown:02}.{what}");
        let num = |x: f64| Some(serde_json::json!(x));
        let mut push =
            |k: String, values: Vec<Option<Value>>| rows.push(Row::new(&group, k, values));
        push(
            key("ends_at_m"),
            ends.iter()
                .map(|at| match at.get(k) {
                    Some(st) => num(st.at_m.round()),
                    None => Some(Value::String("end".into())),
                })
                .collect(),
        );
        push(
            key("duration_s"),
            per_run.iter().map(|l| num(l[k].duration_s)).collect(),
        );
        push(
            key("distance_m"),
            per_run.iter().map(|l| num(l[k].distance_m)).collect(),
        );
        push(
            key("fuel_g"),
            per_run.iter().map(|l| l[k].fuel_g.and_then(num)).collect(),
        );
    }
    Ok(rows)
}

/// `--align shifts`: for each shift all runs make (between the same gears, at about the same
/// place, in order; [`derived::common_shifts`]), its gears and where, when and at what speed
/// each run makes it. A run without gear or distance traces is an error naming it.
pub fn shift_rows(names: &[String], traces: &[Trace]) -> Result<Vec<Row>, String> {
    let (own, common) = events_of_all(
        names,
        traces,
        "shifts",
        [derived::GEAR, derived::DISTANCE],
        derived::shifts,
        derived::match_shifts,
    )?;
    let group = "the shifts all runs make".to_string();
    let mut rows = Vec::new();
    let num = |x: f64| Some(serde_json::json!(x));
    for (k, (i, js)) in common.iter().enumerate() {
        let at: Vec<&derived::Shift> = (0..traces.len())
            .map(|r| {
                if r == 0 {
                    &own[0][*i]
                } else {
                    &own[r][js[r - 1]]
                }
            })
            .collect();
        let key = |what: &str| format!("shift_{:02}.{what}", k + 1);
        let mut push =
            |k: String, values: Vec<Option<Value>>| rows.push(Row::new(&group, k, values));
        push(
            key("gears"),
            at.iter()
                .map(|s| Some(Value::String(format!("{}→{}", s.from, s.to))))
                .collect(),
        );
        push(key("at_m"), at.iter().map(|s| num(s.at_m)).collect());
        push(key("at_s"), at.iter().map(|s| num(s.at_s)).collect());
        push(
            key("speed_kmh"),
            at.iter()
                .zip(traces)
                .map(|(s, t)| {
                    let v = t.column(derived::SPEED)?;
                    let i = t.time.partition_point(|&x| x < s.at_s).min(v.len() - 1);
                    num(v[i])
                })
                .collect(),
        );
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelab_report::round4;

    #[test]
    fn rounds_to_four_significant_digits() {
        assert_eq!(round4(63.05781234), "63.06");
        assert_eq!(round4(0.0012346), "0.001235");
        assert_eq!(round4(1807.2155), "1807");
        assert_eq!(round4(2.5), "2.5");
        assert_eq!(round4(60.0), "60");
        assert_eq!(round4(3.2e-10), "3.200e-10");
    }

    #[test]
    fn units_come_from_the_keys() {
        assert_eq!(unit("fuel_l_per_100km"), "l/100 km");
        assert_eq!(unit("energy_kwh.aero"), "kWh");
        assert_eq!(unit("average_speed_kmh"), "km/h");
        assert_eq!(unit("shifts.max_jerk_mps3"), "m/s³");
        assert_eq!(unit("wot.t_0_80_s"), "s");
        assert_eq!(unit("gearshifts"), "");
    }

    /// Groups in order, noise left out, the difference to the first run in %.
    #[test]
    fn a_table_groups_rounds_and_gives_the_difference() {
        let a = serde_json::json!({"vehicle": "bus", "fuel_kg": 2.0, "wall_time_s": 0.2,
            "energy_kwh": {"aero": 1.0}, "operating_points": {"time_share_pct": [1, 2]}, "wot": {"t_0_80_s": 26.8}});
        let b = serde_json::json!({"vehicle": "bus", "fuel_kg": 2.5, "wall_time_s": 0.3,
            "energy_kwh": {"aero": 1.0}, "operating_points": {"time_share_pct": [1, 2]}, "wot": {"t_0_80_s": 30.0}});
        let runs = [PathBuf::from("x/a"), PathBuf::from("y/b")];
        let t = render(
            &runs,
            &[a.clone(), b.clone()],
            Vec::new(),
            Format::Table,
            false,
        );
        assert!(
            !t.contains("wall_time") && !t.contains("operating_points"),
            "{t}"
        );
        assert!(
            t.contains("fuel_kg [kg]") && t.contains("2.5 (+25.0 %)"),
            "{t}"
        );
        let run = t.find("\nrun").unwrap();
        let fuel = t.find("fuel and CO2").unwrap();
        let energy = t.find("\nenergy").unwrap();
        let wot = t.find("\nwot").unwrap();
        assert!(run < fuel && fuel < energy && energy < wot, "{t}");
        let csv = render(
            &runs,
            &[a.clone(), b.clone()],
            Vec::new(),
            Format::Csv,
            false,
        );
        assert!(csv.starts_with("group,key,unit,a,b\n"), "{csv}");
        assert!(csv.contains("fuel and CO2,fuel_kg,kg,2.0,2.5"), "{csv}");
        let j: Value =
            serde_json::from_str(&render(&runs, &[a, b], Vec::new(), Format::Json, true)).unwrap();
        assert!(j["rows"]
            .as_array()
            .unwrap()
            .iter()
            .any(|r| r["key"] == "wall_time_s"));
    }
}
