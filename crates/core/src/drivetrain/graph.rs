//! The general drivetrain solver: any graph of bodies and couplings (see the module above).
//!
//! # One step
//! With the **structure** fixed — which gears are engaged, which friction elements are stuck,
//! which bodies are pinned, which way power flows through each mesh, which side of its
//! backlash each compliant shaft is on — the step is linear: unknown end speeds `ω⁺` and
//! constraint reactions `λ` solve
//! ```text
//!   K·ω⁺ = r + H·λ,    G·ω⁺ = 0,    K = J/h + S (springs),    r = J·ω/h + known torques
//! ```
//! where the rows of `G` are the rigid constraints (`ω_a − i·ω_b`, `ω_s + k·ω_r − (1+k)·ω_c`,
//! `ω_k` for a pinned body) and the columns of `H` the torques their reactions apply (with the
//! mesh efficiencies in them, so `H ≠ Gᵀ`). Eliminating `λ`:
//! `λ = Λ·r` with `Λ = −(G·P·H)⁻¹·G·P`, `P = K⁻¹`, and `ω⁺ = R·r` with `R = P + P·H·Λ`.
//! `R` and `Λ` depend on the structure, the inertias, the gear ratios and the step only, so
//! they are formed once per structure (per island: block by block) and kept in a small cache;
//! a step whose structure has not changed costs two small matrix–vector products per island.
//!
//! # The active-set iteration
//! After each solve every element is checked against what it assumed (a stuck element's
//! torque within its capacity, a slipping one's slip not crossing zero, a pinned body's
//! reaction within its ground friction, a mesh's power flowing the assumed way, a shaft on the
//! assumed side of its gap); inconsistent ones switch and the step is solved again. Switches
//! back and forth within one step are bounded, so the iteration always ends.
//!
//! A constraint that the others already imply (a clutch across two members a locked gear set
//! already holds together) makes `G·P·H` singular: it is found by the pivoting and dropped for
//! that structure (its reaction is then carried by the others).
//!
//! # The hot path
//! A step whose structure is cached touches only flat arrays: each friction element and
//! shaft is copied at construction into a small record of body indices (a brake's ground is
//! the extra body `n`, whose speed stays zero, so the slip of a clutch and of a brake is the
//! same expression), and each cached structure keeps `R` and `Λ` full-width (zeros outside
//! a constraint's island); up to six rows and six columns column by column, so a product
//! walks the columns and sums a few rows at once as independent lanes, larger ones row by
//! row. Either way each row is summed in column order: the arithmetic is the block-wise one
//! term for term (the added terms are exact zeros).
//! A drivetrain of two to six bodies steps through its own copy of the step whose body count
//! is a constant (its per-body loops unroll); others take the copy that reads the count.

use super::dense;
use super::{GearInput, Inputs, Outputs, Topology};
use crate::driveline::FrictionState;

#[inline]
fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Most switches of one element within a step before the iteration accepts it as it is.
const MAX_FLIPS: u8 = 3;
/// Most solves per step.
const MAX_ITERATIONS: u32 = 24;
/// Structures kept in the cache.
const CACHE: usize = 6;
/// Body slots of the per-step arrays: every body and, last, the ground (so a drivetrain has
/// at most `BODY_SLOTS − 1` bodies; [`Topology::validate`] says so).
pub(super) const BODY_SLOTS: usize = 64;
/// Slots of the per-friction-element arrays (the most friction elements a drivetrain has).
pub(super) const FRICTION_SLOTS: usize = 64;
/// The most gears and the most planetary sets a drivetrain has.
pub(super) const GEAR_SLOTS: usize = 64;
pub(super) const PLANET_SLOTS: usize = 64;
/// Slots of the constraint reactions: every gear, friction element, body and planetary set
/// at once fits (64 + 64 + 63 + 64 < 256).
const CON_SLOTS: usize = 256;

/// A body index masked to the slots (a power of two: no bounds check; indices are checked
/// against the counts once, in [`Topology::validate`]).
#[inline(always)]
fn bi(i: usize) -> usize {
    i & (BODY_SLOTS - 1)
}

/// A friction element's index masked to its slots.
#[inline(always)]
fn fx(i: usize) -> usize {
    i & (FRICTION_SLOTS - 1)
}

/// A constraint's row masked to the reaction slots.
#[inline(always)]
fn cx(i: usize) -> usize {
    i & (CON_SLOTS - 1)
}

/// A gear's (or planetary set's) index masked to its slots.
#[inline(always)]
fn gx(i: usize) -> usize {
    i & (GEAR_SLOTS - 1)
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
enum FMode {
    #[default]
    Open,
    /// Stuck.
    Locked,
    /// Slipping with this torque taken from `a`.
    Slip(f64),
}

#[derive(Debug, Clone, Copy, PartialEq, Default)]
enum GMode {
    #[default]
    None,
    Pinned,
    Slide(f64),
}

/// A constraint of a structure.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Con {
    Gear(usize),
    Friction(usize),
    Pin(usize),
    Planet(usize),
}

/// The sparse row of `G` and column of `H` of one constraint: (body, g, h) entries, count.
type ConEntries = ([(usize, f64, f64); 3], usize);

/// A friction element as the step reads it. A brake's `b` is the ground body `n`.
#[derive(Debug, Clone, Copy, Default)]
struct Fric {
    a: usize,
    b: usize,
    ratio: f64,
    efficiency: f64,
    grounded: bool,
    /// Between two shafts with losses: the power's direction is part of the structure.
    directed: bool,
}

/// A compliant shaft as the step reads it.
#[derive(Debug, Clone, Copy)]
struct Shaft {
    a: usize,
    b: usize,
    stiffness: f64,
    damping: f64,
    backlash: f64,
    /// Half the backlash gap, rad.
    half: f64,
    /// The trapezoidal step's torque per unit end-speed difference: `k·h/4 + c/2`.
    kd: f64,
}

/// One island of a structure being built: its bodies and constraints and the dense `R`, `Λ`.
#[derive(Debug, Clone, Default)]
struct Block {
    bodies: Vec<usize>,
    /// Indices into `Entry::cons` (redundant ones left out).
    cons: Vec<usize>,
    r: Vec<f64>,
    lam: Vec<f64>,
}

