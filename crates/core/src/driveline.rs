//! The driveline solver: rotating bodies joined by couplings, solved once per fixed step.
//!
//! # Model
//! A driveline is a chain of rigid **bodies** `0..n` (inertia `J_k`, speed `ω_k`, angle `φ_k`)
//! joined by **couplings** `k` between body `k` and body `k+1`:
//! * [`Coupling::Gear`] — rigid, `ω_k = i·ω_{k+1}`; the torque `τ` that body `k` pushes in
//!   comes out as `i·η·τ` when power flows forwards (`τ ≥ 0`) and `i·τ/η` when it flows
//!   backwards, so the loss is always `≥ 0` (seed 003 eqs 6.18–6.20);
//! * [`Coupling::Friction`] — a dry friction clutch or brake with a kinetic and a static
//!   capacity: **locked** it is rigid (ratio 1) while the transmitted torque stays within the
//!   static capacity; **slipping** it transmits `T_kin·sign(ω_k − ω_{k+1})`;
//! * [`Coupling::Open`] — no torque.
//!
//! Each body also has a smooth external torque `T_k` (engine, aero, grade …) and a
//! **ground friction** capacity `G_k ≥ 0` (service brakes and rolling resistance on the
//! wheels): it holds a body at rest while `|reaction| ≤ G_k` and otherwise opposes the motion
//! with `G_k`, so rolling resistance never pushes a vehicle backwards.
//!
//! Rigidly joined bodies form an **island** with one speed unknown. A slipping clutch or an
//! open coupling splits islands. A rigid branch (a machine geared onto a shaft) is lumped into
//! its body by the assembler; the chain is the general case the solver needs for conventional
//! and P2/P3/P4 parallel-hybrid drivelines.
//!
//! # Discretisation: exact at the velocity level
//! Torques are held over the step `h`, and every body obeys `J_k·(ω_k⁺ − ω_k)/h = ΣT`. For each
//! island the end speed `W` of its first body is the root of a piecewise-linear, strictly
//! decreasing residual (forward recursion through the gears), found by safeguarded Newton —
//! exact after a few iterations. Because each torque's work is charged as `T·h·(ω + ω⁺)/2`, the
//! kinetic-energy change `½J(ω⁺² − ω²)` equals the sum of works **exactly** (to rounding): the
//! energy audit closes by construction, not by tuning.
//!
//! # Friction at a fixed step (the lock that does not chatter)
//! Friction modes are found per step by a small active-set iteration: a slipping clutch whose
//! slip would cross zero within the step is tried locked — which is the GUIDE §3.3 rule
//! `T_req = J_eq·Δω/h + (J₂T₁ + J₁T₂)/(J₁+J₂)` generalised to islands — and it locks if the
//! required torque is within the kinetic capacity; a locked clutch whose transmitted torque
//! exceeds the static capacity slips. The same rule pins and unpins bodies to the ground. A
//! lock therefore happens in one step with zero residual slip at any step size (0.1–10 ms),
//! and a locked clutch stays locked under unchanged inputs: no chatter.

// Bodies and couplings are parallel fixed-size arrays indexed by body number; range loops
// over those indices are the clearest form here.
#![allow(clippy::needless_range_loop)]

/// Most bodies the assemblies use (a conventional vehicle 3; a P2 hybrid 4). A driveline's
/// body count `N` is a compile-time constant: the per-body loops have fixed trip counts.
pub const MAX_BODIES: usize = 4;

/// A coupling between body `k` and body `k+1`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coupling {
    /// Transmits no torque.
    Open,
    /// Rigid gear: `ω_k = ratio·ω_{k+1}`, efficiency in the direction power flows.
    Gear { ratio: f64, efficiency: f64 },
    /// Dry friction: capacities in N·m (kinetic while slipping, static while locked).
    Friction { kinetic: f64, static_: f64 },
}

/// The state of a friction coupling at the end of a step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FrictionState {
    /// No capacity: transmits nothing.
    #[default]
    Open,
    /// Transmits its kinetic capacity.
    Slipping,
    /// Rigid.
    Locked,
}

