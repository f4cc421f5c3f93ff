//! Traction battery: the internal-resistance (Rint) model of seed 003 §6.4.5, App. A.5.
//!
//! # Equations (pack of `N_s` cells in series × `N_p` parallel strings)
//! * terminal voltage (eq. 6.17): `u = e(DoD) − R_i(i, DoD)·i`, `DoD = 1 − SOC`, with the cell
//!   open-circuit voltage and resistance from tables scaled to the pack:
//!   `e = N_s·e_cell`, `R_i = R_cell·N_s/N_p`;
//! * the current that delivers terminal power `P` (discharge positive) is the smaller root of
//!   `R_i·i² − e·i + P = 0`, `i = (e − √(e² − 4R_iP))/(2R_i)`; `P` above the most the pack can
//!   give, `e²/(4R_i)`, is refused by the power limit below;
//! * charge (Coulomb counting): `Q⁺ = Q − (i_eff + N_p·i_sd)·h` with `i_eff = i` discharging and
//!   `η_c·i` charging (coulombic efficiency), `SOC = Q/Q_max`, `Q_max = N_p·C_cell·(1 − fade)`;
//! * energy: the stored (chemical) energy leaving is `e·(i_eff + N_p·i_sd)·h`, of which
//!   `u·i·h` reaches the terminals; the rest is the loss `R_i·i²·h` + `(1 − η_c)·e·|i|·h`
//!   (charging) + `e·N_p·i_sd·h`. The balance closes by construction;
//! * limits: `|P| ≤ N_s·N_p·P_cell,max`; no discharge at or below `soc_min`, no charge at or
//!   above `soc_max` (the BMS window); discharge also below `e²/(4R_i)`.
//!
//! **Wear** is a parameter: capacity fade reduces `Q_max`, resistance growth scales `R_i`.
//! The resistance is read at the previous step's current (the map is over current), a one-step
//! delay that keeps the root explicit. `e` and `R_i` change with the charge over minutes, so a
//! caller may evaluate them at a lower rate and hold them ([`Battery::step_with`]); the charge
//! and the energy balance stay exact whatever the rate.

use drivelab_core::component::{Component, Role};
use drivelab_core::plant::{write_block, After, Attach, Forward, Publish, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::table::{Extrapolation, Table1D, Table2D};
use drivelab_core::units::{Amperes, Seconds, Volts, Watts};
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_min, check_range};

/// Open-circuit voltage of one cell over depth of discharge (`Uocv` over `DoD_Uocv`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OcvCurveParams {
    /// Depth of discharge, 0–1, strictly increasing.
    pub dod: Vec<f64>,
    /// Cell open-circuit voltage, V, non-increasing with depth of discharge.
    pub cell_voltage_v: Vec<f64>,
}

/// Cell internal resistance over current × depth of discharge (`R_internal`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResistanceMapParams {
    /// Cell current, A (negative charging).
    pub current_a: Vec<f64>,
    pub dod: Vec<f64>,
    /// One row per current, one value per DoD, Ω.
    pub cell_ohm: Vec<Vec<f64>>,
}

/// Ageing, as parameters.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryWearParams {
    /// Capacity lost, % of the new capacity.
    #[serde(default)]
    pub capacity_fade_pct: f64,
    /// Internal resistance added, % of the new resistance.
    #[serde(default)]
    pub resistance_growth_pct: f64,
}

/// A battery as written in a vehicle file (`[battery]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatteryParams {
    pub cells_series: u32,
    #[serde(default = "one")]
    pub strings_parallel: u32,
    /// Capacity of one cell, A·h.
    pub cell_capacity_ah: f64,
    /// Share of the charging current stored, (0, 1].
    pub coulombic_efficiency: f64,
    /// Self-discharge current of one cell, A.
    #[serde(default)]
    pub self_discharge_a: f64,
    /// Largest power of one cell, charging or discharging, W.
    pub cell_max_power_w: f64,
    /// State of charge at the start of a run, %.
    pub initial_soc_pct: f64,
    /// BMS window: no discharge at or below, %.
    pub soc_min_pct: f64,
    /// BMS window: no charge at or above, %.
    pub soc_max_pct: f64,
    pub ocv: OcvCurveParams,
    /// Constant cell resistance, Ω (or give `resistance_map`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell_resistance_ohm: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resistance_map: Option<ResistanceMapParams>,
    #[serde(default)]
    pub wear: BatteryWearParams,
}

fn one() -> u32 {
    1
}

#[derive(Debug, Clone)]
enum Resistance {
    Constant(f64),
    /// Over (cell current A, DoD).
    Map(Table2D),
}

