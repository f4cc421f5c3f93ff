//! The engine's BSFC map as the report draws it: the map on a speed × torque grid, its
//! iso-lines, and a run's operating points binned on the same grid, weighted by time or fuel.
//!
//! * **Grid**: `nx` speeds from idle to the full-load curve's last speed (cell centres), `ny`
//!   torques at `(j + ½)/ny` of the curve's peak; BSFC `= ṁ_fuel / (T·ω)` in g/kWh, `None`
//!   above full load.
//! * **Iso-lines** by marching squares: in each cell with four defined corners, the points
//!   on the cell's edges where `ṁ_fuel − level·P` crosses zero (linear along an edge: the
//!   fuel rate is nearly affine in torque, where the BSFC is not), joined in pairs; a saddle's four crossings are joined edge 0–1 and 2–3. Levels sit at
//!   fixed fractions above the map's minimum (+1 %, +3 %, +6 %, +10 %, +15 %, +25 %, +40 %),
//!   rounded to whole g/kWh, as a calibration engineer reads a map.
//! * **Residence**: each recorded sample interval `[tₖ, tₖ₊₁]` with the engine delivering
//!   torque (> 0) puts its duration and the fuel burnt over it (`Engine_FuelMass_kg`'s
//!   increase) into the cell of the speed and torque at its end; intervals off the grid are
//!   counted apart, so time in cells + time off the grid = time under positive torque.

use drivelab_core::trace::Trace;
use drivelab_core::units::{NewtonMeters, RadPerSec};
use drivelab_sim::VehicleParams;
use serde_json::{json, Value};

/// Fractions above the map's minimum at which iso-lines are drawn.
const ISO_STEPS: &[f64] = &[0.01, 0.03, 0.06, 0.10, 0.15, 0.25, 0.40];

/// The BSFC map on its grid.
#[derive(Debug, Clone)]
pub struct BsfcGrid {
    /// Cell-centre speeds, rpm.
    pub speed_rpm: Vec<f64>,
    /// Cell-centre torques, N·m.
    pub torque_nm: Vec<f64>,
    /// `bsfc[i][j]` at `speed_rpm[i]`, `torque_nm[j]`, g/kWh (`None` above full load).
    pub bsfc: Vec<Vec<Option<f64>>>,
    /// The full-load curve (speed rpm, torque N·m).
    pub full_load: (Vec<f64>, Vec<f64>),
}

/// One iso-line: its level (g/kWh) and its segments `[[n₀, T₀], [n₁, T₁]]`.
pub type IsoLine = (f64, Vec<[[f64; 2]; 2]>);

impl BsfcGrid {
    /// The map of `p`'s engine on `nx × ny` cells (`None` where the engine does not build or
    /// its curve is empty).
    pub fn of(p: &VehicleParams, nx: usize, ny: usize) -> Option<Self> {
        let engine = p.engine.build().ok()?;
        let fl = &p.engine.full_load;
        let (n_lo, n_hi) = (p.engine.idle_speed_rpm, *fl.speed_rpm.last()?);
        let t_hi = fl.torque_nm.iter().copied().fold(0.0, f64::max);
        if nx < 2 || ny < 1 || n_hi <= n_lo || t_hi <= 0.0 {
            return None;
        }
        let speed_rpm: Vec<f64> = (0..nx)
            .map(|i| n_lo + (n_hi - n_lo) * i as f64 / (nx - 1) as f64)
            .collect();
        let torque_nm: Vec<f64> = (0..ny)
            .map(|j| t_hi * (j as f64 + 0.5) / ny as f64)
            .collect();
        let bsfc = speed_rpm
            .iter()
            .map(|&n| {
                let w = RadPerSec::from_rpm(n);
                let tmax = engine.max_torque(w).0;
                torque_nm
                    .iter()
                    .map(|&t| {
                        (t <= tmax && t > 0.0).then(|| {
                            let fuel_gph = engine.fuel_rate(w, NewtonMeters(t)).0 * 3.6e6;
                            fuel_gph / (t * w.0 / 1000.0)
                        })
                    })
                    .collect()
            })
            .collect();
        Some(Self {
            speed_rpm,
            torque_nm,
            bsfc,
            full_load: (fl.speed_rpm.clone(), fl.torque_nm.clone()),
        })
    }

    /// The lowest BSFC on the grid, g/kWh.
    pub fn minimum(&self) -> Option<f64> {
        self.bsfc
            .iter()
            .flatten()
            .flatten()
            .copied()
            .fold(None, |m, v| Some(m.map_or(v, |m: f64| m.min(v))))
    }

