//! Packs the FMU: `fmu-package [--description XML] MODEL_DIR OUTPUT
//! PLATFORM=LIBRARY...` zips MODEL_DIR/modelDescription.xml (or XML, e.g. the
//! FMI 3.0 description build.rs generates), MODEL_DIR/documentation/ and each LIBRARY
//! as binaries/<folder>/<modelIdentifier>.<extension> into OUTPUT. PLATFORM
//! is an FMI 3.0 platform tuple (`x86_64-linux`, `x86_64-windows`,
//! `aarch64-linux`, ...); the folder is the one the FMU's FMI version names
//! for it (FMI 2.0: `linux64`, `win64`, ...). A platform FMI 2.0 names no
//! folder for is left out of an FMI 2.0 FMU, with a note.
//!
//! The icon (MODEL_DIR/icon/icon.png with icon.svg where the model has its
//! own, else this packer's `icon/icon.png`, rendered from `icon/icon.svg`) goes where the
//! standard puts it (its section "Structure of the ZIP file"): `model.png` at
//! the root of an FMI 2.0 FMU, `terminalsAndIcons/icon.png` and `icon.svg`
//! in an FMI 3.0 FMU (where the PNG is required whenever the SVG is there).
//!
//! The older form `fmu-package LIBRARY MODEL_DIR OUTPUT` packs LIBRARY as
//! the x86_64-linux binary.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

/// The modelIdentifier attribute of the CoSimulation element.
fn model_identifier(xml: &str) -> Option<&str> {
    let element = &xml[xml.find("<CoSimulation")?..];
    let start = element.find("modelIdentifier=\"")? + "modelIdentifier=\"".len();
    let length = element[start..].find('"')?;
    Some(&element[start..start + length])
}

/// A platform the packer knows: its FMI 3.0 tuple, its FMI 2.0 folder (if
/// FMI 2.0 names one) and the extension of its shared libraries. To add a
/// platform, add a row.
struct Platform {
    fmi3: &'static str,
    fmi2: Option<&'static str>,
    extension: &'static str,
}

const PLATFORMS: &[Platform] = &[
    Platform { fmi3: "x86_64-linux", fmi2: Some("linux64"), extension: "so" },
    Platform { fmi3: "x86-linux", fmi2: Some("linux32"), extension: "so" },
    Platform { fmi3: "x86_64-windows", fmi2: Some("win64"), extension: "dll" },
    Platform { fmi3: "x86-windows", fmi2: Some("win32"), extension: "dll" },
    Platform { fmi3: "x86_64-darwin", fmi2: Some("darwin64"), extension: "dylib" },
    // FMI 2.0 defines no folder for these; FMI 3.0 does.
    Platform { fmi3: "aarch64-linux", fmi2: None, extension: "so" },
    Platform { fmi3: "aarch64-darwin", fmi2: None, extension: "dylib" },
];

const ICON_PNG: &[u8] = include_bytes!("../icon/icon.png");
const ICON_SVG: &[u8] = include_bytes!("../icon/icon.svg");

/// The icon files of an FMU of `version` and their place in the archive: the
/// model's own (`MODEL_DIR/icon/icon.png` and `icon.svg`) where it has one,
/// else the conveyor's.
fn icons(version: &str, model_dir: &Path) -> Result<Vec<(&'static str, Vec<u8>)>, String> {
    let own = model_dir.join("icon");
    let read = |name: &str, default: &[u8]| -> Result<Vec<u8>, String> {
        if own.is_dir() {
            let path = own.join(name);
            fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))
        } else {
            Ok(default.to_vec())
        }
    };
    Ok(if version.starts_with("2.") {
        vec![("model.png", read("icon.png", ICON_PNG)?)]
    } else {
        vec![
            ("terminalsAndIcons/icon.png", read("icon.png", ICON_PNG)?),
            ("terminalsAndIcons/icon.svg", read("icon.svg", ICON_SVG)?),
        ]
    })
}

/// The fmiVersion attribute of the root element.
fn fmi_version(xml: &str) -> Option<&str> {
    let start = xml.find("fmiVersion=\"")? + "fmiVersion=\"".len();
    let length = xml[start..].find('"')?;
    Some(&xml[start..start + length])
}

/// The binaries/ folder of `platform` in an FMU of `version`, `None` if that
/// version names none.
fn folder(platform: &Platform, version: &str) -> Option<&'static str> {
    if version.starts_with("2.") {
        platform.fmi2
    } else {
        Some(platform.fmi3)
    }
}

