//! The unit of a summary key, read from its name: drivelab's keys carry their unit as a
//! suffix (`duration_s`, `fuel_l_per_100km`, `max_jerk_mps3`), and a member of `energy_kwh`
//! without one is in kWh. A key without a unit suffix (counts, ratios, names) has none.

/// Suffixes and their units, longest first where one ends another.
const SUFFIXES: &[(&str, &str)] = &[
    ("_l_per_100km", "l/100 km"),
    ("_per_100km", "/100 km"),
    ("_g_per_kwh", "g/kWh"),
    ("_g_per_km", "g/km"),
    ("_mj_per_kg", "MJ/kg"),
    ("_kg_per_l", "kg/l"),
    ("_n_per_mps2", "N/(m/s)²"),
    ("_n_per_mps", "N/(m/s)"),
    ("_kmh", "km/h"),
    ("_mps3", "m/s³"),
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_rpm", "rpm"),
    ("_kwh", "kWh"),
    ("_kw", "kW"),
    ("_wh", "Wh"),
    ("_nm", "N·m"),
    ("_m2", "m²"),
    ("_km", "km"),
    ("_kg", "kg"),
    ("_gps", "g/s"),
    ("_pct", "%"),
    ("_ms", "ms"),
    ("_mj", "MJ"),
    ("_j", "J"),
    ("_w", "W"),
    ("_n", "N"),
    ("_m", "m"),
    ("_s", "s"),
    ("_l", "l"),
    ("_g", "g"),
    ("_k", "K"),
    ("_hz", "Hz"),
];

/// The unit of a dotted summary key (`energy_kwh.aero` → kWh, `wot.t_0_50_s` → s); empty
/// for none.
pub fn unit_of(key: &str) -> &'static str {
    let parts: Vec<&str> = key.split('.').collect();
    // A list element (`….0.jerk`, `….max_grade_pct_by_gear`) takes its own name's unit.
    let name = parts
        .iter()
        .rev()
        .find(|p| p.parse::<usize>().is_err())
        .copied()
        .unwrap_or("");
    let name = name.strip_suffix("_by_gear").unwrap_or(name);
    match SUFFIXES
        .iter()
        .find(|(s, _)| name.ends_with(s) || name == &s[1..])
    {
        Some((_, u)) => u,
        None if parts.len() > 1 && parts[0] == "energy_kwh" => "kWh",
        None => "",
    }
}

#[cfg(test)]
mod tests {
    use super::unit_of;

    #[test]
    fn units_come_from_the_key() {
        for (key, unit) in [
            ("duration_s", "s"),
            ("fuel_l_per_100km", "l/100 km"),
            ("co2_g_per_km", "g/km"),
            ("energy_kwh.aero", "kWh"),
            ("energy_kwh.residual_pct", "%"),
            ("wot.t_0_50_s", "s"),
            ("average_speed_kmh", "km/h"),
            ("shifts.max_jerk_mps3", "m/s³"),
            ("gradeability.max_grade_pct_by_gear", "%"),
            ("coastdown.f2_n_per_mps2", "N/(m/s)²"),
            ("gearshifts", ""),
            ("vehicle", ""),
            ("shifts.per_shift.3.start_s", "s"),
            ("emissions.nox.g", "g"),
            ("emissions.nox.g_per_km", "g/km"),
            ("emissions.co.g_per_kwh", "g/kWh"),
        ] {
            assert_eq!(unit_of(key), unit, "{key}");
        }
    }
}
