//! Hydrodynamic torque converter with a lock-up clutch (seed 001 eq. 2, VECTO's `.vtcc`).
//!
//! # Equations
//! With the speed ratio `ν = ω_t/ω_p` (turbine over pump):
//! * pump (impeller) torque `T_p = MP(ν)·(ω_p/ω_ref)²` — VECTO's form, the pump torque at a
//!   reference speed (`MP1000` at 1000 rpm), which is seed 001's `T_p = k(ν)·ω_p²` with
//!   `k = MP/ω_ref²`;
//! * turbine torque `T_t = TR(ν)·T_p − T_drag(ω_t)` with the torque ratio `TR(ν)` and the
//!   gearbox's idle drag on the turbine (seed 001's `T_drag`, optional);
//! * the stator's reaction `T_t − T_p` goes to the housing, so the converter is a **fluid
//!   coupling** whose two torques differ: it takes `T_p` from the crank and gives `T_t` to the
//!   turbine shaft, and loses `T_p·ω_p − T_t·ω_t ≥ 0` (its efficiency `ν·TR ≤ 1` is checked
//!   at every table point);
//! * coasting (`ν > 1`): the table continues with negative `MP` (the turbine drives the pump,
//!   `TR ≈ 1`); VECTO ships that part as its default drag curve and appends it to a converter
//!   table that stops short of `ν = 1` — the VECTO import does the same and says so.
//!
//! The torques are evaluated at the start-of-step speeds (the coupling is explicit); their
//! slopes, `∂T/∂ω ≈ 2·T/ω`, stay far below `J/h` at millisecond steps.
//!
//! # Lock-up clutch
//! A friction element from pump to turbine in parallel with the fluid path. Its capacity
//! follows the lock-up command (`TcuCmd_Lockup_pct`, the solenoid's pressure request) through a
//! first-order pressure response, `T_lu = p·T_lu,max`; stuck, the converter turns as one shaft
//! (the solver's end-of-step lock rule, no chatter).
//!
//! # Decisions
//! * `ν` is clamped to the table's range; a pump at rest (`ω_p ≤ 0`) transmits nothing.
//! * Inertia: the pump's turns with the crank, the turbine's with the gearbox input.

use std::cell::Cell;

use drivelab_core::component::{Component, FluidId, FrictionId, Role, ShaftId};
use drivelab_core::lag::CachedLagGain;
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Setup, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::table::{CurveSet, Extrapolation, Table1D};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_inertia, check_min, SpeedTorqueCurve};

/// The lock-up clutch.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockupParams {
    /// Kinetic torque capacity at full pressure, N·m.
    pub max_torque_nm: f64,
    /// Static over kinetic capacity (≥ 1).
    #[serde(default = "one")]
    pub static_factor: f64,
    /// Time constant of the pressure response, s.
    #[serde(default = "tau")]
    pub time_constant_s: f64,
}

fn one() -> f64 {
    1.0
}
fn tau() -> f64 {
    0.1
}
fn ref_rpm() -> f64 {
    1000.0
}

/// Torque converter parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueConverterParams {
    /// Speed ratio `ν = n_turbine/n_pump`, strictly increasing from 0, past 1 (coasting).
    pub speed_ratio: Vec<f64>,
    /// Torque ratio `TR(ν) = T_turbine/T_pump` at each speed ratio.
    pub torque_ratio: Vec<f64>,
    /// Pump torque at the reference speed at each speed ratio, N·m (negative when coasting).
    pub input_torque_nm: Vec<f64>,
    /// Speed the pump torques are given at, rpm (VECTO's `RefRPM`).
    #[serde(default = "ref_rpm")]
    pub reference_speed_rpm: f64,
    /// Pump inertia, on the crank, kg·m².
    pub pump_inertia_kgm2: f64,
    /// Turbine inertia, on the gearbox input, kg·m².
    pub turbine_inertia_kgm2: f64,
    /// Drag torque on the turbine over its speed (the gearbox's idle losses), N·m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub turbine_drag: Option<SpeedTorqueCurve>,
    pub lockup: LockupParams,
}

