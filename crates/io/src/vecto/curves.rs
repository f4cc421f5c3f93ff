//! Readers of VECTO's numeric component files, each into drivelab's units and conventions.
//!
//! | file    | columns (VECTO)                                   | drivelab form |
//! |---------|---------------------------------------------------|---------------|
//! | `.vfld` | n [rpm], full-load torque [Nm], drag torque [Nm], PT1 [s] | [`FullLoad`]: drag as it is in the file (≤ 0, motoring); drivelab's friction curve is its negative |
//! | `.vmap` | n [rpm], torque [Nm], fuel [g/h] (scattered)      | [`FuelMapPoints`], gridded by [`super::fuel_map`] |
//! | `.vtlm` | input speed [rpm], input torque [Nm], loss [Nm] (+ efficiency, ignored) | [`LossMapParams`] on its grid |
//! | `.vrlm` | retarder speed [rpm], loss torque [Nm]            | [`RetarderCurve`] |
//! | `.vgbs` | torque [Nm], downshift speed [rpm], upshift speed [rpm] | [`ShiftPolygon`] |
//! | `.vtcc` | speed ratio ν, torque ratio μ, input torque at 1000 rpm [Nm] | [`TorqueConverterCurve`] |
//! | `.vcdv` | vehicle speed [km/h], CdA factor [-]              | [`CdaSpeedFactor`] |
//!
//! Curves over one axis must have that axis strictly increasing; the error names the line.

use std::collections::BTreeSet;

use drivelab_models::chassis::CdaSpeedFactor;
use drivelab_models::loss_map::LossMapParams;
use drivelab_models::retarder::RetarderCurve;

use super::scatter::{axis, Scatter};
use super::table::{self, check_increasing, Col, KMH, NM, NONE, RPM, SECONDS};
use crate::error::IoError;

const SPEED: Col = Col {
    name: "engine speed",
    aliases: &["n", "engine speed", "speed", "rpm", "n_eng"],
    units: RPM,
    required: true,
};

/// A `.vfld`: full-load and drag (motoring) torque, and the PT1 time constant.
#[derive(Debug, Clone, PartialEq)]
pub struct FullLoad {
    pub speed_rpm: Vec<f64>,
    pub full_load_nm: Vec<f64>,
    /// Motoring torque as VECTO writes it (≤ 0).
    pub drag_nm: Vec<f64>,
    /// Torque build-up time constant, s (absent in some files).
    pub pt1_s: Option<Vec<f64>>,
}

/// Reads a `.vfld`.
pub fn read_vfld(text: &str, source: &str) -> Result<FullLoad, IoError> {
    let cols = [
        SPEED,
        Col {
            name: "full-load torque",
            aliases: &[
                "mfull",
                "m_max",
                "m_fl",
                "full load torque",
                "mmax",
                "max torque",
            ],
            units: NM,
            required: true,
        },
        Col {
            name: "drag torque",
            aliases: &[
                "mdrag",
                "m_min",
                "m_frict",
                "drag torque",
                "mmin",
                "motoring torque",
            ],
            units: NM,
            required: true,
        },
        Col {
            name: "PT1",
            aliases: &["pt1"],
            units: SECONDS,
            required: false,
        },
    ];
    let t = table::read(text, source, &cols)?;
    check_increasing(&t, t.col(0), "engine speed", source)?;
    if t.len() < 2 {
        return Err(IoError::content(
            source,
            "one row; a full-load curve needs at least two speeds",
        ));
    }
    for (i, (&m, &d)) in t.col(1).iter().zip(t.col(2)).enumerate() {
        if m < 0.0 || d > 0.0 {
            return Err(IoError::content(
                format!("{source}:{}", t.lines[i]),
                format!("full-load torque {m} N·m and drag torque {d} N·m; expected full load ≥ 0 and drag ≤ 0 (VECTO writes motoring torque as negative)"),
            ));
        }
    }
    if let Some(p) = &t.columns[3] {
        if let Some(i) = p.iter().position(|x| *x < 0.0) {
            return Err(IoError::content(
                format!("{source}:{}", t.lines[i]),
                format!("PT1 = {} s; expected a time constant ≥ 0", p[i]),
            ));
        }
    }
    Ok(FullLoad {
        speed_rpm: t.col(0).to_vec(),
        full_load_nm: t.col(1).to_vec(),
        drag_nm: t.col(2).to_vec(),
        pt1_s: t.columns[3].clone(),
    })
}

