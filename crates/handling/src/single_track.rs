//! The linear single-track ("bicycle") model: the closed-form reference the 14-DOF car is
//! checked against at small steering angles.
//!
//! States v (lateral velocity) and r (yaw rate) at constant forward speed u; road-wheel angle
//! δ; axle cornering stiffnesses C_f, C_r (two tyres each); a, b the CG-to-axle distances:
//! ```text
//! m·(v̇ + u·r) = F_yf + F_yr,   I_z·ṙ = a·F_yf − b·F_yr,
//! α_f = δ − (v + a·r)/u,  α_r = −(v − b·r)/u,  F_y = C·α
//! ```
//! Steady state: `K_us = (m/L)·(b/C_f − a/C_r)`, `r/δ = u/(L + K_us·u²)`,
//! `a_y/δ = u²/(L + K_us·u²)`, `β/δ = (b − m·a·u²/(C_r·L))/(L + K_us·u²)`.
//! The tyres' aligning moments enter as pneumatic trails t_f, t_r (the contact force acts
//! t behind the axle): the yaw moment is `(a − t_f)·F_yf − (b + t_r)·F_yr`, which gives
//! `K_us = (m/L')·((b + t_r)/C_f − (a − t_f)/C_r)` with `L' = L − t_f + t_r`; the gains keep
//! their form. With zero trails this is the textbook model.
//! Transient (zero trails): `s² + 2ζω_n·s + ω_n²` with `2ζω_n = (C_f+C_r)/(m·u) + (C_f·a² + C_r·b²)/(I_z·u)`
//! and `ω_n² = C_f·C_r·L²/(m·I_z·u²) + (C_r·b − C_f·a)/I_z`.

/// A single-track model's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SingleTrack {
    pub mass: f64,
    pub iz: f64,
    pub a: f64,
    pub b: f64,
    pub cf: f64,
    pub cr: f64,
    /// Pneumatic trails, m (0 for the textbook model).
    pub trail_f: f64,
    pub trail_r: f64,
}

impl SingleTrack {
    pub fn wheelbase(&self) -> f64 {
        self.a + self.b
    }

    /// Understeer gradient, rad/(m/s²).
    pub fn understeer_gradient(&self) -> f64 {
        let (af, br) = (self.a - self.trail_f, self.b + self.trail_r);
        self.mass / (af + br) * (br / self.cf - af / self.cr)
    }

    fn denominator(&self, u: f64) -> f64 {
        self.wheelbase() + self.understeer_gradient() * u * u
    }

    /// Steady-state yaw-rate gain r/δ, 1/s.
    pub fn yaw_rate_gain(&self, u: f64) -> f64 {
        u / self.denominator(u)
    }

    /// Steady-state lateral-acceleration gain a_y/δ, m/s²/rad.
    pub fn lateral_gain(&self, u: f64) -> f64 {
        u * u / self.denominator(u)
    }

    /// Steady-state sideslip gain β/δ at the CG.
    pub fn sideslip_gain(&self, u: f64) -> f64 {
        let (af, br) = (self.a - self.trail_f, self.b + self.trail_r);
        self.b / u * self.yaw_rate_gain(u)
            - self.mass * af / ((af + br) * self.cr) * self.lateral_gain(u)
    }

    /// Characteristic speed √(L/K_us), m/s (understeering cars only).
    pub fn characteristic_speed(&self) -> Option<f64> {
        let k = self.understeer_gradient();
        (k > 0.0).then(|| (self.wheelbase() / k).sqrt())
    }

    /// Undamped natural frequency ω_n [rad/s] and damping ratio ζ at speed u.
    pub fn natural_frequency_and_damping(&self, u: f64) -> (f64, f64) {
        let (m, iz, a, b, cf, cr) = (self.mass, self.iz, self.a, self.b, self.cf, self.cr);
        let l = a + b;
        let wn2 = cf * cr * l * l / (m * iz * u * u) + (cr * b - cf * a) / iz;
        let two_zw = (cf + cr) / (m * u) + (cf * a * a + cr * b * b) / (iz * u);
        let wn = wn2.sqrt();
        (wn, two_zw / (2.0 * wn))
    }

    /// Time derivative of (v, r) at road-wheel angle `delta` and speed u.
    pub fn derivative(&self, u: f64, v: f64, r: f64, delta: f64) -> (f64, f64) {
        let fyf = self.cf * (delta - (v + self.a * r) / u);
        let fyr = self.cr * (-(v - self.b * r) / u);
        (
            (fyf + fyr) / self.mass - u * r,
            ((self.a - self.trail_f) * fyf - (self.b + self.trail_r) * fyr) / self.iz,
        )
    }

