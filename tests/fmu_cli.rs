//! `vbi fmu build --contacts K` and `vbi fmu xml` from the command line: the K-contact Bridge
//! next to the three FMUs, the checked-in XML as written, and one-line errors for a bad K or a
//! missing `--out`.

mod cli_util;
use cli_util::fails_with_one_line;

use std::io::Read;
use std::path::Path;
use std::process::{Command, Output};

use vbi_cosim::fmi2::instance::bridge_guid;

fn vbi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vbi"))
        .args(args)
        .output()
        .unwrap()
}

fn zip_entry(fmu: &Path, name: &str) -> Vec<u8> {
    let mut z = zip::ZipArchive::new(std::fs::File::open(fmu).unwrap()).unwrap();
    let mut f = z.by_name(name).unwrap();
    let mut v = Vec::new();
    f.read_to_end(&mut v).unwrap();
    v
}

fn checked_in(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("modelDescription")
            .join(name),
    )
    .unwrap()
}

#[test]
fn build_with_contacts_writes_a_k_contact_bridge_next_to_the_three_fmus() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = vbi(&["fmu", "build", "--contacts", "4", "--out", d]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for f in ["Bridge", "Vehicle", "MovingForce", "Bridge4"] {
        assert!(dir.path().join(format!("{f}.fmu")).is_file(), "{f}.fmu");
    }
    let fmu = dir.path().join("Bridge4.fmu");
    let xml = zip_entry(&fmu, "modelDescription.xml");
    assert!(
        xml == checked_in("Bridge4.xml"),
        "Bridge4.fmu's XML is not the checked-in one"
    );
    let text = String::from_utf8(xml).unwrap();
    assert!(text.contains(r#"modelIdentifier="Bridge""#));
    assert!(text.contains(bridge_guid(4)));
    for k in 1..=4 {
        for f in ["F", "x", "vx", "w", "v"] {
            assert!(
                text.contains(&format!(r#"name="contact[{k}].{f}""#)),
                "contact[{k}].{f}"
            );
        }
    }
    assert!(!text.contains(r#"name="contact.F""#));
    // The same library as every other FMU, under the Bridge's identifier.
    assert_eq!(
        zip_entry(&fmu, "binaries/linux64/Bridge.so"),
        zip_entry(
            &dir.path().join("Vehicle.fmu"),
            "binaries/linux64/Vehicle.so"
        )
    );
    // Without --contacts (K = 1) only the four of docs/design.md §2 (RailCar.fmu included).
    let one = tempfile::tempdir().unwrap();
    let out = vbi(&["fmu", "build", "--out", one.path().to_str().unwrap()]);
    assert!(out.status.success());
    assert_eq!(std::fs::read_dir(one.path()).unwrap().count(), 4);
    assert!(one.path().join("RailCar.fmu").is_file());
}

#[test]
fn a_contact_count_outside_1_to_64_is_a_one_line_error() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("fmus");
    for k in ["0", "65", "1000", "abc"] {
        let out = vbi(&[
            "fmu",
            "build",
            "--contacts",
            k,
            "--out",
            d.to_str().unwrap(),
        ]);
        fails_with_one_line(&out, "--contacts");
    }
    assert!(!d.exists(), "nothing is written for a bad --contacts");
}

#[test]
fn xml_needs_out_and_writes_the_checked_in_files() {
    fails_with_one_line(&vbi(&["fmu", "xml"]), "--out");
    let dir = tempfile::tempdir().unwrap();
    let out = vbi(&["fmu", "xml", "--out", dir.path().to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "Bridge.xml",
            "Bridge4.xml",
            "MovingForce.xml",
            "RailCar.xml",
            "Vehicle.xml"
        ]
    );
    for n in &names {
        assert_eq!(
            std::fs::read(dir.path().join(n)).unwrap(),
            checked_in(n),
            "{n}"
        );
    }
}