impl FrictionState {
    /// 0 open, 1 slipping, 2 locked (as published on the bus).
    pub fn code(self) -> f64 {
        match self {
            FrictionState::Open => 0.0,
            FrictionState::Slipping => 1.0,
            FrictionState::Locked => 2.0,
        }
    }
}

/// Per-step inputs of the solver (held constant over the step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInput<const N: usize> {
    /// Smooth external torque on each body, N·m.
    pub torque: [f64; N],
    /// Ground friction capacity on each body, N·m (≥ 0).
    pub ground_capacity: [f64; N],
    /// The couplings, `n − 1` of them used.
    pub couplings: [Coupling; N],
}

impl<const N: usize> StepInput<N> {
    /// All torques zero, no ground friction, all couplings open.
    pub fn new() -> Self {
        Self {
            torque: [0.0; N],
            ground_capacity: [0.0; N],
            couplings: [Coupling::Open; N],
        }
    }
}

impl<const N: usize> Default for StepInput<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// What happened over one step: torques and energies (J) for the audit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult<const N: usize> {
    /// Torque each coupling takes from its left body, N·m.
    pub coupling_in: [f64; N],
    /// Torque each coupling delivers to its right body, N·m.
    pub coupling_out: [f64; N],
    /// Energy each coupling dissipated over the step, J (≥ 0).
    pub coupling_loss: [f64; N],
    /// Ground friction torque on each body, N·m.
    pub ground_torque: [f64; N],
    /// Work of the ground friction on each body, J (≤ 0).
    pub ground_work: [f64; N],
    /// Work of the external torque on each body, J.
    pub external_work: [f64; N],
    /// Mode iterations used (diagnostics).
    pub iterations: u32,
}

