//! A run: a vehicle driven through a time-based cycle or a distance-based mission at a fixed
//! step, recorded.
//!
//! Time advances as `t_k = t_0 + k·h` (an integer step count, never an accumulated sum), so
//! runs at the same step are reproducible to the bit and the end time is hit exactly.

use drivelab_core::signal::{Override, SignalId};
use drivelab_core::trace::Trace;
use drivelab_core::CoreError;

use crate::cycle::{Cursor, DriveCycle};
use crate::mission::{AccelLimits, Mission, MissionState};
use crate::recorder::Recorder;
use crate::shift_monitor::ShiftMonitor;
use crate::signals::{ALWAYS_RECORDED, DEFAULT_RECORDED, HYBRID_RECORDED};
use crate::vehicle::{Vehicle, VehicleParams};
use drivelab_core::trace::ShiftEvent;

/// What to record.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// The default set (`signals::DEFAULT_RECORDED`).
    Default,
    /// Every registered signal.
    All,
    /// These signals (plus those the analysis needs).
    Signals(Vec<String>),
    /// The default set and these signals (a scenario's own on top of what a run records by
    /// default).
    DefaultAnd(Vec<String>),
}

impl Record {
    /// This selection with `needed` added (a scenario adds the signals its reduction reads to
    /// what the user asked for, never replacing it).
    pub fn with(&self, needed: &[&str]) -> Record {
        let add = |list: &[String]| {
            let mut v = list.to_vec();
            for n in needed {
                if !v.iter().any(|x| x == n) {
                    v.push(n.to_string());
                }
            }
            v
        };
        match self {
            Record::All => Record::All,
            Record::Default => Record::DefaultAnd(add(&[])),
            Record::DefaultAnd(l) => Record::DefaultAnd(add(l)),
            Record::Signals(l) => Record::Signals(add(l)),
        }
    }
}

/// Settings of one run (`Copy`-cheap apart from the lists).
#[derive(Debug, Clone, PartialEq)]
pub struct RunConfig {
    /// Model step, s.
    pub step_s: f64,
    /// Recording rate, Hz.
    pub record_hz: f64,
    /// What to record.
    pub record: Record,
    /// Driver preview time for the target acceleration, s.
    pub preview_s: f64,
    /// Signal overrides by name.
    pub overrides: Vec<(String, Override)>,
    /// How the vehicle is assembled (the defaults; the others cross-check the fast paths).
    pub assembly: crate::vehicle::Assembly,
}

impl Default for RunConfig {
    fn default() -> Self {
        Self {
            step_s: 1e-3,
            record_hz: 10.0,
            record: Record::Default,
            preview_s: 1.0,
            overrides: Vec::new(),
            assembly: Default::default(),
        }
    }
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub trace: Trace,
    pub steps: u64,
    pub step_s: f64,
    pub duration_s: f64,
    /// The vehicle's energy meters (signals, roles, audit keys): what the audit sums.
    pub meters: Vec<drivelab_core::component::MeterSpec>,
    /// Every shift, watched at the model step.
    pub shifts: Vec<ShiftEvent>,
    /// How closely the vehicle followed its target speed, watched at the model step.
    pub following: Option<drivelab_core::trace::Following>,
}

/// What the vehicle is asked to follow (one per simulation: variant sizes do not matter).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Targets {
    /// A time-based cycle with its look-up cursors (now and the preview ahead).
    Time {
        cycle: DriveCycle,
        cursor: Cursor,
        ahead: Cursor,
    },
    /// A distance-based mission and its driving state.
    Distance(Box<MissionState>),
}

/// A saved state to continue from.
#[derive(Debug, Clone)]
pub struct Snapshot {
    vehicle: Vehicle,
    targets: Targets,
    step: u64,
    held: (u64, f64, f64),
    shifts: Option<ShiftMonitor>,
    follow: Option<crate::following::FollowMonitor>,
}

/// Period of a mission's reference update (the driver's view of the road), s.
pub const TARGET_PERIOD_S: f64 = 0.01;

/// A vehicle on a cycle.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub vehicle: Vehicle,
    targets: Targets,
    /// What is driven, for reports: name and reference distance (m).
    reference: (String, f64),
    start_time: f64,
    step: u64,
    total_steps: u64,
    h: f64,
    preview: f64,
    /// A mission's reference is updated every this many steps (the driver's 10 ms).
    target_every: u64,
    /// Step of the next reference update, and the reference speed and acceleration held
    /// until then.
    held: (u64, f64, f64),
    recorder: Recorder,
    /// Shift quality, watched at every model step.
    shifts: Option<ShiftMonitor>,
    follow: Option<crate::following::FollowMonitor>,
}

