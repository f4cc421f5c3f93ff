//! Internal combustion engine: torque limits, turbo torque build-up, fuel, warm-up.
//!
//! # Torques (net, at the flywheel; positive drives)
//! * Full-load curve `T_max(ω)` — the most net torque the engine delivers.
//! * Friction (motoring, drag) curve `T_fr(ω) ≥ 0` — net torque with fuel cut is `−T_fr(ω)`.
//! * Exhaust-brake curve `T_eb(ω) ≥ 0` — extra drag when the exhaust brake is on, fuel cut only.
//! * The ECU requests **indicated** torque `T_ind ≥ 0` — the torque the fuel adds above
//!   motoring (seed 004: the pedal map gives indicated torque; `T_net = T_ind − T_fr − T_eb`,
//!   seed 004 eq. 1). So a zero request is fuel cut, and the net request is
//!   `T_req = T_ind − T_fr`, limited to `[−T_fr, T_max]`.
//!
//! # Torque build-up (seed 003 eq. 6.21)
//! The request is split into a direct feed-through part `T_inst = min(T_req, T_ins(ω))`,
//! delivered at once, and a dynamic part `T_dyn,req = T_req − T_inst ≥ 0` that follows a
//! first-order lag with the speed-dependent time constant `τ₂(ω)` (turbo spool-up):
//! `T_dyn⁺ = T_dyn + (1 − e^{−h/τ₂})·(T_dyn,req − T_dyn)` (exact update, held input). The
//! gain is tabulated once per step size at the points of the `τ₂` axis and interpolated over
//! speed, which keeps `exp` out of the step; for a constant `τ₂` it is the exact solution.
//! **Decision:** the lag acts on build-up only. A diesel cuts torque by cutting fuel, within one
//! injection, so a falling request takes effect at once (`T_dyn = T_dyn,req`) — seed 003 writes
//! one symmetric lag, which would make the engine keep pushing for seconds after the driver
//! lifts off; we keep its build-up behaviour and make the drop physical.
//! The delivered torque is `T = min(T_inst + T_dyn, T_max(ω))`, minus `T_eb` when braking.
//!
//! # Fuel
//! `ṁ_f = map(ω, T)` over speed × net torque, in g/h in the file (VECTO's convention), with
//! `ṁ_f = 0` under fuel cut (`T ≤ −T_fr`) and never negative. CO2 follows from the fuel's
//! carbon factor in the analysis.
//!
//! # Warm-up (seed 003 eq. 6.22, corrected)
//! `ϑ⁺ = ϑ + (1 − e^{−h/τ_heat})·(ϑ_target − ϑ)` with `ϑ_target = ϑ_nom` while running and
//! `ϑ_surr` when off. Seed 003 writes the target as `e_on·ϑ_nom + ϑ_surr`, which would settle at
//! the *sum* of both temperatures (≈ 120 °C + 273 K offsets); the intent — warming from ambient
//! to the nominal temperature — is what is implemented.
//!
//! # Start, stop, stall
//! With ignition on and the engine stopped, the starter applies `T_starter` until the engine
//! passes `start_speed_rpm`, then it fires. Ignition off or a speed below `stall_speed_rpm`
//! stops it (fuel off, only friction remains). A stopped engine's friction opposes its motion
//! and fades to zero within 1 rad/s of rest, so it comes to rest rather than turning
//! backwards on a friction curve that does not pass through 0 at 0 rpm.

/// Speed band about standstill in which a stopped engine's friction fades to zero, rad/s.
const STOP_BAND: f64 = 1.0;

use drivelab_core::component::{Component, Role, ShaftId, TorqueId};
use drivelab_core::lag::{lag_gain, CachedLagGain};
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Setup, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::table::{CurveSet, Extrapolation, Table1D, Table2D};
use drivelab_core::units::{KgM2, KgPerSec, NewtonMeters, RadPerSec, Seconds, RPM_TO_RADPS};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_inertia, check_min, SpeedTorqueCurve};

