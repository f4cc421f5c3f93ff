//! Shift quality: every gear change with its shock, its duration and the friction work done.
//!
//! # What a shift is
//! * **Automatic** (a `Tcu_ShiftPhase_1` signal): from the step the TCU leaves phase 0 (fill)
//!   to the step it returns there (the on-coming elements stuck).
//! * **Stepped** (AMT, manual): from the step the gear command leaves the engaged gear to the
//!   step the new gear is engaged with the clutch locked again (or, below `STOPPING_KMH`,
//!   engaged: the clutch then stays open for the stop).
//!
//! A change from or to neutral (a launch, a stop) is not a shift. A shift still open after
//! `MAX_SHIFT_S` is closed there (a vehicle that stopped mid-shift).
//!
//! # Figures per shift (seed 001 §3: "shift impact")
//! * **peak jerk** `max |da/dt|`, m/s³, over the shift and the `SETTLE_S` after it (where the
//!   driveline rings). The acceleration is low-passed first-order with `τ = JERK_TAU_S` and
//!   the jerk is the filter's derivative, `j = (a − a_f)/τ` — the band a passenger feels as a
//!   shift shock (below `1/(2πτ) ≈ 3.2 Hz`), and a figure that does not depend on the model
//!   step or the recording rate (it is taken at every model step, not from the trace);
//! * **acceleration drop**: acceleration in the step before the start minus the lowest during
//!   the window,
//!   m/s² (> 0: the torque dipped — the interruption an AMT has and a power shift avoids);
//! * **duration**, s; engine speed and vehicle speed at the start;
//! * **friction energy**: the work the shift elements (or the dry clutch) turned into heat
//!   during the shift, J — the increase of `Gearbox_ShiftLoss_J` (or `Clutch_Loss_J`).
//!
//! The monitor runs inside the simulation loop: a few loads and compares per step, a push per
//! shift.

use drivelab_core::signal::{Bus, Registry, SignalId};
use drivelab_core::trace::ShiftEvent;

/// Time constant of the acceleration filter the jerk is taken from, s.
pub const JERK_TAU_S: f64 = 0.05;
/// Time after a shift that still counts for its jerk and acceleration drop, s.
pub const SETTLE_S: f64 = 0.5;
/// Longest shift; one still open is closed here, s.
pub const MAX_SHIFT_S: f64 = 10.0;
/// Below this speed a stepped gearbox's open clutch is the driver coming to a stop, not a
/// shift still under way, km/h.
pub const STOPPING_KMH: f64 = 5.0;

#[derive(Debug, Clone, Copy)]
struct Ids {
    gear: SignalId,
    cmd: SignalId,
    accel: SignalId,
    engine_rpm: SignalId,
    speed_kmh: SignalId,
    /// Automatic: the TCU's shift phase.
    phase: Option<SignalId>,
    /// Stepped: the clutch state.
    clutch: Option<SignalId>,
    /// The friction meter of the shift (shift elements or clutch), J.
    friction: Option<SignalId>,
}

/// A shift being watched: its event so far, the acceleration at its start, the friction
/// meter at its start; `closed` once the shift ended (the settle window runs on).
#[derive(Debug, Clone, Copy)]
struct Open {
    ev: ShiftEvent,
    a0: f64,
    e0: f64,
    closed: bool,
}

/// Watches a run step by step and records its shifts.
#[derive(Debug, Clone)]
pub struct ShiftMonitor {
    ids: Ids,
    a_filtered: f64,
    /// The filter's step and weights `(h, 1/(1+k), k/(1+k))`.
    weights: (f64, f64, f64),
    /// The acceleration of the step before (a shift's drop is measured from it).
    a_before: f64,
    primed: bool,
    open: Option<Open>,
    shifts: Vec<ShiftEvent>,
    /// The last gear seen engaged (≥ 1; 0 before any).
    engaged: f64,
}

