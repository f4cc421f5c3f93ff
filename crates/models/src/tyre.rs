//! Tyre: Pacejka's Magic Formula with load-dependent coefficients, combined slip, aligning
//! moment, relaxation lengths and rolling resistance over load.
//!
//! **Pure slip** (Magic Formula, 4-coefficient form):
//! `y(x) = D·sin(C·atan(B·x − E·(B·x − atan(B·x))))`, `B = BCD/(C·D)`.
//! The coefficients follow Bakker, Nyborg & Pacejka, SAE 870421 (1987), Tables 2–3, in their
//! units (F_z in kN, α in degrees, κ in per cent; forces in N, moment in N·m):
//! - lateral `D = a1·Fz² + a2·Fz`, `BCD = a3·sin(a4·atan(a5·Fz))`, `E = a6·Fz² + a7·Fz + a8`;
//! - longitudinal `D = b1·Fz² + b2·Fz`, `BCD = (b3·Fz² + b4·Fz)·e^(−b5·Fz)`, `E = b6·Fz² + b7·Fz + b8`;
//! - aligning moment as the longitudinal form with `c1..c8`.
//!
//! The road's friction `μ` scales the peaks `D` (μ = 1 is the tyre's own dry road) and keeps the
//! slip stiffness `BCD`, so a wet road peaks lower and at a smaller slip.
//!
//! **Sign conventions** (ISO 8855 axes: x forward, y left, z up, in the wheel's plane):
//! - `κ = (ω·r − v_x)/|v_x|` > 0 drives, giving F_x > 0;
//! - `α = −atan(v_y/|v_x|)` > 0 when the contact patch slides rightwards, giving F_y > 0 (left);
//! - the aligning moment turns the wheel towards its direction of travel: M_z < 0 for α > 0.
//!
//! **Combined slip** by normalised slip: each direction's slip is divided by its own peak slip,
//! `n = √((κ/κ_pk)² + (tanα/α_pk)²)`, and each curve is evaluated at `n` times its peak slip and
//! shared by the direction cosines. Pure slip gives back the pure curves, and
//! `(F_x/D_x)² + (F_y/D_y)² ≤ 1` holds always, so the force never leaves the friction ellipse.
//!
//! **Relaxation** (first-order carcass lag): `σ·ds/dt + max(|v_x|, v_min)·s = slip velocity`, for
//! `s = κ` (slip velocity `ω·r − v_x`) and `s = tan α` (slip velocity `−v_y`). In steady state it
//! gives the slips above; at low speed it stays finite where the slip quotients are singular.
//!
//! **Rolling resistance** `F_rr = f_r·F_z·(F_z/F_z,nom)^(β−1)` (ISO 28580's load exponent β).
//!
//! Key decision: validation evaluates the coefficient polynomials over the whole load range the
//! tyre is rated for (0.1–2.5 × nominal) and refuses sets whose peak, stiffness, shape or
//! curvature leave the physical domain anywhere in it, so a run cannot meet a broken curve.

use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

/// Slip speed floor of the slip quotients and the relaxation decay, m/s.
pub const V_MIN_MPS: f64 = 0.5;

/// Tyre data as a car file gives it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TyreParams {
    /// Lateral coefficients a1..a8 (SAE 870421 units).
    pub lateral_a: [f64; 8],
    /// Longitudinal coefficients b1..b8.
    pub longitudinal_b: [f64; 8],
    /// Aligning-moment coefficients c1..c8.
    pub aligning_c: [f64; 8],
    /// Shape factors C (lateral, longitudinal, aligning).
    #[serde(default = "default_shape")]
    pub shape_c: [f64; 3],
    /// Nominal wheel load, N (the load range checked is 0.1–2.5 × this).
    pub nominal_load_n: f64,
    /// Longitudinal relaxation length, m.
    pub relaxation_longitudinal_m: f64,
    /// Lateral relaxation length, m.
    pub relaxation_lateral_m: f64,
    /// Rolling-resistance coefficient at the nominal load.
    pub rolling_resistance: f64,
    /// Load exponent β of the rolling resistance (1 = proportional to load).
    #[serde(default = "default_beta")]
    pub rolling_load_exponent: f64,
}

fn default_shape() -> [f64; 3] {
    [1.30, 1.65, 2.40]
}

fn default_beta() -> f64 {
    0.9
}

