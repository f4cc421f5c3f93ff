//! The plant: a vehicle's physical components assembled on one drivetrain, stepped generically.
//!
//! # Assembly
//! Each [`Component`] attaches to **named shafts** (its ports; the vehicle's topology may
//! rename them) and declares inertias, torques, ground frictions and couplings on them. The
//! assembler then turns shafts into drivetrain bodies. A shaft with no inertia of its own
//! kind — no friction element, planetary set, compliant shaft or fluid coupling on it — that
//! is the input of a **fixed** gear (a final drive) is *lumped* into the body on that gear's
//! other side: its inertias count ×`i²` there, its ground frictions ×`i`, its torques
//! ×`i·η` (`÷η` when they flow backwards), and a shiftable gear into it becomes one composite
//! gear of ratio `i₁·i₂` and efficiency `η₁·η₂` (seed 003 eq. 6.18–6.20, 6.23–6.24). That is
//! how a conventional vehicle becomes the three-body chain the fast solver takes
//! (engine | clutch | gearbox input | gear × axle | wheels), and how a P3 machine on the
//! propeller shaft joins the wheels through the axle. The composite's loss is split between
//! its gears by their log-efficiency shares; the loss of a lumped torque passing its gear is
//! that gear's.
//!
//! A body's ground friction is the sum of its contributions; what it did over the step is
//! split back between them by capacity share, one contribution taking the remainder (rolling
//! resistance), so the meters add up exactly.
//!
//! # A step
//! 1. every component's [`Component::forward`], in the vehicle's order (a component later in
//!    the list sees what earlier ones set: a gear change's engagement impact, the brake
//!    demand a retarder took, the power drawn on the DC bus);
//! 2. the drivetrain inputs are summed from the contributions and the drivetrain is solved;
//! 3. every [`Component::after`], then every [`Component::publish`].
//!
//! **Quasi-static inputs** (bench maps: loss maps, retarder curves, a battery's open-circuit
//! voltage and resistance) are refreshed on one plant clock, [`Forward::refresh`]: every
//! 10 ms and at once when a gear changes, and held in between.

use crate::component::{
    Component, FluidId, FrictionId, GearId, GroundId, InertiaId, PlanetaryId, Role, ShaftId,
    SpringId, TorqueId,
};
use crate::driveline::FrictionState;
use crate::drivetrain::{
    BodyId, Drivetrain, FluidSpec, FrictionSpec, GearInput, GearSpec, PlanetarySpec, SpringSpec,
    Topology,
};
use crate::signal::{Bus, Registry, SignalId};
use crate::CoreError;

/// Rate of the quasi-static refresh, Hz.
pub const QUASI_STATIC_HZ: f64 = 100.0;

/// Most shafts, bodies, and torque or ground-friction contributions a plant may have. The
/// per-step data lives in fixed arrays of these sizes (powers of two, so an index masked by
/// `N − 1` needs no bounds check: ids are checked against the counts once, at assembly).
pub const MAX_SHAFTS: usize = 32;
pub const MAX_SLOTS: usize = 64;

#[inline(always)]
fn ix<const N: usize>(i: usize) -> usize {
    i & (N - 1)
}

/// Zeroes a per-body array: for the few bodies a drivetrain has, as stores of a fixed count
/// (a zeroing loop of unknown length becomes a `memset` call, which costs more).
#[inline(always)]
fn zero(v: &mut [f64]) {
    macro_rules! fixed {
        ($($n:literal),*) => {
            match v.len() {
                $( $n => {
                    if let Some(c) = v.first_chunk_mut::<$n>() {
                        *c = [0.0; $n];
                    }
                } )*
                _ => v.fill(0.0),
            }
        };
    }
    fixed!(1, 2, 3, 4, 5, 6, 7, 8);
}

/// Which shaft each component's port is on: `(component, port) → shaft`, where the vehicle's
/// topology says so (otherwise each component's default).
pub type Ports = Vec<(String, String, String)>;

#[derive(Debug, Clone)]
struct Shaft {
    name: String,
    body: usize,
    /// `ω_shaft = gain·ω_body`.
    gain: f64,
    /// The fixed gear slot it is lumped through.
    via: Option<usize>,
}

#[derive(Debug, Clone, Copy, Default)]
struct TorqueSlot {
    shaft: usize,
    value: f64,
    /// Torque applied at the body last step.
    at_body: f64,
    /// Resolved at assembly: the body, and for a lumped shaft its gain and the efficiency of
    /// the fixed gear it passes.
    body: usize,
    lumped: Option<(f64, f64)>,
}

#[derive(Debug, Clone, Copy, Default)]
struct GroundSlot {
    shaft: usize,
    value: f64,
    remainder: bool,
    /// This step's acting torque (magnitude, at the body) and work (≥ 0, J).
    torque: f64,
    work: f64,
    /// Resolved at assembly: the body, and the gain of a lumped shaft.
    body: usize,
    lumped: Option<f64>,
    /// This step's capacity at the body.
    cap: f64,
}

impl GroundSlot {
    /// The capacity at the body.
    #[inline(always)]
    fn at_body(&self) -> f64 {
        match self.lumped {
            Some(g) => self.value * g,
            None => self.value,
        }
    }
}

#[derive(Debug, Clone)]
struct InertiaSlot {
    shaft: usize,
    value: f64,
}

#[derive(Debug, Clone)]
struct GearSlot {
    from: usize,
    to: usize,
    fixed: bool,
    input: GearInput,
    /// Drivetrain gear it is (part of), and which part (0 upstream, 1 downstream).
    dt: Option<usize>,
    part: usize,
    /// This step: torque in, torque out, loss (J).
    out: (f64, f64, f64),
}

#[derive(Debug, Clone)]
struct Composite {
    parts: Vec<usize>,
    /// Share of the loss that is the first part's, and the efficiencies it was formed from.
    share: f64,
    share_of: (f64, f64),
}

#[derive(Debug, Clone)]
struct FrictionSlot {
    a: usize,
    b: Option<usize>,
    ratio: f64,
    efficiency: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Quasi {
    every: u32,
    left: u32,
    version_at: u64,
    state: Option<bool>,
}

/// The DC bus node of a step.
#[derive(Debug, Clone, Copy, Default)]
struct Dc {
    source: bool,
    window: (f64, f64),
    drawn: f64,
    voltage: f64,
}

/// What components attach, before it is assembled.
#[derive(Debug, Default)]
struct Layout {
    shafts: Vec<String>,
    torques: Vec<TorqueSlot>,
    grounds: Vec<GroundSlot>,
    inertias: Vec<InertiaSlot>,
    gears: Vec<GearSlot>,
    frictions: Vec<FrictionSlot>,
    planetaries: Vec<(usize, usize, usize, f64, f64)>,
    springs: Vec<(usize, usize, f64, f64, f64)>,
    fluids: Vec<(usize, usize)>,
    dc_source: Option<&'static str>,
    dc_loads: Vec<&'static str>,
}

/// The assembly-time view a component attaches through.
pub struct Attach<'a> {
    component: &'static str,
    layout: &'a mut Layout,
    registry: &'a mut Registry,
    ports: &'a Ports,
}

