//! Equations of motion of the 14-DOF two-track car (seed 000 §5.1): the sprung mass in six
//! degrees of freedom (x, y, yaw in the road plane; heave, roll, pitch), four unsprung masses
//! in heave, four wheel spins; plus the tyres' relaxation states, the engine and the drive
//! shaft's twist, and energy meters.
//!
//! **Frames and signs.** ISO 8855: x forward, y left, z up; yaw r and roll p, pitch q positive
//! by the right-hand rule (roll positive lifts the left side, pitch positive dips the nose).
//! u, v are the velocities of the whole car's CG in the yaw frame.
//!
//! **Equations** (roll and pitch axes at the ground under the sprung CG, small angles; m the
//! whole car, m_s, h_s the sprung mass and its CG height, I_xx, I_yy about the ground axes):
//! ```text
//! m·u̇ + m_s·h_s·q̇ = ΣF_X − F_drag + m·v·r − m_s·h_s·r·p
//! m·v̇ − m_s·h_s·ṗ = ΣF_Y − m·u·r − m_s·h_s·r·q
//! I_xx·ṗ − m_s·h_s·v̇ = Σ y_i·F_s,i + m_s·g·h_s·φ + m_s·h_s·u·r
//! I_yy·q̇ + m_s·h_s·u̇ = −Σ x_i·F_s,i + m_s·g·h_s·θ + m_s·h_s·v·r − F_drag·h_s − M_lift
//! I_z·ṙ = Σ (x_i·F_Y,i − y_i·F_X,i) + Σ M_z,i                              (seed 000 eq. 13)
//! m_s·ẅ = Σ F_s,i − m_s·g + F_lift,    m_u,i·z̈_u,i = F_z,i − F_s,i − m_u,i·g
//! I_w·ω̇_i = T_drive,i − F_x,i·r − F_rr,i·r·sgn ω_i
//! ```
//! The coupling terms are those of the kinetic energy
//! `T = ½m(u²+v²) + m_s·h_s·(u·q − v·p) + ½I_xx·p² + ½I_yy·q² + ½I_z·r² + …`, so the model
//! conserves energy exactly: the audit's residual is the integrator's error alone.
//! Suspension force `F_s,i = F_s0,i − k·Δ_i − c·Δ̇_i − k_arb·(Δ_i − Δ_opposite)`, with the
//! deflection `Δ_i = z_s − x_i·θ + y_i·φ − z_u,i`; tyre load `F_z,i = max(0, F_z0,i − k_t·z_u,i −
//! c_t·ż_u,i)`, all measured from the static equilibrium.
//!
//! **Drive** (seed 000 eqs. 2–12): the engine drives the clutch disc through a Karnopp clutch
//! (sliding: `T_c = u_c·T_max·sgn(ω_e − ω_c)`; stuck: the torque that keeps both together, eq.
//! 8); the disc turns against a compliant shaft whose far end turns at
//! `ω_t = i·(ω_FL + ω_FR)/2`; its torque `T_d = k·θ_d + c·(ω_c − ω_t)` reaches the front wheels
//! through `i` and the efficiency, split by an open differential or a limited-slip one
//! (locking torque from the faster to the slower wheel). A gear change changes `i` at once;
//! the shaft then synchronises the disc, as the seed's clutch model does.

use crate::car::Car;

/// Number of states.
pub const N: usize = 41;
// State indices.
pub const X: usize = 0;
pub const Y: usize = 1;
pub const PSI: usize = 2;
pub const U: usize = 3;
pub const V: usize = 4;
pub const R: usize = 5;
pub const ZS: usize = 6;
pub const W: usize = 7;
pub const PHI: usize = 8;
pub const P: usize = 9;
pub const THETA: usize = 10;
pub const Q: usize = 11;
pub const ZU: usize = 12;
pub const ZU_DOT: usize = 16;
pub const OMEGA: usize = 20;
pub const KAPPA: usize = 24;
pub const TAN_ALPHA: usize = 28;
pub const OMEGA_E: usize = 32;
pub const TWIST: usize = 33;
/// Clutch disc and gearbox input.
pub const OMEGA_C: usize = 34;
/// Energy meters, J: engine work, tyre slip, dampers, aerodynamics, rolling, driveline
/// (clutch slip, shaft damping, gear losses, limited-slip differential).
pub const E_ENGINE: usize = 35;
pub const E_TYRE: usize = 36;
pub const E_DAMPER: usize = 37;
pub const E_AERO: usize = 38;
pub const E_ROLLING: usize = 39;
pub const E_DRIVELINE: usize = 40;

