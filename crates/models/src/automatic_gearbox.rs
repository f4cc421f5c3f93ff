//! Automatic gearbox: gears engaged by pressure-actuated shift elements, shifted clutch to
//! clutch without a torque interruption (seed 001 §2.3–2.4).
//!
//! # Two layouts
//! * **Planetary** — simple planetary sets (sun, ring, carrier; `k = z_ring/z_sun`) whose
//!   members are joined permanently or through **shift elements**: clutches between two
//!   members and brakes from a member to the housing. A **shift table** names the elements
//!   each gear applies. Every gear's ratio follows from the Willis relations
//!   `ω_s + k·ω_r = (1+k)·ω_c` with the gear's elements stuck; the table is checked at build:
//!   each gear must leave exactly one free motion (fewer locks the gearset — a tie-up, two
//!   ratios at once; more leaves it under-constrained), moving input and output.
//! * **Clutch per gear** — VECTO's abstraction of an automatic: one ratio and efficiency per
//!   gear, each reached through its own clutch from input to output.
//!
//! # Shift elements
//! Each element's capacity follows its pressure command `GearboxCmd_Element{k}_pct` (the
//! TCU's profile: fill, ramp, overlap) through a first-order pressure response and a kiss point
//! (the return spring): `T = max(0, (p − p_kiss)/(1 − p_kiss))·T_max`. Stuck or slipping is the
//! drivetrain solver's business (end-of-step lock rule), so a clutch-to-clutch shift's torque
//! and inertia phases come out of the pressures alone, with every element's torque within its
//! capacity.
//!
//! # Measurements
//! `Gearbox_Gear_1` is the gear whose elements are all stuck (the last one during a shift),
//! as a speed-ratio gear sensor would report it. Mesh losses (planetary sets; a stuck gear's
//! clutch path) and the elements' slip losses are metered separately (**losses**).

use std::collections::BTreeMap;

use drivelab_core::component::{Component, FrictionId, PlanetaryId, Role, ShaftId};
use drivelab_core::driveline::FrictionState;
use drivelab_core::lag::CachedLagGain;
use drivelab_core::plant::{write_block, After, Attach, Connect, Forward, Publish, Setup, Writer};
use drivelab_core::signal::SignalId;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use crate::params::{check_inertia, check_min, check_range};

/// A simple planetary set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanetarySetParams {
    pub sun_teeth: u32,
    pub ring_teeth: u32,
    /// Members (shafts of the gearbox) the sun, ring and carrier are on.
    pub sun: String,
    pub ring: String,
    pub carrier: String,
}

/// Clutch (two members) or brake (one member, to the housing).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftElementParams {
    pub name: String,
    /// The members it joins: two for a clutch, one for a brake.
    pub members: Vec<String>,
    /// Kinetic torque capacity at full pressure, N·m.
    pub max_torque_nm: f64,
}

/// Automatic gearbox parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutomaticGearboxParams {
    /// Clutch-per-gear layout: ratio of each gear (input speed / output speed), 1st first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub ratios: Vec<f64>,
    /// Clutch-per-gear layout: efficiency of each gear.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub efficiencies: Vec<f64>,
    /// Clutch-per-gear layout: each gear clutch's capacity at full pressure, at the input, N·m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clutch_max_torque_nm: Option<f64>,
    /// Planetary layout: the sets.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub planetary_sets: Vec<PlanetarySetParams>,
    /// Planetary layout: the shift elements.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub elements: Vec<ShiftElementParams>,
    /// Planetary layout: the elements each gear applies, 1st first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub shift_table: Vec<Vec<String>>,
    /// Planetary layout: inertia of each member, kg·m² (`input` and `output` among them).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub member_inertias_kgm2: BTreeMap<String, f64>,
    /// Planetary layout: stationary-carrier mesh efficiency of every set.
    #[serde(default = "mesh_eta")]
    pub mesh_efficiency: f64,
    /// Clutch-per-gear layout: inertias of input and output shafts, kg·m².
    #[serde(default = "small_inertia")]
    pub input_inertia_kgm2: f64,
    #[serde(default = "small_inertia")]
    pub output_inertia_kgm2: f64,
    /// Time constant of an element's pressure response, s.
    #[serde(default = "tau")]
    pub pressure_time_constant_s: f64,
    /// Pressure at which an element starts to carry torque (return spring), %.
    #[serde(default = "kiss")]
    pub kiss_point_pct: f64,
    /// Static over kinetic capacity of the elements.
    #[serde(default = "static_factor")]
    pub static_factor: f64,
}