impl Attach<'_> {
    /// The shaft of this component's `port`: the topology's choice, else `default`.
    pub fn shaft(&mut self, port: &str, default: &str) -> ShaftId {
        let name = self
            .ports
            .iter()
            .find(|(c, p, _)| c == self.component && p == port)
            .map(|(_, _, s)| s.as_str())
            .unwrap_or(default);
        let i = match self.layout.shafts.iter().position(|s| s == name) {
            Some(i) => i,
            None => {
                self.layout.shafts.push(name.to_string());
                self.layout.shafts.len() - 1
            }
        };
        ShaftId(i as u32)
    }
    /// An inertia on a shaft (changeable per step with [`Forward::set_inertia`]).
    pub fn inertia(&mut self, s: ShaftId, j: f64) -> InertiaId {
        self.layout.inertias.push(InertiaSlot {
            shaft: s.0 as usize,
            value: j,
        });
        InertiaId((self.layout.inertias.len() - 1) as u32)
    }
    /// A torque on a shaft.
    pub fn torque(&mut self, s: ShaftId) -> TorqueId {
        self.layout.torques.push(TorqueSlot {
            shaft: s.0 as usize,
            value: 0.0,
            at_body: 0.0,
            body: 0,
            lumped: None,
        });
        TorqueId((self.layout.torques.len() - 1) as u32)
    }
    fn ground_slot(&mut self, s: ShaftId, remainder: bool) -> GroundId {
        self.layout.grounds.push(GroundSlot {
            shaft: s.0 as usize,
            value: 0.0,
            remainder,
            torque: 0.0,
            work: 0.0,
            body: 0,
            lumped: None,
            cap: 0.0,
        });
        GroundId((self.layout.grounds.len() - 1) as u32)
    }
    /// A ground friction on a shaft (a brake, a drag).
    pub fn ground(&mut self, s: ShaftId) -> GroundId {
        self.ground_slot(s, false)
    }
    /// A ground friction that is credited with what its body's ground friction did beyond the
    /// other contributions' shares (one per body: rolling resistance).
    pub fn ground_remainder(&mut self, s: ShaftId) -> GroundId {
        self.ground_slot(s, true)
    }
    /// A shiftable gear from `from` to `to` (ratio and efficiency set per step).
    pub fn gear(&mut self, from: ShaftId, to: ShaftId) -> GearId {
        self.gear_slot(from, to, false, GearInput::default())
    }
    /// A fixed gear (always engaged) of `ratio` and `efficiency`.
    pub fn fixed_gear(
        &mut self,
        from: ShaftId,
        to: ShaftId,
        ratio: f64,
        efficiency: f64,
    ) -> GearId {
        self.gear_slot(
            from,
            to,
            true,
            GearInput {
                ratio,
                efficiency,
                engaged: true,
            },
        )
    }
    fn gear_slot(&mut self, from: ShaftId, to: ShaftId, fixed: bool, input: GearInput) -> GearId {
        self.layout.gears.push(GearSlot {
            from: from.0 as usize,
            to: to.0 as usize,
            fixed,
            input,
            dt: None,
            part: 0,
            out: (0.0, 0.0, 0.0),
        });
        GearId((self.layout.gears.len() - 1) as u32)
    }
    /// A friction element: a clutch from `a` to `b`, or a brake from `a` to the housing.
    pub fn friction(
        &mut self,
        a: ShaftId,
        b: Option<ShaftId>,
        ratio: f64,
        efficiency: f64,
    ) -> FrictionId {
        self.layout.frictions.push(FrictionSlot {
            a: a.0 as usize,
            b: b.map(|b| b.0 as usize),
            ratio,
            efficiency,
        });
        FrictionId((self.layout.frictions.len() - 1) as u32)
    }
    /// A planetary set.
    pub fn planetary(
        &mut self,
        sun: ShaftId,
        ring: ShaftId,
        carrier: ShaftId,
        k: f64,
        efficiency: f64,
    ) -> PlanetaryId {
        self.layout.planetaries.push((
            sun.0 as usize,
            ring.0 as usize,
            carrier.0 as usize,
            k,
            efficiency,
        ));
        PlanetaryId((self.layout.planetaries.len() - 1) as u32)
    }
    /// A compliant shaft.
    pub fn spring(
        &mut self,
        a: ShaftId,
        b: ShaftId,
        stiffness: f64,
        damping: f64,
        backlash: f64,
    ) -> SpringId {
        self.layout
            .springs
            .push((a.0 as usize, b.0 as usize, stiffness, damping, backlash));
        SpringId((self.layout.springs.len() - 1) as u32)
    }
    /// A fluid coupling.
    pub fn fluid(&mut self, pump: ShaftId, turbine: ShaftId) -> FluidId {
        self.layout
            .fluids
            .push((pump.0 as usize, turbine.0 as usize));
        FluidId((self.layout.fluids.len() - 1) as u32)
    }
    /// Registers a signal this component writes.
    pub fn signal(&mut self, name: &str, doc: &str) -> Result<SignalId, CoreError> {
        self.registry.register(name, self.component, doc)
    }
    /// Registers an energy meter (a cumulative energy signal in J) this component writes.
    pub fn meter(
        &mut self,
        name: &str,
        doc: &str,
        role: Role,
        key: &str,
        group: &str,
    ) -> Result<SignalId, CoreError> {
        let id = self.registry.register(name, self.component, doc)?;
        self.registry.tag_meter(id, role, key, group)?;
        Ok(id)
    }
    /// Declares the DC bus's source (a battery): it sets the power window and the voltage.
    pub fn dc_source(&mut self) -> Result<(), CoreError> {
        if let Some(other) = self.layout.dc_source {
            return Err(CoreError::param(
                self.component,
                "a second DC source",
                format!("one battery on the DC bus ({other} is one already)"),
            ));
        }
        self.layout.dc_source = Some(self.component);
        Ok(())
    }
    /// Declares that this component draws power from the DC bus.
    pub fn dc_load(&mut self) {
        self.layout.dc_loads.push(self.component);
    }
}

