//! The routes of `drivelab serve`: the page and its assets, and the JSON API (documented in
//! `openapi.json`, served at `/api/openapi.json`; a test checks every route is in it).
//!
//! Every refused request is a 4xx with `{"error": "...", "field": "..."}`: malformed JSON
//! (400, with serde's line and column), an unknown vehicle, run or cycle (404), a value out
//! of range or of the wrong type (422, naming the field), a name or path that would leave the
//! workspace (400), a vehicle name taken (409). Handlers never panic on input; the server
//! keeps serving.

use std::path::{Component, Path, PathBuf};
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

use axum::body::Bytes;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path as UrlPath, Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Deserialize;
use serde_json::{json, Value};

use super::vehicles::{self, Refusal};
use super::{live, AppState};

type S = State<Arc<AppState>>;

const INDEX: &str = include_str!("assets/index.html");
const APP_JS: &str = include_str!("assets/app.js");
const APP_CSS: &str = include_str!("assets/app.css");
const UPLOT_JS: &str = include_str!("../../../report/assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../../../report/assets/uPlot.min.css");
pub const OPENAPI: &str = include_str!("assets/openapi.json");

/// Every route, as (method, path) — the OpenAPI document must list each (a test checks).
#[cfg(test)]
pub const ROUTES: &[(&str, &str)] = &[
    ("get", "/api/openapi.json"),
    ("get", "/api/vehicles"),
    ("post", "/api/vehicles"),
    ("get", "/api/vehicles/{name}"),
    ("post", "/api/vehicles/{name}/validate"),
    ("get", "/api/cycles"),
    ("get", "/api/cycles/{name}"),
    ("get", "/api/scenarios"),
    ("get", "/api/runs"),
    ("post", "/api/runs"),
    ("get", "/api/runs/{id}"),
    ("delete", "/api/runs/{id}"),
    ("post", "/api/runs/{id}/cancel"),
    ("get", "/api/runs/{id}/live"),
    ("get", "/api/runs/{id}/trace"),
    ("get", "/api/runs/{id}/files/{file}"),
    ("get", "/api/runs/{id}/report.html"),
    ("get", "/api/compare"),
    ("get", "/api/compare/report.html"),
    ("get", "/api/compare/aligned"),
    ("get", "/api/files/{*path}"),
];

pub fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { page(INDEX, "text/html; charset=utf-8") }),
        )
        .route("/assets/{file}", get(asset))
        .route(
            "/api/openapi.json",
            get(|| async { page(OPENAPI, "application/json") }),
        )
        .route("/api/vehicles", get(list_vehicles).post(save_vehicle))
        .route("/api/vehicles/{name}", get(get_vehicle))
        .route("/api/vehicles/{name}/validate", post(validate_vehicle))
        .route("/api/cycles", get(list_cycles))
        .route("/api/cycles/{name}", get(get_cycle))
        .route("/api/scenarios", get(list_scenarios))
        .route("/api/runs", get(list_runs).post(start_run))
        .route("/api/runs/{id}", get(get_run).delete(delete_run))
        .route("/api/runs/{id}/cancel", post(cancel_run))
        .route("/api/runs/{id}/live", get(live_ws))
        .route("/api/runs/{id}/trace", get(run_trace))
        .route("/api/runs/{id}/files/{file}", get(run_file))
        .route("/api/runs/{id}/report.html", get(run_report))
        .route("/api/compare", get(compare))
        .route("/api/compare/report.html", get(compare_report))
        .route("/api/compare/aligned", get(compare_aligned))
        .route("/api/files/{*path}", get(workspace_file))
        .fallback(|| async { ApiError::new(StatusCode::NOT_FOUND, "no such page or API route") })
        .layer(axum::middleware::from_fn(super::guard::guard))
        .with_state(state)
}

/// A refused request.
#[derive(Debug)]
pub struct ApiError {
    status: StatusCode,
    message: String,
    field: String,
}

impl ApiError {
    fn new(status: StatusCode, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
            field: String::new(),
        }
    }
    fn field(status: StatusCode, field: &str, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
            field: field.to_string(),
        }
    }
    fn internal(message: impl std::fmt::Display) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, message.to_string())
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = if self.field.is_empty() {
            json!({ "error": self.message })
        } else {
            json!({ "error": self.message, "field": self.field })
        };
        (self.status, Json(body)).into_response()
    }
}