/// The runtime converter: its curves and the lock-up clutch's pressure.
#[derive(Debug, Clone)]
pub struct TorqueConverter {
    /// `[MP, TR]` over `ν`.
    curves: CurveSet<2>,
    inv_ref_w2: f64,
    pub pump_inertia: f64,
    pub turbine_inertia: f64,
    drag: Option<Table1D>,
    lockup_max: f64,
    lockup_static: f64,
    lockup_tau: f64,
    lockup_gain: CachedLagGain,
    /// Lock-up pressure, 0–1.
    pub pressure: f64,
    nu_range: (f64, f64),
    /// The last speed ratio the curves were read at and their values there (a converter
    /// locked up, or a vehicle at rest, stays at one ratio for many steps).
    last: Cell<(f64, [f64; 2])>,
}

/// Pump and turbine torques at one operating point.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ConverterTorques {
    pub speed_ratio: f64,
    pub torque_ratio: f64,
    /// Torque the pump takes from the crank, N·m.
    pub pump: f64,
    /// Torque the turbine delivers, N·m.
    pub turbine: f64,
}

impl TorqueConverterParams {
    /// Validates into a runtime converter.
    pub fn build(&self) -> Result<TorqueConverter, CoreError> {
        let n = self.speed_ratio.len();
        for (f, len) in [
            ("torque_converter.torque_ratio", self.torque_ratio.len()),
            (
                "torque_converter.input_torque_nm",
                self.input_torque_nm.len(),
            ),
        ] {
            if len != n {
                return Err(CoreError::param(
                    f,
                    format!("{len} values"),
                    format!("{n} values, one per speed ratio"),
                ));
            }
        }
        if n < 2 {
            return Err(CoreError::param(
                "torque_converter.speed_ratio",
                format!("{n} points"),
                "at least two points",
            ));
        }
        if self.speed_ratio[0] != 0.0 {
            return Err(CoreError::param(
                "torque_converter.speed_ratio[0]",
                self.speed_ratio[0],
                "0 (the table starts at stall)",
            ));
        }
        for i in 1..n {
            let rising = self.speed_ratio[i] > self.speed_ratio[i - 1];
            if !rising || !self.speed_ratio[i].is_finite() {
                return Err(CoreError::param(
                    format!("torque_converter.speed_ratio[{i}]"),
                    self.speed_ratio[i],
                    format!(
                        "a speed ratio above the one before ({}): the table must be strictly increasing",
                        self.speed_ratio[i - 1]
                    ),
                ));
            }
        }
        if self.speed_ratio[n - 1] < 1.0 {
            return Err(CoreError::param(
                "torque_converter.speed_ratio",
                format!("up to {}", self.speed_ratio[n - 1]),
                "a table reaching ν ≥ 1 (the coupling point and coasting; VECTO's default drag curve continues a shorter one)",
            ));
        }
        for i in 0..n {
            let (nu, tr, mp) = (
                self.speed_ratio[i],
                self.torque_ratio[i],
                self.input_torque_nm[i],
            );
            if !(tr.is_finite() && tr > 0.0) {
                return Err(CoreError::param(
                    format!("torque_converter.torque_ratio[{i}]"),
                    tr,
                    "a torque ratio > 0",
                ));
            }
            if !mp.is_finite() || (nu < 1.0 && mp < 0.0) {
                return Err(CoreError::param(
                    format!("torque_converter.input_torque_nm[{i}]"),
                    mp,
                    "a pump torque ≥ 0 below ν = 1 (negative only when coasting)",
                ));
            }
            if nu < 1.0 && nu * tr > 1.0 + 1e-9 {
                return Err(CoreError::param(
                    format!("torque_converter.torque_ratio[{i}]"),
                    tr,
                    format!(
                        "at most 1/ν = {:.4} (an efficiency ν·TR above 1 would create energy)",
                        1.0 / nu
                    ),
                ));
            }
        }
        check_min(
            "torque_converter.reference_speed_rpm",
            self.reference_speed_rpm,
            0.0,
            false,
        )?;
        check_inertia(
            "torque_converter.pump_inertia_kgm2",
            self.pump_inertia_kgm2,
            true,
        )?;
        check_inertia(
            "torque_converter.turbine_inertia_kgm2",
            self.turbine_inertia_kgm2,
            false,
        )?;
        check_min(
            "torque_converter.lockup.max_torque_nm",
            self.lockup.max_torque_nm,
            0.0,
            false,
        )?;
        crate::params::check_range(
            "torque_converter.lockup.static_factor",
            self.lockup.static_factor,
            1.0,
            3.0,
            false,
        )?;
        check_min(
            "torque_converter.lockup.time_constant_s",
            self.lockup.time_constant_s,
            0.0,
            false,
        )?;
        let mp = Table1D::new(
            "torque_converter.input_torque_nm",
            self.speed_ratio.clone(),
            self.input_torque_nm.clone(),
            Extrapolation::Clamp,
        )?;
        let tr = Table1D::new(
            "torque_converter.torque_ratio",
            self.speed_ratio.clone(),
            self.torque_ratio.clone(),
            Extrapolation::Clamp,
        )?;
        let curves = CurveSet::merge([&mp, &tr]);
        let drag = match &self.turbine_drag {
            Some(c) => Some(c.build("torque_converter.turbine_drag")?),
            None => None,
        };
        let w_ref = self.reference_speed_rpm * RPM_TO_RADPS;
        Ok(TorqueConverter {
            curves,
            inv_ref_w2: 1.0 / (w_ref * w_ref),
            pump_inertia: self.pump_inertia_kgm2,
            turbine_inertia: self.turbine_inertia_kgm2,
            drag,
            lockup_max: self.lockup.max_torque_nm,
            lockup_static: self.lockup.static_factor,
            lockup_tau: self.lockup.time_constant_s,
            lockup_gain: CachedLagGain::default(),
            pressure: 0.0,
            nu_range: (0.0, self.speed_ratio[n - 1]),
            last: Cell::new((f64::NAN, [0.0; 2])),
        })
    }
}