/// What a component sees when it resolves the signals it reads.
pub struct Connect<'a> {
    registry: &'a Registry,
    dc: bool,
}

impl Connect<'_> {
    /// A signal's id; the error names close matches.
    pub fn lookup(&self, name: &str) -> Result<SignalId, CoreError> {
        self.registry.lookup(name)
    }
    /// A signal's id if it exists.
    pub fn find(&self, name: &str) -> Option<SignalId> {
        self.registry.find(name)
    }
    /// Whether a battery feeds a DC bus.
    pub fn has_dc_source(&self) -> bool {
        self.dc
    }
    /// The registry.
    pub fn registry(&self) -> &Registry {
        self.registry
    }
}

/// Everything a component reaches during a step (shared by the contexts).
#[derive(Debug, Clone)]
pub struct PlantState {
    pub(crate) dt: Drivetrain,
    shafts: Vec<Shaft>,
    /// Each shaft's body and gain, and each body's speed now and at the step's start (fixed
    /// arrays for the hot path).
    shaft_body: [usize; MAX_SHAFTS],
    shaft_gain: [f64; MAX_SHAFTS],
    speed: [f64; MAX_SHAFTS],
    start_speed: [f64; MAX_SHAFTS],
    n_bodies: usize,
    n_torques: usize,
    n_grounds: usize,
    torques: [TorqueSlot; MAX_SLOTS],
    grounds: [GroundSlot; MAX_SLOTS],
    inertias: Vec<InertiaSlot>,
    gears: Vec<GearSlot>,
    composites: Vec<Composite>,
    /// Torque and ground slots are kept sorted by body (registration order within a body);
    /// `*_pos` maps an id to its slot, `*_range` gives each body's slots.
    torque_pos: [usize; MAX_SLOTS],
    ground_pos: [usize; MAX_SLOTS],
    ground_range: Vec<(usize, usize)>,
    /// Torque slots on lumped shafts with the fixed gear (slot) they pass.
    lumped_torques: Vec<(usize, usize)>,
    h: f64,
    inv_h: f64,
    quasi: Quasi,
    gears_version: u64,
    dc: Dc,
    brake_taken: f64,
    kinetic_id: SignalId,
    /// Gear version the drivetrain's gear inputs were last formed at.
    loaded_version: u64,
    /// The bus slots the plant's signals occupy.
    signals: (SignalId, usize),
}

impl PlantState {
    #[inline(always)]
    fn shaft_speed(&self, s: ShaftId) -> f64 {
        let i = ix::<MAX_SHAFTS>(s.0 as usize);
        self.shaft_gain[i] * self.speed[ix::<MAX_SHAFTS>(self.shaft_body[i])]
    }
    #[inline(always)]
    fn shaft_start(&self, s: ShaftId) -> f64 {
        let i = ix::<MAX_SHAFTS>(s.0 as usize);
        self.shaft_gain[i] * self.start_speed[ix::<MAX_SHAFTS>(self.shaft_body[i])]
    }
    /// Copies the drivetrain's speeds into the fixed mirror.
    #[inline(always)]
    fn sync_speeds(&mut self) {
        // An element-wise loop: for the few bodies a vehicle has, a `memcpy` call costs more
        // than the copy.
        let src = self.dt.speeds();
        for (d, s) in self.speed[..self.n_bodies].iter_mut().zip(src) {
            *d = *s;
        }
    }
    fn body_inertia(&self, body: usize) -> f64 {
        let mut j = 0.0;
        for i in &self.inertias {
            let sh = &self.shafts[i.shaft];
            if sh.body == body {
                j += i.value * sh.gain * sh.gain;
            }
        }
        j
    }
    /// Gear inputs of the drivetrain's gears from their parts (when a gear changed).
    #[inline]
    fn load_gears(&mut self) {
        if self.loaded_version == self.gears_version {
            return;
        }
        self.loaded_version = self.gears_version;
        for (ci, c) in self.composites.iter_mut().enumerate() {
            let mut g = GearInput {
                ratio: 1.0,
                efficiency: 1.0,
                engaged: true,
            };
            for (k, &p) in c.parts.iter().enumerate() {
                let pi = self.gears[p].input;
                if k == 0 {
                    g = pi;
                } else {
                    g.ratio *= pi.ratio;
                    g.efficiency *= pi.efficiency;
                    g.engaged &= pi.engaged;
                }
            }
            if c.parts.len() == 2 {
                let (e0, e1) = (
                    self.gears[c.parts[0]].input.efficiency,
                    self.gears[c.parts[1]].input.efficiency,
                );
                if c.share_of != (e0, e1) {
                    let (la, lb) = (e0.ln(), e1.ln());
                    c.share = if la + lb < 0.0 { la / (la + lb) } else { 0.5 };
                    c.share_of = (e0, e1);
                }
            }
            self.dt.inputs.gears[ci] = g;
        }
    }
}

/// The forward pass's view (also used to set up a rolling start).
pub struct Forward<'a> {
    st: &'a mut PlantState,
    bus: &'a Bus,
}

/// A rolling start's view: as the forward pass.
pub type Setup<'a> = Forward<'a>;

