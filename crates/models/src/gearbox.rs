//! Stepped gearbox with neutral and up to 16 gears (seed 003 §6.4.6).
//!
//! Per gear `g`: ratio `i_g` (input speed / output speed), efficiency `η_g`, and the inertia
//! of the gear set referred to the input shaft. Torque and speed (eqs 6.18–6.19):
//! `T_out = η_g·i_g·T_in` (power flowing forwards), `ω_in = i_g·ω_out`; inertia reflected to the
//! output grows with `i_g²` (eq. 6.20) — the driveline solver applies these through its rigid
//! gear coupling, so this module holds the data and the shift actuator.
//!
//! # Shift actuator (torque interruption)
//! A new gear command puts the box in neutral at once (no torque passes) and engages the
//! target gear `shift_time_s` later. Engagement is a synchroniser event handled by the solver
//! as a plastic impact (momentum kept, the energy loss charged to the gearbox). Gear `0` is
//! neutral. What gear to choose, and when, is the shift controller's business
//! (`drivelab-controls::tcu`), not this module's.
//!
//! # Losses: an efficiency or a loss map per gear
//! Either `efficiencies` (one per gear, the seed's constant `η_g`) or torque-loss maps
//! (`loss_maps`, named, and `gear_loss_maps` naming one per gear, as VECTO declares them in
//! `.vtlm` files; see [`crate::loss_map`]). With loss maps the gear itself is ideal
//! (`η_g = 1` in the rigid coupling) and the map's loss is applied as a drag by the assembler.

use std::collections::BTreeMap;

use drivelab_core::component::{Component, GearId, GroundId, InertiaId, Role, ShaftId};
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Setup, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::units::KgM2;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::loss_map::{LossMap, LossMapParams};
use crate::params::{check_inertia, check_min, check_range};

/// Most forward gears.
pub const MAX_GEARS: usize = 16;

/// Gearbox parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearboxParams {
    /// Ratio of each forward gear, 1st first (input speed / output speed).
    pub ratios: Vec<f64>,
    /// Efficiency of each gear, in (0, 1] (leave out when loss maps are given).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub efficiencies: Vec<f64>,
    /// Inertia of each gear set referred to the input shaft, kg·m².
    pub inertias_kgm2: Vec<f64>,
    /// Time in neutral for a gear change, s.
    pub shift_time_s: f64,
    /// Name of the loss map of each gear, 1st first (instead of `efficiencies`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gear_loss_maps: Vec<String>,
    /// Torque-loss maps by name (input speed × input torque → loss).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub loss_maps: BTreeMap<String, LossMapParams>,
}

/// The runtime gearbox: data and the shift actuator state.
#[derive(Debug, Clone, PartialEq)]
pub struct Gearbox {
    ratios: Vec<f64>,
    efficiencies: Vec<f64>,
    inertias: Vec<f64>,
    /// Loss map of each gear (empty: constant efficiencies).
    loss_maps: Vec<LossMap>,
    shift_time: f64,
    /// Engaged gear (0 = neutral).
    gear: usize,
    /// Gear being shifted to, if a shift is under way.
    target: Option<usize>,
    timer: f64,
}