impl Default for AutomaticGearboxParams {
    /// No layout yet; every other field at its file default.
    fn default() -> Self {
        Self {
            ratios: Vec::new(),
            efficiencies: Vec::new(),
            clutch_max_torque_nm: None,
            planetary_sets: Vec::new(),
            elements: Vec::new(),
            shift_table: Vec::new(),
            member_inertias_kgm2: BTreeMap::new(),
            mesh_efficiency: mesh_eta(),
            input_inertia_kgm2: small_inertia(),
            output_inertia_kgm2: small_inertia(),
            pressure_time_constant_s: tau(),
            kiss_point_pct: kiss(),
            static_factor: static_factor(),
        }
    }
}

fn mesh_eta() -> f64 {
    0.985
}
fn small_inertia() -> f64 {
    0.05
}
fn tau() -> f64 {
    0.04
}
fn kiss() -> f64 {
    10.0
}
fn static_factor() -> f64 {
    1.1
}

/// Members' names of the planetary layout's input and output.
pub const INPUT_MEMBER: &str = "input";
pub const OUTPUT_MEMBER: &str = "output";

#[derive(Debug, Clone, PartialEq)]
struct Element {
    name: String,
    a: usize,
    b: Option<usize>,
    ratio: f64,
    efficiency: f64,
    max: f64,
    pressure: f64,
    gain: CachedLagGain,
}

/// The runtime gearbox.
#[derive(Debug, Clone, PartialEq)]
pub struct AutomaticGearbox {
    /// Members: name and inertia; input and output indices.
    members: Vec<(String, f64)>,
    input: usize,
    output: usize,
    /// Planetary sets: sun, ring, carrier member and `k`.
    sets: Vec<(usize, usize, usize, f64)>,
    mesh_efficiency: f64,
    elements: Vec<Element>,
    /// Elements of each gear.
    table: Vec<Vec<usize>>,
    ratios: Vec<f64>,
    /// Each gear's steady efficiency (clutch per gear: as given; planetary: the mesh
    /// efficiency once per set whose members turn relative to each other).
    efficiencies: Vec<f64>,
    /// Each gear's inertia of every member reflected to the input, `Σ J_m·(ω_m/ω_in)²`.
    input_inertias: Vec<f64>,
    tau: f64,
    kiss: f64,
    static_factor: f64,
}

/// Rank and a null-space vector of `a` (`m × n`, row-major) by Gaussian elimination.
fn null_space(mut a: Vec<f64>, m: usize, n: usize) -> (usize, Vec<Vec<f64>>) {
    let mut pivots = Vec::new();
    let mut row = 0;
    for col in 0..n {
        if row == m {
            break;
        }
        let (best, piv) = (row..m)
            .map(|r| (r, a[r * n + col].abs()))
            .fold((row, 0.0), |b, x| if x.1 > b.1 { x } else { b });
        if piv < 1e-12 {
            continue;
        }
        for k in 0..n {
            a.swap(row * n + k, best * n + k);
        }
        let p = a[row * n + col];
        for k in 0..n {
            a[row * n + k] /= p;
        }
        for r in 0..m {
            if r != row {
                let f = a[r * n + col];
                if f != 0.0 {
                    for k in 0..n {
                        a[r * n + k] -= f * a[row * n + k];
                    }
                }
            }
        }
        pivots.push(col);
        row += 1;
    }
    let free: Vec<usize> = (0..n).filter(|c| !pivots.contains(c)).collect();
    let basis = free
        .iter()
        .map(|&f| {
            let mut v = vec![0.0; n];
            v[f] = 1.0;
            for (r, &pc) in pivots.iter().enumerate() {
                v[pc] = -a[r * n + f];
            }
            v
        })
        .collect();
    (pivots.len(), basis)
}