/// Shortest model step, s (1 µs: below it a run takes hours and rounding eats the physics).
pub const MIN_STEP_S: f64 = 1e-6;
/// Most steps of one run (a month of driving at 1 ms takes ~10 min at 5,000× real time).
pub const MAX_STEPS: u64 = 3_000_000_000;
/// Most memory the recording of one run may take, bytes.
pub const MAX_RECORD_BYTES: f64 = 4e9;

impl Simulation {
    /// Assembles a run on a time-based cycle; fails on invalid parameters, an unknown signal
    /// or a bad step.
    pub fn new(
        params: &VehicleParams,
        cycle: DriveCycle,
        cfg: &RunConfig,
    ) -> Result<Self, CoreError> {
        let steps = (cycle.duration() / cfg.step_s).round() as u64;
        let reference = (cycle.name.clone(), cycle.distance());
        let start = cycle.start_time();
        Self::assemble(
            params,
            Targets::Time {
                cycle,
                cursor: Cursor::default(),
                ahead: Cursor::default(),
            },
            reference,
            start,
            steps,
            cfg,
        )
    }

    /// Assembles a run on a distance-based mission, driven with the given acceleration limits.
    /// The run ends when the mission is done, or at a time limit (twice the nominal time plus
    /// five minutes) for a vehicle that cannot finish it.
    pub fn with_mission(
        params: &VehicleParams,
        mission: Mission,
        limits: AccelLimits,
        cfg: &RunConfig,
    ) -> Result<Self, CoreError> {
        let limit_s = 2.0 * mission.nominal_time() + 300.0;
        let steps = (limit_s / cfg.step_s).round() as u64;
        let reference = (mission.name.clone(), mission.length());
        Self::assemble(
            params,
            Targets::Distance(Box::new(MissionState::new(mission, limits))),
            reference,
            0.0,
            steps,
            cfg,
        )
    }

