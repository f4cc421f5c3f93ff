//! First-order lags with the exact discrete update, and a classic RK4 step.
//!
//! A first-order lag `τ·ẏ = u − y` with the input held constant over a step `h` has the exact
//! solution `y(t+h) = y + (1 − e^{−h/τ})·(u − y)`. drivelab uses this form (not an explicit
//! Euler step) everywhere a lag appears — engine turbo torque build-up, warm-up, actuator
//! lags — so results do not depend on the step size for piecewise-constant inputs and the
//! update is unconditionally stable (`τ → 0` gives `y = u`).
//!
//! [`rk4_step`] integrates a general ODE `ẋ = f(t, x)` over fixed-size state arrays without
//! allocation; it is used where no exact update exists.

/// The gain `1 − e^{−h/τ}` of the exact first-order-lag update; `τ ≤ 0` means no lag (gain 1).
#[inline]
pub fn lag_gain(h: f64, tau: f64) -> f64 {
    if tau <= 0.0 {
        1.0
    } else {
        -(-h / tau).exp_m1()
    }
}

/// The gain of a lag whose `h` and `τ` rarely change, recomputed only when they do (keeps
/// `exp` out of the per-step path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CachedLagGain {
    h: f64,
    tau: f64,
    gain: f64,
}

impl Default for CachedLagGain {
    fn default() -> Self {
        Self {
            h: f64::NAN,
            tau: f64::NAN,
            gain: 1.0,
        }
    }
}

impl CachedLagGain {
    /// `1 − e^{−h/τ}`.
    #[inline]
    pub fn get(&mut self, h: f64, tau: f64) -> f64 {
        if h != self.h || tau != self.tau {
            self.h = h;
            self.tau = tau;
            self.gain = lag_gain(h, tau);
        }
        self.gain
    }

    /// One exact lag step of `y` towards `u`, snapped onto `u` once within
    /// [`SETTLE_TOL`] of it. Without the snap a lag decaying to zero creeps down through
    /// subnormal numbers and then stays on the smallest one for ever, and every operation
    /// on a subnormal costs some hundred cycles (a per-step cost for the whole run).
    #[inline]
    pub fn approach(&mut self, y: f64, u: f64, h: f64, tau: f64) -> f64 {
        if y == u {
            return u;
        }
        let next = y + self.get(h, tau) * (u - y);
        if (u - next).abs() <= SETTLE_TOL * (1.0 + u.abs()) {
            u
        } else {
            next
        }
    }
}

/// How close a lag's output must come to its input to be taken as settled on it
/// ([`CachedLagGain::approach`]): relative to `1 + |u|`, far below any physical resolution.
pub const SETTLE_TOL: f64 = 1e-12;

/// One exact step of `τ·ẏ = u − y` with `u` constant over `h`.
#[inline]
pub fn first_order_step(y: f64, u: f64, h: f64, tau: f64) -> f64 {
    y + lag_gain(h, tau) * (u - y)
}

/// One classic fourth-order Runge–Kutta step of `ẋ = f(t, x)` for an `N`-state system.
pub fn rk4_step<const N: usize>(
    f: impl Fn(f64, &[f64; N]) -> [f64; N],
    t: f64,
    x: &[f64; N],
    h: f64,
) -> [f64; N] {
    let k1 = f(t, x);
    let mut tmp = [0.0; N];
    for i in 0..N {
        tmp[i] = x[i] + 0.5 * h * k1[i];
    }
    let k2 = f(t + 0.5 * h, &tmp);
    for i in 0..N {
        tmp[i] = x[i] + 0.5 * h * k2[i];
    }
    let k3 = f(t + 0.5 * h, &tmp);
    for i in 0..N {
        tmp[i] = x[i] + h * k3[i];
    }
    let k4 = f(t + h, &tmp);
    let mut out = [0.0; N];
    for i in 0..N {
        out[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A lag released to zero settles on exactly zero — it never creeps through subnormal
    /// numbers — and follows the exact lag until it is within the tolerance.
    #[test]
    fn a_released_lag_settles_on_its_input_without_subnormals() {
        let (h, tau) = (1e-3, 0.05);
        let mut g = CachedLagGain::default();
        let (mut y, mut exact) = (1.0f64, 1.0f64);
        let mut settled_at = None;
        for k in 0..200_000 {
            y = g.approach(y, 0.0, h, tau);
            exact = first_order_step(exact, 0.0, h, tau);
            assert!(y == 0.0 || y.is_normal(), "step {k}: {y:e} is subnormal");
            if y == 0.0 {
                settled_at.get_or_insert(k);
            } else {
                assert_eq!(y, exact, "step {k}: the lag left the exact update");
            }
        }
        // e^{−t/τ} reaches 1e-12 at t = τ·ln(1e12) ≈ 1.38 s.
        let k = settled_at.expect("the lag never settled") as f64;
        assert!(
            (k * h - tau * 1e12f64.ln()).abs() < 2.0 * h,
            "settled at {} s",
            k * h
        );
        // Towards a non-zero input it settles onto the input itself.
        let mut y = 0.0;
        for _ in 0..10_000 {
            y = g.approach(y, 0.8, h, tau);
        }
        assert_eq!(y, 0.8);
    }

    /// A first-order lag stepped at any step size equals the closed form `1 − e^{−t/τ}`.
    #[test]
    fn first_order_lag_matches_exact_solution_at_any_step() {
        let tau = 0.37;
        for &h in &[1e-4, 1e-3, 1e-2, 0.1] {
            let mut y = 0.0;
            let n = (2.0 / h) as usize;
            for k in 1..=n {
                y = first_order_step(y, 1.0, h, tau);
                let t = k as f64 * h;
                let exact = 1.0 - (-t / tau).exp();
                assert!((y - exact).abs() < 1e-12, "h={h} t={t}: {y} vs {exact}");
            }
        }
    }

    #[test]
    fn cached_gain_equals_direct_gain() {
        let mut c = CachedLagGain::default();
        assert_eq!(c.get(1e-3, 0.5), lag_gain(1e-3, 0.5));
        assert_eq!(c.get(1e-3, 0.7), lag_gain(1e-3, 0.7));
    }

    #[test]
    fn zero_time_constant_passes_input_through() {
        assert_eq!(first_order_step(3.0, 5.0, 1e-3, 0.0), 5.0);
    }

    /// RK4 on a harmonic oscillator: error is fourth order and energy drift tiny.
    #[test]
    fn rk4_is_fourth_order() {
        let f = |_t: f64, x: &[f64; 2]| [x[1], -x[0]];
        let err = |h: f64| {
            let mut x = [1.0, 0.0];
            let n = (1.0 / h).round() as usize;
            for k in 0..n {
                x = rk4_step(f, k as f64 * h, &x, h);
            }
            (x[0] - 1.0f64.cos()).abs()
        };
        let (e1, e2) = (err(0.1), err(0.05));
        let order = (e1 / e2).log2();
        assert!(order > 3.8 && order < 4.2, "observed order {order}");
    }
}