impl AutomaticGearboxParams {
    /// Validates into a runtime gearbox; the gear ratios follow from the layout.
    pub fn build(&self) -> Result<AutomaticGearbox, CoreError> {
        let per_gear = !self.ratios.is_empty();
        let planetary = !self.planetary_sets.is_empty() || !self.elements.is_empty();
        if per_gear == planetary {
            return Err(CoreError::param(
                "automatic_gearbox",
                if per_gear {
                    "ratios and planetary_sets both given"
                } else {
                    "neither ratios nor planetary_sets"
                },
                "one layout: `ratios` (a clutch per gear) or `planetary_sets` with `elements` and a `shift_table`",
            ));
        }
        check_min(
            "automatic_gearbox.pressure_time_constant_s",
            self.pressure_time_constant_s,
            0.0,
            false,
        )?;
        check_range(
            "automatic_gearbox.kiss_point_pct",
            self.kiss_point_pct,
            0.0,
            90.0,
            true,
        )?;
        check_range(
            "automatic_gearbox.static_factor",
            self.static_factor,
            1.0,
            3.0,
            true,
        )?;
        let mut g = AutomaticGearbox {
            members: Vec::new(),
            input: 0,
            output: 1,
            sets: Vec::new(),
            mesh_efficiency: 1.0,
            elements: Vec::new(),
            table: Vec::new(),
            ratios: Vec::new(),
            efficiencies: Vec::new(),
            input_inertias: Vec::new(),
            tau: self.pressure_time_constant_s,
            kiss: self.kiss_point_pct / 100.0,
            static_factor: self.static_factor,
        };
        if per_gear {
            self.build_per_gear(&mut g)?;
        } else {
            self.build_planetary(&mut g)?;
        }
        Ok(g)
    }

    fn build_per_gear(&self, g: &mut AutomaticGearbox) -> Result<(), CoreError> {
        let n = self.ratios.len();
        if self.efficiencies.len() != n {
            return Err(CoreError::param(
                "automatic_gearbox.efficiencies",
                format!("{} values", self.efficiencies.len()),
                format!("{n} values, one per gear as in ratios"),
            ));
        }
        let cap = self.clutch_max_torque_nm.ok_or_else(|| {
            CoreError::param(
                "automatic_gearbox.clutch_max_torque_nm",
                "missing",
                "each gear clutch's capacity, N·m",
            )
        })?;
        check_min("automatic_gearbox.clutch_max_torque_nm", cap, 0.0, false)?;
        check_inertia(
            "automatic_gearbox.input_inertia_kgm2",
            self.input_inertia_kgm2,
            false,
        )?;
        check_inertia(
            "automatic_gearbox.output_inertia_kgm2",
            self.output_inertia_kgm2,
            false,
        )?;
        g.members = vec![
            (INPUT_MEMBER.into(), self.input_inertia_kgm2),
            (OUTPUT_MEMBER.into(), self.output_inertia_kgm2),
        ];
        for k in 0..n {
            check_min(
                &format!("automatic_gearbox.ratios[{k}]"),
                self.ratios[k],
                0.0,
                false,
            )?;
            check_range(
                &format!("automatic_gearbox.efficiencies[{k}]"),
                self.efficiencies[k],
                0.0,
                1.0,
                false,
            )?;
            g.elements.push(Element {
                name: format!("G{}", k + 1),
                a: 0,
                b: Some(1),
                ratio: self.ratios[k],
                efficiency: self.efficiencies[k],
                max: cap,
                pressure: 0.0,
                gain: CachedLagGain::default(),
            });
            g.table.push(vec![k]);
        }
        g.ratios = self.ratios.clone();
        g.efficiencies = self.efficiencies.clone();
        g.input_inertias = self
            .ratios
            .iter()
            .map(|i| self.input_inertia_kgm2 + self.output_inertia_kgm2 / (i * i))
            .collect();
        Ok(())
    }