impl<const N: usize> Default for StepResult<N> {
    fn default() -> Self {
        Self {
            coupling_in: [0.0; N],
            coupling_out: [0.0; N],
            coupling_loss: [0.0; N],
            ground_torque: [0.0; N],
            ground_work: [0.0; N],
            external_work: [0.0; N],
            iterations: 0,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum CMode {
    /// `fwd = i·η` and `bwd = i/η` (torque gain with power flowing forwards or backwards),
    /// `inv_ratio = 1/i`: formed once per step, so the recursions only multiply.
    Rigid { fwd: f64, bwd: f64, inv_ratio: f64 },
    /// Known torque transmitted left → right.
    Torque(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum GMode {
    Pinned,
    Torque(f64),
}

/// A chain of rotating bodies and its friction states: the integrated state of a driveline.
#[derive(Debug, Clone, PartialEq)]
pub struct Driveline<const N: usize> {
    /// The last step size and its inverse.
    inv_h: (f64, f64),
    inertia: [f64; N],
    speed: [f64; N],
    angle: [f64; N],
    locked: [bool; N],
    pinned: [bool; N],
    friction_state: [FrictionState; N],
}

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

/// A rigid coupling of ratio `i` and efficiency `η`.
#[inline]
fn rigid(ratio: f64, efficiency: f64) -> CMode {
    CMode::Rigid {
        fwd: ratio * efficiency,
        bwd: ratio / efficiency,
        inv_ratio: 1.0 / ratio,
    }
}

/// A locked friction coupling: rigid, ratio 1, no loss.
const LOCKED: CMode = CMode::Rigid {
    fwd: 1.0,
    bwd: 1.0,
    inv_ratio: 1.0,
};

/// Output torque of a coupling for input torque `x` and its derivative.
#[inline(always)]
fn transmit(m: CMode, x: f64) -> (f64, f64) {
    match m {
        CMode::Rigid { fwd, bwd, .. } => {
            let g = if x >= 0.0 { fwd } else { bwd };
            (g * x, g)
        }
        CMode::Torque(_) => (0.0, 0.0),
    }
}

/// Input torque that gives output `y` through a rigid coupling.
#[inline]
fn transmit_inverse(m: CMode, y: f64) -> f64 {
    match m {
        CMode::Rigid { fwd, bwd, .. } => {
            if y >= 0.0 {
                y / fwd
            } else {
                y / bwd
            }
        }
        CMode::Torque(_) => 0.0,
    }
}

impl<const N: usize> Driveline<N> {
    /// A chain of `N ≥ 1` bodies with these inertias, at rest. Inertias must be positive and
    /// finite (checked by the assembler; asserted in debug builds).
    pub fn new(inertia: [f64; N]) -> Self {
        debug_assert!(N >= 1 && inertia.iter().all(|j| j.is_finite() && *j > 0.0));
        Self {
            inv_h: (0.0, 0.0),
            inertia,
            speed: [0.0; N],
            angle: [0.0; N],
            locked: [false; N],
            pinned: [false; N],
            friction_state: [FrictionState::Open; N],
        }
    }

    /// Number of bodies.
    pub fn len(&self) -> usize {
        N
    }
    /// Always false: a chain has at least one body.
    pub fn is_empty(&self) -> bool {
        false
    }
    /// Speed of body `k`, rad/s.
    #[inline]
    pub fn speed(&self, k: usize) -> f64 {
        self.speed[k]
    }
    /// Angle of body `k`, rad.
    #[inline]
    pub fn angle(&self, k: usize) -> f64 {
        self.angle[k]
    }
    /// Inertia of body `k`, kg·m².
    #[inline]
    pub fn inertia(&self, k: usize) -> f64 {
        self.inertia[k]
    }
    /// Changes the inertia of body `k` (e.g. a gear change alters the gearbox input inertia).
    pub fn set_inertia(&mut self, k: usize, j: f64) {
        debug_assert!(j.is_finite() && j > 0.0);
        self.inertia[k] = j;
    }
    /// Sets the speed of body `k` (initial conditions only; use [`Driveline::engage`] for
    /// events during a run so the energy is accounted).
    pub fn set_speed(&mut self, k: usize, w: f64) {
        self.speed[k] = w;
    }
    /// The state of friction coupling `k` after the last step.
    pub fn friction_state(&self, k: usize) -> FrictionState {
        self.friction_state[k]
    }
    /// Whether body `k` is held by its ground friction.
    pub fn is_pinned(&self, k: usize) -> bool {
        self.pinned[k]
    }
    /// Total kinetic energy of all bodies, J.
    pub fn kinetic_energy(&self) -> f64 {
        (0..N)
            .map(|k| 0.5 * self.inertia[k] * self.speed[k] * self.speed[k])
            .sum()
    }

    /// Engages a rigid gear of `ratio` between bodies `k` and `k+1` whose speeds differ (a
    /// synchroniser or dog clutch closing): a perfectly plastic impact that conserves angular
    /// momentum reduced to body `k+1`. Returns the kinetic energy it dissipates (≥ 0, J).
    pub fn engage(&mut self, k: usize, ratio: f64) -> f64 {
        let (ja, jb) = (self.inertia[k], self.inertia[k + 1]);
        let before = 0.5 * ja * self.speed[k].powi(2) + 0.5 * jb * self.speed[k + 1].powi(2);
        let wb = (ja * ratio * self.speed[k] + jb * self.speed[k + 1]) / (ja * ratio * ratio + jb);
        self.speed[k + 1] = wb;
        self.speed[k] = ratio * wb;
        let after = 0.5 * ja * self.speed[k].powi(2) + 0.5 * jb * self.speed[k + 1].powi(2);
        (before - after).max(0.0)
    }

    /// Advances the driveline by one step of `h` seconds.
    ///
    /// The per-body loops have the fixed trip count `N` (they unroll and need no bounds
    /// checks).
    pub fn step(&mut self, input: &StepInput<N>, h: f64) -> StepResult<N> {
        let mut res = StepResult::default();
        self.step_into(input, h, &mut res);
        res
    }

    /// As [`Driveline::step`], writing the result into `res` (no copy of the result).
    #[inline(always)]
    pub fn step_into(&mut self, input: &StepInput<N>, h: f64, res: &mut StepResult<N>) {
        if self.inv_h.0 != h {
            self.inv_h = (h, 1.0 / h);
        }
        let inv_h = self.inv_h.1;
        let mut cmode = [CMode::Torque(0.0); N];
        let mut newly_locked = [false; N];
        for k in 0..N - 1 {
            cmode[k] = match input.couplings[k] {
                Coupling::Open => CMode::Torque(0.0),
                Coupling::Gear { ratio, efficiency } => rigid(ratio, efficiency),
                Coupling::Friction { kinetic, .. } => {
                    if kinetic <= 0.0 {
                        CMode::Torque(0.0)
                    } else if self.locked[k] {
                        LOCKED
                    } else {
                        let slip = self.speed[k] - self.speed[k + 1];
                        if slip == 0.0 {
                            newly_locked[k] = true;
                            LOCKED
                        } else {
                            CMode::Torque(kinetic * sgn(slip))
                        }
                    }
                }
            };
        }
        let mut gmode = [GMode::Torque(0.0); N];
        for k in 0..N {
            let g = input.ground_capacity[k];
            gmode[k] = if g <= 0.0 {
                GMode::Torque(0.0)
            } else if self.pinned[k] || self.speed[k] == 0.0 {
                GMode::Pinned
            } else {
                GMode::Torque(-g * sgn(self.speed[k]))
            };
        }

        let mut w_end = [0.0; N];
        let mut iterations = 0;
        for _ in 0..12 {
            iterations += 1;
            self.solve_islands(input, inv_h, &cmode, &gmode, &mut w_end, res);
            let mut changed = false;
            for k in 0..N - 1 {
                if let Coupling::Friction { kinetic, static_ } = input.couplings[k] {
                    if kinetic <= 0.0 {
                        continue;
                    }
                    match cmode[k] {
                        CMode::Rigid { .. } => {
                            let limit = if self.locked[k] && !newly_locked[k] {
                                static_.max(kinetic)
                            } else {
                                kinetic
                            };
                            let tau = res.coupling_in[k];
                            if tau.abs() > limit * (1.0 + 1e-12) {
                                // A slip that would close within the step but cannot be held
                                // keeps its direction and crosses zero; a held clutch breaks
                                // away in the direction of the torque it was asked to carry.
                                let start_slip = self.speed[k] - self.speed[k + 1];
                                let dir = if newly_locked[k] && start_slip != 0.0 {
                                    sgn(start_slip)
                                } else {
                                    sgn(tau)
                                };
                                cmode[k] = CMode::Torque(kinetic * dir);
                                changed = true;
                            }
                        }
                        CMode::Torque(t) => {
                            let end_slip = w_end[k] - w_end[k + 1];
                            if end_slip * sgn(t) <= 0.0 && !newly_locked[k] {
                                cmode[k] = LOCKED;
                                newly_locked[k] = true;
                                changed = true;
                            }
                        }
                    }
                }
            }
            for k in 0..N {
                let g = input.ground_capacity[k];
                if g <= 0.0 {
                    continue;
                }
                match gmode[k] {
                    GMode::Pinned => {
                        let lambda = res.ground_torque[k];
                        if lambda.abs() > g * (1.0 + 1e-12) {
                            gmode[k] = GMode::Torque(g * sgn(lambda));
                            changed = true;
                        }
                    }
                    GMode::Torque(t) => {
                        // Sliding friction opposes the motion: motion direction is −sign(t).
                        if w_end[k] * sgn(t) >= 0.0 {
                            gmode[k] = GMode::Pinned;
                            changed = true;
                        }
                    }
                }
            }
            if !changed {
                break;
            }
        }
        res.iterations = iterations;

        // Commit: energies with mid-step speeds, then states.
        for k in 0..N {
            let wm = 0.5 * (self.speed[k] + w_end[k]);
            res.external_work[k] = input.torque[k] * wm * h;
            res.ground_work[k] = res.ground_torque[k] * wm * h;
            self.angle[k] += wm * h;
        }
        for k in 0..N - 1 {
            let wl = 0.5 * (self.speed[k] + w_end[k]);
            let wr = 0.5 * (self.speed[k + 1] + w_end[k + 1]);
            res.coupling_loss[k] = (res.coupling_in[k] * wl - res.coupling_out[k] * wr) * h;
        }
        for k in 0..N - 1 {
            match input.couplings[k] {
                Coupling::Friction { kinetic, .. } => {
                    let locked = matches!(cmode[k], CMode::Rigid { .. }) && kinetic > 0.0;
                    self.locked[k] = locked;
                    self.friction_state[k] = if kinetic <= 0.0 {
                        FrictionState::Open
                    } else if locked {
                        FrictionState::Locked
                    } else {
                        FrictionState::Slipping
                    };
                }
                _ => {
                    self.locked[k] = false;
                    self.friction_state[k] = FrictionState::Open;
                }
            }
        }
        for k in 0..N {
            self.pinned[k] = matches!(gmode[k], GMode::Pinned) && input.ground_capacity[k] > 0.0;
            self.speed[k] = w_end[k];
        }
        // A locked clutch has exactly zero slip; rounding in the island ratios must not creep.
        for k in 0..N - 1 {
            if self.locked[k] {
                self.speed[k] = self.speed[k + 1];
            }
        }
    }

    /// Solves every island for its end speeds under the given modes.
    #[inline(always)]
    fn solve_islands(
        &self,
        input: &StepInput<N>,
        inv_h: f64,
        cmode: &[CMode; N],
        gmode: &[GMode; N],
        w_end: &mut [f64; N],
        res: &mut StepResult<N>,
    ) {
        let n = N;
        // Known torques on each body: external, slipping couplings, sliding ground.
        let mut f = input.torque;
        for k in 0..N - 1 {
            if let CMode::Torque(t) = cmode[k] {
                f[k] -= t;
                f[k + 1] += t;
                res.coupling_in[k] = t;
                res.coupling_out[k] = t;
            }
        }
        for k in 0..N {
            res.ground_torque[k] = 0.0;
            if let GMode::Torque(t) = gmode[k] {
                f[k] += t;
                res.ground_torque[k] = t;
            }
        }
        let mut a = 0;
        while a < n {
            let mut b = a;
            while b + 1 < n && matches!(cmode[b], CMode::Rigid { .. }) {
                b += 1;
            }
            self.solve_island(a, b, inv_h, &f, cmode, gmode, w_end, res);
            a = b + 1;
        }
    }

    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn solve_island(
        &self,
        a: usize,
        b: usize,
        inv_h: f64,
        f: &[f64; N],
        cmode: &[CMode; N],
        gmode: &[GMode; N],
        w_end: &mut [f64; N],
        res: &mut StepResult<N>,
    ) {
        // Speed factors c_k: ω_k = c_k·W.
        let mut c = [1.0; N];
        for k in a..b {
            if let CMode::Rigid { inv_ratio, .. } = cmode[k] {
                c[k + 1] = c[k] * inv_ratio;
            }
        }
        let pin = (a..b + 1).find(|&k| matches!(gmode[k], GMode::Pinned));
        // J_k/h once: the recursions below then multiply only.
        let mut jh = [0.0; N];
        for k in a..b + 1 {
            jh[k] = self.inertia[k] * inv_h;
        }
        let speed = &self.speed;
        // Residual at the island's end for a trial W, with slope; fills coupling torques and
        // records each coupling's input and output torque with their derivatives in W (so a
        // Newton step can be checked without a second pass). Also returns the power-flow
        // direction of each gear as a bit pattern: within one pattern the residual is linear,
        // so one Newton step from it is exact.
        let forward = |w: f64, res: &mut StepResult<N>, lin: &mut [[f64; 4]; N]| {
            let mut out = f[a] - jh[a] * (c[a] * w - speed[a]);
            let mut dout = -jh[a] * c[a];
            let mut pattern = 0u32;
            for k in a + 1..b + 1 {
                let (tin, slope) = transmit(cmode[k - 1], out);
                if out < 0.0 {
                    pattern |= 1 << k;
                }
                res.coupling_in[k - 1] = out;
                res.coupling_out[k - 1] = tin;
                lin[k - 1] = [out, dout, tin, slope * dout];
                dout = slope * dout - jh[k] * c[k];
                out = f[k] + tin - jh[k] * (c[k] * w - speed[k]);
            }
            (out, dout, pattern)
        };
        let w = if let Some(p) = pin {
            // Held at rest: W = 0; the ground reaction at the pinned body closes the balance.
            let w = 0.0;
            // From the left up to p.
            let mut out_left = 0.0;
            let mut tin_p = 0.0;
            if p > a {
                out_left = f[a] - jh[a] * (c[a] * w - speed[a]);
                for k in a + 1..p {
                    let (tin, _) = transmit(cmode[k - 1], out_left);
                    res.coupling_in[k - 1] = out_left;
                    res.coupling_out[k - 1] = tin;
                    out_left = f[k] + tin - jh[k] * (c[k] * w - speed[k]);
                }
                let (tin, _) = transmit(cmode[p - 1], out_left);
                res.coupling_in[p - 1] = out_left;
                res.coupling_out[p - 1] = tin;
                tin_p = tin;
            }
            let _ = out_left;
            // From the right down to p: what body p must push into coupling p.
            let mut out_p = 0.0;
            if p < b {
                let mut need_in = jh[b] * (c[b] * w - speed[b]) - f[b];
                for k in (p + 1..b + 1).rev() {
                    let out_prev = transmit_inverse(cmode[k - 1], need_in);
                    res.coupling_in[k - 1] = out_prev;
                    res.coupling_out[k - 1] = need_in;
                    if k - 1 == p {
                        out_p = out_prev;
                    } else {
                        need_in = out_prev - f[k - 1] + jh[k - 1] * (c[k - 1] * w - speed[k - 1]);
                    }
                }
            }
            // Body p: J(ω⁺ − ω)/h = f + tin − out + λ.
            let lambda = jh[p] * (c[p] * w - speed[p]) - f[p] - tin_p + out_p;
            res.ground_torque[p] = lambda;
            w
        } else if a == b {
            speed[a] + f[a] / jh[a]
        } else {
            // Safeguarded Newton on the piecewise-linear, decreasing residual.
            let mut w = speed[a];
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            let mut lin = [[0.0; 4]; N];
            let (mut r, mut dr, mut pattern) = forward(w, res, &mut lin);
            // First step, checked without a second pass: within the start's power-flow
            // pattern the residual and every coupling torque are linear in W, so if each
            // coupling torque keeps its sign at the Newton point, that point is the root and
            // its torques follow by the same linear law.
            let mut solved = r == 0.0;
            if !solved && dr < 0.0 {
                let dw = -r / dr;
                let mut p1 = 0u32;
                for k in a + 1..b + 1 {
                    if lin[k - 1][0] + lin[k - 1][1] * dw < 0.0 {
                        p1 |= 1 << k;
                    }
                }
                if p1 == pattern {
                    for k in a + 1..b + 1 {
                        let [t_in, d_in, t_out, d_out] = lin[k - 1];
                        res.coupling_in[k - 1] = t_in + d_in * dw;
                        res.coupling_out[k - 1] = t_out + d_out * dw;
                    }
                    w += dw;
                    solved = true;
                }
            }
            for _ in 0..if solved { 0 } else { 30 } {
                if r == 0.0 {
                    break;
                }
                if r > 0.0 {
                    lo = lo.max(w);
                } else {
                    hi = hi.min(w);
                }
                let newton = w - r / dr;
                if (newton - w).abs() <= 1e-14 * (1.0 + w.abs()) {
                    // The step is below rounding: `w` is the root to machine precision (and
                    // may sit on a bracket end, where a bisection would wander off it).
                    w = newton;
                    forward(w, res, &mut lin);
                    break;
                }
                // Newton inside the bracket; bisection otherwise. Only a Newton step that
                // stays within one power-flow pattern is exact (the residual is linear there).
                let bisect = !(newton > lo && newton < hi) && lo.is_finite() && hi.is_finite();
                let next = if bisect { 0.5 * (lo + hi) } else { newton };
                let (r2, dr2, p2) = forward(next, res, &mut lin);
                let converged = !bisect && p2 == pattern;
                w = next;
                (r, dr, pattern) = (r2, dr2, p2);
                if converged {
                    break;
                }
            }
            w
        };
        for k in a..b + 1 {
            w_end[k] = c[k] * w;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn clutch_pair(j1: f64, j2: f64, w1: f64, w2: f64) -> Driveline<2> {
        let mut d = Driveline::new([j1, j2]);
        d.set_speed(0, w1);
        d.set_speed(1, w2);
        d
    }

    /// Regression: an island whose root lies on a bracket end (a Newton step below rounding)
    /// with ideal gears (η = 1) once ended on a bisection midpoint, 282 N·m off balance. The
    /// step must close the energy balance to rounding, whatever the efficiency.
    #[test]
    fn root_on_a_bracket_end_is_kept() {
        for eff in [1.0, 0.999999, 0.98] {
            let mut d = Driveline::new([5.1471, 0.1, 8260.734637756872]);
            d.set_speed(0, 112.66148563909859);
            d.set_speed(1, 112.66148563909859);
            d.set_speed(2, 9.886055250886152);
            let mut inp = StepInput::new();
            inp.torque = [-7.066353775597673, 0.0, -42.5640650902019];
            inp.ground_capacity = [0.0, 0.0, 1007.0716545281542];
            inp.couplings[0] = Coupling::Friction {
                kinetic: 1380.0,
                static_: 1380.0,
            };
            inp.couplings[1] = Coupling::Gear {
                ratio: 11.396,
                efficiency: eff,
            };
            let ke0 = d.kinetic_energy();
            let r = d.step(&inp, 1e-3);
            let works: f64 = r.external_work.iter().sum::<f64>()
                + r.ground_work.iter().sum::<f64>()
                - r.coupling_loss.iter().sum::<f64>();
            let err = d.kinetic_energy() - ke0 - works;
            assert!(err.abs() < 1e-6, "η = {eff}: energy error {err} J");
        }
    }

    /// Two inertias, a slipping clutch with constant torque Tc and no other torque: the slip
    /// closes at `t* = Δω₀·J₁J₂ / ((J₁+J₂)·Tc)`, after which both turn at the momentum-
    /// conserving common speed and stay locked — at 0.1, 1 and 10 ms.
    #[test]
    fn two_inertia_lock_up_time_matches_closed_form() {
        let (j1, j2, w1, w2, tc) = (2.0, 6.0, 150.0, 50.0, 400.0);
        let t_lock = (w1 - w2) * j1 * j2 / ((j1 + j2) * tc);
        let w_common = (j1 * w1 + j2 * w2) / (j1 + j2);
        for &h in &[1e-4, 1e-3, 1e-2] {
            let mut d = clutch_pair(j1, j2, w1, w2);
            let mut inp = StepInput::new();
            inp.couplings[0] = Coupling::Friction {
                kinetic: tc,
                static_: tc,
            };
            let mut t = 0.0;
            let mut locked_at = None;
            let mut transitions = 0;
            let mut prev = FrictionState::Slipping;
            while t < 2.0 * t_lock {
                let r = d.step(&inp, h);
                t += h;
                assert!(r.coupling_in[0].abs() <= tc * (1.0 + 1e-12));
                let s = d.friction_state(0);
                if s != prev {
                    transitions += 1;
                    prev = s;
                }
                if s == FrictionState::Locked && locked_at.is_none() {
                    locked_at = Some(t);
                }
            }
            let tl = locked_at.expect("clutch must lock");
            assert!(
                (tl - t_lock).abs() <= h + 1e-12,
                "h={h}: locked at {tl}, expected {t_lock}"
            );
            assert_eq!(transitions, 1, "h={h}: chatter");
            assert_eq!(d.speed(0), d.speed(1), "zero residual slip");
            assert!(
                (d.speed(0) - w_common).abs() < 1e-9 * w_common,
                "h={h}: {} vs {w_common}",
                d.speed(0)
            );
        }
    }

    /// Energy closes exactly: ΔKE = external work + ground work − coupling losses.
    #[test]
    fn energy_balance_closes_through_gears_and_clutch() {
        let mut d = Driveline::new([2.0, 0.1, 3000.0]);
        d.set_speed(0, 100.0);
        let mut inp = StepInput::new();
        inp.couplings[0] = Coupling::Friction {
            kinetic: 800.0,
            static_: 900.0,
        };
        inp.couplings[1] = Coupling::Gear {
            ratio: 12.0,
            efficiency: 0.95,
        };
        inp.ground_capacity[2] = 300.0;
        let ke0 = d.kinetic_energy();
        let mut sum = 0.0;
        for step in 0..20_000 {
            inp.torque[0] = if step < 10_000 { 600.0 } else { -150.0 };
            inp.torque[2] = -0.5 * d.speed(2) * d.speed(2);
            let r = d.step(&inp, 1e-3);
            sum += r.external_work.iter().sum::<f64>() + r.ground_work.iter().sum::<f64>()
                - r.coupling_loss.iter().sum::<f64>();
            assert!(r.coupling_loss.iter().all(|l| *l >= -1e-9));
        }
        let dke = d.kinetic_energy() - ke0;
        assert!(
            (dke - sum).abs() < 1e-6 * sum.abs().max(1.0),
            "ΔKE {dke} vs works {sum}"
        );
    }

    /// Ground friction holds a body at rest and never drives it backwards.
    #[test]
    fn ground_friction_holds_and_does_not_reverse() {
        let mut d = Driveline::new([10.0]);
        let mut inp = StepInput::new();
        inp.ground_capacity[0] = 100.0;
        inp.torque[0] = 90.0;
        for _ in 0..100 {
            d.step(&inp, 1e-3);
        }
        assert_eq!(d.speed(0), 0.0);
        inp.torque[0] = 150.0;
        for _ in 0..1000 {
            d.step(&inp, 1e-3);
        }
        assert!((d.speed(0) - 5.0).abs() < 1e-9, "{}", d.speed(0));
        inp.torque[0] = 0.0;
        for _ in 0..1000 {
            d.step(&inp, 1e-3);
            assert!(d.speed(0) >= 0.0);
        }
        assert_eq!(d.speed(0), 0.0);
        assert!(d.is_pinned(0));
    }

    #[test]
    fn synchroniser_impact_conserves_momentum_and_loses_energy() {
        let mut d = Driveline::new([0.05, 100.0]);
        d.set_speed(0, 10.0);
        d.set_speed(1, 5.0);
        let loss = d.engage(0, 4.0);
        assert!(loss > 0.0);
        assert!((d.speed(0) - 4.0 * d.speed(1)).abs() < 1e-12);
    }

    proptest! {
        /// Random valid two-inertia clutches with random constant torques: finite speeds,
        /// clutch torque within capacity, at most one lock and one unlock (no chatter).
        #[test]
        fn clutch_never_exceeds_capacity_nor_chatters(
            j1 in 0.05f64..20.0, j2 in 0.05f64..5000.0,
            w1 in -50.0f64..300.0, w2 in -50.0f64..300.0,
            cap in 1.0f64..3000.0, static_extra in 0.0f64..0.5,
            t1 in -1500.0f64..1500.0, t2 in -1500.0f64..1500.0,
            h in prop::sample::select(vec![1e-4, 1e-3, 1e-2]),
        ) {
            let mut d = clutch_pair(j1, j2, w1, w2);
            let mut inp = StepInput::new();
            let st = cap * (1.0 + static_extra);
            inp.couplings[0] = Coupling::Friction { kinetic: cap, static_: st };
            inp.torque[0] = t1;
            inp.torque[1] = t2;
            d.step(&inp, h);
            let mut prev = d.friction_state(0);
            let mut changes = 0;
            for _ in 0..((1.0 / h) as usize) {
                let r = d.step(&inp, h);
                prop_assert!(d.speed(0).is_finite() && d.speed(1).is_finite());
                prop_assert!(r.coupling_in[0].abs() <= st * (1.0 + 1e-9));
                let s = d.friction_state(0);
                if s != prev { changes += 1; prev = s; }
            }
            prop_assert!(changes <= 2, "{} state changes", changes);
        }
    }
}
