//! The drivetrain as a graph: rotating bodies joined by couplings, solved once per fixed step.
//!
//! # Model
//! **Bodies** `0..n` are rigid rotating masses (a shaft and what turns with it; the vehicle's
//! translational mass is lumped into the wheel body as `m·r²`), each with inertia `J > 0`,
//! speed `ω`, an external torque `T` held over the step (engine, machine, road loads) and a
//! **ground friction** capacity `G ≥ 0` (brakes, rolling resistance, drags): it holds a body
//! at rest while the reaction stays within `G` and otherwise opposes the motion with `G`.
//!
//! **Couplings** join bodies:
//! * [`GearSpec`] — rigid gear, `ω_a = i·ω_b`; the torque `λ` it takes from `a` reaches `b`
//!   as `i·η·λ` when `λ ≥ 0` (power forwards) and `i·λ/η` otherwise, so its loss is `≥ 0`
//!   (seed 003 eqs 6.18–6.20); it may be disengaged (neutral) for a step;
//! * [`FrictionSpec`] — a friction element: a clutch between two bodies or a brake to the
//!   housing (ground), optionally through a ratio and a mesh efficiency (a power-shift gear's
//!   clutch). Stuck it is rigid while its torque stays within the static capacity; slipping it
//!   transmits the kinetic capacity against the slip `ω_a − i·ω_b`;
//! * [`PlanetarySpec`] — a simple planetary set: sun, ring and carrier tied by the Willis
//!   relation `ω_s + k·ω_r = (1+k)·ω_c` (`k = z_ring/z_sun`), torques `τ_s : τ_r : τ_c =
//!   1 : k·e : −(1+k·e)` with `e = η₀` or `1/η₀` by the direction of power flow in the
//!   carrier's frame (the stationary-carrier mesh efficiency `η₀`): its torques balance
//!   exactly and its loss `λ·(ω_s − ω_c)·(e − 1)` is never negative;
//! * [`SpringSpec`] — a compliant shaft, `T = k·(Δθ ∓ b/2) + c·Δω` outside a backlash gap of
//!   total width `b` (no torque inside it), with its twist `Δθ = θ_a − θ_b` as state
//!   (seed 001 eq. 3, seed 002 eq. 9's slack);
//! * [`FluidSpec`] — a fluid coupling whose two torques the owning component sets each step
//!   from both sides' speeds (the torque converter: pump and turbine torques differ, the
//!   stator's reaction goes to the housing).
//!
//! # Discretisation: exact at the velocity level
//! Every body obeys `J_k·(ω_k⁺ − ω_k)/h = ΣT` with torques held over the step. Rigid couplings
//! (engaged gears, stuck friction elements, pinned bodies, planetary sets) are constraints
//! `G·ω⁺ = 0` whose reactions `λ` are unknowns; a spring is evaluated at mid-step (the
//! implicit midpoint rule: `T = k·(Δθ + h/4·(Δω + Δω⁺) ∓ b/2) + c/2·(Δω + Δω⁺)`), which is
//! linear in `ω⁺`, unconditionally stable and conserves the spring's energy exactly. Each
//! torque's work is charged with the mid-step speed, so the kinetic-energy change equals the
//! sum of works **exactly** (to rounding): the energy audit closes by construction. Rigidly
//! joined bodies form islands solved together.
//!
//! # Friction at a fixed step (the lock that does not chatter)
//! Modes are found per step by a small active-set iteration (GUIDE §3.3): a slipping element
//! whose slip would cross zero within the step is tried stuck, and sticks if the torque it must
//! carry is within its kinetic capacity; a stuck element asked for more than its static
//! capacity slips in the direction of that torque. The same rule pins and unpins bodies to the
//! ground. A lock therefore happens in one step with zero residual slip at any step size.
//!
//! # Two solvers behind one API
//! A conventional vehicle's drivetrain is a chain of three bodies (engine | clutch | gearbox
//! input | gear × axle | wheels): [`crate::driveline::Driveline`] solves that chain with fixed
//! trip counts and no allocation, and stays the fast path for it. Every other topology goes to
//! the general graph solver ([`graph`]), which caches the factorised system of each structure
//! (which constraints are active and which way power flows through each mesh) and so costs a
//! few small matrix–vector products per step while nothing locks or unlocks. Tests cross-check
//! the two on random chains.

