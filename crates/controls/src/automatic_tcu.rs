//! Automatic transmission control: when to shift, how to shift clutch to clutch, and when to
//! lock the torque converter (seed 001 §2.4, §2.7).
//!
//! # Shift decisions
//! Either a **two-parameter schedule** over vehicle speed and accelerator pedal (seed 001
//! §2.7): gear `g` shifts up to `g+1` above `v_up,g(pedal)` and down below `v_down,g(pedal)`
//! (linear in pedal between the table's columns), so a fuller pedal holds each gear to a higher
//! speed; or **VECTO's shift polygons** (`.vgbs`) over gearbox input speed and engine torque:
//! up when the next gear's operating point at the same power lies right of the upshift line,
//! down when the present one lies left of the downshift line. Both shift one gear at a time,
//! not within `min_time_between_shifts_s` of the last, and drop to 1st as the vehicle stops.
//! **Kick-down** (unless `kickdown = false`): as the pedal passes `kickdown_pedal_pct` (the kick-down switch) the lowest
//! gear whose input speed stays below `kickdown_max_rpm` is taken at once; while the pedal
//! stays there (5 % hysteresis) the gear is held until the input reaches `kickdown_max_rpm`,
//! so the shift rule cannot take the kick-down back at once.
//!
//! # A power shift (no torque interruption)
//! The off-going elements are those the present gear has and the target lacks; the on-coming
//! ones the other way round. Each element's pressure command (`GearboxCmd_Element{k}_pct`,
//! what the gearbox's solenoids are asked for) follows a profile:
//! * **upshift** (and coasting downshift): *fill* — the on-coming at the fill pressure for the
//!   fill time (the piston strokes to just short of its plates: no torque yet; a fill pressure
//!   above the kiss point would tie the gearset up against the off-going element);
//!   *torque phase* — the on-coming ramps from its kiss point to the holding pressure while the
//!   off-going stays applied until the torque through it has fallen to zero, then lets go (from
//!   the gearbox's element-torque measurements; without them it ramps out over the phase), so
//!   the torque passes from one to the other at the old ratio; *inertia phase* — the on-coming ramps to full pressure and pulls the input down
//!   to the new gear's speed, the engine's torque cut by `torque_reduction_pct` meanwhile
//!   (`TcuCmd_TorqueLimit_Nm`, the ECU honours it); done when every on-coming element sticks;
//! * **power-on downshift**: the off-going drops to a slipping pressure and lets the engine
//!   run the input up to the new gear's speed while the on-coming fills; at synchronism the
//!   on-coming applies and the off-going releases.
//!
//! A shift that does not complete within `max_shift_time_s` finishes hard (full pressure on,
//! off released) — reported by the shift-phase signal like any other.
//!
//! # Lock-up
//! The converter's lock-up clutch (`TcuCmd_Lockup_pct`) closes from `lockup_min_gear` once the
//! turbine turns faster than `lockup_speed_rpm`, opens below `unlock_speed_rpm`, and opens for
//! each shift unless `lockup_during_shifts`.
//!
//! An override of `GearboxCmd_Gear_1` (an external controller, `--override`) chooses the gear;
//! the TCU still shifts it with its profiles.

use drivelab_core::controller::{Controller, SignalDecl};
use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::table::{Extrapolation, Table1D};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

use drivelab_models::params::{check_min, check_range};

/// Vehicle speed × pedal schedule: one row per gear pair, one value per pedal column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftScheduleParams {
    pub pedal_pct: Vec<f64>,
    /// Row `g−1`: speed to shift from gear `g` up to `g+1`, km/h.
    pub upshift_kmh: Vec<Vec<f64>>,
    /// Row `g−1`: speed to shift from gear `g+1` down to `g`, km/h.
    pub downshift_kmh: Vec<Vec<f64>>,
}

/// Shift polygons (VECTO `.vgbs`): gearbox input speed limits over engine torque.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftPolygonParams {
    pub torque_nm: Vec<f64>,
    pub downshift_rpm: Vec<f64>,
    pub upshift_rpm: Vec<f64>,
}

