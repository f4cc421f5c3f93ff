//! Any bytes given as a VECTO driving cycle (`.vdri`): a mission, a cycle or an error, never a
//! panic.
#![no_main]
use drivelab_io::vecto::{cycle, table};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = cycle::parse_vdri(&table::decode(data), "fuzz", "fuzz.vdri");
});
