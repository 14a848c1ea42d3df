//! The variable table from the one declaration, modelDescription/modelDescription.xml.

fn main() {
    let path = "modelDescription/modelDescription.xml";
    println!("cargo:rerun-if-changed={path}");
    let text = std::fs::read_to_string(path).expect("the model description");
    let table = fmu_shell::build::generate(&text, env!("CARGO_PKG_VERSION"));
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR")).join("variables.rs");
    std::fs::write(out, table).expect("write the variable table");
}