#[derive(Debug, Clone, Default)]
struct Entry {
    structure: Vec<u64>,
    version: u64,
    cons: Vec<Con>,
    /// `R` over all bodies, `n × n` (zero between islands), laid out as [`at`] says.
    rm: Vec<f64>,
    /// `Λ` over all bodies, a row per constraint (a redundant constraint's row is zero: it
    /// carries nothing), laid out as [`at`] says.
    lm: Vec<f64>,
    /// Last use (for the least-recently-used replacement).
    used: u64,
    /// The constraints by kind, in the order of `cons`: (row of `Λ`, index of the item).
    gear_rows: Vec<(usize, usize)>,
    fric_rows: Vec<(usize, usize)>,
    pin_rows: Vec<(usize, usize)>,
    planet_rows: Vec<(usize, usize)>,
}

/// State and scratch of the general solver.
#[derive(Debug, Clone)]
pub struct GraphSolver {
    /// Bodies, friction elements.
    n: usize,
    nf: usize,
    pub(super) inertia: [f64; BODY_SLOTS],
    /// Every body's speed and, after the last body, the ground's (always zero).
    pub(super) speed: [f64; BODY_SLOTS],
    pub(super) twist: Vec<f64>,
    pub(super) pinned: [bool; BODY_SLOTS],
    pub(super) friction_state: [FrictionState; FRICTION_SLOTS],
    fric: [Fric; FRICTION_SLOTS],
    shafts: Vec<Shaft>,
    /// Each gear's two bodies.
    gear_ends: Vec<(usize, usize)>,
    /// Each fluid coupling's two bodies.
    fluid_ends: Vec<(usize, usize)>,
    /// Offsets of the items in the structure vector ([`GraphSolver::encode`]).
    offsets: [usize; 4],
    locked: [bool; FRICTION_SLOTS],
    gear_fwd: [bool; GEAR_SLOTS],
    fric_fwd: [bool; FRICTION_SLOTS],
    planet_fwd: [bool; PLANET_SLOTS],
    spring_state: Vec<i8>,
    version: u64,
    h: f64,
    last_gears: Vec<GearInput>,
    cache: Vec<Entry>,
    clock: u64,
    // Per-step scratch (sized once).
    fmode: [FMode; FRICTION_SLOTS],
    /// Stuck within this step (not re-stuck after a break in the same step).
    newly: [bool; FRICTION_SLOTS],
    gmode: [GMode; BODY_SLOTS],
    /// The bodies with ground friction this step, `ng` of them (every other body's ground
    /// mode is `None` and it is not pinned).
    gact: [usize; BODY_SLOTS],
    ng: usize,
    flips: Vec<u8>,
    /// Whether an element switched within this step (its `flips` are cleared at the next).
    flipped: bool,
    /// Switched by the current check's constraint pass (friction elements, then bodies): an
    /// element that just broke away or unpinned is not judged again on the speeds of the
    /// solve that held it.
    switched: Vec<bool>,
    /// The modes packed two bits an item ([`GraphSolver::encode`]): a cache probe compares a
    /// word or two.
    structure: Vec<u64>,
    /// Friction elements with capacity this step, `na` of them (the others are open and
    /// stay open).
    active: [usize; FRICTION_SLOTS],
    na: usize,
    /// The entry the last step ended on (looked at first).
    last_entry: usize,
    /// Whether `structure` and `last_entry` describe the modes the last step ended with
    /// (false until a step ran, and after the modes were reset by hand).
    ended_on_entry: bool,
    /// Right-hand side.
    r: [f64; BODY_SLOTS],
    /// End-of-step speeds; the ground's stays zero.
    w_end: [f64; BODY_SLOTS],
    /// Mid-step speeds (the energies' speeds), filled by the commit.
    w_mid: [f64; BODY_SLOTS],
    /// Each constraint's reaction, by its row in the structure.
    lambda: [f64; CON_SLOTS],
    spring_t0: Vec<f64>,
}

impl GraphSolver {
    pub(super) fn new(t: &Topology) -> Self {
        let n = t.bodies.len();
        let items = t.gears.len() + t.frictions.len() + n + t.planetaries.len() + t.springs.len();
        let mut fric = [Fric::default(); FRICTION_SLOTS];
        for (slot, f) in fric.iter_mut().zip(&t.frictions) {
            *slot = Fric {
                a: f.a.0,
                b: f.b.map_or(n, |b| b.0),
                ratio: f.ratio,
                efficiency: f.efficiency,
                grounded: f.b.is_none(),
                directed: f.b.is_some() && f.efficiency != 1.0,
            };
        }
        let mut inertia = [0.0; BODY_SLOTS];
        for (j, b) in inertia.iter_mut().zip(&t.bodies) {
            *j = b.1;
        }
        let shafts = t
            .springs
            .iter()
            .map(|s| Shaft {
                a: s.a.0,
                b: s.b.0,
                stiffness: s.stiffness,
                damping: s.damping,
                backlash: s.backlash,
                half: 0.5 * s.backlash,
                kd: 0.25 * s.stiffness * 0.0 + 0.5 * s.damping,
            })
            .collect();
        let g = t.gears.len();
        let f = g + t.frictions.len();
        let b = f + n;
        let p = b + t.planetaries.len();
        Self {
            n,
            nf: t.frictions.len(),
            inertia,
            speed: [0.0; BODY_SLOTS],
            twist: vec![0.0; t.springs.len()],
            pinned: [false; BODY_SLOTS],
            friction_state: [FrictionState::Open; FRICTION_SLOTS],
            fric,
            shafts,
            gear_ends: t.gears.iter().map(|g| (g.a.0, g.b.0)).collect(),
            fluid_ends: t.fluids.iter().map(|f| (f.a.0, f.b.0)).collect(),
            offsets: [g, f, b, p],
            locked: [false; FRICTION_SLOTS],
            gear_fwd: [true; GEAR_SLOTS],
            fric_fwd: [true; FRICTION_SLOTS],
            planet_fwd: [true; PLANET_SLOTS],
            spring_state: t
                .springs
                .iter()
                .map(|s| if s.backlash > 0.0 { 0 } else { 1 })
                .collect(),
            version: 0,
            h: 0.0,
            last_gears: vec![GearInput::default(); t.gears.len()],
            cache: Vec::new(),
            clock: 0,
            fmode: [FMode::Open; FRICTION_SLOTS],
            newly: [false; FRICTION_SLOTS],
            gmode: [GMode::None; BODY_SLOTS],
            gact: [0; BODY_SLOTS],
            ng: 0,
            flips: vec![0; items],
            flipped: false,
            switched: vec![false; t.frictions.len() + n],
            structure: vec![0; items.div_ceil(32).max(1)],
            active: [0; FRICTION_SLOTS],
            na: 0,
            last_entry: 0,
            ended_on_entry: false,
            r: [0.0; BODY_SLOTS],
            w_end: [0.0; BODY_SLOTS],
            w_mid: [0.0; BODY_SLOTS],
            lambda: [0.0; CON_SLOTS],
            spring_t0: vec![0.0; t.springs.len()],
        }
    }

