//! Chassis: longitudinal vehicle dynamics (seed 003 §6.4.1, seed 004 §2).
//!
//! `m·v̇ = F_drive − F_aero − F_roll − F_grade` (eq. 6.3) with
//! * `F_aero = ½·ρ·CdA·v·|v|` (eq. 6.4, sign-correct for either direction),
//! * `F_roll = (f₀ + f₁·|v|)·m·g·cos α` (eqs 6.5–6.6 plus an optional speed term), applied as
//!   **friction to the ground**: at rest it resists up to its value and never pushes the
//!   vehicle backwards (the `sign(v)` of eq. 6.5 made physical),
//! * `F_grade = m·g·sin α` (eq. 6.7) with `α = atan(grade_pct/100)` — the exact trigonometric
//!   form, not the small-angle one.
//!
//! Rotating masses enter through the reflected inertias of the driveline bodies, not through a
//! mass factor.
//!
//! The mass is `mass_kg + payload_kg` (the vehicle as it drives: curb mass with body or trailer,
//! plus the load), so a run can change the payload alone. An optional factor over speed scales
//! CdA (cross-wind correction as VECTO's `.vcdv` gives it: `CdA(v) = CdA·k(v)`), or VECTO's
//! declaration cross-wind correction forms that factor from a parameter set and the vehicle's
//! height ([`crate::cross_wind`]).

use drivelab_core::component::{Component, GroundId, Role, ShaftId, TorqueId};
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Setup, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_core::units::{MetersPerSecond, Newtons, KMH_TO_MPS};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::cross_wind::CrossWindParams;
use crate::params::{check_min, check_range};

/// Chassis parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisParams {
    /// Vehicle mass without payload (curb mass, body or trailer), kg.
    pub mass_kg: f64,
    /// Payload, kg (added to `mass_kg`).
    #[serde(default)]
    pub payload_kg: f64,
    /// Drag area Cd·A, m².
    pub cda_m2: f64,
    /// Factor on CdA over vehicle speed (cross-wind correction); none: 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cda_speed_factor: Option<CdaSpeedFactor>,
    /// VECTO's declaration cross-wind correction ([`crate::cross_wind`]), instead of a factor.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cross_wind: Option<CrossWindParams>,
    /// Air density, kg/m³.
    #[serde(default = "rho")]
    pub air_density_kg_per_m3: f64,
    /// Rolling resistance coefficient f₀.
    pub rolling_coeff: f64,
    /// Speed-dependent rolling resistance f₁, s/m.
    #[serde(default)]
    pub rolling_speed_coeff_s_per_m: f64,
    /// Gravitational acceleration, m/s².
    #[serde(default = "g")]
    pub gravity_mps2: f64,
}

/// CdA factor over vehicle speed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CdaSpeedFactor {
    pub speed_kmh: Vec<f64>,
    pub factor: Vec<f64>,
}

fn rho() -> f64 {
    1.2
}
fn g() -> f64 {
    9.81
}

/// The runtime chassis.
#[derive(Debug, Clone, PartialEq)]
pub struct Chassis {
    /// Mass as driven (with payload), kg.
    pub mass_kg: f64,
    pub cda_m2: f64,
    /// CdA factor over speed in m/s.
    pub cda_factor: Option<Table1D>,
    pub air_density: f64,
    pub rolling_coeff: f64,
    pub rolling_speed_coeff: f64,
    pub gravity: f64,
}

