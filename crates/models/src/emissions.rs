//! Engine-out emissions from look-up tables (seed 004, §2.1: "the engine emission values are
//! also calculated using look-up tables").
//!
//! # Model
//! Each species `k` (NOx, PM, HC, CO) has an optional map of its mass flow over engine speed ×
//! net torque, `ṁ_k(ω, T)` in g/h, on its own axes, read like the fuel map (bilinear, clamped
//! at the edges). The flow counts only while the engine burns fuel: under fuel cut (motoring,
//! `T ≤ −T_fr`) and with the engine stopped it is zero. The engine integrates each species'
//! mass over the model step, `m_k += ṁ_k·h` (signals `Engine_NOxMass_kg` …, in kg like the
//! fuel's), at the step's start-of-step speed and its net
//! torque — the operating point its fuel flow is read at.
//!
//! # Decisions
//! - Engine-out values only: no after-treatment (SCR, DPF) and no cold-start correction; a map
//!   measured after the after-treatment (tailpipe) is used as given.
//! - A species without a map is absent from the results, not zero.
//! - The presets carry no maps: no public source gives engine-out maps for their engines.

use drivelab_core::table::{Extrapolation, Table2D};
use drivelab_core::units::RPM_TO_RADPS;
use drivelab_core::CoreError;
use serde::{Deserialize, Serialize};

pub use drivelab_core::emission::SPECIES;

/// One species' map as written in a vehicle file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissionMapParams {
    pub speed_rpm: Vec<f64>,
    pub torque_nm: Vec<f64>,
    /// One row per speed, one value per torque, g/h.
    pub flow_g_per_h: Vec<Vec<f64>>,
}

/// `[engine.emissions]`: a map per species, each optional (at least one).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EmissionsParams {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nox: Option<EmissionMapParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pm: Option<EmissionMapParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hc: Option<EmissionMapParams>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub co: Option<EmissionMapParams>,
}

/// The validated maps, in g/s over (rad/s, N·m), by [`SPECIES`] index.
#[derive(Debug, Clone)]
pub struct Emissions {
    maps: Vec<(usize, Table2D)>,
}

impl EmissionsParams {
    fn by_index(&self) -> [Option<&EmissionMapParams>; 4] {
        [
            self.nox.as_ref(),
            self.pm.as_ref(),
            self.hc.as_ref(),
            self.co.as_ref(),
        ]
    }

    /// Validates the maps: monotonic axes, one value per point, flows ≥ 0.
    pub fn build(&self) -> Result<Emissions, CoreError> {
        let mut maps = Vec::new();
        for (k, m) in self.by_index().into_iter().enumerate() {
            let Some(m) = m else { continue };
            let key = SPECIES[k].0;
            for (i, row) in m.flow_g_per_h.iter().enumerate() {
                if let Some((j, v)) = row
                    .iter()
                    .enumerate()
                    .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
                {
                    return Err(CoreError::param(
                        format!("engine.emissions.{key}.flow_g_per_h[{i}][{j}]"),
                        v,
                        "a mass flow ≥ 0 g/h",
                    ));
                }
            }
            let t = Table2D::named(
                &format!("engine.emissions.{key}"),
                ["speed_rpm", "torque_nm"],
                m.speed_rpm.clone(),
                m.torque_nm.clone(),
                m.flow_g_per_h.clone(),
                Extrapolation::Clamp,
            )?
            .scaled(RPM_TO_RADPS, 1.0, 1.0 / 3600.0);
            maps.push((k, t));
        }
        if maps.is_empty() {
            return Err(CoreError::param(
                "engine.emissions",
                "no map",
                "a map for at least one of nox, pm, hc, co (or no [engine.emissions] section)",
            ));
        }
        Ok(Emissions { maps })
    }
}

impl Emissions {
    /// The species mapped, as [`SPECIES`] indices.
    pub fn species(&self) -> impl Iterator<Item = usize> + '_ {
        self.maps.iter().map(|(k, _)| *k)
    }

    /// Each mapped species' flow at (`w` rad/s, `t` N·m), g/s, in [`Emissions::species`] order.
    #[inline]
    pub fn flows(&self, w: f64, t: f64) -> impl Iterator<Item = f64> + '_ {
        self.maps.iter().map(move |(_, m)| m.eval(w, t).max(0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(v: f64) -> EmissionMapParams {
        EmissionMapParams {
            speed_rpm: vec![600.0, 2000.0],
            torque_nm: vec![0.0, 1000.0],
            flow_g_per_h: vec![vec![v, 2.0 * v], vec![3.0 * v, 4.0 * v]],
        }
    }

    #[test]
    fn a_map_reads_bilinear_in_grams_per_second() {
        let e = EmissionsParams {
            nox: Some(map(3600.0)),
            co: Some(map(36.0)),
            ..Default::default()
        }
        .build()
        .unwrap();
        assert_eq!(e.species().collect::<Vec<_>>(), vec![0, 3]);
        let w = 1300.0 * RPM_TO_RADPS;
        let f: Vec<f64> = e.flows(w, 500.0).collect();
        // The map's centre: the mean of its corners, 2.5 × the first corner.
        assert!((f[0] - 2.5).abs() < 1e-12 && (f[1] - 0.025).abs() < 1e-12);
    }

    #[test]
    fn bad_maps_are_refused_by_field() {
        let mut m = map(1.0);
        m.flow_g_per_h[1][0] = -1.0;
        let e = EmissionsParams {
            pm: Some(m),
            ..Default::default()
        }
        .build()
        .unwrap_err()
        .to_string();
        assert!(e.contains("engine.emissions.pm.flow_g_per_h[1][0]"), "{e}");
        let none = EmissionsParams::default().build().unwrap_err().to_string();
        assert!(none.contains("at least one"), "{none}");
    }
}