pub type State = [f64; N];

/// Driver and road inputs, held over one step.
#[derive(Debug, Clone, Copy)]
pub struct Inputs {
    /// Steering-wheel angle, rad (positive turns left).
    pub steering_wheel: f64,
    /// Engine load request, 0–1.
    pub load: f64,
    /// Overall ratio engine → wheels (gear × final drive).
    pub ratio: f64,
    /// Road friction relative to the tyre's own dry road.
    pub mu: f64,
    /// Clutch command, 0 (open) to 1 (closed): the capacity's share.
    pub clutch: f64,
    /// Road-wheel angles from the steering-wheel angle, and their sines and cosines (set by
    /// `steer`, once per step).
    pub delta: [f64; 4],
    pub sin_cos: [(f64, f64); 4],
    /// The steering-wheel angle `delta` was computed for (NaN: not yet).
    steered: f64,
}

impl Inputs {
    pub fn new(car: &Car, steering_wheel: f64, load: f64, ratio: f64, mu: f64) -> Self {
        let mut i = Inputs {
            steering_wheel,
            load,
            ratio,
            mu,
            clutch: 1.0,
            delta: [0.0; 4],
            sin_cos: [(0.0, 1.0); 4],
            steered: f64::NAN,
        };
        i.steer(car, steering_wheel);
        i
    }

    /// Sets the steering-wheel angle [rad] and the road-wheel angles that follow from it.
    pub fn steer(&mut self, car: &Car, steering_wheel: f64) {
        self.steering_wheel = steering_wheel;
        if steering_wheel == self.steered {
            return;
        }
        self.steered = steering_wheel;
        self.delta = wheel_angles(car, steering_wheel);
        self.sin_cos = self.delta.map(f64::sin_cos);
    }
}

/// A smooth sign for friction-like torques: ±1 beyond `eps`, `tanh` inside.
#[inline]
pub(crate) fn smooth_sign(x: f64, eps: f64) -> f64 {
    if x.abs() > 10.0 * eps {
        x.signum()
    } else {
        (x / eps).tanh()
    }
}

/// What one evaluation of the equations shows besides the derivatives.
#[derive(Debug, Clone, Copy, Default)]
pub struct Outputs {
    pub fz: [f64; 4],
    pub fx: [f64; 4],
    pub fy: [f64; 4],
    pub delta: [f64; 4],
    pub a_y: f64,
    pub a_x: f64,
    pub engine_torque: f64,
    pub clutch_slip: f64,
}

/// Slip speed below which the clutch may stick, rad/s.
const CLUTCH_BAND: f64 = 0.5;

/// Road-wheel angles of the four wheels for a steering-wheel angle (Ackermann share, toe).
#[inline]
pub fn wheel_angles(car: &Car, steering_wheel: f64) -> [f64; 4] {
    let d = steering_wheel / car.steer_ratio;
    let (mut dl, mut dr) = (d, d);
    if car.ackermann > 0.0 && d.abs() > 1e-9 {
        let l = car.wheelbase;
        let half = car.track[0] / 2.0;
        let radius = l / d.abs().tan();
        let inner = (l / (radius - half)).atan();
        let outer = (l / (radius + half)).atan();
        let s = d.signum();
        let (di, d_o) = (
            s * (d.abs() + car.ackermann * (inner - d.abs())),
            s * (d.abs() + car.ackermann * (outer - d.abs())),
        );
        if d > 0.0 {
            (dl, dr) = (di, d_o);
        } else {
            (dl, dr) = (d_o, di);
        }
    }
    [dl + car.toe[0], dr + car.toe[1], car.toe[2], car.toe[3]]
}

