//! The controller interface: bus in, bus out.
//!
//! A controller (driver, ECU, TCU, hybrid strategy, an external process behind a link) reads
//! measurements and other controllers' commands from the bus and writes its own commands.
//! Controllers run at the start of each step, in a fixed order, and see the measurements the
//! plant published at the end of the previous step (the documented one-step lag).
//!
//! Controllers run at their own rate ([`Controller::period_s`]): the assembler calls one every
//! `round(period / h)` model steps (at least every step) and passes it that interval, as a
//! real ECU task or a controller link at 100 Hz would see the plant.
//!
//! Each controller declares the signals it writes ([`Controller::writes`]); the assembler
//! registers them with the controller as their one writer, then calls
//! [`Controller::connect`] so the controller can resolve every name it uses to a
//! [`SignalId`] once. The per-step path uses ids only.

use crate::signal::{Bus, Registry};
use crate::CoreError;

/// A signal a controller writes: name and one line of help.
pub type SignalDecl = (&'static str, &'static str);

/// A controller on the bus.
pub trait Controller: Send {
    /// Its name, recorded as the writer of its signals.
    fn name(&self) -> &'static str;
    /// The signals it writes.
    fn writes(&self) -> &'static [SignalDecl];
    /// Resolves the names it reads and writes; called once after every signal is registered.
    fn connect(&mut self, registry: &Registry) -> Result<(), CoreError>;
    /// Its control period, s (0: every model step).
    fn period_s(&self) -> f64 {
        0.0
    }
    /// One control step of `h` seconds (its own period) at time `t`.
    fn step(&mut self, bus: &mut Bus, t: f64, h: f64);
    /// A boxed copy (snapshots).
    fn clone_box(&self) -> Box<dyn Controller>;
}

impl Clone for Box<dyn Controller> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}