impl ChassisParams {
    /// Validates into a runtime chassis.
    pub fn build(&self) -> Result<Chassis, CoreError> {
        check_min("chassis.mass_kg", self.mass_kg, 0.0, false)?;
        check_min("chassis.payload_kg", self.payload_kg, 0.0, true)?;
        check_min("chassis.cda_m2", self.cda_m2, 0.0, true)?;
        // The factor over speed: given as a curve, or formed from VECTO's correction.
        let curve =
            match (&self.cda_speed_factor, &self.cross_wind) {
                (Some(_), Some(_)) => return Err(CoreError::param(
                    "chassis.cross_wind",
                    "given with chassis.cda_speed_factor",
                    "one cross-wind correction: the factor curve or VECTO's declaration correction",
                )),
                (None, Some(w)) => {
                    let (speed_kmh, cda) = w.curve(self.cda_m2)?;
                    let per = |c: f64| {
                        if self.cda_m2 > 0.0 {
                            c / self.cda_m2
                        } else {
                            1.0
                        }
                    };
                    Some((
                        "chassis.cross_wind",
                        speed_kmh,
                        cda.into_iter().map(per).collect(),
                    ))
                }
                (Some(c), None) => {
                    for (i, k) in c.factor.iter().enumerate() {
                        check_min(
                            &format!("chassis.cda_speed_factor.factor[{i}]"),
                            *k,
                            0.0,
                            true,
                        )?;
                    }
                    Some((
                        "chassis.cda_speed_factor",
                        c.speed_kmh.clone(),
                        c.factor.clone(),
                    ))
                }
                (None, None) => None,
            };
        let cda_factor = match curve {
            Some((name, speed_kmh, factor)) => Some(
                Table1D::named(
                    name,
                    "speed_kmh",
                    speed_kmh,
                    "factor",
                    factor,
                    Extrapolation::Clamp,
                )?
                .scale_axis(KMH_TO_MPS),
            ),
            None => None,
        };
        check_min(
            "chassis.air_density_kg_per_m3",
            self.air_density_kg_per_m3,
            0.0,
            true,
        )?;
        check_range("chassis.rolling_coeff", self.rolling_coeff, 0.0, 0.1, false)?;
        check_min(
            "chassis.rolling_speed_coeff_s_per_m",
            self.rolling_speed_coeff_s_per_m,
            0.0,
            true,
        )?;
        check_range("chassis.gravity_mps2", self.gravity_mps2, 0.0, 30.0, true)?;
        Ok(Chassis {
            mass_kg: self.mass_kg + self.payload_kg,
            cda_m2: self.cda_m2,
            cda_factor,
            air_density: self.air_density_kg_per_m3,
            rolling_coeff: self.rolling_coeff,
            rolling_speed_coeff: self.rolling_speed_coeff_s_per_m,
            gravity: self.gravity_mps2,
        })
    }
}

/// Road angle from a grade in percent.
#[inline]
pub fn grade_angle(grade_pct: f64) -> f64 {
    (grade_pct / 100.0).atan()
}

impl Chassis {
    /// Aerodynamic drag force (opposes `v`).
    #[inline]
    pub fn aero_force(&self, v: MetersPerSecond) -> Newtons {
        let k = match &self.cda_factor {
            Some(t) => t.eval(v.0.abs()),
            None => 1.0,
        };
        Newtons(0.5 * self.air_density * self.cda_m2 * k * v.0 * v.0.abs())
    }
    /// Grade force for road angle `alpha` (rad; positive uphill resists forward motion).
    #[inline]
    pub fn grade_force(&self, alpha: f64) -> Newtons {
        self.grade_force_sin(alpha.sin())
    }
    /// Grade force from the road angle's sine.
    #[inline]
    pub fn grade_force_sin(&self, sin_alpha: f64) -> Newtons {
        Newtons(self.mass_kg * self.gravity * sin_alpha)
    }
    /// Rolling resistance magnitude from the road angle's cosine (applied as ground
    /// friction).
    #[inline]
    pub fn rolling_force_cos(&self, v: MetersPerSecond, cos_alpha: f64) -> Newtons {
        let f = self.rolling_coeff + self.rolling_speed_coeff * v.0.abs();
        Newtons(f * self.mass_kg * self.gravity * cos_alpha)
    }
    /// Rolling resistance magnitude at speed `v` on road angle `alpha` (rad).
    #[inline]
    pub fn rolling_force(&self, v: MetersPerSecond, alpha: f64) -> Newtons {
        self.rolling_force_cos(v, alpha.cos())
    }
}