impl Forward<'_> {
    /// The bus (last step's measurements, this step's commands).
    #[inline]
    pub fn bus(&self) -> &Bus {
        self.bus
    }
    /// The step, s, and its inverse.
    #[inline]
    pub fn h(&self) -> f64 {
        self.st.h
    }
    #[inline]
    pub fn inv_h(&self) -> f64 {
        self.st.inv_h
    }
    /// A shaft's speed at the start of the step, rad/s (before any engagement this step).
    #[inline]
    pub fn start_speed(&self, s: ShaftId) -> f64 {
        self.st.shaft_start(s)
    }
    /// A shaft's speed now (after an engagement impact earlier in this step), rad/s.
    #[inline]
    pub fn speed(&self, s: ShaftId) -> f64 {
        self.st.shaft_speed(s)
    }
    /// `ω_shaft / ω_body` of a shaft lumped into a body (1 for a body's own shaft): a torque
    /// on the shaft acts `gain` times larger at the body.
    #[inline]
    pub fn gain(&self, s: ShaftId) -> f64 {
        self.st.shaft_gain[ix::<MAX_SHAFTS>(s.0 as usize)]
    }
    /// The torque on a shaft this step, N·m (set once per step; a torque not set in a step
    /// is zero).
    #[inline(always)]
    pub fn set_torque(&mut self, t: TorqueId, v: f64) {
        let i = self.st.torque_pos[ix::<MAX_SLOTS>(t.0 as usize)];
        let slot = &mut self.st.torques[ix::<MAX_SLOTS>(i)];
        slot.value = v;
        let at = match slot.lumped {
            None => v,
            Some((gain, e)) => {
                let v = v * gain;
                if v >= 0.0 {
                    v * e
                } else {
                    v / e
                }
            }
        };
        slot.at_body = at;
        self.st.dt.inputs.torque[slot.body] += at;
    }
    /// A ground friction capacity at its shaft this step, N·m (≥ 0; set once per step, zero
    /// when not set).
    #[inline(always)]
    pub fn set_ground(&mut self, g: GroundId, v: f64) {
        let i = self.st.ground_pos[ix::<MAX_SLOTS>(g.0 as usize)];
        let slot = &mut self.st.grounds[ix::<MAX_SLOTS>(i)];
        slot.value = v;
        slot.cap = slot.at_body();
        self.st.dt.inputs.ground[slot.body] += slot.cap;
    }
    /// Changes an inertia; the body's inertia follows at once.
    pub fn set_inertia(&mut self, i: InertiaId, v: f64) {
        let slot = &mut self.st.inertias[i.0 as usize];
        if slot.value != v {
            slot.value = v;
            let body = self.st.shafts[slot.shaft].body;
            let j = self.st.body_inertia(body);
            self.st.dt.set_inertia(BodyId(body), j);
        }
    }
    /// Engages a gear with this ratio and efficiency (it transmits from this step on).
    #[inline]
    pub fn set_gear(&mut self, g: GearId, ratio: f64, efficiency: f64) {
        let slot = &mut self.st.gears[g.0 as usize];
        let new = GearInput {
            ratio,
            efficiency,
            engaged: true,
        };
        if slot.input != new {
            slot.input = new;
            self.st.gears_version += 1;
        }
    }
    /// Disengages a gear (neutral).
    #[inline]
    pub fn disengage(&mut self, g: GearId) {
        let slot = &mut self.st.gears[g.0 as usize];
        if slot.input.engaged {
            slot.input.engaged = false;
            self.st.gears_version += 1;
        }
    }
    /// The engagement impact of gear `g` (already set engaged): a synchroniser closing, which
    /// conserves momentum and dissipates the returned energy (J, ≥ 0).
    pub fn engage(&mut self, g: GearId) -> f64 {
        self.st.load_gears();
        match self.st.gears[g.0 as usize].dt {
            Some(d) => {
                let r = self.st.dt.inputs.gears[d].ratio;
                let loss = self.st.dt.engage(d, r);
                self.st.sync_speeds();
                loss
            }
            None => 0.0,
        }
    }
    /// Kinetic energy of the drivetrain now, J.
    pub fn kinetic_energy(&self) -> f64 {
        self.st.dt.kinetic_energy()
    }
    /// Kinetic and static capacity of a friction element, N·m.
    #[inline]
    pub fn set_friction(&mut self, f: FrictionId, kinetic: f64, static_: f64) {
        self.st.dt.inputs.frictions[f.0 as usize] = (kinetic, static_);
    }
    /// A friction element's state after the last step.
    #[inline]
    pub fn friction_state(&self, f: FrictionId) -> FrictionState {
        self.st.dt.friction_state(f.0 as usize)
    }
    /// A fluid coupling's torques on its pump and turbine shafts, N·m.
    #[inline]
    pub fn set_fluid(&mut self, f: FluidId, pump: f64, turbine: f64) {
        self.st.dt.inputs.fluids[f.0 as usize] = (pump, turbine);
    }
    /// Whether quasi-static inputs refresh this step (every 10 ms, and at once after a gear
    /// changed); the same answer for every component within a step.
    #[inline]
    pub fn refresh(&mut self) -> bool {
        let q = &mut self.st.quasi;
        if let Some(r) = q.state {
            return r;
        }
        let r = q.left == 0 || self.st.gears_version != q.version_at;
        if r {
            q.left = q.every.max(1);
            q.version_at = self.st.gears_version;
        }
        q.left -= 1;
        q.state = Some(r);
        r
    }
    /// Wheel-brake demand already met by another brake device this step, N·m at the wheels.
    #[inline]
    pub fn brake_taken(&self) -> f64 {
        self.st.brake_taken
    }
    /// Meets part of the wheel-brake demand (a retarder), N·m at the wheels.
    #[inline]
    pub fn take_brake(&mut self, t: f64) {
        self.st.brake_taken += t;
    }
    /// The DC bus's power window now (discharge, charge), W.
    #[inline]
    pub fn dc_window(&self) -> (f64, f64) {
        self.st.dc.window
    }
    /// The DC source sets the window.
    #[inline]
    pub fn set_dc_window(&mut self, discharge: f64, charge: f64) {
        self.st.dc.window = (discharge, charge);
    }
    /// Draws power from the DC bus this step, W (negative: feeds it).
    #[inline]
    pub fn dc_draw(&mut self, p: f64) {
        self.st.dc.drawn += p;
    }
    /// What the loads earlier in the order drew this step, W.
    #[inline]
    pub fn dc_drawn(&self) -> f64 {
        self.st.dc.drawn
    }
    /// Sets one shaft's speed (initial conditions: the body it turns with follows).
    pub fn set_speed(&mut self, s: ShaftId, w: f64) {
        let sh = &self.st.shafts[s.0 as usize];
        let (body, wb) = (sh.body, w / sh.gain);
        self.st.dt.set_speed(BodyId(body), wb);
        self.st.sync_speeds();
    }
    /// Asks the drivetrain to roll with shaft `s` at `w` rad/s (a rolling start; every other
    /// body follows through the couplings engaged in the setup).
    pub fn roll(&mut self, s: ShaftId, w: f64) {
        let sh = &self.st.shafts[s.0 as usize];
        let (body, wb) = (sh.body, w / sh.gain);
        self.st.load_gears();
        self.st.dt.propagate_speed(BodyId(body), wb);
        self.st.sync_speeds();
    }
}

/// The after-step view: the step's results, and the bus to write measurements on.
pub struct After<'a> {
    st: &'a mut PlantState,
    bus: &'a mut Bus,
}

/// Where a component writes its measurements: at the end of its after-step part, or when the
/// plant publishes outside a step (assembly, a rolling start). Overrides of the plant's
/// signals apply once every component has written.
pub trait Writer {
    /// A shaft's speed now, rad/s.
    fn speed(&self, s: ShaftId) -> f64;
    /// The DC bus voltage of the last step, V (0 before the first).
    fn dc_voltage(&self) -> f64;
    /// Writes one signal.
    fn set(&mut self, id: SignalId, v: f64);
    /// A component's block of `len` contiguous signals from `first`, to fill in place.
    fn block(&mut self, first: SignalId, len: usize) -> &mut [f64];
}

