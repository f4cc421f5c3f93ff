//! The sport motorcycle of seed 002 as a file describes it (`BikeParams`) and as the model
//! uses it (`Bike`): the five-DOF driveline (cylinder block on mounts, crankshaft, clutch,
//! spring drive, equivalent transmission per gear, wheel), the tyres' `FX = FZ·f(s)`, the
//! frame's heave and pitch on progressive suspensions, the unsprung masses and the chain.
//!
//! Geometry (x forward, z up, pitch nose-up positive): the frame's CG sits `cg_to_rear_axle_m`
//! ahead of the rear axle at `frame_cg_height_m`; the unsprung masses at the axles at
//! wheel-centre height; the chain's upper run at the rear sprocket's top. Static loads follow
//! from the masses' positions, so the bike starts in equilibrium.
//!
//! Key decision: where seed 002 is "concise", the model keeps each body's own balance so that
//! the whole bike's moment balance holds: the rear suspension is a vertical wheel travel whose
//! progressive wheel rate stands for the linkage, and the chain pulls horizontally on the frame
//! at its line's height and on the rear wheel.

use drivelab_core::table::Table1D;
use drivelab_core::CoreError;
use drivelab_models::params::SpeedTorqueCurve;
use serde::{Deserialize, Serialize};

use crate::car::{non_negative as nonneg, positive as pos, G};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeParams {
    pub bike: BikeInfo,
    pub frame: FrameParams,
    pub suspension: BikeSuspensionParams,
    pub tyre: BikeTyreParams,
    pub engine: BikeEngineParams,
    pub driveline: BikeDrivelineParams,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeInfo {
    pub name: String,
    #[serde(default)]
    pub description: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameParams {
    /// Frame, engine, fuel and rider: the sprung mass, kg.
    pub sprung_mass_kg: f64,
    pub pitch_inertia_kgm2: f64,
    pub wheelbase_m: f64,
    /// Sprung CG ahead of the rear axle, m (0 < b < wheelbase).
    pub cg_to_rear_axle_m: f64,
    pub frame_cg_height_m: f64,
    pub front_unsprung_kg: f64,
    pub rear_unsprung_kg: f64,
    pub front_wheel_radius_m: f64,
    pub rear_wheel_radius_m: f64,
    pub front_wheel_inertia_kgm2: f64,
    pub rear_wheel_inertia_kgm2: f64,
    pub cda_m2: f64,
    #[serde(default = "air")]
    pub air_density_kg_m3: f64,
}

fn air() -> f64 {
    1.2
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeSuspensionParams {
    /// Wheel rates at the static position, N/m.
    pub front_rate_n_per_m: f64,
    pub rear_rate_n_per_m: f64,
    /// Progression: the rate grows by this share per 100 mm of compression (the linkage).
    pub front_progression_per_100mm: f64,
    pub rear_progression_per_100mm: f64,
    /// Damping below and above the knee speed (digressive), N·s/m.
    pub front_damping_ns_per_m: f64,
    pub rear_damping_ns_per_m: f64,
    pub damping_knee_mps: f64,
    pub high_speed_damping_share: f64,
    /// Travel available in extension from the static position before the top-out stop, m.
    pub front_extension_m: f64,
    pub rear_extension_m: f64,
    pub tyre_vertical_n_per_m: f64,
    pub tyre_damping_ns_per_m: f64,
}

/// `f(s)` of seed 002 eq. 12 as a Magic Formula curve of the slip.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeTyreParams {
    pub b: f64,
    pub c: f64,
    /// Peak friction μ.
    pub d: f64,
    pub e: f64,
    pub relaxation_m: f64,
    pub rolling_resistance: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeEngineParams {
    pub full_load: SpeedTorqueCurve,
    /// Closed-throttle drag (friction and pumping), positive.
    pub drag: SpeedTorqueCurve,
    pub crank_inertia_kgm2: f64,
    /// Cylinder block on its mounts (eq. 1).
    pub block_inertia_kgm2: f64,
    pub mount_stiffness_nm_per_rad: f64,
    pub mount_damping_nms_per_rad: f64,
    pub rev_limit_rpm: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BikeDrivelineParams {
    /// Clutch capacity at full engagement, N·m (eq. 4: linear in the command).
    pub clutch_capacity_nm: f64,
    pub spring_drive_inertia_kgm2: f64,
    pub spring_drive_stiffness_nm_per_rad: f64,
    pub spring_drive_damping_nms_per_rad: f64,
    /// Overall ratio engine → rear wheel per gear (primary × gear × chain).
    pub overall_ratios: Vec<f64>,
    /// Equivalent transmission per gear (eq. 9): flywheel inertia, shaft stiffness, damping,
    /// friction constant h and slack (backlash, total, at the engine side).
    pub et_inertia_kgm2: Vec<f64>,
    pub et_stiffness_nm_per_rad: Vec<f64>,
    pub et_damping_nms_per_rad: Vec<f64>,
    pub et_friction: Vec<f64>,
    pub et_slack_rad: Vec<f64>,
    pub rear_sprocket_radius_m: f64,
}

/// The built bike (see the module doc).
#[derive(Debug, Clone)]
pub struct Bike {
    pub name: String,
    pub ms: f64,
    pub jf: f64,
    pub mfu: f64,
    pub mru: f64,
    pub wheelbase: f64,
    /// Frame CG: ahead of the rear axle, behind the front axle, height.
    pub l_r: f64,
    pub l_f: f64,
    pub h: f64,
    pub rf: f64,
    pub rr: f64,
    pub jfw: f64,
    pub jrw: f64,
    pub drag_k: f64,
    pub k: [f64; 2],
    pub prog: [f64; 2],
    pub c: [f64; 2],
    pub knee: f64,
    pub high_share: f64,
    pub extension: [f64; 2],
    pub kt: f64,
    pub ct: f64,
    /// Static spring forces and tyre loads, front and rear, N.
    pub spring0: [f64; 2],
    pub load0: [f64; 2],
    pub tyre: [f64; 4],
    pub relax: f64,
    pub f_rr: f64,
    pub full_load: Table1D,
    pub engine_drag: Table1D,
    pub jc: f64,
    pub jcb: f64,
    pub kcb: f64,
    pub ccb: f64,
    pub rev_limit: f64,
    pub clutch_capacity: f64,
    pub jsd: f64,
    pub ksd: f64,
    pub csd: f64,
    pub ratios: Vec<f64>,
    pub jet: Vec<f64>,
    pub ket: Vec<f64>,
    pub cet: Vec<f64>,
    pub het: Vec<f64>,
    pub slack: Vec<f64>,
    pub r_sprocket: f64,
    /// Height of the chain's pulling run: the rear sprocket's top (the chain is taken as
    /// horizontal, so it pulls the frame at the height it pulls the wheel).
    pub chain_height: f64,
}

impl BikeParams {
    pub fn build(&self) -> Result<Bike, CoreError> {
        let f = &self.frame;
        let ms = pos("frame.sprung_mass_kg", f.sprung_mass_kg)?;
        let l = pos("frame.wheelbase_m", f.wheelbase_m)?;
        let b = f.cg_to_rear_axle_m;
        if !(b.is_finite() && b > 0.0 && b < l) {
            return Err(CoreError::param(
                "frame.cg_to_rear_axle_m",
                b,
                format!("a centre of gravity between the axles: 0 < b < frame.wheelbase_m = {l}"),
            ));
        }
        let h = pos("frame.frame_cg_height_m", f.frame_cg_height_m)?;
        let rf = pos("frame.front_wheel_radius_m", f.front_wheel_radius_m)?;
        let rr = pos("frame.rear_wheel_radius_m", f.rear_wheel_radius_m)?;
        if h <= rf.max(rr) {
            return Err(CoreError::param(
                "frame.frame_cg_height_m",
                h,
                "a height above the wheel centres",
            ));
        }
        let mfu = pos("frame.front_unsprung_kg", f.front_unsprung_kg)?;
        let mru = pos("frame.rear_unsprung_kg", f.rear_unsprung_kg)?;
        let s = &self.suspension;
        let kf = pos("suspension.front_rate_n_per_m", s.front_rate_n_per_m)?;
        let kr = pos("suspension.rear_rate_n_per_m", s.rear_rate_n_per_m)?;
        let pf = nonneg(
            "suspension.front_progression_per_100mm",
            s.front_progression_per_100mm,
        )?;
        let pr = nonneg(
            "suspension.rear_progression_per_100mm",
            s.rear_progression_per_100mm,
        )?;
        let share = s.high_speed_damping_share;
        if !(0.0..=1.0).contains(&share) {
            return Err(CoreError::param(
                "suspension.high_speed_damping_share",
                share,
                "a share in [0, 1]",
            ));
        }
        let t = &self.tyre;
        if !(t.c > 1.0 && t.c < 2.0) {
            return Err(CoreError::param("tyre.c", t.c, "a shape factor in (1, 2)"));
        }
        if !(t.e.is_finite() && t.e < 1.0) {
            return Err(CoreError::param(
                "tyre.e",
                t.e,
                "E < 1 (with E ≥ 1 the curve turns back and changes sign at large slip)",
            ));
        }
        if !(t.d > 0.0 && t.d < 2.5) {
            return Err(CoreError::param(
                "tyre.d",
                t.d,
                "a peak friction in (0, 2.5)",
            ));
        }
        pos("tyre.b", t.b)?;
        let e = &self.engine;
        let d = &self.driveline;
        let n = d.overall_ratios.len();
        if n == 0 {
            return Err(CoreError::param(
                "driveline.overall_ratios",
                "[]",
                "at least one gear",
            ));
        }
        for (name, v) in [
            ("driveline.et_inertia_kgm2", &d.et_inertia_kgm2),
            (
                "driveline.et_stiffness_nm_per_rad",
                &d.et_stiffness_nm_per_rad,
            ),
            (
                "driveline.et_damping_nms_per_rad",
                &d.et_damping_nms_per_rad,
            ),
            ("driveline.et_friction", &d.et_friction),
            ("driveline.et_slack_rad", &d.et_slack_rad),
        ] {
            if v.len() != n {
                return Err(CoreError::param(
                    name,
                    format!("{} values", v.len()),
                    format!("one value per gear ({n}, as driveline.overall_ratios)"),
                ));
            }
            for (i, x) in v.iter().enumerate() {
                nonneg(&format!("{name}[{i}]"), *x)?;
            }
        }
        for (i, r) in d.overall_ratios.iter().enumerate() {
            pos(&format!("driveline.overall_ratios[{i}]"), *r)?;
            pos(
                &format!("driveline.et_inertia_kgm2[{i}]"),
                d.et_inertia_kgm2[i],
            )?;
            pos(
                &format!("driveline.et_stiffness_nm_per_rad[{i}]"),
                d.et_stiffness_nm_per_rad[i],
            )?;
            if d.et_friction[i] >= 0.2 {
                return Err(CoreError::param(
                    format!("driveline.et_friction[{i}]"),
                    d.et_friction[i],
                    "a friction share below 0.2",
                ));
            }
        }
        // Static loads: the frame's weight by the lever rule, plus each unsprung mass.
        let spring0 = [ms * G * b / l, ms * G * (l - b) / l];
        let load0 = [spring0[0] + mfu * G, spring0[1] + mru * G];
        Ok(Bike {
            name: self.bike.name.clone(),
            ms,
            jf: pos("frame.pitch_inertia_kgm2", f.pitch_inertia_kgm2)?,
            mfu,
            mru,
            wheelbase: l,
            l_r: b,
            l_f: l - b,
            h,
            rf,
            rr,
            jfw: pos("frame.front_wheel_inertia_kgm2", f.front_wheel_inertia_kgm2)?,
            jrw: pos("frame.rear_wheel_inertia_kgm2", f.rear_wheel_inertia_kgm2)?,
            drag_k: 0.5
                * pos("frame.air_density_kg_m3", f.air_density_kg_m3)?
                * nonneg("frame.cda_m2", f.cda_m2)?,
            k: [kf, kr],
            prog: [pf * 10.0, pr * 10.0],
            c: [
                nonneg(
                    "suspension.front_damping_ns_per_m",
                    s.front_damping_ns_per_m,
                )?,
                nonneg("suspension.rear_damping_ns_per_m", s.rear_damping_ns_per_m)?,
            ],
            knee: pos("suspension.damping_knee_mps", s.damping_knee_mps)?,
            high_share: share,
            extension: [
                pos("suspension.front_extension_m", s.front_extension_m)?,
                pos("suspension.rear_extension_m", s.rear_extension_m)?,
            ],
            kt: pos("suspension.tyre_vertical_n_per_m", s.tyre_vertical_n_per_m)?,
            ct: nonneg("suspension.tyre_damping_ns_per_m", s.tyre_damping_ns_per_m)?,
            spring0,
            load0,
            tyre: [t.b, t.c, t.d, t.e],
            relax: pos("tyre.relaxation_m", t.relaxation_m)?,
            f_rr: nonneg("tyre.rolling_resistance", t.rolling_resistance)?,
            full_load: e.full_load.build("engine.full_load")?,
            engine_drag: e.drag.build("engine.drag")?,
            jc: pos("engine.crank_inertia_kgm2", e.crank_inertia_kgm2)?,
            jcb: pos("engine.block_inertia_kgm2", e.block_inertia_kgm2)?,
            kcb: pos(
                "engine.mount_stiffness_nm_per_rad",
                e.mount_stiffness_nm_per_rad,
            )?,
            ccb: nonneg(
                "engine.mount_damping_nms_per_rad",
                e.mount_damping_nms_per_rad,
            )?,
            rev_limit: pos("engine.rev_limit_rpm", e.rev_limit_rpm)?
                * drivelab_core::units::RPM_TO_RADPS,
            clutch_capacity: pos("driveline.clutch_capacity_nm", d.clutch_capacity_nm)?,
            jsd: pos(
                "driveline.spring_drive_inertia_kgm2",
                d.spring_drive_inertia_kgm2,
            )?,
            ksd: pos(
                "driveline.spring_drive_stiffness_nm_per_rad",
                d.spring_drive_stiffness_nm_per_rad,
            )?,
            csd: nonneg(
                "driveline.spring_drive_damping_nms_per_rad",
                d.spring_drive_damping_nms_per_rad,
            )?,
            ratios: d.overall_ratios.clone(),
            jet: d.et_inertia_kgm2.clone(),
            ket: d.et_stiffness_nm_per_rad.clone(),
            cet: d.et_damping_nms_per_rad.clone(),
            het: d.et_friction.clone(),
            slack: d.et_slack_rad.clone(),
            r_sprocket: pos("driveline.rear_sprocket_radius_m", d.rear_sprocket_radius_m)?,
            chain_height: rr + d.rear_sprocket_radius_m,
        })
    }
}

impl Bike {
    /// Whole bike's mass, CG ahead of the rear axle and CG height (static geometry).
    pub fn whole_cg(&self) -> (f64, f64, f64) {
        let m = self.ms + self.mfu + self.mru;
        let b = (self.ms * self.l_r + self.mfu * self.wheelbase) / m;
        let h = (self.ms * self.h + self.mfu * self.rf + self.mru * self.rr) / m;
        (m, b, h)
    }

    /// `friction` at two slips at once (front, rear): two independent chains side by side.
    #[inline]
    pub fn friction2(&self, s0: f64, s1: f64) -> (f64, f64) {
        use drivelab_models::tyre::{fast_atan, fast_sin};
        let [b, c, d, e] = self.tyre;
        let (x0, x1) = (b * s0, b * s1);
        let (a0, a1) = (fast_atan(x0), fast_atan(x1));
        let (y0, y1) = (fast_atan(x0 - e * (x0 - a0)), fast_atan(x1 - e * (x1 - a1)));
        (d * fast_sin(c * y0), d * fast_sin(c * y1))
    }

    /// `f(s)` of eq. 12: friction coefficient at slip s.
    #[inline]
    pub fn friction(&self, s: f64) -> f64 {
        let [b, c, d, e] = self.tyre;
        let bx = b * s;
        d * drivelab_models::tyre::fast_sin(
            c * drivelab_models::tyre::fast_atan(
                bx - e * (bx - drivelab_models::tyre::fast_atan(bx)),
            ),
        )
    }
}