/// Automatic TCU parameters as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AutomaticTcuParams {
    #[serde(default = "crate::default_rate_hz")]
    pub rate_hz: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub schedule: Option<ShiftScheduleParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub polygons: Option<ShiftPolygonParams>,
    /// Whether the pedal's kick-down switch acts (VECTO's AT strategy has none).
    #[serde(default = "yes")]
    pub kickdown: bool,
    #[serde(default = "kd_pedal")]
    pub kickdown_pedal_pct: f64,
    #[serde(default = "kd_rpm")]
    pub kickdown_max_rpm: f64,
    #[serde(default = "min_gap")]
    pub min_time_between_shifts_s: f64,
    #[serde(default = "one")]
    pub start_gear: usize,
    #[serde(default = "one")]
    pub lockup_min_gear: usize,
    pub lockup_speed_rpm: f64,
    pub unlock_speed_rpm: f64,
    #[serde(default)]
    pub lockup_during_shifts: bool,
    #[serde(default = "fill_t")]
    pub fill_time_s: f64,
    #[serde(default = "fill_p")]
    pub fill_pressure_pct: f64,
    #[serde(default = "kiss_p")]
    pub kiss_pressure_pct: f64,
    #[serde(default = "hold_p")]
    pub hold_pressure_pct: f64,
    #[serde(default = "slip_p")]
    pub slip_pressure_pct: f64,
    #[serde(default = "torque_t")]
    pub torque_phase_s: f64,
    #[serde(default = "inertia_t")]
    pub inertia_phase_s: f64,
    #[serde(default = "reduction")]
    pub torque_reduction_pct: f64,
    #[serde(default = "max_t")]
    pub max_shift_time_s: f64,
}

impl AutomaticTcuParams {
    /// No shift rule yet, the lock-up at `lockup_speed_rpm` / `unlock_speed_rpm`, every other
    /// field at its file default.
    pub fn new(lockup_speed_rpm: f64, unlock_speed_rpm: f64) -> Self {
        Self {
            rate_hz: crate::default_rate_hz(),
            schedule: None,
            polygons: None,
            kickdown: true,
            kickdown_pedal_pct: kd_pedal(),
            kickdown_max_rpm: kd_rpm(),
            min_time_between_shifts_s: min_gap(),
            start_gear: 1,
            lockup_min_gear: 1,
            lockup_speed_rpm,
            unlock_speed_rpm,
            lockup_during_shifts: false,
            fill_time_s: fill_t(),
            fill_pressure_pct: fill_p(),
            kiss_pressure_pct: kiss_p(),
            hold_pressure_pct: hold_p(),
            slip_pressure_pct: slip_p(),
            torque_phase_s: torque_t(),
            inertia_phase_s: inertia_t(),
            torque_reduction_pct: reduction(),
            max_shift_time_s: max_t(),
        }
    }
}

fn yes() -> bool {
    true
}
fn kd_pedal() -> f64 {
    95.0
}
fn kd_rpm() -> f64 {
    1900.0
}
fn min_gap() -> f64 {
    1.5
}
fn one() -> usize {
    1
}
fn fill_t() -> f64 {
    0.1
}
fn fill_p() -> f64 {
    8.0
}
fn kiss_p() -> f64 {
    12.0
}
fn hold_p() -> f64 {
    45.0
}
fn slip_p() -> f64 {
    20.0
}
fn torque_t() -> f64 {
    0.25
}
fn inertia_t() -> f64 {
    0.6
}
fn reduction() -> f64 {
    30.0
}
fn max_t() -> f64 {
    2.5
}

/// Most shift elements a gearbox may have (one command signal each).
pub const MAX_ELEMENTS: usize = 16;

macro_rules! writes {
    ($($k:literal),*) => {
        &[
            ("GearboxCmd_Gear_1", "gear the TCU is in or shifting to"),
            ("TcuCmd_Lockup_pct", "torque converter lock-up pressure asked for"),
            ("TcuCmd_SyncSpeed_radps", "engine speed asked of the ECU during a shift (0 = none)"),
            ("TcuCmd_TorqueLimit_Nm", "engine torque limit (torque reduction in a shift's inertia phase)"),
            ("Tcu_ShiftPhase_1", "0 none, 1 fill, 2 torque phase, 3 inertia phase, 4 power-on downshift release, 5 synchronised apply"),
            $( (concat!("GearboxCmd_Element", $k, "_pct"), "pressure asked of a shift element, %"), )*
        ]
    };
}

