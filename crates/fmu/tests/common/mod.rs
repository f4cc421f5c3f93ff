//! What the FMI 2.0 and FMI 3.0 API tests share: an unpacked FMU's resources folder (the
//! city bus on a 70 s cycle) and variable lookup by name.

#![allow(dead_code)]

use std::ffi::{c_uint, CString};

use drivelab_fmu::description;
use drivelab_fmu::instance::Instance;

pub const CYCLE: &str = "time_s,speed_kmh\n0,0\n5,0\n25,30\n45,30\n60,0\n70,0\n";

pub struct Fmu {
    pub _dir: tempfile::TempDir,
    /// The folder as a `file://` URI (FMI 2.0) and as a path (FMI 3.0).
    pub url: CString,
    pub path: CString,
    pub guid: CString,
    pub vehicle: String,
}

pub fn setup() -> Fmu {
    let params = drivelab_io::vehicle_file::load_vehicle("city-bus").unwrap();
    let vehicle = drivelab_io::vehicle_file::to_toml(&params).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let guid = description::guid(&vehicle, CYCLE);
    std::fs::write(dir.path().join("vehicle.toml"), &vehicle).unwrap();
    std::fs::write(dir.path().join("cycle.csv"), CYCLE).unwrap();
    std::fs::write(dir.path().join("guid"), &guid).unwrap();
    let url = url::Url::from_directory_path(dir.path()).unwrap();
    Fmu {
        path: CString::new(dir.path().to_str().unwrap()).unwrap(),
        url: CString::new(url.as_str()).unwrap(),
        guid: CString::new(guid).unwrap(),
        _dir: dir,
        vehicle,
    }
}

pub fn vr(inst: &Instance, name: &str) -> c_uint {
    inst.vars.iter().position(|v| v.name == name).unwrap() as c_uint
}