impl TyreParams {
    /// Bakker, Nyborg & Pacejka (1987) passenger-car tyre on a dry road, 4 kN nominal load;
    /// relaxation lengths and rolling resistance are drivelab's typical values for a car tyre.
    pub fn bakker_1987() -> Self {
        TyreParams {
            lateral_a: [-22.1, 1011.0, 1078.0, 1.82, 0.208, 0.000, -0.354, 0.707],
            longitudinal_b: [-21.3, 1144.0, 49.6, 226.0, 0.069, -0.006, 0.056, 0.486],
            aligning_c: [-2.72, -2.28, -1.86, -2.73, 0.110, -0.070, 0.643, -4.04],
            shape_c: default_shape(),
            nominal_load_n: 4000.0,
            relaxation_longitudinal_m: 0.15,
            relaxation_lateral_m: 0.45,
            rolling_resistance: 0.011,
            rolling_load_exponent: 0.9,
        }
    }

    /// Validates the set (field names are prefixed with `prefix`) and builds the tyre.
    pub fn build(&self, prefix: &str) -> Result<Tyre, CoreError> {
        let f = |k: &str| format!("{prefix}.{k}");
        for (k, v) in [
            ("nominal_load_n", self.nominal_load_n),
            ("relaxation_longitudinal_m", self.relaxation_longitudinal_m),
            ("relaxation_lateral_m", self.relaxation_lateral_m),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(CoreError::param(f(k), v, "a positive finite number"));
            }
        }
        if !(self.rolling_resistance.is_finite() && (0.0..0.1).contains(&self.rolling_resistance)) {
            return Err(CoreError::param(
                f("rolling_resistance"),
                self.rolling_resistance,
                "a coefficient in [0, 0.1)",
            ));
        }
        if !(self.rolling_load_exponent.is_finite()
            && (0.5..=1.5).contains(&self.rolling_load_exponent))
        {
            return Err(CoreError::param(
                f("rolling_load_exponent"),
                self.rolling_load_exponent,
                "an exponent in [0.5, 1.5]",
            ));
        }
        for (i, c) in self.shape_c.iter().enumerate() {
            let (lo, hi) = if i == 2 { (1.0, 3.0) } else { (1.0, 2.0) };
            if !(c.is_finite() && *c > lo && *c < hi) {
                return Err(CoreError::param(
                    format!("{}[{i}]", f("shape_c")),
                    c,
                    format!(
                        "a shape factor in ({lo}, {hi}) (outside it the curve has no peak or turns back through zero)"
                    ),
                ));
            }
        }
        let tyre = Tyre {
            a: self.lateral_a,
            b: self.longitudinal_b,
            c: self.aligning_c,
            shape: self.shape_c,
            relax_x: self.relaxation_longitudinal_m,
            relax_y: self.relaxation_lateral_m,
            f_rr: self.rolling_resistance,
            beta: self.rolling_load_exponent,
            fz_nom: self.nominal_load_n,
            grid: Vec::new(),
            avx2: has_avx2(),
        };
        for (name, arr) in [
            ("lateral_a", &self.lateral_a),
            ("longitudinal_b", &self.longitudinal_b),
            ("aligning_c", &self.aligning_c),
        ] {
            if let Some(i) = arr.iter().position(|v| !v.is_finite()) {
                return Err(CoreError::param(
                    format!("{}[{i}]", f(name)),
                    arr[i],
                    "a finite number",
                ));
            }
        }
        for k in 1..=25 {
            let fz = self.nominal_load_n * 0.1 * k as f64;
            let lat = tyre.lateral(fz, 1.0);
            let lon = tyre.longitudinal(fz, 1.0);
            for (name, c) in [("lateral_a", lat), ("longitudinal_b", lon)] {
                let what = format!("{} at F_z = {:.0} N", f(name), fz);
                if !(c.d > 0.0 && c.d / fz < 3.0) {
                    return Err(CoreError::param(
                        what,
                        format!("peak {:.1} N", c.d),
                        "a peak force between 0 and 3 × F_z (the coefficients give a non-physical curve)",
                    ));
                }
                if c.b.is_nan() || c.b <= 0.0 {
                    return Err(CoreError::param(
                        what,
                        format!("stiffness factor B = {:.4}", c.b),
                        "a positive slip stiffness (the force must rise with slip)",
                    ));
                }
                if c.e >= 1.0 {
                    return Err(CoreError::param(
                        what,
                        format!("curvature E = {:.3}", c.e),
                        "E < 1 (with E ≥ 1 the curve turns back and changes sign at large slip)",
                    ));
                }
            }
        }
        let mut tyre = tyre;
        let nodes = (3.0 * self.nominal_load_n / GRID_STEP_N).ceil() as usize + 2;
        tyre.grid = (0..nodes)
            .map(|k| {
                let fz = (k as f64 * GRID_STEP_N).max(1.0);
                let mut row = [0.0; 12];
                for (j, c) in [
                    tyre.longitudinal(fz, 1.0),
                    tyre.lateral(fz, 1.0),
                    tyre.aligning(fz, 1.0),
                ]
                .iter()
                .enumerate()
                {
                    row[4 * j..4 * j + 4].copy_from_slice(&[c.d, c.b, c.e, c.peak_slip_fast()]);
                }
                // The peaks at no load are zero (the node sits at 0 N: shapes and stiffness
                // per unit peak come from 1 N, but a peak taken at 1 N would put the
                // interpolated peak below 50 N above the exact one, outside the friction
                // ellipse).
                if k == 0 {
                    row[0] = 0.0;
                    row[4] = 0.0;
                    row[8] = 0.0;
                }
                // The aligning curve's peak slip is not used: its slot holds the rolling force.
                row[11] = if k == 0 {
                    0.0
                } else {
                    tyre.rolling_force_exact(fz)
                };
                row
            })
            .collect();
        Ok(tyre)
    }
}

