//! Metrics of the standard lateral manoeuvres, from traces.
//!
//! - **ISO 7401 step steer**: t0 is where the steering-wheel angle reaches 50 % of its final
//!   value; the response time is from t0 until the response first reaches 90 % of its steady
//!   state, the peak response time from t0 to its peak; overshoot `(peak − ss)/ss`; steady-state
//!   gains per steering-wheel angle; the TB factor `T_peak(ψ̇)·β_ss`.
//! - **ISO 4138 steady-state circular driving** at constant speed: the understeer gradient
//!   `K = dδ/da_y − L/v²`, δ the road-wheel angle (steering-wheel angle over the ratio), from a
//!   least-squares line over the linear range.
//! - **FMVSS 126 sine with dwell**: yaw rate at COS + 1.0 s and COS + 1.75 s as a share of the
//!   first yaw-rate peak after the steering changes sign, and the CG's lateral displacement at
//!   BOS + 1.07 s.
//!
//! Steady state is the mean over the trace's last `window` seconds.

use serde::Serialize;

fn mean_tail(t: &[f64], x: &[f64], window: f64) -> f64 {
    let end = *t.last().unwrap_or(&0.0);
    let (mut s, mut n) = (0.0, 0);
    for (ti, xi) in t.iter().zip(x) {
        if *ti >= end - window {
            s += xi;
            n += 1;
        }
    }
    if n == 0 {
        0.0
    } else {
        s / n as f64
    }
}

/// Linear interpolation of the first time `x` crosses `level` after index `from`.
fn first_crossing(t: &[f64], x: &[f64], level: f64, from: usize) -> Option<f64> {
    let up = level >= 0.0;
    for i in from.max(1)..t.len() {
        let (a, b) = (x[i - 1], x[i]);
        let crossed = if up {
            a < level && b >= level
        } else {
            a > level && b <= level
        };
        if crossed {
            let f = if b != a { (level - a) / (b - a) } else { 0.0 };
            return Some(t[i - 1] + f * (t[i] - t[i - 1]));
        }
    }
    None
}

/// Value of `x` at time `at` by linear interpolation.
pub fn value_at(t: &[f64], x: &[f64], at: f64) -> Option<f64> {
    let i = t.partition_point(|ti| *ti < at);
    if i == 0 || i >= t.len() {
        return None;
    }
    let f = (at - t[i - 1]) / (t[i] - t[i - 1]);
    Some(x[i - 1] + f * (x[i] - x[i - 1]))
}

/// One response variable's ISO 7401 step metrics.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct StepResponse {
    pub steady_state: f64,
    pub response_time_s: f64,
    pub peak_response_time_s: f64,
    pub peak: f64,
    pub overshoot_pct: f64,
}

/// ISO 7401 metrics of a step steer.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct StepSteerMetrics {
    pub t0_s: f64,
    pub steering_wheel_deg: f64,
    pub yaw_rate_degps: StepResponse,
    pub lateral_accel_mps2: StepResponse,
    pub sideslip_ss_deg: f64,
    /// (ψ̇/δ_H)_ss, 1/s, and (a_y/δ_H)_ss, m/s² per degree of steering-wheel angle.
    pub yaw_rate_gain_per_s: f64,
    pub lateral_accel_gain_mps2_per_deg: f64,
    /// T_peak(ψ̇)·β_ss, s·deg.
    pub tb_factor_s_deg: f64,
}

fn step_response(t: &[f64], x: &[f64], t0: f64, window: f64) -> Option<StepResponse> {
    let ss = mean_tail(t, x, window);
    let i0 = t.partition_point(|ti| *ti < t0);
    let t90 = first_crossing(t, x, 0.9 * ss, i0)?;
    let (mut ip, mut peak) = (i0, x[i0.min(x.len() - 1)]);
    for (i, xi) in x.iter().enumerate().skip(i0) {
        if xi * ss.signum() > peak * ss.signum() {
            peak = *xi;
            ip = i;
        }
    }
    Some(StepResponse {
        steady_state: ss,
        response_time_s: t90 - t0,
        peak_response_time_s: t[ip] - t0,
        peak,
        overshoot_pct: 100.0 * (peak - ss) / ss,
    })
}