/// A `.vmap`: scattered fuel-flow points.
#[derive(Debug, Clone, PartialEq)]
pub struct FuelMapPoints {
    pub speed_rpm: Vec<f64>,
    pub torque_nm: Vec<f64>,
    pub fuel_g_per_h: Vec<f64>,
    /// File line of each point.
    pub lines: Vec<usize>,
}

/// Reads a `.vmap`.
pub fn read_vmap(text: &str, source: &str) -> Result<FuelMapPoints, IoError> {
    let cols = [
        SPEED,
        Col {
            name: "torque",
            aliases: &["torque", "me", "m", "engine torque"],
            units: NM,
            required: true,
        },
        Col {
            name: "fuel consumption",
            aliases: &["fuel consumption", "fc", "fuel", "fuel flow"],
            units: table::GRAMS_PER_HOUR,
            required: true,
        },
    ];
    let t = table::read(text, source, &cols)?;
    if let Some(i) = t.col(2).iter().position(|x| *x < 0.0) {
        return Err(IoError::content(
            format!("{source}:{}", t.lines[i]),
            format!("fuel consumption {} g/h; expected ≥ 0", t.col(2)[i]),
        ));
    }
    if let Some(i) = t.col(0).iter().position(|x| *x < 0.0) {
        return Err(IoError::content(
            format!("{source}:{}", t.lines[i]),
            format!("engine speed {} rpm; expected ≥ 0", t.col(0)[i]),
        ));
    }
    Ok(FuelMapPoints {
        speed_rpm: t.col(0).to_vec(),
        torque_nm: t.col(1).to_vec(),
        fuel_g_per_h: t.col(2).to_vec(),
        lines: t.lines.clone(),
    })
}

/// Reads a `.vtlm`: input speed × input torque → torque loss. A full grid (rows in any order)
/// is taken as it is; an incomplete one is triangulated and resampled onto its own speeds ×
/// torques ([`super::scatter`]), as VECTO interpolates it, and the returned note says so.
pub fn read_vtlm(text: &str, source: &str) -> Result<(LossMapParams, Option<String>), IoError> {
    let cols = [
        Col {
            name: "input speed",
            aliases: &["input speed", "n", "n_in", "speed"],
            units: RPM,
            required: true,
        },
        Col {
            name: "input torque",
            aliases: &["input torque", "m", "m_in", "torque"],
            units: NM,
            required: true,
        },
        Col {
            name: "torque loss",
            aliases: &["torque loss", "m_loss", "loss", "loss torque"],
            units: NM,
            required: true,
        },
    ];
    let t = table::read(text, source, &cols)?;
    if let Some(i) = t.col(2).iter().position(|v| *v < 0.0) {
        return Err(IoError::content(
            format!("{source}:{}", t.lines[i]),
            format!("torque loss {} N·m; expected ≥ 0", t.col(2)[i]),
        ));
    }
    let (xs, ys, zs, note) = match grid(&t, source, "input speed", "input torque")? {
        Ok((xs, ys, zs)) => (xs, ys, zs, None),
        Err(gap) => {
            let s = Scatter::new(
                t.col(0),
                t.col(1),
                t.col(2),
                &t.lines,
                source,
                ["rpm", "N·m"],
            )?;
            let xs = axis(t.col(0), 0.0);
            let ys = axis(t.col(1), 0.0);
            let (zs, outside) = s.resample(&xs, &ys, source)?;
            let name = std::path::Path::new(source)
                .file_name()
                .and_then(|f| f.to_str())
                .unwrap_or(source);
            let note = format!(
                "loss map {name}: not a full grid ({gap}); triangulated and resampled onto {} speeds × {} torques{}",
                xs.len(),
                ys.len(),
                if outside > 0 {
                    format!(", {outside} nodes outside the declared points continued along torque")
                } else {
                    String::new()
                }
            );
            (xs, ys, zs, Some(note))
        }
    };
    Ok((
        LossMapParams {
            input_speed_rpm: xs,
            input_torque_nm: ys,
            loss_nm: zs,
        },
        note,
    ))
}