fn files_below(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    if dir.is_dir() {
        for entry in fs::read_dir(dir)? {
            let path = entry?.path();
            if path.is_dir() {
                files.extend(files_below(&path)?);
            } else {
                files.push(path);
            }
        }
    }
    files.sort();
    Ok(files)
}

fn package(
    libraries: &[(String, PathBuf)],
    model_dir: &Path,
    description: Option<&Path>,
    output: &Path,
) -> Result<(), String> {
    let description_path = description.map_or_else(|| model_dir.join("modelDescription.xml"), Path::to_path_buf);
    let xml = fs::read_to_string(&description_path).map_err(|e| format!("{}: {e}", description_path.display()))?;
    let identifier = model_identifier(&xml).ok_or("no CoSimulation modelIdentifier in the model description")?;
    let version = fmi_version(&xml).ok_or("no fmiVersion in the model description")?;
    let mut binaries = Vec::new();
    for (tuple, library) in libraries {
        let platform = PLATFORMS
            .iter()
            .find(|p| p.fmi3 == tuple)
            .ok_or_else(|| format!("unknown platform {tuple}; known: {}", known_platforms()))?;
        let Some(folder) = folder(platform, version) else {
            println!("note: FMI {version} names no binaries folder for {tuple}; left out of {}", output.display());
            continue;
        };
        let binary = fs::read(library).map_err(|e| format!("{}: {e}", library.display()))?;
        binaries.push((format!("binaries/{folder}/{identifier}.{}", platform.extension), binary));
    }
    if binaries.is_empty() {
        return Err("no binary for any platform".into());
    }
    if let Some(parent) = output.parent() {
        fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    }
    let file = fs::File::create(output).map_err(|e| format!("{}: {e}", output.display()))?;
    let mut zip = ZipWriter::new(file);
    let options = SimpleFileOptions::default().compression_method(CompressionMethod::Deflated);
    let mut add = |name: &str, bytes: &[u8]| -> Result<(), String> {
        zip.start_file(name, options).map_err(|e| e.to_string())?;
        zip.write_all(bytes).map_err(|e| e.to_string())
    };
    add("modelDescription.xml", xml.as_bytes())?;
    for (name, binary) in &binaries {
        add(name, binary)?;
    }
    for (name, bytes) in icons(version, model_dir)? {
        add(name, &bytes)?;
    }
    let documentation = model_dir.join("documentation");
    for path in files_below(&documentation).map_err(|e| e.to_string())? {
        let relative = path.strip_prefix(&documentation).expect("below the folder");
        let name = format!("documentation/{}", relative.to_string_lossy().replace('\\', "/"));
        add(&name, &fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?)?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    Ok(())
}

fn known_platforms() -> String {
    PLATFORMS.iter().map(|p| p.fmi3).collect::<Vec<_>>().join(", ")
}

/// (platform, library) pairs: what goes into binaries/.
type Libraries = Vec<(String, PathBuf)>;

/// (model dir, output, libraries) from either command-line form.
fn parse(args: &[String]) -> Option<(PathBuf, PathBuf, Libraries)> {
    if args.len() == 3 && !args.iter().any(|arg| arg.contains('=')) {
        let libraries = vec![("x86_64-linux".to_string(), PathBuf::from(&args[0]))];
        return Some((PathBuf::from(&args[1]), PathBuf::from(&args[2]), libraries));
    }
    let (model_dir, output) = (args.first()?, args.get(1)?);
    let libraries = args[2..]
        .iter()
        .map(|arg| arg.split_once('=').map(|(platform, library)| (platform.to_string(), PathBuf::from(library))))
        .collect::<Option<Vec<_>>>()?;
    (!libraries.is_empty()).then(|| (PathBuf::from(model_dir), PathBuf::from(output), libraries))
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut description = None;
    if args.len() >= 2 && args[0] == "--description" {
        description = Some(PathBuf::from(args.remove(1)));
        args.remove(0);
    }
    let Some((model_dir, output, libraries)) = parse(&args) else {
        eprintln!(
            "usage: fmu-package [--description XML] MODEL_DIR OUTPUT PLATFORM=LIBRARY... (platforms: {})",
            known_platforms()
        );
        return ExitCode::from(2);
    };
    match package(&libraries, &model_dir, description.as_deref(), &output) {
        Ok(()) => {
            println!("wrote {}", output.display());
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("fmu-package: {message}");
            ExitCode::FAILURE
        }
    }
}
