//! `drivelab hils`: the UN GTR No. 4 HILS procedure of seed 003 §2.2, steps 3–12, on one
//! hybrid vehicle and one cycle.
//!
//! 3–4. SIL check: the vehicle with its built-in controller runs the cycle; it must finish with
//!      finite results and an energy audit that closes (residual < 0.1 % of engine work);
//! 9.   cycle following inside the speed tolerance band (`analysis::hils::speed_band`);
//! 10.  charge balance: the initial SOC is searched (Brent's method, `argmin`) until the change
//!      of the battery's stored energy `ΔE = Σ e·ΔQ` is within `tol·E_fuel`; if no initial SOC in the
//!      strategy's band achieves it, the fuel is corrected to `ΔE = 0` by the linear regression
//!      over the runs made;
//! 11.  the engine speed and torque profile of the balanced run for the engine test bench,
//!      10 Hz and 1 Hz (means over each interval);
//! 12.  fuel and CO2 from the fuel map over that profile, as the bench would measure them, next
//!      to the in-loop figure; and the fuel saving against the same vehicle without its hybrid
//!      system.

use std::cell::RefCell;
use std::path::PathBuf;
use std::time::Instant;

use argmin::core::{CostFunction, Executor};
use argmin::solver::brent::BrentRoot;
use drivelab_analysis::hils::{charge_balanced, engine_profile, fuel_at_zero_delta, speed_band};
use drivelab_analysis::{summarize, Summary};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_io::{cycle_csv, results, vehicle_settings};
use drivelab_sim::simulation::Record;
use drivelab_sim::{DriveCycle, RunConfig, RunResult, Simulation, VehicleParams};
use serde_json::json;

use crate::Res;
/// Settings of the procedure.
#[derive(clap::Args, Clone)]
pub struct HilsArgs {
    /// Hybrid vehicle: preset name or vehicle file.
    #[arg(long, default_value = "hybrid-truck")]
    pub vehicle: String,
    /// Change a value of the vehicle by its path in the vehicle file (PATH=VALUE, PATH*=FACTOR,
    /// PATH+=OFFSET), as `drivelab run --set`. Repeatable.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// Certification cycle: embedded name or CSV.
    #[arg(long, default_value = "hd_udds")]
    pub cycle: String,
    /// Output folder [default: ./drivelab-out/<vehicle>-<cycle>-hils/].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Model step, ms.
    #[arg(long, default_value_t = 1.0)]
    pub step_ms: f64,
    /// Speed tolerance band: ± km/h ...
    #[arg(long, default_value_t = 2.0)]
    pub speed_tolerance_kmh: f64,
    /// ... and ± s.
    #[arg(long, default_value_t = 1.0)]
    pub speed_tolerance_s: f64,
    /// Longest time outside the band that still passes, s (full-load samples exempt).
    #[arg(long, default_value_t = 1.0)]
    pub max_band_violation_s: f64,
    /// Charge balance: |ΔE| within this share of the fuel energy, %.
    #[arg(long, default_value_t = 1.0)]
    pub balance_tolerance_pct: f64,
    /// Most runs the charge-balance search may make.
    #[arg(long, default_value_t = 10)]
    pub max_runs: u64,
    /// Faults to inject (as `drivelab run --fault`).
    #[arg(long = "fault", value_name = "KEY=VALUE")]
    pub faults: Vec<String>,
}

/// One run of the procedure.
struct Eval {
    soc0: f64,
    delta_e_kwh: f64,
    fuel_kg: f64,
    summary: Summary,
    result: RunResult,
}

#[derive(Clone, Copy)]
struct Runner<'a> {
    params: &'a VehicleParams,
    cycle: &'a DriveCycle,
    cfg: &'a RunConfig,
    runs: &'a RefCell<Vec<Eval>>,
    error: &'a RefCell<Option<String>>,
    /// Charge-balance tolerance, % of the fuel energy.
    tol_pct: f64,
}