/// One pure-slip curve's coefficients at a given load (slip in the curve's own units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Curve {
    pub b: f64,
    pub c: f64,
    pub d: f64,
    pub e: f64,
    /// Slip unit of the curve in SI slip (100 for per cent, 180/π for degrees).
    pub per_si: f64,
}

impl Curve {
    /// The curve's value at slip `x` in SI units (unit slip or radians).
    #[inline]
    pub fn eval(&self, x_si: f64) -> f64 {
        let bx = self.b * x_si * self.per_si;
        self.d * fast_sin(self.c * fast_atan(bx - self.e * (bx - fast_atan(bx))))
    }

    /// Slip stiffness at the origin, N per SI slip unit.
    pub fn stiffness(&self) -> f64 {
        self.b * self.c * self.d * self.per_si
    }

    /// The slip (SI units) at which the curve peaks: where `C·atan(…) = π/2`.
    pub fn peak_slip(&self) -> f64 {
        // Solve B·x − E(B·x − atan(B·x)) = tan(π/(2C)) for B·x by Newton (monotonic in x for E < 1).
        let target = (std::f64::consts::FRAC_PI_2 / self.c).tan();
        let mut u = target;
        for _ in 0..30 {
            let g = u - self.e * (u - u.atan()) - target;
            let dg = 1.0 - self.e * (1.0 - 1.0 / (1.0 + u * u));
            let step = g / dg;
            u -= step;
            if step.abs() < 1e-12 * (1.0 + u.abs()) {
                break;
            }
        }
        u / (self.b * self.per_si)
    }
}

/// Forces and moment of one tyre, N and N·m, in the wheel's axes.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TyreForces {
    pub fx: f64,
    pub fy: f64,
    pub mz: f64,
}

/// A built tyre (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Tyre {
    a: [f64; 8],
    b: [f64; 8],
    c: [f64; 8],
    shape: [f64; 3],
    pub relax_x: f64,
    pub relax_y: f64,
    f_rr: f64,
    beta: f64,
    fz_nom: f64,
    /// Load-dependent coefficients at μ = 1 on a grid of `GRID_STEP_N`: per node
    /// [D, B, E, peak slip] longitudinal, lateral, aligning.
    grid: Vec<[f64; 12]>,
    /// The CPU has AVX2 and FMA (checked once, at build): `forces4` uses them.
    avx2: bool,
}

/// Spacing of the coefficient grid, N (nodes at whole multiples; exact there).
const GRID_STEP_N: f64 = 50.0;

const DEG_PER_RAD: f64 = 180.0 / std::f64::consts::PI;

