//! # drivelab-energy
//!
//! The **energy mode**: a backward, quasi-static solver at a configurable step (1 s by
//! default) over the same vehicle files and the same component models as the forward,
//! 1 ms model — for fleet and declaration studies that run thousands of vehicles over long
//! missions, where the peers (VECTO, FASTSim) are quasi-static tools too.
//!
//! * [`powertrain`] — one step, from the road back to the crankshaft: tractive force,
//!   axle and gear losses (efficiencies or loss maps), retarder, clutch, auxiliaries,
//!   inertias, engine limits and fuel; braking by engine drag, retarder and brakes; an energy
//!   balance that closes every step;
//! * [`run`] — the time loop over a cycle or a VECTO mission, gears by the shift
//!   controller's own rules, the vehicle at its limit where it cannot follow (it falls behind,
//!   and the report says where and by how much);
//! * [`automatic`] — a torque converter (its slip solved from its own curves, the lock-up by
//!   the automatic TCU's rule) and an automatic gearbox (its gears' ratios, efficiencies and
//!   inertias from its layout; the TCU's shift schedule or VECTO's shift polygons);
//! * [`hybrid`] — a parallel hybrid's machine (P2, P3 or P4), battery and the hybrid controller's rules (electric
//!   drive, the rule-based or ECMS split, regenerative braking);
//! * [`limits`] — gradeability per gear from the same steady-state model.
//!
//! A run returns the forward mode's [`drivelab_sim::RunResult`] with the forward mode's
//! signal and meter names, so `summary.json`, the energy audit, the reports and `compare`
//! read both modes alike.
//!
//! **Key design decision:** the energy mode is a second solver over the components, not a
//! second set of components: each model's physics (a loss map, the fuel map, CdA over speed)
//! is the one the forward mode steps, called with quasi-static speeds and torques. What it
//! does not model yet — a hybrid with an automatic transmission, a machine on a shaft other
//! than the gearbox input (P2), propeller shaft (P3) or wheels (P4) — it refuses by name.

pub mod automatic;
pub mod hybrid;
pub mod limits;
pub mod powertrain;
pub mod run;

pub use run::{run_cycle, run_mission, EnergyReport, EnergyRun, DEFAULT_STEP_S};