mod dense;
pub mod graph;

use crate::driveline::{Coupling, Driveline, FrictionState, StepInput, StepResult};
use crate::CoreError;

/// Index of a body.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct BodyId(pub usize);

/// A rigid gear between body `a` (input) and body `b` (output).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearSpec {
    pub a: BodyId,
    pub b: BodyId,
}

/// A friction element: a clutch from `a` to `b`, or a brake from `a` to the housing (`b`
/// `None`), through `ratio` (slip `ω_a − ratio·ω_b`) and a mesh `efficiency` (1 for a plain
/// clutch or brake).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionSpec {
    pub a: BodyId,
    pub b: Option<BodyId>,
    pub ratio: f64,
    pub efficiency: f64,
}

/// A simple planetary set: sun, ring and carrier bodies, `k = z_ring/z_sun > 1`, and the
/// stationary-carrier mesh efficiency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanetarySpec {
    pub sun: BodyId,
    pub ring: BodyId,
    pub carrier: BodyId,
    pub k: f64,
    pub efficiency: f64,
}

/// A compliant shaft from `a` to `b`: stiffness N·m/rad, damping N·m·s/rad, total backlash rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpringSpec {
    pub a: BodyId,
    pub b: BodyId,
    pub stiffness: f64,
    pub damping: f64,
    pub backlash: f64,
}

/// A fluid coupling between `a` (pump) and `b` (turbine); its torques are inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FluidSpec {
    pub a: BodyId,
    pub b: BodyId,
}

/// The bodies and couplings of a drivetrain.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Topology {
    /// Name and inertia (kg·m²) of each body.
    pub bodies: Vec<(String, f64)>,
    pub gears: Vec<GearSpec>,
    pub frictions: Vec<FrictionSpec>,
    pub planetaries: Vec<PlanetarySpec>,
    pub springs: Vec<SpringSpec>,
    pub fluids: Vec<FluidSpec>,
}

impl Topology {
    /// Adds a body; returns its id.
    pub fn body(&mut self, name: &str, inertia: f64) -> BodyId {
        self.bodies.push((name.to_string(), inertia));
        BodyId(self.bodies.len() - 1)
    }