    /// The iso-lines at the levels of the module doc.
    pub fn iso_lines(&self) -> Vec<IsoLine> {
        let Some(lo) = self.minimum() else {
            return Vec::new();
        };
        let mut levels: Vec<f64> = ISO_STEPS.iter().map(|f| (lo * (1.0 + f)).round()).collect();
        levels.dedup();
        levels
            .into_iter()
            .map(|l| (l, self.contour(l)))
            .filter(|(_, s)| !s.is_empty())
            .collect()
    }

    /// Marching squares at `level`.
    pub fn contour(&self, level: f64) -> Vec<[[f64; 2]; 2]> {
        let (xs, ys) = (&self.speed_rpm, &self.torque_nm);
        let mut out = Vec::new();
        for i in 0..xs.len().saturating_sub(1) {
            for j in 0..ys.len().saturating_sub(1) {
                let c = [(i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1)];
                // The level set of `ṁ_fuel − level·P` (near-linear in torque), not of the
                // BSFC itself (hyperbolic in torque: linear interpolation of it misplaces the
                // low-load lines by a few per cent).
                let v: Option<Vec<f64>> = c
                    .iter()
                    .map(|&(a, b)| {
                        let p_kw = ys[b] * RadPerSec::from_rpm(xs[a]).0 / 1000.0;
                        self.bsfc[a][b].map(|x| (x - level) * p_kw)
                    })
                    .collect();
                let Some(v) = v else { continue };
                let level = 0.0;
                let mut pts: Vec<[f64; 2]> = Vec::with_capacity(4);
                for e in 0..4 {
                    let (a, b) = (e, (e + 1) % 4);
                    let (va, vb) = (v[a], v[b]);
                    if (va < level) != (vb < level) {
                        let f = (level - va) / (vb - va);
                        let (pa, pb) = (c[a], c[b]);
                        pts.push([
                            xs[pa.0] + f * (xs[pb.0] - xs[pa.0]),
                            ys[pa.1] + f * (ys[pb.1] - ys[pa.1]),
                        ]);
                    }
                }
                for pair in pts.chunks_exact(2) {
                    out.push([pair[0], pair[1]]);
                }
            }
        }
        out
    }

    /// The cell of speed `n` rpm and torque `t` N·m (`None` off the grid).
    fn cell(&self, n: f64, t: f64) -> Option<(usize, usize)> {
        let (xs, ys) = (&self.speed_rpm, &self.torque_nm);
        let dx = xs[1] - xs[0];
        let dy = ys[0] * 2.0;
        let i = ((n - xs[0]) / dx + 0.5).floor();
        let j = (t / dy).floor();
        (i >= 0.0 && j >= 0.0 && (i as usize) < xs.len() && (j as usize) < ys.len())
            .then_some((i as usize, j as usize))
    }

    /// Where a run's engine spent its time and fuel on this grid (see the module doc).
    pub fn residence(&self, trace: &Trace) -> Option<Residence> {
        let n = trace.column("Engine_Speed_rpm")?;
        let t = trace.column("Engine_Torque_Nm")?;
        let fuel = trace.column("Engine_FuelMass_kg");
        let (nx, ny) = (self.speed_rpm.len(), self.torque_nm.len());
        let mut r = Residence {
            time_s: vec![vec![0.0; ny]; nx],
            fuel_g: vec![vec![0.0; ny]; nx],
            off_grid_s: 0.0,
            off_grid_g: 0.0,
        };
        for k in 1..trace.time.len() {
            if t[k] <= 0.0 {
                continue;
            }
            let dt = trace.time[k] - trace.time[k - 1];
            let dm = fuel.map_or(0.0, |f| (f[k] - f[k - 1]) * 1000.0);
            match self.cell(n[k], t[k]) {
                Some((i, j)) => {
                    r.time_s[i][j] += dt;
                    r.fuel_g[i][j] += dm;
                }
                None => {
                    r.off_grid_s += dt;
                    r.off_grid_g += dm;
                }
            }
        }
        Some(r)
    }

    /// The map as the page's JSON (BSFC rounded to 0.1 g/kWh, null above full load).
    pub fn to_json(&self) -> Value {
        let cells: Vec<Vec<Value>> = self
            .bsfc
            .iter()
            .map(|col| {
                col.iter()
                    .map(|v| v.map_or(Value::Null, |x| json!((x * 10.0).round() / 10.0)))
                    .collect()
            })
            .collect();
        let iso: Vec<Value> = self
            .iso_lines()
            .into_iter()
            .map(|(l, segs)| json!({"level": l, "segments": segs}))
            .collect();
        json!({"speed_rpm": self.speed_rpm, "torque_nm": self.torque_nm, "bsfc_g_per_kwh": cells,
               "iso": iso, "full_load": {"speed_rpm": self.full_load.0, "torque_nm": self.full_load.1}})
    }
}

/// Time and fuel per cell of a [`BsfcGrid`], and what fell off it.
#[derive(Debug, Clone)]
pub struct Residence {
    pub time_s: Vec<Vec<f64>>,
    pub fuel_g: Vec<Vec<f64>>,
    pub off_grid_s: f64,
    pub off_grid_g: f64,
}

