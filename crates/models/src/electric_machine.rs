//! Electric machine with its power electronics (seed 003 §6.4.4, App. A.4): torque limits,
//! loss map, torque response, speed or torque control, current, warming and derating.
//!
//! # Sign convention
//! Shaft torque `T > 0` drives (motoring), `T < 0` brakes (generating). Electric power
//! `P_el > 0` is drawn from the DC bus, `< 0` fed back. Current `i = P_el / u` (eq. 6.13, with
//! the efficiency written as the loss it stands for).
//!
//! # Equations
//! * torque response, first order (eq. 6.10): `T⁺ = T + (1 − e^{−h/τ₁})·(T_des − T)`, exact for
//!   a held demand; `T_des` is limited to `[−T_gen,max(ω)·d, T_mot,max(ω)·d]` with the derating
//!   factor `d` below;
//! * losses of machine and inverter from a map over speed × torque (eq. 6.11),
//!   `P_loss = f(ω, T) ≥ 0`, so `P_el = T·ω + P_loss` and the efficiency is (eq. 6.12)
//!   `η = Tω / (Tω + P_loss)` motoring and `η = (|T|ω − P_loss)/(|T|ω)` generating;
//! * the DC bus limits the machine: when `P_el` would leave the battery's allowed window
//!   `[−P_charge,max, P_discharge,max]` the torque is scaled back to it (a BMS limit, reported
//!   as the torque actually delivered, never silently different from what the shaft sees);
//! * temperature (eqs 6.14–6.16): the losses heat the machine through the two thermal
//!   resistances, `ϑ_target = ϑ_coolant + P_loss·(R_th,1 + R_th,2)`, followed with the heat time
//!   constant: `ϑ⁺ = ϑ + (1 − e^{−h/τ_heat})·(ϑ_target − ϑ)`;
//! * derating: above `derate_start_k` both torque limits fall linearly to zero at
//!   `derate_end_k` (`d = 1` below the start).
//!
//! # Control modes (App. A.4.2 `Elmotor_CmdRefSwitch_B`)
//! Torque mode passes the reference torque (open-loop feed-forward). Speed mode runs the local
//! PI controller `T_des = K_p·(ω* − ω) + I`, `I⁺ = I + K_i·(ω* − ω)·h`, the integrator held within
//! the torque limits (no wind-up).
//!
//! **Key decision:** every loss of machine and inverter is on the electric side — the shaft
//! carries exactly `T` — which is what a loss map measured at the DC terminals means, and
//! makes the machine's audit one line: `E_el = W_shaft + E_loss`.

use drivelab_core::component::{Component, Role, ShaftId, TorqueId};
use drivelab_core::lag::CachedLagGain;
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::table::{CurveSet, Extrapolation, Table1D, Table2D};
use drivelab_core::units::{Kelvin, KgM2, NewtonMeters, RadPerSec, Seconds, Watts, RPM_TO_RADPS};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_inertia, check_min, SpeedTorqueCurve};

/// Where the machine joins the driveline.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MachinePosition {
    /// Between clutch and gearbox (pre-transmission parallel hybrid, seed 003 §7.1).
    P2,
    /// At the gearbox output, before the axle.
    P3,
    /// At the wheels (after the axle).
    P4,
}

/// Power-loss map over speed × torque, W.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PowerLossMapParams {
    pub speed_rpm: Vec<f64>,
    /// Torque axis, N·m, negative for generating.
    pub torque_nm: Vec<f64>,
    /// One row per speed, one loss per torque, W (≥ 0).
    pub loss_w: Vec<Vec<f64>>,
}

/// Thermal model (seed 003 eqs 6.14–6.16) and derating.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MachineThermalParams {
    /// Thermal resistance rotor → stator, K/W (`Rth1`).
    pub rth_rotor_stator_k_per_w: f64,
    /// Thermal resistance stator → coolant, K/W (`Rth2`).
    pub rth_stator_coolant_k_per_w: f64,
    /// Heat time constant of the machine's thermal mass, s (`theat`).
    pub time_constant_s: f64,
    /// Coolant (surrounding) temperature, K.
    pub coolant_temp_k: f64,
    /// Temperature at the start of a run, K.
    pub initial_temp_k: f64,
    /// Torque limits start to fall at this temperature, K.
    pub derate_start_k: f64,
    /// Torque limits reach zero at this temperature, K.
    pub derate_end_k: f64,
}