impl Tyre {
    /// Lateral curve at load `fz` [N] on a road of friction `mu`.
    pub fn lateral(&self, fz: f64, mu: f64) -> Curve {
        let k = fz * 1e-3;
        let a = &self.a;
        let c = self.shape[0];
        let d = (a[0] * k * k + a[1] * k) * mu;
        let bcd = a[2] * (a[3] * (a[4] * k).atan()).sin();
        Curve {
            b: bcd / (c * d),
            c,
            d,
            e: a[5] * k * k + a[6] * k + a[7],
            per_si: DEG_PER_RAD,
        }
    }

    /// Longitudinal curve at load `fz` [N] on a road of friction `mu`.
    pub fn longitudinal(&self, fz: f64, mu: f64) -> Curve {
        let k = fz * 1e-3;
        let b = &self.b;
        let c = self.shape[1];
        let d = (b[0] * k * k + b[1] * k) * mu;
        let bcd = (b[2] * k * k + b[3] * k) * (-b[4] * k).exp();
        Curve {
            b: bcd / (c * d),
            c,
            d,
            e: b[5] * k * k + b[6] * k + b[7],
            per_si: 100.0,
        }
    }

    /// Aligning-moment curve at load `fz` [N] (positive peak; the sign is applied in `forces`).
    pub fn aligning(&self, fz: f64, mu: f64) -> Curve {
        let k = fz * 1e-3;
        let c = &self.c;
        let shape = self.shape[2];
        let d = ((c[0] * k * k + c[1] * k) * mu).abs();
        let bcd = ((c[2] * k * k + c[3] * k) * (-c[4] * k).exp()).abs();
        Curve {
            b: if d > 0.0 { bcd / (shape * d) } else { 0.0 },
            c: shape,
            d,
            e: c[5] * k * k + c[6] * k + c[7],
            per_si: DEG_PER_RAD,
        }
    }

    /// The three curves at load `fz` [N] and friction `mu`, from the coefficient grid (linear
    /// between nodes 50 N apart; the polynomials themselves beyond it).
    #[inline]
    fn curves(&self, fz: f64, mu: f64) -> [Curve; 3] {
        let x = fz / GRID_STEP_N;
        let k = x as usize;
        if k + 1 >= self.grid.len() {
            return [
                self.longitudinal(fz, mu),
                self.lateral(fz, mu),
                self.aligning(fz, mu),
            ];
        }
        let f = x - k as f64;
        let (g0, g1) = (&self.grid[k], &self.grid[k + 1]);
        let v = |i: usize| g0[i] + f * (g1[i] - g0[i]);
        let per = [100.0, DEG_PER_RAD, DEG_PER_RAD];
        std::array::from_fn(|j| Curve {
            d: v(4 * j) * mu,
            b: v(4 * j + 1) / mu,
            c: [self.shape[1], self.shape[0], self.shape[2]][j],
            e: v(4 * j + 2),
            per_si: per[j],
        })
    }

    /// Peak slips (SI) of the longitudinal and lateral curves at `fz`, `mu`.
    #[inline]
    fn peak_slips(&self, fz: f64, mu: f64) -> (f64, f64) {
        let x = fz / GRID_STEP_N;
        let k = x as usize;
        if k + 1 >= self.grid.len() {
            return (
                self.longitudinal(fz, mu).peak_slip_fast(),
                self.lateral(fz, mu).peak_slip_fast(),
            );
        }
        let f = x - k as f64;
        let (g0, g1) = (&self.grid[k], &self.grid[k + 1]);
        (
            (g0[3] + f * (g1[3] - g0[3])) * mu,
            (g0[7] + f * (g1[7] - g0[7])) * mu,
        )
    }

    /// Forces at longitudinal slip `kappa` and lateral slip `tan_alpha` (tan of the slip angle),
    /// under load `fz` [N] (none when the wheel is off the ground), on a road of friction `mu`.
    /// The aligning moment takes the lateral force's combined-slip share, as F_y does.
    #[inline]
    pub fn forces(&self, kappa: f64, tan_alpha: f64, fz: f64, mu: f64) -> TyreForces {
        if fz <= 0.0 {
            return TyreForces::default();
        }
        let [lon, lat, mzc] = self.curves(fz, mu);
        let (kx, ky) = self.peak_slips(fz, mu);
        let alpha = fast_atan(tan_alpha);
        let sx = kappa / kx;
        let sy = alpha / ky;
        let n = (sx * sx + sy * sy).sqrt();
        if n < 1e-12 {
            return TyreForces::default();
        }
        let (cx, cy) = (sx / n, sy / n);
        TyreForces {
            fx: lon.eval(n * kx) * cx,
            fy: lat.eval(n * ky) * cy,
            mz: -mzc.eval(n * ky) * cy,
        }
    }

