//! Packs the FMU: `fmu-package [--description XML] LIBRARY MODEL_DIR OUTPUT`
//! zips MODEL_DIR/modelDescription.xml (or XML, e.g. the FMI 3.0 description
//! build.rs generates), MODEL_DIR/documentation/ and LIBRARY (as
//! binaries/<platform>/<modelIdentifier>.so, the platform folder named as
//! the description's fmiVersion wants) into OUTPUT.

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

/// The binaries folder: FMI 2.0 names platforms `linux64`, FMI 3.0 by
/// architecture-system tuple.
fn platform_folder(xml: &str) -> Result<&'static str, String> {
    let start = xml.find("fmiVersion=\"").ok_or("no fmiVersion in the model description")? + "fmiVersion=\"".len();
    match &xml[start..start + xml[start..].find('"').ok_or("unterminated fmiVersion")?] {
        "2.0" => Ok("linux64"),
        version if version.starts_with("3.") => Ok("x86_64-linux"),
        version => Err(format!("fmiVersion {version} is neither 2.0 nor 3.x")),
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

fn package(library: &Path, model_dir: &Path, description: Option<&Path>, output: &Path) -> Result<(), String> {
    let description_path = description.map_or_else(|| model_dir.join("modelDescription.xml"), Path::to_path_buf);
    let xml = fs::read_to_string(&description_path).map_err(|e| format!("{}: {e}", description_path.display()))?;
    let identifier = model_identifier(&xml).ok_or("no CoSimulation modelIdentifier in the model description")?;
    let platform = platform_folder(&xml)?;
    let binary = fs::read(library).map_err(|e| format!("{}: {e}", library.display()))?;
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
    add(&format!("binaries/{platform}/{identifier}.so"), &binary)?;
    let documentation = model_dir.join("documentation");
    for path in files_below(&documentation).map_err(|e| e.to_string())? {
        let relative = path.strip_prefix(&documentation).expect("below the folder");
        let name = format!("documentation/{}", relative.to_string_lossy().replace('\\', "/"));
        add(&name, &fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?)?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    Ok(())
}

fn main() -> ExitCode {
    let mut args: Vec<String> = std::env::args().collect();
    let mut description = None;
    if args.len() == 6 && args[1] == "--description" {
        description = Some(PathBuf::from(args.remove(2)));
        args.remove(1);
    }
    if args.len() != 4 {
        eprintln!("usage: fmu-package [--description XML] LIBRARY MODEL_DIR OUTPUT");
        return ExitCode::from(2);
    }
    match package(Path::new(&args[1]), Path::new(&args[2]), description.as_deref(), Path::new(&args[3])) {
        Ok(()) => {
            println!("wrote {}", args[3]);
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("fmu-package: {message}");
            ExitCode::FAILURE
        }
    }
}
