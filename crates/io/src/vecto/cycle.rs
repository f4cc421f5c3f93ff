//! VECTO driving cycles (`.vdri`): distance-based (`<s>`, `<v>`, `<stop>`, `<grad>`) and
//! time-based (`<t>`, `<v>`, `<grad>`).
//!
//! Distance-based cycles become a [`Mission`] (target speed and grade step-wise from each row
//! to the next, a row with `stop > 0` is a standstill of that many seconds), time-based ones a
//! [`DriveCycle`]. Speeds are km/h in the file and m/s inside drivelab. Other columns
//! (`<Padd>`, `<Aux_…>`, `<vair_res>` …) are not used. Engine-only cycles (`<n>`, `<Me>`/`<Pe>`)
//! drive an engine, not a vehicle, and are refused with a message saying so.

use drivelab_core::units::KMH_TO_MPS;
use drivelab_sim::cycle::DriveCycle;
use drivelab_sim::mission::Mission;

use super::table::{self, split_header, Col, KMH, METERS, PERCENT, SECONDS};
use crate::error::IoError;

/// Whether `path` names a VECTO cycle (`.vdri`).
pub fn is_vdri(path: &std::path::Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("vdri"))
}

/// A cycle read from a `.vdri`.
#[derive(Debug, Clone)]
pub enum Vdri {
    Distance(Mission),
    Time(DriveCycle),
}

/// Reads a `.vdri` file, named after its stem; `want_distance` says which kind the caller
/// drives (`--mission` distance-based, `--cycle` time-based), the other kind is refused with
/// the flag to use.
pub fn load_vdri(path: &std::path::Path, want_distance: bool) -> Result<Vdri, IoError> {
    let text = super::json::read_text(path)?;
    let src = path.display().to_string();
    let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("cycle");
    let v = parse_vdri(&text, stem, &src)?;
    match (&v, want_distance) {
        (Vdri::Distance(_), false) => Err(IoError::content(
            src,
            "a distance-based cycle (<s>): give it with --mission",
        )),
        (Vdri::Time(_), true) => Err(IoError::content(
            src,
            "a time-based cycle (<t>): give it with --cycle",
        )),
        _ => Ok(v),
    }
}

const V: Col = Col {
    name: "v",
    aliases: &["v", "v_veh", "speed"],
    units: KMH,
    required: true,
};
const GRAD: Col = Col {
    name: "grad",
    aliases: &["grad", "grade", "gradient"],
    units: PERCENT,
    required: false,
};

/// Parses `.vdri` text; `name` names the cycle.
pub fn parse_vdri(text: &str, name: &str, source: &str) -> Result<Vdri, IoError> {
    let header = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap_or("");
    let names: Vec<String> = header
        .trim_start_matches('\u{feff}')
        .split(',')
        .map(|c| split_header(c).0)
        .collect();
    let has = |n: &str| names.iter().any(|x| x == n);
    if has("s") {
        let cols = [
            Col {
                name: "s",
                aliases: &["s", "distance"],
                units: METERS,
                required: true,
            },
            V,
            Col {
                name: "stop",
                aliases: &["stop", "stop time"],
                units: SECONDS,
                required: true,
            },
            GRAD,
        ];
        let t = table::read(text, source, &cols)?;
        table::check_increasing(&t, t.col(0), "s", source)?;
        if let Some(i) = t.col(1).iter().position(|v| *v < 0.0) {
            return Err(IoError::content(
                format!("{source}:{}", t.lines[i]),
                format!("target speed {} km/h; expected ≥ 0", t.col(1)[i]),
            ));
        }
        let grade = t.columns[3].clone().unwrap_or_else(|| vec![0.0; t.len()]);
        let v = t.col(1).iter().map(|x| x * KMH_TO_MPS).collect();
        Mission::new(name, t.col(0).to_vec(), v, grade, t.col(2).to_vec())
            .map(Vdri::Distance)
            .map_err(|e| IoError::content(source, e.to_string()))
    } else if has("t") {
        let cols = [
            Col {
                name: "t",
                aliases: &["t", "time"],
                units: SECONDS,
                required: true,
            },
            V,
            GRAD,
        ];
        let t = table::read(text, source, &cols)?;
        table::check_increasing(&t, t.col(0), "t", source)?;
        let v = t.col(1).iter().map(|x| x * KMH_TO_MPS).collect();
        DriveCycle::new(
            name,
            t.col(0).to_vec(),
            v,
            t.columns[2].clone().unwrap_or_default(),
        )
        .map(Vdri::Time)
        .map_err(|e| IoError::content(source, e.to_string()))
    } else if has("n") {
        Err(IoError::content(
            format!("{source}:1"),
            format!("`{header}` is an engine-only cycle (engine speed and torque or power); drivelab drives vehicle cycles: a distance-based (<s>,<v>,<stop>,<grad>) or time-based (<t>,<v>,<grad>) .vdri"),
        ))
    } else {
        Err(IoError::content(
            format!("{source}:1"),
            format!("header `{header}` names neither <s> (distance-based) nor <t> (time-based); expected <s>,<v>,<stop>[,<grad>] or <t>,<v>[,<grad>]"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distance_and_time_based() {
        let d = "<s>,<v>,<grad>,<stop>,<Padd>\n0,0,0.6,45.4,5\n1,34.4,0.7,0,5\n500,34.4,0,0,5\n";
        match parse_vdri(d, "bus", "b.vdri").unwrap() {
            Vdri::Distance(m) => {
                assert_eq!(m.stops(), 1);
                assert!((m.length() - 500.0).abs() < 1e-9);
            }
            Vdri::Time(_) => panic!("distance-based"),
        }
        let t = "<t>,<v>\n0,0\n10,36\n";
        match parse_vdri(t, "c", "c.vdri").unwrap() {
            Vdri::Time(c) => assert!((c.distance() - 50.0).abs() < 1e-9),
            Vdri::Distance(_) => panic!("time-based"),
        }
    }

    #[test]
    fn bad_cycles_are_refused_with_their_line() {
        let e = parse_vdri("<n>,<Pe>\n600,0\n", "e", "e.vdri")
            .unwrap_err()
            .to_string();
        assert!(e.contains("engine-only"), "{e}");
        let e = parse_vdri("<s>,<v>,<stop>\n0,10,0\n0,10,0\n", "e", "e.vdri")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("e.vdri:3:"), "{e}");
        let e = parse_vdri("<s>,<v>\n0,10\n", "e", "e.vdri")
            .unwrap_err()
            .to_string();
        assert!(e.contains("stop"), "{e}");
    }
}