/// Turbo torque build-up data (seed 003 App. C `w_boost`, `t_boost`, `w_instor`, `ins_torque`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TorqueBuildUpParams {
    /// Speed axis of the time constant, rpm.
    pub speed_rpm: Vec<f64>,
    /// Time constant of the dynamic part at each speed, s.
    pub time_constant_s: Vec<f64>,
    /// Speed axis of the instant torque, rpm.
    pub instant_speed_rpm: Vec<f64>,
    /// Torque available without delay at each speed, N·m.
    pub instant_torque_nm: Vec<f64>,
}

/// Fuel map over speed × net torque.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuelMapParams {
    pub speed_rpm: Vec<f64>,
    pub torque_nm: Vec<f64>,
    /// One row per speed, one value per torque, g/h.
    pub fuel_g_per_h: Vec<Vec<f64>>,
}

/// Warm-up model parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermalParams {
    /// Heat-up time constant, s.
    pub time_constant_s: f64,
    /// Normal operating temperature, K.
    pub nominal_temp_k: f64,
    /// Surrounding temperature, K.
    pub ambient_temp_k: f64,
    /// Temperature at the start of a run, K (nominal: a hot start).
    pub initial_temp_k: f64,
}

/// Engine parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineParams {
    /// Rotating inertia of crank, flywheel and clutch primary, kg·m².
    pub inertia_kgm2: f64,
    /// Idle speed the ECU governs to, rpm.
    pub idle_speed_rpm: f64,
    /// Below this speed a running engine stalls, rpm.
    #[serde(default = "default_stall_rpm")]
    pub stall_speed_rpm: f64,
    /// The starter releases and the engine fires above this speed, rpm.
    #[serde(default = "default_start_rpm")]
    pub start_speed_rpm: f64,
    /// Starter torque while cranking, N·m.
    #[serde(default = "default_starter_nm")]
    pub starter_torque_nm: f64,
    pub full_load: SpeedTorqueCurve,
    pub friction: SpeedTorqueCurve,
    pub exhaust_brake: SpeedTorqueCurve,
    pub torque_build_up: TorqueBuildUpParams,
    pub fuel_map: FuelMapParams,
    pub thermal: ThermalParams,
    /// Engine-out emission maps (NOx, PM, HC, CO), optional ([`crate::emissions`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub emissions: Option<crate::emissions::EmissionsParams>,
}

fn default_stall_rpm() -> f64 {
    250.0
}
fn default_start_rpm() -> f64 {
    400.0
}
fn default_starter_nm() -> f64 {
    300.0
}

/// Commands to the engine for one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngineCmd {
    /// Requested indicated torque (above motoring); 0 is fuel cut.
    pub torque: NewtonMeters,
    /// Ignition on.
    pub ignition: bool,
    /// Exhaust brake requested (acts under fuel cut only).
    pub exhaust_brake: bool,
}

/// What the engine delivers over one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngineOut {
    /// Net torque at the flywheel.
    pub torque: NewtonMeters,
    /// Indicated torque delivered (net + friction, before the exhaust brake).
    pub indicated: NewtonMeters,
    /// Fuel mass flow.
    pub fuel: KgPerSec,
    /// Full-load torque at this speed.
    pub max_torque: NewtonMeters,
    /// Motoring friction at this speed (≥ 0).
    pub friction: NewtonMeters,
    /// Starter torque while cranking (part of `torque`; 0 once the engine fires).
    pub starter: NewtonMeters,
}

impl EngineOut {
    #[inline]
    fn new(torque: f64, indicated: f64, fuel: f64, max_torque: f64, friction: f64) -> Self {
        Self {
            torque: NewtonMeters(torque),
            indicated: NewtonMeters(indicated),
            fuel: KgPerSec(fuel),
            max_torque: NewtonMeters(max_torque),
            friction: NewtonMeters(friction),
            starter: NewtonMeters::ZERO,
        }
    }
}

/// The integrated state of the engine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EngineState {
    /// Dynamic (turbo-lagged) torque part, N·m.
    pub dyn_torque_nm: f64,
    /// Engine temperature, K.
    pub temp_k: f64,
    /// Firing.
    pub running: bool,
}