/// ISO 7401 step metrics from steering-wheel angle [deg], yaw rate [deg/s], lateral
/// acceleration [m/s²] and sideslip [deg] traces; steady state over the last `window` s.
pub fn step_steer(
    t: &[f64],
    steering_deg: &[f64],
    yaw_rate_degps: &[f64],
    lateral_mps2: &[f64],
    sideslip_deg: &[f64],
    window: f64,
) -> Option<StepSteerMetrics> {
    let sw_final = mean_tail(t, steering_deg, window);
    if sw_final.abs() < 1e-9 {
        return None;
    }
    let t0 = first_crossing(t, steering_deg, 0.5 * sw_final, 0)?;
    let yaw = step_response(t, yaw_rate_degps, t0, window)?;
    let lat = step_response(t, lateral_mps2, t0, window)?;
    let beta = mean_tail(t, sideslip_deg, window);
    Some(StepSteerMetrics {
        t0_s: t0,
        steering_wheel_deg: sw_final,
        yaw_rate_degps: yaw,
        lateral_accel_mps2: lat,
        sideslip_ss_deg: beta,
        yaw_rate_gain_per_s: yaw.steady_state / sw_final,
        lateral_accel_gain_mps2_per_deg: lat.steady_state / sw_final,
        tb_factor_s_deg: yaw.peak_response_time_s * beta,
    })
}

/// FMVSS 126 sine-with-dwell metrics.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SineWithDwellMetrics {
    pub peak_yaw_rate_degps: f64,
    pub yaw_rate_ratio_1_00_pct: f64,
    pub yaw_rate_ratio_1_75_pct: f64,
    pub lateral_displacement_1_07_m: f64,
    /// Limits of S5.2: ≤ 35 % and ≤ 20 %; responsiveness ≥ 1.83 m (GVWR ≤ 3500 kg, A_s ≥ 5A).
    pub stable: bool,
}

/// `bos`, `cos`: begin and completion of steer, s; `lateral_m` the CG's lateral displacement
/// in the initial heading's frame.
pub fn sine_with_dwell(
    t: &[f64],
    steering_deg: &[f64],
    yaw_rate_degps: &[f64],
    lateral_m: &[f64],
    bos: f64,
    cos: f64,
) -> Option<SineWithDwellMetrics> {
    // The steering's sign change after its first peak.
    let i_bos = t.partition_point(|ti| *ti < bos);
    let first_sign = steering_deg
        .iter()
        .skip(i_bos)
        .find(|d| d.abs() > 1e-6)?
        .signum();
    let i_rev = (i_bos..t.len()).find(|&i| steering_deg[i] * first_sign < 0.0)?;
    let i_cos = t.partition_point(|ti| *ti < cos);
    let mut peak = 0.0f64;
    for r in &yaw_rate_degps[i_rev..i_cos.max(i_rev + 1).min(t.len())] {
        if r.abs() > peak.abs() {
            peak = *r;
        }
    }
    // Past COS the peak may still be building; extend the search until the yaw rate falls.
    for r in yaw_rate_degps.iter().skip(i_cos) {
        if r.abs() > peak.abs() && r.signum() == peak.signum() {
            peak = *r;
        } else {
            break;
        }
    }
    if peak == 0.0 {
        return None;
    }
    let r100 = value_at(t, yaw_rate_degps, cos + 1.0)?;
    let r175 = value_at(t, yaw_rate_degps, cos + 1.75)?;
    let y107 = value_at(t, lateral_m, bos + 1.07)?;
    let (p100, p175) = (100.0 * r100 / peak, 100.0 * r175 / peak);
    Some(SineWithDwellMetrics {
        peak_yaw_rate_degps: peak,
        yaw_rate_ratio_1_00_pct: p100,
        yaw_rate_ratio_1_75_pct: p175,
        lateral_displacement_1_07_m: y107,
        stable: p100 <= 35.0 && p175 <= 20.0,
    })
}

/// ISO 4138 constant-speed metrics.
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct SteadyStateCircleMetrics {
    pub speed_kmh: f64,
    /// Steering-wheel-angle gradient, deg per m/s².
    pub steering_gradient_deg_per_mps2: f64,
    /// Understeer gradient, deg per m/s² (road-wheel angle), and deg/g.
    pub understeer_gradient_deg_per_mps2: f64,
    pub understeer_gradient_deg_per_g: f64,
    pub sideslip_gradient_deg_per_mps2: f64,
    pub roll_gradient_deg_per_mps2: f64,
    pub max_lateral_accel_mps2: f64,
    pub characteristic_speed_kmh: Option<f64>,
    /// Fit range, m/s².
    pub fit_from_mps2: f64,
    pub fit_to_mps2: f64,
}

fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        sxy += (a - mx) * (b - my);
        sxx += (a - mx) * (a - mx);
    }
    sxy / sxx
}

