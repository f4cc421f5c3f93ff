//! # drivelab-fmu
//!
//! A drivelab vehicle as an FMI 2.0 or FMI 3.0 co-simulation FMU, so it drops into any FMI importer
//! (Simulink, Dymola, fmpy, a HIL rig's FMU host) — the same core `drivelab run` uses, not a
//! second model.
//!
//! * [`model`] — the variables: every bus signal an output, every controller command and the
//!   grade an override input pair, every vehicle-file number a fixed parameter;
//! * [`description`] — `modelDescription.xml` (FMI 2.0 or 3.0), units with their SI base
//!   units, the GUID;
//! * [`instance`] — one instance in safe Rust: life cycle, parameters, sub-stepping;
//! * [`component`] — the instance handle both C APIs hand out, its checks and its logger;
//! * [`api`] — the `fmi2…` C functions, [`api3`] the `fmi3…` ones (this crate's `cdylib` is
//!   the FMU's binary, one for both versions);
//! * [`package`] — the `.fmu` archive (`drivelab fmu`).
//!
//! **Key design decision:** the binary carries no vehicle. It reads the vehicle file and the
//! cycle from the FMU's `resources/` at instantiation, so one binary serves every export and
//! the exported vehicle is exactly the file `drivelab run` reads.

pub mod api;
pub mod api3;
pub mod component;
pub mod description;
pub mod instance;
pub mod model;
pub mod package;