    /// Checks the topology: positive finite inertias, couplings between existing and distinct
    /// bodies, valid ratios, efficiencies, stiffnesses; every body reached by some coupling or
    /// alone in the drivetrain (a free-floating body is refused, naming it).
    pub fn validate(&self) -> Result<(), CoreError> {
        let n = self.bodies.len();
        if n == 0 {
            return Err(CoreError::param(
                "drivetrain",
                "no bodies",
                "at least one body",
            ));
        }
        if n >= graph::BODY_SLOTS {
            return Err(CoreError::param(
                "drivetrain",
                format!("{n} bodies"),
                format!("at most {} bodies", graph::BODY_SLOTS - 1),
            ));
        }
        if self.frictions.len() > graph::FRICTION_SLOTS {
            return Err(CoreError::param(
                "drivetrain",
                format!("{} friction elements", self.frictions.len()),
                format!("at most {}", graph::FRICTION_SLOTS),
            ));
        }
        for (what, count, most) in [
            ("gears", self.gears.len(), graph::GEAR_SLOTS),
            (
                "planetary sets",
                self.planetaries.len(),
                graph::PLANET_SLOTS,
            ),
        ] {
            if count > most {
                return Err(CoreError::param(
                    "drivetrain",
                    format!("{count} {what}"),
                    format!("at most {most}"),
                ));
            }
        }
        for (name, j) in &self.bodies {
            if !(j.is_finite() && *j > 0.0) {
                return Err(CoreError::param(
                    format!("drivetrain shaft `{name}` inertia"),
                    j,
                    "an inertia > 0 kg·m² (what turns with the shaft)",
                ));
            }
        }
        let name = |b: BodyId| -> Result<&str, CoreError> {
            self.bodies
                .get(b.0)
                .map(|x| x.0.as_str())
                .ok_or_else(|| CoreError::param("drivetrain", b.0, format!("a body below {n}")))
        };
        let mut touched = vec![false; n];
        let mut touch = |b: BodyId| touched[b.0] = true;
        let distinct = |what: &str, ids: &[BodyId]| -> Result<(), CoreError> {
            for (i, a) in ids.iter().enumerate() {
                name(*a)?;
                if ids[i + 1..].contains(a) {
                    return Err(CoreError::param(
                        what.to_string(),
                        format!("shaft `{}` on two of its ports", name(*a)?),
                        "distinct shafts on each port",
                    ));
                }
            }
            Ok(())
        };
        let eff = |what: &str, e: f64| {
            if e.is_finite() && e > 0.0 && e <= 1.0 {
                Ok(())
            } else {
                Err(CoreError::param(
                    what.to_string(),
                    e,
                    "an efficiency in (0, 1]",
                ))
            }
        };
        for g in &self.gears {
            distinct("gear", &[g.a, g.b])?;
            touch(g.a);
            touch(g.b);
        }
        for f in &self.frictions {
            match f.b {
                Some(b) => distinct("friction element", &[f.a, b])?,
                None => distinct("brake", &[f.a])?,
            }
            if !(f.ratio.is_finite() && f.ratio != 0.0) {
                return Err(CoreError::param(
                    "friction element ratio",
                    f.ratio,
                    "a finite, non-zero ratio",
                ));
            }
            eff("friction element efficiency", f.efficiency)?;
            touch(f.a);
            if let Some(b) = f.b {
                touch(b);
            }
        }
        for p in &self.planetaries {
            distinct("planetary set", &[p.sun, p.ring, p.carrier])?;
            if !(p.k.is_finite() && p.k > 1.0) {
                return Err(CoreError::param(
                    "planetary set ring/sun teeth ratio",
                    p.k,
                    "a ratio > 1 (the ring has more teeth than the sun)",
                ));
            }
            eff("planetary set efficiency", p.efficiency)?;
            touch(p.sun);
            touch(p.ring);
            touch(p.carrier);
        }
        for s in &self.springs {
            distinct("compliant shaft", &[s.a, s.b])?;
            for (what, v) in [
                ("compliant shaft stiffness", s.stiffness),
                ("compliant shaft damping", s.damping),
                ("compliant shaft backlash", s.backlash),
            ] {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(CoreError::param(what, v, "a finite value ≥ 0"));
                }
            }
            if s.stiffness <= 0.0 {
                return Err(CoreError::param(
                    "compliant shaft stiffness",
                    s.stiffness,
                    "a stiffness > 0 N·m/rad",
                ));
            }
            touch(s.a);
            touch(s.b);
        }
        for f in &self.fluids {
            distinct("fluid coupling", &[f.a, f.b])?;
            touch(f.a);
            touch(f.b);
        }
        if n > 1 {
            if let Some(k) = touched.iter().position(|t| !t) {
                return Err(CoreError::param(
                    format!("drivetrain shaft `{}`", self.bodies[k].0),
                    "connected to nothing",
                    "every shaft joined to another by a gear, clutch, planetary set, shaft or coupling (a free-floating body)",
                ));
            }
        }
        Ok(())
    }

    /// Whether this is the three-body chain the fast solver takes: a clutch from body 0 to
    /// body 1 and a gear from body 1 to body 2, nothing else.
    fn is_chain3(&self) -> bool {
        self.bodies.len() == 3
            && self.gears.len() == 1
            && self.gears[0]
                == GearSpec {
                    a: BodyId(1),
                    b: BodyId(2),
                }
            && self.frictions.len() == 1
            && self.frictions[0].a == BodyId(0)
            && self.frictions[0].b == Some(BodyId(1))
            && self.frictions[0].ratio == 1.0
            && self.frictions[0].efficiency == 1.0
            && self.planetaries.is_empty()
            && self.springs.is_empty()
            && self.fluids.is_empty()
    }
}

/// Per-step input of a gear.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GearInput {
    pub ratio: f64,
    pub efficiency: f64,
    /// Disengaged: transmits nothing (neutral).
    pub engaged: bool,
}

impl Default for GearInput {
    fn default() -> Self {
        Self {
            ratio: 1.0,
            efficiency: 1.0,
            engaged: false,
        }
    }
}

