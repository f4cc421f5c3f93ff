//! Packs an FMU: `modelDescription.xml`, the binary for this platform
//! (`binaries/<platform>/drivelab_fmu.so`, built from this crate as a `cdylib`; the platform
//! folder is FMI 2.0's `linux64` or FMI 3.0's `x86_64-linux`), and the
//! resources the binary reads at instantiation (`vehicle.toml`, `cycle.csv`, `guid`). The
//! archive is written to a temporary file beside the target and renamed, so a failed export
//! never leaves a half-written FMU.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::description::{self, About, FmiVersion, MODEL_IDENTIFIER};
use crate::instance::Instance;

/// The FMI platform folder of this build and the binary's name inside the FMU
/// (`<modelIdentifier>.so`, no `lib` prefix). FMI 3.0 names the folder by the platform tuple
/// `<arch>-<os>`.
pub fn platform(version: FmiVersion) -> (String, String) {
    let (os, arch) = (std::env::consts::OS, std::env::consts::ARCH);
    let folder = match version {
        FmiVersion::V2 => match (os, arch) {
            ("linux", "x86_64") => "linux64",
            ("linux", "x86") => "linux32",
            ("macos", _) => "darwin64",
            ("windows", "x86_64") => "win64",
            _ => "unknown",
        }
        .to_string(),
        FmiVersion::V3 => {
            let os = match os {
                "macos" => "darwin",
                o => o,
            };
            format!("{arch}-{os}")
        }
    };
    (
        folder,
        format!("{MODEL_IDENTIFIER}{}", std::env::consts::DLL_SUFFIX),
    )
}

/// Where `cargo build` leaves the FMU binary, relative to a drivelab executable: beside it
/// (a workspace build) or in `deps/` (built as the CLI's dependency).
pub fn find_library(exe: &Path) -> Result<PathBuf, String> {
    let file = format!(
        "{}{MODEL_IDENTIFIER}{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    let dir = exe.parent().unwrap_or(Path::new("."));
    let candidates = [dir.join(&file), dir.join("deps").join(&file)];
    candidates
        .iter()
        .find(|p| p.is_file())
        .cloned()
        .ok_or_else(|| {
            format!(
                "the FMU binary {file} is not beside {} (looked in {}); build it with \
             `cargo build --release -p drivelab-fmu` or name it with --library",
                exe.display(),
                candidates
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
}

/// Largest FMU binary read, bytes.
const MAX_LIBRARY_BYTES: u64 = 512 << 20;

/// The FMI functions an FMU binary must export (their names are in its symbol table).
fn required_symbols(version: FmiVersion) -> [&'static str; 3] {
    match version {
        FmiVersion::V2 => ["fmi2Instantiate", "fmi2DoStep", "fmi2FreeInstance"],
        FmiVersion::V3 => [
            "fmi3InstantiateCoSimulation",
            "fmi3DoStep",
            "fmi3FreeInstance",
        ],
    }
}

/// Reads the FMU binary, refusing what is not one: a file that is no shared library of this
/// platform (by its magic number) or that does not export the functions of the FMI version.
/// (`--library /etc/passwd` once packed any file.)
pub fn read_library(path: &Path, version: FmiVersion) -> Result<Vec<u8>, String> {
    let name = path.display();
    let meta = std::fs::metadata(path).map_err(|e| format!("{name}: {e}"))?;
    if !meta.is_file() || meta.len() > MAX_LIBRARY_BYTES {
        return Err(format!(
            "{name}: not an FMU binary (expected a shared library file of at most {} MiB)",
            MAX_LIBRARY_BYTES >> 20
        ));
    }
    let lib = std::fs::read(path).map_err(|e| format!("{name}: {e}"))?;
    let magic_ok = if cfg!(target_os = "windows") {
        lib.starts_with(b"MZ")
    } else if cfg!(target_os = "macos") {
        lib.starts_with(&[0xcf, 0xfa, 0xed, 0xfe]) || lib.starts_with(&[0xca, 0xfe, 0xba, 0xbe])
    } else {
        lib.starts_with(b"\x7fELF")
    };
    if !magic_ok {
        return Err(format!(
            "{name}: not a shared library of this platform (expected {}{MODEL_IDENTIFIER}{}, built by `cargo build --release -p drivelab-fmu`)",
            std::env::consts::DLL_PREFIX,
            std::env::consts::DLL_SUFFIX
        ));
    }
    if let Some(missing) = required_symbols(version)
        .iter()
        .find(|s| !lib.windows(s.len()).any(|w| w == s.as_bytes()))
    {
        return Err(format!(
            "{name}: a shared library, but it exports no `{missing}`: not an FMI {} FMU binary",
            version.label()
        ));
    }
    Ok(lib)
}

/// What goes into an FMU.
pub struct Export<'a> {
    pub model_name: &'a str,
    pub vehicle_toml: &'a str,
    pub cycle_name: &'a str,
    pub cycle_csv: &'a str,
    pub library: &'a Path,
    pub version: FmiVersion,
}

/// Writes the FMU to `out`; returns the number of variables.
pub fn export(e: &Export, out: &Path) -> Result<usize, String> {
    let inst = Instance::new(e.vehicle_toml, e.cycle_csv)?;
    let guid = description::guid(e.vehicle_toml, e.cycle_csv);
    let stop = drivelab_io::cycle_csv::parse_cycle(e.cycle_csv, e.cycle_name, "cycle.csv")
        .map_err(|err| err.to_string())?
        .duration();
    let about = format!(
        "drivelab vehicle {} on cycle {} (FMI {} co-simulation; internal fixed step, sub-stepped)",
        e.model_name,
        e.cycle_name,
        e.version.label()
    );
    let xml = description::model_description(
        &About {
            model_name: e.model_name,
            guid: &guid,
            description: &about,
            stop_time_s: stop,
        },
        &inst.vars,
        e.version,
    );
    let lib = read_library(e.library, e.version)?;
    let (folder, file) = platform(e.version);
    let dir = out
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = dir.join(format!(
        ".{}.tmp",
        out.file_name().and_then(|n| n.to_str()).unwrap_or("fmu")
    ));
    let io = |err: std::io::Error| format!("{}: {err}", tmp.display());
    let zerr = |err: zip::result::ZipError| format!("{}: {err}", tmp.display());
    {
        let f = std::fs::File::create(&tmp).map_err(io)?;
        let mut z = zip::ZipWriter::new(f);
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        for (name, bytes) in [
            ("modelDescription.xml".to_string(), xml.as_bytes()),
            (format!("binaries/{folder}/{file}"), &lib[..]),
            (
                "resources/vehicle.toml".to_string(),
                e.vehicle_toml.as_bytes(),
            ),
            ("resources/cycle.csv".to_string(), e.cycle_csv.as_bytes()),
            ("resources/guid".to_string(), guid.as_bytes()),
        ] {
            z.start_file(name, opts).map_err(zerr)?;
            z.write_all(bytes).map_err(io)?;
        }
        z.finish().map_err(zerr)?;
    }
    std::fs::rename(&tmp, out).map_err(|err| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {err}", out.display())
    })?;
    Ok(inst.vars.len())
}