    fn build_planetary(&self, g: &mut AutomaticGearbox) -> Result<(), CoreError> {
        check_range(
            "automatic_gearbox.mesh_efficiency",
            self.mesh_efficiency,
            0.0,
            1.0,
            false,
        )?;
        g.mesh_efficiency = self.mesh_efficiency;
        let mut names: Vec<String> = vec![INPUT_MEMBER.into(), OUTPUT_MEMBER.into()];
        let mut member = |name: &str| -> usize {
            match names.iter().position(|n| n == name) {
                Some(i) => i,
                None => {
                    names.push(name.to_string());
                    names.len() - 1
                }
            }
        };
        for (i, s) in self.planetary_sets.iter().enumerate() {
            let f = |x: &str| format!("automatic_gearbox.planetary_sets[{i}].{x}");
            if s.sun_teeth == 0 || s.ring_teeth <= s.sun_teeth {
                return Err(CoreError::param(
                    f("ring_teeth"),
                    format!("{} (sun {})", s.ring_teeth, s.sun_teeth),
                    "more ring teeth than sun teeth, both > 0",
                ));
            }
            if (s.ring_teeth - s.sun_teeth) % 2 != 0 {
                return Err(CoreError::param(
                    f("ring_teeth"),
                    format!("{} (sun {})", s.ring_teeth, s.sun_teeth),
                    "ring − sun teeth even (planets of (z_r − z_s)/2 teeth mesh with both)",
                ));
            }
            let (a, b, c) = (member(&s.sun), member(&s.ring), member(&s.carrier));
            if a == b || b == c || a == c {
                return Err(CoreError::param(
                    f("sun"),
                    format!("{} / {} / {}", s.sun, s.ring, s.carrier),
                    "three different members for sun, ring and carrier",
                ));
            }
            g.sets
                .push((a, b, c, s.ring_teeth as f64 / s.sun_teeth as f64));
        }
        for (i, e) in self.elements.iter().enumerate() {
            let f = |x: &str| format!("automatic_gearbox.elements[{i}].{x}");
            if e.name.is_empty() || self.elements[..i].iter().any(|o| o.name == e.name) {
                return Err(CoreError::param(
                    f("name"),
                    format!("\"{}\"", e.name),
                    "a name of its own",
                ));
            }
            let (a, b) = match e.members.as_slice() {
                [a] => (member(a), None),
                [a, b] if a != b => (member(a), Some(member(b))),
                _ => {
                    return Err(CoreError::param(
                        f("members"),
                        format!("{:?}", e.members),
                        "one member (a brake to the housing) or two different ones (a clutch)",
                    ))
                }
            };
            check_min(&f("max_torque_nm"), e.max_torque_nm, 0.0, false)?;
            g.elements.push(Element {
                name: e.name.clone(),
                a,
                b,
                ratio: 1.0,
                efficiency: 1.0,
                max: e.max_torque_nm,
                pressure: 0.0,
                gain: CachedLagGain::default(),
            });
        }
        if self.shift_table.is_empty() {
            return Err(CoreError::param(
                "automatic_gearbox.shift_table",
                "empty",
                "the elements each gear applies, 1st gear first",
            ));
        }
        for (gi, row) in self.shift_table.iter().enumerate() {
            let mut idx = Vec::new();
            for name in row {
                match g.elements.iter().position(|e| &e.name == name) {
                    Some(k) if !idx.contains(&k) => idx.push(k),
                    Some(_) => {
                        return Err(CoreError::param(
                            format!("automatic_gearbox.shift_table[{gi}]"),
                            format!("{row:?}"),
                            "each element once",
                        ))
                    }
                    None => {
                        let known: Vec<&str> = g.elements.iter().map(|e| e.name.as_str()).collect();
                        return Err(CoreError::param(
                            format!("automatic_gearbox.shift_table[{gi}]"),
                            format!("\"{name}\""),
                            format!("an element: {}", known.join(", ")),
                        ));
                    }
                }
            }
            g.table.push(idx);
        }
        g.members = names
            .iter()
            .map(|n| {
                let j = self.member_inertias_kgm2.get(n).copied();
                (n.clone(), j.unwrap_or(f64::NAN))
            })
            .collect();
        for (n, j) in &g.members {
            let field = format!("automatic_gearbox.member_inertias_kgm2.{n}");
            if j.is_nan() {
                return Err(CoreError::param(
                    field,
                    "missing",
                    "an inertia for every member",
                ));
            }
            check_inertia(&field, *j, false)?;
        }
        for k in self.member_inertias_kgm2.keys() {
            if !names.contains(k) {
                return Err(CoreError::param(
                    format!("automatic_gearbox.member_inertias_kgm2.{k}"),
                    "not a member",
                    format!("one of the members: {}", names.join(", ")),
                ));
            }
        }
        for gi in 0..g.table.len() {
            let (ratio, eff, j) = g.gear_ratio(gi)?;
            g.ratios.push(ratio);
            g.efficiencies.push(eff);
            g.input_inertias.push(j);
        }
        Ok(())
    }
}