impl From<Refusal> for ApiError {
    fn from(r: Refusal) -> Self {
        match r {
            Refusal::BadName(m) => ApiError::new(StatusCode::BAD_REQUEST, m),
            Refusal::NotFound(m) => ApiError::new(StatusCode::NOT_FOUND, m),
            Refusal::Exists(m) => ApiError::new(StatusCode::CONFLICT, m),
            Refusal::Io(m) => ApiError::internal(m),
            Refusal::Invalid(errors) => {
                let (field, _) = errors.first().cloned().unwrap_or_default();
                let message = errors
                    .iter()
                    .map(|(_, m)| m.as_str())
                    .collect::<Vec<_>>()
                    .join("; ");
                let mut e = ApiError::field(StatusCode::UNPROCESSABLE_ENTITY, &field, message);
                if errors.len() > 1 {
                    e.message = format!("{} fields refused: {}", errors.len(), e.message);
                }
                e
            }
        }
    }
}

type ApiResult = Result<Response, ApiError>;

fn page(body: &'static str, mime: &'static str) -> Response {
    ([(header::CONTENT_TYPE, mime)], body).into_response()
}

fn parse<T: serde::de::DeserializeOwned>(body: &Bytes) -> Result<T, ApiError> {
    serde_json::from_slice(body).map_err(|e| {
        let kind = if e.is_data() {
            "request does not match the expected fields"
        } else {
            "malformed JSON"
        };
        ApiError::new(StatusCode::BAD_REQUEST, format!("{kind}: {e}"))
    })
}

async fn asset(UrlPath(file): UrlPath<String>) -> ApiResult {
    let (body, mime) = match file.as_str() {
        "app.js" => (APP_JS, "text/javascript; charset=utf-8"),
        "app.css" => (APP_CSS, "text/css; charset=utf-8"),
        "uPlot.iife.min.js" => (UPLOT_JS, "text/javascript; charset=utf-8"),
        "uPlot.min.css" => (UPLOT_CSS, "text/css; charset=utf-8"),
        _ => {
            return Err(ApiError::new(
                StatusCode::NOT_FOUND,
                format!("no asset {file}"),
            ))
        }
    };
    Ok(page(body, mime))
}

/// Runs blocking work (files, SQLite, simulation set-up) off the async workers.
async fn blocking<T: Send + 'static>(
    f: impl FnOnce() -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| ApiError::internal(format!("worker failed: {e}")))?
}

async fn list_vehicles(State(s): S) -> ApiResult {
    Ok(Json(vehicles::list(&s.workspace)).into_response())
}