/// The runtime engine model.
#[derive(Debug, Clone)]
pub struct Engine {
    pub inertia: KgM2,
    pub idle_speed: RadPerSec,
    stall_speed: f64,
    start_speed: f64,
    starter_torque: f64,
    full_load: Table1D,
    friction: Table1D,
    exhaust_brake: Table1D,
    tau: Table1D,
    /// Full load, friction and instant torque over one speed axis (one look-up per step).
    curves: CurveSet<3>,
    /// Fuel map over (rad/s, N·m) in kg/s.
    fuel: Table2D,
    thermal: ThermalParams,
    thermal_gain: CachedLagGain,
    /// `1 − e^{−h/τ₂}` at each point of the time-constant axis, for the step `h` it was built
    /// for (rebuilt if the step changes); interpolated over speed like `τ₂` itself.
    tau_gain: (f64, Table1D),
    pub state: EngineState,
    /// Emission maps, where the vehicle file has them.
    pub emissions: Option<crate::emissions::Emissions>,
}

impl EngineParams {
    /// Validates the parameters into a runtime engine (running, at the initial temperature).
    pub fn build(&self) -> Result<Engine, CoreError> {
        check_inertia("engine.inertia_kgm2", self.inertia_kgm2, false)?;
        check_min("engine.idle_speed_rpm", self.idle_speed_rpm, 0.0, false)?;
        check_min("engine.stall_speed_rpm", self.stall_speed_rpm, 0.0, true)?;
        check_min(
            "engine.starter_torque_nm",
            self.starter_torque_nm,
            0.0,
            true,
        )?;
        if self.stall_speed_rpm >= self.idle_speed_rpm {
            return Err(CoreError::param(
                "engine.stall_speed_rpm",
                self.stall_speed_rpm,
                format!("below idle_speed_rpm ({})", self.idle_speed_rpm),
            ));
        }
        let full_load = self.full_load.build("engine.full_load")?;
        let friction = self.friction.build("engine.friction")?;
        let exhaust_brake = self.exhaust_brake.build("engine.exhaust_brake")?;
        for (name, t) in [
            ("engine.friction.torque_nm", &friction),
            ("engine.exhaust_brake.torque_nm", &exhaust_brake),
        ] {
            if let Some((i, v)) = t.ys().iter().enumerate().find(|(_, v)| **v < 0.0) {
                return Err(CoreError::param(
                    format!("{name}[{i}]"),
                    v,
                    "a drag torque ≥ 0 (drivelab subtracts it)",
                ));
            }
        }
        let b = &self.torque_build_up;
        let tau = Table1D::named(
            "engine.torque_build_up",
            "speed_rpm",
            b.speed_rpm.clone(),
            "time_constant_s",
            b.time_constant_s.clone(),
            Extrapolation::Clamp,
        )?
        .scale_axis(RPM_TO_RADPS);
        if let Some((i, v)) = tau.ys().iter().enumerate().find(|(_, v)| **v < 0.0) {
            return Err(CoreError::param(
                format!("engine.torque_build_up.time_constant_s[{i}]"),
                v,
                "a time constant ≥ 0 s",
            ));
        }
        let instant = Table1D::named(
            "engine.torque_build_up",
            "instant_speed_rpm",
            b.instant_speed_rpm.clone(),
            "instant_torque_nm",
            b.instant_torque_nm.clone(),
            Extrapolation::Clamp,
        )?
        .scale_axis(RPM_TO_RADPS);
        let f = &self.fuel_map;
        for (i, row) in f.fuel_g_per_h.iter().enumerate() {
            if let Some((j, v)) = row.iter().enumerate().find(|(_, v)| **v < 0.0) {
                return Err(CoreError::param(
                    format!("engine.fuel_map.fuel_g_per_h[{i}][{j}]"),
                    v,
                    "a fuel flow ≥ 0 g/h",
                ));
            }
        }
        let fuel = Table2D::named(
            "engine.fuel_map",
            ["speed_rpm", "torque_nm"],
            f.speed_rpm.clone(),
            f.torque_nm.clone(),
            f.fuel_g_per_h.clone(),
            Extrapolation::Clamp,
        )?
        .scaled(RPM_TO_RADPS, 1.0, 1e-3 / 3600.0);
        // The map must cover the full-load curve, or fuel would be read from a clamped edge.
        let fmax = *f.torque_nm.last().unwrap_or(&0.0);
        if let Some((i, t)) = self
            .full_load
            .torque_nm
            .iter()
            .enumerate()
            .find(|(_, t)| **t > fmax + 1e-9)
        {
            return Err(CoreError::param(
                format!("engine.full_load.torque_nm[{i}]"),
                t,
                format!("at most the fuel map's highest torque ({fmax} N·m): the fuel map must cover the full-load curve"),
            ));
        }
        let th = &self.thermal;
        check_min(
            "engine.thermal.time_constant_s",
            th.time_constant_s,
            0.0,
            true,
        )?;
        for (n, v) in [
            ("nominal_temp_k", th.nominal_temp_k),
            ("ambient_temp_k", th.ambient_temp_k),
            ("initial_temp_k", th.initial_temp_k),
        ] {
            check_min(&format!("engine.thermal.{n}"), v, 0.0, false)?;
        }
        let curves = CurveSet::merge([&full_load, &friction, &instant]);
        let emissions = self.emissions.as_ref().map(|e| e.build()).transpose()?;
        Ok(Engine {
            emissions,
            curves,
            inertia: KgM2(self.inertia_kgm2),
            idle_speed: RadPerSec::from_rpm(self.idle_speed_rpm),
            stall_speed: self.stall_speed_rpm * RPM_TO_RADPS,
            start_speed: self.start_speed_rpm * RPM_TO_RADPS,
            starter_torque: self.starter_torque_nm,
            full_load,
            friction,
            exhaust_brake,
            tau: tau.clone(),
            fuel,
            thermal: th.clone(),
            thermal_gain: CachedLagGain::default(),
            tau_gain: (f64::NAN, tau.clone()),
            state: EngineState {
                dyn_torque_nm: 0.0,
                temp_k: th.initial_temp_k,
                running: true,
            },
        })
    }
}

