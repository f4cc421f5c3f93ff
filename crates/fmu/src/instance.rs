//! One FMU instance in safe Rust: the vehicle and cycle from the FMU's resources, parameter
//! values set before initialisation, override inputs, and the simulation sub-stepped at its
//! fixed model step inside each communication step. [`crate::api`] is the C face of this.
//!
//! # Life cycle (FMI 2.0 co-simulation)
//! instantiated → (set parameters, inputs) → initialisation mode → (parameters, inputs) →
//! exit initialisation: the vehicle is rebuilt with the parameters set (a value the vehicle
//! refuses is an error naming the parameters) → `do_step`s → terminated. `reset` goes back to
//! instantiated with the file's values.
//!
//! # Stepping
//! `do_step(t, Δt)` requires `t` to be the model time (to half a model step), applies the
//! override inputs (a signal whose `.on` is set is held at its value; one whose `.on` was
//! cleared goes back to its writer), then steps until the model time reaches `t + Δt` (to
//! half a model step: a communication step that is not a multiple of the model step ends on
//! the nearest model step). Past the cycle's end the target stays at the last point.

use std::path::Path;

use drivelab_core::signal::{Override, SignalId};
use drivelab_io::{cycle_csv, vehicle_file};
use drivelab_sim::simulation::Record;
use drivelab_sim::{DriveCycle, RunConfig, Simulation};

use crate::model::{self, Kind, Ty, Var, DEFAULT_STEP_S};

/// Where an instance is in its life cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    Instantiated,
    Initialization,
    Stepping,
    Terminated,
}

/// A value a variable holds apart from the bus.
#[derive(Debug, Clone, PartialEq)]
enum Held {
    None,
    Real(f64),
    Integer(i64),
    Boolean(bool),
}

/// A saved state (FMI `fmi2GetFMUstate`).
#[derive(Clone)]
pub struct Snapshot {
    sim: Simulation,
    held: Vec<Held>,
    phase: Phase,
}

/// One instance.
pub struct Instance {
    base: toml::Table,
    cycle: DriveCycle,
    pub vars: Vec<Var>,
    held: Vec<Held>,
    /// (index of `.on`, index of the value, signal) of each override input.
    overrides: Vec<(usize, usize, SignalId)>,
    sim: Simulation,
    phase: Phase,
    dirty: bool,
}

fn config(step_s: f64) -> RunConfig {
    RunConfig {
        step_s,
        record: Record::Signals(Vec::new()),
        record_hz: 1.0,
        ..RunConfig::default()
    }
}

fn initial_held(vars: &[Var]) -> Vec<Held> {
    vars.iter()
        .map(|v| match (&v.kind, v.ty, v.start.as_deref()) {
            (Kind::Output(_), ..) => Held::None,
            (_, Ty::Real, Some(s)) => Held::Real(s.parse().unwrap_or(0.0)),
            (_, Ty::Integer, Some(s)) => Held::Integer(s.parse().unwrap_or(0)),
            (_, Ty::Boolean, Some(s)) => Held::Boolean(s == "true"),
            _ => Held::None,
        })
        .collect()
}

impl Instance {
    /// From the FMU's `resources/` folder (`vehicle.toml`, `cycle.csv`).
    pub fn from_resources(dir: &Path) -> Result<Self, String> {
        let read = |f: &str| {
            let p = dir.join(f);
            std::fs::read_to_string(&p).map_err(|e| format!("{}: cannot read: {e}", p.display()))
        };
        Self::new(&read("vehicle.toml")?, &read("cycle.csv")?)
    }