/// Builds a rectilinear grid from `(x, y, z)` rows; every combination must appear exactly once.
/// An incomplete grid gives `Ok(Err(description of the first gap))`.
#[allow(clippy::type_complexity)]
fn grid(
    t: &table::VTable,
    source: &str,
    xname: &str,
    yname: &str,
) -> Result<Result<(Vec<f64>, Vec<f64>, Vec<Vec<f64>>), String>, IoError> {
    let key = |v: f64| v.to_bits();
    let xs: Vec<f64> = sorted_unique(t.col(0));
    let ys: Vec<f64> = sorted_unique(t.col(1));
    let mut zs = vec![vec![f64::NAN; ys.len()]; xs.len()];
    let mut seen = BTreeSet::new();
    for r in 0..t.len() {
        let (x, y, z) = (t.col(0)[r], t.col(1)[r], t.col(2)[r]);
        if !seen.insert((key(x), key(y))) {
            return Err(IoError::content(
                format!("{source}:{}", t.lines[r]),
                format!("{xname} {x} and {yname} {y} appear twice"),
            ));
        }
        let i = xs.partition_point(|v| *v < x);
        let j = ys.partition_point(|v| *v < y);
        zs[i][j] = z;
    }
    for (i, row) in zs.iter().enumerate() {
        if let Some(j) = row.iter().position(|z| z.is_nan()) {
            return Ok(Err(format!(
                "no row for {xname} {} and {yname} {}",
                xs[i], ys[j]
            )));
        }
    }
    Ok(Ok((xs, ys, zs)))
}

fn sorted_unique(v: &[f64]) -> Vec<f64> {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s.dedup();
    s
}

/// Reads a `.vrlm` (retarder loss torque over retarder speed).
pub fn read_vrlm(text: &str, source: &str) -> Result<RetarderCurve, IoError> {
    let cols = [
        Col {
            name: "retarder speed",
            aliases: &["retarder speed", "n", "speed"],
            units: RPM,
            required: true,
        },
        Col {
            name: "loss torque",
            aliases: &["loss torque", "torque loss", "m_loss", "torque"],
            units: NM,
            required: true,
        },
    ];
    let t = table::read(text, source, &cols)?;
    check_increasing(&t, t.col(0), "retarder speed", source)?;
    if let Some(i) = t.col(1).iter().position(|x| *x < 0.0) {
        return Err(IoError::content(
            format!("{source}:{}", t.lines[i]),
            format!("loss torque {} N·m; expected ≥ 0", t.col(1)[i]),
        ));
    }
    Ok(RetarderCurve {
        speed_rpm: t.col(0).to_vec(),
        torque_nm: t.col(1).to_vec(),
    })
}

/// Shift polygons (`.vgbs`): downshift and upshift engine speed over engine torque.
#[derive(Debug, Clone, PartialEq)]
pub struct ShiftPolygon {
    pub torque_nm: Vec<f64>,
    pub down_rpm: Vec<f64>,
    pub up_rpm: Vec<f64>,
}

/// Reads a `.vgbs`.
pub fn read_vgbs(text: &str, source: &str) -> Result<ShiftPolygon, IoError> {
    let cols = [
        Col {
            name: "engine torque",
            aliases: &["m", "m_shift", "torque", "engine torque"],
            units: NM,
            required: true,
        },
        Col {
            name: "downshift speed",
            aliases: &["ndown", "n_down", "downshift speed"],
            units: RPM,
            required: true,
        },
        Col {
            name: "upshift speed",
            aliases: &["nup", "n_up", "upshift speed"],
            units: RPM,
            required: true,
        },
    ];
    let t = table::read(text, source, &cols)?;
    check_increasing(&t, t.col(0), "engine torque", source)?;
    for i in 0..t.len() {
        if t.col(1)[i] >= t.col(2)[i] {
            return Err(IoError::content(
                format!("{source}:{}", t.lines[i]),
                format!(
                    "downshift speed {} rpm is not below upshift speed {} rpm",
                    t.col(1)[i],
                    t.col(2)[i]
                ),
            ));
        }
    }
    Ok(ShiftPolygon {
        torque_nm: t.col(0).to_vec(),
        down_rpm: t.col(1).to_vec(),
        up_rpm: t.col(2).to_vec(),
    })
}