/// The battery's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryState {
    /// State of charge, 0–1.
    pub soc: f64,
    /// Pack current on the last step, A.
    pub current: f64,
}

/// What the battery did over a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BatteryOut {
    pub voltage: Volts,
    pub current: Amperes,
    pub open_circuit: Volts,
    /// Power at the terminals (discharge positive), W — what was asked, or the most the pack
    /// can give.
    pub terminal_power: Watts,
    /// Stored energy leaving per second, W (chemical; negative while charging).
    pub stored_power: Watts,
    /// Internal losses (ohmic, coulombic, self-discharge), W.
    pub loss: Watts,
}

/// The runtime battery.
#[derive(Debug, Clone)]
pub struct Battery {
    ns: f64,
    np: f64,
    /// Pack capacity, A·s, and its inverse.
    capacity_as: f64,
    inv_capacity: f64,
    eta_c: f64,
    i_sd: f64,
    p_max: f64,
    soc_window: (f64, f64),
    ocv: Table1D,
    r: Resistance,
    r_scale: f64,
    pub state: BatteryState,
}

impl BatteryParams {
    /// Validates into a runtime battery.
    pub fn build(&self) -> Result<Battery, CoreError> {
        if self.cells_series == 0 {
            return Err(CoreError::param(
                "battery.cells_series",
                0,
                "at least one cell",
            ));
        }
        if self.strings_parallel == 0 {
            return Err(CoreError::param(
                "battery.strings_parallel",
                0,
                "at least one string",
            ));
        }
        check_min(
            "battery.cell_capacity_ah",
            self.cell_capacity_ah,
            0.0,
            false,
        )?;
        check_range(
            "battery.coulombic_efficiency",
            self.coulombic_efficiency,
            0.0,
            1.0,
            true,
        )?;
        check_min("battery.self_discharge_a", self.self_discharge_a, 0.0, true)?;
        check_min(
            "battery.cell_max_power_w",
            self.cell_max_power_w,
            0.0,
            false,
        )?;
        check_range("battery.soc_min_pct", self.soc_min_pct, 0.0, 100.0, false)?;
        check_range("battery.soc_max_pct", self.soc_max_pct, 0.0, 100.0, false)?;
        if self.soc_min_pct >= self.soc_max_pct {
            return Err(CoreError::param(
                "battery.soc_max_pct",
                self.soc_max_pct,
                format!(
                    "above battery.soc_min_pct ({}): the SOC window is inverted",
                    self.soc_min_pct
                ),
            ));
        }
        check_range(
            "battery.initial_soc_pct",
            self.initial_soc_pct,
            0.0,
            100.0,
            false,
        )?;
        check_range(
            "battery.wear.capacity_fade_pct",
            self.wear.capacity_fade_pct,
            0.0,
            100.0,
            false,
        )?;
        if self.wear.capacity_fade_pct >= 100.0 {
            return Err(CoreError::param(
                "battery.wear.capacity_fade_pct",
                self.wear.capacity_fade_pct,
                "below 100 % (a battery with no capacity left)",
            ));
        }
        check_min(
            "battery.wear.resistance_growth_pct",
            self.wear.resistance_growth_pct,
            0.0,
            true,
        )?;
        let o = &self.ocv;
        for (i, d) in o.dod.iter().enumerate() {
            if !(0.0..=1.0).contains(d) {
                return Err(CoreError::param(
                    format!("battery.ocv.dod[{i}]"),
                    d,
                    "a depth of discharge in [0, 1]",
                ));
            }
        }
        for i in 1..o.cell_voltage_v.len().min(o.dod.len()) {
            if o.cell_voltage_v[i] > o.cell_voltage_v[i - 1] {
                return Err(CoreError::param(
                    format!("battery.ocv.cell_voltage_v[{i}]"),
                    o.cell_voltage_v[i],
                    format!(
                        "at most the previous value {} V: the open-circuit voltage must not rise with depth of discharge",
                        o.cell_voltage_v[i - 1]
                    ),
                ));
            }
        }
        if let Some(v) = o.cell_voltage_v.iter().find(|v| v.is_nan() || **v <= 0.0) {
            return Err(CoreError::param(
                "battery.ocv.cell_voltage_v",
                v,
                "voltages > 0 V",
            ));
        }
        let ocv = Table1D::named(
            "battery.ocv",
            "dod",
            o.dod.clone(),
            "cell_voltage_v",
            o.cell_voltage_v.clone(),
            Extrapolation::Clamp,
        )?;
        let r = match (&self.cell_resistance_ohm, &self.resistance_map) {
            (Some(r), None) => {
                Resistance::Constant(check_min("battery.cell_resistance_ohm", *r, 0.0, false)?)
            }
            (None, Some(m)) => {
                for (i, row) in m.cell_ohm.iter().enumerate() {
                    for (j, v) in row.iter().enumerate() {
                        if !(v.is_finite() && *v > 0.0) {
                            return Err(CoreError::param(
                                format!("battery.resistance_map.cell_ohm[{i}][{j}]"),
                                v,
                                "a resistance > 0 Ω",
                            ));
                        }
                    }
                }
                Resistance::Map(Table2D::named(
                    "battery.resistance_map",
                    ["current_a", "dod"],
                    m.current_a.clone(),
                    m.dod.clone(),
                    m.cell_ohm.clone(),
                    Extrapolation::Clamp,
                )?)
            }
            (Some(_), Some(_)) => {
                return Err(CoreError::param(
                    "battery.cell_resistance_ohm",
                    "given with battery.resistance_map",
                    "one of the two",
                ))
            }
            (None, None) => {
                return Err(CoreError::param(
                    "battery.cell_resistance_ohm",
                    "missing",
                    "a cell resistance in Ω, or a battery.resistance_map",
                ))
            }
        };
        let (ns, np) = (self.cells_series as f64, self.strings_parallel as f64);
        let capacity_as =
            np * self.cell_capacity_ah * 3600.0 * (1.0 - self.wear.capacity_fade_pct * 0.01);
        Ok(Battery {
            ns,
            np,
            capacity_as,
            inv_capacity: 1.0 / capacity_as,
            eta_c: self.coulombic_efficiency,
            i_sd: np * self.self_discharge_a,
            p_max: ns * np * self.cell_max_power_w,
            soc_window: (self.soc_min_pct * 0.01, self.soc_max_pct * 0.01),
            ocv,
            r,
            r_scale: ns / np * (1.0 + self.wear.resistance_growth_pct * 0.01),
            state: BatteryState {
                soc: self.initial_soc_pct * 0.01,
                current: 0.0,
            },
        })
    }
}

