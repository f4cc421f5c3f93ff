//! The real-time runner: the simulation stepped at its model step against the wall clock
//! ([`crate::pacer`]), an optional controller link exchanging at its own rate before each step,
//! a live status callback four times a second, and a clean stop — at the end of the cycle, after
//! a duration, or when `stop` is raised (Ctrl-C) — that keeps everything recorded so far.

use std::sync::atomic::{AtomicBool, Ordering};

use drivelab_sim::{RunResult, Simulation};

use crate::link::{Channel, Link, LinkStats};
use crate::pacer::{Pacer, PacingStats};

/// What the live view shows.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Status {
    pub time_s: f64,
    pub speed_kmh: f64,
    pub target_kmh: f64,
    pub engine_rpm: f64,
    pub gear: f64,
    pub fuel_gps: f64,
    pub overruns: u64,
    pub frames_received: u64,
    pub timeouts: u64,
}

/// A finished real-time run.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub result: RunResult,
    pub pacing: PacingStats,
    pub link: Option<LinkStats>,
    /// Stopped by `stop` (Ctrl-C) before the end.
    pub interrupted: bool,
}

/// Runs `sim` in real time for at most `duration_s` (to the end of its cycle without one).
pub fn run<C: Channel>(
    mut sim: Simulation,
    mut link: Option<Link<C>>,
    duration_s: Option<f64>,
    stop: &AtomicBool,
    mut live: impl FnMut(&Status),
) -> Outcome {
    let h = sim.step_s();
    let end = duration_s.map(|d| sim.time() + d);
    let reg = &sim.vehicle.registry;
    let ids = [
        "Vehicle_Speed_kmh",
        "Cycle_TargetSpeed_kmh",
        "Engine_Speed_rpm",
        "Gearbox_Gear_1",
        "Engine_FuelRate_gps",
    ]
    .map(|n| reg.find(n));
    let every = ((0.25 / h).round() as u64).max(1);
    let mut pacer = Pacer::new(h);
    let mut interrupted = false;
    loop {
        if sim.finished() || end.is_some_and(|e| sim.time() >= e - 0.5 * h) {
            break;
        }
        if stop.load(Ordering::Relaxed) {
            interrupted = true;
            break;
        }
        pacer.wait();
        if let Some(l) = &mut link {
            l.step(sim.time(), h, &mut sim.vehicle.bus);
        }
        sim.step();
        if sim.steps().is_multiple_of(every) {
            let bus = &sim.vehicle.bus;
            let get = |i: usize| ids[i].map_or(0.0, |id| bus.get(id));
            let (rx, to) = link
                .as_ref()
                .map_or((0, 0), |l| (l.stats.frames_received, l.stats.timeouts));
            live(&Status {
                time_s: sim.time(),
                speed_kmh: get(0),
                target_kmh: get(1),
                engine_rpm: get(2),
                gear: get(3),
                fuel_gps: get(4),
                overruns: pacer.stats().overruns,
                frames_received: rx,
                timeouts: to,
            });
        }
    }
    Outcome {
        pacing: pacer.stats(),
        link: link.map(|l| l.stats),
        interrupted,
        result: sim.into_result(),
    }
}