/// Torque converter characteristic (`.vtcc`).
#[derive(Debug, Clone, PartialEq)]
pub struct TorqueConverterCurve {
    /// Speed ratio ν = output / input speed.
    pub speed_ratio: Vec<f64>,
    /// Torque ratio μ = output / input torque.
    pub torque_ratio: Vec<f64>,
    /// Input torque at 1000 rpm input speed, N·m (scales with speed²).
    pub ref_torque_nm: Vec<f64>,
}

/// Reads a `.vtcc`.
pub fn read_vtcc(text: &str, source: &str) -> Result<TorqueConverterCurve, IoError> {
    let cols = [
        Col {
            name: "speed ratio",
            aliases: &["nue", "speed ratio", "nu"],
            units: NONE,
            required: true,
        },
        Col {
            name: "torque ratio",
            aliases: &["mue", "torque ratio", "mu"],
            units: NONE,
            required: true,
        },
        Col {
            name: "input torque at 1000 rpm",
            aliases: &["mp1000", "mp1000 (1000/rpm)^2*nm", "reference torque"],
            units: &[],
            required: true,
        },
    ];
    let t = table::read(text, source, &cols)?;
    check_increasing(&t, t.col(0), "speed ratio", source)?;
    Ok(TorqueConverterCurve {
        speed_ratio: t.col(0).to_vec(),
        torque_ratio: t.col(1).to_vec(),
        ref_torque_nm: t.col(2).to_vec(),
    })
}

/// Reads a `.vcdv` (CdA factor over vehicle speed, VECTO's speed-dependent cross-wind
/// correction).
pub fn read_vcdv(text: &str, source: &str) -> Result<CdaSpeedFactor, IoError> {
    let cols = [
        Col {
            name: "vehicle speed",
            aliases: &["v_veh", "v", "vehicle speed"],
            units: KMH,
            required: true,
        },
        Col {
            name: "CdA factor",
            aliases: &["cdx_rel", "cd_rel", "factor"],
            units: &[],
            required: true,
        },
    ];
    let t = table::read(text, source, &cols)?;
    check_increasing(&t, t.col(0), "vehicle speed", source)?;
    Ok(CdaSpeedFactor {
        speed_kmh: t.col(0).to_vec(),
        factor: t.col(1).to_vec(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_load_checks() {
        let ok =
            "n [U/min],Mfull [Nm],Mdrag [Nm],<PT1> [s]\n560,1180,-149,0.6\n600,1282,-148,0.6\n";
        let f = read_vfld(ok, "a.vfld").unwrap();
        assert_eq!(f.drag_nm, vec![-149.0, -148.0]);
        let e = read_vfld(&ok.replace("600,1282", "500,1282"), "a.vfld")
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("a.vfld:3:") && e.contains("must increase"),
            "{e}"
        );
        let e = read_vfld(&ok.replace("-148", "148"), "a.vfld")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("a.vfld:3:") && e.contains("drag"), "{e}");
    }

    #[test]
    fn loss_maps_full_grid_or_triangulated() {
        let ok = "Input Speed [rpm],Input Torque [Nm],Torque Loss [Nm]\n0,0,1\n0,100,2\n1000,100,4\n1000,0,3\n";
        let (m, note) = read_vtlm(ok, "g.vtlm").unwrap();
        assert_eq!(m.loss_nm, vec![vec![1.0, 2.0], vec![3.0, 4.0]]);
        assert!(note.is_none());
        let e = read_vtlm(&ok.replace("1000,0,3", "1000,100,3"), "g.vtlm")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("g.vtlm:5:") && e.contains("twice"), "{e}");
        // A gap in the grid is interpolated on the triangles and reported. The points lie on
        // the plane z = 1 + x/500 + y/100, so the gap at (1000, 100) must come out as 4.
        let gappy = "Input Speed [rpm],Input Torque [Nm],Torque Loss [Nm]\n0,0,1\n0,100,2\n0,200,3\n1000,0,3\n1000,200,5\n500,100,3\n";
        let (m, note) = read_vtlm(gappy, "g.vtlm").unwrap();
        assert!(note.unwrap().contains("not a full grid"));
        assert!((m.loss_nm[2][1] - 4.0).abs() < 1e-9, "{:?}", m.loss_nm);
        let e = read_vtlm(&ok.replace(",2\n", ",-2\n"), "g.vtlm")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("g.vtlm:3:") && e.contains("≥ 0"), "{e}");
    }
}