/// The chassis on a vehicle: the vehicle's mass lumped onto the `wheels` shaft as `m·r²`, the
/// aerodynamic and grade forces as a torque there, rolling resistance as its ground friction
/// (taking what the wheel body's ground friction did beyond the brakes' and drags' shares);
/// reads the road grade (`Road_Grade_pct`, so an override acts); meters aero and rolling work
/// (**loss**) and the work against the grade (**storage**: potential energy).
#[derive(Debug, Clone)]
pub struct ChassisComponent {
    chassis: Chassis,
    radius: f64,
    wheels: ShaftId,
    torque: TorqueId,
    ground: GroundId,
    grade_id: SignalId,
    first: SignalId,
    grade: (f64, f64, f64),
    f_aero: f64,
    f_grade: f64,
    w_start: f64,
    last_v: f64,
    accel: f64,
    distance: f64,
    aero: f64,
    rolling: f64,
    climb: f64,
}

impl ChassisComponent {
    /// The chassis on wheels of rolling radius `radius_m`.
    pub fn new(chassis: Chassis, radius_m: f64) -> Self {
        Self {
            chassis,
            radius: radius_m,
            wheels: ShaftId::default(),
            torque: TorqueId::default(),
            ground: GroundId::default(),
            grade_id: SignalId(0),
            first: SignalId(0),
            grade: (0.0, 0.0, 1.0),
            f_aero: 0.0,
            f_grade: 0.0,
            w_start: 0.0,
            last_v: 0.0,
            accel: 0.0,
            distance: 0.0,
            aero: 0.0,
            rolling: 0.0,
            climb: 0.0,
        }
    }
}

impl ChassisComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let v = p.speed(self.wheels) * self.radius;
        write_block(
            p,
            self.first,
            [
                v,
                v * 3.6,
                self.accel,
                self.distance,
                self.f_aero,
                self.aero,
                self.rolling,
                self.climb,
            ],
        );
    }
}