/// Per-step inputs (held over the step).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Inputs {
    /// Smooth external torque on each body, N·m.
    pub torque: Vec<f64>,
    /// Ground friction capacity on each body, N·m (≥ 0).
    pub ground: Vec<f64>,
    pub gears: Vec<GearInput>,
    /// Kinetic and static capacity of each friction element, N·m (≥ 0; 0: open).
    pub frictions: Vec<(f64, f64)>,
    /// Torques of each fluid coupling on its pump and on its turbine body, N·m.
    pub fluids: Vec<(f64, f64)>,
}

/// What one step did: torques and energies (J) for the meters.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outputs {
    /// Work of each body's external torque, J.
    pub external_work: Vec<f64>,
    /// Ground friction torque on each body, N·m, and its work, J (≤ 0).
    pub ground_torque: Vec<f64>,
    pub ground_work: Vec<f64>,
    /// Each gear: torque taken from `a`, torque delivered to `b` (N·m), loss (J).
    pub gears: Vec<(f64, f64, f64)>,
    /// Each friction element: torque taken from `a` (N·m), loss (J).
    pub frictions: Vec<(f64, f64)>,
    /// Each planetary set: torques on sun, ring, carrier (N·m), loss (J).
    pub planetaries: Vec<([f64; 3], f64)>,
    /// Each compliant shaft: torque from `a` to `b` (N·m), work it took from the bodies (J)
    /// and what its damper dissipated of that (J, ≥ 0); the rest is stored in its twist.
    pub springs: Vec<(f64, f64, f64)>,
    /// Each fluid coupling: loss (J).
    pub fluids: Vec<f64>,
    /// Active-set iterations used (diagnostics).
    pub iterations: u32,
}

// One drivetrain per vehicle: the variants' sizes do not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Solver {
    Chain3 {
        line: Driveline<3>,
        res: StepResult<3>,
    },
    Graph(Box<graph::GraphSolver>),
}

/// An assembled drivetrain: topology, state, this step's inputs and last step's outputs.
#[derive(Debug, Clone)]
pub struct Drivetrain {
    topology: Topology,
    solver: Solver,
    /// Every body's speed (a mirror of the solver's, read without a dispatch).
    speed: Vec<f64>,
    /// This step's inputs (write before [`Drivetrain::step`]).
    pub inputs: Inputs,
    outputs: Outputs,
}

impl Drivetrain {
    /// A drivetrain at rest; the topology is validated. The three-body chain gets the chain
    /// solver unless `general` is set.
    pub fn new(topology: Topology, general: bool) -> Result<Self, CoreError> {
        topology.validate()?;
        let n = topology.bodies.len();
        let inputs = Inputs {
            torque: vec![0.0; n],
            ground: vec![0.0; n],
            gears: vec![GearInput::default(); topology.gears.len()],
            frictions: vec![(0.0, 0.0); topology.frictions.len()],
            fluids: vec![(0.0, 0.0); topology.fluids.len()],
        };
        let outputs = Outputs {
            external_work: vec![0.0; n],
            ground_torque: vec![0.0; n],
            ground_work: vec![0.0; n],
            gears: vec![(0.0, 0.0, 0.0); topology.gears.len()],
            frictions: vec![(0.0, 0.0); topology.frictions.len()],
            planetaries: vec![([0.0; 3], 0.0); topology.planetaries.len()],
            springs: vec![(0.0, 0.0, 0.0); topology.springs.len()],
            fluids: vec![0.0; topology.fluids.len()],
            iterations: 0,
        };
        let solver = if topology.is_chain3() && !general {
            let j = [
                topology.bodies[0].1,
                topology.bodies[1].1,
                topology.bodies[2].1,
            ];
            Solver::Chain3 {
                line: Driveline::new(j),
                res: StepResult::default(),
            }
        } else {
            Solver::Graph(Box::new(graph::GraphSolver::new(&topology)))
        };
        Ok(Self {
            speed: vec![0.0; topology.bodies.len()],
            topology,
            solver,
            inputs,
            outputs,
        })
    }

