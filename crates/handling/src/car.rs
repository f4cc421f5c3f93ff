//! The car as a file describes it (`CarParams`) and as the model uses it (`Car`): masses and
//! their positions, suspension, steering, aerodynamics, tyres, engine and driveline.
//!
//! **Geometry** (ISO 8855: x forward, y left, z up). The file places the whole car's centre of
//! gravity by its distance behind the front axle (`cg_to_front_axle_m`) and its height; the
//! unsprung masses sit at the axles at wheel-centre height, the sprung mass carries the rest.
//! `[[added_mass]]` entries (a battery in the boot, in-wheel motors) are point masses that move
//! the centre of gravity and add inertia by the parallel-axis theorem; one with `unsprung_axle`
//! joins that axle's unsprung masses instead.
//!
//! **Static loads.** The springs carry the sprung mass: each corner's preload follows from the
//! sprung centre of gravity's longitudinal and lateral position, so the car starts in
//! equilibrium and its wheel loads add up to those of the centre-of-gravity geometry.
//!
//! Key decision: every derived quantity (sprung CG, inertias about it, preloads) is computed
//! once here; the equations of motion read plain numbers.

use drivelab_core::table::Table1D;
use drivelab_core::CoreError;
use drivelab_models::params::SpeedTorqueCurve;
use drivelab_models::tyre::{Tyre, TyreParams};
use serde::{Deserialize, Serialize};

pub const G: f64 = 9.81;