/// An electric machine as written in a vehicle file (`[electric_machine]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ElectricMachineParams {
    pub position: MachinePosition,
    /// Mechanical join (seed 003 eq. 6.23): machine speed ÷ speed of the shaft it joins.
    #[serde(default = "one")]
    pub join_ratio: f64,
    /// Inertia of the join's gears, on the joined shaft, kg·m² (eq. 6.24 `J_join`).
    #[serde(default)]
    pub join_inertia_kgm2: f64,
    /// Rotor inertia, kg·m².
    pub inertia_kgm2: f64,
    /// Torque response time constant, s (`tcm1`).
    pub time_constant_s: f64,
    /// Largest motoring torque over speed (`max_torque` over `w_maxtq`).
    pub max_torque: SpeedTorqueCurve,
    /// Largest generating torque (magnitude) over speed; the motoring curve when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_generating_torque: Option<SpeedTorqueCurve>,
    /// Machine + inverter losses (`Ploss` over `w_Ploss`, `T_Ploss`).
    pub loss_map: PowerLossMapParams,
    pub thermal: MachineThermalParams,
    /// Speed controller proportional gain, N·m per rad/s (`PID_P`).
    #[serde(default = "kp")]
    pub speed_kp_nm_per_radps: f64,
    /// Speed controller integral gain, N·m per rad (`PID_I`).
    #[serde(default = "ki")]
    pub speed_ki_nm_per_rad: f64,
}

fn one() -> f64 {
    1.0
}
fn kp() -> f64 {
    5.0
}
fn ki() -> f64 {
    50.0
}

/// What the machine is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MachineCmd {
    /// Reference torque (torque mode), N·m.
    pub torque: NewtonMeters,
    /// Speed mode instead of torque mode.
    pub speed_mode: bool,
    /// Reference speed (speed mode), rad/s.
    pub speed: RadPerSec,
}

/// What the machine delivers over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MachineOut {
    /// Shaft torque, N·m.
    pub torque: NewtonMeters,
    /// Power drawn from the DC bus (negative: fed back), W.
    pub electric_power: Watts,
    /// Machine + inverter loss, W.
    pub loss: Watts,
    /// Motoring and generating limits at this speed (magnitudes, derated), N·m.
    pub max_motoring: NewtonMeters,
    pub max_generating: NewtonMeters,
}

/// The machine's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MachineState {
    pub torque: f64,
    pub temp_k: f64,
    integral: f64,
}

/// The runtime machine.
#[derive(Debug, Clone)]
pub struct ElectricMachine {
    pub position: MachinePosition,
    pub join_ratio: f64,
    /// Rotor inertia, kg·m², and the join's own inertia on the joined shaft.
    pub inertia: KgM2,
    pub join_inertia: KgM2,
    tau: f64,
    gain: CachedLagGain,
    /// Motoring and generating limits over rad/s, one look-up for both.
    limits: CurveSet<2>,
    peak: (f64, f64),
    loss: Table2D,
    rth: f64,
    tau_heat: f64,
    heat_gain: CachedLagGain,
    coolant: f64,
    /// Derating: end temperature and 1/(end − start).
    derate: (f64, f64),
    kp: f64,
    ki: f64,
    pub state: MachineState,
}