/// Mechanical energy stored in the state, J (kinetic + elastic + the roll/pitch gravity term).
pub fn stored_energy(car: &Car, s: &State) -> f64 {
    let ms_h = car.sprung_mass * car.h_s;
    let mut e = 0.5 * car.mass * (s[U] * s[U] + s[V] * s[V])
        + ms_h * (s[U] * s[Q] - s[V] * s[P])
        + 0.5 * car.ixx * s[P] * s[P]
        + 0.5 * car.iyy * s[Q] * s[Q]
        + 0.5 * car.iz * s[R] * s[R]
        + 0.5 * car.sprung_mass * s[W] * s[W]
        + 0.5 * car.engine.inertia * s[OMEGA_E] * s[OMEGA_E]
        + 0.5 * car.clutch_inertia * s[OMEGA_C] * s[OMEGA_C]
        + 0.5 * car.shaft_k * s[TWIST] * s[TWIST]
        - 0.5 * car.sprung_mass * crate::car::G * car.h_s * (s[PHI] * s[PHI] + s[THETA] * s[THETA]);
    let defl = deflections(car, s);
    for i in 0..4 {
        e += 0.5 * car.unsprung[i] * s[ZU_DOT + i] * s[ZU_DOT + i]
            + 0.5 * car.wheel_inertia * s[OMEGA + i] * s[OMEGA + i]
            + 0.5 * car.spring[i] * defl[i] * defl[i]
            + 0.5 * car.kt * s[ZU + i] * s[ZU + i];
    }
    for axle in 0..2 {
        let d = defl[2 * axle] - defl[2 * axle + 1];
        // Each side sees k_arb·(Δ_i − Δ_j); the bar stores ½·k_arb·(Δ_l − Δ_r)².
        e += 0.5 * car.arb[axle] * d * d;
    }
    e
}

#[inline]
fn deflections(car: &Car, s: &State) -> [f64; 4] {
    let mut d = [0.0; 4];
    for i in 0..4 {
        d[i] = s[ZS] - car.xs[i] * s[THETA] + car.ys[i] * s[PHI] - s[ZU + i];
    }
    d
}

