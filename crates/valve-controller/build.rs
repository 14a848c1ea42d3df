//! The variable table and the FMI 3.0 model description, both from the one
//! declaration, modelDescription/modelDescription.xml.

fn main() {
    let path = "modelDescription/modelDescription.xml";
    println!("cargo:rerun-if-changed={path}");
    let text = std::fs::read_to_string(path).expect("the model description");
    let table = fmu_shell::build::generate(&text, env!("CARGO_PKG_VERSION"));
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    std::fs::write(out.join("variables.rs"), table).expect("write the variable table");
    let fmi3 = out.join("fmi3");
    std::fs::create_dir_all(&fmi3).expect("create the FMI 3.0 folder");
    std::fs::write(
        fmi3.join("modelDescription.xml"),
        fmu_shell::build::fmi3_description(&text, "valve_controller", false),
    )
    .expect("write the FMI 3.0 model description");
}