impl ElectricMachineParams {
    /// Validates into a runtime machine.
    pub fn build(&self) -> Result<ElectricMachine, CoreError> {
        check_min("electric_machine.join_ratio", self.join_ratio, 0.0, false)?;
        check_inertia(
            "electric_machine.join_inertia_kgm2",
            self.join_inertia_kgm2,
            true,
        )?;
        check_inertia("electric_machine.inertia_kgm2", self.inertia_kgm2, false)?;
        check_min(
            "electric_machine.time_constant_s",
            self.time_constant_s,
            0.0,
            true,
        )?;
        check_min(
            "electric_machine.speed_kp_nm_per_radps",
            self.speed_kp_nm_per_radps,
            0.0,
            true,
        )?;
        check_min(
            "electric_machine.speed_ki_nm_per_rad",
            self.speed_ki_nm_per_rad,
            0.0,
            true,
        )?;
        let curve = |c: &SpeedTorqueCurve, what: &str| -> Result<Table1D, CoreError> {
            for (i, t) in c.torque_nm.iter().enumerate() {
                if !(t.is_finite() && *t >= 0.0) {
                    return Err(CoreError::param(
                        format!("{what}.torque_nm[{i}]"),
                        t,
                        "a torque magnitude ≥ 0",
                    ));
                }
            }
            c.build(what)
        };
        let max_mot = curve(&self.max_torque, "electric_machine.max_torque")?;
        let max_gen = match &self.max_generating_torque {
            Some(c) => curve(c, "electric_machine.max_generating_torque")?,
            None => max_mot.clone(),
        };
        let m = &self.loss_map;
        for (i, row) in m.loss_w.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if !(v.is_finite() && *v >= 0.0) {
                    return Err(CoreError::param(
                        format!("electric_machine.loss_map.loss_w[{i}][{j}]"),
                        v,
                        "a finite power loss ≥ 0 W (a negative loss would create energy)",
                    ));
                }
            }
        }
        let loss = Table2D::named(
            "electric_machine.loss_map",
            ["speed_rpm", "torque_nm"],
            m.speed_rpm.clone(),
            m.torque_nm.clone(),
            m.loss_w.clone(),
            Extrapolation::Clamp,
        )?
        .scaled(RPM_TO_RADPS, 1.0, 1.0);
        // The map must cover what the machine can do: its torque axis both limits, its speed
        // axis the top of the torque curve (held edges would otherwise invent losses).
        let (t_lo, t_hi) = (m.torque_nm[0], m.torque_nm[m.torque_nm.len() - 1]);
        if t_hi < max_mot.max_value() - 1e-9 || -t_lo < max_gen.max_value() - 1e-9 {
            return Err(CoreError::param(
                "electric_machine.loss_map.torque_nm",
                format!("[{t_lo}, {t_hi}]"),
                format!(
                    "an axis covering the torque limits, −{} to {} N·m",
                    max_gen.max_value(),
                    max_mot.max_value()
                ),
            ));
        }
        let top = self.max_torque.speed_rpm.last().copied().unwrap_or(0.0);
        let s_hi = m.speed_rpm.last().copied().unwrap_or(0.0);
        if s_hi < top {
            return Err(CoreError::param(
                "electric_machine.loss_map.speed_rpm",
                s_hi,
                format!("an axis up to the torque curve's top speed, {top} rpm"),
            ));
        }
        let th = &self.thermal;
        check_min(
            "electric_machine.thermal.rth_rotor_stator_k_per_w",
            th.rth_rotor_stator_k_per_w,
            0.0,
            true,
        )?;
        check_min(
            "electric_machine.thermal.rth_stator_coolant_k_per_w",
            th.rth_stator_coolant_k_per_w,
            0.0,
            true,
        )?;
        check_min(
            "electric_machine.thermal.time_constant_s",
            th.time_constant_s,
            0.0,
            true,
        )?;
        check_min(
            "electric_machine.thermal.coolant_temp_k",
            th.coolant_temp_k,
            0.0,
            false,
        )?;
        check_min(
            "electric_machine.thermal.initial_temp_k",
            th.initial_temp_k,
            0.0,
            false,
        )?;
        check_min(
            "electric_machine.thermal.derate_start_k",
            th.derate_start_k,
            0.0,
            false,
        )?;
        if th.derate_end_k.is_nan() || th.derate_end_k <= th.derate_start_k {
            return Err(CoreError::param(
                "electric_machine.thermal.derate_end_k",
                th.derate_end_k,
                format!(
                    "above electric_machine.thermal.derate_start_k ({})",
                    th.derate_start_k
                ),
            ));
        }
        Ok(ElectricMachine {
            position: self.position,
            join_ratio: self.join_ratio,
            inertia: KgM2(self.inertia_kgm2),
            join_inertia: KgM2(self.join_inertia_kgm2),
            tau: self.time_constant_s,
            gain: CachedLagGain::default(),
            limits: CurveSet::merge([&max_mot, &max_gen]),
            peak: (max_mot.max_value(), max_gen.max_value()),
            loss,
            rth: th.rth_rotor_stator_k_per_w + th.rth_stator_coolant_k_per_w,
            tau_heat: th.time_constant_s,
            heat_gain: CachedLagGain::default(),
            coolant: th.coolant_temp_k,
            derate: (th.derate_end_k, 1.0 / (th.derate_end_k - th.derate_start_k)),
            kp: self.speed_kp_nm_per_radps,
            ki: self.speed_ki_nm_per_rad,
            state: MachineState {
                torque: 0.0,
                temp_k: th.initial_temp_k,
                integral: 0.0,
            },
        })
    }
}

