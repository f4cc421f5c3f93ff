//! Cross-wind correction: the effective drag area over vehicle speed that VECTO's declaration
//! mode uses (its `CdOfVdecl` mode), averaged over wind directions and heights.
//!
//! # Model
//! A wind of `v_w(z) = 3 m/s · (z / 4 m)^0.2` (Hellmann's power law) blows from every direction
//! `α = 0°, 10°, …, 180°` relative to the vehicle's heading (the two end directions with half
//! weight). At vehicle speed `v` the air meets the vehicle at `v_x = v + v_w·cos α`,
//! `v_y = v_w·sin α`, under the yaw angle `β = atan(v_y / v_x)` (degrees), where the drag area
//! is `CdA(β) = CdA₀ + a₁β + a₂β² + a₃β³` (one parameter set per vehicle category). The
//! force over the vehicle's own speed defines the effective area
//! ```text
//!   CdA_eff(v) = Σ_z Σ_α w_z·w_α · CdA(β) · (v_x² + v_y²) / v²
//! ```
//! over ten height slices (5 %, 15 %, …, 95 % of the vehicle height, each 1/10) and the
//! directions (`w_α = 10°/180°`, 5°/180° at the ends). Without a height, the wind is 3 m/s at
//! every height (VECTO 3.0's form).
//!
//! # Decision
//! The curve is formed at 60, 65, …, 130 km/h, as VECTO forms it, and read by linear
//! interpolation; below 60 km/h it is the 60 km/h value (VECTO's first point). VECTO refuses
//! speeds above 130 km/h; drivelab holds the 130 km/h value there, so a run that exceeds it
//! still runs. The parameter sets and the method are VECTO's (`DeclarationData.AirDrag`,
//! `AirdragDataAdapter.GetDeclarationAirResistanceCurve`; EUPL, `data/vecto-source/`), checked
//! against VECTO's own unit-test points.

use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::check_range;

/// Reference wind speed, m/s, at [`BASE_WIND_HEIGHT_M`].
pub const BASE_WIND_SPEED_MPS: f64 = 3.0;
/// Height of the reference wind speed, m.
pub const BASE_WIND_HEIGHT_M: f64 = 4.0;
/// Exponent of the wind's height profile.
pub const HELLMANN_EXPONENT: f64 = 0.2;

/// VECTO's parameter sets: `a₁, a₂, a₃` of `ΔCdA(β)` (m² per degree, degree², degree³).
pub const PARAMETER_SETS: &[(&str, [f64; 3])] = &[
    ("RigidSolo", [0.013526, 0.017746, -0.000666]),
    ("RigidTrailer", [0.017125, 0.072275, -0.004148]),
    ("TractorSemitrailer", [0.030042, 0.040817, -0.00213]),
    ("CoachBus", [-0.000794, 0.02109, -0.00109]),
];

/// The correction as a vehicle file gives it (`[chassis.cross_wind]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CrossWindParams {
    /// One of [`PARAMETER_SETS`]: `RigidSolo`, `RigidTrailer`, `TractorSemitrailer`, `CoachBus`.
    pub parameter_set: String,
    /// Vehicle height, m (the wind's height profile over it); none: a uniform 3 m/s wind.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub height_m: Option<f64>,
}

/// First and last speed of the curve and its step, km/h.
const SPEEDS_KMH: (u32, u32, u32) = (60, 130, 5);

impl CrossWindParams {
    fn coefficients(&self) -> Result<[f64; 3], CoreError> {
        PARAMETER_SETS
            .iter()
            .find(|(n, _)| *n == self.parameter_set)
            .map(|(_, a)| *a)
            .ok_or_else(|| {
                let names: Vec<&str> = PARAMETER_SETS.iter().map(|(n, _)| *n).collect();
                CoreError::param(
                    "chassis.cross_wind.parameter_set",
                    format!("\"{}\"", self.parameter_set),
                    format!("one of {}", names.join(", ")),
                )
            })
    }