impl GearboxParams {
    /// Validates into a runtime gearbox, in neutral.
    pub fn build(&self) -> Result<Gearbox, CoreError> {
        let n = self.ratios.len();
        if n == 0 || n > MAX_GEARS {
            return Err(CoreError::param(
                "gearbox.ratios",
                format!("{} gears", n),
                format!("1 to {MAX_GEARS} gears"),
            ));
        }
        let with_maps = !self.gear_loss_maps.is_empty();
        if with_maps && !self.efficiencies.is_empty() {
            return Err(CoreError::param(
                "gearbox.efficiencies",
                format!("{} values", self.efficiencies.len()),
                "no efficiencies when gear_loss_maps are given (the maps hold the losses)",
            ));
        }
        let losses = if with_maps {
            ("gearbox.gear_loss_maps", self.gear_loss_maps.len())
        } else {
            ("gearbox.efficiencies", self.efficiencies.len())
        };
        for (name, len) in [losses, ("gearbox.inertias_kgm2", self.inertias_kgm2.len())] {
            if len != n {
                return Err(CoreError::param(
                    name,
                    format!("{len} values"),
                    format!("{n} values, one per gear as in gearbox.ratios"),
                ));
            }
        }
        let mut loss_maps = Vec::new();
        for (g, name) in self.gear_loss_maps.iter().enumerate() {
            let Some(m) = self.loss_maps.get(name) else {
                let known: Vec<&str> = self.loss_maps.keys().map(String::as_str).collect();
                return Err(CoreError::param(
                    format!("gearbox.gear_loss_maps[{g}]"),
                    format!("\"{name}\""),
                    format!(
                        "the name of a map in [gearbox.loss_maps]: {}",
                        known.join(", ")
                    ),
                ));
            };
            loss_maps.push(m.build(&format!("gearbox.loss_maps.{name}"))?);
        }
        for g in 0..n {
            check_min(&format!("gearbox.ratios[{g}]"), self.ratios[g], 0.0, false)?;
            if !with_maps {
                check_range(
                    &format!("gearbox.efficiencies[{g}]"),
                    self.efficiencies[g],
                    0.0,
                    1.0,
                    true,
                )?;
            }
            check_inertia(
                &format!("gearbox.inertias_kgm2[{g}]"),
                self.inertias_kgm2[g],
                true,
            )?;
        }
        check_min("gearbox.shift_time_s", self.shift_time_s, 0.0, true)?;
        Ok(Gearbox {
            ratios: self.ratios.clone(),
            efficiencies: if with_maps {
                vec![1.0; n]
            } else {
                self.efficiencies.clone()
            },
            inertias: self.inertias_kgm2.clone(),
            loss_maps,
            shift_time: self.shift_time_s,
            gear: 0,
            target: None,
            timer: 0.0,
        })
    }
}

impl Gearbox {
    /// Number of forward gears.
    pub fn gears(&self) -> usize {
        self.ratios.len()
    }
    /// Engaged gear, 0 in neutral.
    #[inline]
    pub fn gear(&self) -> usize {
        self.gear
    }
    /// Whether a shift is under way.
    #[inline]
    pub fn shifting(&self) -> bool {
        self.target.is_some()
    }
    /// Ratio of gear `g ≥ 1`.
    #[inline]
    pub fn ratio(&self, g: usize) -> f64 {
        self.ratios[g - 1]
    }
    /// Efficiency of gear `g ≥ 1` (1 when the gear has a loss map).
    #[inline]
    pub fn efficiency(&self, g: usize) -> f64 {
        self.efficiencies[g - 1]
    }
    /// Whether the gears' losses come from loss maps.
    #[inline]
    pub fn has_loss_maps(&self) -> bool {
        !self.loss_maps.is_empty()
    }
    /// Torque loss of gear `g ≥ 1` at input speed `w_in` and input torque `t_in`, N·m at the
    /// input (0 without loss maps: the efficiency holds the loss then).
    #[inline]
    pub fn loss(&self, g: usize, w_in: f64, t_in: f64) -> f64 {
        match self.loss_maps.get(g - 1) {
            Some(m) => m.loss(w_in, t_in),
            None => 0.0,
        }
    }
    /// Input-referred inertia of gear `g` (0 in neutral: the input shaft alone).
    #[inline]
    pub fn inertia(&self, g: usize) -> KgM2 {
        KgM2(if g == 0 { 0.0 } else { self.inertias[g - 1] })
    }
    /// Largest input-referred gear inertia (used for the input body when in neutral).
    pub fn max_inertia(&self) -> KgM2 {
        KgM2(self.inertias.iter().copied().fold(0.0, f64::max))
    }

    /// Puts the box in gear `g` at once (initial conditions).
    pub fn set_gear(&mut self, g: usize) {
        self.gear = g.min(self.gears());
        self.target = None;
    }