impl TorqueConverter {
    /// Pump and turbine torques at pump speed `w_p` and turbine speed `w_t` (rad/s).
    #[inline]
    pub fn torques(&self, w_p: f64, w_t: f64) -> ConverterTorques {
        if w_p <= 0.0 {
            return ConverterTorques::default();
        }
        let nu = (w_t / w_p).clamp(self.nu_range.0, self.nu_range.1);
        let (last_nu, last) = self.last.get();
        let [mp, tr] = if nu == last_nu {
            last
        } else {
            let at = self.curves.eval(nu);
            self.last.set((nu, at));
            at
        };
        let pump = mp * w_p * w_p * self.inv_ref_w2;
        let drag = match &self.drag {
            Some(d) => d.eval(w_t.abs()) * w_t.signum(),
            None => 0.0,
        };
        ConverterTorques {
            speed_ratio: nu,
            torque_ratio: tr,
            pump,
            turbine: tr * pump - drag,
        }
    }

    /// The pump speed at which the pump absorbs `t` N·m at stall (`ν = 0`), rad/s: the
    /// closed form of a stall test (`MP(0)·(ω/ω_ref)² = t`).
    pub fn stall_speed_for(&self, t: f64) -> f64 {
        let [mp0, _] = self.curves.eval(0.0);
        if mp0 <= 0.0 || t <= 0.0 {
            return 0.0;
        }
        (t / (mp0 * self.inv_ref_w2)).sqrt()
    }