impl Engine {
    /// Full-load net torque at `w`.
    #[inline]
    pub fn max_torque(&self, w: RadPerSec) -> NewtonMeters {
        NewtonMeters(self.full_load.eval(w.0))
    }
    /// Motoring friction at `w` (≥ 0).
    #[inline]
    pub fn friction(&self, w: RadPerSec) -> NewtonMeters {
        NewtonMeters(self.friction.eval(w.0))
    }
    /// Fuel flow at a fuelled operating point of net torque `t`.
    #[inline]
    pub fn fuel_rate(&self, w: RadPerSec, t: NewtonMeters) -> KgPerSec {
        KgPerSec(self.fuel.eval(w.0, t.0).max(0.0))
    }
    /// The full-load curve (speed axis in rad/s).
    pub fn full_load_curve(&self) -> &Table1D {
        &self.full_load
    }

    /// Advances the engine over a step of `h` at speed `w` (start of step).
    #[inline]
    pub fn step(&mut self, cmd: &EngineCmd, w: RadPerSec, h: Seconds) -> EngineOut {
        let mut out = EngineOut::new(0.0, 0.0, 0.0, 0.0, 0.0);
        self.step_into(cmd, w, h, &mut out);
        out
    }

    /// As [`Engine::step`], writing into `out` (the component keeps its output in place: no
    /// copy of the result through the stack).
    pub fn step_into(&mut self, cmd: &EngineCmd, w: RadPerSec, h: Seconds, out: &mut EngineOut) {
        *out = self.step_value(cmd, w, h);
    }

