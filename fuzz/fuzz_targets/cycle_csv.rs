//! Any bytes given as a drive-cycle CSV: a cycle or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let _ = drivelab_io::cycle_csv::parse_cycle(text, "fuzz", "fuzz.csv");
    }
});