    /// The lock-up clutch's static capacity at full pressure, N·m (what it holds once
    /// closed).
    pub fn lockup_holding_torque(&self) -> f64 {
        self.lockup_max * self.lockup_static
    }

    /// Torque ratio at stall.
    pub fn stall_torque_ratio(&self) -> f64 {
        self.curves.eval(0.0)[1]
    }

    /// Advances the lock-up pressure towards `command` (0–1) over `h`; returns the clutch's
    /// kinetic and static capacity, N·m.
    #[inline]
    pub fn lockup(&mut self, command: f64, h: f64) -> (f64, f64) {
        let c = command.clamp(0.0, 1.0);
        self.pressure = self
            .lockup_gain
            .approach(self.pressure, c, h, self.lockup_tau);
        let kin = self.pressure * self.lockup_max;
        (kin, kin * self.lockup_static)
    }
}

/// The torque converter on a vehicle: between its `pump` shaft (the crank) and its `turbine`
/// shaft (the gearbox input), a fluid coupling and the lock-up clutch in parallel; reads the
/// lock-up command; meters the fluid and lock-up slip losses (**loss**, driveline).
#[derive(Debug, Clone)]
pub struct TorqueConverterComponent {
    tc: TorqueConverter,
    pump: ShaftId,
    turbine: ShaftId,
    fluid: FluidId,
    lockup: FrictionId,
    cmd: SignalId,
    first: SignalId,
    now: ConverterTorques,
    capacity: f64,
    state: f64,
    loss: f64,
}

impl TorqueConverterComponent {
    pub fn new(tc: TorqueConverter) -> Self {
        Self {
            tc,
            pump: ShaftId::default(),
            turbine: ShaftId::default(),
            fluid: FluidId::default(),
            lockup: FrictionId::default(),
            cmd: SignalId(0),
            first: SignalId(0),
            now: ConverterTorques::default(),
            capacity: 0.0,
            state: 0.0,
            loss: 0.0,
        }
    }

    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let w_t = p.speed(self.turbine);
        write_block(
            p,
            self.first,
            [
                self.now.speed_ratio,
                self.now.torque_ratio,
                self.now.pump,
                self.now.turbine,
                w_t,
                self.capacity,
                self.state,
                self.loss,
            ],
        );
    }
}