impl Battery {
    /// Pack open-circuit voltage at the present charge.
    #[inline]
    pub fn open_circuit(&self) -> Volts {
        Volts(self.ns * self.ocv.eval(1.0 - self.state.soc))
    }

    /// Pack internal resistance at pack current `i` and the present charge, Ω.
    #[inline]
    pub fn resistance(&self, i: f64) -> f64 {
        let cell = match &self.r {
            Resistance::Constant(r) => *r,
            Resistance::Map(m) => m.eval(i / self.np, 1.0 - self.state.soc),
        };
        cell * self.r_scale
    }

    /// Pack capacity, A·h (after wear).
    pub fn capacity_ah(&self) -> f64 {
        self.capacity_as / 3600.0
    }

    /// Most power the terminals may deliver and take now (BMS window and power limit), W.
    #[inline]
    pub fn power_limits(&self) -> (Watts, Watts) {
        let (e, r) = self.electrics();
        self.power_limits_with(e, r)
    }

    /// Delivers terminal power `p` (discharge positive) for `h`.
    #[inline]
    pub fn step(&mut self, p: Watts, h: Seconds) -> BatteryOut {
        let (e, r) = self.electrics();
        self.step_with(p, h, e, r)
    }

    /// Open-circuit voltage and resistance now (at the last step's current), V and Ω.
    #[inline]
    pub fn electrics(&self) -> (f64, f64) {
        (self.open_circuit().0, self.resistance(self.state.current))
    }

    /// Most power the terminals may deliver and take with the given open-circuit voltage and
    /// resistance (as [`Battery::power_limits`]).
    #[inline]
    pub fn power_limits_with(&self, e: f64, r: f64) -> (Watts, Watts) {
        let (lo, hi) = self.soc_window;
        let soc = self.state.soc;
        let dis = if soc > lo {
            self.p_max.min(0.999 * e * e / (4.0 * r))
        } else {
            0.0
        };
        let chg = if soc < hi { self.p_max } else { 0.0 };
        (Watts(dis), Watts(chg))
    }