    pub(super) fn set_inertia(&mut self, k: usize, j: f64) {
        if self.inertia[k] != j {
            self.inertia[k] = j;
            self.version += 1;
        }
    }

    pub(super) fn kinetic_energy(&self) -> f64 {
        match self.n {
            2 => self.kinetic_energy_n::<2>(),
            3 => self.kinetic_energy_n::<3>(),
            4 => self.kinetic_energy_n::<4>(),
            5 => self.kinetic_energy_n::<5>(),
            6 => self.kinetic_energy_n::<6>(),
            _ => self.kinetic_energy_n::<0>(),
        }
    }

    /// `Σ ½·J·ω²` in body order (`N` as for [`GraphSolver::step_n`]).
    #[inline(always)]
    fn kinetic_energy_n<const N: usize>(&self) -> f64 {
        let n = self.bodies::<N>();
        let mut e = 0.0;
        for (j, w) in self.inertia[..n].iter().zip(&self.speed[..n]) {
            e += 0.5 * j * w * w;
        }
        e
    }

    pub(super) fn spring_energy(&self) -> f64 {
        self.shafts
            .iter()
            .zip(&self.twist)
            .map(|(s, &x)| {
                let e = (x.abs() - s.half).max(0.0);
                0.5 * s.stiffness * e * e
            })
            .sum()
    }

    /// Forgets the modes' history (after speeds were set by hand).
    pub(super) fn reset_modes(&mut self) {
        self.locked.iter_mut().for_each(|x| *x = false);
        self.pinned.iter_mut().for_each(|x| *x = false);
        self.ended_on_entry = false;
    }

    /// Encodes the current modes as the structure vector: two bits an item (gears: 0 open,
    /// 1 forwards, 2 backwards; frictions: 0 not stuck, 1/2 stuck forwards/backwards; bodies:
    /// 1 pinned; planetary sets: 1/2 forwards/backwards; shafts: side of the gap + 1).
    fn encode(&mut self, inp: &Inputs) {
        #[inline(always)]
        fn put(words: &mut [u64], i: usize, v: u8) {
            words[i >> 5] |= u64::from(v) << ((i & 31) * 2);
        }
        let [og, of, ob, op] = self.offsets;
        let w = &mut self.structure;
        w.fill(0);
        for (gi, (g, &fwd)) in inp.gears.iter().zip(&self.gear_fwd).enumerate() {
            if g.engaged {
                put(w, gi, if fwd { 1 } else { 2 });
            }
        }
        for &fi in &self.active[..self.na] {
            if matches!(self.fmode[fi], FMode::Locked) {
                put(w, og + fi, if self.fric_fwd[fi] { 1 } else { 2 });
            }
        }
        for &k in &self.gact[..self.ng] {
            if matches!(self.gmode[bi(k)], GMode::Pinned) {
                put(w, of + k, 1);
            }
        }
        for (pi, &fwd) in self.planet_fwd[..op - ob].iter().enumerate() {
            put(w, ob + pi, if fwd { 1 } else { 2 });
        }
        for (si, &st) in self.spring_state.iter().enumerate() {
            put(w, op + si, (st + 1) as u8);
        }
    }

    /// The cache entry of the current structure (built if missing).
    fn entry(&mut self, t: &Topology, inp: &Inputs) -> usize {
        self.clock += 1;
        let (version, structure) = (self.version, &self.structure);
        let hit = |e: &Entry| {
            e.version == version && e.structure.iter().zip(structure).all(|(a, b)| a == b)
        };
        let last = self.last_entry;
        let found = if self.cache.get(last).is_some_and(hit) {
            Some(last)
        } else {
            self.cache.iter().position(hit)
        };
        if let Some(i) = found {
            self.cache[i].used = self.clock;
            self.last_entry = i;
            return i;
        }
        let e = self.build(t, inp);
        self.last_entry = if self.cache.len() < CACHE {
            self.cache.push(e);
            self.cache.len() - 1
        } else {
            let (i, _) = self
                .cache
                .iter()
                .enumerate()
                .min_by_key(|(_, e)| e.used)
                .unwrap_or((0, &self.cache[0]));
            self.cache[i] = e;
            i
        };
        self.last_entry
    }

    /// Sparse row of `G` and column of `H` of a constraint: (body, g, h) entries.
    fn con_entries(&self, t: &Topology, inp: &Inputs, c: Con) -> ConEntries {
        let mut e = [(0, 0.0, 0.0); 3];
        let n = match c {
            Con::Gear(gi) => {
                let s = t.gears[gi];
                let g = inp.gears[gi];
                let eff = if self.gear_fwd[gi] {
                    g.efficiency
                } else {
                    1.0 / g.efficiency
                };
                e[0] = (s.a.0, 1.0, -1.0);
                e[1] = (s.b.0, -g.ratio, g.ratio * eff);
                2
            }
            Con::Friction(fi) => {
                let f = t.frictions[fi];
                e[0] = (f.a.0, 1.0, -1.0);
                match f.b {
                    Some(b) => {
                        let eff = if self.fric_fwd[fi] {
                            f.efficiency
                        } else {
                            1.0 / f.efficiency
                        };
                        e[1] = (b.0, -f.ratio, f.ratio * eff);
                        2
                    }
                    None => 1,
                }
            }
            Con::Pin(k) => {
                e[0] = (k, 1.0, 1.0);
                1
            }
            Con::Planet(pi) => {
                let p = t.planetaries[pi];
                let eff = if self.planet_fwd[pi] {
                    p.efficiency
                } else {
                    1.0 / p.efficiency
                };
                let ke = p.k * eff;
                e[0] = (p.sun.0, 1.0, 1.0);
                e[1] = (p.ring.0, p.k, ke);
                e[2] = (p.carrier.0, -(1.0 + p.k), -(1.0 + ke));
                3
            }
        };
        (e, n)
    }

