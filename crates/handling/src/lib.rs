//! # drivelab-handling
//!
//! Vehicle dynamics beyond the straight line (seed 000 §5.1): a 14-DOF two-track car on
//! Magic Formula tyres (`drivelab_models::tyre`), its steering, suspension, aerodynamics and a
//! front-wheel drive through a compliant shaft and a differential; the standard steering
//! manoeuvres (ISO 7401 step steer, sine steer, FMVSS 126 sine with dwell, ISO 4138 steady
//! circle) with their metrics; and the linear single-track model as the closed-form reference.
//!
//! Modules: `car` (parameters, mass properties, static loads), `body` (equations of motion),
//! `manoeuvre` (steering profiles, speed controller), `run` (integration, trace, energy audit),
//! `metrics` (ISO/FMVSS metrics), `single_track` (the linear reference); seed 002's sport
//! motorcycle in `bike` (parameters) and `bike_dynamics` (five-DOF driveline, heave and pitch,
//! scenarios).
//!
//! Key decision: the longitudinal vehicles keep their lumped chassis (`drivelab-sim`); this
//! crate is the separate, heavier model for handling work, so neither slows the other.

pub mod bike;
pub mod bike_dynamics;
pub mod body;
pub mod car;
pub mod manoeuvre;
pub mod metrics;
pub mod run;
pub mod single_track;

/// Car presets: (name, description, file text).
pub const PRESETS: [(&str, &str, &str); 2] = [
    (
        "compact-car",
        "front-wheel-drive mid-size car (FASTSim's 2012 Ford Fusion chassis), 5-speed manual",
        include_str!("../../../data/cars/compact-car.toml"),
    ),
    (
        "compact-car-hybrid",
        "the same car hybridised as seed 000 §7: in-wheel motors at the rear, battery in the boot (+15 % mass, CG rearwards)",
        include_str!("../../../data/cars/compact-car-hybrid.toml"),
    ),
];

/// Motorcycle presets: (name, description, file text).
pub const BIKE_PRESETS: [(&str, &str, &str); 1] = [(
    "sport-bike",
    "1000 cc sport bike with rider (seed 002), six speeds, chain drive",
    include_str!("../../../data/cars/sport-bike.toml"),
)];

/// The text of a motorcycle preset.
pub fn bike_preset(name: &str) -> Option<&'static str> {
    BIKE_PRESETS.iter().find(|p| p.0 == name).map(|p| p.2)
}

/// The text of a car preset.
pub fn preset(name: &str) -> Option<&'static str> {
    PRESETS.iter().find(|p| p.0 == name).map(|p| p.2)
}