    /// [`Battery::step`] with the open-circuit voltage `e` and resistance `r` given (a caller
    /// that holds these quasi-static values between updates).
    #[inline]
    pub fn step_with(&mut self, p: Watts, h: Seconds, e: f64, r: f64) -> BatteryOut {
        // The most the pack can give is e²/4R; an empty pack gives nothing.
        let p_top = if self.state.soc > 0.0 {
            e * e / (4.0 * r)
        } else {
            0.0
        };
        let p = p.0.min(p_top);
        let disc = e * e - 4.0 * r * p;
        let i = 2.0 * p / (e + disc.max(0.0).sqrt());
        let i_eff = if i >= 0.0 { i } else { self.eta_c * i };
        let out_current = i_eff + self.i_sd;
        let soc = self.state.soc - out_current * h.0 * self.inv_capacity;
        self.state.soc = soc.max(0.0);
        self.state.current = i;
        let stored = e * out_current;
        BatteryOut {
            voltage: Volts(e - r * i),
            current: Amperes(i),
            open_circuit: Volts(e),
            terminal_power: Watts(p),
            stored_power: Watts(stored),
            loss: Watts(stored - p),
        }
    }
}

/// The battery on a vehicle: the DC bus's source. On the plant's quasi-static clock it refreshes
/// its open-circuit voltage, resistance and power window (the BMS limits the loads see); each
/// step it delivers what the loads drew (the charge counted every step). Meters the stored
/// energy it gave (**source**) and its losses (**loss**); the terminal energy and throughput
/// are measurements.
#[derive(Debug, Clone)]
pub struct BatteryComponent {
    pub battery: Battery,
    first: SignalId,
    e_r: (f64, f64),
    limits: (f64, f64),
    out: Option<BatteryOut>,
    stored: f64,
    loss: f64,
    terminal: f64,
    throughput: f64,
}

impl BatteryComponent {
    pub fn new(battery: Battery) -> Self {
        let e_r = battery.electrics();
        let (d, c) = battery.power_limits();
        Self {
            battery,
            first: SignalId(0),
            e_r,
            limits: (d.0, c.0),
            out: None,
            stored: 0.0,
            loss: 0.0,
            terminal: 0.0,
            throughput: 0.0,
        }
    }
}

impl BatteryComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let soc = self.battery.state.soc * 100.0;
        let (u, i, pw) = match &self.out {
            Some(b) => (b.voltage.0, b.current.0, b.terminal_power.0),
            None => (self.battery.open_circuit().0, 0.0, 0.0),
        };
        write_block(
            p,
            self.first,
            [
                u,
                i,
                pw,
                soc,
                self.limits.0,
                self.limits.1,
                self.stored,
                self.loss,
                self.terminal,
                self.throughput,
                soc,
            ],
        );
    }
}

impl Component for BatteryComponent {
    fn name(&self) -> &'static str {
        "battery"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        a.dc_source()?;
        self.first = a.signal("Battery_Voltage_V", "terminal voltage")?;
        a.signal(
            "Battery_Current_A",
            "terminal current (positive discharging)",
        )?;
        a.signal("Battery_Power_W", "terminal power (positive discharging)")?;
        a.signal("Battery_Soc_pct", "state of charge (true)")?;
        a.signal(
            "Battery_MaxDischargePower_W",
            "most terminal power the BMS allows out now",
        )?;
        a.signal(
            "Battery_MaxChargePower_W",
            "most terminal power the BMS allows in now",
        )?;
        a.meter(
            "Battery_StoredEnergyOut_J",
            "stored (chemical) energy given since the start",
            Role::Source,
            "battery_stored",
            "electric",
        )?;
        a.meter(
            "Battery_Loss_J",
            "ohmic, coulombic and self-discharge losses since the start",
            Role::Loss,
            "battery_losses",
            "electric",
        )?;
        a.signal(
            "Battery_TerminalEnergy_J",
            "net energy out of the terminals since the start",
        )?;
        a.signal(
            "Battery_Throughput_J",
            "energy through the terminals, both ways, since the start",
        )?;
        a.signal(
            "Bms_SocEstimate_pct",
            "state of charge as the BMS reports it to the controllers",
        )?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        if s.refresh() {
            self.e_r = self.battery.electrics();
            let (d, c) = self.battery.power_limits_with(self.e_r.0, self.e_r.1);
            self.limits = (d.0, c.0);
        }
        s.set_dc_window(self.limits.0, self.limits.1);
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let h = s.h();
        let b = self
            .battery
            .step_with(Watts(s.dc_drawn()), Seconds(h), self.e_r.0, self.e_r.1);
        let e_term = b.terminal_power.0 * h;
        self.stored += b.stored_power.0 * h;
        self.loss += b.loss.0 * h;
        self.terminal += e_term;
        self.throughput += e_term.abs();
        s.set_dc_voltage(b.voltage.0);
        self.out = Some(b);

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
mod tests {
    use super::*;

