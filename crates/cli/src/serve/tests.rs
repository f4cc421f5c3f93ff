//! API tests through the router itself (no socket): every route documented, bad requests
//! refused with a 4xx and a message naming the field, paths kept inside the workspace, and
//! two runs started at once both finishing with their own folders. (`tests/serve.rs` runs the
//! real server and a killed run.)

use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{Request, StatusCode};
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;

use super::{api, live, AppState};

fn app() -> (tempfile::TempDir, axum::Router) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("vehicles")).unwrap();
    let ws = std::fs::canonicalize(dir.path()).unwrap();
    let state = Arc::new(AppState {
        catalog: drivelab_io::catalog::Catalog::open(&ws).unwrap(),
        workspace: ws,
        live: live::Registry::default(),
    });
    (dir, api::router(state))
}

async fn call(app: &axum::Router, method: &str, uri: &str, body: &str) -> (StatusCode, Value) {
    let req = Request::builder()
        .method(method)
        .uri(uri)
        .header("host", "127.0.0.1:8080")
        .header("content-type", "application/json")
        .body(Body::from(body.to_string()))
        .unwrap();
    let res = app.clone().oneshot(req).await.unwrap();
    let status = res.status();
    let bytes = res.into_body().collect().await.unwrap().to_bytes();
    let v = serde_json::from_slice(&bytes)
        .unwrap_or(Value::String(String::from_utf8_lossy(&bytes).into_owned()));
    (status, v)
}

#[test]
fn every_route_is_in_the_openapi_document() {
    let doc: Value = serde_json::from_str(api::OPENAPI).unwrap();
    for (method, path) in api::ROUTES {
        let p = path.replace("{*path}", "{path}");
        assert!(
            doc["paths"][&p][method].is_object(),
            "{method} {p} missing from openapi.json"
        );
    }
    let documented: usize = doc["paths"]
        .as_object()
        .unwrap()
        .values()
        .map(|m| m.as_object().unwrap().len())
        .sum();
    assert_eq!(documented, api::ROUTES.len(), "no stale entries");
}