    /// `forces` for four wheels at once: the same numbers, computed lane by lane so that the
    /// four independent atan/sin chains overlap (or vectorise) instead of running in series.
    /// Returns (F_x, F_y, M_z) per wheel.
    #[inline]
    pub fn forces4(
        &self,
        kappa: &[f64; 4],
        tan_alpha: &[f64; 4],
        fz: &[f64; 4],
        mu: f64,
    ) -> ([f64; 4], [f64; 4], [f64; 4]) {
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the CPU reports AVX2 and FMA.
            return unsafe { self.forces4_avx2(kappa, tan_alpha, fz, mu) };
        }
        self.forces4_lanes(kappa, tan_alpha, fz, mu)
    }

    /// `forces4_lanes` compiled for AVX2 + FMA: the four lanes in one register.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn forces4_avx2(
        &self,
        kappa: &[f64; 4],
        tan_alpha: &[f64; 4],
        fz: &[f64; 4],
        mu: f64,
    ) -> ([f64; 4], [f64; 4], [f64; 4]) {
        self.forces4_lanes(kappa, tan_alpha, fz, mu)
    }

    #[inline(always)]
    fn forces4_lanes(
        &self,
        kappa: &[f64; 4],
        tan_alpha: &[f64; 4],
        fz: &[f64; 4],
        mu: f64,
    ) -> ([f64; 4], [f64; 4], [f64; 4]) {
        // Per-lane coefficients from the load grid: [D, B, E] per curve, then the peak slips.
        let mut co = [[0.0f64; 4]; 11];
        let inv_mu = 1.0 / mu;
        for l in 0..4 {
            let f = fz[l].max(0.0);
            let x = f / GRID_STEP_N;
            let k = x as usize;
            let mut row = [0.0f64; 12];
            if k + 1 < self.grid.len() {
                let w = x - k as f64;
                let (g0, g1) = (&self.grid[k], &self.grid[k + 1]);
                for i in 0..12 {
                    row[i] = g0[i] + w * (g1[i] - g0[i]);
                }
            } else {
                let c = [
                    self.longitudinal(f, 1.0),
                    self.lateral(f, 1.0),
                    self.aligning(f, 1.0),
                ];
                for (j, c) in c.iter().enumerate() {
                    row[4 * j..4 * j + 4].copy_from_slice(&[c.d, c.b, c.e, c.peak_slip_fast()]);
                }
            }
            let on_mu = if fz[l] > 0.0 { mu } else { 0.0 };
            for j in 0..3 {
                co[3 * j][l] = row[4 * j] * on_mu;
                co[3 * j + 1][l] = row[4 * j + 1] * inv_mu;
                co[3 * j + 2][l] = row[4 * j + 2];
            }
            co[9][l] = (row[3] * mu).max(1e-6);
            co[10][l] = (row[7] * mu).max(1e-6);
        }
        let alpha = atan4(tan_alpha);
        let mut xl = [0.0; 4];
        let mut xa = [0.0; 4];
        let mut cx = [0.0; 4];
        let mut cy = [0.0; 4];
        for l in 0..4 {
            let sx = kappa[l] / co[9][l];
            let sy = alpha[l] / co[10][l];
            let n = (sx * sx + sy * sy).sqrt();
            let inv = if n > 1e-12 { 1.0 / n } else { 0.0 };
            cx[l] = sx * inv;
            cy[l] = sy * inv;
            xl[l] = n * co[9][l] * 100.0;
            xa[l] = n * co[10][l] * DEG_PER_RAD;
        }
        let [c_lat, c_lon, c_mz] = self.shape;
        let fx = mf4(&co[0], &co[1], c_lon, &co[2], &xl);
        let fy = mf4(&co[3], &co[4], c_lat, &co[5], &xa);
        let mz = mf4(&co[6], &co[7], c_mz, &co[8], &xa);
        let (mut ox, mut oy, mut om) = ([0.0; 4], [0.0; 4], [0.0; 4]);
        for l in 0..4 {
            ox[l] = fx[l] * cx[l];
            oy[l] = fy[l] * cy[l];
            om[l] = -mz[l] * cy[l];
        }
        (ox, oy, om)
    }

    /// Rolling-resistance force at load `fz` [N] (magnitude; it opposes the rolling).
    #[inline]
    pub fn rolling_force(&self, fz: f64) -> f64 {
        if fz <= 0.0 {
            return 0.0;
        }
        let x = fz / GRID_STEP_N;
        let k = x as usize;
        if k + 1 < self.grid.len() {
            let f = x - k as f64;
            return self.grid[k][11] + f * (self.grid[k + 1][11] - self.grid[k][11]);
        }
        self.rolling_force_exact(fz)
    }

    fn rolling_force_exact(&self, fz: f64) -> f64 {
        self.f_rr * fz * (fz / self.fz_nom).powf(self.beta - 1.0)
    }
}

