//! Checked-in generated files are up to date: `include/vbi_cosim.h` (cbindgen) and
//! `modelDescription/<Model>.xml`. Regenerate both with
//! `VBI_BLESS=1 cargo test --release --test generated_files` (or `vbi fmu xml` for the XML).

use std::path::{Path, PathBuf};

use vbi_cosim::fmi2::xml::model_description;
use vbi_cosim::fmi2::ModelKind;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn bless() -> bool {
    std::env::var_os("VBI_BLESS").is_some_and(|v| v == "1")
}

/// Compares `expected` with the file at `path`, or writes it when blessing.
fn check(path: &Path, expected: &str, how: &str) {
    if bless() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, expected).unwrap();
        return;
    }
    let actual = std::fs::read_to_string(path).unwrap_or_default();
    if actual != expected {
        let line = actual
            .lines()
            .zip(expected.lines())
            .position(|(a, b)| a != b)
            .map_or("(length differs)".to_string(), |i| {
                format!("line {}", i + 1)
            });
        panic!(
            "{} is stale ({line}); regenerate it with {how} and commit it",
            path.display()
        );
    }
}

/// The header of the FMU crate's exports, as cbindgen writes it from `crates/vbi-fmu`.
fn header() -> String {
    let dir = root().join("crates/vbi-fmu");
    let cfg = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_crate(&dir)
        .with_config(cfg)
        .generate()
        .expect("cbindgen generates the header");
    let mut out = Vec::new();
    bindings.write(&mut out);
    String::from_utf8(out).unwrap()
}

#[test]
fn c_header_is_up_to_date() {
    check(
        &root().join("include/vbi_cosim.h"),
        &header(),
        "`VBI_BLESS=1 cargo test --release --test generated_files`",
    );
}

#[test]
fn header_constants_match_the_rust_types() {
    use vbi_cosim::fmi2::types as t;
    let h = header();
    for (name, value) in [
        ("fmi2True", t::fmi2True),
        ("fmi2False", t::fmi2False),
        ("fmi2ModelExchange", t::fmi2ModelExchange),
        ("fmi2CoSimulation", t::fmi2CoSimulation),
        ("fmi2DoStepStatus", t::fmi2DoStepStatus),
        ("fmi2PendingStatus", t::fmi2PendingStatus),
        ("fmi2LastSuccessfulTime", t::fmi2LastSuccessfulTime),
        ("fmi2Terminated", t::fmi2Terminated),
    ] {
        let line = format!("#define {name} {value}\n");
        assert!(h.contains(&line), "header lacks `{}`", line.trim());
    }
    // Every FMI function the standard's fmi2Functions.h declares for Co-Simulation is there.
    for f in [
        "fmi2GetTypesPlatform",
        "fmi2GetVersion",
        "fmi2SetDebugLogging",
        "fmi2Instantiate",
        "fmi2FreeInstance",
        "fmi2SetupExperiment",
        "fmi2EnterInitializationMode",
        "fmi2ExitInitializationMode",
        "fmi2Terminate",
        "fmi2Reset",
        "fmi2GetReal",
        "fmi2GetInteger",
        "fmi2GetBoolean",
        "fmi2GetString",
        "fmi2SetReal",
        "fmi2SetInteger",
        "fmi2SetBoolean",
        "fmi2SetString",
        "fmi2GetFMUstate",
        "fmi2SetFMUstate",
        "fmi2FreeFMUstate",
        "fmi2SerializedFMUstateSize",
        "fmi2SerializeFMUstate",
        "fmi2DeSerializeFMUstate",
        "fmi2GetDirectionalDerivative",
        "fmi2SetRealInputDerivatives",
        "fmi2GetRealOutputDerivatives",
        "fmi2DoStep",
        "fmi2CancelStep",
        "fmi2GetStatus",
        "fmi2GetRealStatus",
        "fmi2GetIntegerStatus",
        "fmi2GetBooleanStatus",
        "fmi2GetStringStatus",
    ] {
        assert!(h.contains(&format!("{f}(")), "header lacks {f}");
    }
}

#[test]
fn model_descriptions_are_up_to_date() {
    for k in ModelKind::ALL {
        check(
            &root().join(format!("modelDescription/{}.xml", k.identifier())),
            &model_description(k),
            "`vbi fmu xml --out modelDescription` (or `VBI_BLESS=1 cargo test --release --test \
             generated_files`)",
        );
    }
}