/// Writes `values` into the block of signals from `first` (a fixed-size copy: no call).
#[inline(always)]
pub fn write_block<W: Writer, const N: usize>(w: &mut W, first: SignalId, values: [f64; N]) {
    let b = w.block(first, N);
    for (d, v) in b.iter_mut().zip(values) {
        *d = v;
    }
}

impl Writer for After<'_> {
    #[inline]
    fn speed(&self, s: ShaftId) -> f64 {
        self.st.shaft_speed(s)
    }
    #[inline]
    fn dc_voltage(&self) -> f64 {
        self.st.dc.voltage
    }
    #[inline]
    fn set(&mut self, id: SignalId, v: f64) {
        self.bus.set_raw(id, v);
    }
    #[inline]
    fn block(&mut self, first: SignalId, len: usize) -> &mut [f64] {
        self.bus.block_mut(first, len)
    }
}

impl Writer for Publish<'_> {
    #[inline]
    fn speed(&self, s: ShaftId) -> f64 {
        self.st.shaft_speed(s)
    }
    #[inline]
    fn dc_voltage(&self) -> f64 {
        self.st.dc.voltage
    }
    #[inline]
    fn set(&mut self, id: SignalId, v: f64) {
        self.bus.set_raw(id, v);
    }
    #[inline]
    fn block(&mut self, first: SignalId, len: usize) -> &mut [f64] {
        self.bus.block_mut(first, len)
    }
}

impl After<'_> {
    /// The bus (this step's commands and last step's measurements, those already written
    /// this step excepted).
    #[inline]
    pub fn bus(&self) -> &Bus {
        self.bus
    }
    #[inline]
    pub fn h(&self) -> f64 {
        self.st.h
    }
    #[inline]
    pub fn inv_h(&self) -> f64 {
        self.st.inv_h
    }
    /// A shaft's speed at the start of the step (before any engagement impact), rad/s.
    #[inline]
    pub fn start_speed(&self, s: ShaftId) -> f64 {
        self.st.shaft_start(s)
    }
    /// Torque in, torque out (N·m) and loss (J) of a gear over the step.
    #[inline]
    pub fn gear(&self, g: GearId) -> (f64, f64, f64) {
        self.st.gears[g.0 as usize].out
    }
    /// Torque taken from `a` (N·m), loss (J) and state of a friction element.
    #[inline]
    pub fn friction(&self, f: FrictionId) -> (f64, f64, FrictionState) {
        let (t, l) = self.st.dt.friction_out(f.0 as usize);
        (t, l, self.st.dt.friction_state(f.0 as usize))
    }
    /// Torques on sun, ring, carrier (N·m) and loss (J) of a planetary set.
    #[inline]
    pub fn planetary(&self, p: PlanetaryId) -> ([f64; 3], f64) {
        self.st.dt.outputs().planetaries[p.0 as usize]
    }
    /// Torque (N·m), work taken (J), damping loss (J) and twist (rad) of a compliant shaft.
    #[inline]
    pub fn spring(&self, s: SpringId) -> (f64, f64, f64, f64) {
        let (t, w, d) = self.st.dt.outputs().springs[s.0 as usize];
        (t, w, d, self.st.dt.twist(s.0 as usize))
    }
    /// Loss of a fluid coupling over the step, J.
    #[inline]
    pub fn fluid_loss(&self, f: FluidId) -> f64 {
        self.st.dt.outputs().fluids[f.0 as usize]
    }
    /// A ground friction's acting torque (magnitude, at its body, N·m) and the work it took
    /// (J, ≥ 0) over the step.
    #[inline]
    pub fn ground(&self, g: GroundId) -> (f64, f64) {
        let s =
            &self.st.grounds[ix::<MAX_SLOTS>(self.st.ground_pos[ix::<MAX_SLOTS>(g.0 as usize)])];
        (s.torque, s.work)
    }
    /// The torque a component's torque input put on its body last step, N·m.
    #[inline]
    pub fn torque_at_body(&self, t: TorqueId) -> f64 {
        self.st.torques[ix::<MAX_SLOTS>(self.st.torque_pos[ix::<MAX_SLOTS>(t.0 as usize)])].at_body
    }
    /// Total power drawn from the DC bus this step, W.
    #[inline]
    pub fn dc_drawn(&self) -> f64 {
        self.st.dc.drawn
    }

    /// The DC source reports the bus voltage of the step.
    #[inline]
    pub fn set_dc_voltage(&mut self, v: f64) {
        self.st.dc.voltage = v;
    }
}

/// The publishing view.
pub struct Publish<'a> {
    st: &'a PlantState,
    bus: &'a mut Bus,
}

impl Publish<'_> {
    /// The step, s (0 before the first).
    #[inline]
    pub fn h(&self) -> f64 {
        self.st.h
    }
    /// The bus as it is.
    #[inline]
    pub fn bus(&self) -> &Bus {
        self.bus
    }
}

/// The components of a plant, stepped in order: a list of boxed components (any vehicle), or
/// a tuple of concrete components (a vehicle whose kind is known when drivelab is compiled:
/// its calls are static and inlined — the fast path behind the same assembler).
pub trait ComponentSet: Clone + Send {
    /// Calls `f` on every component present, in order.
    fn each(&mut self, f: &mut dyn FnMut(&mut dyn Component));
    /// The forward pass of every component, in order.
    fn forward(&mut self, st: &mut PlantState, bus: &Bus);
    /// The after-step part of every component, in order.
    fn after(&mut self, st: &mut PlantState, bus: &mut Bus);
}

/// Any list of components.
#[derive(Clone, Default)]
pub struct DynSet {
    comps: Vec<Box<dyn Component>>,
    /// Those with a forward pass.
    forward: Vec<usize>,
}

impl DynSet {
    pub fn new(comps: Vec<Box<dyn Component>>) -> Self {
        let forward = (0..comps.len())
            .filter(|&i| comps[i].has_forward())
            .collect();
        Self { comps, forward }
    }
}

impl ComponentSet for DynSet {
    fn each(&mut self, f: &mut dyn FnMut(&mut dyn Component)) {
        for c in self.comps.iter_mut() {
            f(c.as_mut());
        }
    }
    #[inline]
    fn forward(&mut self, st: &mut PlantState, bus: &Bus) {
        for &i in &self.forward {
            self.comps[i].forward(&mut Forward { st, bus });
        }
    }
    #[inline]
    fn after(&mut self, st: &mut PlantState, bus: &mut Bus) {
        for c in self.comps.iter_mut() {
            c.after(&mut After { st, bus });
        }
    }
}