/// From a slowly increasing steer at constant speed `u` [m/s]: steering-wheel angle [deg],
/// lateral acceleration, sideslip and roll [deg] traces; fit over `a_y` in `[lo, hi]` m/s².
#[allow(clippy::too_many_arguments)]
pub fn steady_state_circle(
    u: f64,
    wheelbase: f64,
    steer_ratio: f64,
    steering_deg: &[f64],
    lateral_mps2: &[f64],
    sideslip_deg: &[f64],
    roll_deg: &[f64],
    lo: f64,
    hi: f64,
) -> Option<SteadyStateCircleMetrics> {
    let idx: Vec<usize> = (0..lateral_mps2.len())
        .filter(|&i| lateral_mps2[i].abs() >= lo && lateral_mps2[i].abs() <= hi)
        .collect();
    if idx.len() < 10 {
        return None;
    }
    let ay: Vec<f64> = idx.iter().map(|&i| lateral_mps2[i]).collect();
    let pick = |x: &[f64]| idx.iter().map(|&i| x[i]).collect::<Vec<f64>>();
    let sw = slope(&ay, &pick(steering_deg));
    let k_deg = sw / steer_ratio - (wheelbase / (u * u)).to_degrees();
    let k_rad = k_deg.to_radians();
    Some(SteadyStateCircleMetrics {
        speed_kmh: u * 3.6,
        steering_gradient_deg_per_mps2: sw,
        understeer_gradient_deg_per_mps2: k_deg,
        understeer_gradient_deg_per_g: k_deg * crate::car::G,
        sideslip_gradient_deg_per_mps2: slope(&ay, &pick(sideslip_deg)),
        roll_gradient_deg_per_mps2: slope(&ay, &pick(roll_deg)),
        max_lateral_accel_mps2: lateral_mps2.iter().fold(0.0f64, |m, a| m.max(a.abs())),
        characteristic_speed_kmh: (k_rad > 0.0).then(|| (wheelbase / k_rad).sqrt() * 3.6),
        fit_from_mps2: lo,
        fit_to_mps2: hi,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::single_track::SingleTrack;

    #[test]
    fn iso7401_metrics_of_the_linear_model_match_the_reference() {
        // Worked example at 80 km/h, ideal step of 0.028751 rad at the road wheels (ratio 1):
        // T_R(r) = 0.1822 s, T_peak(r) = 0.3964 s, overshoot 1.22 %; a_y 0.3064 s, 0.7073 s.
        let m = SingleTrack {
            mass: 1573.0,
            iz: 2873.0,
            a: 1.10,
            b: 1.58,
            cf: 160_000.0,
            cr: 160_000.0,
            trail_f: 0.0,
            trail_r: 0.0,
        };
        let d: f64 = 0.028751;
        let t_step = 0.5;
        let tr = m.simulate(80.0 / 3.6, |t| if t >= t_step { d } else { 0.0 }, 1e-4, 6.0);
        let t: Vec<f64> = tr.iter().map(|r| r.0).collect();
        let sw: Vec<f64> = t
            .iter()
            .map(|x| if *x >= t_step { d.to_degrees() } else { 0.0 })
            .collect();
        let r: Vec<f64> = tr.iter().map(|x| x.1.to_degrees()).collect();
        let ay: Vec<f64> = tr.iter().map(|x| x.2).collect();
        let b: Vec<f64> = tr.iter().map(|x| x.3.to_degrees()).collect();
        let mt = step_steer(&t, &sw, &r, &ay, &b, 1.0).unwrap();
        let y = mt.yaw_rate_degps;
        assert!((y.response_time_s - 0.1822).abs() < 2e-3, "{y:?}");
        assert!((y.peak_response_time_s - 0.3964).abs() < 3e-3, "{y:?}");
        assert!((y.overshoot_pct - 1.22).abs() < 0.05, "{y:?}");
        let a = mt.lateral_accel_mps2;
        assert!((a.response_time_s - 0.3064).abs() < 2e-3, "{a:?}");
        assert!((a.steady_state - 4.0).abs() < 2e-3);
        assert!(
            (mt.sideslip_ss_deg + 0.1915).abs() < 2e-3,
            "{}",
            mt.sideslip_ss_deg
        );
    }

    #[test]
    fn understeer_gradient_of_a_linear_ramp() {
        // δ = L/R + K·a_y at constant speed with δ_H = i·δ: a line recovers K exactly.
        let (u, l, i, k): (f64, f64, f64, f64) = (80.0 / 3.6, 2.68, 16.0, 0.1009);
        let ay: Vec<f64> = (0..200).map(|j| j as f64 * 0.03).collect();
        let sw: Vec<f64> = ay
            .iter()
            .map(|a| i * ((l / (u * u)).to_degrees() * a + k * a))
            .collect();
        let zero = vec![0.0; ay.len()];
        let m = steady_state_circle(u, l, i, &sw, &ay, &zero, &zero, 0.5, 4.0).unwrap();
        assert!((m.understeer_gradient_deg_per_mps2 - k).abs() < 1e-9);
        assert!((m.characteristic_speed_kmh.unwrap() - 140.4).abs() < 0.2);
    }
}