const WRITES: &[SignalDecl] =
    writes!("1", "2", "3", "4", "5", "6", "7", "8", "9", "10", "11", "12", "13", "14", "15", "16");
const FIXED_WRITES: usize = 5;
const NO_LIMIT: f64 = 1.0e9;

#[derive(Debug, Clone)]
enum Rule {
    /// Up and down speed tables over pedal (km/h), one per gear pair.
    Schedule {
        up: Vec<Table1D>,
        down: Vec<Table1D>,
    },
    /// Down and up lines over torque (input speed, rad/s).
    Polygons { down: Table1D, up: Table1D },
}

/// The kick-down switch.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kick {
    Off,
    /// Closed in this step.
    Pressed,
    /// Closed before and still.
    Held,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    Fill,
    Torque,
    Inertia,
    Release,
    Apply,
}

impl Phase {
    fn code(self) -> f64 {
        match self {
            Phase::Fill => 1.0,
            Phase::Torque => 2.0,
            Phase::Inertia => 3.0,
            Phase::Release => 4.0,
            Phase::Apply => 5.0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Shift {
    from: usize,
    to: usize,
    phase: Phase,
    /// Time in this phase, and in the shift.
    t: f64,
    total: f64,
    power_on_down: bool,
    torque_limit: f64,
    /// Torque the off-going elements carried as the torque phase began (0: not yet seen).
    off_torque0: f64,
}

#[derive(Debug, Clone, Copy)]
struct Ids {
    speed_kmh: SignalId,
    pedal: SignalId,
    w_in: SignalId,
    w_out: SignalId,
    gear: SignalId,
    engine_torque: SignalId,
    gear_cmd: SignalId,
    /// Lock-up, sync speed, torque limit, shift phase.
    out: [SignalId; 4],
}

/// The runtime automatic TCU.
#[derive(Debug, Clone)]
pub struct AutomaticTcu {
    p: AutomaticTcuParams,
    period: f64,
    rule: Rule,
    ratios: Vec<f64>,
    /// Per gear: the elements it applies, bit `k` for element `k`.
    masks: Vec<u32>,
    elements: usize,
    gear: usize,
    shift: Option<Shift>,
    since_shift: f64,
    locked: bool,
    /// Whether the kick-down switch is closed.
    kicked: bool,
    /// Whether the TCU has run: on its first step it takes the gear it finds engaged (a
    /// vehicle started rolling in gear).
    started: bool,
    cmds: Vec<f64>,
    ids: Option<Ids>,
    element_ids: Vec<SignalId>,
    /// The elements' torque measurements (empty where the gearbox publishes none).
    element_torque_ids: Vec<SignalId>,
    /// Their values, read each step.
    element_torques: Vec<f64>,
}

fn table(field: &str, xs: &[f64], ys: &[f64]) -> Result<Table1D, CoreError> {
    Table1D::new(field, xs.to_vec(), ys.to_vec(), Extrapolation::Clamp)
}

impl AutomaticTcuParams {
    /// Validates into a controller for a gearbox of `ratios` whose gears apply the elements of
    /// `shift_table` (of `elements` in all).
    pub fn build(
        &self,
        ratios: &[f64],
        shift_table: &[Vec<usize>],
        elements: usize,
    ) -> Result<AutomaticTcu, CoreError> {
        let n = ratios.len();
        if n == 0 || shift_table.len() != n || shift_table.iter().flatten().any(|&k| k >= elements)
        {
            return Err(CoreError::param(
                "automatic_gearbox.shift_table",
                format!("{} gears for {n} ratios", shift_table.len()),
                format!("one row per gear, each naming elements below {elements}"),
            ));
        }
        if elements > MAX_ELEMENTS {
            return Err(CoreError::param(
                "automatic_gearbox.elements",
                elements,
                format!("at most {MAX_ELEMENTS} shift elements"),
            ));
        }
        let rule = match (&self.schedule, &self.polygons) {
            (Some(s), None) => {
                for (f, rows) in [
                    ("automatic_tcu.schedule.upshift_kmh", &s.upshift_kmh),
                    ("automatic_tcu.schedule.downshift_kmh", &s.downshift_kmh),
                ] {
                    if rows.len() + 1 != n {
                        return Err(CoreError::param(
                            f,
                            format!("{} rows", rows.len()),
                            format!("{} rows, one per gear pair of the {n}-speed gearbox", n - 1),
                        ));
                    }
                }
                let mut up = Vec::new();
                let mut down = Vec::new();
                for g in 0..n - 1 {
                    let u = table(
                        &format!("automatic_tcu.schedule.upshift_kmh[{g}]"),
                        &s.pedal_pct,
                        &s.upshift_kmh[g],
                    )?;
                    let d = table(
                        &format!("automatic_tcu.schedule.downshift_kmh[{g}]"),
                        &s.pedal_pct,
                        &s.downshift_kmh[g],
                    )?;
                    for (k, (&vu, &vd)) in s.upshift_kmh[g].iter().zip(&s.downshift_kmh[g]).enumerate() {
                        if vd >= vu {
                            return Err(CoreError::param(
                                format!("automatic_tcu.schedule.downshift_kmh[{g}][{k}]"),
                                vd,
                                format!(
                                    "below the upshift speed of the same gear pair and pedal ({vu} km/h), so shifts cannot hunt"
                                ),
                            ));
                        }
                    }
                    up.push(u);
                    down.push(d);
                }
                Rule::Schedule { up, down }
            }
            (None, Some(p)) => {
                let rpm = |v: &[f64]| v.iter().map(|x| x * RPM_TO_RADPS).collect::<Vec<_>>();
                let down = table(
                    "automatic_tcu.polygons.downshift_rpm",
                    &p.torque_nm,
                    &rpm(&p.downshift_rpm),
                )?;
                let up = table(
                    "automatic_tcu.polygons.upshift_rpm",
                    &p.torque_nm,
                    &rpm(&p.upshift_rpm),
                )?;
                for (k, (&d, &u)) in p.downshift_rpm.iter().zip(&p.upshift_rpm).enumerate() {
                    if d >= u {
                        return Err(CoreError::param(
                            format!("automatic_tcu.polygons.downshift_rpm[{k}]"),
                            d,
                            format!("below the upshift speed at the same torque ({u} rpm)"),
                        ));
                    }
                }
                Rule::Polygons { down, up }
            }
            _ => {
                return Err(CoreError::param(
                    "automatic_tcu",
                    if self.schedule.is_some() {
                        "both schedule and polygons"
                    } else {
                        "neither schedule nor polygons"
                    },
                    "one shift rule: [automatic_tcu.schedule] (speed × pedal) or [automatic_tcu.polygons] (VECTO shift polygons)",
                ))
            }
        };
        check_range(
            "automatic_tcu.kickdown_pedal_pct",
            self.kickdown_pedal_pct,
            0.0,
            100.0,
            true,
        )?;
        check_min(
            "automatic_tcu.kickdown_max_rpm",
            self.kickdown_max_rpm,
            0.0,
            false,
        )?;
        check_min(
            "automatic_tcu.min_time_between_shifts_s",
            self.min_time_between_shifts_s,
            0.0,
            true,
        )?;
        if self.start_gear == 0 || self.start_gear > n {
            return Err(CoreError::param(
                "automatic_tcu.start_gear",
                self.start_gear,
                format!("a gear from 1 to {n}"),
            ));
        }
        if self.lockup_min_gear == 0 || self.lockup_min_gear > n {
            return Err(CoreError::param(
                "automatic_tcu.lockup_min_gear",
                self.lockup_min_gear,
                format!("a gear from 1 to {n}"),
            ));
        }
        let below = self.unlock_speed_rpm < self.lockup_speed_rpm;
        if !below || self.unlock_speed_rpm < 0.0 {
            return Err(CoreError::param(
                "automatic_tcu.unlock_speed_rpm",
                self.unlock_speed_rpm,
                format!(
                    "a speed ≥ 0 below lockup_speed_rpm ({}), so the lock-up cannot hunt",
                    self.lockup_speed_rpm
                ),
            ));
        }
        if self.fill_pressure_pct > self.kiss_pressure_pct {
            return Err(CoreError::param(
                "automatic_tcu.fill_pressure_pct",
                self.fill_pressure_pct,
                format!(
                    "at most kiss_pressure_pct ({} %): a fill that presses the plates ties the gearset up against the off-going element",
                    self.kiss_pressure_pct
                ),
            ));
        }
        for (f, v) in [
            ("automatic_tcu.fill_pressure_pct", self.fill_pressure_pct),
            ("automatic_tcu.kiss_pressure_pct", self.kiss_pressure_pct),
            ("automatic_tcu.hold_pressure_pct", self.hold_pressure_pct),
            ("automatic_tcu.slip_pressure_pct", self.slip_pressure_pct),
            (
                "automatic_tcu.torque_reduction_pct",
                self.torque_reduction_pct,
            ),
        ] {
            check_range(f, v, 0.0, 100.0, true)?;
        }
        for (f, v) in [
            ("automatic_tcu.fill_time_s", self.fill_time_s),
            ("automatic_tcu.torque_phase_s", self.torque_phase_s),
            ("automatic_tcu.inertia_phase_s", self.inertia_phase_s),
        ] {
            check_min(f, v, 0.0, true)?;
        }
        check_min(
            "automatic_tcu.max_shift_time_s",
            self.max_shift_time_s,
            0.0,
            false,
        )?;
        let mut cmds = vec![0.0; elements];
        for &k in &shift_table[self.start_gear - 1] {
            cmds[k] = 100.0;
        }
        Ok(AutomaticTcu {
            p: self.clone(),
            period: crate::period("automatic_tcu.rate_hz", self.rate_hz)?,
            rule,
            ratios: ratios.to_vec(),
            masks: shift_table
                .iter()
                .map(|row| row.iter().fold(0, |m, &k| m | (1 << k)))
                .collect(),
            elements,
            gear: self.start_gear,
            shift: None,
            since_shift: f64::INFINITY,
            locked: false,
            kicked: false,
            started: false,
            cmds,
            ids: None,
            element_ids: Vec::new(),
            element_torque_ids: Vec::new(),
            element_torques: Vec::new(),
        })
    }
}

/// Where a ramp from `a` to `b` over `t_end` stands at `t`.
#[inline]
fn ramp(a: f64, b: f64, t: f64, t_end: f64) -> f64 {
    if t_end <= 0.0 || t >= t_end {
        b
    } else {
        a + (b - a) * t / t_end
    }
}

impl AutomaticTcu {
    /// The gear the rules ask for from gear `g` (one step up or down, or a kick-down);
    /// `kick` says whether the kick-down switch has just closed or is held.
    #[allow(clippy::too_many_arguments)]
    fn decide(
        &self,
        g: usize,
        v_kmh: f64,
        pedal: f64,
        w_in: f64,
        w_out: f64,
        torque: f64,
        kick: Kick,
    ) -> usize {
        // Near a stop the steady-state rule takes 1st before any kick-down.
        if !(v_kmh < 2.0 && g != 1) {
            let max = self.p.kickdown_max_rpm * RPM_TO_RADPS;
            match kick {
                Kick::Pressed if g > 1 => {
                    if let Some(h) = (1..g).find(|&h| w_out * self.ratios[h - 1] <= max) {
                        return h;
                    }
                }
                Kick::Held if w_in < max => return g,
                _ => {}
            }
        }
        self.steady_state_gear(g, v_kmh, pedal, w_in, w_out, torque, self.since_shift)
    }

    /// Whether the lock-up clutch is closed in gear `g` with the turbine at `w_in` rad/s,
    /// `shifting` or not, after `locked` (the hysteresis between the unlock and lock speeds).
    pub fn lockup(&self, g: usize, shifting: bool, locked: bool, w_in: f64) -> bool {
        let (lock, unlock) = (
            self.p.lockup_speed_rpm * RPM_TO_RADPS,
            self.p.unlock_speed_rpm * RPM_TO_RADPS,
        );
        let allowed = g >= self.p.lockup_min_gear && (!shifting || self.p.lockup_during_shifts);
        if !allowed || w_in < unlock {
            false
        } else {
            locked || w_in >= lock
        }
    }

    /// The gear a quasi-static model takes from `g` (what [`Self::decide`] asks without the
    /// kick-down switch, whose hold and release need the pedal's history): 1st near a stop,
    /// `g` within `min_time_between_shifts_s` of the last shift (`since_shift` s ago), else the
    /// shift rule.
    #[allow(clippy::too_many_arguments)]
    pub fn steady_state_gear(
        &self,
        g: usize,
        v_kmh: f64,
        pedal: f64,
        w_in: f64,
        w_out: f64,
        torque: f64,
        since_shift: f64,
    ) -> usize {
        if v_kmh < 2.0 && g != 1 {
            return 1;
        }
        if since_shift < self.p.min_time_between_shifts_s {
            return g;
        }
        self.rule_gear(g, v_kmh, pedal, w_in, w_out, torque)
    }

    /// The gear a vehicle starts in.
    pub fn start_gear(&self) -> usize {
        self.p.start_gear
    }

    /// The shift rule alone: one gear up or down from `g`, or `g`.
    fn rule_gear(
        &self,
        g: usize,
        v_kmh: f64,
        pedal: f64,
        w_in: f64,
        w_out: f64,
        torque: f64,
    ) -> usize {
        let n = self.ratios.len();
        match &self.rule {
            Rule::Schedule { up, down } => {
                if g < n && v_kmh >= up[g - 1].eval(pedal) {
                    return g + 1;
                }
                if g > 1 && v_kmh < down[g - 2].eval(pedal) {
                    return g - 1;
                }
            }
            Rule::Polygons { down, up } => {
                if g < n {
                    let w_next = w_out * self.ratios[g];
                    if w_next > 0.0 {
                        let t_next = torque * w_in / w_next;
                        if w_next > up.eval(t_next) {
                            return g + 1;
                        }
                    }
                }
                if g > 1 && w_in < down.eval(torque) {
                    return g - 1;
                }
            }
        }
        g
    }

    /// The gear the rule settles in at a steady `v_kmh` and `pedal` %, with the gearbox
    /// output at `w_out` rad/s and the engine at `torque` N·m (the converter locked): what a
    /// steady-state scenario starts in.
    pub fn steady_gear(&self, v_kmh: f64, pedal: f64, w_out: f64, torque: f64) -> usize {
        let mut g = 1;
        for _ in 0..=self.ratios.len() {
            let next = self.rule_gear(g, v_kmh, pedal, w_out * self.ratios[g - 1], w_out, torque);
            if next <= g {
                break;
            }
            g = next;
        }
        g
    }

    /// Element bit masks of gear `g`.
    #[inline]
    fn mask(&self, g: usize) -> u32 {
        self.masks[g - 1]
    }

    fn set_gear_cmds(&mut self, g: usize) {
        let m = self.mask(g);
        for (k, c) in self.cmds.iter_mut().enumerate() {
            *c = if m & (1 << k) != 0 { 100.0 } else { 0.0 };
        }
    }

    /// One step of the shift under way; returns whether it finished.
    #[allow(clippy::too_many_arguments)]
    fn advance(
        &mut self,
        s: &mut Shift,
        h: f64,
        w_in: f64,
        w_out: f64,
        engaged: usize,
        torques: &[f64],
    ) -> bool {
        s.t += h;
        s.total += h;
        let p = &self.p;
        let (from, to) = (self.mask(s.from), self.mask(s.to));
        let (off, on) = (from & !to, to & !from);
        let set = |ks: u32, v: f64, cmds: &mut [f64]| {
            for (k, c) in cmds.iter_mut().enumerate() {
                if ks & (1 << k) != 0 {
                    *c = v;
                }
            }
        };
        set(from & to, 100.0, &mut self.cmds[..]);
        let done = |cmds: &mut [f64]| {
            for (k, c) in cmds.iter_mut().enumerate() {
                *c = if to & (1 << k) != 0 { 100.0 } else { 0.0 };
            }
        };
        if s.total >= p.max_shift_time_s {
            done(&mut self.cmds[..]);
            return true;
        }
        match s.phase {
            Phase::Fill => {
                set(off, 100.0, &mut self.cmds[..]);
                let v = if s.t < p.fill_time_s {
                    p.fill_pressure_pct
                } else {
                    p.kiss_pressure_pct
                };
                set(on, v, &mut self.cmds[..]);
                if s.t >= p.fill_time_s {
                    s.phase = if s.power_on_down {
                        Phase::Release
                    } else {
                        Phase::Torque
                    };
                    s.t = 0.0;
                }
            }
            Phase::Torque => {
                set(
                    on,
                    ramp(
                        p.kiss_pressure_pct,
                        p.hold_pressure_pct,
                        s.t,
                        p.torque_phase_s,
                    ),
                    &mut self.cmds,
                );
                // The off-going elements hold at full pressure while the on-coming takes the
                // torque over, and let go once the torque through them has fallen to zero
                // (released loaded they flare, held past zero they fight the on-coming: a
                // tie-up). Without torque feedback they ramp out over the phase.
                let off_torque: f64 = torques
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| off & (1 << k) != 0)
                    .map(|(_, t)| t)
                    .sum();
                if s.off_torque0 == 0.0 {
                    s.off_torque0 = off_torque;
                }
                let unloaded = !torques.is_empty()
                    && s.off_torque0 != 0.0
                    && off_torque * s.off_torque0.signum() <= 0.05 * s.off_torque0.abs();
                let off_cmd = if torques.is_empty() {
                    ramp(100.0, 0.0, s.t, p.torque_phase_s)
                } else if unloaded {
                    0.0
                } else {
                    100.0
                };
                set(off, off_cmd, &mut self.cmds[..]);
                if s.t >= p.torque_phase_s || unloaded {
                    set(off, 0.0, &mut self.cmds[..]);
                    s.phase = Phase::Inertia;
                    s.t = 0.0;
                }
            }
            Phase::Inertia => {
                set(off, 0.0, &mut self.cmds[..]);
                set(
                    on,
                    ramp(p.hold_pressure_pct, 100.0, s.t, p.inertia_phase_s),
                    &mut self.cmds,
                );
                if engaged == s.to && s.t > 0.0 {
                    done(&mut self.cmds[..]);
                    return true;
                }
            }
            Phase::Release => {
                set(on, p.kiss_pressure_pct, &mut self.cmds[..]);
                set(
                    off,
                    ramp(100.0, p.slip_pressure_pct, s.t, p.torque_phase_s),
                    &mut self.cmds,
                );
                let target = w_out * self.ratios[s.to - 1];
                if w_in >= 0.98 * target {
                    s.phase = Phase::Apply;
                    s.t = 0.0;
                }
            }
            Phase::Apply => {
                set(
                    on,
                    ramp(p.hold_pressure_pct, 100.0, s.t, 0.15),
                    &mut self.cmds[..],
                );
                set(off, 0.0, &mut self.cmds[..]);
                if engaged == s.to && s.t >= 0.05 {
                    done(&mut self.cmds[..]);
                    return true;
                }
            }
        }
        false
    }
}

impl Controller for AutomaticTcu {
    fn name(&self) -> &'static str {
        "tcu"
    }
    fn writes(&self) -> &'static [SignalDecl] {
        &WRITES[..FIXED_WRITES + self.elements]
    }
    fn connect(&mut self, r: &Registry) -> Result<(), CoreError> {
        let [speed_kmh, pedal, w_in, w_out, gear, engine_torque, gear_cmd, lockup, sync, limit, phase] =
            crate::ids(
                r,
                [
                    "Vehicle_Speed_kmh",
                    "Driver_AccelPedal_pct",
                    "Gearbox_InSpeed_radps",
                    "Gearbox_OutSpeed_radps",
                    "Gearbox_Gear_1",
                    "Engine_Torque_Nm",
                    "GearboxCmd_Gear_1",
                    "TcuCmd_Lockup_pct",
                    "TcuCmd_SyncSpeed_radps",
                    "TcuCmd_TorqueLimit_Nm",
                    "Tcu_ShiftPhase_1",
                ],
            )?;
        self.ids = Some(Ids {
            speed_kmh,
            pedal,
            w_in,
            w_out,
            gear,
            engine_torque,
            gear_cmd,
            out: [lockup, sync, limit, phase],
        });
        self.element_ids = WRITES[FIXED_WRITES..FIXED_WRITES + self.elements]
            .iter()
            .map(|(n, _)| r.lookup(n))
            .collect::<Result<_, _>>()?;
        self.element_torque_ids = (1..=self.elements)
            .map(|k| r.find(&format!("Gearbox_Element{k}Torque_Nm")))
            .collect::<Option<Vec<_>>>()
            .unwrap_or_default();
        self.element_torques = vec![0.0; self.element_torque_ids.len()];
        Ok(())
    }
    fn step(&mut self, bus: &mut Bus, _t: f64, h: f64) {
        let Some(id) = self.ids else { return };
        self.since_shift += h;
        let v_kmh = bus.get(id.speed_kmh);
        let pedal = bus.get(id.pedal);
        let (w_in, w_out) = (bus.get(id.w_in), bus.get(id.w_out));
        let n = self.ratios.len();
        let engaged = crate::gear_on_bus(bus.get(id.gear), n).unwrap_or(0);
        let torque = bus.get(id.engine_torque);
        if !self.started {
            self.started = true;
            if (1..=n).contains(&engaged) && engaged != self.gear {
                self.gear = engaged;
                self.set_gear_cmds(engaged);
            }
        }
        let mut limit = NO_LIMIT;
        let mut phase_code = 0.0;
        let was = self.kicked;
        self.kicked = if !self.p.kickdown {
            false
        } else if was {
            pedal >= self.p.kickdown_pedal_pct - 5.0
        } else {
            pedal >= self.p.kickdown_pedal_pct
        };
        let kick = match (was, self.kicked) {
            (false, true) => Kick::Pressed,
            (true, true) => Kick::Held,
            _ => Kick::Off,
        };
        if self.shift.is_none() {
            let want = if bus.is_overridden(id.gear_cmd) {
                crate::gear_on_bus(bus.get(id.gear_cmd), n)
                    .filter(|&g| g >= 1)
                    .unwrap_or(self.gear)
            } else {
                self.decide(self.gear, v_kmh, pedal, w_in, w_out, torque, kick)
            };
            if want != self.gear {
                let power_on_down = want < self.gear && pedal > 5.0 && torque > 0.0;
                self.shift = Some(Shift {
                    from: self.gear,
                    to: want,
                    phase: Phase::Fill,
                    t: 0.0,
                    total: 0.0,
                    power_on_down,
                    off_torque0: 0.0,
                    torque_limit: if want > self.gear && torque > 0.0 {
                        torque * (1.0 - self.p.torque_reduction_pct / 100.0)
                    } else {
                        NO_LIMIT
                    },
                });
                self.since_shift = 0.0;
            } else {
                self.set_gear_cmds(self.gear);
            }
        }
        for (t, &sid) in self
            .element_torques
            .iter_mut()
            .zip(&self.element_torque_ids)
        {
            *t = bus.get(sid);
        }
        if let Some(mut s) = self.shift {
            let torques = std::mem::take(&mut self.element_torques);
            let finished = self.advance(&mut s, h, w_in, w_out, engaged, &torques);
            self.element_torques = torques;
            if finished {
                self.gear = s.to;
                self.shift = None;
            } else {
                if s.phase == Phase::Inertia {
                    limit = s.torque_limit;
                }
                phase_code = s.phase.code();
                self.shift = Some(s);
            }
        }
        self.locked = self.lockup(self.gear, self.shift.is_some(), self.locked, w_in);
        let target = self.shift.map_or(self.gear, |s| s.to) as f64;
        bus.set(id.gear_cmd, target);
        let [lockup, sync, limit_id, phase] = id.out;
        bus.set(lockup, if self.locked { 100.0 } else { 0.0 });
        bus.set(sync, 0.0);
        bus.set(limit_id, limit);
        bus.set(phase, phase_code);
        for (&sid, &c) in self.element_ids.iter().zip(&self.cmds) {
            bus.set(sid, c);
        }
    }
    fn period_s(&self) -> f64 {
        self.period
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