    /// From a vehicle file's and a cycle file's text.
    pub fn new(vehicle_toml: &str, cycle_csv_text: &str) -> Result<Self, String> {
        let params =
            vehicle_file::parse_vehicle(vehicle_toml, "vehicle.toml").map_err(|e| e.to_string())?;
        let cycle = cycle_csv::parse_cycle(cycle_csv_text, "cycle", "cycle.csv")
            .map_err(|e| e.to_string())?;
        let base = toml::Table::try_from(&params).map_err(|e| e.to_string())?;
        let sim = Simulation::new(&params, cycle.clone(), &config(DEFAULT_STEP_S))
            .map_err(|e| e.to_string())?;
        let vars = model::variables(&base, &sim.vehicle.registry);
        let overrides = vars
            .iter()
            .enumerate()
            .filter_map(|(i, v)| match v.kind {
                Kind::InputOn(id) => vars
                    .iter()
                    .position(|w| w.kind == Kind::Input(id))
                    .map(|j| (i, j, id)),
                _ => None,
            })
            .collect();
        Ok(Self {
            held: initial_held(&vars),
            overrides,
            base,
            cycle,
            vars,
            sim,
            phase: Phase::Instantiated,
            dirty: false,
        })
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The simulation (read only).
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    fn var(&self, vr: u32, ty: Ty) -> Result<&Var, String> {
        match self.vars.get(vr as usize) {
            Some(v) if v.ty == ty => Ok(v),
            Some(v) => Err(format!(
                "value reference {vr} is {} ({:?}), not a {ty:?}",
                v.name, v.ty
            )),
            None => Err(format!(
                "value reference {vr}: no such variable ({} variables)",
                self.vars.len()
            )),
        }
    }

    fn settable(&self, vr: u32, ty: Ty) -> Result<(), String> {
        let v = self.var(vr, ty)?;
        match v.kind {
            Kind::Output(_) => Err(format!("{} is an output; it cannot be set", v.name)),
            Kind::Parameter(_) | Kind::Step if self.phase == Phase::Stepping => Err(format!(
                "{} is a fixed parameter; set it before initialisation ends",
                v.name
            )),
            _ if self.phase == Phase::Terminated => Err("the instance is terminated".into()),
            _ => Ok(()),
        }
    }

    pub fn set_real(&mut self, vr: u32, x: f64) -> Result<(), String> {
        self.settable(vr, Ty::Real)?;
        let v = &self.vars[vr as usize];
        if !x.is_finite() {
            return Err(format!("{} = {x}: expected a finite number", v.name));
        }
        if v.kind == Kind::Step && !(x > 0.0 && x <= 0.1) {
            return Err(format!("fmu.step_s = {x}: expected a step in (0, 0.1] s"));
        }
        if matches!(v.kind, Kind::Parameter(_) | Kind::Step) {
            self.dirty = true;
        }
        self.held[vr as usize] = Held::Real(x);
        Ok(())
    }

    pub fn set_integer(&mut self, vr: u32, x: i64) -> Result<(), String> {
        self.settable(vr, Ty::Integer)?;
        self.dirty = true;
        self.held[vr as usize] = Held::Integer(x);
        Ok(())
    }

    pub fn set_boolean(&mut self, vr: u32, x: bool) -> Result<(), String> {
        self.settable(vr, Ty::Boolean)?;
        if matches!(self.vars[vr as usize].kind, Kind::Parameter(_)) {
            self.dirty = true;
        }
        self.held[vr as usize] = Held::Boolean(x);
        Ok(())
    }

    pub fn get_real(&self, vr: u32) -> Result<f64, String> {
        let v = self.var(vr, Ty::Real)?;
        Ok(match (&v.kind, &self.held[vr as usize]) {
            (Kind::Output(id), _) => self.sim.vehicle.bus.get(*id),
            (_, Held::Real(x)) => *x,
            _ => f64::NAN,
        })
    }

    pub fn get_integer(&self, vr: u32) -> Result<i64, String> {
        self.var(vr, Ty::Integer)?;
        match self.held[vr as usize] {
            Held::Integer(i) => Ok(i),
            _ => Err("no integer value".into()),
        }
    }

    pub fn get_boolean(&self, vr: u32) -> Result<bool, String> {
        self.var(vr, Ty::Boolean)?;
        match self.held[vr as usize] {
            Held::Boolean(b) => Ok(b),
            _ => Err("no boolean value".into()),
        }
    }

    /// `fmi2SetupExperiment`: the FMU starts where its cycle starts, at 0 s.
    pub fn setup(&mut self, start_time: f64) -> Result<(), String> {
        if start_time.is_nan() || start_time.abs() > 1e-12 {
            return Err(format!(
                "start time {start_time} s: this FMU starts at 0 s, the start of its cycle"
            ));
        }
        Ok(())
    }

    pub fn enter_initialization(&mut self) -> Result<(), String> {
        if self.phase != Phase::Instantiated {
            return Err(format!("enter initialisation from {:?}", self.phase));
        }
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// Rebuilds the vehicle with the parameters set, if any changed.
    pub fn exit_initialization(&mut self) -> Result<(), String> {
        if self.phase != Phase::Initialization {
            return Err(format!("exit initialisation from {:?}", self.phase));
        }
        if self.dirty {
            self.rebuild()?;
        }
        self.phase = Phase::Stepping;
        Ok(())
    }

    fn rebuild(&mut self) -> Result<(), String> {
        let mut table = self.base.clone();
        let mut step = DEFAULT_STEP_S;
        let mut changed = Vec::new();
        for (v, h) in self.vars.iter().zip(&self.held) {
            match (&v.kind, h) {
                (Kind::Step, Held::Real(x)) => step = *x,
                (Kind::Parameter(path), h) => {
                    let value = match h {
                        Held::Real(x) => toml::Value::Float(*x),
                        Held::Integer(i) => toml::Value::Integer(*i),
                        Held::Boolean(b) => toml::Value::Boolean(*b),
                        Held::None => continue,
                    };
                    let mut t = &mut table;
                    for k in &path[..path.len() - 1] {
                        t = t
                            .get_mut(k)
                            .and_then(|x| x.as_table_mut())
                            .ok_or_else(|| format!("parameter {}: no table {k}", v.name))?;
                    }
                    let last = path.last().expect("a parameter has a key");
                    if t.get(last) != Some(&value) {
                        changed.push(format!("{} = {value}", v.name));
                        t.insert(last.clone(), value);
                    }
                }
                _ => {}
            }
        }
        let text = toml::to_string(&table).map_err(|e| e.to_string())?;
        let why = |e: String| {
            if changed.is_empty() {
                e
            } else {
                format!("with {}: {e}", changed.join(", "))
            }
        };
        let params =
            vehicle_file::parse_vehicle(&text, "FMU parameters").map_err(|e| why(e.to_string()))?;
        self.sim = Simulation::new(&params, self.cycle.clone(), &config(step))
            .map_err(|e| why(e.to_string()))?;
        self.dirty = false;
        Ok(())
    }

    fn apply_inputs(&mut self) {
        let bus = &mut self.sim.vehicle.bus;
        for &(on, value, id) in &self.overrides {
            match (&self.held[on], &self.held[value]) {
                (Held::Boolean(true), Held::Real(x)) => {
                    bus.set_override(id, Override::Constant(*x))
                }
                _ if bus.is_overridden(id) => bus.clear_override(id),
                _ => {}
            }
        }
    }

    /// One communication step from `t` to `t + dt`.
    pub fn do_step(&mut self, t: f64, dt: f64) -> Result<(), String> {
        if self.phase != Phase::Stepping {
            return Err(format!("do step in {:?}", self.phase));
        }
        let h = self.sim.step_s();
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(format!("communication step {dt} s: expected a step ≥ 0"));
        }
        if t.is_nan() || (t - self.sim.time()).abs() > 0.5 * h {
            return Err(format!(
                "communication point {t} s is not the model time {} s",
                self.sim.time()
            ));
        }
        let stop = self.sim.total_steps() as f64 * h;
        if t + dt > stop + 0.5 * h {
            return Err(format!(
                "communication step to {} s runs past the end of the cycle at {stop} s (the FMU's stop time)",
                t + dt
            ));
        }
        self.apply_inputs();
        let end = t + dt;
        while self.sim.time() < end - 0.5 * h {
            self.sim.step();
        }
        Ok(())
    }

    pub fn terminate(&mut self) {
        self.phase = Phase::Terminated;
    }

    /// Back to instantiated, with the vehicle file's values.
    pub fn reset(&mut self) -> Result<(), String> {
        for (h, init) in self.held.iter_mut().zip(initial_held(&self.vars)) {
            *h = init;
        }
        self.dirty = true;
        self.rebuild()?;
        self.phase = Phase::Instantiated;
        Ok(())
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            sim: self.sim.clone(),
            held: self.held.clone(),
            phase: self.phase,
        }
    }

    pub fn restore(&mut self, s: &Snapshot) {
        self.sim = s.sim.clone();
        self.held = s.held.clone();
        self.phase = s.phase;
    }
}