    /// Applies the gear command and advances the actuator. Returns `Some(g)` on the step gear
    /// `g ≥ 1` engages (the synchroniser event). Commands beyond the top gear are held at the
    /// top gear (the controller is told by `gears()`).
    pub fn step(&mut self, cmd: usize, h: f64) -> Option<usize> {
        let cmd = cmd.min(self.gears());
        match self.target {
            None if cmd != self.gear => {
                self.gear = 0;
                if cmd == 0 {
                    return None;
                }
                self.target = Some(cmd);
                self.timer = 0.0;
            }
            Some(t) if t != cmd => {
                // Re-targeted mid-shift: neutral already, keep counting.
                self.target = if cmd == 0 { None } else { Some(cmd) };
            }
            _ => {}
        }
        if let Some(t) = self.target {
            self.timer += h;
            if self.timer + 1e-12 >= self.shift_time {
                self.gear = t;
                self.target = None;
                return Some(t);
            }
        }
        None
    }
}

/// The stepped gearbox on a vehicle: a shiftable gear from its `input` shaft to its `output`,
/// the engaged gear set's inertia on the input; reads the gear command; engages a gear as a
/// synchroniser impact; with loss maps an ideal gear plus the map's drag as a ground friction
/// on its output shaft, refreshed on the plant's quasi-static clock (its torque input the
/// torque it carried the step before). Meters mesh, synchroniser and drag losses (**loss**).
#[derive(Debug, Clone)]
pub struct GearboxComponent {
    gb: Gearbox,
    cmd: SignalId,
    input: ShaftId,
    output: ShaftId,
    gear: GearId,
    inertia: InertiaId,
    ground: GroundId,
    first: SignalId,
    /// Loss-map drag now, N·m at the input.
    stage_loss: f64,
    sync: f64,
    t_in: f64,
    t_out: f64,
    loss: f64,
}

impl GearboxComponent {
    /// The gearbox in `start_gear` (a vehicle waiting at a stop).
    pub fn new(mut gb: Gearbox, start_gear: usize) -> Self {
        gb.set_gear(start_gear.min(gb.gears()));
        Self {
            gb,
            cmd: SignalId(0),
            input: ShaftId::default(),
            output: ShaftId::default(),
            gear: GearId::default(),
            inertia: InertiaId::default(),
            ground: GroundId::default(),
            first: SignalId(0),
            stage_loss: 0.0,
            sync: 0.0,
            t_in: 0.0,
            t_out: 0.0,
            loss: 0.0,
        }
    }

    #[inline]
    fn set_coupling(&self, s: &mut Forward<'_>) {
        match self.gb.gear() {
            0 => s.disengage(self.gear),
            g => s.set_gear(self.gear, self.gb.ratio(g), self.gb.efficiency(g)),
        }
    }
}

impl GearboxComponent {
    /// Writes its measurements.
    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let (w_in, w_out) = (p.speed(self.input), p.speed(self.output));
        write_block(
            p,
            self.first,
            [self.gb.gear() as f64, w_in, w_out, self.t_out, self.loss],
        );
    }
}