    pub fn test_battery() -> BatteryParams {
        BatteryParams {
            cells_series: 192,
            strings_parallel: 1,
            cell_capacity_ah: 3.8,
            coulombic_efficiency: 0.99,
            self_discharge_a: 0.0,
            cell_max_power_w: 860.0,
            initial_soc_pct: 50.0,
            soc_min_pct: 20.0,
            soc_max_pct: 80.0,
            ocv: OcvCurveParams {
                dod: vec![0.0, 0.5, 1.0],
                cell_voltage_v: vec![3.5, 3.3, 2.8],
            },
            cell_resistance_ohm: Some(0.0017),
            resistance_map: None,
            wear: BatteryWearParams::default(),
        }
    }

    #[test]
    fn coulomb_counting_matches_the_hand_computed_charge() {
        let mut b = test_battery().build().unwrap();
        // 60 s at 15 kW out, then 40 s at 15 kW in, 1 s steps.
        let mut q_out = 0.0;
        let mut q_in = 0.0;
        for _ in 0..60 {
            q_out += b.step(Watts(15_000.0), Seconds(1.0)).current.0;
        }
        for _ in 0..40 {
            q_in += -b.step(Watts(-15_000.0), Seconds(1.0)).current.0;
        }
        // SOC = 0.5 − (Q_out − 0.99·Q_in)/(3.8 A·h · 3600 s/h).
        let expect = 0.5 - (q_out - 0.99 * q_in) / (3.8 * 3600.0);
        assert!(
            (b.state.soc - expect).abs() < 1e-12,
            "{} vs {expect}",
            b.state.soc
        );
        // Hand check of the first current: 15 kW from e = 192·3.3 V over 0.3264 Ω.
        let mut b = test_battery().build().unwrap();
        let (e, r) = (192.0 * 3.3, 192.0 * 0.0017);
        let i = (e - (e * e - 4.0 * r * 15_000.0f64).sqrt()) / (2.0 * r);
        let out = b.step(Watts(15_000.0), Seconds(1.0));
        assert!((out.current.0 - i).abs() < 1e-9);
        assert!((out.voltage.0 * out.current.0 - 15_000.0).abs() < 1e-6);
        assert!((b.state.soc - (0.5 - i / (3.8 * 3600.0))).abs() < 1e-12);
    }

    #[test]
    fn energy_balance_closes_charging_and_discharging() {
        let mut p = test_battery();
        p.self_discharge_a = 0.01;
        let mut b = p.build().unwrap();
        for p in [20_000.0, -30_000.0, 0.0] {
            let o = b.step(Watts(p), Seconds(0.1));
            assert!(o.loss.0 >= 0.0, "{o:?}");
            assert!((o.stored_power.0 - o.terminal_power.0 - o.loss.0).abs() < 1e-9);
        }
    }

    #[test]
    fn wear_shrinks_capacity_and_raises_resistance() {
        let mut p = test_battery();
        p.wear = BatteryWearParams {
            capacity_fade_pct: 20.0,
            resistance_growth_pct: 50.0,
        };
        let b = p.build().unwrap();
        assert!((b.capacity_ah() - 3.8 * 0.8).abs() < 1e-12);
        assert!((b.resistance(0.0) - 192.0 * 0.0017 * 1.5).abs() < 1e-12);
    }

    #[test]
    fn the_bms_window_stops_discharge_and_charge() {
        let mut p = test_battery();
        p.initial_soc_pct = 20.0;
        let b = p.build().unwrap();
        assert_eq!(b.power_limits().0 .0, 0.0);
        p.initial_soc_pct = 80.0;
        let b = p.build().unwrap();
        assert_eq!(b.power_limits().1 .0, 0.0);
        assert!((b.power_limits().0 .0 - 192.0 * 860.0).abs() < 1e-9);
    }

    #[test]
    fn bad_tables_and_windows_are_refused() {
        let mut p = test_battery();
        p.ocv.cell_voltage_v = vec![3.5, 3.6, 2.8];
        let e = p.build().unwrap_err().to_string();
        assert!(
            e.contains("battery.ocv.cell_voltage_v[1]") && e.contains("must not rise"),
            "{e}"
        );
        let mut p = test_battery();
        p.soc_min_pct = 70.0;
        p.soc_max_pct = 30.0;
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("inverted"), "{e}");
        let mut p = test_battery();
        p.cell_resistance_ohm = None;
        assert!(p
            .build()
            .unwrap_err()
            .to_string()
            .contains("resistance_map"));
    }
}