    #[inline(always)]
    fn step_value(&mut self, cmd: &EngineCmd, w: RadPerSec, h: Seconds) -> EngineOut {
        let (w, h) = (w.0, h.0);
        let [tmax, fr, inst_max] = self.curves.eval(w);
        let st = &mut self.state;
        // Start / stop / stall.
        if !cmd.ignition {
            st.running = false;
        } else if !st.running && w >= self.start_speed {
            st.running = true;
        } else if st.running && w < self.stall_speed {
            st.running = false;
        }
        let target = if st.running {
            self.thermal.nominal_temp_k
        } else {
            self.thermal.ambient_temp_k
        };
        if st.temp_k != target {
            st.temp_k +=
                self.thermal_gain.get(h, self.thermal.time_constant_s) * (target - st.temp_k);
        }
        if !st.running {
            st.dyn_torque_nm = 0.0;
            let starter = if cmd.ignition {
                self.starter_torque
            } else {
                0.0
            };
            // A stopped engine's friction opposes its motion and holds it at rest: it fades
            // to zero within `STOP_BAND` rad/s of standstill (and turns with the speed's sign),
            // so a curve with friction at 0 rpm does not turn the engine backwards.
            let fr = fr * (w / STOP_BAND).clamp(-1.0, 1.0);
            let mut out = EngineOut::new(starter - fr, 0.0, 0.0, tmax, fr.abs());
            out.starter = NewtonMeters(starter);
            return out;
        }
        let req = (cmd.torque.0 - fr).clamp(-fr, tmax.max(-fr));
        let inst = req.min(inst_max);
        let dyn_req = req - inst;
        st.dyn_torque_nm = if dyn_req > st.dyn_torque_nm {
            if self.tau_gain.0 != h {
                let gains = self.tau.ys().iter().map(|&tau| lag_gain(h, tau)).collect();
                self.tau_gain = (
                    h,
                    Table1D::new(
                        "engine.torque_build_up",
                        self.tau.xs().to_vec(),
                        gains,
                        Extrapolation::Clamp,
                    )
                    .unwrap_or_else(|_| Table1D::constant(1.0)),
                );
            }
            st.dyn_torque_nm + self.tau_gain.1.eval(w) * (dyn_req - st.dyn_torque_nm)
        } else {
            dyn_req
        };
        let t = (inst + st.dyn_torque_nm).min(tmax);
        let fuelled = t > -fr + 1e-9;
        let fuel = if fuelled {
            self.fuel.eval(w, t).max(0.0)
        } else {
            0.0
        };
        let eb = if cmd.exhaust_brake && !fuelled {
            self.exhaust_brake.eval(w)
        } else {
            0.0
        };
        EngineOut::new(t - eb, t + fr, fuel, tmax, fr)
    }
}

/// The engine on a vehicle's crankshaft: the [`Engine`] model, its commands and measurements.
///
/// Reads its indicated-torque, ignition and exhaust-brake commands (the ECU's, or a hybrid
/// controller's); puts the net torque on the `crank` shaft with its inertia; meters its
/// positive work at the flywheel (**source**), the work it absorbs when motored (**loss**) and
/// the starter's work — a **source** of its own on a vehicle without a DC bus (the starter
/// battery is not modelled), an internal transfer on one with a DC bus, where the starter draws
/// its power from the battery at the start-of-step speed and meters what it drew beyond its work
/// (charged at mid-step) as its loss — the same convention as the electric machine's loss meter,
/// which closes the battery's balance exactly (a fraction of a watt-hour a run, either sign).
#[derive(Debug, Clone)]
pub struct EngineComponent {
    pub engine: Engine,
    cmd_names: [&'static str; 3],
    crank: ShaftId,
    torque: TorqueId,
    cmd: [SignalId; 3],
    first: SignalId,
    dc: bool,
    out: EngineOut,
    w_start: f64,
    pos: f64,
    neg: f64,
    starter: f64,
    starter_loss: f64,
    fuel_kg: f64,
    /// Each mapped species' signal and mass since the start, kg.
    emitted: Vec<(SignalId, f64)>,
}

/// Commands the engine reads: indicated torque, ignition, exhaust brake.
pub const ENGINE_COMMANDS: [&str; 3] = [
    "EngineCmd_Torque_Nm",
    "EngineCmd_Ignition_bool",
    "EngineCmd_ExhaustBrake_bool",
];

impl EngineComponent {
    /// The engine reading `commands` (torque, ignition, exhaust brake), starting in steady idle
    /// against `idle_load_nm` (what the auxiliaries take at idle), so that a controller with
    /// external reset starts from equilibrium; `dc`: its starter draws from the vehicle's DC
    /// bus (a hybrid's battery).
    pub fn new(engine: Engine, commands: [&'static str; 3], idle_load_nm: f64, dc: bool) -> Self {
        let fr = engine.friction(engine.idle_speed).0;
        let out = EngineOut {
            torque: NewtonMeters(idle_load_nm),
            indicated: NewtonMeters(fr + idle_load_nm),
            ..EngineOut::default()
        };
        Self {
            engine,
            cmd_names: commands,
            crank: ShaftId::default(),
            torque: TorqueId::default(),
            cmd: [SignalId(0); 3],
            first: SignalId(0),
            dc,
            out,
            w_start: 0.0,
            pos: 0.0,
            neg: 0.0,
            starter: 0.0,
            starter_loss: 0.0,
            fuel_kg: 0.0,
            emitted: Vec::new(),
        }
    }
}

impl EngineComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let we = p.speed(self.crank);
        let o = &self.out;
        let st = &self.engine.state;
        let v = [
            we,
            we * (1.0 / RPM_TO_RADPS),
            o.torque.0,
            o.indicated.0,
            o.max_torque.0,
            o.fuel.0 * 1e3,
            self.fuel_kg,
            st.temp_k,
            if st.running { 1.0 } else { 0.0 },
            self.pos,
            self.neg,
            self.starter,
        ];
        write_block(p, self.first, v);
        if self.dc {
            p.set(SignalId(self.first.0 + 12), self.starter_loss);
        }
        for &(id, m) in &self.emitted {
            p.set(id, m);
        }
    }
}

