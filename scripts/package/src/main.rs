//! Packs the FMU: `fmu-package LIBRARY MODEL_DIR OUTPUT` zips
//! MODEL_DIR/modelDescription.xml, MODEL_DIR/documentation/ and LIBRARY (as
//! binaries/linux64/<modelIdentifier>.so) into OUTPUT.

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

fn package(library: &Path, model_dir: &Path, output: &Path) -> Result<(), String> {
    let description_path = model_dir.join("modelDescription.xml");
    let xml = fs::read_to_string(&description_path).map_err(|e| format!("{}: {e}", description_path.display()))?;
    let identifier = model_identifier(&xml).ok_or("no CoSimulation modelIdentifier in the model description")?;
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
    add(&format!("binaries/linux64/{identifier}.so"), &binary)?;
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
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: fmu-package LIBRARY MODEL_DIR OUTPUT");
        return ExitCode::from(2);
    }
    match package(Path::new(&args[1]), Path::new(&args[2]), Path::new(&args[3])) {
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