impl Residence {
    /// The page's JSON (seconds and grams rounded to 0.001).
    pub fn to_json(&self) -> Value {
        let r = |m: &Vec<Vec<f64>>| -> Vec<Vec<f64>> {
            m.iter()
                .map(|c| c.iter().map(|x| (x * 1000.0).round() / 1000.0).collect())
                .collect()
        };
        json!({"time_s": r(&self.time_s), "fuel_g": r(&self.fuel_g), "off_grid_s": self.off_grid_s, "off_grid_g": self.off_grid_g})
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelab_io::vehicle_file::load_vehicle;

    fn bus() -> (VehicleParams, BsfcGrid) {
        let p = load_vehicle("city-bus").unwrap();
        let g = BsfcGrid::of(&p, 48, 36).unwrap();
        (p, g)
    }

    /// Every iso-line point, evaluated on the engine's own fuel map, is at its level, and the
    /// levels rise from the minimum. To 1.5 %: the map is piecewise linear between its
    /// measured points, and the 48 × 36 grid (34 N·m rows) cuts across its kinks; the worst
    /// point is on the +40 % line at 1,800 rpm and 125 N·m (268 g/kWh for 271).
    #[test]
    fn iso_lines_lie_on_the_engine_map() {
        let (p, g) = bus();
        let engine = p.engine.build().unwrap();
        let lines = g.iso_lines();
        assert!(lines.len() >= 5, "{} levels", lines.len());
        let lo = g.minimum().unwrap();
        assert!((150.0..260.0).contains(&lo), "minimum {lo} g/kWh");
        let mut worst = 0.0f64;
        for (level, segs) in &lines {
            assert!(*level > lo && !segs.is_empty());
            for p in segs.iter().flatten() {
                let w = RadPerSec::from_rpm(p[0]);
                let bsfc =
                    engine.fuel_rate(w, NewtonMeters(p[1])).0 * 3.6e6 / (p[1] * w.0 / 1000.0);
                worst = worst.max((bsfc - level).abs() / level);
            }
        }
        assert!(worst < 0.015, "worst {:.2} % off its level", 100.0 * worst);
    }

    /// A fuel rate affine in power, `ṁ = A + B·P`, has iso-BSFC lines of constant power
    /// `P* = A/(level − B)`: every point of the contour has that power, to rounding.
    #[test]
    fn an_affine_fuel_rate_gives_iso_power_lines() {
        let (_, mut g) = bus();
        let (a, b) = (2000.0, 190.0);
        for (i, col) in g.bsfc.iter_mut().enumerate() {
            let w = RadPerSec::from_rpm(g.speed_rpm[i]).0;
            for (j, v) in col.iter_mut().enumerate() {
                let p_kw = g.torque_nm[j] * w / 1000.0;
                *v = Some(a / p_kw + b);
            }
        }
        let level = 220.0;
        let p_star = a / (level - b);
        let segs = g.contour(level);
        assert!(segs.len() > 10);
        for p in segs.iter().flatten() {
            let p_kw = p[1] * RadPerSec::from_rpm(p[0]).0 / 1000.0;
            assert!(
                (p_kw - p_star).abs() < 1e-9 * p_star,
                "{p:?}: {p_kw} kW, not {p_star}"
            );
        }
    }

    /// Time under positive torque is all in the cells or off the grid; the fuel too; and a
    /// sample lands in the cell whose centre is nearest.
    #[test]
    fn residence_keeps_every_second_and_gram() {
        let (_, g) = bus();
        let n_mid = g.speed_rpm[20];
        let t_mid = g.torque_nm[10];
        let tr = Trace {
            time: vec![0.0, 0.1, 0.3, 0.6, 1.0],
            names: vec![
                "Engine_Speed_rpm".into(),
                "Engine_Torque_Nm".into(),
                "Engine_FuelMass_kg".into(),
            ],
            columns: vec![
                vec![n_mid, n_mid, n_mid + 1.0, 100.0, n_mid],
                vec![t_mid, t_mid, t_mid, t_mid, -50.0],
                vec![0.0, 0.001, 0.002, 0.004, 0.004],
            ],
        };
        let r = g.residence(&tr).unwrap();
        let cells: f64 = r.time_s.iter().flatten().sum();
        assert!((r.time_s[20][10] - 0.3).abs() < 1e-12);
        assert!((cells - 0.3).abs() < 1e-12 && (r.off_grid_s - 0.3).abs() < 1e-12);
        let fuel: f64 = r.fuel_g.iter().flatten().sum();
        assert!((fuel - 2.0).abs() < 1e-9 && (r.off_grid_g - 2.0).abs() < 1e-9);
    }
}