macro_rules! tuple_set {
    ($($t:ident $i:tt),*) => {
        impl<$($t: Component + Clone + 'static),*> ComponentSet for ($(Option<$t>,)*) {
            fn each(&mut self, f: &mut dyn FnMut(&mut dyn Component)) {
                $( if let Some(c) = &mut self.$i { f(c); } )*
            }
            #[inline(always)]
            fn forward(&mut self, st: &mut PlantState, bus: &Bus) {
                $( if let Some(c) = &mut self.$i {
                    if c.has_forward() {
                        c.forward(&mut Forward { st, bus });
                    }
                } )*
            }
            #[inline(always)]
            fn after(&mut self, st: &mut PlantState, bus: &mut Bus) {
                $( if let Some(c) = &mut self.$i { c.after(&mut After { st, bus }); } )*
            }
        }
    };
}

tuple_set!(A 0, B 1, C 2, D 3, E 4, F 5, G 6, H 7, I 8, J 9);
tuple_set!(A 0, B 1, C 2, D 3, E 4, F 5, G 6, H 7, I 8, J 9, K 10);
tuple_set!(A 0, B 1, C 2, D 3, E 4, F 5, G 6, H 7, I 8, J 9, K 10, L 11, M 12);

/// An assembled plant: its components and the drivetrain state.
#[derive(Clone)]
pub struct Plant<S: ComponentSet = DynSet> {
    comps: S,
    st: PlantState,
}

impl<S: ComponentSet> std::fmt::Debug for Plant<S> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Plant")
            .field("bodies", &self.st.dt.len())
            .finish_non_exhaustive()
    }
}

impl<S: ComponentSet> Plant<S> {
    /// Attaches `components` in order (their signals are registered in that order), lumps
    /// massless shafts and builds the drivetrain. `general` forces the general solver.
    pub fn assemble(
        mut comps: S,
        ports: &Ports,
        registry: &mut Registry,
        general: bool,
    ) -> Result<Self, CoreError> {
        let mut layout = Layout::default();
        let first_signal = registry.len();
        let mut names = Vec::new();
        let mut err = Ok(());
        comps.each(&mut |c| {
            names.push(c.name());
            if err.is_ok() {
                let mut a = Attach {
                    component: c.name(),
                    layout: &mut layout,
                    registry,
                    ports,
                };
                err = c.attach(&mut a);
            }
        });
        err?;
        for (comp, port, shaft) in ports {
            if !names.iter().any(|c| c == comp) {
                return Err(CoreError::param(
                    format!("topology.{comp}.{port}"),
                    shaft,
                    format!("a component of this vehicle ({})", names.join(", ")),
                ));
            }
        }
        if !layout.dc_loads.is_empty() && layout.dc_source.is_none() {
            return Err(CoreError::param(
                layout.dc_loads[0],
                "draws from the DC bus",
                "a [battery] to feed it",
            ));
        }
        let kinetic_id = registry.register(
            "Driveline_KineticEnergy_J",
            "drivetrain",
            "kinetic energy of vehicle and rotating parts",
        )?;
        registry.tag_meter(kinetic_id, Role::Storage, "kinetic_change", "storage")?;
        let mut st = lump(layout, kinetic_id, general)?;
        st.signals = (SignalId(first_signal as u16), registry.len() - first_signal);
        Ok(Self { comps, st })
    }

    /// Every component resolves the signals it reads; call once everything is registered
    /// (plant, scenario, controllers).
    pub fn connect(&mut self, registry: &Registry) -> Result<(), CoreError> {
        let dc = self.st.dc.source;
        let mut err = Ok(());
        self.comps.each(&mut |c| {
            if err.is_ok() {
                err = c.connect(&Connect { registry, dc });
            }
        });
        err
    }

    /// Sets the step (the quasi-static clock restarts).
    pub fn set_step(&mut self, h: f64) {
        self.st.quasi.every = ((1.0 / (QUASI_STATIC_HZ * h)).round() as u32).max(1);
        self.st.quasi.left = 0;
    }

    /// The drivetrain (speeds, inertias, topology).
    pub fn drivetrain(&self) -> &Drivetrain {
        &self.st.dt
    }

    /// The body a named shaft turns with, and `ω_shaft/ω_body`.
    pub fn shaft(&self, name: &str) -> Option<(BodyId, f64)> {
        self.st
            .shafts
            .iter()
            .find(|s| s.name == name)
            .map(|s| (BodyId(s.body), s.gain))
    }

    /// Names of the components, in order.
    pub fn component_names(&mut self) -> Vec<&'static str> {
        let mut v = Vec::new();
        self.comps.each(&mut |c| v.push(c.name()));
        v
    }

    /// Forward gears of the vehicle's gearbox (0 without one).
    pub fn gears(&mut self) -> usize {
        let mut n = 0;
        self.comps.each(&mut |c| {
            if let Some(g) = c.gears() {
                n = g;
            }
        });
        n
    }

    /// Every component sets its initial state (once, before the first publish).
    pub fn init(&mut self, bus: &mut Bus) {
        let st = &mut self.st;
        self.comps.each(&mut |c| c.init(&mut Forward { st, bus }));
    }

    /// Every component publishes its measurements (at assembly and after a rolling start).
    pub fn publish(&mut self, bus: &mut Bus) {
        let st = &self.st;
        self.comps
            .each(&mut |c| c.publish(&mut Publish { st, bus }));
        bus.set_raw(st.kinetic_id, st.dt.kinetic_energy());
        bus.apply_overrides(st.signals.0, st.signals.1);
    }

    /// Rolling start in `gear` at `speed_mps`: each component sets itself up in order (the
    /// chassis, last among the mechanical ones, sets the wheels' speed and every body
    /// follows), then all publish.
    pub fn rolling(&mut self, gear: usize, speed_mps: f64, bus: &mut Bus) {
        let st = &mut self.st;
        self.comps
            .each(&mut |c| c.rolling(gear, speed_mps, &mut Forward { st, bus }));
        self.publish(bus);
    }

    /// One step of `h` (see the module doc).
    #[inline(always)]
    pub fn step(&mut self, bus: &mut Bus, h: f64) {
        let st = &mut self.st;
        if st.h != h {
            st.h = h;
            st.inv_h = 1.0 / h;
        }
        let nb = st.n_bodies;
        for k in 0..nb {
            st.start_speed[ix::<MAX_SHAFTS>(k)] = st.speed[ix::<MAX_SHAFTS>(k)];
        }
        zero(&mut st.dt.inputs.torque);
        zero(&mut st.dt.inputs.ground);
        for t in st.torques[..st.n_torques].iter_mut() {
            t.at_body = 0.0;
        }
        for g in st.grounds[..st.n_grounds].iter_mut() {
            g.cap = 0.0;
        }
        st.brake_taken = 0.0;
        st.dc.drawn = 0.0;
        st.quasi.state = None;
        self.comps.forward(st, bus);
        if st.quasi.state.is_none() {
            Forward { st, bus }.refresh();
        }
        load_inputs(st);
        st.dt.step(h);
        st.sync_speeds();
        unpack(st);
        self.comps.after(st, bus);
        bus.set_raw(st.kinetic_id, st.dt.kinetic_energy());
        bus.apply_overrides(st.signals.0, st.signals.1);
    }
}