impl ShiftMonitor {
    /// A monitor for a vehicle with a gearbox (None without one).
    pub fn connect(r: &Registry) -> Option<Self> {
        let id = |n: &str| r.find(n);
        let ids = Ids {
            gear: id("Gearbox_Gear_1")?,
            cmd: id("GearboxCmd_Gear_1")?,
            accel: id("Vehicle_Accel_mps2")?,
            engine_rpm: id("Engine_Speed_rpm")?,
            speed_kmh: id("Vehicle_Speed_kmh")?,
            phase: id("Tcu_ShiftPhase_1"),
            clutch: id("Clutch_State_1"),
            friction: id("Gearbox_ShiftLoss_J").or_else(|| id("Clutch_Loss_J")),
        };
        Some(Self {
            ids,
            a_filtered: 0.0,
            weights: (f64::NAN, 0.0, 0.0),
            a_before: 0.0,
            primed: false,
            open: None,
            shifts: Vec::new(),
            engaged: 0.0,
        })
    }

    /// Looks at the bus after the step that ended at `t` (step `h`).
    #[inline]
    pub fn sample(&mut self, bus: &Bus, t: f64, h: f64) {
        let id = self.ids;
        let a = bus.get(id.accel);
        if !self.primed {
            self.a_filtered = a;
            self.a_before = a;
            self.primed = true;
        }
        // Implicit Euler of the first-order filter, a_f ← (a_f + k·a)/(1 + k), k = h/τ, with
        // the two weights formed once per step size (no division in the loop-carried chain).
        if self.weights.0 != h {
            let k = h / JERK_TAU_S;
            self.weights = (h, 1.0 / (1.0 + k), k / (1.0 + k));
        }
        self.a_filtered = self.a_filtered * self.weights.1 + a * self.weights.2;
        let jerk = (a - self.a_filtered) / JERK_TAU_S;
        let gear = bus.get(id.gear);
        let cmd = bus.get(id.cmd);
        let shifting = match (id.phase, id.clutch) {
            (Some(p), _) => bus.get(p) > 0.0,
            (None, Some(c)) => {
                cmd != gear || (bus.get(c) < 2.0 && bus.get(id.speed_kmh) >= STOPPING_KMH)
            }
            (None, None) => cmd != gear,
        };
        let friction = id.friction.map_or(0.0, |f| bus.get(f));
        if let Some(o) = &mut self.open {
            o.ev.peak_jerk_mps3 = o.ev.peak_jerk_mps3.max(jerk.abs());
            o.ev.accel_drop_mps2 = o.ev.accel_drop_mps2.max(o.a0 - a);
            if !o.closed {
                let too_long = t - o.ev.start_s >= MAX_SHIFT_S;
                if !shifting || too_long {
                    o.closed = true;
                    o.ev.end_s = t;
                    o.ev.duration_s = t - o.ev.start_s;
                    o.ev.friction_energy_j = friction - o.e0;
                }
            }
            let settled = o.closed && t >= o.ev.end_s + SETTLE_S;
            if settled || (o.closed && shifting) {
                self.close();
            }
        }
        let from = self.engaged;
        if gear >= 1.0 {
            self.engaged = gear.round();
        }
        if self.open.is_none() && shifting {
            let to = cmd.round();
            if from >= 1.0 && to >= 1.0 && from != to {
                self.open = Some(Open {
                    ev: ShiftEvent {
                        start_s: t,
                        end_s: t,
                        from_gear: from as u32,
                        to_gear: to as u32,
                        up: to > from,
                        duration_s: 0.0,
                        engine_rpm: bus.get(id.engine_rpm),
                        speed_kmh: bus.get(id.speed_kmh),
                        peak_jerk_mps3: jerk.abs(),
                        accel_drop_mps2: 0.0,
                        friction_energy_j: 0.0,
                    },
                    a0: self.a_before,
                    e0: friction,
                    closed: false,
                });
            }
        }
        self.a_before = a;
    }

    fn close(&mut self) {
        if let Some(o) = self.open.take() {
            if o.closed {
                self.shifts.push(o.ev);
            }
        }
    }

    /// The shifts recorded (one still under way at the end is left out).
    pub fn shifts(&self) -> &[ShiftEvent] {
        &self.shifts
    }

    /// Ends the watch: a closed shift whose settle window the run cut short counts.
    pub fn finish(mut self) -> Vec<ShiftEvent> {
        self.close();
        self.shifts
    }
}
