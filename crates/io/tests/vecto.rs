//! VECTO input data: the generic vehicles read, import and re-import exactly; malformed copies
//! are refused with the file and line.

use std::path::{Path, PathBuf};

use drivelab_io::vecto::curves;
use drivelab_io::vecto::import::{import_job, ImportOptions};
use drivelab_io::vehicle_file::{parse_vehicle, to_toml};
use drivelab_io::{embedded, IoError};

fn generic(dir: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../data/vecto-source/generic")
        .join(dir)
}

const TRUCKS: &[(&str, &str, &str, &str)] = &[
    (
        "40t Long Haul Truck",
        "40t_Long_Haul_Truck.vecto",
        "long_haul",
        "long-haul-40t",
    ),
    (
        "12t Delivery Truck",
        "12t Delivery Truck.vecto",
        "urban_delivery",
        "delivery-truck-12t",
    ),
    ("24t Coach", "24t Coach.vecto", "coach", "coach-24t"),
    (
        "AT-TC Demo Vehicle",
        "AT Bus Demo.vecto",
        "citybus_heavy_urban",
        "city-bus-at",
    ),
];

fn opts(mission: &str, name: &str) -> ImportOptions {
    ImportOptions {
        mission: Some(mission.into()),
        payload_kg: None,
        name: Some(name.into()),
    }
}

/// The embedded presets are what importing their VECTO sources gives today, bit for bit,
/// and the vehicle file written by the import reads back to the same parameters.
#[test]
fn presets_are_the_imports_of_their_sources() {
    for (dir, job, mission, preset) in TRUCKS {
        let imp = import_job(&generic(dir).join(job), &opts(mission, preset)).unwrap();
        let text = embedded::preset(preset).unwrap();
        let embedded = parse_vehicle(text, preset).unwrap();
        assert_eq!(
            embedded, imp.params,
            "{preset}: regenerate with `drivelab import vecto` (see data/README.md)"
        );
        let again = parse_vehicle(&to_toml(&imp.params).unwrap(), "again").unwrap();
        assert_eq!(again, imp.params, "{preset}: TOML round trip");
    }
}

/// Declaration-mode jobs (`CdOfVdecl`) get VECTO's cross-wind correction with the segment
/// table's parameter set; the effective CdA at 60 km/h is above the declared one by what
/// VECTO's curve gives (tractor-semitrailer about +19 %, rigid solo about +13 %).
#[test]
fn declaration_jobs_get_the_cross_wind_correction_of_their_segment() {
    for (dir, job, mission, set, lo, hi) in [
        (
            "40t Long Haul Truck",
            "40t_Long_Haul_Truck.vecto",
            "long_haul",
            "TractorSemitrailer",
            1.15,
            1.25,
        ),
        (
            "12t Delivery Truck",
            "12t Delivery Truck.vecto",
            "urban_delivery",
            "RigidSolo",
            1.10,
            1.16,
        ),
    ] {
        let imp = import_job(&generic(dir).join(job), &opts(mission, "t")).unwrap();
        let cw = imp
            .params
            .chassis
            .cross_wind
            .clone()
            .expect("a cross-wind correction");
        assert_eq!(cw.parameter_set, set);
        let chassis = imp.params.chassis.build().unwrap();
        let k = chassis.cda_factor.as_ref().unwrap().eval(60.0 / 3.6);
        assert!(k > lo && k < hi, "{dir}: factor {k} at 60 km/h");
        assert!(imp
            .notes
            .iter()
            .any(|n| n.contains("cross-wind correction, parameter set")));
    }
}

