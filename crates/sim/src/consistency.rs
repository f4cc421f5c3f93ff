//! Consistency between sections of a vehicle file: settings each valid alone that together
//! keep the vehicle from doing what its parts could.
//!
//! [`crate::plausibility`] refuses what no vehicle can have; this module **warns** where the
//! vehicle runs but not as its sections suggest, naming both fields (`drivelab check` and
//! `drivelab run` print the warnings):
//! * **ECU torque limit below full load**: the ECU requests indicated torque (above motoring)
//!   up to `ecu.max_torque_nm`; the engine delivers that less its friction. Where
//!   `full_load(n) + friction(n)` exceeds the limit, the full-load curve is never reached;
//! * **idle below the full-load curve**: an idle speed (engine or ECU) below the curve's first
//!   speed runs the engine where its torque is not given (the curve is held flat there);
//! * **pedal map short of full load**: at 100 % pedal the map requests less than
//!   `full_load(n) + friction(n)` at some speed of the curve, so full throttle is not full load.
//!
//! Each check compares at the full-load curve's own speeds, with a tolerance of 0.5 % (a map
//! rounded to whole N·m is not a finding).

use crate::vehicle::VehicleParams;

/// Relative shortfall below which nothing is reported.
const TOLERANCE: f64 = 0.005;

fn interp(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.iter().position(|&v| v >= x) {
        None => *ys.last().unwrap_or(&0.0),
        Some(0) => ys[0],
        Some(i) => {
            let t = (x - xs[i - 1]) / (xs[i] - xs[i - 1]);
            ys[i - 1] + t * (ys[i] - ys[i - 1])
        }
    }
}

/// The warnings of `p` (empty when its sections agree).
pub fn warnings(p: &VehicleParams) -> Vec<String> {
    let mut out = Vec::new();
    let e = &p.engine;
    let fl = &e.full_load;
    let fr = &e.friction;
    // Indicated torque the full-load curve needs at each of its speeds.
    let need: Vec<(f64, f64, f64)> = fl
        .speed_rpm
        .iter()
        .zip(&fl.torque_nm)
        .map(|(&n, &t)| (n, t, t + interp(&fr.speed_rpm, &fr.torque_nm, n)))
        .collect();
    if let Some(&(n, t, ind)) = need.iter().max_by(|a, b| a.2.total_cmp(&b.2)) {
        let cap = p.ecu.max_torque_nm;
        if cap < ind * (1.0 - TOLERANCE) {
            let reach = need
                .iter()
                .map(|&(_, t, i)| t - (i - cap).max(0.0))
                .fold(f64::NEG_INFINITY, f64::max);
            out.push(format!(
                "ecu.max_torque_nm = {cap} N·m is below what engine.full_load.torque_nm needs: {t} N·m at {n} rpm is {ind:.0} N·m indicated (with engine.friction); the engine delivers at most {reach:.0} N·m"
            ));
        }
        let pedal = &p.ecu.pedal_map;
        if let Some(row) = pedal
            .pedal_pct
            .iter()
            .position(|&x| x >= 100.0)
            .and_then(|i| pedal.torque_nm.get(i))
        {
            if let Some(&(n, t, ind)) = need.iter().find(|&&(n, _, ind)| {
                interp(&pedal.speed_rpm, row, n).min(cap) < ind.min(cap) * (1.0 - TOLERANCE)
            }) {
                let got = interp(&pedal.speed_rpm, row, n);
                out.push(format!(
                    "ecu.pedal_map at 100 % asks for {got:.0} N·m at {n} rpm, where engine.full_load.torque_nm ({t} N·m) needs {:.0} N·m indicated: full throttle does not reach full load",
                    ind.min(cap)
                ));
            }
        }
    }
    if let Some(&first) = fl.speed_rpm.first() {
        for (field, idle) in [
            ("engine.idle_speed_rpm", e.idle_speed_rpm),
            ("ecu.idle_speed_rpm", p.ecu.idle_speed_rpm),
        ] {
            if idle < first * (1.0 - TOLERANCE) {
                out.push(format!(
                    "{field} = {idle} rpm is below engine.full_load.speed_rpm[0] = {first} rpm: the engine idles where its full load is not given"
                ));
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const PRESETS: &[&str] = &[
        include_str!("../../../data/presets/city-bus.toml"),
        include_str!("../../../data/presets/city-bus-at.toml"),
        include_str!("../../../data/presets/city-bus-at6.toml"),
        include_str!("../../../data/presets/hybrid-truck.toml"),
        include_str!("../../../data/presets/long-haul-40t.toml"),
        include_str!("../../../data/presets/delivery-truck-12t.toml"),
        include_str!("../../../data/presets/coach-24t.toml"),
    ];

    fn bus() -> VehicleParams {
        toml::from_str(PRESETS[0]).unwrap()
    }

    #[test]
    fn the_presets_are_consistent() {
        for text in PRESETS {
            let p: VehicleParams = toml::from_str(text).unwrap();
            assert_eq!(warnings(&p), Vec::<String>::new(), "{}", p.name);
        }
    }

    /// The trial's findings, each named by both fields.
    #[test]
    fn inconsistent_sections_are_named() {
        let mut p = bus();
        p.ecu.max_torque_nm *= 0.8;
        let w = warnings(&p);
        assert!(
            w.iter().any(
                |m| m.contains("ecu.max_torque_nm") && m.contains("engine.full_load.torque_nm")
            ),
            "{w:?}"
        );
        let mut p = bus();
        p.ecu.idle_speed_rpm = 0.5 * p.engine.full_load.speed_rpm[0];
        let w = warnings(&p);
        assert!(
            w.iter()
                .any(|m| m.contains("ecu.idle_speed_rpm")
                    && m.contains("engine.full_load.speed_rpm[0]")),
            "{w:?}"
        );
        let mut p = bus();
        for row in p.ecu.pedal_map.torque_nm.iter_mut() {
            for t in row.iter_mut() {
                *t *= 0.7;
            }
        }
        let w = warnings(&p);
        assert!(
            w.iter()
                .any(|m| m.contains("ecu.pedal_map") && m.contains("full load")),
            "{w:?}"
        );
    }
}