impl Runner<'_> {
    fn balanced(&self, i: usize) -> bool {
        let r = self.runs.borrow();
        charge_balanced(r[i].delta_e_kwh, r[i].summary.energy_kwh.fuel, self.tol_pct)
    }

    fn run_at(&self, soc0: f64) -> Result<(f64, usize), String> {
        // The search asks again for its bracket's ends: runs are deterministic, reuse them.
        if let Some(i) = self.runs.borrow().iter().position(|e| e.soc0 == soc0) {
            return Ok((self.runs.borrow()[i].delta_e_kwh, i));
        }
        let mut p = self.params.clone();
        if let Some(b) = p.battery.as_mut() {
            b.initial_soc_pct = soc0;
        }
        let sim = Simulation::new(&p, self.cycle.clone(), self.cfg).map_err(|e| e.to_string())?;
        let started = Instant::now();
        let result = sim.run();
        let summary = summarize(
            &result.trace,
            &crate::run_context(&p, self.cycle, &result, started.elapsed().as_secs_f64()),
        );
        let delta_e_kwh = summary.hybrid.map(|h| h.battery_delta_e_kwh).unwrap_or(0.0);
        let mut runs = self.runs.borrow_mut();
        runs.push(Eval {
            soc0,
            delta_e_kwh,
            fuel_kg: summary.fuel_kg,
            summary,
            result,
        });
        Ok((delta_e_kwh, runs.len() - 1))
    }
}

impl CostFunction for Runner<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, soc0: &f64) -> Result<f64, argmin::core::Error> {
        match self.run_at(*soc0) {
            // Inside the tolerance counts as the root, which ends the search there.
            Ok((d, i)) => Ok(if self.balanced(i) { 0.0 } else { d }),
            Err(e) => {
                *self.error.borrow_mut() = Some(e.clone());
                Err(argmin::core::Error::msg(e))
            }
        }
    }
}

/// Shortest cycle the procedure runs, s, and the least distance it must drive, m.
const MIN_CYCLE_S: f64 = 300.0;
const MIN_CYCLE_M: f64 = 1000.0;