impl AutomaticGearbox {
    /// The ratio of gear index `gi` from the Willis relations with its elements stuck, and its
    /// steady efficiency (the mesh efficiency once per set that does not turn as a block);
    /// refuses a gear that ties the gearset up or leaves it loose; and its members' inertia
    /// reflected to the input.
    fn gear_ratio(&self, gi: usize) -> Result<(f64, f64, f64), CoreError> {
        let n = self.members.len();
        let mut rows: Vec<f64> = Vec::new();
        for &(s, r, c, k) in &self.sets {
            let mut row = vec![0.0; n];
            row[s] = 1.0;
            row[r] = k;
            row[c] = -(1.0 + k);
            rows.extend(row);
        }
        for &ei in &self.table[gi] {
            let e = &self.elements[ei];
            let mut row = vec![0.0; n];
            row[e.a] = 1.0;
            if let Some(b) = e.b {
                row[b] -= 1.0;
            }
            rows.extend(row);
        }
        let m = rows.len() / n;
        let (rank, basis) = null_space(rows, m, n);
        let names: Vec<&str> = self.table[gi]
            .iter()
            .map(|&e| self.elements[e].name.as_str())
            .collect();
        let field = format!("automatic_gearbox.shift_table[{gi}]");
        let free = n - rank;
        if free == 0 {
            return Err(CoreError::param(
                field,
                format!("{names:?}"),
                format!(
                    "elements that leave the gearset one free motion; gear {} locks it solid (a tie-up: two ratios at once)",
                    gi + 1
                ),
            ));
        }
        if free > 1 {
            return Err(CoreError::param(
                field,
                format!("{names:?}"),
                format!(
                    "elements that leave the gearset one free motion; gear {} leaves {free} (under-constrained: add an element)",
                    gi + 1
                ),
            ));
        }
        let v = &basis[0];
        let (wi, wo) = (v[self.input], v[self.output]);
        if wi.abs() < 1e-12 || wo.abs() < 1e-12 {
            return Err(CoreError::param(
                field,
                format!("{names:?}"),
                format!(
                    "elements that let the input drive the output; gear {} {}",
                    gi + 1,
                    if wi.abs() < 1e-12 {
                        "holds the input"
                    } else {
                        "holds the output"
                    }
                ),
            ));
        }
        let scale = v.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
        let meshing = self
            .sets
            .iter()
            .filter(|&&(s, r, c, _)| {
                (v[s] - v[c]).abs() > 1e-9 * scale || (v[r] - v[c]).abs() > 1e-9 * scale
            })
            .count();
        let reflected = self
            .members
            .iter()
            .zip(v)
            .map(|((_, j), vm)| j * (vm / wi) * (vm / wi))
            .sum();
        Ok((
            wi / wo,
            self.mesh_efficiency.powi(meshing as i32),
            reflected,
        ))
    }

    /// Steady efficiency of gear `g ≥ 1` (what a quasi-static estimate such as the
    /// gradeability uses; the dynamic model takes its losses from the sets themselves).
    pub fn efficiency(&self, g: usize) -> f64 {
        self.efficiencies[g - 1]
    }

    /// Inertia of the whole gearset in gear `g ≥ 1` reflected to the input, kg·m² (what a
    /// quasi-static model turns with the input shaft).
    pub fn input_inertia(&self, g: usize) -> f64 {
        self.input_inertias[g - 1]
    }

    /// Forward gears.
    pub fn gears(&self) -> usize {
        self.table.len()
    }
    /// Ratio of gear `g ≥ 1` (input / output speed; negative: reverse).
    pub fn ratio(&self, g: usize) -> f64 {
        self.ratios[g - 1]
    }
    /// Every gear's ratio.
    pub fn ratios(&self) -> &[f64] {
        &self.ratios
    }
    /// Number of shift elements.
    pub fn element_count(&self) -> usize {
        self.elements.len()
    }
    /// Element indices (0-based) each gear applies.
    pub fn shift_table(&self) -> &[Vec<usize>] {
        &self.table
    }
    /// Names of the elements.
    pub fn element_names(&self) -> Vec<String> {
        self.elements.iter().map(|e| e.name.clone()).collect()
    }

    /// Capacity of element `k` at pressure `p` (0–1): kinetic, static, N·m.
    #[inline]
    fn capacity(&self, k: usize, p: f64) -> (f64, f64) {
        element_capacity(self.elements[k].max, p, self.kiss, self.static_factor)
    }
}

/// Kinetic and static capacity, N·m, of an element of full-pressure capacity `max` at
/// pressure `p` (0–1) past the kiss point `kiss`.
#[inline(always)]
fn element_capacity(max: f64, p: f64, kiss: f64, static_factor: f64) -> (f64, f64) {
    let f = ((p - kiss) / (1.0 - kiss)).max(0.0);
    let kin = f * max;
    (kin, kin * static_factor)
}

/// The automatic gearbox on a vehicle: its members as shafts — `input` (default: the
/// torque converter's turbine) and `output` (the propeller shaft) as ports, the others its
/// own — its sets and elements on them; reads each element's pressure command.
#[derive(Debug, Clone)]
pub struct AutomaticGearboxComponent {
    gb: AutomaticGearbox,
    shafts: Vec<ShaftId>,
    sets: Vec<PlanetaryId>,
    elements: Vec<FrictionId>,
    cmds: Vec<SignalId>,
    first: SignalId,
    elem_first: SignalId,
    gear: usize,
    /// Each gear's elements as a bit mask (a drivetrain has fewer than 64 friction elements).
    masks: Vec<u64>,
    /// Per element: torque, capacity, state.
    now: Vec<(f64, f64, f64)>,
    out_torque: f64,
    mesh_loss: f64,
    shift_loss: f64,
}