/// Declaration-mode loading: 40 t long haul = 7100 kg tractor + 7500 kg trailer + 19 300 kg
/// reference payload (VECTO's segment table, class 5); a payload given replaces it.
#[test]
fn declaration_loading_follows_the_segment_table() {
    let job = generic("40t Long Haul Truck").join("40t_Long_Haul_Truck.vecto");
    let p = import_job(&job, &opts("long_haul", "t")).unwrap().params;
    assert_eq!(
        (p.chassis.mass_kg, p.chassis.payload_kg),
        (14600.0, 19300.0)
    );
    let r = import_job(&job, &opts("regional_delivery", "t"))
        .unwrap()
        .params;
    assert_eq!(r.chassis.payload_kg, 12900.0);
    let mut o = opts("long_haul", "t");
    o.payload_kg = Some(4150.0);
    assert_eq!(
        import_job(&job, &o).unwrap().params.chassis.payload_kg,
        4150.0
    );
    // Units at the boundary: rdyn 488.2675 mm, 2 + 4 tyres of 14.9 kg m2 plus 3 trailer axles.
    assert!((p.wheels.radius_m - 0.4882675).abs() < 1e-12);
    assert!((p.wheels.inertia_kgm2 - 14.9 * (2.0 + 4.0 + 6.0)).abs() < 1e-9);
    // Drag is VECTO's negative motoring torque, friction drivelab's positive one.
    assert_eq!(p.engine.friction.torque_nm[0], 149.0);
    // The loaded truck's rolling resistance lies between its tyres' ISO values.
    assert!((0.0055..0.0065).contains(&p.chassis.rolling_coeff));
    let e = import_job(&job, &opts("citybus_urban", "t"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not drive"), "{e}");
}

/// Every declared fuel-map point is a grid node of the 40 t engine's map and keeps its value.
#[test]
fn gridded_fuel_map_keeps_the_declared_points() {
    let dir = generic("40t Long Haul Truck");
    let text = std::fs::read(dir.join("40t_Long_Haul_Truck.vmap")).unwrap();
    let pts = curves::read_vmap(&drivelab_io::vecto::table::decode(&text), "vmap").unwrap();
    let p = import_job(
        &dir.join("40t_Long_Haul_Truck.vecto"),
        &opts("long_haul", "t"),
    )
    .unwrap()
    .params;
    let m = &p.engine.fuel_map;
    for k in 0..pts.speed_rpm.len() {
        let i = m
            .speed_rpm
            .iter()
            .position(|n| (n - pts.speed_rpm[k]).abs() <= 1.0)
            .unwrap();
        let j = m
            .torque_nm
            .iter()
            .position(|t| *t == pts.torque_nm[k])
            .unwrap();
        assert!(
            (m.fuel_g_per_h[i][j] - pts.fuel_g_per_h[k]).abs() < 1e-6,
            "point {k}: {} vs {}",
            m.fuel_g_per_h[i][j],
            pts.fuel_g_per_h[k]
        );
    }
}

/// Copies a generic vehicle to a temporary folder, applying `edit` to one of its files.
fn broken_copy(dir: &str, file: &str, edit: impl Fn(&str) -> String) -> tempfile::TempDir {
    let tmp = tempfile::tempdir().unwrap();
    for e in std::fs::read_dir(generic(dir)).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), tmp.path().join(e.file_name())).unwrap();
    }
    let p = tmp.path().join(file);
    let text = drivelab_io::vecto::table::decode(&std::fs::read(&p).unwrap());
    std::fs::write(&p, edit(&text)).unwrap();
    tmp
}

/// The table without its last column.
fn drop_last_column(t: &str) -> String {
    t.lines()
        .map(|l| l.rsplit_once(',').map(|(a, _)| a).unwrap_or(l))
        .collect::<Vec<_>>()
        .join("\n")
}

fn import_broken(dir: &str, job: &str, file: &str, edit: impl Fn(&str) -> String) -> String {
    let tmp = broken_copy(dir, file, edit);
    let e: IoError = import_job(&tmp.path().join(job), &opts("long_haul", "t")).unwrap_err();
    e.to_string()
}