    pub fn topology(&self) -> &Topology {
        &self.topology
    }
    /// Number of bodies.
    pub fn len(&self) -> usize {
        self.topology.bodies.len()
    }
    /// Never: a drivetrain has at least one body.
    pub fn is_empty(&self) -> bool {
        false
    }
    /// Whether the chain fast path solves this drivetrain.
    pub fn is_chain(&self) -> bool {
        matches!(self.solver, Solver::Chain3 { .. })
    }
    /// The last step's outputs of the couplings the chain solver does not have, and of every
    /// coupling in the general solver (the chain's gear, clutch, ground and external works
    /// are read through the accessors below).
    #[inline]
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }
    /// Ground friction torque on body `b` (N·m) and its work (J) over the last step.
    #[inline]
    pub fn ground_out(&self, b: usize) -> (f64, f64) {
        match &self.solver {
            Solver::Chain3 { res, .. } => (res.ground_torque[b], res.ground_work[b]),
            Solver::Graph(_) => (self.outputs.ground_torque[b], self.outputs.ground_work[b]),
        }
    }
    /// Work of body `b`'s external torque over the last step, J.
    #[inline]
    pub fn external_work(&self, b: usize) -> f64 {
        match &self.solver {
            Solver::Chain3 { res, .. } => res.external_work[b],
            Solver::Graph(_) => self.outputs.external_work[b],
        }
    }
    /// Gear `g`'s torque in, torque out (N·m) and loss (J) over the last step.
    #[inline]
    pub fn gear_out(&self, g: usize) -> (f64, f64, f64) {
        match &self.solver {
            Solver::Chain3 { res, .. } => (
                res.coupling_in[1],
                res.coupling_out[1],
                res.coupling_loss[1],
            ),
            Solver::Graph(_) => self.outputs.gears[g],
        }
    }
    /// Friction element `f`'s torque (N·m) and loss (J) over the last step.
    #[inline]
    pub fn friction_out(&self, f: usize) -> (f64, f64) {
        match &self.solver {
            Solver::Chain3 { res, .. } => (res.coupling_in[0], res.coupling_loss[0]),
            Solver::Graph(_) => self.outputs.frictions[f],
        }
    }
    /// ΔKE the last step should have produced: every work minus every loss (a check).
    pub fn step_balance(&self) -> f64 {
        let n = self.len();
        let o = &self.outputs;
        (0..n)
            .map(|b| self.external_work(b) + self.ground_out(b).1)
            .sum::<f64>()
            - (0..self.topology.gears.len())
                .map(|g| self.gear_out(g).2)
                .sum::<f64>()
            - (0..self.topology.frictions.len())
                .map(|f| self.friction_out(f).1)
                .sum::<f64>()
            - o.planetaries.iter().map(|p| p.1).sum::<f64>()
            - o.springs.iter().map(|s| s.1).sum::<f64>()
            - o.fluids.iter().sum::<f64>()
    }

    /// Speed of a body, rad/s.
    #[inline]
    pub fn speed(&self, b: BodyId) -> f64 {
        self.speed[b.0]
    }
    /// Every body's speed, rad/s.
    #[inline]
    pub fn speeds(&self) -> &[f64] {
        &self.speed
    }
    /// Copies the solver's speeds into the mirror.
    #[inline]
    fn sync(&mut self) {
        match &self.solver {
            Solver::Chain3 { line, .. } => {
                for k in 0..3 {
                    self.speed[k] = line.speed(k);
                }
            }
            Solver::Graph(g) => {
                // Element-wise: for the few bodies a drivetrain has, a `memcpy` call costs
                // more than the copy.
                for (d, s) in self.speed.iter_mut().zip(&g.speed) {
                    *d = *s;
                }
            }
        }
    }
    /// Sets a body's speed (initial conditions; events go through [`Drivetrain::engage`]).
    pub fn set_speed(&mut self, b: BodyId, w: f64) {
        match &mut self.solver {
            Solver::Chain3 { line, .. } => line.set_speed(b.0, w),
            Solver::Graph(g) => g.speed[b.0] = w,
        }
        self.speed[b.0] = w;
    }
    /// Inertia of a body, kg·m².
    #[inline]
    pub fn inertia(&self, b: BodyId) -> f64 {
        match &self.solver {
            Solver::Chain3 { line, .. } => line.inertia(b.0),
            Solver::Graph(g) => g.inertia[b.0],
        }
    }
    /// Changes a body's inertia (a gear change alters what turns with the input shaft).
    pub fn set_inertia(&mut self, b: BodyId, j: f64) {
        debug_assert!(j.is_finite() && j > 0.0);
        match &mut self.solver {
            Solver::Chain3 { line, .. } => line.set_inertia(b.0, j),
            Solver::Graph(g) => g.set_inertia(b.0, j),
        }
    }
    /// Kinetic energy of all bodies, J.
    pub fn kinetic_energy(&self) -> f64 {
        match &self.solver {
            Solver::Chain3 { line, .. } => line.kinetic_energy(),
            Solver::Graph(g) => g.kinetic_energy(),
        }
    }
    /// Energy stored in the compliant shafts, J.
    pub fn spring_energy(&self) -> f64 {
        match &self.solver {
            Solver::Chain3 { .. } => 0.0,
            Solver::Graph(g) => g.spring_energy(),
        }
    }
    /// Twist of compliant shaft `s`, rad.
    pub fn twist(&self, s: usize) -> f64 {
        match &self.solver {
            Solver::Chain3 { .. } => 0.0,
            Solver::Graph(g) => g.twist[s],
        }
    }
    /// State of friction element `f` after the last step.
    pub fn friction_state(&self, f: usize) -> FrictionState {
        match &self.solver {
            Solver::Chain3 { line, .. } => line.friction_state(f),
            Solver::Graph(g) => g.friction_state[f],
        }
    }
    /// Whether body `b` is held by its ground friction.
    pub fn is_pinned(&self, b: BodyId) -> bool {
        match &self.solver {
            Solver::Chain3 { line, .. } => line.is_pinned(b.0),
            Solver::Graph(g) => g.pinned[b.0],
        }
    }

    /// Engages gear `gi` of `ratio` whose two bodies turn at different speeds (a
    /// synchroniser or dog clutch closing): a perfectly plastic impact that conserves angular
    /// momentum reduced to its output. Returns the kinetic energy it dissipates (≥ 0, J).
    pub fn engage(&mut self, gi: usize, ratio: f64) -> f64 {
        let loss = self.engage_impact(gi, ratio);
        self.sync();
        loss
    }

    fn engage_impact(&mut self, gi: usize, ratio: f64) -> f64 {
        let GearSpec { a, b } = self.topology.gears[gi];
        match &mut self.solver {
            Solver::Chain3 { line, .. } => line.engage(a.0, ratio),
            Solver::Graph(g) => {
                let (ja, jb) = (g.inertia[a.0], g.inertia[b.0]);
                let (wa, wb) = (g.speed[a.0], g.speed[b.0]);
                let before = 0.5 * ja * wa * wa + 0.5 * jb * wb * wb;
                let w = (ja * ratio * wa + jb * wb) / (ja * ratio * ratio + jb);
                g.speed[b.0] = w;
                g.speed[a.0] = ratio * w;
                let after = 0.5 * ja * (ratio * w).powi(2) + 0.5 * jb * w * w;
                (before - after).max(0.0)
            }
        }
    }

    /// Advances by one step of `h` seconds with [`Drivetrain::inputs`].
    #[inline(always)]
    pub fn step(&mut self, h: f64) {
        match &mut self.solver {
            Solver::Chain3 { line, res } => {
                let i = &self.inputs;
                let (kin, st) = i.frictions[0];
                let g = i.gears[0];
                // Whole-array copies (vector moves): element-wise stores read back by the
                // solver's vector loads would stall on store forwarding.
                let arr = |v: &[f64]| -> [f64; 3] { v[..3].try_into().unwrap_or([0.0; 3]) };
                let inp = StepInput {
                    torque: arr(&i.torque),
                    ground_capacity: arr(&i.ground),
                    couplings: [
                        Coupling::Friction {
                            kinetic: kin,
                            static_: st,
                        },
                        if g.engaged {
                            Coupling::Gear {
                                ratio: g.ratio,
                                efficiency: g.efficiency,
                            }
                        } else {
                            Coupling::Open
                        },
                        Coupling::Open,
                    ],
                };
                line.step_into(&inp, h, res);
                let o = &mut self.outputs;
                for k in 0..3 {
                    o.external_work[k] = res.external_work[k];
                    o.ground_torque[k] = res.ground_torque[k];
                    o.ground_work[k] = res.ground_work[k];
                }
                o.frictions[0] = (res.coupling_in[0], res.coupling_loss[0]);
                o.gears[0] = (
                    res.coupling_in[1],
                    res.coupling_out[1],
                    res.coupling_loss[1],
                );
                o.iterations = res.iterations;
            }
            Solver::Graph(g) => g.step(&self.topology, &self.inputs, h, &mut self.outputs),
        }
        self.sync();
    }

    /// Sets the speeds of every body from the speed `w` of body `from`, through every coupling
    /// taken as rigid: gears engaged now, friction elements with capacity stuck, planetary sets,
    /// compliant shafts untwisted and fluid couplings at equal speeds (initial conditions: a
    /// vehicle rolling in gear). Bodies that the rigid couplings leave undetermined keep
    /// their speed.
    pub fn propagate_speed(&mut self, from: BodyId, w: f64) {
        let t = &self.topology;
        let n = t.bodies.len();
        // The rigid couplings as linear equations in the speeds, `Σ a·ω = rhs` (a planetary
        // set ties three bodies at once, so this is a linear solve, not a walk along pairs).
        let mut rows: Vec<(Vec<f64>, f64)> = Vec::new();
        let unit = |k: usize, v: f64| {
            let mut r = vec![0.0; n];
            r[k] = 1.0;
            (r, v)
        };
        let pair = |a: usize, b: usize, ratio: f64| {
            let mut r = vec![0.0; n];
            r[a] += 1.0;
            r[b] -= ratio;
            (r, 0.0)
        };
        rows.push(unit(from.0, w));
        for (fi, f) in t.frictions.iter().enumerate() {
            if self.inputs.frictions[fi].0 > 0.0 {
                rows.push(match f.b {
                    // Brakes that hold: their body is at rest.
                    None => unit(f.a.0, 0.0),
                    Some(b) => pair(f.a.0, b.0, f.ratio),
                });
            }
        }
        for (gi, g) in t.gears.iter().enumerate() {
            let gi_ = self.inputs.gears[gi];
            if gi_.engaged {
                rows.push(pair(g.a.0, g.b.0, gi_.ratio));
            }
        }
        for s in &t.springs {
            rows.push(pair(s.a.0, s.b.0, 1.0));
        }
        for f in &t.fluids {
            rows.push(pair(f.a.0, f.b.0, 1.0));
        }
        for p in &t.planetaries {
            let mut r = vec![0.0; n];
            r[p.sun.0] += 1.0;
            r[p.ring.0] += p.k;
            r[p.carrier.0] -= 1.0 + p.k;
            rows.push((r, 0.0));
        }
        // Reduced row echelon form; a body is determined when its pivot row has no free
        // column left in it.
        let mut pivots: Vec<(usize, usize)> = Vec::new();
        let mut row = 0;
        for col in 0..n {
            let Some(best) = (row..rows.len())
                .filter(|&r| rows[r].0[col].abs() > 1e-12)
                .max_by(|&x, &y| rows[x].0[col].abs().total_cmp(&rows[y].0[col].abs()))
            else {
                continue;
            };
            rows.swap(row, best);
            let p = rows[row].0[col];
            rows[row].0.iter_mut().for_each(|x| *x /= p);
            rows[row].1 /= p;
            let pivot = rows[row].clone();
            for (r, other) in rows.iter_mut().enumerate() {
                let f = other.0[col];
                if r != row && f != 0.0 {
                    for (x, y) in other.0.iter_mut().zip(&pivot.0) {
                        *x -= f * y;
                    }
                    other.1 -= f * pivot.1;
                }
            }
            pivots.push((row, col));
            row += 1;
            if row == rows.len() {
                break;
            }
        }
        let is_pivot: Vec<bool> = (0..n)
            .map(|c| pivots.iter().any(|&(_, pc)| pc == c))
            .collect();
        let mut known: Vec<Option<f64>> = vec![None; n];
        for &(r, c) in &pivots {
            let free = (0..n).any(|f| !is_pivot[f] && rows[r].0[f].abs() > 1e-9);
            if !free {
                known[c] = Some(rows[r].1);
            }
        }
        for (k, v) in known.iter().enumerate() {
            if let Some(v) = v {
                self.set_speed(BodyId(k), *v);
            }
        }
        if let Solver::Graph(g) = &mut self.solver {
            g.twist.iter_mut().for_each(|x| *x = 0.0);
            g.reset_modes();
        }
    }
}

#[cfg(test)]
mod tests;
