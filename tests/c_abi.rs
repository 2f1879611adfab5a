//! A C program compiled against `include/vbi_cosim.h` with the system C compiler loads the built
//! `libvbi_fmu.so` with dlopen, refuses a wrong GUID, and drives the Bridge under a moving force;
//! its midspan deflection matches Frýba's closed form (modal bridge) or the FE model in its
//! eigenmodes (`n_elements` = 60). The same library copied as `Bridge.so` / `Vehicle.so` serves
//! only its own model, and the built library carries no test hook. (The C driver compiled
//! against the standard's own FMI 2.0 headers is tests/python/test_c_standard_headers.py.)

use std::process::Command;

use vbi_cosim::fmi2::BRIDGE_GUID;
use vbi_cosim::physics::{
    closed_form::fryba_deflection, BridgeParams, FeModalStepper, FeModes, FeOptions, PointLoad,
};

#[test]
fn c_program_loads_the_library_and_reproduces_fryba() {
    let so = vbi_cosim::fmu_build::find_cdylib().expect("the cdylib is built by cargo test");
    let dir = tempfile::tempdir().unwrap();
    let exe = compile_driver(dir.path());
    for (n, elements) in [(1usize, 0usize), (5, 0), (1, 60)] {
        let run = Command::new(&exe)
            .arg(&so)
            .arg(BRIDGE_GUID)
            .arg(n.to_string())
            .arg(elements.to_string())
            .output()
            .unwrap();
        let stdout = String::from_utf8_lossy(&run.stdout);
        assert!(
            run.status.success(),
            "C program failed ({}):\n{}",
            run.status,
            String::from_utf8_lossy(&run.stderr)
        );
        let mut lines = stdout.lines();
        assert_eq!(lines.next(), Some("refused unknown GUID"));
        let p = BridgeParams {
            damping: 0.0,
            n_modes: n,
            ..Default::default()
        };
        let force = 17_000.0 * 9.81;
        let v = 160.0 / 3.6;
        let peak = p.static_midspan(force);
        // The FE reference: the same 60-element model stepped in-process (5 ms steps).
        let fe = (elements > 0).then(|| {
            let modes = FeModes::new(
                &p,
                &FeOptions {
                    elements,
                    ..Default::default()
                },
            )
            .unwrap();
            let st = FeModalStepper::new(&modes);
            let nm = modes.n_modes();
            (modes, st, vec![0.0; nm], vec![0.0; nm])
        });
        let mut fe = fe;
        let mut rows = 0;
        let mut max_err: f64 = 0.0;
        for l in lines {
            let mut it = l.split_whitespace().map(|s| s.parse::<f64>().unwrap());
            let (t, w) = (it.next().unwrap(), it.next().unwrap());
            let exact = match &mut fe {
                None => fryba_deflection(&p, force, v, n, t, 15.0),
                Some((modes, st, q, qd)) => {
                    let t0 = rows as f64 * 0.005;
                    st.advance(modes, q, qd, 0.005, |s| PointLoad {
                        x: v * (t0 + s),
                        force,
                    })
                    .unwrap();
                    modes.deflection(q, 15.0)
                }
            };
            max_err = max_err.max((w - exact).abs());
            rows += 1;
        }
        assert_eq!(
            rows, 135,
            "one row per step of 5 ms while the force is on the span"
        );
        assert!(
            max_err < 1e-9 * peak,
            "{n} modes, {elements} elements: max error {max_err:e} m vs peak {peak:e} m"
        );
    }
}

/// Compiles tests/c/bridge_moving_force.c against include/vbi_cosim.h into `dir`.
fn compile_driver(dir: &std::path::Path) -> std::path::PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let exe = dir.join("bridge_moving_force");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let out = Command::new(&cc)
        .args(["-std=gnu11", "-Wall", "-Wextra", "-Werror", "-I"])
        .arg(root.join("include"))
        .arg(root.join("tests/c/bridge_moving_force.c"))
        .arg("-o")
        .arg(&exe)
        .arg("-ldl")
        .output()
        .expect("the system C compiler `cc` runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    exe
}

/// As the binary of Bridge.fmu (`binaries/linux64/Bridge.so`) the library serves only Bridge
/// GUIDs: the Vehicle's GUID is refused with a log line naming both, and the same bytes as
/// `Vehicle.so` refuse the Bridge's GUID; as `libvbi_fmu.so` they serve every model.
#[test]
fn each_fmu_binary_serves_only_its_own_model() {
    use vbi_cosim::fmi2::VEHICLE_GUID;
    let so = vbi_cosim::fmu_build::find_cdylib().expect("the cdylib is built by cargo test");
    let dir = tempfile::tempdir().unwrap();
    let exe = compile_driver(dir.path());
    for name in ["Bridge.so", "Vehicle.so"] {
        std::fs::copy(&so, dir.path().join(name)).unwrap();
    }
    let run = |lib: &str, guid: &str| {
        let lib = if lib == "libvbi_fmu.so" {
            so.clone()
        } else {
            dir.path().join(lib)
        };
        Command::new(&exe)
            .arg(lib)
            .arg(guid)
            .arg("1")
            .output()
            .unwrap()
    };
    let own = run("Bridge.so", BRIDGE_GUID);
    assert!(
        own.status.success(),
        "{}",
        String::from_utf8_lossy(&own.stderr)
    );
    assert_eq!(own.stdout, run("libvbi_fmu.so", BRIDGE_GUID).stdout);
    for (lib, guid, model) in [
        ("Bridge.so", VEHICLE_GUID, "Vehicle"),
        ("Vehicle.so", BRIDGE_GUID, "Bridge"),
    ] {
        let r = run(lib, guid);
        let err = String::from_utf8_lossy(&r.stderr);
        // Exit code 6: fmi2Instantiate returned NULL.
        assert_eq!(r.status.code(), Some(6), "{lib} {guid}: {err}");
        let line = format!("is the GUID of model {model}, but this binary is {lib}");
        assert!(err.contains(&line) && err.contains(guid), "{err}");
    }
}

/// The release library carries no test hook: the panic injection exists only in vbi-fmu's unit
/// tests (cfg(test)), never in the cdylib that `cargo build --release` makes and FMUs carry.
#[test]
fn the_built_library_contains_no_test_hook() {
    let so = vbi_cosim::fmu_build::find_cdylib().expect("the cdylib is built by cargo test");
    let bytes = std::fs::read(&so).unwrap();
    let has = |s: &str| bytes.windows(s.len()).any(|w| w == s.as_bytes());
    // The check can see strings: the real GUIDs are there.
    assert!(has(BRIDGE_GUID), "{} holds no Bridge GUID?", so.display());
    for hook in ["test hook", "test-hook", "panic injected", "vbi-cosim-test"] {
        assert!(!has(hook), "{} contains {hook:?}", so.display());
    }
}