    /// The trapezoidal coupling of shaft `si` in the current structure (zero inside the gap).
    fn spring_s(&self, si: usize) -> f64 {
        if self.spring_state[si] == 0 {
            0.0
        } else {
            self.shafts[si].kd
        }
    }

    /// Builds the cache entry of the current structure.
    fn build(&self, t: &Topology, inp: &Inputs) -> Entry {
        let n = self.n;
        let mut cons = Vec::new();
        for (gi, g) in inp.gears.iter().enumerate() {
            if g.engaged {
                cons.push(Con::Gear(gi));
            }
        }
        for fi in 0..t.frictions.len() {
            if matches!(self.fmode[fi], FMode::Locked) {
                cons.push(Con::Friction(fi));
            }
        }
        for k in 0..n {
            if self.gmode[k] == GMode::Pinned {
                cons.push(Con::Pin(k));
            }
        }
        for pi in 0..t.planetaries.len() {
            cons.push(Con::Planet(pi));
        }
        // Islands: union-find over constraints and springs in contact.
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], mut x: usize) -> usize {
            while p[x] != x {
                p[x] = p[p[x]];
                x = p[x];
            }
            x
        }
        let join = |p: &mut Vec<usize>, a: usize, b: usize| {
            let (ra, rb) = (find(p, a), find(p, b));
            if ra != rb {
                p[ra.max(rb)] = ra.min(rb);
            }
        };
        let entries: Vec<ConEntries> = cons.iter().map(|&c| self.con_entries(t, inp, c)).collect();
        for (e, m) in &entries {
            for j in 1..*m {
                join(&mut parent, e[0].0, e[j].0);
            }
        }
        for (si, s) in self.shafts.iter().enumerate() {
            if self.spring_s(si) > 0.0 {
                join(&mut parent, s.a, s.b);
            }
        }
        let mut roots: Vec<usize> = Vec::new();
        let mut block_of = vec![0usize; n];
        for (k, bk) in block_of.iter_mut().enumerate() {
            let r = find(&mut parent, k);
            let b = match roots.iter().position(|&x| x == r) {
                Some(b) => b,
                None => {
                    roots.push(r);
                    roots.len() - 1
                }
            };
            *bk = b;
        }
        let mut blocks: Vec<Block> = vec![Block::default(); roots.len()];
        for (k, &b) in block_of.iter().enumerate() {
            blocks[b].bodies.push(k);
        }
        for (ci, (e, _)) in entries.iter().enumerate() {
            blocks[block_of[e[0].0]].cons.push(ci);
        }
        for b in &mut blocks {
            self.factor(b, &entries);
        }
        // Full-width rows; a constraint no block kept (redundant) keeps a zero row.
        let nc = cons.len();
        let mut rm = vec![0.0; n * n];
        let mut lm = vec![0.0; nc * n];
        for b in &blocks {
            let nb = b.bodies.len();
            for (i, &k) in b.bodies.iter().enumerate() {
                for (j, &kj) in b.bodies.iter().enumerate() {
                    rm[at(n, n, k, kj)] = b.r[i * nb + j];
                }
            }
            for (ci, &c) in b.cons.iter().enumerate() {
                for (j, &kj) in b.bodies.iter().enumerate() {
                    lm[at(nc, n, c, kj)] = b.lam[ci * nb + j];
                }
            }
        }
        let mut rows: [Vec<(usize, usize)>; 4] = Default::default();
        for (ci, &c) in cons.iter().enumerate() {
            let (kind, item) = match c {
                Con::Gear(gi) => (0, gi),
                Con::Friction(fi) => (1, fi),
                Con::Pin(k) => (2, k),
                Con::Planet(pi) => (3, pi),
            };
            rows[kind].push((ci, item));
        }
        let [gear_rows, fric_rows, pin_rows, planet_rows] = rows;
        Entry {
            structure: self.structure.clone(),
            version: self.version,
            cons,
            rm,
            lm,
            used: self.clock,
            gear_rows,
            fric_rows,
            pin_rows,
            planet_rows,
        }
    }

    /// Forms `R` and `Λ` of one island, dropping redundant constraints.
    fn factor(&self, b: &mut Block, entries: &[ConEntries]) {
        let nb = b.bodies.len();
        let local = |k: usize| b.bodies.iter().position(|&x| x == k);
        let mut kmat = vec![0.0; nb * nb];
        for (i, &k) in b.bodies.iter().enumerate() {
            kmat[i * nb + i] = self.inertia[k] / self.h;
        }
        for (si, s) in self.shafts.iter().enumerate() {
            let sv = self.spring_s(si);
            if sv <= 0.0 {
                continue;
            }
            if let (Some(i), Some(j)) = (local(s.a), local(s.b)) {
                kmat[i * nb + i] += sv;
                kmat[j * nb + j] += sv;
                kmat[i * nb + j] -= sv;
                kmat[j * nb + i] -= sv;
            }
        }
        let mut p = kmat;
        if dense::invert(&mut p, nb).is_err() {
            // Cannot happen with positive inertias; keep the diagonal inverse.
            p = vec![0.0; nb * nb];
            for (i, &k) in b.bodies.iter().enumerate() {
                p[i * nb + i] = self.h / self.inertia[k];
            }
        }
        loop {
            let nc = b.cons.len();
            if nc == 0 {
                b.r = p.clone();
                b.lam = Vec::new();
                return;
            }
            let mut g = vec![0.0; nc * nb];
            let mut hm = vec![0.0; nb * nc];
            for (ci, &c) in b.cons.iter().enumerate() {
                let (e, m) = entries[c];
                for &(k, gv, hv) in &e[..m] {
                    if let Some(i) = local(k) {
                        g[ci * nb + i] += gv;
                        hm[i * nc + ci] += hv;
                    }
                }
            }
            let q = dense::mul(&p, &hm, nb, nb, nc);
            let mut a = dense::mul(&g, &q, nc, nb, nc);
            match dense::invert(&mut a, nc) {
                Ok(()) => {
                    let gp = dense::mul(&g, &p, nc, nb, nb);
                    let mut lam = dense::mul(&a, &gp, nc, nc, nb);
                    lam.iter_mut().for_each(|x| *x = -*x);
                    let ql = dense::mul(&q, &lam, nb, nc, nb);
                    b.r = p.iter().zip(&ql).map(|(x, y)| x + y).collect();
                    b.lam = lam;
                    return;
                }
                Err(row) => {
                    b.cons.remove(row);
                }
            }
        }
    }

    /// Advances one step (see the module doc).
    pub(super) fn step(&mut self, t: &Topology, inp: &Inputs, h: f64, out: &mut Outputs) {
        match self.n {
            2 => self.step_n::<2>(t, inp, h, out),
            3 => self.step_n::<3>(t, inp, h, out),
            4 => self.step_n::<4>(t, inp, h, out),
            5 => self.step_n::<5>(t, inp, h, out),
            6 => self.step_n::<6>(t, inp, h, out),
            _ => self.step_n::<0>(t, inp, h, out),
        }
    }

    /// The body count: `N`, or (`N = 0`) the drivetrain's own.
    #[inline(always)]
    fn bodies<const N: usize>(&self) -> usize {
        if N == 0 {
            self.n
        } else {
            N
        }
    }

    /// One step with `N` bodies (`N = 0`: any count). A drivetrain of a few bodies gets its
    /// own copy whose per-body loops have a constant trip count (unrolled); the arithmetic is
    /// the same, in the same order.
    #[inline(always)]
    fn step_n<const N: usize>(&mut self, t: &Topology, inp: &Inputs, h: f64, out: &mut Outputs) {
        let n = self.bodies::<N>();
        if self.h != h {
            self.h = h;
            self.version += 1;
            for s in &mut self.shafts {
                s.kd = 0.25 * s.stiffness * h + 0.5 * s.damping;
            }
        }
        if self.last_gears != inp.gears {
            self.last_gears.copy_from_slice(&inp.gears);
            self.version += 1;
            // A gear out of mesh carries nothing (engaged ones are written by the commit).
            for (o, g) in out.gears.iter_mut().zip(&inp.gears) {
                if !g.engaged {
                    *o = (0.0, 0.0, 0.0);
                }
            }
        }
        // Initial modes from the state at the start of the step. `same`: the structure the
        // last step ended on (a friction element stuck with capacity and a body pinned then
        // are exactly the ones stuck and pinned now; directions and shaft sides carry over).
        let mut same = self.ended_on_entry;
        self.na = 0;
        for (fi, &(kin, _)) in inp.frictions.iter().enumerate() {
            let i = fx(fi);
            self.newly[i] = false;
            if kin <= 0.0 {
                // Open for the whole step (its new state, set now: nothing reads it before
                // the step ends).
                same &= !self.locked[i];
                self.locked[i] = false;
                self.friction_state[i] = FrictionState::Open;
                self.fmode[i] = FMode::Open;
                out.frictions[fi] = (0.0, 0.0);
                continue;
            }
            self.active[fx(self.na)] = fi;
            self.na += 1;
            let mode = if self.locked[i] {
                FMode::Locked
            } else {
                let f = &self.fric[i];
                let slip = self.speed[bi(f.a)] - f.ratio * self.speed[bi(f.b)];
                if slip == 0.0 {
                    self.newly[i] = true;
                    FMode::Locked
                } else {
                    FMode::Slip(kin * sgn(slip))
                }
            };
            same &= matches!(mode, FMode::Locked) == self.locked[i];
            self.fmode[i] = mode;
        }
        // Only bodies with ground friction have a ground mode; one pinned at the last step's
        // end that has none now is no longer pinned (and the structure changed).
        for &k in &self.gact[..self.ng] {
            self.gmode[bi(k)] = GMode::None;
            out.ground_torque[k] = 0.0;
            out.ground_work[k] = 0.0;
        }
        self.ng = 0;
        for (k, &g) in inp.ground[..n].iter().enumerate() {
            let k = bi(k);
            if g <= 0.0 {
                if self.pinned[k] {
                    self.pinned[k] = false;
                    same = false;
                }
                continue;
            }
            let w = self.speed[k];
            let mode = if self.pinned[k] || w == 0.0 {
                GMode::Pinned
            } else {
                GMode::Slide(-g * sgn(w))
            };
            same &= matches!(mode, GMode::Pinned) == self.pinned[k];
            self.gmode[k] = mode;
            self.gact[bi(self.ng)] = k;
            self.ng += 1;
        }
        if self.flipped {
            self.flips.fill(0);
            self.flipped = false;
        }
        let inv_h = 1.0 / h;
        let mut iterations = 0;
        let mut ei;
        loop {
            iterations += 1;
            if iterations == 1 && same && self.cache[self.last_entry].version == self.version {
                // The structure of the last step's end: its entry, without encoding it again.
                self.clock += 1;
                ei = self.last_entry;
                self.cache[ei].used = self.clock;
            } else {
                self.encode(inp);
                ei = self.entry(t, inp);
            }
            self.solve::<N>(inp, ei, inv_h);
            let last = iterations >= MAX_ITERATIONS;
            if !self.check(t, inp, ei, h, last) {
                break;
            }
            if last {
                // Out of iterations: the element limits were enforced; solve once more.
                self.encode(inp);
                ei = self.entry(t, inp);
                self.solve::<N>(inp, ei, inv_h);
                break;
            }
        }
        out.iterations = iterations;
        self.ended_on_entry = true;
        self.commit::<N>(t, inp, ei, h, out);
    }

    /// Checks every element against what the solve assumed and switches the inconsistent
    /// ones; returns whether anything changed. On the `last` iteration only the limits are
    /// enforced (a stuck element over its capacity slips; nothing new sticks).
    ///
    /// Directions first: a reaction computed with a mesh's power flowing the wrong way is not
    /// the reaction of the consistent structure, so while any direction switches, no element
    /// is judged against its capacity on it (the next solve, with the directions right, does
    /// that).
    fn check(&mut self, t: &Topology, inp: &Inputs, ei: usize, h: f64, last: bool) -> bool {
        let [og, _, ob, op] = self.offsets;
        let mut changed = false;
        let nf = self.nf;
        let entry = &self.cache[ei];
        let lambda = &self.lambda;
        if !last {
            for &(row, gi) in &entry.gear_rows {
                let gi = gx(gi);
                let fwd = lambda[cx(row)] >= 0.0;
                if fwd != self.gear_fwd[gi] && self.flips[gi] < MAX_FLIPS {
                    self.gear_fwd[gi] = fwd;
                    self.flips[gi] += 1;
                    self.flipped = true;
                    changed = true;
                }
            }
            for &(row, fi) in &entry.fric_rows {
                let i = fx(fi);
                if self.fric[i].directed {
                    let fwd = lambda[cx(row)] >= 0.0;
                    if fwd != self.fric_fwd[i] && self.flips[og + fi] < MAX_FLIPS {
                        self.fric_fwd[i] = fwd;
                        self.flips[og + fi] += 1;
                        self.flipped = true;
                        changed = true;
                    }
                }
            }
            for &(row, pi) in &entry.planet_rows {
                let p = t.planetaries[pi];
                let (sun, carrier) = (bi(p.sun.0), bi(p.carrier.0));
                let rel = 0.5
                    * (self.speed[sun] - self.speed[carrier] + self.w_end[sun]
                        - self.w_end[carrier]);
                let power = lambda[cx(row)] * rel;
                let fwd = power <= 0.0;
                let pi = gx(pi);
                if fwd != self.planet_fwd[pi]
                    && power.abs() > 1e-9
                    && self.flips[ob + pi] < MAX_FLIPS
                {
                    self.planet_fwd[pi] = fwd;
                    self.flips[ob + pi] += 1;
                    self.flipped = true;
                    changed = true;
                }
            }
            if changed {
                return true;
            }
        }
        // `switched` is all false here (cleared below after any switch).
        for &(row, fi) in &entry.fric_rows {
            let lam = lambda[cx(row)];
            let i = fx(fi);
            let (kin, st) = inp.frictions[fi];
            let newly = self.newly[i];
            let limit = if self.locked[i] && !newly {
                st.max(kin)
            } else {
                kin
            };
            if lam.abs() > limit * (1.0 + 1e-12) {
                // A slip that would close within the step but cannot be held keeps
                // its direction; a held element breaks away in the direction of the
                // torque it was asked to carry.
                let f = &self.fric[i];
                let start_slip = self.speed[bi(f.a)] - f.ratio * self.speed[bi(f.b)];
                let dir = if newly && start_slip != 0.0 {
                    sgn(start_slip)
                } else {
                    sgn(lam)
                };
                self.fmode[i] = FMode::Slip(kin * dir);
                self.switched[fi] = true;
                changed = true;
            }
        }
        for &(row, k) in &entry.pin_rows {
            let lam = lambda[cx(row)];
            let g = inp.ground[k];
            if lam.abs() > g * (1.0 + 1e-12) {
                self.gmode[bi(k)] = GMode::Slide(g * sgn(lam));
                self.switched[nf + k] = true;
                changed = true;
            }
        }
        let any_switched = changed;
        if last {
            if any_switched {
                self.switched.fill(false);
            }
            return changed;
        }
        for &fi in &self.active[..self.na] {
            let i = fx(fi);
            if let FMode::Slip(tq) = self.fmode[i] {
                let f = &self.fric[i];
                let end_slip = self.w_end[bi(f.a)] - f.ratio * self.w_end[bi(f.b)];
                if end_slip * sgn(tq) <= 0.0 && !self.newly[i] && !self.switched[fi] {
                    self.fmode[i] = FMode::Locked;
                    self.newly[i] = true;
                    changed = true;
                }
            }
        }
        for &k in &self.gact[..self.ng] {
            let kk = bi(k);
            if let GMode::Slide(tq) = self.gmode[kk] {
                // Sliding friction opposes the motion: the motion's direction is −sign(tq).
                if self.w_end[kk] * sgn(tq) >= 0.0 && !self.switched[nf + k] {
                    self.gmode[kk] = GMode::Pinned;
                    changed = true;
                }
            }
        }
        for (si, s) in self.shafts.iter().enumerate() {
            if s.backlash <= 0.0 || self.flips[op + si] >= MAX_FLIPS {
                continue;
            }
            let (a, b) = (bi(s.a), bi(s.b));
            let dw = self.speed[a] - self.speed[b];
            let dw1 = self.w_end[a] - self.w_end[b];
            let mid = self.twist[si] + 0.25 * h * (dw + dw1);
            let torque = self.spring_t0[si] + s.kd * dw1;
            let cur = self.spring_state[si];
            // In contact the shaft can only push: a contact whose torque would pull separates.
            let state = if cur != 0 && torque * f64::from(cur) < 0.0 {
                0
            } else if mid > s.half {
                1
            } else if mid < -s.half {
                -1
            } else {
                0
            };
            if state != cur {
                self.spring_state[si] = state;
                self.flips[op + si] += 1;
                self.flipped = true;
                changed = true;
            }
        }
        if any_switched {
            self.switched.fill(false);
        }
        changed
    }

    /// Known torques and the right-hand side, then `ω⁺ = R·r`, `λ = Λ·r`.
    #[inline(always)]
    fn solve<const N: usize>(&mut self, inp: &Inputs, ei: usize, inv_h: f64) {
        let n = self.bodies::<N>();
        for (k, &tq) in inp.torque[..n].iter().enumerate() {
            let k = bi(k);
            self.r[k] = self.inertia[k] * self.speed[k] * inv_h + tq;
        }
        for &k in &self.gact[..self.ng] {
            let k = bi(k);
            if let GMode::Slide(g) = self.gmode[k] {
                self.r[k] += g;
            }
        }
        for &fi in &self.active[..self.na] {
            let i = fx(fi);
            if let FMode::Slip(tq) = self.fmode[i] {
                let f = &self.fric[i];
                self.r[bi(f.a)] -= tq;
                if !f.grounded {
                    let e = if tq >= 0.0 {
                        f.efficiency
                    } else {
                        1.0 / f.efficiency
                    };
                    self.r[bi(f.b)] += f.ratio * e * tq;
                }
            }
        }
        for (&(a, b), &(ta, tb)) in self.fluid_ends.iter().zip(&inp.fluids) {
            self.r[bi(a)] += ta;
            self.r[bi(b)] += tb;
        }
        if !self.shafts.is_empty() {
            for (((s, &st), t0out), &tw) in self
                .shafts
                .iter()
                .zip(&self.spring_state)
                .zip(self.spring_t0.iter_mut())
                .zip(&self.twist)
            {
                let (a, b) = (bi(s.a), bi(s.b));
                let t0 = if st == 0 {
                    0.0
                } else {
                    let half = if s.backlash > 0.0 {
                        s.half * f64::from(st)
                    } else {
                        0.0
                    };
                    let dw = self.speed[a] - self.speed[b];
                    s.stiffness * (tw - half) + s.kd * dw
                };
                *t0out = t0;
                self.r[a] -= t0;
                self.r[b] += t0;
            }
        }
        let e = &self.cache[ei];
        let rhs = &self.r[..n];
        mat_vec(&e.rm, rhs, &mut self.w_end[..n]);
        mat_vec(&e.lm, rhs, &mut self.lambda[..e.cons.len()]);
    }

    /// Energies with mid-step speeds, then the new state.
    #[inline(always)]
    fn commit<const N: usize>(
        &mut self,
        t: &Topology,
        inp: &Inputs,
        ei: usize,
        h: f64,
        out: &mut Outputs,
    ) {
        let n = self.bodies::<N>();
        // Every body's and the ground's (zero).
        for (k, (ew, &tq)) in out.external_work[..n]
            .iter_mut()
            .zip(&inp.torque[..n])
            .enumerate()
        {
            let k = bi(k);
            let w = 0.5 * (self.speed[k] + self.w_end[k]);
            self.w_mid[k] = w;
            *ew = tq * w * h;
        }
        self.w_mid[bi(n)] = 0.5 * (self.speed[bi(n)] + self.w_end[bi(n)]);
        let wm = &self.w_mid;
        // A pinned body's ground torque and work are its reaction's (below); a body without
        // ground friction has none (zeroed by the step).
        for &k in &self.gact[..self.ng] {
            if let GMode::Slide(tq) = self.gmode[bi(k)] {
                out.ground_torque[k] = tq;
                out.ground_work[k] = tq * wm[bi(k)] * h;
            }
        }
        // Every engaged gear and every friction element with capacity is written below; the
        // others were zeroed by the step.
        let entry = &self.cache[ei];
        let lambda = &self.lambda;
        for &(row, gi) in &entry.gear_rows {
            let lam = lambda[cx(row)];
            let (a, b) = self.gear_ends[gi];
            let g = inp.gears[gi];
            let e = if self.gear_fwd[gx(gi)] {
                g.efficiency
            } else {
                1.0 / g.efficiency
            };
            let tout = g.ratio * e * lam;
            let loss = (lam * wm[bi(a)] - tout * wm[bi(b)]) * h;
            out.gears[gi] = (lam, tout, loss);
        }
        for &(row, fi) in &entry.fric_rows {
            out.frictions[fi].0 = lambda[cx(row)];
        }
        for &(row, k) in &entry.pin_rows {
            let lam = lambda[cx(row)];
            out.ground_torque[k] = lam;
            out.ground_work[k] = lam * wm[bi(k)] * h;
        }
        for &(row, pi) in &entry.planet_rows {
            let lam = lambda[cx(row)];
            let p = t.planetaries[pi];
            let e = if self.planet_fwd[gx(pi)] {
                p.efficiency
            } else {
                1.0 / p.efficiency
            };
            let tau = [lam, lam * p.k * e, -lam * (1.0 + p.k * e)];
            let loss = -(tau[0] * wm[bi(p.sun.0)]
                + tau[1] * wm[bi(p.ring.0)]
                + tau[2] * wm[bi(p.carrier.0)])
                * h;
            out.planetaries[pi] = (tau, loss);
        }
        if !self.shafts.is_empty() {
            for (((s, &st), (o, tw)), &t0) in self
                .shafts
                .iter()
                .zip(&self.spring_state)
                .zip(out.springs.iter_mut().zip(self.twist.iter_mut()))
                .zip(&self.spring_t0)
            {
                let (a, b) = (bi(s.a), bi(s.b));
                let (dw, dw1) = (self.speed[a] - self.speed[b], self.w_end[a] - self.w_end[b]);
                let tq = if st == 0 { 0.0 } else { t0 + s.kd * dw1 };
                let dwm = 0.5 * (dw + dw1);
                let damping = if st == 0 {
                    0.0
                } else {
                    s.damping * dwm * dwm * h
                };
                *o = (tq, tq * dwm * h, damping);
                *tw += dwm * h;
            }
        }
        for ((o, &(a, b)), &(ta, tb)) in
            out.fluids.iter_mut().zip(&self.fluid_ends).zip(&inp.fluids)
        {
            *o = -(ta * wm[bi(a)] + tb * wm[bi(b)]) * h;
        }
        // New state (the friction elements without capacity were set open by the step).
        for &k in &self.gact[..self.ng] {
            let k = bi(k);
            self.pinned[k] = matches!(self.gmode[k], GMode::Pinned);
        }
        // Element-wise: for a few bodies a `memcpy` call costs more.
        for (w, &w1) in self.speed[..n].iter_mut().zip(&self.w_end[..n]) {
            *w = w1;
        }
        // Each friction element with capacity: its torque and loss, its state, and (stuck)
        // exactly zero slip (rounding must not creep).
        for &fi in &self.active[..self.na] {
            let i = fx(fi);
            let f = self.fric[i];
            let o = &mut out.frictions[fi];
            let (tin, stuck) = match self.fmode[i] {
                FMode::Slip(tq) => (tq, false),
                FMode::Locked => (o.0, true),
                FMode::Open => (0.0, false),
            };
            let loss = if f.grounded {
                (tin * wm[bi(f.a)] - 0.0) * h
            } else {
                let e = if tin >= 0.0 {
                    f.efficiency
                } else {
                    1.0 / f.efficiency
                };
                let tout = f.ratio * e * tin;
                (tin * wm[bi(f.a)] - tout * wm[bi(f.b)]) * h
            };
            *o = (tin, loss);
            self.locked[i] = stuck;
            self.friction_state[i] = if stuck {
                FrictionState::Locked
            } else {
                FrictionState::Slipping
            };
            if stuck {
                if f.grounded {
                    self.speed[bi(f.a)] = 0.0;
                } else if f.ratio == 1.0 {
                    self.speed[bi(f.a)] = self.speed[bi(f.b)];
                }
            }
        }
        for &k in &self.gact[..self.ng] {
            let k = bi(k);
            if self.pinned[k] {
                self.speed[k] = 0.0;
            }
        }
    }
}