#[test]
fn malformed_copies_are_refused_with_file_and_line() {
    let (d, j) = ("40t Long Haul Truck", "40t_Long_Haul_Truck.vecto");
    // Missing column.
    let e = import_broken(d, j, "40t_Long_Haul_Truck.vfld", |t| {
        drop_last_column(&drop_last_column(t))
    });
    assert!(
        e.contains("40t_Long_Haul_Truck.vfld:1:") && e.contains("drag torque"),
        "{e}"
    );
    // Wrong units header.
    let e = import_broken(d, j, "40t_Long_Haul_Truck.vmap", |t| {
        t.replacen("torque [Nm]", "torque [kNm]", 1)
    });
    assert!(
        e.contains("40t_Long_Haul_Truck.vmap:1:") && e.contains("kNm"),
        "{e}"
    );
    // Unsorted axis.
    let e = import_broken(d, j, "40t_Long_Haul_Truck.vfld", |t| {
        t.replacen("1200,2300,-179", "900,2300,-179", 1)
    });
    assert!(
        e.contains("40t_Long_Haul_Truck.vfld:6:") && e.contains("must increase"),
        "{e}"
    );
    // A fuel map that does not reach the full-load curve (its top torque line removed).
    let e = import_broken(d, j, "40t_Long_Haul_Truck.vmap", |t| {
        t.lines()
            .filter(|l| !l.starts_with("1200,2300") && !l.starts_with("1000,2300"))
            .collect::<Vec<_>>()
            .join("\n")
    });
    assert!(
        e.contains("40t_Long_Haul_Truck.vmap") && e.contains("does not cover the full-load"),
        "{e}"
    );
    // A non-number in a loss map, and broken JSON.
    let e = import_broken(d, j, "Axle.vtlm", |t| {
        t.replacen("0,-4000,100", "0,-4000,x", 1)
    });
    assert!(e.contains("Axle.vtlm:3:") && e.contains("`x`"), "{e}");
    let e = import_broken(d, j, "40t_Long_Haul_Truck.veng", |t| {
        t.replacen("\"IdlingSpeed\": 560.0", "\"IdlingSpeed\": \"low\"", 1)
    });
    assert!(
        e.contains("40t_Long_Haul_Truck.veng:") && e.contains("invalid type"),
        "{e}"
    );
    // A component file that is not there.
    let e = import_broken(d, j, "40t_Long_Haul_Truck.vgbx", |t| {
        t.replacen("Axle.vtlm", "Nowhere.vtlm", 1)
    });
    assert!(e.contains("Nowhere.vtlm"), "{e}");
}

/// The coach's shift polygons, retarder losses and CdA factor: malformed copies are refused
/// with file and line too.
#[test]
fn coach_component_files_are_checked() {
    let (d, j) = ("24t Coach", "24t Coach.vecto");
    let coach = |file: &str, edit: &dyn Fn(&str) -> String| {
        let tmp = broken_copy(d, file, edit);
        import_job(&tmp.path().join(j), &opts("coach", "c"))
            .unwrap_err()
            .to_string()
    };
    let e = coach("ShiftPolygons.vgbs", &|t| {
        t.replacen("759,560,1289", "759,1300,1289", 1)
    });
    assert!(
        e.contains("ShiftPolygons.vgbs:3:") && e.contains("not below upshift"),
        "{e}"
    );
    let e = coach("Retarder.vrlm", &|t| t.replacen("100,10.02", "0,10.02", 1));
    assert!(
        e.contains("Retarder.vrlm:3:") && e.contains("must increase"),
        "{e}"
    );
    let e = coach("24t Coach.vcdv", &|t| {
        t.replacen("v_veh [km/h]", "v_veh [m/s]", 1)
    });
    assert!(e.contains("24t Coach.vcdv:1:") && e.contains("m/s"), "{e}");
    let e = coach("24t Coach.vveh", &|t| t.replacen("\"CdA\": 3.2634,", "", 1));
    assert!(e.contains("24t Coach.vveh") && e.contains("CdA"), "{e}");
}

/// A full-load file without PT1 takes VECTO's declaration PT1 table (embedded `PT1.csv`).
#[test]
fn missing_pt1_comes_from_the_declaration_table() {
    let tmp = broken_copy(
        "40t Long Haul Truck",
        "40t_Long_Haul_Truck.vfld",
        drop_last_column,
    );
    let imp = import_job(
        &tmp.path().join("40t_Long_Haul_Truck.vecto"),
        &opts("long_haul", "t"),
    )
    .unwrap();
    let b = &imp.params.engine.torque_build_up;
    let at = |n: f64| b.time_constant_s[b.speed_rpm.iter().position(|x| *x == n).unwrap()];
    // PT1.csv: 1000 rpm 0.58 s, 1200 rpm 0.53 s; 1400 rpm 0.46 s; 560 rpm between 400 and 800.
    assert_eq!((at(1000.0), at(1200.0), at(1400.0)), (0.58, 0.53, 0.46));
    assert!((at(560.0) - 0.47 * 160.0 / 400.0).abs() < 1e-12);
    assert!(imp.notes.iter().any(|n| n.contains("PT1.csv")));
}