impl Component for EngineComponent {
    fn name(&self) -> &'static str {
        "engine"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.crank = a.shaft("crank", "crank");
        a.inertia(self.crank, self.engine.inertia.0);
        self.torque = a.torque(self.crank);
        self.first = a.signal("Engine_Speed_radps", "crankshaft speed")?;
        a.signal("Engine_Speed_rpm", "crankshaft speed")?;
        a.signal("Engine_Torque_Nm", "net torque at the flywheel")?;
        a.signal(
            "Engine_IndicatedTorque_Nm",
            "torque the fuel delivers above motoring",
        )?;
        a.signal(
            "Engine_MaxTorque_Nm",
            "full-load torque at the current speed",
        )?;
        a.signal("Engine_FuelRate_gps", "fuel mass flow")?;
        a.signal("Engine_FuelMass_kg", "fuel used since the start")?;
        a.signal("Engine_Temp_K", "engine temperature (warm-up model)")?;
        a.signal("Engine_Running_bool", "engine firing")?;
        a.meter(
            "Engine_PositiveWork_J",
            "positive work at the flywheel since the start",
            Role::Source,
            "engine_positive",
            "engine",
        )?;
        a.meter(
            "Engine_NegativeWork_J",
            "work absorbed by engine friction and exhaust brake",
            Role::Loss,
            "engine_negative",
            "engine",
        )?;
        a.meter(
            "Engine_StarterWork_J",
            "work the starter motor put into the crankshaft",
            if self.dc {
                Role::Internal
            } else {
                Role::Source
            },
            "starter",
            "engine",
        )?;
        if self.dc {
            a.dc_load();
            a.meter(
                "Engine_StarterLoss_J",
                "what the starter drew from the battery beyond its work",
                Role::Loss,
                "starter_losses",
                "electric",
            )?;
        }
        self.emitted.clear();
        if let Some(e) = &self.engine.emissions {
            for k in e.species() {
                let (key, name) = crate::emissions::SPECIES[k];
                let id = a.signal(
                    name,
                    &format!(
                        "engine-out {} since the start (emission map)",
                        key.to_uppercase()
                    ),
                )?;
                self.emitted.push((id, 0.0));
            }
        }
        Ok(())
    }
    fn init(&mut self, s: &mut Setup<'_>) {
        s.set_speed(self.crank, self.engine.idle_speed.0);
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        for (i, n) in self.cmd_names.iter().enumerate() {
            self.cmd[i] = c.lookup(n)?;
        }
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let w = s.start_speed(self.crank);
        let bus = s.bus();
        let cmd = EngineCmd {
            torque: NewtonMeters(bus.get(self.cmd[0])),
            ignition: bus.get(self.cmd[1]) >= 0.5,
            exhaust_brake: bus.get(self.cmd[2]) >= 0.5,
        };
        self.engine
            .step_into(&cmd, RadPerSec(w), Seconds(s.h()), &mut self.out);
        s.set_torque(self.torque, self.out.torque.0);
        if self.dc {
            s.dc_draw(self.out.starter.0 * w);
        }
        self.w_start = w;
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let h = s.h();
        let we_mid = 0.5 * (self.w_start + s.speed(self.crank));
        let starter = self.out.starter.0;
        let st_work = starter * we_mid * h;
        let e_work = (self.out.torque.0 - starter) * we_mid * h;
        self.starter += st_work;
        if self.dc {
            self.starter_loss += starter * self.w_start * h - st_work;
        }
        if e_work >= 0.0 {
            self.pos += e_work;
        } else {
            self.neg -= e_work;
        }
        self.fuel_kg += self.out.fuel.0 * h;
        // Emissions where the engine burns fuel, at the operating point its fuel is read at.
        if let Some(e) = &self.engine.emissions {
            if self.out.fuel.0 > 0.0 {
                for (m, f) in self
                    .emitted
                    .iter_mut()
                    .zip(e.flows(self.w_start, self.out.torque.0))
                {
                    m.1 += f * 1e-3 * h;
                }
            }
        }

        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub fn test_engine() -> EngineParams {
        EngineParams {
            inertia_kgm2: 2.0,
            idle_speed_rpm: 600.0,
            stall_speed_rpm: 250.0,
            start_speed_rpm: 400.0,
            starter_torque_nm: 300.0,
            full_load: SpeedTorqueCurve {
                speed_rpm: vec![600.0, 1200.0, 2400.0],
                torque_nm: vec![600.0, 1000.0, 800.0],
            },
            friction: SpeedTorqueCurve {
                speed_rpm: vec![0.0, 2400.0],
                torque_nm: vec![0.0, 120.0],
            },
            exhaust_brake: SpeedTorqueCurve {
                speed_rpm: vec![0.0, 2400.0],
                torque_nm: vec![0.0, 200.0],
            },
            torque_build_up: TorqueBuildUpParams {
                speed_rpm: vec![0.0, 3000.0],
                time_constant_s: vec![0.5, 0.5],
                instant_speed_rpm: vec![0.0, 3000.0],
                instant_torque_nm: vec![300.0, 300.0],
            },
            fuel_map: FuelMapParams {
                speed_rpm: vec![0.0, 3000.0],
                torque_nm: vec![-200.0, 0.0, 1200.0],
                fuel_g_per_h: vec![vec![0.0, 1000.0, 30000.0], vec![0.0, 5000.0, 60000.0]],
            },
            thermal: ThermalParams {
                time_constant_s: 50.0,
                nominal_temp_k: 368.0,
                ambient_temp_k: 298.0,
                initial_temp_k: 298.0,
            },
            emissions: None,
        }
    }

    /// A step in request above the instant torque: instant part at once, the rest as the exact
    /// first-order response `T(t) = T_inst + (T_req − T_inst)(1 − e^{−t/τ})`.
    #[test]
    fn torque_build_up_is_instant_part_plus_exact_lag() {
        let mut e = test_engine().build().unwrap();
        let w = RadPerSec::from_rpm(1200.0);
        // Friction at 1200 rpm is 60 N·m: an indicated request of 960 is 900 net.
        let cmd = EngineCmd {
            torque: NewtonMeters(960.0),
            ignition: true,
            exhaust_brake: false,
        };
        let h = 1e-3;
        for k in 1..=2000 {
            let out = e.step(&cmd, w, Seconds(h));
            let t = k as f64 * h;
            let exact = 300.0 + 600.0 * (1.0 - (-t / 0.5f64).exp());
            assert!(
                (out.torque.0 - exact).abs() < 1e-9,
                "t={t}: {} vs {exact}",
                out.torque.0
            );
        }
        // Lifting off takes effect at once.
        let out = e.step(
            &EngineCmd {
                torque: NewtonMeters(160.0),
                ..cmd
            },
            w,
            Seconds(h),
        );
        assert!((out.torque.0 - 100.0).abs() < 1e-12);
        assert!((out.indicated.0 - 160.0).abs() < 1e-12);
    }

    #[test]
    fn request_is_limited_to_full_load_and_motoring() {
        let mut e = test_engine().build().unwrap();
        let w = RadPerSec::from_rpm(600.0);
        let cmd = EngineCmd {
            torque: NewtonMeters(5000.0),
            ignition: true,
            exhaust_brake: false,
        };
        let mut out = EngineOut::default();
        for _ in 0..20_000 {
            out = e.step(&cmd, w, Seconds(1e-3));
        }
        assert!((out.torque.0 - 600.0).abs() < 1e-6);
        let out = e.step(
            &EngineCmd {
                torque: NewtonMeters(0.0),
                exhaust_brake: true,
                ..cmd
            },
            w,
            Seconds(1e-3),
        );
        assert!(
            (out.torque.0 + 30.0 + 50.0).abs() < 1e-9,
            "friction 30 + exhaust 50: {}",
            out.torque.0
        );
        assert_eq!(out.fuel.0, 0.0, "fuel cut under motoring");
    }

    #[test]
    fn warm_up_follows_first_order_to_nominal_not_the_sum() {
        let mut e = test_engine().build().unwrap();
        let cmd = EngineCmd {
            torque: NewtonMeters(0.0),
            ignition: true,
            exhaust_brake: false,
        };
        for _ in 0..50_000 {
            e.step(&cmd, RadPerSec(100.0), Seconds(1e-3));
        }
        let exact = 368.0 - 70.0 * (-1.0f64).exp();
        assert!((e.state.temp_k - exact).abs() < 1e-6, "{}", e.state.temp_k);
    }

    #[test]
    fn stalls_below_stall_speed_and_restarts_with_the_starter() {
        let mut e = test_engine().build().unwrap();
        let cmd = EngineCmd {
            torque: NewtonMeters(0.0),
            ignition: true,
            exhaust_brake: false,
        };
        e.step(&cmd, RadPerSec(10.0), Seconds(1e-3));
        assert!(!e.state.running);
        let out = e.step(&cmd, RadPerSec(10.0), Seconds(1e-3));
        assert!(out.torque.0 > 250.0, "starter cranks");
        e.step(&cmd, RadPerSec::from_rpm(450.0), Seconds(1e-3));
        assert!(e.state.running);
    }

    /// A stopped engine on a friction curve that is 40 N·m at 0 rpm: the friction opposes the
    /// motion either way and vanishes at rest, so the engine comes to rest and stays there.
    #[test]
    fn a_stopped_engine_comes_to_rest_and_does_not_turn_backwards() {
        let mut p = test_engine();
        p.friction = SpeedTorqueCurve {
            speed_rpm: vec![0.0, 3000.0],
            torque_nm: vec![40.0, 40.0],
        };
        let mut e = p.build().unwrap();
        let off = EngineCmd {
            torque: NewtonMeters(0.0),
            ignition: false,
            exhaust_brake: false,
        };
        let h = Seconds(1e-3);
        assert_eq!(e.step(&off, RadPerSec(0.0), h).torque.0, 0.0);
        assert!((e.step(&off, RadPerSec(0.5), h).torque.0 + 20.0).abs() < 1e-9);
        assert!((e.step(&off, RadPerSec(-0.5), h).torque.0 - 20.0).abs() < 1e-9);
        assert_eq!(e.step(&off, RadPerSec(50.0), h).torque.0, -40.0);
        // Spinning down on its own inertia: it stops at rest, never below.
        let j = p.inertia_kgm2;
        let mut w = 30.0;
        for _ in 0..20_000 {
            w += e.step(&off, RadPerSec(w), h).torque.0 / j * h.0;
            assert!(w > -1e-9, "{w}");
        }
        assert!(w.abs() < 1e-3, "{w}");
    }

    #[test]
    fn rejects_a_fuel_map_that_does_not_cover_full_load() {
        let mut p = test_engine();
        p.fuel_map.torque_nm = vec![-200.0, 0.0, 900.0];
        let e = p.build().unwrap_err().to_string();
        assert!(
            e.contains("engine.full_load.torque_nm[1]") && e.contains("cover"),
            "{e}"
        );
    }
}