/// The state's time derivative at inputs `inp`; `out` receives forces and accelerations.
#[inline]
pub fn derivative(car: &Car, s: &State, inp: &Inputs, out: &mut Outputs) -> State {
    let mut d = [0.0; N];
    let (u, v, r, p, q) = (s[U], s[V], s[R], s[P], s[Q]);
    let ms = car.sprung_mass;
    let ms_h = ms * car.h_s;

    // Suspension: deflections, rates, forces on the sprung mass (up +).
    let defl = deflections(car, s);
    let mut fs = [0.0; 4];
    for i in 0..4 {
        let rate = s[W] - car.xs[i] * q + car.ys[i] * p - s[ZU_DOT + i];
        let opp = i ^ 1;
        fs[i] = car.spring_preload[i]
            - car.spring[i] * defl[i]
            - car.damper[i] * rate
            - car.arb[i / 2] * (defl[i] - defl[opp]);
        d[E_DAMPER] += car.damper[i] * rate * rate;
    }

    let delta = inp.delta;
    let mut sum_fx = 0.0;
    let mut sum_fy = 0.0;
    let mut mz = 0.0;
    let mut p_tyre_to_body = 0.0;
    let mut drive = [0.0; 4];

    // Clutch (Karnopp), drive shaft and differential (seed 000 eqs. 3–12).
    let w_t = inp.ratio * 0.5 * (s[OMEGA] + s[OMEGA + 1]);
    let w_c = s[OMEGA_C];
    let t_shaft = car.shaft_k * s[TWIST] + car.shaft_c * (w_c - w_t);
    let eff = if t_shaft * w_t >= 0.0 {
        car.efficiency
    } else {
        1.0 / car.efficiency
    };
    let t_axle = t_shaft * inp.ratio * eff;
    let t_lock = if car.locking_torque > 0.0 {
        car.locking_torque * smooth_sign(s[OMEGA] - s[OMEGA + 1], 0.5)
    } else {
        0.0
    };
    drive[0] = 0.5 * t_axle - t_lock;
    drive[1] = 0.5 * t_axle + t_lock;
    let w_e = s[OMEGA_E];
    let load = if w_e < car.engine.idle {
        // Idle governor: the load rises as the speed falls below idle.
        inp.load
            .max(((car.engine.idle - w_e) / (0.1 * car.engine.idle)).min(1.0))
    } else {
        inp.load
    };
    let t_e = car.engine.torque(w_e, load);
    let cap = inp.clutch.clamp(0.0, 1.0) * car.clutch_capacity;
    let slip = w_e - w_c;
    let (je, jc) = (car.engine.inertia, car.clutch_inertia);
    let t_cl = if slip.abs() < CLUTCH_BAND {
        // Stuck: the torque that keeps both sides together (seed 000 eq. 8), with a pull
        // that closes the remaining slip in 10 ms; sliding when that exceeds the capacity.
        let stick = (jc * t_e + je * t_shaft) / (je + jc) + je * jc / (je + jc) * slip / 0.01;
        stick.clamp(-cap, cap)
    } else {
        cap * slip.signum()
    };
    d[OMEGA_E] = (t_e - t_cl) / je;
    d[OMEGA_C] = (t_cl - t_shaft) / jc;
    d[TWIST] = w_c - w_t;
    d[E_ENGINE] = t_e * w_e;
    d[E_DRIVELINE] = t_cl * slip + car.shaft_c * (w_c - w_t).powi(2) + t_shaft * w_t
        - (drive[0] * s[OMEGA] + drive[1] * s[OMEGA + 1]);
    out.clutch_slip = slip;

    // Tyre loads and the wheel-centre velocities in each wheel's frame.
    let mut fz = [0.0; 4];
    let mut vx = [0.0; 4];
    let mut vy = [0.0; 4];
    let mut vxw = [0.0; 4];
    let mut vyw = [0.0; 4];
    for i in 0..4 {
        fz[i] = (car.static_load[i] - car.kt * s[ZU + i] - car.ct * s[ZU_DOT + i]).max(0.0);
        vx[i] = u - r * car.y[i];
        vy[i] = v + r * car.x[i];
        let (sd, cd) = inp.sin_cos[i];
        vxw[i] = vx[i] * cd + vy[i] * sd;
        vyw[i] = -vx[i] * sd + vy[i] * cd;
    }
    let mut kappa = [0.0; 4];
    let mut tan_a = [0.0; 4];
    kappa.copy_from_slice(&s[KAPPA..KAPPA + 4]);
    tan_a.copy_from_slice(&s[TAN_ALPHA..TAN_ALPHA + 4]);
    let (tfx, tfy, tmz) = car.tyre.forces4(&kappa, &tan_a, &fz, inp.mu);
    let (inv_sx, inv_sy) = (1.0 / car.tyre.relax_x, 1.0 / car.tyre.relax_y);
    let inv_iw = 1.0 / car.wheel_inertia;
    for i in 0..4 {
        if fz[i] > 0.0 {
            d[E_DAMPER] += car.ct * s[ZU_DOT + i] * s[ZU_DOT + i];
        }
        let (sd, cd) = inp.sin_cos[i];
        let w = s[OMEGA + i];
        let vabs = vxw[i].abs().max(drivelab_models::tyre::V_MIN_MPS);
        d[KAPPA + i] = (w * car.radius - vxw[i] - vabs * kappa[i]) * inv_sx;
        d[TAN_ALPHA + i] = (-vyw[i] - vabs * tan_a[i]) * inv_sy;
        let fxy = tfx[i] * cd - tfy[i] * sd;
        let fyy = tfx[i] * sd + tfy[i] * cd;
        sum_fx += fxy;
        sum_fy += fyy;
        mz += car.x[i] * fyy - car.y[i] * fxy + tmz[i];
        p_tyre_to_body += fxy * vx[i] + fyy * vy[i] + tmz[i] * r;
        let t_rr = car.tyre.rolling_force(fz[i]) * car.radius * smooth_sign(w, 0.5);
        d[OMEGA + i] = (drive[i] - tfx[i] * car.radius - t_rr) * inv_iw;
        d[E_ROLLING] += t_rr * w;
        d[E_TYRE] += tfx[i] * car.radius * w;
        // Unsprung heave (gravity and preloads cancel against the static loads).
        d[ZU + i] = s[ZU_DOT + i];
        d[ZU_DOT + i] =
            ((fz[i] - car.static_load[i]) - (fs[i] - car.spring_preload[i])) / car.unsprung[i];
    }
    out.fz = fz;
    out.fx = tfx;
    out.fy = tfy;
    d[E_TYRE] -= p_tyre_to_body;
    out.delta = delta;
    out.engine_torque = t_e;

    // Aerodynamics: drag at the sprung CG, lift at the axles.
    let drag = car.drag_k * u * u.abs();
    let lift_f = car.lift_k[0] * u * u;
    let lift_r = car.lift_k[1] * u * u;
    let (x_f, x_r) = (car.xs[0], car.xs[2]);
    d[E_AERO] = drag * (u + car.h_s * q) - lift_f * (s[W] - x_f * q) - lift_r * (s[W] - x_r * q);

    let g = crate::car::G;
    let q_theta = -(0..4).map(|i| car.xs[i] * fs[i]).sum::<f64>()
        + ms * g * car.h_s * s[THETA]
        + ms_h * v * r
        - drag * car.h_s
        - (x_f * lift_f + x_r * lift_r);
    let q_phi =
        (0..4).map(|i| car.ys[i] * fs[i]).sum::<f64>() + ms * g * car.h_s * s[PHI] + ms_h * u * r;
    let f_u = sum_fx - drag + car.mass * v * r - ms_h * r * p;
    let f_v = sum_fy - car.mass * u * r - ms_h * r * q;
    // [m, m_s·h; m_s·h, I_yy]·[u̇, q̇] = [f_u, Q_θ];  [m, −m_s·h; −m_s·h, I_xx]·[v̇, ṗ] = [f_v, Q_φ].
    let det_x = car.mass * car.iyy - ms_h * ms_h;
    d[U] = (car.iyy * f_u - ms_h * q_theta) / det_x;
    d[Q] = (car.mass * q_theta - ms_h * f_u) / det_x;
    let det_y = car.mass * car.ixx - ms_h * ms_h;
    d[V] = (car.ixx * f_v + ms_h * q_phi) / det_y;
    d[P] = (car.mass * q_phi + ms_h * f_v) / det_y;
    d[R] = mz / car.iz;
    d[W] = (fs.iter().sum::<f64>() - ms * g + lift_f + lift_r) / ms;
    d[ZS] = s[W];
    d[PHI] = p;
    d[THETA] = q;
    let (sp, cp) = s[PSI].sin_cos();
    d[X] = u * cp - v * sp;
    d[Y] = u * sp + v * cp;
    d[PSI] = r;
    out.a_x = d[U] - v * r;
    out.a_y = d[V] + u * r;
    d
}

/// The state of the car at rest on its springs, moving straight ahead at `speed` [m/s] with
/// the engine at the speed the gear `ratio` gives and the tyres rolling free.
pub fn initial_state(car: &Car, speed: f64, ratio: f64) -> State {
    let mut s = [0.0; N];
    s[U] = speed;
    for i in 0..4 {
        s[OMEGA + i] = speed / car.radius;
    }
    s[OMEGA_E] = ratio * speed / car.radius;
    s[OMEGA_C] = s[OMEGA_E];
    s
}
