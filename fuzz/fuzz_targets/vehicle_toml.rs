//! Any bytes given as a vehicle file: a vehicle or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = drivelab_io::vehicle_file::parse_vehicle(text, "fuzz.toml");
    }
});