#[tokio::test]
async fn bad_requests_get_a_4xx_naming_the_problem_and_the_server_keeps_serving() {
    let (_d, app) = app();
    let (s, v) = call(&app, "POST", "/api/runs", "{\"vehicle\": \"city-bus\",").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(
        v["error"].as_str().unwrap().contains("malformed JSON"),
        "{v}"
    );
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        "{\"vehicle\": \"city-bus\", \"colour\": 1}",
    )
    .await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(v["error"].as_str().unwrap().contains("colour"), "{v}");
    // Unknown things.
    let (s, v) = call(&app, "GET", "/api/vehicles/no-such-bus", "").await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{v}");
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        "{\"vehicle\": \"no-such-bus\", \"speed\": \"max\"}",
    )
    .await;
    assert_eq!(s, StatusCode::NOT_FOUND, "{v}");
    assert!(v["error"].as_str().unwrap().contains("no-such-bus"));
    let (s, _) = call(
        &app,
        "POST",
        "/api/runs",
        "{\"vehicle\": \"city-bus\", \"cycle\": \"atlantis\"}",
    )
    .await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    // A `--set` path that names nothing: the reader's message with the closest key, before
    // any run is listed.
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        "{\"vehicle\": \"city-bus\", \"settings\": {\"set\": [\"chassis.cda=5\"]}}",
    )
    .await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY, "{v}");
    assert_eq!(v["field"], "settings.set", "{v}");
    assert!(
        v["error"]
            .as_str()
            .unwrap()
            .contains("did you mean `cda_m2`"),
        "{v}"
    );
    let (s, _) = call(&app, "GET", "/api/runs/999", "").await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    let (s, _) = call(&app, "GET", "/api/runs/abc", "").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    // Out of range and of the wrong type, named: refused when saved (422), reported by the
    // validation endpoint as its verdict.
    for (changes, field) in [
        ("{\"chassis.mass_kg\": -5}", "chassis.mass_kg"),
        ("{\"chassis.mass_kg\": \"heavy\"}", "chassis.mass_kg"),
        ("{\"chassis.mass_lb\": 1}", "chassis.mass_lb"),
        ("{\"tcu.upshift_rpm\": 500}", "tcu.upshift_rpm"),
    ] {
        let body = format!("{{\"name\": \"x\", \"base\": \"city-bus\", \"changes\": {changes}}}");
        let (s, v) = call(&app, "POST", "/api/vehicles", &body).await;
        assert_eq!(
            (s, v["field"].as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, Some(field)),
            "{v}"
        );
        let body = format!("{{\"changes\": {changes}}}");
        let (s, v) = call(&app, "POST", "/api/vehicles/city-bus/validate", &body).await;
        assert_eq!(
            (s, v["ok"].as_bool(), v["field"].as_str()),
            (StatusCode::OK, Some(false), Some(field)),
            "{v}"
        );
    }
    let (s, v) = call(
        &app,
        "POST",
        "/api/vehicles/city-bus/validate",
        "{\"changes\": {\"chassis.mass_kg\": 16000}}",
    )
    .await;
    assert_eq!((s, v["ok"].as_bool()), (StatusCode::OK, Some(true)));
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        "{\"vehicle\": \"city-bus\", \"settings\": {\"step_ms\": 0}}",
    )
    .await;
    assert_eq!(
        (s, v["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("settings.step_ms"))
    );
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        "{\"vehicle\": \"city-bus\", \"speed\": \"fast\"}",
    )
    .await;
    assert_eq!(
        (s, v["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("speed"))
    );
    // Still serving.
    let (s, v) = call(&app, "GET", "/api/vehicles", "").await;
    assert_eq!(s, StatusCode::OK);
    assert!(v
        .as_array()
        .unwrap()
        .iter()
        .any(|x| x["name"] == "city-bus"));
}

#[tokio::test]
async fn names_and_paths_stay_inside_the_workspace() {
    let (d, app) = app();
    std::fs::write(d.path().join("note.txt"), "inside").unwrap();
    let (s, _) = call(&app, "GET", "/api/files/note.txt", "").await;
    assert_eq!(s, StatusCode::OK);
    for uri in [
        "/api/files/../etc/passwd",
        "/api/files/%2e%2e/%2e%2e/etc/passwd",
        "/api/files/vehicles/..%2F..%2Fsecret",
        "/api/files//etc/passwd",
    ] {
        let (s, v) = call(&app, "GET", uri, "").await;
        assert_eq!(s, StatusCode::BAD_REQUEST, "{uri}: {v}");
        assert!(
            v["error"]
                .as_str()
                .unwrap()
                .contains("inside the workspace"),
            "{v}"
        );
    }
    let (s, v) = call(
        &app,
        "POST",
        "/api/vehicles",
        "{\"name\": \"../escape\", \"base\": \"city-bus\"}",
    )
    .await;
    assert_eq!(s, StatusCode::BAD_REQUEST, "{v}");
    let (s, _) = call(&app, "GET", "/api/vehicles/..%2F..%2Fetc%2Fpasswd", "").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    let (s, _) = call(&app, "GET", "/api/runs/1/files/..%2Fcatalog.sqlite", "").await;
    assert_eq!(s, StatusCode::BAD_REQUEST);
    assert!(!d.path().parent().unwrap().join("escape.toml").exists());
}

#[tokio::test]
async fn a_vehicle_saved_from_the_form_runs_and_two_runs_at_once_both_finish() {
    let (d, app) = app();
    let (s, v) = call(
        &app,
        "POST",
        "/api/vehicles",
        "{\"name\": \"bus-18t\", \"base\": \"city-bus\", \"changes\": {\"chassis.mass_kg\": 18000}}",
    )
    .await;
    assert_eq!(s, StatusCode::CREATED, "{v}");
    let (s, _) = call(
        &app,
        "POST",
        "/api/vehicles",
        "{\"name\": \"bus-18t\", \"base\": \"city-bus\"}",
    )
    .await;
    assert_eq!(s, StatusCode::CONFLICT, "names are not overwritten");
    let (_, v) = call(&app, "GET", "/api/vehicles/bus-18t", "").await;
    let mass = v["fields"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["path"] == "chassis.mass_kg")
        .unwrap()["value"]
        .clone();
    assert_eq!(mass, json!(18000.0));
    // Two runs at once, a short cycle, as fast as they go.
    let body = |v: &str| json!({"vehicle": v, "cycle": "hd_udds", "speed": "max"}).to_string();
    let (s1, a) = call(&app, "POST", "/api/runs", &body("city-bus")).await;
    let (s2, b) = call(&app, "POST", "/api/runs", &body("bus-18t")).await;
    assert_eq!((s1, s2), (StatusCode::ACCEPTED, StatusCode::ACCEPTED));
    let ids = [a["id"].as_i64().unwrap(), b["id"].as_i64().unwrap()];
    let started = Instant::now();
    let mut runs = Vec::new();
    for id in ids {
        loop {
            let (_, v) = call(&app, "GET", &format!("/api/runs/{id}"), "").await;
            let st = v["run"]["status"].as_str().unwrap().to_string();
            if st != "running" {
                assert_eq!(st, "done", "{v}");
                runs.push(v);
                break;
            }
            assert!(
                started.elapsed() < Duration::from_secs(300),
                "runs never finished"
            );
            tokio::time::sleep(Duration::from_millis(100)).await;
        }
    }
    let dirs: Vec<&str> = runs
        .iter()
        .map(|r| r["run"]["dir"].as_str().unwrap())
        .collect();
    assert_ne!(dirs[0], dirs[1]);
    for r in &runs {
        assert!(std::path::Path::new(r["run"]["dir"].as_str().unwrap())
            .join("summary.json")
            .exists());
        assert!(r["run"]["dir"]
            .as_str()
            .unwrap()
            .starts_with(d.path().canonicalize().unwrap().to_str().unwrap()));
    }
    let fuel = |r: &Value| r["run"]["metrics"]["fuel_kg"].as_f64().unwrap();
    assert!(
        fuel(&runs[1]) > fuel(&runs[0]),
        "the heavier bus burns more"
    );
    // Compare: deltas to the first.
    let (s, c) = call(
        &app,
        "GET",
        &format!("/api/compare?ids={},{}", ids[0], ids[1]),
        "",
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    let m = c["metrics"]
        .as_array()
        .unwrap()
        .iter()
        .find(|m| m["key"] == "fuel_kg")
        .unwrap();
    let d_fuel = m["delta"][1].as_f64().unwrap();
    assert!((d_fuel - (fuel(&runs[1]) - fuel(&runs[0]))).abs() < 1e-12);
    // One signal of both on a shared axis: the heavier bus, aligned at the stops both make,
    // stands still where the first one does; an unknown axis or signal is refused by name.
    let aligned = |q: &str| {
        let uri = format!("/api/compare/aligned?ids={},{}&{q}", ids[0], ids[1]);
        let app = app.clone();
        async move { call(&app, "GET", &uri, "").await }
    };
    for axis in ["time", "distance", "stops", "shifts"] {
        let (s, a) = aligned(&format!(
            "signals=Vehicle_Speed_kmh&axis={axis}&max_points=500"
        ))
        .await;
        assert_eq!(s, StatusCode::OK, "{axis}: {a}");
        assert_eq!(a["axis"], axis);
        let x = a["x"].as_array().unwrap();
        assert!(
            x.len() > 100 && x.len() <= 500,
            "{axis}: {} points",
            x.len()
        );
        let series = a["series"][0].as_array().unwrap();
        assert_eq!(series.len(), 2);
        assert!(series
            .iter()
            .all(|s| s.as_array().unwrap().len() == x.len()));
    }
    let (_, st) =
        aligned("signals=Vehicle_Speed_kmh,Gearbox_Gear_1&axis=stops&max_points=4000").await;
    assert_eq!(st["series"].as_array().unwrap().len(), 2, "two signals");
    let speeds = &st["series"][0];
    let (v0, v1) = (speeds[0].as_array().unwrap(), speeds[1].as_array().unwrap());
    let at_rest = v0
        .iter()
        .zip(v1)
        .filter(|(a, _)| a.as_f64() == Some(0.0))
        .filter(|(_, b)| b.as_f64().is_some_and(|b| b.abs() < 0.5))
        .count();
    let first_rest = v0.iter().filter(|a| a.as_f64() == Some(0.0)).count();
    assert!(
        at_rest as f64 > 0.9 * first_rest as f64,
        "aligned at stops, the second bus rests where the first does: {at_rest} of {first_rest}"
    );
    let (s, e) = aligned("signals=Vehicle_Speed_kmh&axis=sideways").await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(e["field"], "axis", "{e}");
    let (s, e) = aligned("signals=Nope_x_1").await;
    assert_eq!(s, StatusCode::UNPROCESSABLE_ENTITY);
    assert!(e["error"].as_str().unwrap().contains("Nope_x_1"), "{e}");
    // The decimated trace and the export.
    let (s, t) = call(
        &app,
        "GET",
        &format!(
            "/api/runs/{}/trace?signals=Vehicle_Speed_kmh,Engine_Speed_rpm&max_points=200",
            ids[0]
        ),
        "",
    )
    .await;
    assert_eq!(s, StatusCode::OK, "{t}");
    assert!(t["time"].as_array().unwrap().len() <= 200);
    let (s, _) = call(
        &app,
        "GET",
        &format!("/api/runs/{}/trace?signals=Nope_x_1", ids[0]),
        "",
    )
    .await;
    assert_eq!(s, StatusCode::NOT_FOUND);
    let (s, csv) = call(
        &app,
        "GET",
        &format!("/api/runs/{}/files/timeseries.csv", ids[0]),
        "",
    )
    .await;
    assert_eq!(s, StatusCode::OK);
    assert!(csv.as_str().unwrap().starts_with("time_s,"));
    // Delete removes the row and the folder.
    let (s, _) = call(&app, "DELETE", &format!("/api/runs/{}", ids[0]), "").await;
    assert_eq!(s, StatusCode::NO_CONTENT);
    assert!(!std::path::Path::new(dirs[0]).exists());
    let (s, _) = call(&app, "GET", &format!("/api/runs/{}", ids[0]), "").await;
    assert_eq!(s, StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn a_run_is_cancelled_on_request_and_scenarios_run_too() {
    let (_d, app) = app();
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        &json!({"vehicle": "city-bus", "cycle": "manhattan_bus", "speed": "x1"}).to_string(),
    )
    .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{v}");
    let id = v["id"].as_i64().unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let (s, _) = call(&app, "POST", &format!("/api/runs/{id}/cancel"), "").await;
    assert_eq!(s, StatusCode::ACCEPTED);
    let wait = |id: i64| {
        let app = app.clone();
        async move {
            let started = Instant::now();
            loop {
                let (_, v) = call(&app, "GET", &format!("/api/runs/{id}"), "").await;
                if v["run"]["status"] != "running" || started.elapsed() > Duration::from_secs(120) {
                    return v;
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
        }
    };
    let v = wait(id).await;
    assert_eq!(v["run"]["status"], "cancelled", "{v}");
    assert!(v["summary"].is_null(), "a cancelled run has no results");
    let (s, _) = call(&app, "POST", &format!("/api/runs/{id}/cancel"), "").await;
    assert_eq!(s, StatusCode::CONFLICT, "finished already");
    // A WOT run: no live trace, a result with its own section.
    let (s, v) = call(
        &app,
        "POST",
        "/api/runs",
        &json!({"vehicle": "city-bus", "scenario": "wot", "speed": "max", "settings": {"duration_s": 60}}).to_string(),
    )
    .await;
    assert_eq!(s, StatusCode::ACCEPTED, "{v}");
    let v = wait(v["id"].as_i64().unwrap()).await;
    assert_eq!(v["run"]["status"], "done", "{v}");
    assert!(v["summary"]["wot"].is_object(), "{}", v["summary"]);
}
