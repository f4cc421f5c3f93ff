//! `drivelab run`'s work without the printing: prepare, run, write the files, and keep the
//! run's row in the workspace's catalog; the catalog's headline metrics of a summary.

use std::path::PathBuf;

use drivelab_analysis::Summary;
use drivelab_io::{results, vehicle_settings};

use crate::evaluate::{finish_run, prepare};
use crate::request::{run_settings, with_scenario_file};
use crate::scenario_run::{Cancelled, Headline};
use crate::{run_row, RunRequest, Watch};

/// A finished `run`: where its files are and what it found.
pub struct Executed {
    pub out: PathBuf,
    pub json: serde_json::Value,
    pub summary: Summary,
    pub outcome: Option<Headline>,
    pub mission: bool,
    pub signals: usize,
    pub hz: f64,
    /// The recorded trace (what `timeseries.csv` holds).
    pub trace: drivelab_core::trace::Trace,
}

/// Where a run comes from, for the catalog: the CLI or the Python package (its folder is `--out` or
/// `<workspace>/<vehicle>-<label>`) or the UI (`<workspace>/runs/<id>-<vehicle>-<label>`).
#[derive(Clone, Copy, PartialEq, Eq)]
pub enum Source {
    Cli,
    Ui,
}

/// A headline figure: its key in the scenario's section, label and unit.
pub type Figure = (&'static str, &'static str, &'static str);

/// Each scenario's own headline figures, by section.
const SCENARIO_HEADLINES: &[(&str, &[Figure])] = &[
    (
        "wot",
        &[
            ("t_0_50_s", "0–50", "s"),
            ("t_0_80_s", "0–80", "s"),
            ("t_30_80_s", "30–80", "s"),
            ("top_speed_kmh", "top", "km/h"),
        ],
    ),
    (
        "cruise",
        &[
            ("fuel_l_per_100km", "steady", "l/100 km"),
            ("gear", "gear", ""),
            ("engine_rpm", "", "rpm"),
        ],
    ),
    (
        "coastdown",
        &[
            ("f0_n", "F0", "N"),
            ("f2_n_per_mps2", "F2", "N/(m/s)²"),
            ("implied_cda_m2", "CdA", "m²"),
        ],
    ),
    (
        "startability",
        &[("max_start_grade_pct", "start on", "% grade")],
    ),
    (
        "stall",
        &[
            ("engine_rpm", "stall", "rpm"),
            ("turbine_torque_nm", "turbine", "N·m"),
        ],
    ),
];

/// The catalog's headline metrics of a summary. A drive cycle or mission lists fuel per
/// distance and how closely it followed; a scenario its own figures (`headline`, also as
/// text), and fuel per distance only where it means something (cruise: the steady value,
/// not the run-up).
pub fn headline(json: &serde_json::Value) -> serde_json::Value {
    let mut m = serde_json::Map::new();
    let scenario = json["scenario"].as_str().unwrap_or("drive-cycle");
    let cycle_run = scenario == "drive-cycle";
    let keys: &[&str] = if cycle_run {
        &[
            "duration_s",
            "distance_km",
            "average_speed_kmh",
            "fuel_kg",
            "fuel_l_per_100km",
            "co2_g_per_km",
            "trace_rmse_kmh",
            "gearshifts",
            "energy_residual_pct",
            "soc_delta_pct",
            "engine_starts",
        ]
    } else {
        &[
            "duration_s",
            "distance_km",
            "fuel_kg",
            "energy_residual_pct",
        ]
    };
    for k in keys {
        if let Some(v) = json.get(*k) {
            m.insert((*k).into(), v.clone());
        }
    }
    if cycle_run {
        if let Some(f) = json.get("following") {
            m.insert("following".into(), f["status"].clone());
            if f["status"] != "followed" {
                m.insert("following_reason".into(), f["reason"].clone());
            }
        }
    } else {
        let mut text = Vec::new();
        let mut own = serde_json::Map::new();
        for (section, figures) in SCENARIO_HEADLINES {
            for (key, label, unit) in *figures {
                let Some(v) = json.get(*section).and_then(|s| s.get(*key)) else {
                    continue;
                };
                own.insert(format!("{section}.{key}"), v.clone());
                if let Some(x) = v.as_f64() {
                    let t = format!("{label} {} {unit}", drivelab_report::round4(x));
                    text.push(t.trim().to_string());
                }
            }
        }
        if let Some(g) = json
            .get("gradeability")
            .and_then(|g| g.get("max_grade_pct_by_gear"))
        {
            if let Some(first) = g
                .as_array()
                .and_then(|a| a.first())
                .and_then(|x| x.as_f64())
            {
                own.insert("gradeability.max_grade_pct_1st".into(), first.into());
                text.insert(
                    0,
                    format!("1st gear {} % grade", drivelab_report::round4(first)),
                );
            }
        }
        if scenario == "cruise" {
            if let Some(v) = own.get("cruise.fuel_l_per_100km") {
                m.insert("fuel_l_per_100km".into(), v.clone());
            }
        }
        m.insert("scenario".into(), scenario.into());
        m.insert("headline".into(), serde_json::Value::Object(own));
        m.insert("headline_text".into(), text.join(", ").into());
    }
    serde_json::Value::Object(m)
}

/// `drivelab run`'s work without the printing, registered in the workspace's catalog
/// (`running` → `done` / `failed` / `cancelled`). `catalog_id` is the row of a run the caller
/// registered already (the UI, before it answers the request).
pub fn execute(
    a: &RunRequest,
    source: Source,
    catalog_id: Option<i64>,
    watch: Watch,
) -> Result<Executed, Box<dyn std::error::Error>> {
    let a = &with_scenario_file(a)?;
    let prepared = prepare(a);
    let label = if a.scenario != "drive-cycle" {
        a.scenario.clone()
    } else {
        std::path::Path::new(a.mission.as_deref().unwrap_or(&a.cycle))
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("cycle")
            .to_string()
    };
    let vehicle_name = prepared
        .as_ref()
        .map(|(p, _, _)| p.name.clone())
        .unwrap_or_else(|_| a.vehicle.clone());
    // What `--set` and `--payload-kg` changed tells variants of one vehicle apart: in the
    // catalog's listing and in the default folder.
    let variant = prepared
        .as_ref()
        .map(|(_, _, ch)| vehicle_settings::label(ch))
        .unwrap_or_default();
    let (listed, folder) = if variant.is_empty() {
        (
            vehicle_name.clone(),
            format!(
                "{}-{}",
                results::folder_name(&vehicle_name),
                results::folder_name(&label)
            ),
        )
    } else {
        (
            format!("{vehicle_name} ({variant})"),
            format!(
                "{}-{}-{}",
                results::folder_name(&vehicle_name),
                results::folder_name(&label),
                results::folder_name(&variant_folder(&variant))
            ),
        )
    };
    let settings = run_settings(a);
    let dir = if prepared.is_ok() {
        a.out.clone().unwrap_or_else(|| a.workspace.join(&folder))
    } else {
        PathBuf::new()
    };
    let new_run = drivelab_io::catalog::NewRun {
        source: if source == Source::Ui { "ui" } else { "cli" },
        vehicle: &listed,
        scenario: &a.scenario,
        cycle: if a.scenario == "drive-cycle" {
            &label
        } else {
            ""
        },
        settings: &settings,
        // A run that cannot start (a bad vehicle, `--set` or flag) writes no folder: it is
        // listed without one and replaces no earlier run's row.
        dir: &dir,
    };
    let finish = |out: &std::path::Path| {
        prepared
            .and_then(|(params, cfg, changes)| finish_run(a, &params, &cfg, &changes, out, watch))
    };
    let (row, result) = match (catalog_id, &a.out, source) {
        (Some(id), _, _) => {
            let row = run_row::RunRow::existing(&a.workspace, id);
            let out = match &a.out {
                Some(o) => o.clone(),
                None if source == Source::Cli => a.workspace.join(&folder),
                None => a
                    .workspace
                    .join("runs")
                    .join(format!("{}-{folder}", row.id().unwrap_or_default())),
            };
            if !dir.as_os_str().is_empty() {
                row.set_dir(&out);
            }
            (row, finish(&out))
        }
        (None, Some(_), _) | (None, None, Source::Cli) => {
            // The folder does not depend on the row: the catalog registers the run (open,
            // mark interrupted runs, insert: a few fsyncs) on a second thread while the run
            // goes on.
            let out = a.out.clone().unwrap_or_else(|| a.workspace.join(&folder));
            std::thread::scope(|scope| {
                let row = scope.spawn(|| run_row::RunRow::start(&a.workspace, &new_run));
                let result = finish(&out);
                let row = row.join().unwrap_or_else(|_| run_row::RunRow::none());
                (row, result)
            })
        }
        (None, None, Source::Ui) => {
            let row = run_row::RunRow::start(&a.workspace, &new_run);
            let out = a
                .workspace
                .join("runs")
                .join(format!("{}-{folder}", row.id().unwrap_or_default()));
            if !dir.as_os_str().is_empty() {
                row.set_dir(&out);
            }
            (row, finish(&out))
        }
    };
    match &result {
        Ok(e) => row.done(&headline(&e.json)),
        Err(e) if e.is::<Cancelled>() => row.cancelled(),
        Err(e) => row.failed(&e.to_string()),
    }
    result
}

/// A variant's label as a folder-name part: short labels as they are, long ones cut and
/// told apart by a hash of the whole label (FNV-1a: stable across builds and platforms).
pub fn variant_folder(label: &str) -> String {
    if label.chars().count() <= 48 {
        return label.to_string();
    }
    let hash = label.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    let head: String = label.chars().take(40).collect();
    format!("{head}-{:08x}", hash as u32)
}