pub fn hils(a: &HilsArgs) -> Res {
    let (mut params, _) = vehicle_settings::load(&a.vehicle, &a.sets)?;
    let Some(hy) = params.hybrid.clone() else {
        return Err(format!(
            "{}: the HILS procedure certifies hybrids; this vehicle has no [hybrid] controller, [electric_machine] and [battery]",
            a.vehicle
        )
        .into());
    };
    for (name, v, ok) in [
        (
            "--speed-tolerance-kmh",
            a.speed_tolerance_kmh,
            a.speed_tolerance_kmh > 0.0,
        ),
        (
            "--speed-tolerance-s",
            a.speed_tolerance_s,
            a.speed_tolerance_s >= 0.0,
        ),
        (
            "--balance-tolerance-pct",
            a.balance_tolerance_pct,
            a.balance_tolerance_pct > 0.0,
        ),
        (
            "--max-band-violation-s",
            a.max_band_violation_s,
            a.max_band_violation_s >= 0.0,
        ),
    ] {
        if !(v.is_finite() && ok) {
            return Err(
                format!("{name} {v}: expected a finite value > 0 (≥ 0 for seconds)").into(),
            );
        }
    }
    if a.max_runs < 2 {
        return Err(format!("--max-runs {}: expected at least 2", a.max_runs).into());
    }
    let cycle = cycle_csv::load_cycle(&a.cycle)?;
    // The procedure judges cycle following and a charge balance over the cycle: a cycle that
    // is too short or never moves the vehicle gives a verdict about nothing.
    if cycle.duration() < MIN_CYCLE_S || cycle.distance() < MIN_CYCLE_M {
        return Err(format!(
            "--cycle {}: {:.0} s and {:.0} m; the HILS procedure needs a certification cycle of at least {MIN_CYCLE_S} s that drives at least {MIN_CYCLE_M} m (the WHVC: 1800 s, 20 km)",
            a.cycle,
            cycle.duration(),
            cycle.distance()
        )
        .into());
    }
    let mut cfg = RunConfig {
        step_s: a.step_ms * 1e-3,
        record: Record::Default,
        ..RunConfig::default()
    };
    drivelab_sim::faults::apply_texts(&a.faults, &mut params, &mut cfg)?;
    params.validate()?;
    let bat = params.battery.clone().ok_or("no battery")?;
    let (runs, error) = (RefCell::new(Vec::new()), RefCell::new(None));
    let runner = Runner {
        params: &params,
        cycle: &cycle,
        cfg: &cfg,
        runs: &runs,
        error: &error,
        tol_pct: a.balance_tolerance_pct,
    };

    // Steps 3–4: the SIL check at the file's initial SOC.
    println!("HILS procedure: {} on {}", params.name, cycle.name);
    let (_, first) = runner.run_at(bat.initial_soc_pct)?;
    let (sil_ok, sil_note) = {
        let runs = runner.runs.borrow();
        let s = &runs[first].summary;
        let finite = s.fuel_kg.is_finite() && s.distance_km.is_finite();
        let closes = s.energy_residual_pct < 0.1;
        (
            finite && closes,
            format!(
                "finished, fuel {:.3} kg, audit residual {:.1e} % of engine work",
                s.fuel_kg, s.energy_residual_pct
            ),
        )
    };
    println!(
        "  steps 3-4  SIL check          {}  ({sil_note})",
        verdict(sil_ok)
    );

    // Step 10: the charge-balance search.
    let balanced = |e: &Eval| {
        charge_balanced(
            e.delta_e_kwh,
            e.summary.energy_kwh.fuel,
            a.balance_tolerance_pct,
        )
    };
    if !balanced(&runner.runs.borrow()[first]) {
        let lo = hy.soc_low_pct.max(bat.soc_min_pct + 1.0);
        let hi = hy.soc_high_pct.min(bat.soc_max_pct - 1.0);
        let (_, i_lo) = runner.run_at(lo)?;
        let (_, i_hi) = runner.run_at(hi)?;
        let (f_lo, f_hi) = {
            let r = runner.runs.borrow();
            (r[i_lo].delta_e_kwh, r[i_hi].delta_e_kwh)
        };
        let any_balanced = runner.runs.borrow().iter().any(balanced);
        if f_lo * f_hi < 0.0 && !any_balanced {
            let left = a.max_runs.saturating_sub(3).max(1);
            let solver = BrentRoot::new(lo, hi, 1e-4);
            // The search's own outcome is the list of runs it made; only a failed run matters.
            let _ = Executor::new(runner, solver)
                .configure(|s| s.max_iters(left))
                .run();
            if let Some(e) = error.borrow().clone() {
                return Err(e.into());
            }
        }
    }
    let runs = runs.into_inner();
    let best = runs
        .iter()
        .enumerate()
        .filter(|(_, e)| balanced(e))
        .min_by(|a, b| a.1.delta_e_kwh.abs().total_cmp(&b.1.delta_e_kwh.abs()))
        .map(|(i, _)| i);
    let points: Vec<(f64, f64)> = runs.iter().map(|e| (e.delta_e_kwh, e.fuel_kg)).collect();
    let regression = fuel_at_zero_delta(&points);
    let (chosen, method) = match best {
        Some(i) => (i, "balanced"),
        None => (
            runs.iter()
                .enumerate()
                .min_by(|a, b| a.1.delta_e_kwh.abs().total_cmp(&b.1.delta_e_kwh.abs()))
                .map(|(i, _)| i)
                .unwrap_or(0),
            "corrected",
        ),
    };
    let c = &runs[chosen];
    let tol_kwh = a.balance_tolerance_pct * 0.01 * c.summary.energy_kwh.fuel;
    let fuel_certified_kg = match (method, regression) {
        ("corrected", Some((a0, _))) => a0,
        _ => c.fuel_kg,
    };
    let balance_ok = method == "balanced" || regression.is_some();
    println!(
        "  step 10    charge balance     {}  ({} runs; initial SOC {:.2} %: ΔE {:+.4} kWh, tolerance ±{:.4} kWh = {} % of {:.2} kWh fuel; ΔSOC {:+.2} %-points{})",
        verdict(balance_ok),
        runs.len(),
        c.soc0,
        c.delta_e_kwh,
        tol_kwh,
        a.balance_tolerance_pct,
        c.summary.energy_kwh.fuel,
        c.summary.hybrid.map(|h| h.soc_delta_pct).unwrap_or(0.0),
        if method == "corrected" {
            format!(", not reached: fuel corrected to ΔE = 0 by regression over the runs, {fuel_certified_kg:.4} kg")
        } else {
            String::new()
        }
    );

    // Step 9: cycle following of the chosen run.
    let tr = &c.result.trace;
    let band = match (
        tr.column("Cycle_TargetSpeed_kmh"),
        tr.column("Vehicle_Speed_kmh"),
    ) {
        (Some(t), Some(v)) => speed_band(
            &tr.time,
            t,
            v,
            tr.column("Driver_AccelPedal_pct"),
            a.speed_tolerance_kmh,
            a.speed_tolerance_s,
        ),
        _ => return Err("the run recorded no vehicle or target speed".into()),
    };
    let band_ok = band.violation_s <= a.max_band_violation_s;
    println!(
        "  step 9     cycle following    {}  ({:.1} s outside ±{} km/h / ±{} s, {} full-load samples exempt; limit {} s)",
        verdict(band_ok),
        band.violation_s,
        band.tolerance_kmh,
        band.tolerance_s,
        band.full_load_exempt,
        a.max_band_violation_s
    );

    // Step 11: the engine profile, from a 100 Hz recording of the chosen run.
    let mut p = params.clone();
    if let Some(b) = p.battery.as_mut() {
        b.initial_soc_pct = c.soc0;
    }
    let fine = RunConfig {
        record_hz: 100.0,
        record: Record::Signals(vec!["Engine_Speed_rpm".into(), "Engine_Torque_Nm".into()]),
        ..cfg.clone()
    };
    let fine_run = Simulation::new(&p, cycle.clone(), &fine)?.run();
    let out = a.out.clone().unwrap_or_else(|| {
        PathBuf::from("drivelab-out").join(format!(
            "{}-{}-hils",
            results::folder_name(&params.name),
            results::folder_name(&cycle.name)
        ))
    });
    let run_id = results::begin_run_files(&out)?;
    let p10 = engine_profile(&fine_run.trace, 10.0).ok_or("no engine signals recorded")?;
    let p1 = engine_profile(&fine_run.trace, 1.0).ok_or("no engine signals recorded")?;
    for (name, rows) in [
        ("engine_profile_10hz.csv", &p10),
        ("engine_profile_1hz.csv", &p1),
    ] {
        results::write_atomic(&out.join(name), |w| {
            writeln!(w, "time_s,engine_speed_rpm,engine_torque_nm")?;
            for r in rows.iter() {
                writeln!(w, "{:.3},{:.3},{:.3}", r[0], r[1], r[2])?;
            }
            Ok(())
        })?;
    }
    println!(
        "  step 11    engine profile          {}/engine_profile_10hz.csv ({} rows), engine_profile_1hz.csv ({} rows)",
        out.display(),
        p10.len(),
        p1.len()
    );

    // Step 12: fuel from the fuel map over the bench profile.
    let engine = params.engine.build()?;
    let fuel_map_kg: f64 = p10
        .iter()
        .map(|r| {
            let w = drivelab_core::units::RadPerSec(r[1] * RPM_TO_RADPS);
            let fr = engine.friction(w).0;
            // Fuelled: turning at or above the stall speed (below it the engine is stopped,
            // spinning down on its friction) with more torque than it takes to motor it.
            if r[1] >= params.engine.stall_speed_rpm && r[2] > -fr + 1e-9 {
                engine
                    .fuel_rate(w, drivelab_core::units::NewtonMeters(r[2]))
                    .0
                    .max(0.0)
                    * 0.1
            } else {
                0.0
            }
        })
        .sum();
    let km = c.summary.distance_km.max(1e-9);
    let l100 = |kg: f64| 100.0 * kg / params.fuel.density_kg_per_l / km;
    println!(
        "  step 12    fuel from the map       {:.4} kg over the 10 Hz profile ({:.2} l/100 km, CO2 {:.0} g/km); in the loop {:.4} kg",
        fuel_map_kg,
        l100(fuel_map_kg),
        fuel_map_kg * params.fuel.co2_kg_per_kg * 1000.0 / km,
        c.fuel_kg
    );

    // The conventional baseline.
    let conv = params.without_hybrid();
    let started = Instant::now();
    let conv_run = Simulation::new(&conv, cycle.clone(), &cfg)?.run();
    let conv_sum = summarize(
        &conv_run.trace,
        &crate::run_context(&conv, &cycle, &conv_run, started.elapsed().as_secs_f64()),
    );
    let saving = 100.0 * (1.0 - fuel_certified_kg / conv_sum.fuel_kg);
    println!(
        "  saving vs the same vehicle without its hybrid system: {:.1} % ({:.2} vs {:.2} l/100 km)",
        saving,
        l100(fuel_certified_kg),
        conv_sum.fuel_l_per_100km.unwrap_or(f64::NAN)
    );

    let passed = sil_ok && band_ok && balance_ok;
    let report = json!({
        "vehicle": params.name,
        "cycle": cycle.name,
        "verdict": if passed { "pass" } else { "fail" },
        "sil_check": { "passed": sil_ok, "energy_residual_pct": runs[first].summary.energy_residual_pct },
        "cycle_following": { "passed": band_ok, "band": band, "max_violation_s": a.max_band_violation_s },
        "charge_balance": {
            "passed": balance_ok,
            "method": method,
            "tolerance_pct_of_fuel_energy": a.balance_tolerance_pct,
            "tolerance_kwh": tol_kwh,
            "initial_soc_pct": c.soc0,
            "delta_e_kwh": c.delta_e_kwh,
            "soc_delta_pct": c.summary.hybrid.map(|h| h.soc_delta_pct),
            "runs": runs.iter().map(|e| json!({"initial_soc_pct": e.soc0, "delta_e_kwh": e.delta_e_kwh, "fuel_kg": e.fuel_kg})).collect::<Vec<_>>(),
            "regression": regression.map(|(a0, b)| json!({"fuel_at_zero_delta_e_kg": a0, "kg_per_kwh": b})),
        },
        "fuel": {
            "in_loop_kg": c.fuel_kg,
            "certified_kg": fuel_certified_kg,
            "certified_l_per_100km": l100(fuel_certified_kg),
            "from_map_over_profile_kg": fuel_map_kg,
            "co2_g_per_km": fuel_certified_kg * params.fuel.co2_kg_per_kg * 1000.0 / km,
        },
        "conventional_baseline": {
            "vehicle": conv.name,
            "fuel_kg": conv_sum.fuel_kg,
            "fuel_l_per_100km": conv_sum.fuel_l_per_100km,
            "hybrid_saving_pct": saving,
        },
    });
    // The summary, removed before the first file and written last, lists every file of the run.
    results::write_json(&out.join("hils.json"), &report)?;
    results::write_trace_csv(&out.join("timeseries.csv"), &c.result.trace)?;
    crate::write_vehicle_toml(&out, &p, &run_id)?;
    results::finish_run_files(
        &out,
        &serde_json::to_value(&c.summary)?,
        &run_id,
        &[
            "engine_profile_10hz.csv",
            "engine_profile_1hz.csv",
            "hils.json",
            "timeseries.csv",
            "vehicle.toml",
        ],
    )?;
    println!(
        "verdict: {}  ({}/hils.json, summary.json, timeseries.csv, vehicle.toml)",
        if passed { "PASS" } else { "FAIL" },
        out.display()
    );
    if passed {
        Ok(())
    } else {
        Err("the HILS procedure did not pass (see above)".into())
    }
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "pass"
    } else {
        "FAIL"
    }
}