    fn assemble(
        params: &VehicleParams,
        targets: Targets,
        reference: (String, f64),
        start_time: f64,
        total_steps: u64,
        cfg: &RunConfig,
    ) -> Result<Self, CoreError> {
        if !(cfg.step_s.is_finite() && cfg.step_s >= MIN_STEP_S && cfg.step_s <= 0.1) {
            return Err(CoreError::param(
                "step",
                format!("{} ms", drivelab_models::params::shown(cfg.step_s * 1e3)),
                "a step in [0.001, 100] ms",
            ));
        }
        if total_steps > MAX_STEPS {
            return Err(CoreError::param(
                "run length",
                format!(
                    "{total_steps} steps ({:.3e} s at {} ms)",
                    total_steps as f64 * cfg.step_s,
                    cfg.step_s * 1e3
                ),
                format!(
                    "at most {MAX_STEPS:.0e} steps (about {:.0} days at 1 ms): a shorter cycle or duration, or a longer step",
                    MAX_STEPS as f64 * 1e-3 / 86_400.0
                ),
            ));
        }
        if !(cfg.record_hz.is_finite()
            && cfg.record_hz > 0.0
            && cfg.record_hz <= 1.0 / cfg.step_s + 1e-9)
        {
            return Err(CoreError::param(
                "record-hz",
                cfg.record_hz,
                format!(
                    "a rate in (0, {}] Hz (at most once per step)",
                    1.0 / cfg.step_s
                ),
            ));
        }
        if !(cfg.preview_s.is_finite() && cfg.preview_s > 0.0) {
            return Err(CoreError::param(
                "preview",
                cfg.preview_s,
                "a preview time > 0 s",
            ));
        }
        let mut vehicle = Vehicle::build_with(params, cfg.assembly)?;
        vehicle.set_step(cfg.step_s);
        for (name, o) in &cfg.overrides {
            let id = vehicle.registry.lookup(name)?;
            vehicle.bus.set_override(id, o.clone());
        }
        let reg = &vehicle.registry;
        let mut ids: Vec<SignalId> = Vec::new();
        let mut add = |id: SignalId| {
            if !ids.contains(&id) {
                ids.push(id);
            }
        };
        match &cfg.record {
            Record::All => (0..reg.len()).for_each(|i| add(SignalId(i as u16))),
            Record::Default | Record::DefaultAnd(_) => {
                for n in DEFAULT_RECORDED {
                    if let Some(id) = reg.find(n) {
                        add(id);
                    }
                }
            }
            Record::Signals(_) => {}
        }
        if let Record::Signals(list) | Record::DefaultAnd(list) = &cfg.record {
            for n in list {
                add(reg.lookup(n)?);
            }
        }
        for n in ALWAYS_RECORDED {
            add(reg.lookup(n)?);
        }
        for m in reg.meters() {
            add(reg.lookup(&m.signal)?);
        }
        if vehicle.is_hybrid() {
            for n in HYBRID_RECORDED {
                if let Some(id) = reg.find(n) {
                    add(id);
                }
            }
        }
        // The emission masses of an engine with maps: the summary's totals need them.
        for (_, n) in drivelab_core::emission::SPECIES {
            if let Some(id) = reg.find(n) {
                add(id);
            }
        }
        let every = ((1.0 / cfg.record_hz) / cfg.step_s).round().max(1.0) as u64;
        // Reserve for the expected length (a mission's limit is generous: reserve half of it).
        let expected = match targets {
            Targets::Time { .. } => total_steps / every + 2,
            Targets::Distance(_) => total_steps / every / 2 + 2,
        };
        let bytes = (expected as f64) * ((ids.len() + 1) * 8) as f64;
        if bytes > MAX_RECORD_BYTES {
            return Err(CoreError::param(
                "recording",
                format!(
                    "{} signals at {} Hz over {:.0} s = {:.1} GB",
                    ids.len(),
                    cfg.record_hz,
                    total_steps as f64 * cfg.step_s,
                    bytes / 1e9
                ),
                format!(
                    "at most {:.0} GB in memory: fewer signals (--record) or a lower rate (--record-hz)",
                    MAX_RECORD_BYTES / 1e9
                ),
            ));
        }
        let recorder = Recorder::new(reg, ids, every, expected as usize);
        let shifts = ShiftMonitor::connect(&vehicle.registry);
        let follow = crate::following::FollowMonitor::connect(
            &vehicle.registry,
            matches!(targets, Targets::Distance(_)),
        );
        let mut sim = Self {
            vehicle,
            targets,
            reference,
            start_time,
            step: 0,
            total_steps,
            h: cfg.step_s,
            preview: cfg.preview_s,
            target_every: ((TARGET_PERIOD_S / cfg.step_s).round() as u64).max(1),
            held: (0, 0.0, 0.0),
            recorder,
            shifts,
            follow,
        };
        sim.write_targets(sim.time());
        sim.recorder.sample(&sim.vehicle.bus, 0, sim.time(), true);
        Ok(sim)
    }

    /// Starts the run rolling at `v` m/s in gear `g` (0: neutral) instead of at rest. Only
    /// before the first step; the initial sample is taken again from the new state, so the
    /// energy audit starts from its kinetic energy.
    pub fn start_rolling(&mut self, g: usize, v: f64) -> Result<(), CoreError> {
        if self.step != 0 {
            return Err(CoreError::param(
                "start_rolling",
                self.step,
                "a simulation that has not stepped yet",
            ));
        }
        if !(v.is_finite() && v >= 0.0) || g > self.vehicle.gears() {
            return Err(CoreError::param(
                "initial state",
                format!("{v} m/s in gear {g}"),
                format!("a speed ≥ 0 and a gear from 0 to {}", self.vehicle.gears()),
            ));
        }
        self.vehicle.set_rolling(g, v);
        self.recorder.truncate_after(-1.0, 0);
        self.write_targets(self.time());
        self.recorder
            .sample(&self.vehicle.bus, 0, self.time(), true);
        Ok(())
    }