/// A car file (`[car]`, `[chassis]`, … tables).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarParams {
    pub car: CarInfo,
    pub chassis: ChassisParams,
    pub suspension: SuspensionParams,
    pub steering: SteeringParams,
    pub aero: AeroParams,
    pub tyre: TyreParams,
    pub engine: CarEngineParams,
    pub driveline: CarDrivelineParams,
    #[serde(default)]
    pub added_mass: Vec<AddedMass>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarInfo {
    pub name: String,
    #[serde(default)]
    pub description: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisParams {
    /// Whole car in running order (sprung and unsprung), kg.
    pub mass_kg: f64,
    pub wheelbase_m: f64,
    /// Centre of gravity behind the front axle, m (0 < a < wheelbase).
    pub cg_to_front_axle_m: f64,
    /// Centre-of-gravity height above the ground, m.
    pub cg_height_m: f64,
    pub track_front_m: f64,
    pub track_rear_m: f64,
    /// Whole car about the vertical axis through its centre of gravity, kg·m².
    pub yaw_inertia_kgm2: f64,
    /// Sprung mass about its own centre of gravity, kg·m².
    pub roll_inertia_kgm2: f64,
    pub pitch_inertia_kgm2: f64,
    /// Unsprung mass per corner, kg.
    pub unsprung_front_kg: f64,
    pub unsprung_rear_kg: f64,
    pub wheel_radius_m: f64,
    /// One wheel with tyre, brake disc and half shaft, kg·m².
    pub wheel_inertia_kgm2: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuspensionParams {
    /// Rates at the wheel, per corner.
    pub spring_front_n_per_m: f64,
    pub spring_rear_n_per_m: f64,
    pub damper_front_ns_per_m: f64,
    pub damper_rear_ns_per_m: f64,
    /// Anti-roll bar rate at the wheel (force per metre of left-right deflection difference).
    pub anti_roll_front_n_per_m: f64,
    pub anti_roll_rear_n_per_m: f64,
    pub tyre_vertical_n_per_m: f64,
    pub tyre_damping_ns_per_m: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringParams {
    /// Steering-wheel angle per road-wheel angle.
    pub ratio: f64,
    /// Share of ideal Ackermann geometry (0 parallel, 1 ideal).
    #[serde(default)]
    pub ackermann: f64,
    /// Static toe-in per wheel, degrees (negative: toe-out).
    #[serde(default)]
    pub toe_front_deg: f64,
    #[serde(default)]
    pub toe_rear_deg: f64,
    /// Largest steering-wheel angle, degrees (lock to lock / 2).
    pub max_steering_wheel_deg: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AeroParams {
    pub cda_m2: f64,
    /// Lift coefficient times frontal area (positive lifts), m².
    #[serde(default)]
    pub lift_cla_m2: f64,
    /// Share of the lift at the front axle.
    #[serde(default = "half")]
    pub lift_front_share: f64,
    #[serde(default = "air")]
    pub air_density_kg_m3: f64,
}

fn half() -> f64 {
    0.5
}
fn air() -> f64 {
    1.2
}

/// Engine as seed 000 eq. 1: net torque = indicated − friction − pumping.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarEngineParams {
    /// Brake torque at full load.
    pub full_load: SpeedTorqueCurve,
    /// Friction torque (positive), load-independent.
    pub friction: SpeedTorqueCurve,
    /// Pumping torque at closed throttle (positive); it falls linearly to zero at full load.
    pub pumping: SpeedTorqueCurve,
    pub idle_rpm: f64,
    /// Engine with flywheel and clutch, kg·m².
    pub inertia_kgm2: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Differential {
    Open,
    LimitedSlip,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarDrivelineParams {
    pub gear_ratios: Vec<f64>,
    pub final_drive: f64,
    /// Gearbox and final drive together, in the direction power flows.
    pub efficiency: f64,
    /// Torsional stiffness and damping between clutch and wheels, seen at the gearbox input.
    pub shaft_stiffness_nm_per_rad: f64,
    pub shaft_damping_nms_per_rad: f64,
    pub differential: Differential,
    /// Clutch: capacity when closed (F_n·μ·R of seed 000 eq. 5), N·m, and the disc with the
    /// gearbox input, kg·m².
    pub clutch_capacity_nm: f64,
    pub clutch_disc_inertia_kgm2: f64,
    /// Limited-slip differential: the locking torque at full lock, N·m.
    #[serde(default)]
    pub locking_torque_nm: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axle {
    Front,
    Rear,
}

/// A point mass added to the car.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AddedMass {
    pub name: String,
    pub mass_kg: f64,
    /// Behind the front axle, m.
    pub x_behind_front_axle_m: f64,
    /// Left of the centre line, m.
    #[serde(default)]
    pub y_left_m: f64,
    pub height_m: f64,
    /// Part of that axle's unsprung mass (half per wheel); then the position is the axle's.
    #[serde(default)]
    pub unsprung_axle: Option<Axle>,
}

/// Corner order in every array: front left, front right, rear left, rear right.
pub const CORNERS: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// The built car (see the module doc).
#[derive(Debug, Clone)]
pub struct Car {
    pub name: String,
    pub mass: f64,
    pub sprung_mass: f64,
    pub wheelbase: f64,
    /// Whole-car CG behind the front axle and its lateral offset (left +).
    pub a: f64,
    pub y_cg: f64,
    /// Sprung CG: behind the front axle, left offset, height.
    pub a_s: f64,
    pub y_s: f64,
    pub h_s: f64,
    pub h_cg: f64,
    /// Inertias: whole car in yaw; sprung mass in roll and pitch about the ground axes under
    /// its CG (I_cg + m_s·h_s²).
    pub iz: f64,
    pub ixx: f64,
    pub iyy: f64,
    pub unsprung: [f64; 4],
    /// Corner positions from the whole-car CG (x forward, y left), for tyre forces and yaw.
    pub x: [f64; 4],
    pub y: [f64; 4],
    /// Corner positions from the sprung CG, for suspension moments.
    pub xs: [f64; 4],
    pub ys: [f64; 4],
    pub spring: [f64; 4],
    pub damper: [f64; 4],
    pub arb: [f64; 2],
    pub kt: f64,
    pub ct: f64,
    /// Static spring preload and tyre load per corner, N.
    pub spring_preload: [f64; 4],
    pub static_load: [f64; 4],
    pub radius: f64,
    pub wheel_inertia: f64,
    pub steer_ratio: f64,
    pub ackermann: f64,
    pub toe: [f64; 4],
    pub max_steer_wheel: f64,
    pub track: [f64; 2],
    pub drag_k: f64,
    pub lift_k: [f64; 2],
    pub tyre: Tyre,
    pub engine: CarEngine,
    pub gears: Vec<f64>,
    pub final_drive: f64,
    pub efficiency: f64,
    pub shaft_k: f64,
    pub shaft_c: f64,
    pub locking_torque: f64,
    pub clutch_capacity: f64,
    pub clutch_inertia: f64,
}

/// Engine curves over rad/s (seed 000 eq. 1).
#[derive(Debug, Clone)]
pub struct CarEngine {
    pub indicated_max: Table1D,
    pub friction: Table1D,
    pub pumping: Table1D,
    pub idle: f64,
    pub inertia: f64,
}

impl CarEngine {
    /// Net torque at speed `w` [rad/s] and load request `load` ∈ [0, 1]:
    /// `T = load·T_ind,max(ω) − T_fr(ω) − (1 − load)·T_pump(ω)`.
    #[inline]
    pub fn torque(&self, w: f64, load: f64) -> f64 {
        load * self.indicated_max.eval(w)
            - self.friction.eval(w)
            - (1.0 - load) * self.pumping.eval(w)
    }
}

pub(crate) fn positive(field: &str, v: f64) -> Result<f64, CoreError> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(CoreError::param(field, v, "a positive finite number"))
    }
}

pub(crate) fn non_negative(field: &str, v: f64) -> Result<f64, CoreError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(CoreError::param(field, v, "a finite number ≥ 0"))
    }
}

impl CarParams {
    /// Validates the file and derives the car.
    pub fn build(&self) -> Result<Car, CoreError> {
        let c = &self.chassis;
        let m0 = positive("chassis.mass_kg", c.mass_kg)?;
        let l = positive("chassis.wheelbase_m", c.wheelbase_m)?;
        let a0 = c.cg_to_front_axle_m;
        if !(a0.is_finite() && a0 > 0.0 && a0 < l) {
            return Err(CoreError::param(
                "chassis.cg_to_front_axle_m",
                a0,
                format!("a centre of gravity between the axles: 0 < a < chassis.wheelbase_m = {l}"),
            ));
        }
        let h0 = positive("chassis.cg_height_m", c.cg_height_m)?;
        let tf = positive("chassis.track_front_m", c.track_front_m)?;
        let tr = positive("chassis.track_rear_m", c.track_rear_m)?;
        let iz0 = positive("chassis.yaw_inertia_kgm2", c.yaw_inertia_kgm2)?;
        let ix0 = positive("chassis.roll_inertia_kgm2", c.roll_inertia_kgm2)?;
        let iy0 = positive("chassis.pitch_inertia_kgm2", c.pitch_inertia_kgm2)?;
        let muf = positive("chassis.unsprung_front_kg", c.unsprung_front_kg)?;
        let mur = positive("chassis.unsprung_rear_kg", c.unsprung_rear_kg)?;
        let radius = positive("chassis.wheel_radius_m", c.wheel_radius_m)?;
        let iw = positive("chassis.wheel_inertia_kgm2", c.wheel_inertia_kgm2)?;
        if h0 <= radius * 0.5 {
            return Err(CoreError::param(
                "chassis.cg_height_m",
                h0,
                format!("a height above half the wheel radius ({radius} m)"),
            ));
        }
        let mut ms = m0 - 2.0 * (muf + mur);
        if ms <= 0.1 * m0 {
            return Err(CoreError::param(
                "chassis.unsprung_front_kg",
                muf,
                format!("unsprung masses well below the car's mass ({m0} kg)"),
            ));
        }
        // Sprung CG from the whole car's: m·a = m_s·a_s + 2·m_ur·L; heights alike at r.
        let mut a_s = (m0 * a0 - 2.0 * mur * l) / ms;
        let mut y_s = 0.0;
        let mut h_s = (m0 * h0 - 2.0 * (muf + mur) * radius) / ms;
        let mut ix_cg = ix0;
        let mut iy_cg = iy0;
        let mut mu = [muf, mur];
        // Whole-car yaw inertia about the whole-car CG, tracked through each addition.
        let mut m = m0;
        let mut a = a0;
        let mut y_cg = 0.0;
        let mut iz = iz0;
        for (k, add) in self.added_mass.iter().enumerate() {
            let f = |n: &str| format!("added_mass[{k}].{n}");
            let ma = positive(&f("mass_kg"), add.mass_kg)?;
            let (xa, ya, za) = match add.unsprung_axle {
                Some(Axle::Front) => (0.0, 0.0, radius),
                Some(Axle::Rear) => (l, 0.0, radius),
                None => (add.x_behind_front_axle_m, add.y_left_m, add.height_m),
            };
            for (n, v) in [
                ("x_behind_front_axle_m", xa),
                ("y_left_m", ya),
                ("height_m", za),
            ] {
                if !v.is_finite() {
                    return Err(CoreError::param(f(n), v, "a finite position"));
                }
            }
            if add.unsprung_axle.is_none() && !(0.0..3.0).contains(&za) {
                return Err(CoreError::param(f("height_m"), za, "a height in [0, 3) m"));
            }
            // Yaw: parallel axis about the new whole-car CG (unsprung halves at ±track/2).
            let (na, ny) = (
                (m * a + ma * xa) / (m + ma),
                (m * y_cg + ma * ya) / (m + ma),
            );
            let spread = match add.unsprung_axle {
                Some(Axle::Front) => (tf / 2.0).powi(2),
                Some(Axle::Rear) => (tr / 2.0).powi(2),
                None => 0.0,
            };
            iz += m * ((a - na).powi(2) + (y_cg - ny).powi(2))
                + ma * ((xa - na).powi(2) + (ya - ny).powi(2) + spread);
            m += ma;
            a = na;
            y_cg = ny;
            match add.unsprung_axle {
                Some(Axle::Front) => mu[0] += ma / 2.0,
                Some(Axle::Rear) => mu[1] += ma / 2.0,
                None => {
                    let ns = ms + ma;
                    let (nax, nay, nh) = (
                        (ms * a_s + ma * xa) / ns,
                        (ms * y_s + ma * ya) / ns,
                        (ms * h_s + ma * za) / ns,
                    );
                    ix_cg += ms * ((y_s - nay).powi(2) + (h_s - nh).powi(2))
                        + ma * ((ya - nay).powi(2) + (za - nh).powi(2));
                    iy_cg += ms * ((a_s - nax).powi(2) + (h_s - nh).powi(2))
                        + ma * ((xa - nax).powi(2) + (za - nh).powi(2));
                    ms = ns;
                    a_s = nax;
                    y_s = nay;
                    h_s = nh;
                }
            }
        }
        if !(a > 0.0 && a < l && a_s > 0.0 && a_s < l) {
            return Err(CoreError::param(
                "added_mass",
                format!("centre of gravity {a:.3} m behind the front axle"),
                format!("a centre of gravity between the axles (wheelbase {l} m)"),
            ));
        }
        if y_s.abs() >= 0.5 * tf.min(tr) {
            return Err(CoreError::param(
                "added_mass",
                format!("centre of gravity {y_s:.3} m off the centre line"),
                "a centre of gravity inside the track",
            ));
        }
        let h_cg = (ms * h_s + 2.0 * (mu[0] + mu[1]) * radius) / m;

        let s = &self.suspension;
        let spring_f = positive("suspension.spring_front_n_per_m", s.spring_front_n_per_m)?;
        let spring_r = positive("suspension.spring_rear_n_per_m", s.spring_rear_n_per_m)?;
        let damp_f = non_negative("suspension.damper_front_ns_per_m", s.damper_front_ns_per_m)?;
        let damp_r = non_negative("suspension.damper_rear_ns_per_m", s.damper_rear_ns_per_m)?;
        let arb_f = non_negative(
            "suspension.anti_roll_front_n_per_m",
            s.anti_roll_front_n_per_m,
        )?;
        let arb_r = non_negative(
            "suspension.anti_roll_rear_n_per_m",
            s.anti_roll_rear_n_per_m,
        )?;
        let kt = positive("suspension.tyre_vertical_n_per_m", s.tyre_vertical_n_per_m)?;
        let ct = non_negative("suspension.tyre_damping_ns_per_m", s.tyre_damping_ns_per_m)?;

        let st = &self.steering;
        let ratio = positive("steering.ratio", st.ratio)?;
        if !(0.0..=1.0).contains(&st.ackermann) {
            return Err(CoreError::param(
                "steering.ackermann",
                st.ackermann,
                "a share in [0, 1]",
            ));
        }
        for (k, v) in [
            ("steering.toe_front_deg", st.toe_front_deg),
            ("steering.toe_rear_deg", st.toe_rear_deg),
        ] {
            if !(v.is_finite() && v.abs() <= 2.0) {
                return Err(CoreError::param(k, v, "a toe angle within ±2°"));
            }
        }
        let max_sw = positive("steering.max_steering_wheel_deg", st.max_steering_wheel_deg)?;
        if max_sw / ratio > 45.0 {
            return Err(CoreError::param(
                "steering.max_steering_wheel_deg",
                max_sw,
                format!(
                    "at most 45° at the road wheels (ratio {ratio}: {:.0}° at the wheel)",
                    45.0 * ratio
                ),
            ));
        }

        let ae = &self.aero;
        let cda = non_negative("aero.cda_m2", ae.cda_m2)?;
        let rho = positive("aero.air_density_kg_m3", ae.air_density_kg_m3)?;
        if !ae.lift_cla_m2.is_finite() || ae.lift_cla_m2.abs() > 3.0 {
            return Err(CoreError::param(
                "aero.lift_cla_m2",
                ae.lift_cla_m2,
                "a lift area within ±3 m²",
            ));
        }
        if !(0.0..=1.0).contains(&ae.lift_front_share) {
            return Err(CoreError::param(
                "aero.lift_front_share",
                ae.lift_front_share,
                "a share in [0, 1]",
            ));
        }
        let tyre = self.tyre.build("tyre")?;

        let e = &self.engine;
        let full = e.full_load.build("engine.full_load")?;
        let friction = e.friction.build("engine.friction")?;
        let pumping = e.pumping.build("engine.pumping")?;
        for (k, t) in [("engine.friction", &friction), ("engine.pumping", &pumping)] {
            if t.ys().iter().any(|v| *v < 0.0) {
                return Err(CoreError::param(
                    format!("{k}.torque_nm"),
                    "a negative value",
                    "torques ≥ 0 (they are losses)",
                ));
            }
        }
        let idle = positive("engine.idle_rpm", e.idle_rpm)? * drivelab_core::units::RPM_TO_RADPS;
        let first = full.xs()[0];
        if idle < first {
            return Err(CoreError::param(
                "engine.idle_rpm",
                e.idle_rpm,
                format!(
                    "a speed on the full-load curve (engine.full_load.speed_rpm starts at {:.0})",
                    first / drivelab_core::units::RPM_TO_RADPS
                ),
            ));
        }
        // Indicated full load = brake full load + friction (pumping is zero at full load).
        let xs = full.xs().to_vec();
        let ys: Vec<f64> = xs
            .iter()
            .map(|w| full.eval(*w) + friction.eval(*w))
            .collect();
        let indicated_max = Table1D::new(
            "engine.full_load",
            xs,
            ys,
            drivelab_core::table::Extrapolation::Clamp,
        )?;
        let engine = CarEngine {
            indicated_max,
            friction,
            pumping,
            idle,
            inertia: positive("engine.inertia_kgm2", e.inertia_kgm2)?,
        };

        let d = &self.driveline;
        if d.gear_ratios.is_empty() {
            return Err(CoreError::param(
                "driveline.gear_ratios",
                "[]",
                "at least one gear",
            ));
        }
        for (i, g) in d.gear_ratios.iter().enumerate() {
            positive(&format!("driveline.gear_ratios[{i}]"), *g)?;
        }
        let fd = positive("driveline.final_drive", d.final_drive)?;
        if !(d.efficiency > 0.0 && d.efficiency <= 1.0) {
            return Err(CoreError::param(
                "driveline.efficiency",
                d.efficiency,
                "an efficiency in (0, 1]",
            ));
        }
        let shaft_k = positive(
            "driveline.shaft_stiffness_nm_per_rad",
            d.shaft_stiffness_nm_per_rad,
        )?;
        let shaft_c = non_negative(
            "driveline.shaft_damping_nms_per_rad",
            d.shaft_damping_nms_per_rad,
        )?;
        let locking = match d.differential {
            Differential::Open => 0.0,
            Differential::LimitedSlip => {
                positive("driveline.locking_torque_nm", d.locking_torque_nm)?
            }
        };

        // Corner positions: from the whole-car CG (yaw plane) and from the sprung CG.
        let x = [a, a, a - l, a - l];
        let y = [
            tf / 2.0 - y_cg,
            -tf / 2.0 - y_cg,
            tr / 2.0 - y_cg,
            -tr / 2.0 - y_cg,
        ];
        let xs = [a_s, a_s, a_s - l, a_s - l];
        let ys = [
            tf / 2.0 - y_s,
            -tf / 2.0 - y_s,
            tr / 2.0 - y_s,
            -tr / 2.0 - y_s,
        ];
        // Preloads: longitudinal lever rule, then lateral lever rule on each axle.
        let front = ms * G * (l - a_s) / l;
        let rear = ms * G * a_s / l;
        let spring_preload = [
            front * (tf / 2.0 + y_s) / tf,
            front * (tf / 2.0 - y_s) / tf,
            rear * (tr / 2.0 + y_s) / tr,
            rear * (tr / 2.0 - y_s) / tr,
        ];
        let unsprung = [mu[0], mu[0], mu[1], mu[1]];
        let static_load = std::array::from_fn(|i| spring_preload[i] + unsprung[i] * G);
        let toe_f = st.toe_front_deg.to_radians();
        let toe_r = st.toe_rear_deg.to_radians();
        Ok(Car {
            name: self.car.name.clone(),
            mass: m,
            sprung_mass: ms,
            wheelbase: l,
            a,
            y_cg,
            a_s,
            y_s,
            h_s,
            h_cg,
            iz,
            ixx: ix_cg + ms * h_s * h_s,
            iyy: iy_cg + ms * h_s * h_s,
            unsprung,
            x,
            y,
            xs,
            ys,
            spring: [spring_f, spring_f, spring_r, spring_r],
            damper: [damp_f, damp_f, damp_r, damp_r],
            arb: [arb_f, arb_r],
            kt,
            ct,
            spring_preload,
            static_load,
            radius,
            wheel_inertia: iw,
            steer_ratio: ratio,
            ackermann: st.ackermann,
            // Toe-in turns the left wheels right (−) and the right wheels left (+).
            toe: [-toe_f, toe_f, -toe_r, toe_r],
            max_steer_wheel: max_sw.to_radians(),
            track: [tf, tr],
            drag_k: 0.5 * rho * cda,
            lift_k: [
                0.5 * rho * ae.lift_cla_m2 * ae.lift_front_share,
                0.5 * rho * ae.lift_cla_m2 * (1.0 - ae.lift_front_share),
            ],
            tyre,
            engine,
            gears: d.gear_ratios.clone(),
            final_drive: fd,
            efficiency: d.efficiency,
            shaft_k,
            shaft_c,
            locking_torque: locking,
            clutch_capacity: positive("driveline.clutch_capacity_nm", d.clutch_capacity_nm)?,
            clutch_inertia: positive(
                "driveline.clutch_disc_inertia_kgm2",
                d.clutch_disc_inertia_kgm2,
            )?,
        })
    }
}

impl Car {
    /// Axle cornering stiffnesses (two tyres) at the static loads, N/rad.
    pub fn axle_cornering_stiffness(&self, mu: f64) -> [f64; 2] {
        let c = |i: usize| self.tyre.lateral(self.static_load[i], mu).stiffness();
        [c(0) + c(1), c(2) + c(3)]
    }

    /// Pneumatic trails at the static loads (aligning over cornering stiffness), m.
    pub fn axle_trails(&self, mu: f64) -> [f64; 2] {
        let t = |i: usize| {
            self.tyre.aligning(self.static_load[i], mu).stiffness()
                / self.tyre.lateral(self.static_load[i], mu).stiffness()
        };
        [t(0), t(2)]
    }
}