/// The VECTO AT demo bus imports as a converter, an automatic and its polygons: the `.vtcc`
/// (which stops at ν = 0.7) closed to ν = 1 and continued with VECTO's default drag curve,
/// the converter gear and its locked twin one gear, the polygons as the shift rule.
#[test]
fn automatic_gearbox_imports_as_converter_gearbox_and_polygons() {
    let job = generic("AT-TC Demo Vehicle").join("AT Bus Demo.vecto");
    let imp = import_job(&job, &opts("citybus_heavy_urban", "at")).unwrap();
    let p = &imp.params;
    assert!(p.gearbox.is_none() && p.clutch.is_none() && p.tcu.is_none());
    let tc = p.torque_converter.as_ref().unwrap();
    assert_eq!(&tc.speed_ratio[..3], &[0.0, 0.1, 0.2]);
    let one = tc.speed_ratio.iter().position(|&n| n == 1.0).unwrap();
    assert_eq!((tc.torque_ratio[one], tc.input_torque_nm[one]), (1.0, 0.0));
    assert_eq!(tc.speed_ratio[one - 1], 0.7);
    assert_eq!(*tc.speed_ratio.last().unwrap(), 11.0);
    assert_eq!(
        (tc.reference_speed_rpm, tc.pump_inertia_kgm2),
        (1000.0, 0.5)
    );
    let gb = p.automatic_gearbox.as_ref().unwrap();
    assert_eq!(gb.ratios, vec![3.0, 1.0, 0.8]);
    assert_eq!(gb.efficiencies, vec![0.96, 0.98, 0.96]);
    let tcu = p.automatic_tcu.as_ref().unwrap();
    let poly = tcu.polygons.as_ref().unwrap();
    assert_eq!(poly.upshift_rpm, vec![800.0; 3]);
    assert_eq!(tcu.lockup_speed_rpm, 800.0);
    assert!(!tcu.kickdown);
    assert!(imp.notes.iter().any(|n| n.contains("DefaultTC.vtcc")));
    assert_eq!(p.final_drive.ratio, 6.2);
}

/// A converter file that does not start at stall is refused through the vehicle's check; a
/// broken one with its line; an automatic with gear loss maps with the reason.
#[test]
fn bad_converter_files_are_refused_with_file_and_line() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/vecto-source/DefaultTC.vtcc");
    let default_tc = drivelab_io::vecto::table::decode(&std::fs::read(&src).unwrap());
    let at = |tc: String| {
        let tmp = broken_copy("AT-TC Demo Vehicle", "TorqueConverter.vtcc", move |_| {
            tc.clone()
        });
        let job = tmp.path().join("AT Bus Demo.vecto");
        import_job(&job, &opts("citybus_heavy_urban", "t"))
            .unwrap_err()
            .to_string()
    };
    // VECTO's DefaultTC.vtcc is only the coasting part (ν ≥ 1): no converter by itself.
    let e = at(default_tc.clone());
    assert!(e.contains("torque_converter.speed_ratio"), "{e}");
    let e = at("nue,mue,MP1000\n0,2,300\n0.5,1.5,250\n0.4,1.2,200\n1,1,0\n".into());
    assert!(
        e.contains("TorqueConverter.vtcc:4:") && e.contains("increase"),
        "{e}"
    );
    let tc = curves::read_vtcc(&default_tc, "DefaultTC.vtcc").unwrap();
    assert_eq!(tc.speed_ratio[0], 1.0);
    // An automatic whose gears have loss maps: drivelab's takes efficiencies.
    let tmp = broken_copy("40t Long Haul Truck", "40t_Long_Haul_Truck.vgbx", |t| {
        t.replacen("\"GearboxType\": \"AMT\"", "\"GearboxType\": \"AT\"", 1)
            .replacen("\"Enabled\": false", "\"Enabled\": true", 1)
            .replacen("\"File\": \"<NOFILE>\"", "\"File\": \"DefaultTC.vtcc\"", 1)
    });
    std::fs::copy(&src, tmp.path().join("DefaultTC.vtcc")).unwrap();
    let e = import_job(
        &tmp.path().join("40t_Long_Haul_Truck.vecto"),
        &opts("long_haul", "t"),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("vgbx") && e.contains("loss maps"), "{e}");
}

mod mutated {
    use super::*;
    use drivelab_io::vecto::{cycle, fuel_map, json, table};
    use proptest::prelude::*;

    fn text(dir: &str, file: &str) -> String {
        table::decode(&std::fs::read(generic(dir).join(file)).unwrap())
    }

