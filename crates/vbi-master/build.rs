//! Build script: compiles the importer's FMI 2.0 logger shim (a variadic C callback that formats
//! the FMU's printf-style message and hands it to Rust), see `src/importer/logger_shim.c`.

fn main() {
    println!("cargo:rerun-if-changed=src/importer/logger_shim.c");
    cc::Build::new()
        .file("src/importer/logger_shim.c")
        .warnings(true)
        .compile("vbi_fmi2_logger");
}
