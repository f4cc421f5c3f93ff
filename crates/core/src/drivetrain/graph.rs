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

#[derive(Debug, Clone, Copy, PartialEq)]
enum FMode {
    Open,
    /// Stuck.
    Locked,
    /// Slipping with this torque taken from `a`.
    Slip(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum GMode {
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

/// One island of a cached structure: its bodies and constraints and the dense `R`, `Λ`.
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
    blocks: Vec<Block>,
    /// Constraints the others imply (left out of every block): they carry nothing.
    redundant: Vec<usize>,
    /// Last use (for the least-recently-used replacement).
    used: u64,
}

/// State and scratch of the general solver.
#[derive(Debug, Clone)]
pub struct GraphSolver {
    pub(super) inertia: Vec<f64>,
    pub(super) speed: Vec<f64>,
    pub(super) twist: Vec<f64>,
    pub(super) pinned: Vec<bool>,
    pub(super) friction_state: Vec<FrictionState>,
    locked: Vec<bool>,
    gear_fwd: Vec<bool>,
    fric_fwd: Vec<bool>,
    planet_fwd: Vec<bool>,
    spring_state: Vec<i8>,
    version: u64,
    h: f64,
    last_gears: Vec<GearInput>,
    cache: Vec<Entry>,
    clock: u64,
    // Per-step scratch (sized once).
    fmode: Vec<FMode>,
    /// Stuck within this step (not re-stuck after a break in the same step).
    newly: Vec<bool>,
    gmode: Vec<GMode>,
    flips: Vec<u8>,
    /// Switched by the current check's constraint pass (friction elements, then bodies): an
    /// element that just broke away or unpinned is not judged again on the speeds of the
    /// solve that held it.
    switched: Vec<bool>,
    /// The modes packed two bits an item ([`GraphSolver::encode`]): a cache probe compares a
    /// word or two.
    structure: Vec<u64>,
    /// Friction elements with capacity this step (the others are open and stay open).
    active: Vec<usize>,
    /// The entry the last step ended on (looked at first).
    last_entry: usize,
    r: Vec<f64>,
    w_end: Vec<f64>,
    lambda: Vec<f64>,
    spring_t0: Vec<f64>,
}

impl GraphSolver {
    pub(super) fn new(t: &Topology) -> Self {
        let n = t.bodies.len();
        let items = t.gears.len() + t.frictions.len() + n + t.planetaries.len() + t.springs.len();
        Self {
            inertia: t.bodies.iter().map(|b| b.1).collect(),
            speed: vec![0.0; n],
            twist: vec![0.0; t.springs.len()],
            pinned: vec![false; n],
            friction_state: vec![FrictionState::Open; t.frictions.len()],
            locked: vec![false; t.frictions.len()],
            gear_fwd: vec![true; t.gears.len()],
            fric_fwd: vec![true; t.frictions.len()],
            planet_fwd: vec![true; t.planetaries.len()],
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
            fmode: vec![FMode::Open; t.frictions.len()],
            newly: vec![false; t.frictions.len()],
            gmode: vec![GMode::None; n],
            flips: vec![0; items],
            switched: vec![false; t.frictions.len() + n],
            structure: vec![0; items.div_ceil(32).max(1)],
            active: Vec::with_capacity(t.frictions.len()),
            last_entry: 0,
            r: vec![0.0; n],
            w_end: vec![0.0; n],
            lambda: vec![0.0; t.gears.len() + t.frictions.len() + n + t.planetaries.len()],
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
        self.inertia
            .iter()
            .zip(&self.speed)
            .map(|(j, w)| 0.5 * j * w * w)
            .sum()
    }

    pub(super) fn spring_energy(&self, t: &Topology) -> f64 {
        t.springs
            .iter()
            .zip(&self.twist)
            .map(|(s, &x)| {
                let e = (x.abs() - 0.5 * s.backlash).max(0.0);
                0.5 * s.stiffness * e * e
            })
            .sum()
    }

    /// Forgets the modes' history (after speeds were set by hand).
    pub(super) fn reset_modes(&mut self) {
        self.locked.iter_mut().for_each(|x| *x = false);
        self.pinned.iter_mut().for_each(|x| *x = false);
    }

    /// Offsets of the items in the structure vector.
    fn offsets(t: &Topology) -> [usize; 4] {
        let g = t.gears.len();
        let f = g + t.frictions.len();
        let b = f + t.bodies.len();
        let p = b + t.planetaries.len();
        [g, f, b, p]
    }

    /// Encodes the current modes as the structure vector: two bits an item (gears: 0 open,
    /// 1 forwards, 2 backwards; frictions: 0 not stuck, 1/2 stuck forwards/backwards; bodies:
    /// 1 pinned; planetary sets: 1/2 forwards/backwards; shafts: side of the gap + 1).
    fn encode(&mut self, t: &Topology, inp: &Inputs) {
        #[inline(always)]
        fn put(words: &mut [u64], i: usize, v: u8) {
            words[i >> 5] |= u64::from(v) << ((i & 31) * 2);
        }
        let [og, of, ob, op] = Self::offsets(t);
        let w = &mut self.structure;
        w.iter_mut().for_each(|x| *x = 0);
        for (gi, g) in inp.gears.iter().enumerate() {
            if g.engaged {
                put(w, gi, if self.gear_fwd[gi] { 1 } else { 2 });
            }
        }
        for &fi in &self.active {
            if self.fmode[fi] == FMode::Locked {
                put(w, og + fi, if self.fric_fwd[fi] { 1 } else { 2 });
            }
        }
        for (k, m) in self.gmode.iter().enumerate() {
            if *m == GMode::Pinned {
                put(w, of + k, 1);
            }
        }
        for (pi, &fwd) in self.planet_fwd.iter().enumerate() {
            put(w, ob + pi, if fwd { 1 } else { 2 });
        }
        for (si, &st) in self.spring_state.iter().enumerate() {
            put(w, op + si, (st + 1) as u8);
        }
    }

    /// The cache entry of the current structure (built if missing).
    fn entry(&mut self, t: &Topology, inp: &Inputs) -> usize {
        self.clock += 1;
        let hit = |e: &Entry| e.version == self.version && e.structure == self.structure;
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

    /// Builds the cache entry of the current structure.
    fn build(&self, t: &Topology, inp: &Inputs) -> Entry {
        let n = t.bodies.len();
        let h = self.h;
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
        let spring_s = |si: usize| -> f64 {
            let s = t.springs[si];
            if self.spring_state[si] == 0 {
                0.0
            } else {
                0.25 * s.stiffness * h + 0.5 * s.damping
            }
        };
        for (si, s) in t.springs.iter().enumerate() {
            if spring_s(si) > 0.0 {
                join(&mut parent, s.a.0, s.b.0);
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
            Self::factor(self, t, b, &entries, &spring_s);
        }
        let redundant = (0..cons.len())
            .filter(|ci| !blocks.iter().any(|b| b.cons.contains(ci)))
            .collect();
        Entry {
            redundant,
            structure: self.structure.clone(),
            version: self.version,
            cons,
            blocks,
            used: self.clock,
        }
    }

    /// Forms `R` and `Λ` of one island, dropping redundant constraints.
    fn factor(
        &self,
        t: &Topology,
        b: &mut Block,
        entries: &[ConEntries],
        spring_s: &dyn Fn(usize) -> f64,
    ) {
        let nb = b.bodies.len();
        let local = |k: usize| b.bodies.iter().position(|&x| x == k);
        let mut kmat = vec![0.0; nb * nb];
        for (i, &k) in b.bodies.iter().enumerate() {
            kmat[i * nb + i] = self.inertia[k] / self.h;
        }
        for (si, s) in t.springs.iter().enumerate() {
            let sv = spring_s(si);
            if sv <= 0.0 {
                continue;
            }
            if let (Some(i), Some(j)) = (local(s.a.0), local(s.b.0)) {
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
        let n = t.bodies.len();
        if self.h != h {
            self.h = h;
            self.version += 1;
        }
        if self.last_gears != inp.gears {
            self.last_gears.copy_from_slice(&inp.gears);
            self.version += 1;
        }
        // Initial modes from the state at the start of the step.
        self.active.clear();
        for (fi, f) in t.frictions.iter().enumerate() {
            let (kin, _) = inp.frictions[fi];
            self.newly[fi] = false;
            if kin > 0.0 {
                self.active.push(fi);
            }
            self.fmode[fi] = if kin <= 0.0 {
                FMode::Open
            } else if self.locked[fi] {
                FMode::Locked
            } else {
                let slip = self.speed[f.a.0] - f.b.map_or(0.0, |b| f.ratio * self.speed[b.0]);
                if slip == 0.0 {
                    self.newly[fi] = true;
                    FMode::Locked
                } else {
                    FMode::Slip(kin * sgn(slip))
                }
            };
        }
        for k in 0..n {
            let g = inp.ground[k];
            self.gmode[k] = if g <= 0.0 {
                GMode::None
            } else if self.pinned[k] || self.speed[k] == 0.0 {
                GMode::Pinned
            } else {
                GMode::Slide(-g * sgn(self.speed[k]))
            };
        }
        self.flips.iter_mut().for_each(|x| *x = 0);
        let inv_h = 1.0 / h;
        let mut iterations = 0;
        let mut ei;
        loop {
            iterations += 1;
            self.encode(t, inp);
            ei = self.entry(t, inp);
            self.solve(t, inp, ei, inv_h);
            let last = iterations >= MAX_ITERATIONS;
            if !self.check(t, inp, ei, h, last) {
                break;
            }
            if last {
                // Out of iterations: the element limits were enforced; solve once more.
                self.encode(t, inp);
                ei = self.entry(t, inp);
                self.solve(t, inp, ei, inv_h);
                break;
            }
        }
        out.iterations = iterations;
        self.commit(t, inp, ei, h, out);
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
        let n = t.bodies.len();
        let [og, _, ob, op] = Self::offsets(t);
        let mut changed = false;
        let nf = t.frictions.len();
        let entry = &self.cache[ei];
        if !last {
            for (ci, &c) in entry.cons.iter().enumerate() {
                let lam = self.lambda[ci];
                match c {
                    Con::Gear(gi) => {
                        let fwd = lam >= 0.0;
                        if fwd != self.gear_fwd[gi] && self.flips[gi] < MAX_FLIPS {
                            self.gear_fwd[gi] = fwd;
                            self.flips[gi] += 1;
                            changed = true;
                        }
                    }
                    Con::Friction(fi) => {
                        let f = &t.frictions[fi];
                        if f.b.is_some() && f.efficiency != 1.0 {
                            let fwd = lam >= 0.0;
                            if fwd != self.fric_fwd[fi] && self.flips[og + fi] < MAX_FLIPS {
                                self.fric_fwd[fi] = fwd;
                                self.flips[og + fi] += 1;
                                changed = true;
                            }
                        }
                    }
                    Con::Pin(_) => {}
                    Con::Planet(pi) => {
                        let p = t.planetaries[pi];
                        let rel = 0.5
                            * (self.speed[p.sun.0] - self.speed[p.carrier.0] + self.w_end[p.sun.0]
                                - self.w_end[p.carrier.0]);
                        let power = lam * rel;
                        let fwd = power <= 0.0;
                        if fwd != self.planet_fwd[pi]
                            && power.abs() > 1e-9
                            && self.flips[ob + pi] < MAX_FLIPS
                        {
                            self.planet_fwd[pi] = fwd;
                            self.flips[ob + pi] += 1;
                            changed = true;
                        }
                    }
                }
            }
            if changed {
                return true;
            }
        }
        // `switched` is all false here (cleared below after any switch).
        for (ci, &c) in entry.cons.iter().enumerate() {
            let lam = self.lambda[ci];
            match c {
                Con::Friction(fi) => {
                    let f = t.frictions[fi];
                    let (kin, st) = inp.frictions[fi];
                    let newly = self.newly[fi];
                    let limit = if self.locked[fi] && !newly {
                        st.max(kin)
                    } else {
                        kin
                    };
                    if lam.abs() > limit * (1.0 + 1e-12) {
                        // A slip that would close within the step but cannot be held keeps
                        // its direction; a held element breaks away in the direction of the
                        // torque it was asked to carry.
                        let start_slip =
                            self.speed[f.a.0] - f.b.map_or(0.0, |b| f.ratio * self.speed[b.0]);
                        let dir = if newly && start_slip != 0.0 {
                            sgn(start_slip)
                        } else {
                            sgn(lam)
                        };
                        self.fmode[fi] = FMode::Slip(kin * dir);
                        self.switched[fi] = true;
                        changed = true;
                    }
                }
                Con::Pin(k) => {
                    let g = inp.ground[k];
                    if lam.abs() > g * (1.0 + 1e-12) {
                        self.gmode[k] = GMode::Slide(g * sgn(lam));
                        self.switched[nf + k] = true;
                        changed = true;
                    }
                }
                Con::Gear(_) | Con::Planet(_) => {}
            }
        }
        let any_switched = changed;
        if last {
            if any_switched {
                self.switched.iter_mut().for_each(|x| *x = false);
            }
            return changed;
        }
        for &fi in &self.active {
            let f = &t.frictions[fi];
            if let FMode::Slip(tq) = self.fmode[fi] {
                let end_slip = self.w_end[f.a.0] - f.b.map_or(0.0, |b| f.ratio * self.w_end[b.0]);
                if end_slip * sgn(tq) <= 0.0 && !self.newly[fi] && !self.switched[fi] {
                    self.fmode[fi] = FMode::Locked;
                    self.newly[fi] = true;
                    changed = true;
                }
            }
        }
        for k in 0..n {
            if let GMode::Slide(tq) = self.gmode[k] {
                // Sliding friction opposes the motion: the motion's direction is −sign(tq).
                if self.w_end[k] * sgn(tq) >= 0.0 && !self.switched[nf + k] {
                    self.gmode[k] = GMode::Pinned;
                    changed = true;
                }
            }
        }
        for (si, s) in t.springs.iter().enumerate() {
            if s.backlash <= 0.0 || self.flips[op + si] >= MAX_FLIPS {
                continue;
            }
            let dw = self.speed[s.a.0] - self.speed[s.b.0];
            let dw1 = self.w_end[s.a.0] - self.w_end[s.b.0];
            let mid = self.twist[si] + 0.25 * h * (dw + dw1);
            let half = 0.5 * s.backlash;
            let torque = self.spring_t0[si] + (0.25 * s.stiffness * h + 0.5 * s.damping) * dw1;
            let cur = self.spring_state[si];
            // In contact the shaft can only push: a contact whose torque would pull separates.
            let state = if cur != 0 && torque * f64::from(cur) < 0.0 {
                0
            } else if mid > half {
                1
            } else if mid < -half {
                -1
            } else {
                0
            };
            if state != cur {
                self.spring_state[si] = state;
                self.flips[op + si] += 1;
                changed = true;
            }
        }
        if any_switched {
            self.switched.iter_mut().for_each(|x| *x = false);
        }
        changed
    }

    /// Known torques and the right-hand side, then `ω⁺ = R·r`, `λ = Λ·r` island by island.
    fn solve(&mut self, t: &Topology, inp: &Inputs, ei: usize, inv_h: f64) {
        let n = t.bodies.len();
        let h = self.h;
        for k in 0..n {
            self.r[k] = self.inertia[k] * self.speed[k] * inv_h + inp.torque[k];
            if let GMode::Slide(tq) = self.gmode[k] {
                self.r[k] += tq;
            }
        }
        for &fi in &self.active {
            let f = &t.frictions[fi];
            if let FMode::Slip(tq) = self.fmode[fi] {
                self.r[f.a.0] -= tq;
                if let Some(b) = f.b {
                    let e = if tq >= 0.0 {
                        f.efficiency
                    } else {
                        1.0 / f.efficiency
                    };
                    self.r[b.0] += f.ratio * e * tq;
                }
            }
        }
        for (i, fl) in t.fluids.iter().enumerate() {
            let (ta, tb) = inp.fluids[i];
            self.r[fl.a.0] += ta;
            self.r[fl.b.0] += tb;
        }
        for (si, s) in t.springs.iter().enumerate() {
            let t0 = if self.spring_state[si] == 0 {
                0.0
            } else {
                let half = if s.backlash > 0.0 {
                    0.5 * s.backlash * f64::from(self.spring_state[si])
                } else {
                    0.0
                };
                let dw = self.speed[s.a.0] - self.speed[s.b.0];
                s.stiffness * (self.twist[si] - half)
                    + (0.25 * s.stiffness * h + 0.5 * s.damping) * dw
            };
            self.spring_t0[si] = t0;
            self.r[s.a.0] -= t0;
            self.r[s.b.0] += t0;
        }
        let e = &self.cache[ei];
        for b in &e.blocks {
            let nb = b.bodies.len();
            for (i, &k) in b.bodies.iter().enumerate() {
                let row = &b.r[i * nb..(i + 1) * nb];
                let mut acc = 0.0;
                for (j, &kj) in b.bodies.iter().enumerate() {
                    acc += row[j] * self.r[kj];
                }
                self.w_end[k] = acc;
            }
            for (ci, &c) in b.cons.iter().enumerate() {
                let row = &b.lam[ci * nb..(ci + 1) * nb];
                let mut acc = 0.0;
                for (j, &kj) in b.bodies.iter().enumerate() {
                    acc += row[j] * self.r[kj];
                }
                self.lambda[c] = acc;
            }
        }
        // Redundant constraints carry nothing.
        for &ci in &e.redundant {
            self.lambda[ci] = 0.0;
        }
    }

    /// Energies with mid-step speeds, then the new state.
    fn commit(&mut self, t: &Topology, inp: &Inputs, ei: usize, h: f64, out: &mut Outputs) {
        let n = t.bodies.len();
        let mid = |s: &Self, k: usize| 0.5 * (s.speed[k] + s.w_end[k]);
        for k in 0..n {
            let wm = mid(self, k);
            out.external_work[k] = inp.torque[k] * wm * h;
            out.ground_torque[k] = match self.gmode[k] {
                GMode::Slide(tq) => tq,
                _ => 0.0,
            };
        }
        for g in out.gears.iter_mut() {
            *g = (0.0, 0.0, 0.0);
        }
        for f in out.frictions.iter_mut() {
            *f = (0.0, 0.0);
        }
        let entry = &self.cache[ei];
        for (ci, &c) in entry.cons.iter().enumerate() {
            let lam = self.lambda[ci];
            match c {
                Con::Gear(gi) => {
                    let s = t.gears[gi];
                    let g = inp.gears[gi];
                    let e = if self.gear_fwd[gi] {
                        g.efficiency
                    } else {
                        1.0 / g.efficiency
                    };
                    let tout = g.ratio * e * lam;
                    let loss = (lam * mid(self, s.a.0) - tout * mid(self, s.b.0)) * h;
                    out.gears[gi] = (lam, tout, loss);
                }
                Con::Friction(fi) => out.frictions[fi].0 = lam,
                Con::Pin(k) => out.ground_torque[k] = lam,
                Con::Planet(pi) => {
                    let p = t.planetaries[pi];
                    let e = if self.planet_fwd[pi] {
                        p.efficiency
                    } else {
                        1.0 / p.efficiency
                    };
                    let tau = [lam, lam * p.k * e, -lam * (1.0 + p.k * e)];
                    let loss = -(tau[0] * mid(self, p.sun.0)
                        + tau[1] * mid(self, p.ring.0)
                        + tau[2] * mid(self, p.carrier.0))
                        * h;
                    out.planetaries[pi] = (tau, loss);
                }
            }
        }
        for &fi in &self.active {
            let f = &t.frictions[fi];
            let tin = match self.fmode[fi] {
                FMode::Slip(tq) => tq,
                FMode::Locked => out.frictions[fi].0,
                FMode::Open => 0.0,
            };
            let e = if tin >= 0.0 {
                f.efficiency
            } else {
                1.0 / f.efficiency
            };
            let tout = f.b.map_or(0.0, |_| f.ratio * e * tin);
            let loss = (tin * mid(self, f.a.0) - f.b.map_or(0.0, |b| tout * mid(self, b.0))) * h;
            out.frictions[fi] = (tin, loss);
        }
        for k in 0..n {
            out.ground_work[k] = out.ground_torque[k] * mid(self, k) * h;
        }
        for (si, s) in t.springs.iter().enumerate() {
            let (dw, dw1) = (
                self.speed[s.a.0] - self.speed[s.b.0],
                self.w_end[s.a.0] - self.w_end[s.b.0],
            );
            let tq = if self.spring_state[si] == 0 {
                0.0
            } else {
                self.spring_t0[si] + (0.25 * s.stiffness * h + 0.5 * s.damping) * dw1
            };
            let dwm = 0.5 * (dw + dw1);
            let damping = if self.spring_state[si] == 0 {
                0.0
            } else {
                s.damping * dwm * dwm * h
            };
            out.springs[si] = (tq, tq * dwm * h, damping);
            self.twist[si] += dwm * h;
        }
        for (i, fl) in t.fluids.iter().enumerate() {
            let (ta, tb) = inp.fluids[i];
            out.fluids[i] = -(ta * mid(self, fl.a.0) + tb * mid(self, fl.b.0)) * h;
        }
        // New state.
        for fi in 0..t.frictions.len() {
            let (kin, _) = inp.frictions[fi];
            let locked = matches!(self.fmode[fi], FMode::Locked) && kin > 0.0;
            self.locked[fi] = locked;
            self.friction_state[fi] = if kin <= 0.0 {
                FrictionState::Open
            } else if locked {
                FrictionState::Locked
            } else {
                FrictionState::Slipping
            };
        }
        for k in 0..n {
            self.pinned[k] = self.gmode[k] == GMode::Pinned;
            self.speed[k] = self.w_end[k];
        }
        // A stuck element has exactly zero slip; rounding must not creep.
        for &fi in &self.active {
            let f = &t.frictions[fi];
            if self.locked[fi] {
                match f.b {
                    Some(b) if f.ratio == 1.0 => self.speed[f.a.0] = self.speed[b.0],
                    None => self.speed[f.a.0] = 0.0,
                    _ => {}
                }
            }
        }
        for k in 0..n {
            if self.pinned[k] {
                self.speed[k] = 0.0;
            }
        }
    }
}