/// Turns shafts into bodies (lumping massless shafts through fixed gears).
fn lump(l: Layout, kinetic_id: SignalId, general: bool) -> Result<PlantState, CoreError> {
    let ns = l.shafts.len();
    // Shafts with something other than gears on them are bodies of their own.
    let mut rigid_other = vec![false; ns];
    for f in &l.frictions {
        rigid_other[f.a] = true;
        if let Some(b) = f.b {
            rigid_other[b] = true;
        }
    }
    for p in &l.planetaries {
        rigid_other[p.0] = true;
        rigid_other[p.1] = true;
        rigid_other[p.2] = true;
    }
    for s in &l.springs {
        rigid_other[s.0] = true;
        rigid_other[s.1] = true;
    }
    for f in &l.fluids {
        rigid_other[f.0] = true;
        rigid_other[f.1] = true;
    }
    // Lumpable: no other coupling, the input of exactly one fixed gear, at most one other
    // gear (into it).
    let mut lump_via: Vec<Option<usize>> = vec![None; ns];
    for s in 0..ns {
        if rigid_other[s] {
            continue;
        }
        let touching: Vec<usize> = (0..l.gears.len())
            .filter(|&g| l.gears[g].from == s || l.gears[g].to == s)
            .collect();
        let fixed_out: Vec<usize> = touching
            .iter()
            .copied()
            .filter(|&g| l.gears[g].fixed && l.gears[g].from == s)
            .collect();
        let others: Vec<usize> = touching
            .iter()
            .copied()
            .filter(|g| !fixed_out.contains(g))
            .collect();
        if fixed_out.len() == 1 && others.len() <= 1 && others.iter().all(|&g| l.gears[g].to == s) {
            lump_via[s] = Some(fixed_out[0]);
        }
    }
    // Do not lump into a shaft that is itself lumped.
    for s in 0..ns {
        if let Some(g) = lump_via[s] {
            if lump_via[l.gears[g].to].is_some() {
                lump_via[s] = None;
            }
        }
    }
    let mut topo = Topology::default();
    let mut body_of = vec![usize::MAX; ns];
    for s in 0..ns {
        if lump_via[s].is_none() {
            body_of[s] = topo.bodies.len();
            topo.bodies.push((l.shafts[s].clone(), 0.0));
        }
    }
    let mut shafts: Vec<Shaft> = Vec::with_capacity(ns);
    for s in 0..ns {
        shafts.push(match lump_via[s] {
            None => Shaft {
                name: l.shafts[s].clone(),
                body: body_of[s],
                gain: 1.0,
                via: None,
            },
            Some(g) => Shaft {
                name: l.shafts[s].clone(),
                body: body_of[l.gears[g].to],
                gain: l.gears[g].input.ratio,
                via: Some(g),
            },
        });
    }
    // Drivetrain gears: every gear not absorbed into a lump; a gear into a lumped shaft
    // continues through that shaft's fixed gear.
    let mut gears = l.gears;
    let mut composites: Vec<Composite> = Vec::new();
    for g in 0..gears.len() {
        let (from, to, fixed) = (gears[g].from, gears[g].to, gears[g].fixed);
        if fixed && lump_via[from] == Some(g) {
            continue; // absorbed
        }
        let mut parts = vec![g];
        let mut end = to;
        if let Some(v) = lump_via[to] {
            parts.push(v);
            end = gears[v].to;
        }
        let ci = composites.len();
        for (k, &p) in parts.iter().enumerate() {
            gears[p].dt = Some(ci);
            gears[p].part = k;
        }
        topo.gears.push(GearSpec {
            a: BodyId(body_of[from]),
            b: BodyId(body_of[end]),
        });
        composites.push(Composite {
            parts,
            share: 0.5,
            share_of: (f64::NAN, f64::NAN),
        });
    }
    for f in &l.frictions {
        topo.frictions.push(FrictionSpec {
            a: BodyId(body_of[f.a]),
            b: f.b.map(|b| BodyId(body_of[b])),
            ratio: f.ratio,
            efficiency: f.efficiency,
        });
    }
    for &(s, r, c, k, e) in &l.planetaries {
        topo.planetaries.push(PlanetarySpec {
            sun: BodyId(body_of[s]),
            ring: BodyId(body_of[r]),
            carrier: BodyId(body_of[c]),
            k,
            efficiency: e,
        });
    }
    for &(a, b, k, c, bl) in &l.springs {
        topo.springs.push(SpringSpec {
            a: BodyId(body_of[a]),
            b: BodyId(body_of[b]),
            stiffness: k,
            damping: c,
            backlash: bl,
        });
    }
    for &(a, b) in &l.fluids {
        topo.fluids.push(FluidSpec {
            a: BodyId(body_of[a]),
            b: BodyId(body_of[b]),
        });
    }
    let nb = topo.bodies.len();
    let mut inertia = vec![0.0; nb];
    for i in &l.inertias {
        let sh = &shafts[i.shaft];
        inertia[sh.body] += i.value * sh.gain * sh.gain;
    }
    for (k, b) in topo.bodies.iter_mut().enumerate() {
        b.1 = inertia[k];
    }
    // A shaft nothing turns with is named.
    for (k, j) in inertia.iter().enumerate() {
        if !(*j > 0.0 && j.is_finite()) {
            return Err(CoreError::param(
                format!("drivetrain shaft `{}`", topo.bodies[k].0),
                j,
                "an inertia > 0 kg·m² (no component puts a rotating mass on it)",
            ));
        }
    }
    let dt = Drivetrain::new(topo, general)?;
    // Remainders: at most one per body.
    for b in 0..nb {
        let rem = l
            .grounds
            .iter()
            .filter(|g| g.remainder && shafts[g.shaft].body == b)
            .count();
        if rem > 1 {
            return Err(CoreError::param(
                format!("drivetrain shaft `{}`", dt.topology().bodies[b].0),
                "two remainder ground frictions",
                "at most one (rolling resistance)",
            ));
        }
    }
    let mut torques = l.torques;
    for t in torques.iter_mut() {
        let sh = &shafts[t.shaft];
        t.body = sh.body;
        t.lumped = sh.via.map(|g| (sh.gain, gears[g].input.efficiency));
    }
    let mut grounds = l.grounds;
    for g in grounds.iter_mut() {
        let sh = &shafts[g.shaft];
        g.body = sh.body;
        g.lumped = sh.via.map(|_| sh.gain);
    }
    if ns > MAX_SHAFTS || torques.len() > MAX_SLOTS || grounds.len() > MAX_SLOTS {
        return Err(CoreError::param(
            "drivetrain",
            format!(
                "{ns} shafts, {} torques, {} ground frictions",
                torques.len(),
                grounds.len()
            ),
            format!("at most {MAX_SHAFTS} shafts and {MAX_SLOTS} of each contribution"),
        ));
    }
    // Sort by body, keeping registration order within a body (a stable sort).
    type Sorted<T> = ([T; MAX_SLOTS], [usize; MAX_SLOTS], Vec<(usize, usize)>);
    fn by_body<T: Copy + Default>(v: Vec<T>, body: impl Fn(&T) -> usize, nb: usize) -> Sorted<T> {
        let mut idx: Vec<usize> = (0..v.len()).collect();
        idx.sort_by_key(|&i| body(&v[i]));
        let mut pos = [0usize; MAX_SLOTS];
        let mut sorted = [T::default(); MAX_SLOTS];
        for (p, &i) in idx.iter().enumerate() {
            pos[i] = p;
            sorted[p] = v[i];
        }
        let mut range = vec![(0usize, 0usize); nb];
        let mut k = 0;
        for (b, r) in range.iter_mut().enumerate() {
            let start = k;
            while k < v.len() && body(&sorted[k]) == b {
                k += 1;
            }
            *r = (start, k);
        }
        (sorted, pos, range)
    }
    let (torques, torque_pos, torque_range) = by_body(torques, |t| t.body, nb);
    let n_torques = torque_range.last().map_or(0, |r| r.1);
    let lumped_torques = torques[..n_torques]
        .iter()
        .enumerate()
        .filter_map(|(ti, t)| shafts[t.shaft].via.map(|g| (ti, g)))
        .collect();
    let (grounds, ground_pos, ground_range) = by_body(grounds, |g| g.body, nb);
    let mut shaft_body = [0usize; MAX_SHAFTS];
    let mut shaft_gain = [0.0; MAX_SHAFTS];
    for (k, sh) in shafts.iter().enumerate() {
        shaft_body[k] = sh.body;
        shaft_gain[k] = sh.gain;
    }
    let mut st = PlantState {
        dt,
        shaft_body,
        shaft_gain,
        speed: [0.0; MAX_SHAFTS],
        start_speed: [0.0; MAX_SHAFTS],
        n_bodies: nb,
        n_torques,
        n_grounds: ground_range.last().map_or(0, |r| r.1),
        shafts,
        torques,
        grounds,
        inertias: l.inertias,
        gears,
        composites,
        torque_pos,

        ground_pos,
        ground_range,
        lumped_torques,
        h: 0.0,
        inv_h: 0.0,
        quasi: Quasi::default(),
        gears_version: 0,
        dc: Dc {
            source: l.dc_source.is_some(),
            ..Dc::default()
        },
        brake_taken: 0.0,
        kinetic_id,
        loaded_version: u64::MAX,
        signals: (SignalId(0), 0),
    };
    st.load_gears();
    Ok(st)
}