    /// Response to a road-wheel angle history `delta(t)` at speed u: (t, r, a_y, β) every `dt`
    /// by RK4 over `duration`.
    pub fn simulate(
        &self,
        u: f64,
        delta: impl Fn(f64) -> f64,
        dt: f64,
        duration: f64,
    ) -> Vec<(f64, f64, f64, f64)> {
        let n = (duration / dt).round() as usize;
        let (mut v, mut r) = (0.0, 0.0);
        let mut out = Vec::with_capacity(n + 1);
        for k in 0..=n {
            let t = k as f64 * dt;
            let (dv, _) = self.derivative(u, v, r, delta(t));
            out.push((t, r, dv + u * r, (v / u).atan()));
            let (k1v, k1r) = self.derivative(u, v, r, delta(t));
            let (k2v, k2r) = self.derivative(
                u,
                v + 0.5 * dt * k1v,
                r + 0.5 * dt * k1r,
                delta(t + 0.5 * dt),
            );
            let (k3v, k3r) = self.derivative(
                u,
                v + 0.5 * dt * k2v,
                r + 0.5 * dt * k2r,
                delta(t + 0.5 * dt),
            );
            let (k4v, k4r) = self.derivative(u, v + dt * k3v, r + dt * k3r, delta(t + dt));
            v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            r += dt / 6.0 * (k1r + 2.0 * k2r + 2.0 * k3r + k4r);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The physics reference's worked example (m 1573 kg, I_z 2873 kg·m², a 1.10 m, b 1.58 m,
    /// 80 000 N/rad per tyre).
    pub fn example() -> SingleTrack {
        SingleTrack {
            mass: 1573.0,
            iz: 2873.0,
            a: 1.10,
            b: 1.58,
            cf: 160_000.0,
            cr: 160_000.0,
            trail_f: 0.0,
            trail_r: 0.0,
        }
    }

    #[test]
    fn closed_forms_match_the_worked_example() {
        let m = example();
        assert!((m.understeer_gradient() - 1.7608e-3).abs() < 1e-7);
        assert!((m.characteristic_speed().unwrap() - 39.013).abs() < 1e-3);
        for (kmh, rg, ag, bg, wn, z) in [
            (40.0, 3.83488, 42.610, 0.37338, 18.876, 0.977),
            (80.0, 6.26059, 139.124, -0.11627, 10.446, 0.883),
            (120.0, 7.18938, 239.646, -0.62625, 7.959, 0.772),
        ] {
            let u = kmh / 3.6;
            assert!((m.yaw_rate_gain(u) - rg).abs() < 1e-4, "{kmh}");
            assert!((m.lateral_gain(u) - ag).abs() < 2e-3, "{kmh}");
            assert!((m.sideslip_gain(u) - bg).abs() < 1e-4, "{kmh}");
            let (w, zeta) = m.natural_frequency_and_damping(u);
            assert!(
                (w - wn).abs() < 2e-3 && (zeta - z).abs() < 1e-3,
                "{kmh}: {w} {zeta}"
            );
        }
    }

    #[test]
    fn trails_keep_the_closed_forms_consistent_with_the_simulation() {
        let m = SingleTrack {
            trail_f: 0.03,
            trail_r: 0.025,
            ..example()
        };
        let u = 25.0;
        let tr = m.simulate(u, |_| 0.01, 1e-3, 8.0);
        let (_, r, ay, beta) = *tr.last().unwrap();
        assert!((r / 0.01 - m.yaw_rate_gain(u)).abs() < 1e-6 * m.yaw_rate_gain(u).abs() + 1e-9);
        assert!((ay / 0.01 - m.lateral_gain(u)).abs() < 1e-3);
        assert!(
            (beta.tan() / 0.01 - m.sideslip_gain(u)).abs() < 1e-4,
            "{} {}",
            beta.tan() / 0.01,
            m.sideslip_gain(u)
        );
        assert!(m.understeer_gradient() > example().understeer_gradient());
    }

    #[test]
    fn simulated_step_settles_on_the_closed_form() {
        let m = example();
        let u = 80.0 / 3.6;
        let d = 0.028751;
        let tr = m.simulate(u, |t| if t > 0.0 { d } else { 0.0 }, 1e-3, 4.0);
        let (_, r, ay, _) = *tr.last().unwrap();
        assert!(
            (r - 0.18).abs() < 1e-4 && (ay - 4.0).abs() < 2e-3,
            "{r} {ay}"
        );
    }
}
