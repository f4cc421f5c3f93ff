//! # drivelab-controls
//!
//! The controllers of a conventional vehicle, each a [`drivelab_core::controller::Controller`]:
//! the [`driver`] (speed tracking with the pedals, launch with the clutch), the engine
//! [`ecu`] (pedal map, idle governor, speed synchronisation, brakes) and the AMT shift
//! controller [`tcu`] or, with a torque converter and an automatic gearbox, the
//! [`automatic_tcu`] (shift schedule, power shifts, lock-up); for hybrids the [`hcu`] (start/stop, torque split, regenerative
//! braking) runs after them and has the last word on what the plant obeys.
//!
//! **Key design decision:** controllers touch the plant only through the bus. Any of them can
//! be replaced by a user's strategy or an external controller without the models noticing, and
//! any command they write can be overridden by name.

pub mod automatic_tcu;
pub mod driver;
pub mod ecu;
pub mod hcu;
pub mod tcu;

use drivelab_core::signal::{Registry, SignalId};
use drivelab_core::CoreError;

/// A gear as a controller reads it off the bus (a measurement, or a command that an override
/// or an external controller may have written): the nearest gear `0..=n` (0: neutral), or
/// `None` when the value is no gear of this gearbox (NaN, negative, above `n`) — the reader
/// then holds what it did, as a controller holds on an implausible sensor.
pub fn gear_on_bus(value: f64, n: usize) -> Option<usize> {
    let g = value.round();
    (value.is_finite() && g >= 0.0 && g <= n as f64).then_some(g as usize)
}

/// Default controller rate, Hz.
pub(crate) fn default_rate_hz() -> f64 {
    100.0
}

/// Validates a controller rate and returns its period, s.
pub(crate) fn period(field: &str, rate_hz: f64) -> Result<f64, CoreError> {
    drivelab_models::params::check_range(field, rate_hz, 0.0, 1.0e5, true).map(|r| 1.0 / r)
}

/// Resolves a list of names to ids (set-up time only).
pub(crate) fn ids<const N: usize>(
    registry: &Registry,
    names: [&str; N],
) -> Result<[SignalId; N], CoreError> {
    let mut out = [SignalId(0); N];
    for (o, n) in out.iter_mut().zip(names) {
        *o = registry.lookup(n)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::gear_on_bus;

    /// Every value that is no gear of a 6-speed box is refused, every gear is read back.
    #[test]
    fn only_gears_of_the_box_are_read_as_gears() {
        for g in 0..=6 {
            assert_eq!(gear_on_bus(g as f64, 6), Some(g));
            assert_eq!(gear_on_bus(g as f64 + 0.3, 6), Some(g));
        }
        for v in [
            6.5,
            7.0,
            99.0,
            1e300,
            -1.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert_eq!(gear_on_bus(v, 6), None, "{v}");
        }
    }
}