impl AutomaticGearboxComponent {
    /// The gearbox with `start_gear`'s elements applied (a vehicle waiting in drive).
    pub fn new(mut gb: AutomaticGearbox, start_gear: usize) -> Self {
        let g = start_gear.clamp(1, gb.gears());
        let table = gb.table[g - 1].clone();
        for (k, e) in gb.elements.iter_mut().enumerate() {
            e.pressure = if table.contains(&k) { 1.0 } else { 0.0 };
        }
        let n = gb.elements.len();
        let masks = gb
            .table
            .iter()
            .map(|row| row.iter().fold(0u64, |m, &k| m | 1u64 << (k & 63)))
            .collect();
        Self {
            gb,
            masks,
            shafts: Vec::new(),
            sets: Vec::new(),
            elements: Vec::new(),
            cmds: Vec::new(),
            first: SignalId(0),
            elem_first: SignalId(0),
            gear: g,
            now: vec![(0.0, 0.0, 0.0); n],
            out_torque: 0.0,
            mesh_loss: 0.0,
            shift_loss: 0.0,
        }
    }

    /// Command signal of element `k` (0-based).
    pub fn command_name(k: usize) -> String {
        format!("GearboxCmd_Element{}_pct", k + 1)
    }

    #[inline(always)]
    fn write<W: Writer>(&self, p: &mut W) {
        let (w_in, w_out) = (p.speed(self.shafts[0]), p.speed(self.shafts[1]));
        write_block(
            p,
            self.first,
            [
                self.gear as f64,
                w_in,
                w_out,
                self.out_torque,
                self.mesh_loss,
                self.shift_loss,
            ],
        );
        let b = p.block(self.elem_first, 3 * self.now.len());
        for (d, &(t, c, s)) in b.chunks_exact_mut(3).zip(&self.now) {
            d.copy_from_slice(&[t, c, s]);
        }
    }

    fn apply(&mut self, s: &mut Forward<'_>, gear: usize) {
        let table = self.gb.table[gear - 1].clone();
        for k in 0..self.gb.elements.len() {
            let p = if table.contains(&k) { 1.0 } else { 0.0 };
            self.gb.elements[k].pressure = p;
            let (kin, st) = self.gb.capacity(k, p);
            s.set_friction(self.elements[k], kin, st);
        }
    }
}

