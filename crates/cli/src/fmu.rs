//! `drivelab fmu`: exports a vehicle on a drive cycle as an FMI 2.0 or 3.0 co-simulation FMU
//! (`drivelab_fmu`: every bus signal an output, controller commands as override inputs, the
//! vehicle file's numbers as parameters, internal fixed step sub-stepped in each
//! communication step).

use std::path::{Path, PathBuf};

use drivelab_fmu::description::FmiVersion;
use drivelab_fmu::package::{self, Export};
use drivelab_io::{cycle_csv, embedded, vehicle_file, vehicle_settings};

use crate::Res;

/// Settings of an export.
#[derive(clap::Args, Clone)]
pub struct FmuArgs {
    /// Preset name or vehicle file.
    #[arg(long, default_value = "city-bus")]
    pub vehicle: String,
    /// Embedded cycle name or a drivelab cycle CSV (time_s,speed_kmh[,grade_pct]).
    #[arg(long, default_value = "manhattan_bus")]
    pub cycle: String,
    /// Change a value of the vehicle by its path in the vehicle file (PATH=VALUE, PATH*=FACTOR,
    /// PATH+=OFFSET), as `drivelab run --set`. Repeatable.
    #[arg(long = "set", value_name = "PATH=VALUE")]
    pub sets: Vec<String>,
    /// The FMU to write.
    #[arg(short, long, default_value = "drivelab.fmu")]
    pub out: PathBuf,
    /// The FMU binary (libdrivelab_fmu.so) [default: found beside this executable].
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// FMI version of the FMU: 2 (FMI 2.0) or 3 (FMI 3.0). The same binary serves both.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub fmi_version: u8,
}

pub fn fmu(a: &FmuArgs) -> Res {
    let version = FmiVersion::from_major(a.fmi_version)?;
    let (params, _) = vehicle_settings::load(&a.vehicle, &a.sets)?;
    let vehicle_toml = vehicle_file::to_toml(&params)?;
    let cycle_text = match embedded::cycle(&a.cycle) {
        Some(t) => t.to_string(),
        None => drivelab_io::error::read_input_text(std::path::Path::new(&a.cycle)).map_err(|e| {
            format!(
                "cycle `{}`: neither an embedded cycle (`drivelab list cycles`) nor a readable file: {e}",
                a.cycle
            )
        })?,
    };
    let cycle_name = Path::new(&a.cycle)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or("cycle")
        .to_string();
    // The FMU reads drivelab's cycle CSV; say so now rather than at instantiation.
    cycle_csv::parse_cycle(&cycle_text, &cycle_name, &a.cycle)?;
    let library = match &a.library {
        Some(l) => l.clone(),
        None => {
            let exe = std::env::current_exe()
                .map_err(|e| format!("cannot locate the drivelab executable: {e}"))?;
            package::find_library(&exe)?
        }
    };
    let n = package::export(
        &Export {
            model_name: &params.name,
            vehicle_toml: &vehicle_toml,
            cycle_name: &cycle_name,
            cycle_csv: &cycle_text,
            library: &library,
            version,
        },
        &a.out,
    )?;
    println!(
        "{}: FMI {} co-simulation FMU of {} on {} ({n} variables; binary {})",
        a.out.display(),
        version.label(),
        params.name,
        cycle_name,
        library.display()
    );
    Ok(())
}
