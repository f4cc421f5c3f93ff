//! `drivelab whtc --vehicle V`: the WHTC denormalised for the vehicle's engine
//! (`drivelab_analysis::whtc`), as a CSV for the test bench and an HTML plot (speed and torque
//! over time, operating points on the BSFC map).

use std::path::PathBuf;

use drivelab_analysis::whtc::{characteristic_speeds, denormalise, Formula};
use drivelab_core::trace::Trace;
use drivelab_io::{engine_cycle_csv, results};
use serde_json::json;

use crate::Res;

pub fn whtc(
    vehicle: &str,
    sets: &[String],
    cycle: Option<&PathBuf>,
    seed_formula: bool,
    out: Option<PathBuf>,
) -> Res {
    let (p, _) = drivelab_io::vehicle_settings::load(vehicle, sets)?;
    let (name, text) = match cycle {
        None => ("whtc".to_string(), engine_cycle_csv::WHTC.to_string()),
        Some(f) => (
            f.display().to_string(),
            drivelab_io::error::read_input_text(f)?,
        ),
    };
    let rows = engine_cycle_csv::parse(&name, &text)?;
    let e = &p.engine;
    let fl = e.full_load.build_rpm("engine.full_load")?;
    let drag = e.friction.build_rpm("engine.friction")?;
    let c = characteristic_speeds(&fl, e.idle_speed_rpm);
    let formula = if seed_formula {
        Formula::Seed003
    } else {
        Formula::Gtr4
    };
    let pts = denormalise(&rows, &fl, &drag, &c, formula);
    let out = out.unwrap_or_else(|| {
        PathBuf::from("drivelab-out").join(format!(
            "{}-whtc",
            drivelab_io::results::folder_name(&p.name)
        ))
    });
    results::write_atomic(&out.join("whtc_reference.csv"), |w| {
        writeln!(
            w,
            "time_s,speed_norm_pct,torque_norm_pct,speed_rpm,torque_nm,power_kw,motoring"
        )?;
        for q in &pts {
            writeln!(
                w,
                "{},{},{},{:.2},{:.2},{:.3},{}",
                q.time_s,
                q.speed_norm_pct,
                q.torque_norm_pct,
                q.speed_rpm,
                q.torque_nm,
                q.power_kw,
                q.motoring as u8
            )?;
        }
        Ok(())
    })?;
    // Positive reference work (kWh) over the 1 Hz cycle.
    let work_kwh: f64 = pts.iter().map(|q| q.power_kw.max(0.0)).sum::<f64>() / 3600.0;
    let summary = json!({
        "vehicle": p.name,
        "cycle": name,
        "formula": formula,
        "characteristic_speeds_rpm": {"n_idle": c.n_idle, "n_lo": c.n_lo, "n_pref": c.n_pref, "n_hi": c.n_hi, "n_95h": c.n_95h, "n_rated": c.n_rated},
        "max_power_kw": c.max_power_kw,
        "reference_positive_work_kwh": work_kwh,
        "points": pts.len(),
        "motoring_points": pts.iter().filter(|q| q.motoring).count(),
    });
    results::write_json(&out.join("whtc.json"), &summary)?;
    let trace = Trace {
        time: pts.iter().map(|q| q.time_s).collect(),
        names: vec!["Engine_Speed_rpm".into(), "Engine_Torque_Nm".into()],
        columns: vec![
            pts.iter().map(|q| q.speed_rpm).collect(),
            pts.iter().map(|q| q.torque_nm).collect(),
        ],
    };
    let html = drivelab_report::render(&[drivelab_report::RunData {
        name: format!("{} WHTC", p.name),
        summary: summary.clone(),
        trace,
        vehicle: Some(p.clone()),
    }]);
    results::write_atomic(&out.join("whtc.html"), |w| w.write_all(html.as_bytes()))?;
    println!("WHTC for {} ({:?} formula)", p.name, formula);
    println!(
        "  n_idle {:.0}, n_lo {:.0}, n_pref {:.0}, n_hi {:.0}, n_95h {:.0} rpm; max power {:.1} kW at {:.0} rpm",
        c.n_idle, c.n_lo, c.n_pref, c.n_hi, c.n_95h, c.max_power_kw, c.n_rated
    );
    println!(
        "  {} points ({} motoring), positive reference work {:.2} kWh",
        pts.len(),
        pts.iter().filter(|q| q.motoring).count(),
        work_kwh
    );
    println!(
        "results: {}/whtc_reference.csv, whtc.json, whtc.html",
        out.display()
    );
    Ok(())
}