async fn get_vehicle(State(s): S, UrlPath(name): UrlPath<String>) -> ApiResult {
    let v = blocking(move || Ok(vehicles::describe(&s.workspace, &name)?)).await?;
    Ok(Json(v).into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Changes {
    #[serde(default)]
    changes: serde_json::Map<String, Value>,
}

/// The verdict on a set of changes: 200 with `{ok: true}` or `{ok: false, error, field}`
/// (the request was fine; the vehicle it describes is not). An unknown vehicle or a bad
/// body is still a 4xx.
async fn validate_vehicle(State(s): S, UrlPath(name): UrlPath<String>, body: Bytes) -> ApiResult {
    let c: Changes = parse(&body)?;
    let verdict = blocking(
        move || match vehicles::apply(&s.workspace, &name, &c.changes, None) {
            Ok(_) => Ok(json!({ "ok": true })),
            Err(r @ Refusal::Invalid(_)) => {
                let e = ApiError::from(r);
                Ok(json!({ "ok": false, "error": e.message, "field": e.field }))
            }
            Err(r) => Err(ApiError::from(r)),
        },
    )
    .await?;
    Ok(Json(verdict).into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SaveVehicle {
    name: String,
    base: String,
    #[serde(default)]
    changes: serde_json::Map<String, Value>,
}

async fn save_vehicle(State(s): S, body: Bytes) -> ApiResult {
    let r: SaveVehicle = parse(&body)?;
    let name = r.name.clone();
    let f =
        blocking(move || Ok(vehicles::save(&s.workspace, &r.base, &r.name, &r.changes)?)).await?;
    Ok((
        StatusCode::CREATED,
        Json(json!({ "name": name, "file": f.display().to_string() })),
    )
        .into_response())
}

async fn list_cycles() -> ApiResult {
    let mut v: Vec<Value> = drivelab_io::embedded::CYCLES
        .iter()
        .map(|(n, d, _)| json!({ "name": n, "kind": "cycle", "description": d }))
        .collect();
    v.extend(
        drivelab_io::embedded::MISSIONS
            .iter()
            .map(|(n, d, _)| json!({ "name": n, "kind": "mission", "description": d })),
    );
    Ok(Json(v).into_response())
}

async fn get_cycle(UrlPath(name): UrlPath<String>) -> ApiResult {
    if let Some(text) = drivelab_io::embedded::cycle(&name) {
        let c =
            drivelab_io::cycle_csv::parse_cycle(text, &name, &name).map_err(ApiError::internal)?;
        let (t, v): (Vec<f64>, Vec<f64>) = c.points().map(|(t, v, _)| (t, v * 3.6)).unzip();
        return Ok(Json(json!({
            "name": name, "kind": "cycle", "x": t, "x_label": "time, s", "speed_kmh": v,
            "duration_s": c.duration(), "distance_km": c.distance() / 1000.0,
        }))
        .into_response());
    }
    if drivelab_io::embedded::MISSIONS.iter().any(|m| m.0 == name) {
        let m = drivelab_io::mission_csv::load_mission(&name).map_err(ApiError::internal)?;
        let (x, v): (Vec<f64>, Vec<f64>) = m.points().map(|(s, v)| (s, v * 3.6)).unzip();
        return Ok(Json(json!({
            "name": name, "kind": "mission", "x": x, "x_label": "distance, m", "speed_kmh": v,
            "distance_km": m.length() / 1000.0, "stops": m.stops(),
        }))
        .into_response());
    }
    Err(ApiError::new(
        StatusCode::NOT_FOUND,
        format!("no embedded cycle or mission \"{name}\""),
    ))
}

async fn list_scenarios() -> ApiResult {
    let v: Vec<Value> = drivelab_scenarios::SCENARIOS
        .iter()
        .map(|(n, d)| json!({ "name": n, "description": d }))
        .collect();
    Ok(Json(v).into_response())
}

fn bad_id(id: &str) -> ApiError {
    ApiError::new(
        StatusCode::BAD_REQUEST,
        format!("run id \"{id}\": expected a whole number"),
    )
}

fn run_of(s: &AppState, id: &str) -> Result<drivelab_io::catalog::Run, ApiError> {
    let n: i64 = id.parse().map_err(|_| bad_id(id))?;
    s.catalog
        .get(n)
        .map_err(ApiError::internal)?
        .ok_or_else(|| ApiError::new(StatusCode::NOT_FOUND, format!("no run {n} in the catalog")))
}

async fn list_runs(State(s): S) -> ApiResult {
    let runs = blocking(move || s.catalog.list().map_err(ApiError::internal)).await?;
    Ok(Json(runs).into_response())
}

async fn get_run(State(s): S, UrlPath(id): UrlPath<String>) -> ApiResult {
    let v = blocking(move || {
        let r = run_of(&s, &id)?;
        let summary = if r.status == "done" {
            drivelab_io::results::read_summary(Path::new(&r.dir)).ok()
        } else {
            None
        };
        let signals = if r.status == "done" {
            std::fs::read_to_string(Path::new(&r.dir).join("timeseries.csv"))
                .ok()
                .and_then(|t| t.lines().next().map(|h| h.split(',').skip(1).map(String::from).collect::<Vec<_>>()))
        } else {
            None
        };
        let progress = s.live.get(r.id).map(|l| {
            let done = l.samples.lock().map(|v| v.last().map_or(0.0, |x| x[0])).unwrap_or(0.0);
            let total = l.total_s.lock().map(|t| *t).unwrap_or(0.0);
            if total > 0.0 { (done / total).min(1.0) } else { 0.0 }
        });
        let maps = vehicles::maps_of_file(&Path::new(&r.dir).join("vehicle.toml"));
        Ok(json!({ "run": r, "summary": summary, "signals": signals, "progress": progress, "vehicle_maps": maps }))
    })
    .await?;
    Ok(Json(v).into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct StartRun {
    vehicle: String,
    #[serde(default = "drive_cycle")]
    scenario: String,
    #[serde(default)]
    cycle: Option<String>,
    #[serde(default)]
    mission: Option<String>,
    #[serde(default = "x100")]
    speed: String,
    #[serde(default)]
    settings: RunSettings,
}

fn drive_cycle() -> String {
    "drive-cycle".into()
}
fn x100() -> String {
    "x100".into()
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RunSettings {
    speed_kmh: Option<f64>,
    grade_pct: Option<f64>,
    from_kmh: Option<f64>,
    to_kmh: Option<f64>,
    duration_s: Option<f64>,
    step_ms: Option<f64>,
    record_hz: Option<f64>,
    payload_kg: Option<f64>,
    /// `PATH=VALUE` changes of the vehicle, as `drivelab run --set`.
    #[serde(default)]
    set: Vec<String>,
}

fn check(field: &str, v: Option<f64>, lo: f64, hi: f64, unit: &str) -> Result<(), ApiError> {
    match v {
        Some(x) if !(x.is_finite() && x >= lo && x <= hi) => Err(ApiError::field(
            StatusCode::UNPROCESSABLE_ENTITY,
            field,
            format!("{field} = {x}: expected {lo}–{hi} {unit}"),
        )),
        _ => Ok(()),
    }
}

/// Most UI runs at a time.
pub const MAX_UI_RUNS: usize = 4;
/// Most rows a UI run records (every signal: a few hundred MB at most).
pub const MAX_UI_ROWS: f64 = 1.2e6;
/// Durations assumed for the bound where the request gives none: a mission, a scenario, s.
const MISSION_S_BOUND: f64 = 20_000.0;
const SCENARIO_S_BOUND: f64 = 600.0;

async fn start_run(State(s): S, body: Bytes) -> ApiResult {
    let r: StartRun = parse(&body)?;
    let st = &r.settings;
    check("settings.speed_kmh", st.speed_kmh, 1.0, 200.0, "km/h")?;
    check("settings.grade_pct", st.grade_pct, -30.0, 30.0, "%")?;
    check("settings.from_kmh", st.from_kmh, 0.0, 200.0, "km/h")?;
    check("settings.to_kmh", st.to_kmh, 0.0, 200.0, "km/h")?;
    check("settings.duration_s", st.duration_s, 1.0, 36_000.0, "s")?;
    check("settings.step_ms", st.step_ms, 0.05, 100.0, "ms")?;
    check("settings.record_hz", st.record_hz, 0.1, 1000.0, "Hz")?;
    check("settings.payload_kg", st.payload_kg, 0.0, 100_000.0, "kg")?;
    let speed = live::parse_speed(&r.speed)
        .map_err(|e| ApiError::field(StatusCode::UNPROCESSABLE_ENTITY, "speed", e))?;
    if !drivelab_scenarios::SCENARIOS
        .iter()
        .any(|(n, _)| *n == r.scenario)
        || r.scenario == "scripted"
    {
        return Err(ApiError::field(
            StatusCode::UNPROCESSABLE_ENTITY,
            "scenario",
            format!(
                "scenario \"{}\": expected drive-cycle, wot, gradeability, cruise or coastdown",
                r.scenario
            ),
        ));
    }
    let cycle = r.cycle.clone().unwrap_or_else(|| "manhattan_bus".into());
    if r.scenario == "drive-cycle" {
        match &r.mission {
            Some(m) if !drivelab_io::embedded::MISSIONS.iter().any(|x| x.0 == m) => {
                return Err(ApiError::field(
                    StatusCode::NOT_FOUND,
                    "mission",
                    format!("no embedded mission \"{m}\""),
                ))
            }
            None if drivelab_io::embedded::cycle(&cycle).is_none() => {
                return Err(ApiError::field(
                    StatusCode::NOT_FOUND,
                    "cycle",
                    format!("no embedded cycle \"{cycle}\""),
                ))
            }
            _ => {}
        }
    }
    // Bounded work: a few runs at a time, each recording a bounded number of rows (one API
    // run of an hour at 1 kHz once took 1.8 GB of the server's memory).
    let seconds = match (r.scenario.as_str(), &r.mission) {
        (_, _) if st.duration_s.is_some() => st.duration_s.unwrap_or_default(),
        ("drive-cycle", Some(_)) => MISSION_S_BOUND,
        ("drive-cycle", None) => drivelab_io::cycle_csv::load_cycle(&cycle)
            .map(|c| c.duration())
            .unwrap_or(MISSION_S_BOUND),
        _ => SCENARIO_S_BOUND,
    };
    let rows = seconds * st.record_hz.unwrap_or(10.0);
    if rows > MAX_UI_ROWS {
        return Err(ApiError::field(
            StatusCode::UNPROCESSABLE_ENTITY,
            "settings.record_hz",
            format!(
                "{seconds:.0} s at {} Hz is {rows:.0} recorded rows; a UI run records at most {MAX_UI_ROWS:.0} (lower record_hz, or use `drivelab run`)",
                st.record_hz.unwrap_or(10.0)
            ),
        ));
    }
    let running = s
        .catalog
        .list()
        .map_err(ApiError::internal)?
        .iter()
        .filter(|x| x.source == "ui" && x.status == "running")
        .count();
    if running >= MAX_UI_RUNS {
        return Err(ApiError::new(
            StatusCode::TOO_MANY_REQUESTS,
            format!("{running} UI runs are running; at most {MAX_UI_RUNS} at a time (wait for one, or cancel one)"),
        ));
    }
    let id = blocking(move || {
        let (_, vehicle_arg) = vehicles::resolve(&s.workspace, &r.vehicle)?;
        // Settings are checked before the run is listed: a bad path or value is the
        // request's error, with the reader's message.
        let mut listed = r.vehicle.clone();
        if !r.settings.set.is_empty() && !vehicle_arg.ends_with(".vecto") {
            let (_, changes) = drivelab_io::vehicle_settings::load(&vehicle_arg, &r.settings.set)
                .map_err(|e| {
                ApiError::field(
                    StatusCode::UNPROCESSABLE_ENTITY,
                    "settings.set",
                    e.to_string(),
                )
            })?;
            let variant = drivelab_io::vehicle_settings::label(&changes);
            if !variant.is_empty() {
                listed = format!("{} ({variant})", r.vehicle);
            }
        }
        let mut a = crate::RunRequest {
            vehicle: vehicle_arg,
            scenario: r.scenario.clone(),
            cycle: cycle.clone(),
            mission: r.mission.clone(),
            workspace: s.workspace.clone(),
            record: Some("all".into()),
            ..crate::RunRequest::default()
        };
        let st = &r.settings;
        if let Some(x) = st.speed_kmh {
            a.speed_kmh = x;
        }
        if let Some(x) = st.grade_pct {
            a.grade_pct = x;
        }
        if let Some(x) = st.to_kmh {
            a.to_kmh = x;
        }
        if let Some(x) = st.step_ms {
            a.step_ms = Some(x);
        }
        if let Some(x) = st.record_hz {
            a.record_hz = x;
        }
        a.from_kmh = st.from_kmh;
        a.duration_s = st.duration_s;
        a.payload_kg = st.payload_kg;
        a.sets = st.set.clone();
        let label = match (&a.mission, a.scenario.as_str()) {
            (Some(m), "drive-cycle") => m.clone(),
            (None, "drive-cycle") => a.cycle.clone(),
            _ => String::new(),
        };
        let id = s
            .catalog
            .start(&drivelab_io::catalog::NewRun {
                source: "ui",
                vehicle: &listed,
                scenario: &a.scenario,
                cycle: &label,
                settings: &json!({
                    "vehicle": r.vehicle, "scenario": a.scenario, "cycle": a.cycle,
                    "mission": a.mission, "speed": r.speed, "speed_kmh": a.speed_kmh,
                    "grade_pct": a.grade_pct, "from_kmh": a.from_kmh, "to_kmh": a.to_kmh,
                    "duration_s": a.duration_s, "step_ms": a.step_ms(), "record_hz": a.record_hz,
                    "payload_kg": a.payload_kg, "set": a.sets,
                }),
                dir: &s.workspace.join("runs"),
            })
            .map_err(ApiError::internal)?;
        live::start(&s.live, id, a, speed, s.catalog.clone());
        Ok(id)
    })
    .await?;
    Ok((StatusCode::ACCEPTED, Json(json!({ "id": id }))).into_response())
}

async fn cancel_run(State(s): S, UrlPath(id): UrlPath<String>) -> ApiResult {
    let n: i64 = id.parse().map_err(|_| bad_id(&id))?;
    match s.live.get(n) {
        Some(l) if l.state().0 == "running" => {
            l.cancel.store(true, Ordering::Relaxed);
            Ok((
                StatusCode::ACCEPTED,
                Json(json!({ "id": n, "cancelling": true })),
            )
                .into_response())
        }
        Some(_) => Err(ApiError::new(
            StatusCode::CONFLICT,
            format!("run {n} has finished"),
        )),
        None => Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("run {n} is not running in this server"),
        )),
    }
}

/// Whether `dir` is inside the workspace (only such folders are deleted with their run).
fn inside(workspace: &Path, dir: &Path) -> bool {
    std::fs::canonicalize(dir).is_ok_and(|d| d.starts_with(workspace) && d != workspace)
}

async fn delete_run(State(s): S, UrlPath(id): UrlPath<String>) -> ApiResult {
    blocking(move || {
        let r = run_of(&s, &id)?;
        if r.status == "running" {
            return Err(ApiError::new(
                StatusCode::CONFLICT,
                format!("run {} is running; cancel it first", r.id),
            ));
        }
        let dir = PathBuf::from(&r.dir);
        let shared = s
            .catalog
            .list()
            .map_err(ApiError::internal)?
            .iter()
            .any(|o| o.id != r.id && o.dir == r.dir);
        // Only what the run wrote goes (a run whose --out was the vehicles folder must not
        // take the saved vehicles with it).
        if !shared && inside(&s.workspace, &dir) {
            drivelab_io::results::remove_run_files(&dir)
                .map_err(|e| ApiError::internal(e.to_string()))?;
        }
        s.catalog.delete(r.id).map_err(ApiError::internal)?;
        Ok(())
    })
    .await?;
    Ok(StatusCode::NO_CONTENT.into_response())
}

async fn live_ws(State(s): S, UrlPath(id): UrlPath<String>, ws: WebSocketUpgrade) -> ApiResult {
    let n: i64 = id.parse().map_err(|_| bad_id(&id))?;
    let st = s.clone();
    let row = blocking(move || run_of(&st, &n.to_string())).await?;
    Ok(ws.on_upgrade(move |socket| stream_live(socket, s, row)))
}

/// Sends the live samples as they come (`{"samples": [[t, v, target, rpm, gear, fuel]…],
/// "progress"}` every 100 ms), then `{"status", "message"}` and closes.
async fn stream_live(mut socket: WebSocket, s: Arc<AppState>, row: drivelab_io::catalog::Run) {
    let Some(run) = s.live.get(row.id) else {
        let _ = socket
            .send(Message::Text(
                json!({ "status": row.status, "message": row.message, "samples": [] })
                    .to_string()
                    .into(),
            ))
            .await;
        return;
    };
    let mut sent = 0;
    loop {
        let (status, message) = run.state();
        let (batch, total) = {
            let v = run
                .samples
                .lock()
                .map(|v| v[sent.min(v.len())..].to_vec())
                .unwrap_or_default();
            (v, run.total_s.lock().map(|t| *t).unwrap_or(0.0))
        };
        sent += batch.len();
        let last_t = batch.last().map(|x| x[0]);
        if !batch.is_empty() {
            let progress = match (last_t, total > 0.0) {
                (Some(t), true) => (t / total).min(1.0),
                _ => 0.0,
            };
            let note = run.note.lock().map(|n| n.clone()).unwrap_or_default();
            let msg = json!({
                "samples": batch, "progress": progress, "signals": live::LIVE_SIGNALS, "note": note,
            });
            if socket
                .send(Message::Text(msg.to_string().into()))
                .await
                .is_err()
            {
                return;
            }
        }
        if status != "running" {
            let caught_up = run.samples.lock().map(|v| v.len() <= sent).unwrap_or(true);
            if caught_up {
                let _ = socket
                    .send(Message::Text(
                        json!({ "status": status, "message": message, "samples": [] })
                            .to_string()
                            .into(),
                    ))
                    .await;
                let _ = socket.send(Message::Close(None)).await;
                return;
            }
            continue;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// The `signals` of a trace request: 1–12 names.
fn signal_names(list: &str) -> Result<Vec<&str>, ApiError> {
    let names: Vec<&str> = list.split(',').filter(|n| !n.is_empty()).collect();
    if names.is_empty() || names.len() > 12 {
        return Err(ApiError::field(
            StatusCode::UNPROCESSABLE_ENTITY,
            "signals",
            "expected 1–12 comma-separated signal names",
        ));
    }
    Ok(names)
}

/// The `max_points` of a trace request: 4–200000, 2000 unless given.
fn max_points(asked: Option<usize>) -> Result<usize, ApiError> {
    let max = asked.unwrap_or(2000);
    if !(4..=200_000).contains(&max) {
        return Err(ApiError::field(
            StatusCode::UNPROCESSABLE_ENTITY,
            "max_points",
            format!("max_points = {max}: expected 4–200000"),
        ));
    }
    Ok(max)
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TraceQuery {
    signals: String,
    from: Option<f64>,
    to: Option<f64>,
    max_points: Option<usize>,
}

async fn run_trace(
    State(s): S,
    UrlPath(id): UrlPath<String>,
    Query(q): Query<TraceQuery>,
) -> ApiResult {
    let v = blocking(move || {
        let r = run_of(&s, &id)?;
        if r.status != "done" {
            return Err(ApiError::new(
                StatusCode::CONFLICT,
                format!(
                    "run {} is {}; its trace is written when it is done",
                    r.id, r.status
                ),
            ));
        }
        let trace = drivelab_io::results::read_trace_csv(&Path::new(&r.dir).join("timeseries.csv"))
            .map_err(ApiError::internal)?;
        let names = signal_names(&q.signals)?;
        let max = max_points(q.max_points)?;
        let (t, cols) = drivelab_report::decimate::window(
            &trace,
            &names,
            q.from.unwrap_or(f64::NEG_INFINITY),
            q.to.unwrap_or(f64::INFINITY),
            max,
        )
        .map_err(|e| ApiError::field(StatusCode::NOT_FOUND, "signals", e))?;
        Ok(json!({
            "time": t,
            "signals": names,
            "series": cols,
            "samples_in_run": trace.len(),
        }))
    })
    .await?;
    Ok(Json(v).into_response())
}

/// The files of a run folder the UI offers.
const RUN_FILES: &[(&str, &str)] = &[
    ("timeseries.csv", "text/csv"),
    ("timeseries.parquet", "application/vnd.apache.parquet"),
    ("summary.json", "application/json"),
    ("vehicle.toml", "text/plain; charset=utf-8"),
    ("vecto_summary.csv", "text/csv"),
];

fn download(path: &Path, mime: &str, name: &str) -> ApiResult {
    let bytes = std::fs::read(path)
        .map_err(|e| ApiError::new(StatusCode::NOT_FOUND, format!("{name}: {e}")))?;
    Ok((
        [
            (header::CONTENT_TYPE, mime.to_string()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{name}\""),
            ),
        ],
        bytes,
    )
        .into_response())
}

async fn run_file(State(s): S, UrlPath((id, file)): UrlPath<(String, String)>) -> ApiResult {
    let Some((_, mime)) = RUN_FILES.iter().find(|(f, _)| *f == file) else {
        return Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            format!(
                "file \"{file}\": expected one of {}",
                RUN_FILES.iter().map(|f| f.0).collect::<Vec<_>>().join(", ")
            ),
        ));
    };
    let mime = mime.to_string();
    blocking(move || {
        let r = run_of(&s, &id)?;
        let name = format!(
            "{}-{}-{file}",
            r.id,
            Path::new(&r.dir)
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("run")
        );
        download(&Path::new(&r.dir).join(&file), &mime, &name)
    })
    .await
}

fn report_of(dirs: &[PathBuf]) -> Result<String, ApiError> {
    let mut data = Vec::new();
    for d in dirs {
        let summary = drivelab_io::results::read_summary(d).map_err(ApiError::internal)?;
        let trace = drivelab_io::results::read_trace_csv(&d.join("timeseries.csv"))
            .map_err(ApiError::internal)?;
        let vehicle =
            drivelab_io::vehicle_file::load_vehicle(&d.join("vehicle.toml").display().to_string())
                .ok();
        data.push(drivelab_report::RunData {
            name: d
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("run")
                .to_string(),
            summary,
            trace,
            vehicle,
        });
    }
    Ok(drivelab_report::render(&data))
}

fn done_runs(s: &AppState, ids: &str) -> Result<Vec<drivelab_io::catalog::Run>, ApiError> {
    let runs: Vec<_> = ids
        .split(',')
        .filter(|x| !x.is_empty())
        .map(|id| run_of(s, id))
        .collect::<Result<_, _>>()?;
    if let Some(r) = runs.iter().find(|r| r.status != "done") {
        return Err(ApiError::new(
            StatusCode::CONFLICT,
            format!("run {} is {}, not done", r.id, r.status),
        ));
    }
    Ok(runs)
}

async fn run_report(State(s): S, UrlPath(id): UrlPath<String>) -> ApiResult {
    let html = blocking(move || {
        let runs = done_runs(&s, &id)?;
        report_of(&[PathBuf::from(&runs[0].dir)])
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "text/html; charset=utf-8")], html).into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Ids {
    ids: String,
}

async fn compare(State(s): S, Query(q): Query<Ids>) -> ApiResult {
    let v = blocking(move || {
        let runs = done_runs(&s, &q.ids)?;
        if runs.len() < 2 {
            return Err(ApiError::field(
                StatusCode::UNPROCESSABLE_ENTITY,
                "ids",
                "compare needs two or more run ids",
            ));
        }
        let sums: Vec<Vec<(String, Value)>> = runs
            .iter()
            .map(|r| {
                drivelab_io::results::read_summary(Path::new(&r.dir))
                    .map(|j| drivelab_report::flatten(&j, ""))
                    .map_err(ApiError::internal)
            })
            .collect::<Result<_, _>>()?;
        let mut keys: Vec<String> = Vec::new();
        for s in &sums {
            for (k, v) in s {
                if v.is_number() && !keys.contains(k) {
                    keys.push(k.clone());
                }
            }
        }
        let metrics: Vec<Value> = keys
            .iter()
            .map(|k| {
                let vals: Vec<Option<f64>> = sums
                    .iter()
                    .map(|s| s.iter().find(|(x, _)| x == k).and_then(|(_, v)| v.as_f64()))
                    .collect();
                let deltas: Vec<Option<f64>> = vals
                    .iter()
                    .map(|v| match (v, vals[0]) {
                        (Some(v), Some(b)) => Some(v - b),
                        _ => None,
                    })
                    .collect();
                let pct: Vec<Option<f64>> = vals
                    .iter()
                    .map(|v| match (v, vals[0]) {
                        (Some(v), Some(b)) if b != 0.0 => Some(100.0 * (v - b) / b.abs()),
                        _ => None,
                    })
                    .collect();
                json!({ "key": k, "values": vals, "delta": deltas, "delta_pct": pct })
            })
            .collect();
        Ok(json!({ "runs": runs, "metrics": metrics }))
    })
    .await?;
    Ok(Json(v).into_response())
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct AlignedQuery {
    ids: String,
    signals: String,
    axis: Option<String>,
    max_points: Option<usize>,
}

/// Signals of one or more done runs on a shared axis: time, distance, or the first run's
/// clock with the others aligned at the stops or shifts they share
/// ([`drivelab_report::aligned`]). The UI's comparison and inspector draw from it.
async fn compare_aligned(State(s): S, Query(q): Query<AlignedQuery>) -> ApiResult {
    let v = blocking(move || {
        let runs = done_runs(&s, &q.ids)?;
        if runs.is_empty() || runs.len() > 12 {
            return Err(ApiError::field(
                StatusCode::UNPROCESSABLE_ENTITY,
                "ids",
                "expected 1–12 comma-separated run ids",
            ));
        }
        let names = signal_names(&q.signals)?;
        let axis: drivelab_report::derived::Axis = q
            .axis
            .as_deref()
            .unwrap_or("time")
            .parse()
            .map_err(|e| ApiError::field(StatusCode::UNPROCESSABLE_ENTITY, "axis", e))?;
        let max = max_points(q.max_points)?;
        let traces = runs
            .iter()
            .map(|r| {
                drivelab_io::results::read_trace_csv(&Path::new(&r.dir).join("timeseries.csv"))
                    .map_err(ApiError::internal)
            })
            .collect::<Result<Vec<_>, _>>()?;
        let refs: Vec<&drivelab_core::trace::Trace> = traces.iter().collect();
        let a = drivelab_report::aligned(&refs, &names, axis, max).map_err(|(k, e)| {
            ApiError::field(
                StatusCode::UNPROCESSABLE_ENTITY,
                "signals",
                format!("run {}: {e}", runs[k].id),
            )
        })?;
        Ok(json!({
            "runs": runs.iter().map(|r| r.id).collect::<Vec<_>>(),
            "signals": names,
            "axis": axis.name(),
            "x_label": a.x_label,
            "x": a.x,
            "series": a.series,
        }))
    })
    .await?;
    Ok(Json(v).into_response())
}

async fn compare_report(State(s): S, Query(q): Query<Ids>) -> ApiResult {
    let html = blocking(move || {
        let runs = done_runs(&s, &q.ids)?;
        report_of(
            &runs
                .iter()
                .map(|r| PathBuf::from(&r.dir))
                .collect::<Vec<_>>(),
        )
    })
    .await?;
    Ok(([(header::CONTENT_TYPE, "text/html; charset=utf-8")], html).into_response())
}

/// A workspace file, by its path inside the workspace; `..`, absolute paths and links that
/// lead outside are refused.
pub fn workspace_path(workspace: &Path, rel: &str) -> Result<PathBuf, ApiError> {
    let refuse = || {
        ApiError::new(
            StatusCode::BAD_REQUEST,
            format!(
                "path \"{rel}\": expected a path inside the workspace (no \"..\", not absolute)"
            ),
        )
    };
    let p = Path::new(rel);
    if rel.contains('\0') || !p.components().all(|c| matches!(c, Component::Normal(_))) {
        return Err(refuse());
    }
    let full = workspace.join(p);
    match std::fs::canonicalize(&full) {
        Ok(c) if c.starts_with(workspace) => Ok(c),
        Ok(_) => Err(refuse()),
        Err(_) => Err(ApiError::new(
            StatusCode::NOT_FOUND,
            format!("no file \"{rel}\" in the workspace"),
        )),
    }
}

async fn workspace_file(State(s): S, UrlPath(rel): UrlPath<String>) -> ApiResult {
    blocking(move || {
        let p = workspace_path(&s.workspace, &rel)?;
        if !p.is_file() {
            return Err(ApiError::new(
                StatusCode::NOT_FOUND,
                format!("\"{rel}\" is not a file"),
            ));
        }
        let name = p
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("file")
            .to_string();
        let mime = match p.extension().and_then(|e| e.to_str()) {
            Some("csv") => "text/csv",
            Some("json") => "application/json",
            Some("html") => "text/html; charset=utf-8",
            _ => "application/octet-stream",
        };
        download(&p, mime, &name)
    })
    .await
}