/// Whether a `rows × cols` matrix is stored column by column (small ones, whose products
/// [`mat_vec`] unrolls over both counts) or row by row.
#[inline(always)]
fn by_columns(rows: usize, cols: usize) -> bool {
    rows <= 6 && cols <= 6
}

/// Where `M[i][j]` of a `rows × cols` matrix is stored.
#[inline(always)]
fn at(rows: usize, cols: usize, i: usize, j: usize) -> usize {
    if by_columns(rows, cols) {
        j * rows + i
    } else {
        i * cols + j
    }
}

/// `y = M·x` for `M` of `y.len()` rows and `x.len()` columns laid out as [`at`] says. Each
/// row is summed in column order, as a plain loop over the row sums it, in either layout (so
/// the layout changes no result). A small matrix is walked column by column with both counts
/// constants of the loops (unrolled; a few rows at once are independent lanes); a larger one
/// row by row, unrolled over up to ten columns.
#[inline(always)]
fn mat_vec(m: &[f64], x: &[f64], y: &mut [f64]) {
    if by_columns(y.len(), x.len()) {
        macro_rules! rows {
            ($c:literal: $($r:literal),*) => {
                match y.len() {
                    $( $r => return mat_vec_cols::<$c, $r>(m, x, y), )*
                    _ => {}
                }
            };
        }
        match x.len() {
            1 => rows!(1: 1, 2, 3, 4, 5, 6),
            2 => rows!(2: 1, 2, 3, 4, 5, 6),
            3 => rows!(3: 1, 2, 3, 4, 5, 6),
            4 => rows!(4: 1, 2, 3, 4, 5, 6),
            5 => rows!(5: 1, 2, 3, 4, 5, 6),
            6 => rows!(6: 1, 2, 3, 4, 5, 6),
            _ => {}
        }
        // No rows, or no columns (all zero).
        y.fill(0.0);
        return;
    }
    match x.len() {
        1 => mat_vec_rows::<1>(m, x, y),
        2 => mat_vec_rows::<2>(m, x, y),
        3 => mat_vec_rows::<3>(m, x, y),
        4 => mat_vec_rows::<4>(m, x, y),
        5 => mat_vec_rows::<5>(m, x, y),
        6 => mat_vec_rows::<6>(m, x, y),
        7 => mat_vec_rows::<7>(m, x, y),
        8 => mat_vec_rows::<8>(m, x, y),
        9 => mat_vec_rows::<9>(m, x, y),
        10 => mat_vec_rows::<10>(m, x, y),
        w if w > 0 => {
            for (yi, row) in y.iter_mut().zip(m.chunks_exact(w)) {
                let mut acc = 0.0;
                for (a, xj) in row.iter().zip(x) {
                    acc += a * xj;
                }
                *yi = acc;
            }
        }
        _ => y.fill(0.0),
    }
}