impl ElectricMachine {
    /// Derating factor at the present temperature (1 = full torque).
    #[inline]
    pub fn derate_factor(&self) -> f64 {
        let (end, inv_span) = self.derate;
        ((end - self.state.temp_k) * inv_span).clamp(0.0, 1.0)
    }

    /// Motoring and generating torque limits (magnitudes, derated) at `w`.
    #[inline]
    pub fn limits(&self, w: RadPerSec) -> (NewtonMeters, NewtonMeters) {
        let d = self.derate_factor();
        let [m, g] = self.limits.eval(w.0.abs());
        (NewtonMeters(m * d), NewtonMeters(g * d))
    }

    /// Machine + inverter loss at speed `w` and torque `t` (eq. 6.11), W.
    #[inline]
    pub fn loss(&self, w: RadPerSec, t: NewtonMeters) -> Watts {
        Watts(self.loss.eval(w.0.abs(), t.0))
    }

    /// Power drawn from the DC bus at `(w, t)`, W (negative: generating).
    #[inline]
    pub fn electric_power(&self, w: RadPerSec, t: NewtonMeters) -> Watts {
        Watts(t.0 * w.0 + self.loss(w, t).0)
    }

    /// Efficiency at `(w, t)` (eq. 6.12; generating: electric out over mechanical in); `None`
    /// where no power flows or the losses exceed what is converted.
    pub fn efficiency(&self, w: RadPerSec, t: NewtonMeters) -> Option<f64> {
        let p_mech = t.0 * w.0;
        let l = self.loss(w, t).0;
        if p_mech > 0.0 {
            Some(p_mech / (p_mech + l))
        } else if p_mech < 0.0 && -p_mech > l {
            Some((-p_mech - l) / -p_mech)
        } else {
            None
        }
    }

    /// One step at shaft speed `w` with the DC bus allowing `[−p_charge_max, p_discharge_max]`.
    #[inline]
    pub fn step(
        &mut self,
        cmd: &MachineCmd,
        w: RadPerSec,
        h: Seconds,
        p_discharge_max: Watts,
        p_charge_max: Watts,
    ) -> MachineOut {
        let (mot, gen) = self.limits(w);
        let (mot, gen) = (mot.0, gen.0);
        let st = &mut self.state;
        let desired = if cmd.speed_mode {
            let e = cmd.speed.0 - w.0;
            st.integral = (st.integral + self.ki * e * h.0).clamp(-gen, mot);
            self.kp * e + st.integral
        } else {
            st.integral = st.torque;
            cmd.torque.0
        }
        .clamp(-gen, mot);
        let t = self.gain.approach(st.torque, desired, h.0, self.tau);
        let (t, loss) = self.within_window(w, t, p_discharge_max, p_charge_max);
        let st = &mut self.state;
        st.torque = t;
        let target = self.coolant + loss * self.rth;
        st.temp_k += self.heat_gain.get(h.0, self.tau_heat) * (target - st.temp_k);
        MachineOut {
            torque: NewtonMeters(t),
            electric_power: Watts(t * w.0 + loss),
            loss: Watts(loss),
            max_motoring: NewtonMeters(mot),
            max_generating: NewtonMeters(gen),
        }
    }