impl Component for ChassisComponent {
    fn name(&self) -> &'static str {
        "chassis"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.wheels = a.shaft("wheels", "wheels");
        let r = self.radius;
        a.inertia(self.wheels, self.chassis.mass_kg * r * r);
        self.torque = a.torque(self.wheels);
        self.ground = a.ground_remainder(self.wheels);
        self.first = a.signal("Vehicle_Speed_mps", "vehicle speed")?;
        a.signal("Vehicle_Speed_kmh", "vehicle speed")?;
        a.signal(
            "Vehicle_Accel_mps2",
            "vehicle acceleration over the last step",
        )?;
        a.signal("Vehicle_Distance_m", "distance driven")?;
        a.signal("Chassis_AeroForce_N", "aerodynamic drag")?;
        a.meter(
            "Chassis_AeroWork_J",
            "energy into aerodynamic drag",
            Role::Loss,
            "aero",
            "road",
        )?;
        a.meter(
            "Chassis_RollingWork_J",
            "energy into rolling resistance",
            Role::Loss,
            "rolling",
            "road",
        )?;
        a.meter(
            "Chassis_GradeWork_J",
            "energy into potential energy (climbing)",
            Role::Storage,
            "grade",
            "storage",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.grade_id = c.lookup("Road_Grade_pct")?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let w = s.start_speed(self.wheels);
        let r = self.radius;
        let v = w * r;
        let grade_pct = s.bus().get(self.grade_id);
        if grade_pct != self.grade.0 {
            let alpha = grade_angle(grade_pct);
            self.grade = (grade_pct, alpha.sin(), alpha.cos());
        }
        let (_, sin_a, cos_a) = self.grade;
        self.f_aero = self.chassis.aero_force(MetersPerSecond(v)).0;
        self.f_grade = self.chassis.grade_force_sin(sin_a).0;
        let f_roll = self.chassis.rolling_force_cos(MetersPerSecond(v), cos_a).0;
        s.set_torque(self.torque, -(self.f_aero + self.f_grade) * r);
        s.set_ground(self.ground, f_roll * r);
        self.w_start = w;
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (h, r) = (s.h(), self.radius);
        let w1 = s.speed(self.wheels);
        let ww_mid = 0.5 * (self.w_start + w1);
        self.aero += self.f_aero * r * ww_mid * h;
        self.climb += self.f_grade * r * ww_mid * h;
        self.distance += ww_mid * r * h;
        self.rolling += s.ground(self.ground).1;
        let v = w1 * r;
        self.accel = (v - self.last_v) * s.inv_h();
        self.last_v = v;

        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn rolling(&mut self, _gear: usize, v: f64, s: &mut Setup<'_>) {
        s.roll(self.wheels, v / self.radius);
        self.last_v = v;
        self.accel = 0.0;
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn road_loads_match_hand_values() {
        let c = ChassisParams {
            mass_kg: 13000.0,
            payload_kg: 1000.0,
            cda_m2: 5.6,
            cda_speed_factor: None,
            cross_wind: None,
            air_density_kg_per_m3: 1.2,
            rolling_coeff: 0.005,
            rolling_speed_coeff_s_per_m: 0.0,
            gravity_mps2: 9.82,
        }
        .build()
        .unwrap();
        assert!((c.aero_force(MetersPerSecond(10.0)).0 - 336.0).abs() < 1e-9);
        assert!((c.aero_force(MetersPerSecond(-10.0)).0 + 336.0).abs() < 1e-9);
        let a = grade_angle(10.0);
        assert!((c.grade_force(a).0 - 14000.0 * 9.82 * 0.1 / (1.01f64).sqrt()).abs() < 1e-6);
        assert!((c.rolling_force(MetersPerSecond(3.0), 0.0).0 - 687.4).abs() < 1e-9);
    }

    /// VECTO's declaration correction forms the factor from the effective CdA; it and a factor
    /// curve together are refused, naming both.
    #[test]
    fn cross_wind_forms_the_factor_and_excludes_a_second_correction() {
        let mut c = ChassisParams {
            mass_kg: 10000.0,
            payload_kg: 0.0,
            cda_m2: 6.46,
            cda_speed_factor: None,
            cross_wind: Some(crate::cross_wind::CrossWindParams {
                parameter_set: "TractorSemitrailer".into(),
                height_m: Some(4.0),
            }),
            air_density_kg_per_m3: 1.2,
            rolling_coeff: 0.005,
            rolling_speed_coeff_s_per_m: 0.0,
            gravity_mps2: 9.81,
        };
        let k = c.build().unwrap().cda_factor.unwrap();
        // VECTO's test point: 7.71712257 m² at 60 km/h (and below), 6.83867361 m² at 130 km/h.
        for (kmh, cda) in [(30.0, 7.71712257), (60.0, 7.71712257), (130.0, 6.83867361)] {
            assert!((k.eval(kmh / 3.6) * 6.46 - cda).abs() < 1e-6, "{kmh} km/h");
        }
        c.cda_speed_factor = Some(CdaSpeedFactor {
            speed_kmh: vec![0.0, 100.0],
            factor: vec![1.0, 1.0],
        });
        let e = c.build().unwrap_err().to_string();
        assert!(
            e.contains("chassis.cross_wind") && e.contains("cda_speed_factor"),
            "{e}"
        );
    }

    #[test]
    fn cda_factor_scales_drag_with_speed() {
        let c = ChassisParams {
            mass_kg: 10000.0,
            payload_kg: 0.0,
            cda_m2: 5.0,
            cda_speed_factor: Some(CdaSpeedFactor {
                speed_kmh: vec![0.0, 36.0, 72.0],
                factor: vec![1.2, 1.2, 1.0],
            }),
            cross_wind: None,
            air_density_kg_per_m3: 1.2,
            rolling_coeff: 0.005,
            rolling_speed_coeff_s_per_m: 0.0,
            gravity_mps2: 9.81,
        }
        .build()
        .unwrap();
        // 54 km/h = 15 m/s, halfway between 36 and 72 km/h: factor 1.1.
        assert!(
            (c.aero_force(MetersPerSecond(15.0)).0 - 0.5 * 1.2 * 5.0 * 1.1 * 225.0).abs() < 1e-9
        );
    }
}