/// `C` columns and `R` rows, stored column by column.
#[inline(always)]
fn mat_vec_cols<const C: usize, const R: usize>(m: &[f64], x: &[f64], y: &mut [f64]) {
    let (Some(x), Some(y)) = (x.first_chunk::<C>(), y.first_chunk_mut::<R>()) else {
        return;
    };
    let (cols, _) = m.as_chunks::<R>();
    let Some(cols) = cols.first_chunk::<C>() else {
        return;
    };
    let mut acc = [0.0; R];
    for j in 0..C {
        for i in 0..R {
            acc[i] += cols[j][i] * x[j];
        }
    }
    *y = acc;
}

/// `N` columns, any number of rows, stored row by row.
#[inline(always)]
fn mat_vec_rows<const N: usize>(m: &[f64], x: &[f64], y: &mut [f64]) {
    let Some(x) = x.first_chunk::<N>() else {
        return;
    };
    let (rows, _) = m.as_chunks::<N>();
    for (yi, row) in y.iter_mut().zip(rows) {
        let mut acc = 0.0;
        for j in 0..N {
            acc += row[j] * x[j];
        }
        *yi = acc;
    }
}

#[cfg(test)]
mod tests {
    use super::{at, mat_vec};
    use proptest::prelude::*;

    proptest! {
        /// Either layout, any size: each row is the plain left-to-right sum of its products,
        /// to the last bit (the layout and the unrolling change no result).
        #[test]
        fn products_sum_each_row_in_column_order(
            rows in 0usize..13,
            cols in 1usize..13,
            seed in proptest::collection::vec(-1e3f64..1e3, 13 * 13 + 13),
        ) {
            let x = &seed[..cols];
            let entry = |i: usize, j: usize| seed[13 + i * 13 + j];
            let mut m = vec![0.0; rows * cols];
            for i in 0..rows {
                for j in 0..cols {
                    m[at(rows, cols, i, j)] = entry(i, j);
                }
            }
            let mut y = vec![f64::NAN; rows];
            mat_vec(&m, x, &mut y);
            for (i, &yi) in y.iter().enumerate() {
                let mut acc = 0.0;
                for (j, &xj) in x.iter().enumerate() {
                    acc += entry(i, j) * xj;
                }
                prop_assert_eq!(yi.to_bits(), acc.to_bits(), "row {} of {}×{}", i, rows, cols);
            }
        }
    }
}