    fn mutate(src: &str, line: usize, op: u8, pos: usize, ch: char) -> String {
        let mut lines: Vec<String> = src.lines().map(String::from).collect();
        let i = line % lines.len();
        match op {
            0 => {
                lines.remove(i);
            }
            1 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            2 => {
                let j = (i + 1) % lines.len();
                lines.swap(i, j);
            }
            _ => {
                let mut cs: Vec<char> = lines[i].chars().collect();
                if !cs.is_empty() {
                    let p = pos % cs.len();
                    cs[p] = ch;
                }
                lines[i] = cs.into_iter().collect();
            }
        }
        lines.join("\n")
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, .. ProptestConfig::default() })]
        /// Generic files with a line deleted, duplicated, swapped or a character replaced:
        /// read or refused with a message naming the file, never a panic.
        #[test]
        fn vecto_readers_never_panic_on_mutated_files(
            line in 0usize..400, op in 0u8..4, pos in 0usize..60, ch in proptest::char::any()
        ) {
            let d = "40t Long Haul Truck";
            let fld = curves::read_vfld(&text(d, "40t_Long_Haul_Truck.vfld"), "a.vfld").unwrap();
            let vmap = mutate(&text(d, "40t_Long_Haul_Truck.vmap"), line, op, pos, ch);
            match curves::read_vmap(&vmap, "m.vmap") {
                Ok(p) => {
                    if let Err(e) = fuel_map::grid(&p, "m.vmap", &fld, "a.vfld", 0.0) {
                        prop_assert!(e.to_string().starts_with("m.vmap"), "{}", e);
                    }
                }
                Err(e) => prop_assert!(e.to_string().starts_with("m.vmap"), "{}", e),
            }
            let vfld = mutate(&text(d, "40t_Long_Haul_Truck.vfld"), line, op, pos, ch);
            if let Err(e) = curves::read_vfld(&vfld, "f.vfld") {
                prop_assert!(e.to_string().starts_with("f.vfld"), "{}", e);
            }
            let vtlm = mutate(&text(d, "Axle.vtlm"), line, op, pos, ch);
            if let Err(e) = curves::read_vtlm(&vtlm, "a.vtlm") {
                prop_assert!(e.to_string().starts_with("a.vtlm"), "{}", e);
            }
            let vdri = mutate(
                "<s>,<v>,<grad>,<stop>\n0,0,0.6,45.4\n1,34.4,0.7,0\n500,60,-1.2,0\n900,0,0,10\n1200,50,0,0",
                line, op, pos, ch,
            );
            if let Err(e) = cycle::parse_vdri(&vdri, "c", "c.vdri") {
                prop_assert!(e.to_string().starts_with("c.vdri"), "{}", e);
            }
            let veh = mutate(&text(d, "40t_Long_Haul_Truck.vveh"), line, op, pos, ch);
            if let Err(e) = json::parse::<json::Vehicle>(&veh, "v.vveh") {
                prop_assert!(e.to_string().starts_with("v.vveh"), "{}", e);
            }
        }
    }
}

/// An engineering job's own `.vacc` becomes the driver's acceleration limits on missions
/// (every row, as written); a broken one is refused with the file and the line.
#[test]
fn the_jobs_vacc_becomes_the_drivers_limits() {
    let (d, j) = ("24t Coach", "24t Coach.vecto");
    let imp = import_job(&generic(d).join(j), &opts("coach", "c")).unwrap();
    let rows = imp.params.driver.accel_limits.clone().unwrap();
    assert_eq!(rows.len(), 25);
    assert_eq!(rows[0], (0.0, 1.01570922360353, -0.231742702878269));
    assert_eq!(rows[24], (120.0, 0.2, -0.102997621205622));
    assert!(imp.notes.iter().any(|n| n.contains("Coach.vacc")));
    let e = import_broken(d, j, "Coach.vacc", |t| {
        t.replace("5,1.38546581120225,", "5,fast,")
    });
    assert!(
        e.contains("Coach.vacc") && e.contains("line 3") && e.contains("fast"),
        "{e}"
    );
    let e = import_broken(d, j, "Coach.vacc", |t| {
        t.replace("10,1.34993329755465,-0.565404125020508", "10,1.3,0.5")
    });
    assert!(e.contains("Coach.vacc") && e.contains("row 3"), "{e}");
}
