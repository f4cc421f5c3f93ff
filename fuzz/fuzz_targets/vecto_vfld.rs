//! Any bytes given as a VECTO full-load curve (`.vfld`): a curve or an error, never a panic.
#![no_main]
use drivelab_io::vecto::{curves, table};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = curves::read_vfld(&table::decode(data), "fuzz.vfld");
});
