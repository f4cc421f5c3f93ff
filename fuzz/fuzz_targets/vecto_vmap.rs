//! Any bytes given as a VECTO fuel map (`.vmap`), gridded against a fixed full-load curve: a
//! map or an error, never a panic (the triangulation included).
#![no_main]
use drivelab_io::vecto::{curves, fuel_map, table};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let text = table::decode(data);
    if let Ok(points) = curves::read_vmap(&text, "fuzz.vmap") {
        let fld = curves::FullLoad {
            speed_rpm: vec![600.0, 2000.0],
            full_load_nm: vec![800.0, 800.0],
            drag_nm: vec![-100.0, -100.0],
            pt1_s: None,
        };
        let _ = fuel_map::grid(&points, "fuzz.vmap", &fld, "fuzz.vfld", 600.0);
    }
});