    /// Torque `t` at `w` scaled back to the DC bus's window `[−p_charge_max, p_discharge_max]`
    /// (one secant step on the loss map, within a fraction of a percent; the power drawn is
    /// what results), and its loss, W.
    #[inline]
    pub fn within_window(
        &self,
        w: RadPerSec,
        t: f64,
        p_discharge_max: Watts,
        p_charge_max: Watts,
    ) -> (f64, f64) {
        let loss = self.loss.eval(w.0.abs(), t);
        let p = t * w.0 + loss;
        let scale = if p > p_discharge_max.0 && p > 0.0 {
            (p_discharge_max.0 / p).max(0.0)
        } else if p < -p_charge_max.0 && p < 0.0 {
            (p_charge_max.0 / -p).max(0.0)
        } else {
            1.0
        };
        if scale < 1.0 {
            let t = t * scale;
            (t, self.loss.eval(w.0.abs(), t))
        } else {
            (t, loss)
        }
    }

    /// Peak motoring and generating torque (magnitudes, not derated), N·m.
    pub fn peak_torques(&self) -> (f64, f64) {
        self.peak
    }

    /// Temperature, K.
    pub fn temperature(&self) -> Kelvin {
        Kelvin(self.state.temp_k)
    }
}

/// The electric machine on a vehicle: joined to a shaft through its join ratio `r` (seed 003
/// eq. 6.23–6.24: torque `T·r`, inertia `J·r²` plus the join's) — by default the gearbox input
/// (P2), the propeller shaft (P3: it reaches the wheels through the axle) or the wheels (P4);
/// reads its torque / speed-mode commands; draws its electric power from the DC bus within the
/// battery's window less what the loads before it drew. Meters its shaft work (**internal**:
/// the drivetrain counts it as an external torque's work) and its losses (**loss**).
#[derive(Debug, Clone)]
pub struct ElectricMachineComponent {
    pub machine: ElectricMachine,
    shaft: ShaftId,
    torque: TorqueId,
    cmd: [SignalId; 3],
    first: SignalId,
    last: MachineOut,
    stepped: bool,
    w0: f64,
    t_shaft: f64,
    work: f64,
    loss: f64,
}

/// The machine's commands: torque, speed mode, speed.
pub const MACHINE_COMMANDS: [&str; 3] = [
    "EmCmd_Torque_Nm",
    "EmCmd_SpeedMode_bool",
    "EmCmd_Speed_radps",
];

impl ElectricMachineComponent {
    pub fn new(machine: ElectricMachine) -> Self {
        Self {
            machine,
            shaft: ShaftId::default(),
            torque: TorqueId::default(),
            cmd: [SignalId(0); 3],
            first: SignalId(0),
            last: MachineOut::default(),
            stepped: false,
            w0: 0.0,
            t_shaft: 0.0,
            work: 0.0,
            loss: 0.0,
        }
    }
}

impl ElectricMachineComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let w_m = p.speed(self.shaft) * self.machine.join_ratio;
        let (mot, gen) = if self.stepped {
            (self.last.max_motoring.0, self.last.max_generating.0)
        } else {
            let (m, g) = self.machine.limits(RadPerSec(w_m));
            (m.0, g.0)
        };
        let power = self.last.electric_power.0;
        let u = p.dc_voltage();
        write_block(
            p,
            self.first,
            [
                self.machine.state.torque,
                w_m,
                w_m * (1.0 / RPM_TO_RADPS),
                if u > 0.0 { power / u } else { 0.0 },
                power,
                self.machine.state.temp_k,
                mot,
                gen,
                self.work,
                self.loss,
            ],
        );
    }
}

