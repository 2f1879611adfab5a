//! `fmu_build::build_fmus` writes the four deflate zips of docs/design.md §2 (no ZIP64) with the checked-in XML, the
//! cdylib under binaries/linux64/<id>.so and a documentation page listing every variable.

use std::io::Read;

use vbi_cosim::fmi2::ModelKind;
use vbi_cosim::fmu_build::{build_fmus, find_cdylib};

#[test]
fn build_fmus_writes_four_complete_fmus() {
    let dir = tempfile::tempdir().unwrap();
    let paths = build_fmus(dir.path()).expect("FMUs build");
    assert_eq!(paths.len(), ModelKind::ALL.len());
    assert_eq!(paths.len(), 4);
    let so = std::fs::read(find_cdylib().unwrap()).unwrap();
    for (k, p) in ModelKind::ALL.iter().zip(&paths) {
        let id = k.identifier();
        assert_eq!(
            p.file_name().unwrap().to_str().unwrap(),
            format!("{id}.fmu")
        );
        let bytes = std::fs::read(p).unwrap();
        assert!(
            !bytes.windows(4).any(|w| w == b"PK\x06\x06"),
            "{id}: ZIP64 record"
        );
        let mut z = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
        let mut names: Vec<String> = z.file_names().map(|n| n.unwrap().to_string()).collect();
        names.sort();
        let so_name = format!("binaries/linux64/{id}.so");
        assert_eq!(
            names,
            vec![
                so_name.clone(),
                "documentation/index.html".to_string(),
                "modelDescription.xml".to_string()
            ]
        );
        let read = |z: &mut zip::ZipArchive<_>, n: &str| {
            let mut f = z.by_name(n).unwrap();
            assert_eq!(f.compression(), zip::CompressionMethod::Deflated, "{n}");
            let mut v = Vec::new();
            f.read_to_end(&mut v).unwrap();
            v
        };
        let xml = read(&mut z, "modelDescription.xml");
        let checked_in = std::fs::read(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join(format!("modelDescription/{id}.xml")),
        )
        .unwrap();
        assert_eq!(
            xml, checked_in,
            "{id}: packaged XML differs from modelDescription/"
        );
        assert_eq!(
            read(&mut z, &so_name),
            so,
            "{id}: library differs from the cdylib"
        );
        let doc = String::from_utf8(read(&mut z, "documentation/index.html")).unwrap();
        for v in k.table().vars() {
            assert!(
                doc.contains(&format!("<code>{}</code>", v.name)),
                "{id}: {}",
                v.name
            );
        }
        assert!(doc.contains("Equations") && doc.contains(k.guid()));
    }
}