impl Component for GearboxComponent {
    fn name(&self) -> &'static str {
        "gearbox"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        self.input = a.shaft("input", "gearbox_in");
        self.output = a.shaft("output", "gearbox_out");
        self.inertia = a.inertia(self.input, self.gb.inertia(self.gb.gear()).0);
        self.gear = a.gear(self.input, self.output);
        self.ground = a.ground(self.output);
        self.first = a.signal("Gearbox_Gear_1", "engaged gear (0 = neutral)")?;
        a.signal("Gearbox_InSpeed_radps", "gearbox input shaft speed")?;
        a.signal(
            "Gearbox_OutSpeed_radps",
            "gearbox output (propeller shaft) speed",
        )?;
        a.signal("Gearbox_OutTorque_Nm", "torque out of the gearbox")?;
        a.meter(
            "Gearbox_Loss_J",
            "gear mesh and synchroniser losses",
            Role::Loss,
            "gearbox",
            "driveline",
        )?;
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.cmd = c.lookup("GearboxCmd_Gear_1")?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        // Nearest gear, negative as neutral; `+ 0.5` and a truncating cast round half up.
        let cmd = (s.bus().get(self.cmd).max(0.0) + 0.5) as usize;
        self.sync = 0.0;
        if let Some(g) = self.gb.step(cmd, s.h()) {
            let ke0 = s.kinetic_energy();
            s.set_inertia(self.inertia, self.gb.inertia(g).0);
            self.set_coupling(s);
            s.engage(self.gear);
            self.sync = ke0 - s.kinetic_energy();
        }
        self.set_coupling(s);
        let g = self.gb.gear();
        if s.refresh() {
            self.stage_loss = if g > 0 {
                self.gb.loss(g, s.speed(self.input), self.t_in)
            } else {
                0.0
            };
        }
        let ratio = if g > 0 { self.gb.ratio(g) } else { 0.0 };
        s.set_ground(self.ground, self.stage_loss * ratio);
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let (t_in, t_mid, loss) = s.gear(self.gear);
        let g = self.gb.gear();
        self.t_in = t_in;
        self.t_out = if g > 0 {
            t_mid - self.stage_loss * self.gb.ratio(g)
        } else {
            0.0
        };
        self.loss += loss + self.sync + s.ground(self.ground).1;

        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn rolling(&mut self, gear: usize, _v: f64, s: &mut Setup<'_>) {
        self.gb.set_gear(gear);
        if gear > 0 {
            s.set_inertia(self.inertia, self.gb.inertia(gear).0);
        }
        self.set_coupling(s);
    }
    fn gears(&self) -> Option<usize> {
        Some(self.gb.gears())
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gb() -> Gearbox {
        GearboxParams {
            ratios: vec![3.4, 2.6, 1.0],
            efficiencies: vec![0.97, 0.97, 0.98],
            inertias_kgm2: vec![0.05; 3],
            shift_time_s: 0.5,
            gear_loss_maps: vec![],
            loss_maps: BTreeMap::new(),
        }
        .build()
        .unwrap()
    }

    #[test]
    fn a_shift_interrupts_torque_for_the_shift_time() {
        let mut g = gb();
        g.set_gear(1);
        let h = 1e-3;
        let mut neutral_steps = 0;
        let mut engaged = None;
        for _ in 0..1000 {
            if let Some(e) = g.step(2, h) {
                engaged = Some(e);
                break;
            }
            assert_eq!(g.gear(), 0);
            neutral_steps += 1;
        }
        assert_eq!(engaged, Some(2));
        assert_eq!(
            neutral_steps, 499,
            "0.5 s of neutral at 1 ms, engaged on the 500th step"
        );
        assert_eq!(g.gear(), 2);
    }

    #[test]
    fn validates_lengths_and_ranges() {
        let mut p = GearboxParams {
            ratios: vec![3.4, 2.6],
            efficiencies: vec![0.97],
            inertias_kgm2: vec![0.05; 2],
            shift_time_s: 0.5,
            gear_loss_maps: vec![],
            loss_maps: BTreeMap::new(),
        };
        assert!(p
            .build()
            .unwrap_err()
            .to_string()
            .contains("gearbox.efficiencies"));
        p.efficiencies = vec![0.97, 1.2];
        assert!(p
            .build()
            .unwrap_err()
            .to_string()
            .contains("gearbox.efficiencies[1]"));
    }

    #[test]
    fn loss_maps_replace_efficiencies() {
        let map = LossMapParams {
            input_speed_rpm: vec![0.0, 2000.0],
            input_torque_nm: vec![-1000.0, 1000.0],
            loss_nm: vec![vec![10.0, 30.0], vec![10.0, 30.0]],
        };
        let mut p = GearboxParams {
            ratios: vec![3.4, 1.0],
            efficiencies: vec![],
            inertias_kgm2: vec![0.05; 2],
            shift_time_s: 0.5,
            gear_loss_maps: vec!["indirect".into(), "direct".into()],
            loss_maps: BTreeMap::from([("indirect".to_string(), map.clone())]),
        };
        let e = p.build().unwrap_err().to_string();
        assert!(
            e.contains("gear_loss_maps[1]") && e.contains("indirect"),
            "{e}"
        );
        p.loss_maps.insert("direct".into(), map);
        let g = p.build().unwrap();
        assert!(g.has_loss_maps());
        assert_eq!(g.efficiency(1), 1.0);
        assert!((g.loss(2, 100.0, 0.0) - 20.0).abs() < 1e-12);
        p.efficiencies = vec![0.97, 0.98];
        assert!(p
            .build()
            .unwrap_err()
            .to_string()
            .contains("no efficiencies"));
    }
}