impl Curve {
    /// Peak slip in closed form for E = 0 corrected by one Newton step; used in the step, where
    /// it only scales the combined-slip normalisation (pure slip is exact whatever it returns).
    #[inline]
    fn peak_slip_fast(&self) -> f64 {
        let target = (std::f64::consts::FRAC_PI_2 / self.c).tan();
        let mut u = target;
        let g = u - self.e * (u - u.atan()) - target;
        let dg = 1.0 - self.e * (1.0 - 1.0 / (1.0 + u * u));
        u -= g / dg;
        (u / (self.b * self.per_si)).max(1e-6)
    }
}

/// `atan` to within 2·10⁻⁸ rad: Abramowitz & Stegun 4.4.49 on [0, 1], `π/2 − atan(1/x)` beyond.
/// Hand-rolled on purpose: the step evaluates ~40 of these, and libm's exact `atan` would
/// be most of the car's cost.
#[inline(always)]
pub fn fast_atan(x: f64) -> f64 {
    let ax = x.abs();
    let (t, flip) = if ax > 1.0 {
        (1.0 / ax, true)
    } else {
        (ax, false)
    };
    let t2 = t * t;
    let p = 1.0
        + t2 * (-0.333_331_452_8
            + t2 * (0.199_935_508_5
                + t2 * (-0.142_088_994_4
                    + t2 * (0.106_562_639_3
                        + t2 * (-0.075_289_640_0
                            + t2 * (0.042_909_613_8
                                + t2 * (-0.016_165_736_7 + t2 * 0.002_866_225_7)))))));
    let a = t * p;
    let a = if flip {
        std::f64::consts::FRAC_PI_2 - a
    } else {
        a
    };
    a.copysign(x)
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The Magic Formula on four lanes: `D·sin(C·atan(B·x − E·(B·x − atan(B·x))))`, x in the
/// curve's own slip units.
#[inline(always)]
fn mf4(d: &[f64; 4], b: &[f64; 4], c: f64, e: &[f64; 4], x: &[f64; 4]) -> [f64; 4] {
    let mut bx = [0.0; 4];
    for l in 0..4 {
        bx[l] = b[l] * x[l];
    }
    let a1 = atan4(&bx);
    let mut arg = [0.0; 4];
    for l in 0..4 {
        arg[l] = bx[l] - e[l] * (bx[l] - a1[l]);
    }
    let a2 = atan4(&arg);
    let mut y = [0.0; 4];
    for l in 0..4 {
        y[l] = d[l] * fast_sin(c * a2[l]);
    }
    y
}

/// `fast_atan` on four lanes (the same arithmetic, lane by lane, so the chains overlap).
#[inline(always)]
fn atan4(x: &[f64; 4]) -> [f64; 4] {
    let mut out = [0.0; 4];
    for l in 0..4 {
        out[l] = fast_atan(x[l]);
    }
    out
}

/// `sin` on |x| ≤ 3π/2 (the Magic Formula's range for C < 3) to within 10⁻⁹: reflection to
/// [−π/2, π/2] and the Taylor series to x¹⁵.
#[inline(always)]
pub fn fast_sin(x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let y = if x > FRAC_PI_2 {
        PI - x
    } else if x < -FRAC_PI_2 {
        -PI - x
    } else {
        x
    };
    let y2 = y * y;
    y * (1.0
        + y2 * (-1.0 / 6.0
            + y2 * (1.0 / 120.0
                + y2 * (-1.0 / 5040.0
                    + y2 * (1.0 / 362_880.0
                        + y2 * (-1.0 / 39_916_800.0
                            + y2 * (1.0 / 6_227_020_800.0 - y2 / 1_307_674_368_000.0)))))))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn tyre() -> Tyre {
        TyreParams::bakker_1987().build("tyre").unwrap()
    }

    #[test]
    fn coefficients_match_the_published_table() {
        // SAE 870421 evaluated (reference table): D_y, C_α, D_x, C_κ at 2, 4, 6, 8 kN.
        let t = tyre();
        let rows = [
            (2.0, 1933.6, 40_610.0, 2202.8, 56_656.0),
            (4.0, 3690.4, 58_862.0, 4235.2, 128_816.0),
            (6.0, 5270.4, 61_659.0, 6097.2, 207_660.0),
            (8.0, 6673.6, 58_947.0, 7788.8, 286_885.0),
        ];
        for (kn, dy, ca, dx, ck) in rows {
            let lat = t.lateral(kn * 1e3, 1.0);
            let lon = t.longitudinal(kn * 1e3, 1.0);
            assert!((lat.d - dy).abs() < 0.05, "{kn} kN: D_y {}", lat.d);
            assert!(
                (lat.stiffness() - ca).abs() / ca < 2e-4,
                "{kn}: C_α {}",
                lat.stiffness()
            );
            assert!((lon.d - dx).abs() < 0.05, "{kn}: D_x {}", lon.d);
            assert!(
                (lon.stiffness() - ck).abs() / ck < 2e-4,
                "{kn}: C_κ {}",
                lon.stiffness()
            );
        }
        // Peak slips at 4 kN: 9.35° lateral, 10.4 % longitudinal.
        let lat = t.lateral(4000.0, 1.0);
        assert!((lat.peak_slip().to_degrees() - 9.35).abs() < 0.05);
        assert!((t.longitudinal(4000.0, 1.0).peak_slip() - 0.104).abs() < 0.001);
    }

    #[test]
    fn hand_computed_points() {
        // 4 kN, α = 2°: B_y·α = 0.2141·2 = 0.4282 (B from BCD/(C·D) = 1027.36/(1.3·3690.4)).
        let t = tyre();
        let lat = t.lateral(4000.0, 1.0);
        let bcd_deg = 1078.0 * (1.82 * (0.208f64 * 4.0).atan()).sin();
        let b = bcd_deg / (1.3 * 3690.4);
        let e = -0.354 * 4.0 + 0.707;
        let x = b * 2.0;
        let by_hand = 3690.4 * (1.3 * (x - e * (x - x.atan())).atan()).sin();
        let f = t.forces(0.0, 2f64.to_radians().tan(), 4000.0, 1.0);
        assert!((f.fy - by_hand).abs() < 1e-3, "{} vs {by_hand}", f.fy);
        assert!((lat.eval(2f64.to_radians()) - by_hand).abs() < 1e-3);
        assert!(f.fx.abs() < 1e-9 && f.mz < 0.0);
        // 4 kN, κ = 5 %: pure longitudinal.
        let bcd = (49.6 * 16.0 + 226.0 * 4.0) * (-0.069f64 * 4.0).exp();
        let bx = bcd / (1.65 * 4235.2) * 5.0;
        let ex = -0.006 * 16.0 + 0.056 * 4.0 + 0.486;
        let by_hand = 4235.2 * (1.65 * (bx - ex * (bx - bx.atan())).atan()).sin();
        let f = t.forces(0.05, 0.0, 4000.0, 1.0);
        assert!((f.fx - by_hand).abs() < 1e-3 && f.fy.abs() < 1e-9);
        // Odd in both slips.
        let g = t.forces(-0.05, 0.0, 4000.0, 1.0);
        assert!((g.fx + f.fx).abs() < 1e-9);
    }

    #[test]
    fn wet_road_peaks_lower_with_the_same_stiffness() {
        let t = tyre();
        let dry = t.lateral(4000.0, 1.0);
        let wet = t.lateral(4000.0, 0.6);
        assert!((wet.d - 0.6 * dry.d).abs() < 1e-9);
        assert!((wet.stiffness() - dry.stiffness()).abs() < 1e-6);
        assert!(wet.peak_slip() < dry.peak_slip());
    }

    #[test]
    fn non_physical_coefficients_are_refused_by_name() {
        let mut p = TyreParams::bakker_1987();
        p.lateral_a[7] = 1.6; // E ≥ 1
        let e = p.build("car.tyre_front").unwrap_err().to_string();
        assert!(
            e.contains("car.tyre_front.lateral_a") && e.contains("E < 1"),
            "{e}"
        );
        let mut p = TyreParams::bakker_1987();
        p.longitudinal_b[1] = -1144.0; // negative peak
        let e = p.build("tyre").unwrap_err().to_string();
        assert!(e.contains("longitudinal_b") && e.contains("peak"), "{e}");
        let mut p = TyreParams::bakker_1987();
        p.shape_c[0] = 2.3;
        assert!(p
            .build("tyre")
            .unwrap_err()
            .to_string()
            .contains("shape_c[0]"));
        let mut p = TyreParams::bakker_1987();
        p.relaxation_lateral_m = -0.1;
        assert!(p.build("tyre").is_err());
    }

    #[test]
    fn fast_functions_match_libm() {
        for k in -20_000..=20_000 {
            let x = k as f64 * 1e-3;
            assert!((fast_atan(x) - x.atan()).abs() < 3e-8, "atan {x}");
            let big = x * 1e3;
            assert!((fast_atan(big) - big.atan()).abs() < 3e-8, "atan {big}");
            let a = k as f64 / 20_000.0 * 1.5 * std::f64::consts::PI;
            assert!((fast_sin(a) - a.sin()).abs() < 1e-9, "sin {a}");
        }
    }

    #[test]
    fn rolling_resistance_over_load() {
        let t = tyre();
        assert!((t.rolling_force(4000.0) - 44.0).abs() < 1e-9);
        assert!((t.rolling_force(4025.0) - t.rolling_force_exact(4025.0)).abs() < 1e-4);
        // Sub-proportional: at twice the load, 2^0.9 times the force.
        assert!((t.rolling_force(8000.0) / 44.0 - 2f64.powf(0.9)).abs() < 1e-9);
        assert_eq!(t.rolling_force(-5.0), 0.0);
    }

    proptest! {
        #[test]
        fn four_wheels_at_once_give_the_single_wheel_forces(
            k in proptest::array::uniform4(-1.0f64..1.0), a in proptest::array::uniform4(-1.2f64..1.2),
            fz in proptest::array::uniform4(-500.0f64..14000.0), mu in 0.2f64..1.2
        ) {
            let t = tyre();
            let ta = a.map(f64::tan);
            let (fx, fy, mz) = t.forces4(&k, &ta, &fz, mu);
            for l in 0..4 {
                let one = t.forces(k[l], ta[l], fz[l], mu);
                let tol = 1e-9 * (1.0 + fz[l].abs());
                prop_assert!((one.fx - fx[l]).abs() < tol && (one.fy - fy[l]).abs() < tol && (one.mz - mz[l]).abs() < tol,
                    "lane {l}: {one:?} vs {} {} {}", fx[l], fy[l], mz[l]);
            }
        }

        #[test]
        fn forces_stay_inside_the_friction_ellipse(
            kappa in -2.0f64..2.0, alpha in -1.4f64..1.4, fz in 0.0f64..9000.0, mu in 0.1f64..1.2
        ) {
            let t = tyre();
            let f = t.forces(kappa, alpha.tan(), fz, mu);
            prop_assert!(f.fx.is_finite() && f.fy.is_finite() && f.mz.is_finite());
            let dx = t.longitudinal(fz.max(1.0), mu).d;
            let dy = t.lateral(fz.max(1.0), mu).d;
            if fz > 0.0 {
                let ell = (f.fx / dx).powi(2) + (f.fy / dy).powi(2);
                prop_assert!(ell <= 1.0 + 1e-9, "ellipse {ell}");
                let mu_max = dx.max(dy) / fz;
                prop_assert!(f.fx.hypot(f.fy) <= mu_max * fz * (1.0 + 1e-9));
            }
            // Force opposes the sliding: sign of F_x follows κ, of F_y follows α (below the
            // shape factor's sign reversal, which C < 2 rules out).
            prop_assert!(f.fx * kappa >= -1e-9);
            prop_assert!(f.fy * alpha >= -1e-9);
        }
    }
}
