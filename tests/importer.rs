//! The FMI 2.0 importer against a third-party FMU (the hand-written C sprung mass, tests/c) and
//! against wrong, missing and corrupt FMUs.

mod cfmu;

use vbi_cosim::importer::{Causality, Fmu, InstanceOptions, VarType};
use vbi_cosim::physics::{VehicleParams, VehicleStepper};

fn err_of(r: vbi_cosim::Result<Fmu>) -> String {
    match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn loads_a_third_party_fmu_and_forwards_formatted_log_messages() {
    let dir = cfmu::scratch("importer_load");
    let fmu = Fmu::open(&cfmu::sprung_mass_fmu(&dir, &[])).unwrap();
    let md = fmu.description();
    assert_eq!(md.co_simulation.model_identifier, "SprungMass");
    assert!(md.co_simulation.can_interpolate_inputs);
    assert_eq!(md.co_simulation.max_output_derivative_order, 0);
    assert!(!md.co_simulation.can_get_and_set_fmu_state);
    assert_eq!(md.default_experiment.step_size, Some(0.001));
    let w = md.variable("contact.w").unwrap();
    assert_eq!((w.value_reference, w.causality), (10, Causality::Input));
    assert_eq!(md.variable("M").unwrap().ty, VarType::Real(Some(17000.0)));

    let opts = InstanceOptions {
        logging_on: true,
        echo_log: false,
    };
    let inst = fmu.instantiate("veh", &opts).unwrap();
    let log = inst.log_records();
    assert_eq!(log.len(), 1, "{log:?}");
    // The FMU passed "%s ... %g s, GUID %s" with arguments: the shim must have formatted them.
    assert_eq!(
        log[0].message,
        "SprungMass 'veh' instantiated, internal RK4 step 0.0001 s, GUID \
         {8c4e810f-3df3-4a00-8276-176fa3c9f0e0}"
    );
    assert_eq!(log[0].category, "logEvents");
    assert_eq!(log[0].status, "fmi2OK");
    assert_eq!(log[0].instance, "veh");
}

/// One macro step with a quadratic contact motion given by input derivatives agrees with the exact
/// vehicle stepper of `physics` to the RK4 error of the C FMU's internal step.
#[test]
fn input_derivatives_drive_the_step_and_match_the_exact_vehicle() {
    let dir = cfmu::scratch("importer_step");
    let fmu = Fmu::open(&cfmu::sprung_mass_fmu(&dir, &[])).unwrap();
    let mut s = fmu.instantiate("veh", &InstanceOptions::default()).unwrap();
    s.setup_experiment(None, 0.0, Some(1.0)).unwrap();
    s.enter_initialization_mode().unwrap();
    s.set_real_by_name("v", 20.0).unwrap();
    s.exit_initialization_mode().unwrap();
    let p = VehicleParams::default();
    // w(τ) = a + b τ + c τ²/2 and its derivative ẇ(τ) = b + c τ (consistent pair).
    let (a, b, c) = (-1e-3, -2e-2, 0.5);
    let vr_w = s.real_vr("contact.w").unwrap();
    let vr_v = s.real_vr("contact.v").unwrap();
    s.set_real(&[vr_w, vr_v], &[a, b]).unwrap();
    s.set_real_input_derivatives(&[vr_w, vr_w, vr_v], &[1, 2, 1], &[b, c, c])
        .unwrap();
    let h = 0.01;
    s.do_step(0.0, h).unwrap();
    let mut out = [0.0; 5];
    let names = ["u", "contact.F", "contact.x", "contact.vx", "a"];
    for (o, n) in out.iter_mut().zip(names) {
        *o = s.get_real_by_name(n).unwrap();
    }
    let (mut u, mut ud) = (0.0, 0.0);
    VehicleStepper::new(&p)
        .advance(&mut u, &mut ud, h, |t| {
            (a + b * t + 0.5 * c * t * t, b + c * t)
        })
        .unwrap();
    let w1 = a + b * h + 0.5 * c * h * h;
    let v1 = b + c * h;
    assert!(
        (out[0] - u).abs() < 1e-12 * u.abs().max(1e-6),
        "{} vs {u}",
        out[0]
    );
    let f = p.contact_force(9.81, u, ud, w1, v1);
    assert!((out[1] - f).abs() < 1e-9 * f, "{} vs {f}", out[1]);
    assert!((out[2] - 20.0 * h).abs() < 1e-15);
    assert_eq!(out[3], 20.0);
    let e = s.get_integer_by_name("M").unwrap_err().to_string();
    assert!(e.contains("is Real"), "{e}");
    s.terminate().unwrap();
}

#[test]
fn fmi2_error_from_the_fmu_carries_its_log_message() {
    let dir = cfmu::scratch("importer_fmi_error");
    let fmu = Fmu::open(&cfmu::sprung_mass_fmu(&dir, &[])).unwrap();
    let mut s = fmu.instantiate("veh", &InstanceOptions::default()).unwrap();
    s.setup_experiment(None, 0.0, None).unwrap();
    s.enter_initialization_mode().unwrap();
    s.exit_initialization_mode().unwrap();
    let e = s.do_step(0.5, 1e-3).unwrap_err().to_string();
    assert!(e.contains("fmi2DoStep returned fmi2Error"), "{e}");
    assert!(e.contains("fmi2DoStep at t = 0.5, FMU time is 0"), "{e}");
    let e = s.set_real_by_name("M", 1.0).unwrap_err().to_string();
    assert!(e.contains("parameter 0 is fixed"), "{e}");
    let e = s.get_real_by_name("nope").unwrap_err().to_string();
    assert!(e.contains("has no variable `nope`"), "{e}");
    let e = s.get_state().unwrap_err().to_string();
    assert!(
        e.contains("does not provide fmi2GetFMUstate") || e.contains("fmi2Error"),
        "{e}"
    );
}

#[test]
fn wrong_missing_and_corrupt_fmus_give_clear_errors() {
    let dir = cfmu::scratch("importer_errors");
    let e = err_of(Fmu::open(&dir.join("nothing.fmu")));
    assert!(
        e.contains("cannot open FMU") && e.contains("nothing.fmu"),
        "{e}"
    );

    let garbage = dir.join("garbage.fmu");
    std::fs::write(&garbage, b"this is not a zip file at all").unwrap();
    let e = err_of(Fmu::open(&garbage));
    assert!(e.contains("not a valid FMU (zip)"), "{e}");

    let truncated = dir.join("truncated.fmu");
    let good = std::fs::read(cfmu::sprung_mass_fmu(&dir, &[])).unwrap();
    std::fs::write(&truncated, &good[..good.len() / 2]).unwrap();
    let e = err_of(Fmu::open(&truncated));
    assert!(e.contains("FMI"), "{e}");

    let no_md = dir.join("no_md.fmu");
    cfmu::write_zip(&no_md, &[("readme.txt", b"hello")]);
    let e = err_of(Fmu::open(&no_md));
    assert!(e.contains("no readable modelDescription.xml"), "{e}");

    let bad_xml = dir.join("bad_xml.fmu");
    cfmu::write_zip(
        &bad_xml,
        &[("modelDescription.xml", b"<fmiModelDescription fmiVersion=")],
    );
    let e = err_of(Fmu::open(&bad_xml));
    assert!(e.contains("malformed XML"), "{e}");

    let md = std::fs::read(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/c/sprung_mass/modelDescription.xml"),
    )
    .unwrap();
    let no_bin = dir.join("no_bin.fmu");
    cfmu::write_zip(&no_bin, &[("modelDescription.xml", &md)]);
    let e = err_of(Fmu::open(&no_bin));
    assert!(e.contains("binaries/linux64/SprungMass.so"), "{e}");

    let bad_bin = dir.join("bad_bin.fmu");
    cfmu::write_zip(
        &bad_bin,
        &[
            ("modelDescription.xml", &md),
            ("binaries/linux64/SprungMass.so", b"not an ELF"),
        ],
    );
    let e = err_of(Fmu::open(&bad_bin));
    assert!(e.contains("cannot load FMU binary"), "{e}");

    let sub = dir.join("no_dostep");
    std::fs::create_dir_all(&sub).unwrap();
    let no_step = cfmu::sprung_mass_fmu(&sub, &["SPRUNG_MASS_OMIT_DOSTEP"]);
    let e = err_of(Fmu::open(&no_step));
    assert!(e.contains("does not export fmi2DoStep"), "{e}");

    let wrong_guid = dir.join("wrong_guid.fmu");
    let so = std::fs::read(dir.join("SprungMass.so")).unwrap();
    let md2 = String::from_utf8(md.clone())
        .unwrap()
        .replace("{8c4e810f", "{00000000");
    cfmu::write_zip(
        &wrong_guid,
        &[
            ("modelDescription.xml", md2.as_bytes()),
            ("binaries/linux64/SprungMass.so", &so),
        ],
    );
    let fmu = Fmu::open(&wrong_guid).unwrap();
    let e = fmu
        .instantiate("x", &InstanceOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("fmi2Instantiate") && e.contains("wrong GUID"),
        "{e}"
    );
}

#[test]
fn the_unzipped_folder_is_removed_when_the_fmu_is_dropped() {
    let dir = cfmu::scratch("importer_cleanup");
    let path = cfmu::sprung_mass_fmu(&dir, &[]);
    let fmu = Fmu::open(&path).unwrap();
    let unpacked = fmu.unpacked_dir().to_path_buf();
    assert!(unpacked.join("modelDescription.xml").is_file());
    let inst = fmu.instantiate("a", &InstanceOptions::default()).unwrap();
    drop(fmu);
    assert!(unpacked.is_dir(), "the instance keeps the FMU alive");
    drop(inst);
    assert!(!unpacked.exists());
}