    /// Current simulation time, s.
    #[inline]
    pub fn time(&self) -> f64 {
        self.start_time + self.step as f64 * self.h
    }
    /// The model step, s.
    pub fn step_s(&self) -> f64 {
        self.h
    }
    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.step
    }
    /// Steps in the whole cycle.
    pub fn total_steps(&self) -> u64 {
        self.total_steps
    }
    /// Whether the run is over: the cycle's end, or a mission done (or out of time).
    pub fn finished(&self) -> bool {
        self.step >= self.total_steps || matches!(&self.targets, Targets::Distance(m) if m.done())
    }
    /// Name and reference distance (m) of what is driven.
    pub fn reference(&self) -> (&str, f64) {
        (&self.reference.0, self.reference.1)
    }
    /// For a mission: whether it was completed, and the stops served.
    pub fn mission_progress(&self) -> Option<(bool, usize)> {
        match &self.targets {
            Targets::Distance(m) => Some((m.done(), m.stops_served())),
            Targets::Time { .. } => None,
        }
    }

    #[inline]
    fn write_targets(&mut self, t: f64) {
        let sids = *self.vehicle.scenario_ids();
        // Between updates of a mission's reference the held values are already on the bus;
        // they are written again only where an override may change what readers see.
        let mut fresh = true;
        let (v, a, grade) = match &mut self.targets {
            Targets::Time {
                cycle,
                cursor,
                ahead,
            } => {
                let (v, grade) = cursor.at(cycle, t);
                let v_ahead = ahead.speed_at(cycle, t + self.preview);
                (v, (v_ahead - v) / self.preview, grade)
            }
            Targets::Distance(m) => {
                let (s, speed) = (
                    self.vehicle.bus.get(self.vehicle.distance_id()),
                    self.vehicle.bus.get(self.vehicle.speed_id()),
                );
                if self.step >= self.held.0 {
                    let (v, a, g) = m.step(s, speed, self.h * self.target_every as f64);
                    self.held = (self.step + self.target_every, v, a);
                    (v, a, g)
                } else {
                    fresh = false;
                    (self.held.1, self.held.2, m.grade(s))
                }
            }
        };
        let bus = &mut self.vehicle.bus;
        bus.set_time(t);
        if fresh || bus.has_overrides() {
            bus.set(sids.target_speed, v);
            bus.set(sids.target_speed_kmh, v * 3.6);
            bus.set(sids.target_accel, a);
        }
        bus.set(sids.grade, grade);
        bus.set(sids.time, t);
    }

    /// One fixed step (the documented step order; see `vehicle`).
    #[inline]
    pub fn step(&mut self) {
        self.step_and_check();
    }

    /// One step; returns whether the run has finished with it.
    #[inline]
    fn step_and_check(&mut self) -> bool {
        let t = self.time();
        self.write_targets(t);
        self.vehicle.control(t, self.h);
        // The plant reads the grade from the bus, so an override of Road_Grade_pct acts.
        self.vehicle.plant_step(self.h);
        self.step += 1;
        let end = self.finished();
        let t1 = self.time();
        self.vehicle.bus.set_time(t1);
        self.recorder.sample(&self.vehicle.bus, self.step, t1, end);
        if let Some(m) = &mut self.shifts {
            m.sample(&self.vehicle.bus, t1, self.h);
        }
        if let Some(m) = &mut self.follow {
            m.sample(&self.vehicle.bus, t1);
        }
        end
    }

    /// Runs `n` steps (or to the end of the run).
    pub fn advance(&mut self, n: u64) {
        let stop = self.step.saturating_add(n).min(self.total_steps);
        if self.finished() {
            return;
        }
        while self.step < stop {
            if self.step_and_check() {
                break;
            }
        }
    }

    /// Runs to the end of the cycle, calling `progress(fraction)` every `chunk` steps.
    pub fn run_with_progress(mut self, chunk: u64, mut progress: impl FnMut(f64)) -> RunResult {
        while !self.finished() {
            self.advance(chunk.max(1));
            progress(self.step as f64 / self.total_steps.max(1) as f64);
        }
        self.into_result()
    }

    /// Runs to the end of the cycle.
    pub fn run(self) -> RunResult {
        self.run_with_progress(u64::MAX, |_| {})
    }

    /// The trace recorded so far.
    pub fn trace(&self) -> &Trace {
        self.recorder.trace()
    }

    /// Ends the run and hands back the recording.
    pub fn into_result(self) -> RunResult {
        RunResult {
            shifts: self.shifts.map(ShiftMonitor::finish).unwrap_or_default(),
            following: self.follow.as_ref().map(|m| m.finish()),
            meters: self.vehicle.registry.meters().to_vec(),
            steps: self.step,
            step_s: self.h,
            duration_s: self.step as f64 * self.h,
            trace: self.recorder.into_trace(),
        }
    }

    /// Saves the complete dynamic state.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            vehicle: self.vehicle.clone(),
            targets: self.targets.clone(),
            step: self.step,
            held: self.held,
            shifts: self.shifts.clone(),
            follow: self.follow.clone(),
        }
    }

    /// Returns to a saved state; samples recorded after it are dropped.
    pub fn restore(&mut self, s: &Snapshot) {
        self.vehicle = s.vehicle.clone();
        self.targets = s.targets.clone();
        self.step = s.step;
        self.held = s.held;
        self.shifts = s.shifts.clone();
        self.follow = s.follow.clone();
        let t = self.time();
        self.recorder.truncate_after(t, s.step);
    }
}