    /// The effective drag area at the curve's speeds: (speeds in km/h, CdA in m²), the first
    /// point at 0 km/h with the 60 km/h value.
    pub fn curve(&self, cda_m2: f64) -> Result<(Vec<f64>, Vec<f64>), CoreError> {
        let [a1, a2, a3] = self.coefficients()?;
        if let Some(h) = self.height_m {
            check_range("chassis.cross_wind.height_m", h, 0.5, 10.0, false)?;
        }
        let slices: Vec<(f64, f64)> = match self.height_m {
            Some(h) => (0..10)
                .map(|i| {
                    let z = (0.05 + 0.1 * f64::from(i)) * h;
                    let vw = BASE_WIND_SPEED_MPS * (z / BASE_WIND_HEIGHT_M).powf(HELLMANN_EXPONENT);
                    (vw, 0.1)
                })
                .collect(),
            None => vec![(BASE_WIND_SPEED_MPS, 1.0)],
        };
        let (first, last, step) = SPEEDS_KMH;
        let mut speeds = vec![0.0];
        let mut cda = vec![0.0];
        for kmh in (first..=last).step_by(step as usize) {
            let v = f64::from(kmh) / 3.6;
            let mut sum = 0.0;
            for &(vw, w_z) in &slices {
                for k in 0..=18 {
                    let alpha = f64::from(k * 10).to_radians();
                    let vx = v + vw * alpha.cos();
                    let vy = vw * alpha.sin();
                    let beta = (vy / vx).atan().to_degrees();
                    let area = cda_m2 + a1 * beta + a2 * beta * beta + a3 * beta * beta * beta;
                    let w_a = if k == 0 || k == 18 { 5.0 } else { 10.0 } / 180.0;
                    sum += w_z * w_a * area * (vx * vx + vy * vy) / (v * v);
                }
            }
            speeds.push(f64::from(kmh));
            cda.push(sum);
        }
        cda[0] = cda[1];
        Ok((speeds, cda))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(p: &CrossWindParams, cda: f64, kmh: f64) -> f64 {
        let (s, c) = p.curve(cda).unwrap();
        let i = s.iter().rposition(|&x| x <= kmh).unwrap().min(s.len() - 2);
        let t = ((kmh - s[i]) / (s[i + 1] - s[i])).min(1.0);
        c[i] + t * (c[i + 1] - c[i])
    }

    /// VECTO's own unit-test points (`CrossWindCorrectionTest`): tractor-semitrailer,
    /// CdA 6.46 m², with the height profile (today's VECTO) and without (VECTO 3.0, whose points
    /// between the curve's speeds are its linear reading).
    #[test]
    fn matches_vecto_test_points() {
        let with = |h: f64| CrossWindParams {
            parameter_set: "TractorSemitrailer".into(),
            height_m: Some(h),
        };
        for (kmh, h, expected) in [
            (0.0, 4.0, 7.71712257),
            (60.0, 4.0, 7.71712257),
            (75.0, 3.75, 7.35129203),
            (100.0, 4.0, 7.03986404),
            (62.1234, 4.0, 7.65751048),
            (73.5432, 3.75, 7.37814098),
            (92.8765, 4.0, 7.11234364),
            (100.449, 4.0, 7.03571556),
            (103.0, 3.6, 6.99454230),
            (105.0, 3.9, 6.99177143),
            (115.0, 4.0, 6.92267778),
            (130.0, 4.0, 6.83867361),
        ] {
            // On the curve's points to rounding; between them the curve is read linearly, as
            // VECTO reads it, where VECTO's test accepts 1e-3.
            let got = at(&with(h), 6.46, kmh);
            let tol = if kmh % 5.0 == 0.0 { 1e-8 } else { 1e-3 };
            assert!(
                (got / expected - 1.0).abs() < tol,
                "{kmh} km/h, {h} m: {got} vs {expected}"
            );
        }
        let uniform = CrossWindParams {
            parameter_set: "TractorSemitrailer".into(),
            height_m: None,
        };
        for (kmh, expected) in [
            (60.0, 8.05913),
            (75.0, 7.639436),
            (100.0, 7.22305),
            (52.1234, 8.059126),
            (73.5432, 7.67487),
            (92.8765, 7.317215),
            (115.0, 7.071136),
            (130.0, 6.961237),
        ] {
            let got = at(&uniform, 6.46, kmh);
            assert!(
                (got - expected).abs() < 1e-5,
                "{kmh} km/h: {got} vs {expected}"
            );
        }
    }

    /// Every set raises the area above CdA₀ (the wind adds dynamic pressure and yaw), and less
    /// the faster the vehicle drives (its own speed dominates the air speed).
    #[test]
    fn the_correction_is_above_one_and_falls_with_speed() {
        for (name, _) in PARAMETER_SETS {
            let p = CrossWindParams {
                parameter_set: name.to_string(),
                height_m: Some(3.5),
            };
            let (_, c) = p.curve(5.0).unwrap();
            assert!(c.iter().all(|&x| x > 5.0), "{name}: {c:?}");
            assert!(c.windows(2).skip(1).all(|w| w[1] < w[0]), "{name}: {c:?}");
        }
    }

    #[test]
    fn an_unknown_set_or_height_is_refused() {
        let e = CrossWindParams {
            parameter_set: "Tractor".into(),
            height_m: None,
        }
        .curve(6.0)
        .unwrap_err()
        .to_string();
        assert!(e.contains("TractorSemitrailer"), "{e}");
        let e = CrossWindParams {
            parameter_set: "RigidSolo".into(),
            height_m: Some(40.0),
        }
        .curve(6.0)
        .unwrap_err()
        .to_string();
        assert!(e.contains("height_m"), "{e}");
    }
}