impl Component for AutomaticGearboxComponent {
    fn name(&self) -> &'static str {
        "gearbox"
    }
    fn attach(&mut self, a: &mut Attach<'_>) -> Result<(), CoreError> {
        for (i, (name, j)) in self.gb.members.iter().enumerate() {
            let s = match i {
                0 => a.shaft("input", "turbine"),
                1 => a.shaft("output", "gearbox_out"),
                _ => a.shaft(name, &format!("gearbox_{name}")),
            };
            a.inertia(s, *j);
            self.shafts.push(s);
        }
        for &(s, r, c, k) in &self.gb.sets {
            let id = a.planetary(
                self.shafts[s],
                self.shafts[r],
                self.shafts[c],
                k,
                self.gb.mesh_efficiency,
            );
            self.sets.push(id);
        }
        for e in &self.gb.elements {
            let id = a.friction(
                self.shafts[e.a],
                e.b.map(|b| self.shafts[b]),
                e.ratio,
                e.efficiency,
            );
            self.elements.push(id);
        }
        self.first = a.signal("Gearbox_Gear_1", "engaged gear (all its elements stuck)")?;
        a.signal("Gearbox_InSpeed_radps", "gearbox input (turbine) speed")?;
        a.signal(
            "Gearbox_OutSpeed_radps",
            "gearbox output (propeller shaft) speed",
        )?;
        a.signal(
            "Gearbox_OutTorque_Nm",
            "torque the gearbox puts on its output shaft",
        )?;
        a.meter(
            "Gearbox_Loss_J",
            "gear mesh losses",
            Role::Loss,
            "gearbox",
            "driveline",
        )?;
        a.meter(
            "Gearbox_ShiftLoss_J",
            "energy the shift elements dissipated slipping",
            Role::Loss,
            "shift_elements",
            "driveline",
        )?;
        for (k, e) in self.gb.elements.iter().enumerate() {
            let id = a.signal(
                &format!("Gearbox_Element{}Torque_Nm", k + 1),
                &format!("torque through shift element {}", e.name),
            )?;
            if k == 0 {
                self.elem_first = id;
            }
            a.signal(
                &format!("Gearbox_Element{}Capacity_Nm", k + 1),
                &format!("kinetic capacity of shift element {} now", e.name),
            )?;
            a.signal(
                &format!("Gearbox_Element{}State_1", k + 1),
                &format!("shift element {}: 0 open, 1 slipping, 2 stuck", e.name),
            )?;
        }
        Ok(())
    }
    fn connect(&mut self, c: &Connect<'_>) -> Result<(), CoreError> {
        self.cmds = (0..self.gb.elements.len())
            .map(|k| c.lookup(&Self::command_name(k)))
            .collect::<Result<_, _>>()?;
        Ok(())
    }
    #[inline(always)]
    fn forward(&mut self, s: &mut Forward<'_>) {
        let h = s.h();
        let (tau, kiss, static_factor) = (self.gb.tau, self.gb.kiss, self.gb.static_factor);
        // Zipped: one pass over the elements, no index checks.
        for ((e, now), (&cmd, &id)) in self
            .gb
            .elements
            .iter_mut()
            .zip(self.now.iter_mut())
            .zip(self.cmds.iter().zip(&self.elements))
        {
            let cmd = (s.bus().get(cmd) * 0.01).clamp(0.0, 1.0);
            e.pressure = e.gain.approach(e.pressure, cmd, h, tau);
            let (kin, st) = element_capacity(e.max, e.pressure, kiss, static_factor);
            now.1 = kin;
            s.set_friction(id, kin, st);
        }
    }
    #[inline(always)]
    fn after(&mut self, s: &mut After<'_>) {
        let mut out = 0.0;
        let mut stuck = 0u64;
        for (k, ((&id, now), e)) in self
            .elements
            .iter()
            .zip(self.now.iter_mut())
            .zip(&self.gb.elements)
            .enumerate()
        {
            let (t, loss, state) = s.friction(id);
            now.0 = t;
            now.2 = state.code();
            if state == FrictionState::Locked {
                stuck |= 1u64 << (k & 63);
            }
            if state == FrictionState::Slipping {
                self.shift_loss += loss;
            } else {
                self.mesh_loss += loss;
            }
            if e.b == Some(1) {
                let eff = if t >= 0.0 {
                    e.efficiency
                } else {
                    1.0 / e.efficiency
                };
                out += e.ratio * eff * t;
            } else if e.a == 1 {
                out -= t;
            }
        }
        for (&id, &(sn, r, c, _)) in self.sets.iter().zip(&self.gb.sets) {
            let (tau, loss) = s.planetary(id);
            self.mesh_loss += loss;
            for (m, t) in [(sn, tau[0]), (r, tau[1]), (c, tau[2])] {
                if m == 1 {
                    out += t;
                }
            }
        }
        self.out_torque = out;
        // The gear whose elements are all stuck.
        if let Some(g) = self.masks.iter().position(|&m| m & stuck == m) {
            self.gear = g + 1;
        }
        self.write(s);
    }
    fn publish(&mut self, p: &mut Publish<'_>) {
        self.write(p);
    }
    fn rolling(&mut self, gear: usize, _v: f64, s: &mut Setup<'_>) {
        if gear > 0 {
            self.gear = gear.min(self.gb.gears());
            self.apply(s, self.gear);
        }
    }
    fn gears(&self) -> Option<usize> {
        Some(self.gb.gears())
    }
    fn clone_box(&self) -> Box<dyn Component> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The Allison-style 6-speed (three simple sets, two clutches and three brakes; the
    /// arrangement of US 4,070,927), tooth counts of `city-bus-at6`.
    pub fn six_speed() -> AutomaticGearboxParams {
        let set = |s: u32, r: u32, sun: &str, ring: &str, carrier: &str| PlanetarySetParams {
            sun_teeth: s,
            ring_teeth: r,
            sun: sun.into(),
            ring: ring.into(),
            carrier: carrier.into(),
        };
        let el = |name: &str, m: &[&str]| ShiftElementParams {
            name: name.into(),
            members: m.iter().map(|s| s.to_string()).collect(),
            max_torque_nm: 4000.0,
        };
        let mut inertias = BTreeMap::new();
        for (m, j) in [
            ("input", 0.12),
            ("output", 0.25),
            ("main", 0.04),
            ("carrier1_ring2", 0.08),
            ("carrier2_ring3", 0.1),
            ("ring1", 0.05),
        ] {
            inertias.insert(m.to_string(), j);
        }
        let t = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        AutomaticGearboxParams {
            ratios: vec![],
            efficiencies: vec![],
            clutch_max_torque_nm: None,
            planetary_sets: vec![
                set(38, 64, "input", "ring1", "carrier1_ring2"),
                set(36, 68, "main", "carrier1_ring2", "carrier2_ring3"),
                set(28, 70, "main", "carrier2_ring3", "output"),
            ],
            elements: vec![
                el("C1", &["input", "main"]),
                el("C2", &["input", "carrier2_ring3"]),
                el("C3", &["ring1"]),
                el("C4", &["carrier1_ring2"]),
                el("C5", &["carrier2_ring3"]),
            ],
            shift_table: vec![
                t(&["C1", "C5"]),
                t(&["C1", "C4"]),
                t(&["C1", "C3"]),
                t(&["C1", "C2"]),
                t(&["C2", "C3"]),
                t(&["C2", "C4"]),
            ],
            member_inertias_kgm2: inertias,
            mesh_efficiency: 0.985,
            input_inertia_kgm2: 0.05,
            output_inertia_kgm2: 0.05,
            pressure_time_constant_s: 0.04,
            kiss_point_pct: 10.0,
            static_factor: 1.1,
        }
    }

    /// Each gear's ratio as the Willis relations give it, worked by hand for this arrangement
    /// (`k₁ = 64/38`, `k₂ = 68/36`, `k₃ = 70/28`): the gearbox must compute exactly these.
    #[test]
    fn six_speed_ratios_follow_willis() {
        let gb = six_speed().build().unwrap();
        let (k1, k2, k3) = (64.0 / 38.0, 68.0 / 36.0, 70.0 / 28.0);
        // 1st C1+C5: S3 = input, R3 held → PC3 = ω/(1+k3).
        let r1 = 1.0 + k3;
        // 2nd C1+C4: R2 held → PC2 = ω/(1+k2) = R3; PC3 = (ω + k3·PC2)/(1+k3).
        let r2 = (1.0 + k3) / (1.0 + k3 / (1.0 + k2));
        // 3rd C1+C3: R1 held → PC1 = ω/(1+k1) = R2; PC2 = (ω + k2·R2)/(1+k2) = R3.
        let pc2 = (1.0 + k2 / (1.0 + k1)) / (1.0 + k2);
        let r3 = (1.0 + k3) / (1.0 + k3 * pc2);
        // 4th C1+C2: direct.
        let r4 = 1.0;
        // 5th C2+C3: PC2 = R3 = ω, R2 = ω/(1+k1) → S2 = (1+k2) − k2/(1+k1) = S3.
        let s2 = (1.0 + k2) - k2 / (1.0 + k1);
        let r5 = (1.0 + k3) / (s2 + k3);
        // 6th C2+C4: R2 held → S2 = (1+k2)·ω.
        let r6 = (1.0 + k3) / (1.0 + k2 + k3);
        for (g, want) in [r1, r2, r3, r4, r5, r6].iter().enumerate() {
            let got = gb.ratio(g + 1);
            assert!(
                (got - want).abs() < 1e-12,
                "gear {}: {got} vs {want}",
                g + 1
            );
        }
        // Allison 3000-like steps: 3.5, 1.88, 1.41, 1.00, 0.75, 0.65.
        assert!((gb.ratio(1) - 3.5).abs() < 1e-12);
        assert!(gb.ratio(6) < 0.66 && gb.ratio(6) > 0.64);
    }

    #[test]
    fn bad_shift_tables_are_refused() {
        let mut p = six_speed();
        p.shift_table[2] = vec!["C1".into(), "C3".into(), "C5".into()];
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("shift_table[2]") && e.contains("tie-up"), "{e}");
        let mut p = six_speed();
        p.shift_table[1] = vec!["C1".into()];
        let e = p.build().unwrap_err().to_string();
        assert!(
            e.contains("shift_table[1]") && e.contains("under-constrained"),
            "{e}"
        );
        let mut p = six_speed();
        p.shift_table[0] = vec!["C1".into(), "C9".into()];
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("C9") && e.contains("an element"), "{e}");
        let mut p = six_speed();
        p.member_inertias_kgm2.remove("main");
        let e = p.build().unwrap_err().to_string();
        assert!(e.contains("member_inertias_kgm2.main"), "{e}");
    }
}