impl Component for TorqueConverterComponent {
    fn name(&self) -> &'static str {
        "torque_converter"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.pump = a.shaft("pump", "crank");
        self.turbine = a.shaft("turbine", "turbine");
        a.inertia(self.pump, self.tc.pump_inertia);
        a.inertia(self.turbine, self.tc.turbine_inertia);
        self.fluid = a.fluid(self.pump, self.turbine);
        self.lockup = a.friction(self.pump, Some(self.turbine), 1.0, 1.0);
        self.first = a.signal(
            "TorqueConverter_SpeedRatio_1",
            "turbine over pump speed (ν)",
        )?;
        a.signal("TorqueConverter_TorqueRatio_1", "turbine over pump torque")?;
        a.signal(
            "TorqueConverter_PumpTorque_Nm",
            "torque the pump takes from the crank",
        )?;
        a.signal(
            "TorqueConverter_TurbineTorque_Nm",
            "torque the turbine delivers (fluid path)",
        )?;
        a.signal("TorqueConverter_TurbineSpeed_radps", "turbine speed")?;
        a.signal(
            "TorqueConverter_LockupCapacity_Nm",
            "lock-up clutch kinetic capacity now",
        )?;
        a.signal(
            "TorqueConverter_LockupState_1",
            "lock-up clutch: 0 open, 1 slipping, 2 locked",
        )?;
        a.meter(
            "TorqueConverter_Loss_J",
            "energy the converter (fluid and lock-up slip) dissipated",
            Role::Loss,
            "torque_converter",
            "driveline",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.cmd = c.lookup("TcuCmd_Lockup_pct")?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let (w_p, w_t) = (s.start_speed(self.pump), s.start_speed(self.turbine));
        self.now = self.tc.torques(w_p, w_t);
        s.set_fluid(self.fluid, -self.now.pump, self.now.turbine);
        let cmd = s.bus().get(self.cmd) * 0.01;
        let (kin, st) = self.tc.lockup(cmd, s.h());
        self.capacity = kin;
        s.set_friction(self.lockup, kin, st);
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (_, slip_loss, state) = s.friction(self.lockup);
        self.state = state.code();
        self.loss += s.fluid_loss(self.fluid) + slip_loss;
        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn rolling(&mut self, _gear: usize, _v: f64, s: &mut Setup<'_>) {
        // Rolling in gear: the lock-up closed, pump and turbine at one speed.
        self.tc.pressure = 1.0;
        s.set_friction(self.lockup, self.tc.lockup_max, self.tc.lockup_max);
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The VECTO generic 1200 N·m serial converter (physics reference table (c)), with VECTO's
    /// default drag curve from ν = 1.
    pub fn test_converter() -> TorqueConverterParams {
        TorqueConverterParams {
            speed_ratio: vec![0.0, 0.5, 0.9, 0.95, 1.0, 1.1, 1.5],
            torque_ratio: vec![1.8, 1.3278, 0.95, 0.95, 1.0, 1.0, 1.0],
            input_torque_nm: vec![404.79, 337.33, 202.40, 101.20, 0.0, -40.34, -200.0],
            reference_speed_rpm: 1000.0,
            pump_inertia_kgm2: 0.5,
            turbine_inertia_kgm2: 0.2,
            turbine_drag: None,
            lockup: LockupParams {
                max_torque_nm: 3000.0,
                static_factor: 1.0,
                time_constant_s: 0.1,
            },
        }
    }

    #[test]
    fn torques_follow_the_table_and_the_square_of_pump_speed() {
        let tc = test_converter().build().unwrap();
        let w = 2000.0 * RPM_TO_RADPS;
        let t = tc.torques(w, 0.0);
        assert!((t.pump - 404.79 * 4.0).abs() < 1e-9);
        assert!((t.turbine - 1.8 * 404.79 * 4.0).abs() < 1e-9);
        let t = tc.torques(w, 0.5 * w);
        assert!((t.pump - 337.33 * 4.0).abs() < 1e-9);
        // Coasting: the pump is driven (negative torque), energy still flows into the loss.
        let t = tc.torques(w, 1.1 * w);
        assert!(t.pump < 0.0);
        assert!(t.pump * w - t.turbine * 1.1 * w >= 0.0);
        // Efficiency ν·TR ≤ 1 everywhere in drive.
        for k in 0..100 {
            let nu = k as f64 / 100.0;
            let t = tc.torques(w, nu * w);
            assert!(t.pump * w - t.turbine * nu * w >= -1e-9, "ν {nu}");
        }
        // Stall speed for 1500 N·m.
        let ws = tc.stall_speed_for(1500.0);
        assert!((tc.torques(ws, 0.0).pump - 1500.0).abs() < 1e-9);
    }

    #[test]
    fn bad_tables_are_refused_naming_the_point() {
        let mut p = test_converter();
        p.speed_ratio[3] = 0.85;
        let e = p.build().unwrap_err().to_string();
        assert!(
            e.contains("speed_ratio[3]") && e.contains("strictly increasing"),
            "{e}"
        );
        let mut p = test_converter();
        p.speed_ratio.truncate(3);
        p.torque_ratio.truncate(3);
        p.input_torque_nm.truncate(3);
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("ν ≥ 1"), "{e}");
        let mut p = test_converter();
        p.torque_ratio[2] = 1.2;
        let e = p.build().unwrap_err().to_string();
        assert!(
            e.contains("torque_ratio[2]") && e.contains("create energy"),
            "{e}"
        );
    }
}