/// The drivetrain's gear inputs (its torques and ground frictions were summed as the
/// components set them, in their order).
#[inline(always)]
fn load_inputs(st: &mut PlantState) {
    st.load_gears();
}

/// Splits the drivetrain's results back onto the contributions.
#[inline(always)]
fn unpack(st: &mut PlantState) {
    let h = st.h;
    for (b, &(s, e)) in st.ground_range.iter().enumerate() {
        if s == e {
            continue;
        }
        let (gt, gw) = st.dt.ground_out(b);
        let ground = -gw;
        let gt = gt.abs();
        let cap = st.dt.inputs.ground[b];
        let inv_cap = if cap > 0.0 { 1.0 / cap } else { 0.0 };
        let per_cap = ground * inv_cap;
        let slots = &mut st.grounds[s..e];
        let mut rest = ground;
        let mut rem = slots.len() - 1;
        let mut has_rem = false;
        for (k, g) in slots.iter_mut().enumerate() {
            g.torque = gt * g.cap * inv_cap;
            if g.remainder {
                rem = k;
                has_rem = true;
            } else {
                g.work = g.cap * per_cap;
                rest -= g.work;
            }
        }
        // The remainder (rolling resistance) takes what the others' shares leave; without
        // one, the rounding rest goes to the last contribution.
        if has_rem {
            slots[rem].work = rest;
        } else {
            slots[rem].work += rest;
        }
    }
    for (ci, c) in st.composites.iter().enumerate() {
        let (t_in, t_out, loss) = st.dt.gear_out(ci);
        if c.parts.len() == 1 {
            st.gears[c.parts[0]].out = (t_in, t_out, loss);
        } else {
            let p0 = &st.gears[c.parts[0]].input;
            let e0 = if t_in >= 0.0 {
                p0.efficiency
            } else {
                1.0 / p0.efficiency
            };
            let mid = t_in * p0.ratio * e0;
            let l0 = loss * c.share;
            st.gears[c.parts[0]].out = (t_in, mid, l0);
            st.gears[c.parts[1]].out = (mid, t_out, loss - l0);
        }
    }
    // Fixed gears a lumped torque passes: that torque's loss in them.
    if st.lumped_torques.is_empty() {
        return;
    }
    for &(_, g) in &st.lumped_torques {
        if st.gears[g].dt.is_none() {
            st.gears[g].out = (0.0, 0.0, 0.0);
        }
    }
    for &(ti, g) in &st.lumped_torques {
        let t = &st.torques[ti];
        let sh = &st.shafts[t.shaft];
        let wm = 0.5 * (st.start_speed[sh.body] + st.speed[sh.body]);
        st.gears[g].out.2 += (t.value * sh.gain - t.at_body) * wm * h;
    }
}