impl Component for ElectricMachineComponent {
    fn name(&self) -> &'static str {
        "electric_machine"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        let default = match self.machine.position {
            MachinePosition::P2 => "gearbox_in",
            MachinePosition::P3 => "gearbox_out",
            MachinePosition::P4 => "wheels",
        };
        self.shaft = a.shaft("shaft", default);
        let r = self.machine.join_ratio;
        a.inertia(
            self.shaft,
            self.machine.inertia.0 * r * r + self.machine.join_inertia.0,
        );
        self.torque = a.torque(self.shaft);
        a.dc_load();
        self.first = a.signal("Em_Torque_Nm", "machine shaft torque (positive motoring)")?;
        a.signal("Em_Speed_radps", "machine shaft speed")?;
        a.signal("Em_Speed_rpm", "machine shaft speed")?;
        a.signal("Em_Current_A", "machine DC current (positive drawn)")?;
        a.signal(
            "Em_ElectricPower_W",
            "power drawn from the DC bus (negative generating)",
        )?;
        a.signal("Em_Temp_K", "machine temperature")?;
        a.signal(
            "Em_MaxMotorTorque_Nm",
            "motoring torque limit now (derated)",
        )?;
        a.signal(
            "Em_MaxGenTorque_Nm",
            "generating torque limit now (derated, magnitude)",
        )?;
        a.meter(
            "Em_Work_J",
            "mechanical work of the machine on its shaft since the start",
            Role::Internal,
            "machine_work",
            "electric",
        )?;
        a.meter(
            "Em_Loss_J",
            "machine and inverter losses since the start",
            Role::Loss,
            "machine_losses",
            "electric",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        for (i, n) in MACHINE_COMMANDS.iter().enumerate() {
            self.cmd[i] = c.lookup(n)?;
        }
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let w_shaft = s.speed(self.shaft);
        let r = self.machine.join_ratio;
        let w_m = w_shaft * r;
        let (dis, chg) = s.dc_window();
        let other = s.dc_drawn();
        let bus = s.bus();
        let mcmd = MachineCmd {
            torque: NewtonMeters(bus.get(self.cmd[0])),
            speed_mode: bus.get(self.cmd[1]) >= 0.5,
            speed: RadPerSec(bus.get(self.cmd[2])),
        };
        let out = self.machine.step(
            &mcmd,
            RadPerSec(w_m),
            Seconds(s.h()),
            Watts((dis - other).max(0.0)),
            Watts(chg + other),
        );
        self.last = out;
        self.stepped = true;
        self.t_shaft = out.torque.0 * r;
        s.set_torque(self.torque, self.t_shaft);
        s.dc_draw(out.electric_power.0);
        self.w0 = w_shaft;
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let h = s.h();
        let w_mid = 0.5 * (self.w0 + s.speed(self.shaft));
        let w_shaft = self.t_shaft * w_mid * h;
        self.work += w_shaft;
        self.loss += self.last.electric_power.0 * h - w_shaft;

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

    /// A 45 kW machine with a loss law `P = a·T² + b·ω + c·ω² + d` sampled on a grid.
    pub fn test_machine() -> ElectricMachineParams {
        let speeds = [0.0, 1000.0, 2000.0, 3000.0];
        let torques = [-400.0, -200.0, 0.0, 200.0, 400.0];
        let loss = |n: f64, t: f64| {
            let w = n * RPM_TO_RADPS;
            0.012 * t * t + 3.0 * w + 0.005 * w * w + 200.0
        };
        ElectricMachineParams {
            position: MachinePosition::P2,
            join_ratio: 1.0,
            join_inertia_kgm2: 0.0,
            inertia_kgm2: 0.3,
            time_constant_s: 0.02,
            max_torque: SpeedTorqueCurve {
                speed_rpm: vec![0.0, 1000.0, 2000.0, 3000.0],
                torque_nm: vec![400.0, 400.0, 215.0, 143.0],
            },
            max_generating_torque: None,
            loss_map: PowerLossMapParams {
                speed_rpm: speeds.to_vec(),
                torque_nm: torques.to_vec(),
                loss_w: speeds
                    .iter()
                    .map(|&n| torques.iter().map(|&t| loss(n, t)).collect())
                    .collect(),
            },
            thermal: MachineThermalParams {
                rth_rotor_stator_k_per_w: 0.01,
                rth_stator_coolant_k_per_w: 0.01,
                time_constant_s: 600.0,
                coolant_temp_k: 333.0,
                initial_temp_k: 333.0,
                derate_start_k: 413.0,
                derate_end_k: 453.0,
            },
            speed_kp_nm_per_radps: 5.0,
            speed_ki_nm_per_rad: 50.0,
        }
    }

    #[test]
    fn efficiency_is_mechanical_over_mechanical_plus_loss_at_map_points() {
        let m = test_machine().build().unwrap();
        for (n, t) in [
            (1000.0, 200.0),
            (2000.0, 200.0),
            (3000.0, -200.0),
            (1000.0, -400.0),
        ] {
            let w = RadPerSec(n * RPM_TO_RADPS);
            let p_mech = t * w.0;
            let l = 0.012 * t * t + 3.0 * w.0 + 0.005 * w.0 * w.0 + 200.0;
            let eta = m.efficiency(w, NewtonMeters(t)).unwrap();
            let expect = if t > 0.0 {
                p_mech / (p_mech + l)
            } else {
                (-p_mech - l) / -p_mech
            };
            assert!(
                (eta - expect).abs() < 1e-12,
                "{n} rpm {t} N·m: {eta} vs {expect}"
            );
            // And the electric power is the mechanical power plus the loss.
            let p = m.electric_power(w, NewtonMeters(t)).0;
            assert!((p - (p_mech + l)).abs() < 1e-9);
        }
    }

    #[test]
    fn torque_follows_a_first_order_lag_within_limits() {
        let mut m = test_machine().build().unwrap();
        let w = RadPerSec(500.0 * RPM_TO_RADPS);
        let cmd = MachineCmd {
            torque: NewtonMeters(1000.0),
            ..Default::default()
        };
        let big = Watts(1e9);
        let mut t = 0.0;
        for _ in 0..20 {
            t = m.step(&cmd, w, Seconds(0.001), big, big).torque.0;
        }
        // 20 ms = one time constant towards the 400 N·m limit.
        let expect = 400.0 * (1.0 - (-1.0f64).exp());
        assert!((t - expect).abs() < 1e-9, "{t} vs {expect}");
    }

    #[test]
    fn the_dc_bus_window_limits_the_power_drawn() {
        let mut m = test_machine().build().unwrap();
        let w = RadPerSec(1000.0 * RPM_TO_RADPS);
        let cmd = MachineCmd {
            torque: NewtonMeters(400.0),
            ..Default::default()
        };
        let mut out = MachineOut::default();
        for _ in 0..500 {
            out = m.step(&cmd, w, Seconds(0.001), Watts(20_000.0), Watts(1e9));
        }
        assert!(out.electric_power.0 <= 20_000.0 * 1.01, "{:?}", out);
        assert!(out.torque.0 > 150.0 && out.torque.0 < 200.0, "{:?}", out);
    }

    #[test]
    fn losses_heat_the_machine_and_derate_it() {
        let mut p = test_machine();
        p.thermal.time_constant_s = 1.0;
        p.thermal.coolant_temp_k = 380.0;
        let mut m = p.build().unwrap();
        let w = RadPerSec(1000.0 * RPM_TO_RADPS);
        let cmd = MachineCmd {
            torque: NewtonMeters(400.0),
            ..Default::default()
        };
        for _ in 0..20_000 {
            m.step(&cmd, w, Seconds(0.001), Watts(1e9), Watts(1e9));
        }
        // Steady state: ϑ = ϑ_coolant + P_loss·ΣR_th, with the torque the derating allows.
        let t = m.state.torque;
        let l = m.loss(w, NewtonMeters(t)).0;
        assert!(
            (m.state.temp_k - (380.0 + 0.02 * l)).abs() < 0.5,
            "{}",
            m.state.temp_k
        );
        assert!(m.derate_factor() < 1.0 && t < 400.0, "derated: {t}");
    }

    #[test]
    fn speed_mode_reaches_the_reference() {
        let mut m = test_machine().build().unwrap();
        let j = 0.5;
        let mut w = 0.0;
        let cmd = MachineCmd {
            speed_mode: true,
            speed: RadPerSec(100.0),
            ..Default::default()
        };
        for _ in 0..5000 {
            let t = m
                .step(&cmd, RadPerSec(w), Seconds(0.001), Watts(1e9), Watts(1e9))
                .torque
                .0;
            w += (t - 10.0) / j * 0.001;
        }
        assert!((w - 100.0).abs() < 0.5, "{w}");
    }

    #[test]
    fn bad_maps_are_refused_with_their_field() {
        let mut p = test_machine();
        p.loss_map.loss_w[1][2] = -5.0;
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("electric_machine.loss_map.loss_w[1][2]"), "{e}");
        let mut p = test_machine();
        p.loss_map.torque_nm = vec![-300.0, -200.0, 0.0, 200.0, 300.0];
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("electric_machine.loss_map.torque_nm"), "{e}");
        let mut p = test_machine();
        p.thermal.derate_end_k = 400.0;
        assert!(p.build().unwrap_err().to_string().contains("derate_end_k"));
    }
}
