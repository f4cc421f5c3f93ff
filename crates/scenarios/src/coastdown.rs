//! Coast-down: roll out in neutral from a high to a low speed on a flat road and fit the road
//! load (SAE J2263 style).
//!
//! The vehicle starts at `from_kmh` in neutral, clutch open, brakes off, and coasts until
//! `to_kmh`. Each recorded deceleration `a_i` (central difference of the speed) gives a road-load
//! force `F_i = −m_eff·a_i`, where `m_eff = m + J_rot/r²` is the coasting mass (vehicle plus the
//! rotating parts still turning with the wheels). A least-squares fit
//! `F = F0 + F1·v + F2·v²` gives the road-load coefficients; the implied drag area is
//! `CdA = 2·F2/ρ` and the rolling coefficient `f = F0/(m·g)`.
//!
//! **Decision:** the 3×3 normal equations of the fit are solved here directly (Gaussian
//! elimination with pivoting): a regression of three coefficients does not justify a
//! linear-algebra dependency.

use drivelab_core::signal::Override;
use drivelab_core::units::KMH_TO_MPS;
use drivelab_core::CoreError;
use drivelab_sim::{RunConfig, VehicleParams};
use serde_json::json;

use crate::{constant_cycle, r6, simulation, Outcome};

/// Coast-down settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coastdown {
    /// Start speed, km/h.
    pub from_kmh: f64,
    /// End speed, km/h.
    pub to_kmh: f64,
}

impl Default for Coastdown {
    fn default() -> Self {
        Self {
            from_kmh: 80.0,
            to_kmh: 10.0,
        }
    }
}

/// Least-squares fit of `y = c0 + c1·x + c2·x²`.
pub fn fit_quadratic(x: &[f64], y: &[f64]) -> Option<[f64; 3]> {
    let mut a = [[0.0f64; 4]; 3];
    for (&xi, &yi) in x.iter().zip(y) {
        let p = [1.0, xi, xi * xi];
        for r in 0..3 {
            for c in 0..3 {
                a[r][c] += p[r] * p[c];
            }
            a[r][3] += p[r] * yi;
        }
    }
    for col in 0..3 {
        let piv = (col..3).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-300 {
            return None;
        }
        a.swap(col, piv);
        let pivot_row = a[col];
        for (r, row) in a.iter_mut().enumerate() {
            if r != col {
                let k = row[col] / pivot_row[col];
                for (x, p) in row.iter_mut().zip(pivot_row).skip(col) {
                    *x -= k * p;
                }
            }
        }
    }
    Some([a[0][3] / a[0][0], a[1][3] / a[1][1], a[2][3] / a[2][2]])
}

/// Runs the coast-down.
pub fn run(params: &VehicleParams, s: &Coastdown, base: &RunConfig) -> Result<Outcome, CoreError> {
    if !(s.from_kmh.is_finite()
        && s.to_kmh.is_finite()
        && s.to_kmh >= 0.0
        && s.from_kmh > s.to_kmh + 10.0)
    {
        return Err(CoreError::param(
            "coastdown speeds",
            format!("{} → {} km/h", s.from_kmh, s.to_kmh),
            "a start speed at least 10 km/h above an end speed ≥ 0",
        ));
    }
    let cycle = constant_cycle("coastdown", 0.0, 0.0, 3600.0)?;
    let mut cfg = base.clone();
    cfg.record = base.record.with(&["Vehicle_Speed_mps"]);
    let overrides = [
        ("GearboxCmd_Gear_1", Override::Constant(0.0)),
        ("ClutchCmd_Engage_pct", Override::Constant(0.0)),
        ("BrakesCmd_Torque_Nm", Override::Constant(0.0)),
    ];
    let mut sim = simulation(params, cycle.clone(), &cfg, &overrides)?;
    sim.start_rolling(0, s.from_kmh * KMH_TO_MPS)?;
    let speed = sim.vehicle.speed_id();
    let v_end = s.to_kmh * KMH_TO_MPS;
    while !sim.finished() && sim.vehicle.bus.get(speed) > v_end {
        sim.step();
    }
    if !sim.finished() {
        // One more recorded sample past the end speed, so the last interval is complete.
        sim.advance(1);
    }
    let c = sim.vehicle.chassis();
    let (m, g, rho) = (c.mass_kg, c.gravity, c.air_density);
    let r = sim.vehicle.wheel_radius();
    let m_eff = sim.vehicle.wheel_body_inertia() / (r * r);
    let run = sim.into_result();
    let t = &run.trace.time;
    let v = run.trace.column("Vehicle_Speed_mps").unwrap_or(&[]);
    let (mut xs, mut fs) = (Vec::new(), Vec::new());
    for i in 1..v.len().saturating_sub(1) {
        if v[i + 1] <= v_end || v[i - 1] <= 0.0 {
            continue;
        }
        let a = (v[i + 1] - v[i - 1]) / (t[i + 1] - t[i - 1]);
        xs.push(v[i]);
        fs.push(-m_eff * a);
    }
    let [f0, f1, f2] = fit_quadratic(&xs, &fs).ok_or_else(|| {
        CoreError::param(
            "coastdown",
            format!("{} samples", xs.len()),
            "enough samples to fit the road load",
        )
    })?;
    let duration = t.last().copied().unwrap_or(0.0) - t.first().copied().unwrap_or(0.0);
    let section = json!({
        "from_kmh": s.from_kmh,
        "to_kmh": s.to_kmh,
        "duration_s": r6(duration),
        "coasting_mass_kg": r6(m_eff),
        "f0_n": r6(f0),
        "f1_n_per_mps": r6(f1),
        "f2_n_per_mps2": r6(f2),
        "implied_cda_m2": r6(2.0 * f2 / rho),
        "implied_rolling_coeff": r6(f0 / (m * g)),
        "samples": xs.len(),
    });
    Ok(Outcome {
        name: "coastdown",
        run,
        cycle,
        section,
        also: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_fit_recovers_coefficients() {
        let x: Vec<f64> = (0..50).map(|i| i as f64 * 0.5).collect();
        let y: Vec<f64> = x.iter().map(|v| 700.0 + 3.0 * v + 3.36 * v * v).collect();
        let [a, b, c] = fit_quadratic(&x, &y).unwrap();
        assert!((a - 700.0).abs() < 1e-6 && (b - 3.0).abs() < 1e-6 && (c - 3.36).abs() < 1e-9);
    }
}
