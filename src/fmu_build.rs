//! Packaging of the FMUs: `Bridge.fmu`, `Vehicle.fmu`, `MovingForce.fmu` (and `Bridge<K>.fmu` of a
//! K-contact Bridge), each a deflate zip (no ZIP64) with `modelDescription.xml`,
//! `binaries/linux64/<modelIdentifier>.so` (the one cdylib of the FMU crate, which dispatches on
//! the GUID) and `documentation/index.html`.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::fmi2::bridge::MAX_CONTACTS;
use crate::fmi2::instance::Contacts;
use crate::fmi2::variables::Causality;
use crate::fmi2::xml::{escape, model_description, model_summary};
use crate::fmi2::ModelKind;

/// File name of the cdylib on Linux.
pub const CDYLIB_NAME: &str = "libvbi_fmu.so";

/// Environment variable that names the FMU library explicitly (a path to `libvbi_fmu.so`).
pub const FMU_LIB_ENV: &str = "VBI_FMU_LIB";

/// Finds the FMU library `libvbi_fmu.so`, the binary that every FMU of vbi-cosim carries:
/// the file named by `VBI_FMU_LIB` if set; else next to the running executable, in its `deps/`
/// or in its parent folder (the newest of those: `target/release/vbi` after `cargo build` or
/// `cargo run`, and test executables in `target/release/deps`). It never builds anything: when
/// the library is missing, the error says how to get it.
pub fn find_cdylib() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os(FMU_LIB_ENV) {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
        return Err(Error::param(
            FMU_LIB_ENV,
            format!("{} is not a file", p.display()),
        ));
    }
    let exe = std::env::current_exe().map_err(|e| Error::io("locate the running executable", e))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    let places = [
        Some(dir.to_path_buf()),
        Some(dir.join("deps")),
        dir.parent().map(Path::to_path_buf),
    ];
    let candidates: Vec<PathBuf> = places
        .into_iter()
        .flatten()
        .map(|d| d.join(CDYLIB_NAME))
        .collect();
    let newest = candidates
        .iter()
        .filter_map(|p| {
            let t = std::fs::metadata(p).and_then(|m| m.modified()).ok()?;
            p.is_file().then_some((t, p))
        })
        .max_by_key(|(t, _)| *t);
    match newest {
        Some((_, p)) => Ok(p.clone()),
        None => Err(Error::Msg(format!(
            "cannot find the FMU library {CDYLIB_NAME} (looked in {}); build it with \
             `cargo build --release -p vbi-fmu` and copy target/release/{CDYLIB_NAME} next to this \
             binary, or set {FMU_LIB_ENV} to its path",
            dir.display()
        ))),
    }
}

/// The equations of each model, as HTML.
fn equations(kind: ModelKind) -> &'static str {
    match kind {
        ModelKind::Bridge(_) => {
            "<p>Simply supported Euler&ndash;Bernoulli beam of span L, modal (Bubnov&ndash;Galerkin) form \
             with N = <code>n_modes</code> sine modes, under K moving contacts (one: <code>contact.F</code>, \
             <code>contact.x</code>, <code>contact.vx</code> &rarr; <code>contact.w</code>, <code>contact.v</code>; \
             K &gt; 1: <code>contact[k].F</code> &hellip; <code>contact[k].v</code>, k = 1..K); displacements \
             and forces positive downward:</p>\
             <pre>w(x,t) = &Sigma;<sub>n=1..N</sub> q<sub>n</sub>(t) sin(n&pi;x/L)\n\
q&#776;<sub>n</sub> + r<sub>n</sub> q&#775;<sub>n</sub> + &omega;<sub>n</sub>&sup2; q<sub>n</sub> = (2/(mL)) &Sigma;<sub>k</sub> F<sub>k</sub>(t) sin(n&pi;x<sub>k</sub>(t)/L)   (contacts with 0 &le; x<sub>k</sub> &le; L)\n\
&omega;<sub>n</sub> = (n&pi;/L)&sup2; &radic;(EI/m),   EI = E I, or m (2 L&sup2; f1 / &pi;)&sup2; when f1 &gt; 0\n\
r<sub>n</sub> = c/m, or 2 &zeta; &omega;<sub>n</sub> when zeta &gt; 0 (then c must be 0: giving both is an error)\n\
contact.w = w(x<sub>k</sub>),  contact.v = &Sigma; (q&#775;<sub>n</sub> &phi;<sub>n</sub>(x<sub>k</sub>) + q<sub>n</sub> &phi;'<sub>n</sub>(x<sub>k</sub>) &#7819;<sub>k</sub>)</pre>\
             <p>A contact outside [0, L] is on rigid track: it sees w = 0 and loads nothing. Each mode is \
             advanced by its exact step (the load is interpolated at Gauss nodes of short sub-steps, split \
             where a contact enters or leaves the span), so the FMU's own error is at round-off level. A \
             step that would need more than 1e8 sub-step updates (a huge step, a contact speed far beyond \
             any vehicle) is refused with fmi2Error and a log line naming the value.</p>\
             <p>With <code>n_elements</code> = N &ge; 2 the beam is instead a finite-element model: N cubic \
             Hermite elements (w and &theta; = w' per node), consistent mass M, stiffness K, damping C = (c/m) M \
             (Rayleigh damping of ratio zeta at modes 1 and max(2, n_modes) when zeta &gt; 0), \
             w = 0 at both supports. Its 2N M-orthonormal eigenmodes &Phi;<sub>n</sub> stay uncoupled under this \
             damping, <pre>q&#776;<sub>n</sub> + r<sub>n</sub> q&#775;<sub>n</sub> + &omega;<sub>n</sub>&sup2; q<sub>n</sub> = \
&Sigma;<sub>k</sub> &phi;<sub>n</sub>(x<sub>k</sub>) F<sub>k</sub>(t),   &phi;<sub>n</sub>(x) = &Phi;<sub>n</sub>&#7488; N(x)  (Hermite shape functions N)</pre> \
             and all of them are advanced by the same exact step (sub-steps also split where a contact \
             crosses a node), so this FMU is the FE model itself with no time-discretisation error. \
             <code>n_modes</code> is then ignored; <code>midspan.w</code> is w(L/2) interpolated by N.</p>\
             <p>Inputs over a communication step: u(t+&tau;) = u<sub>0</sub> + u<sub>1</sub>&tau; + u<sub>2</sub>&tau;&sup2;/2 \
             with u<sub>1</sub>, u<sub>2</sub> from <code>fmi2SetRealInputDerivatives</code> (held constant when \
             none were set; an <code>fmi2SetReal</code> at a later communication point resets derivatives set at an earlier one). Without derivatives of \
             its position, a contact moves at its speed input within the step. \
             <code>fmi2GetRealOutputDerivatives</code> gives orders 1 and 2 of every output.</p>"
        }
        ModelKind::Vehicle => {
            "<p>Sprung mass M on a spring k and damper c (the seed's Fig. 1), moving at constant speed v; \
             u is measured from the static equilibrium, positive downward:</p>\
             <pre>M &uuml; + c (u&#775; &minus; contact.v) + k (u &minus; contact.w) = 0,   u(0) = u&#775;(0) = 0\n\
contact.F = M g + c (u&#775; &minus; contact.v) + k (u &minus; contact.w)  (= M g &minus; M &uuml;)\n\
contact.x = x0 + v t,   contact.vx = v</pre>\
             <p>The body is advanced by its exact step under the inputs' polynomial over the step \
             (zero-order hold unless input derivatives are set). <code>fmi2GetRealOutputDerivatives</code> \
             gives orders 1 and 2 of every output along that trajectory: the derivatives of \
             <code>contact.F</code> use the derivatives of <code>contact.w</code> and <code>contact.v</code> \
             set on the FMU, so set those first.</p>\
             <p><b>With a wheel</b> (<code>m_w</code> &gt; 0 and <code>k_h</code> &gt; 0; both 0 is the model \
             above, one without the other is an error) the suspension acts between the body u and the wheel z, \
             and the wheel rests on the track through a linearised Hertz spring that only pushes:</p>\
             <pre>M &uuml; = &minus;k (u &minus; z) &minus; c (u&#775; &minus; z&#775;)\n\
m_w z&#776; = k (u &minus; z) + c (u&#775; &minus; z&#775;) + (M + m_w) g &minus; contact.F\n\
contact.F = max(0, (M + m_w) g + k_h (z &minus; contact.w))</pre>\
             <p>When the bracket would be negative the wheel has lifted off: it flies under gravity and the \
             suspension until it meets the track again. Body and wheel are advanced exactly (the exponential of \
             the linear system of each side under the quadratic input), and the side is switched at the roots \
             of the bracket found inside the step, so the step has no discretisation error. Every loss and \
             return of contact is logged with its time (category <code>logEvents</code>) and counted: \
             <code>lift_off_count</code>, <code>in_contact</code> (Integer), <code>airborne_time</code>. \
             <code>contact.v</code> is not used by the wheel (the Hertz spring has no damping); \
             <code>z</code>, <code>zd</code> are the wheel's displacement and velocity (without a wheel: \
             <code>contact.w</code>, <code>contact.v</code>).</p>"
        }
        ModelKind::MovingForce => {
            "<p>A constant force moving at constant speed:</p>\
             <pre>contact.F = P,   contact.x = x0 + v t,   contact.vx = v</pre>"
        }
        ModelKind::RailCar => {
            "<p>A two-level-suspension rail vehicle in the vertical plane (docs/design.md &sect;1, 10 DOF): body \
             bounce z_c and pitch &theta;_c, two bogies (i = 1 at s = +L_c, 2 at &minus;L_c) with bounce and pitch, \
             four wheelsets k at s_k = +L_c+L_t, +L_c&minus;L_t, &minus;L_c+L_t, &minus;L_c&minus;L_t. Displacements \
             downward from the static equilibrium on rigid track, pitch positive with the front down; stiffness \
             and damping per bogie (k2, c2) and per wheelset (k1, c1, k_h), both sides together:</p>\
             <pre>S_i = k2 (z_c + s_i &theta;_c &minus; z_bi) + c2 (d/dt of the same)\n\
R_k = k1 (z_bi + r_k &theta;_bi &minus; z_wk) + c1 (d/dt of the same),   r_k = &plusmn;L_t\n\
M_c z&#776;_c = &minus;&Sigma; S_i      J_c &theta;&#776;_c = &minus;&Sigma; s_i S_i\n\
M_b z&#776;_bi = S_i &minus; &Sigma; R_k   J_b &theta;&#776;_bi = &minus;&Sigma; r_k R_k\n\
M_w z&#776;_wk = R_k + P &minus; contact[k].F\n\
contact[k].F = max(0, P + k_h (z_wk &minus; contact[k].w)),   P = g (M_c/4 + M_b/2 + M_w)\n\
contact[k].x = x0 + v t &minus; (L_c + L_t &minus; s_k),   contact[k].vx = v</pre>\
             <p>The contact is unilateral: where the force would be negative the wheelset has lifted off. Each \
             step is exact: in each contact mode the car is linear and its inputs are polynomials over the step \
             (the rail under wheelset k is contact[k].w + &#7823; &tau; + &#7823;&#776; &tau;&sup2;/2 with &#7823; the \
             derivative of contact[k].w set by the importer, or else contact[k].v), so the state is propagated by \
             the exponential of Van Loan's augmented matrix (cached per step length and mode). The gaps are checked \
             every eighth of the car's shortest period (the wheelsets on their contact springs, about 168 Hz); a \
             lift-off or touch-down is located inside the step to 1e-12 s, logged with its time (lift-offs as \
             warnings, the first 20 of an instance) and counted in <code>lift_offs</code>; <code>lifted</code> is the \
             number of wheelsets off the rail now. <code>fmi2GetRealOutputDerivatives</code> gives orders 1 and 2 of \
             every output along the inputs' polynomials.</p>"
        }
    }
}

/// `documentation/index.html` of a model: its equations and its variable table.
pub fn documentation_html(kind: ModelKind) -> String {
    let mut rows = String::new();
    for v in kind.table().vars() {
        let start = v.start.map(|s| format!("{s}")).unwrap_or_default();
        let deps = if v.causality == Causality::Output {
            v.depends_on.join(", ")
        } else {
            String::new()
        };
        rows.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(v.name),
            v.vr,
            v.causality.xml(),
            v.variability.xml(),
            escape(v.unit),
            start,
            escape(&deps),
            escape(v.description)
        ));
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{id} FMU</title>\
         <style>body{{font-family:sans-serif;max-width:60em;margin:2em auto}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #aaa;padding:.2em .5em}}pre{{background:#f4f4f4;padding:.5em}}</style></head>\
         <body>\n<h1>{id}</h1>\n<p>{summary}. FMI 2.0 Co-Simulation, generated by vbi-cosim {ver}; \
         GUID <code>{guid}</code>.</p>\n<h2>Equations</h2>\n{eq}\n{dd}<h2>Variables</h2>\n<table>\n\
         <tr><th>name</th><th>value reference</th><th>causality</th><th>variability</th><th>unit</th>\
         <th>start</th><th>direct dependencies</th><th>description</th></tr>\n{rows}</table>\n</body></html>\n",
        id = kind.file_stem(),
        summary = escape(model_summary(kind)),
        ver = env!("CARGO_PKG_VERSION"),
        guid = kind.guid(),
        eq = equations(kind),
        dd = DIRECTIONAL_DERIVATIVES,
    )
}

/// The FMUs' convention for fmi2GetDirectionalDerivative (documentation/index.html).
const DIRECTIONAL_DERIVATIVES: &str = "<h2>Directional derivatives</h2>\n<p>\
    <code>providesDirectionalDerivative=\"true\"</code>. After <code>fmi2DoStep(t, h)</code>, \
    <code>fmi2GetDirectionalDerivative</code> gives the <em>step response</em>: the derivative of \
    each output at t + h with respect to each input's value held shifted by a constant over that \
    step (its polynomial over the step shifted; the outputs' direct feedthrough at t + h \
    included), what a master needs for interface-Jacobian coupling. Before any step it is the \
    direct feedthrough at the current point, as FMI 2.0 defines it for Co-Simulation. The models \
    are linear but for their contact kinematics: a force or a deflection held shifted responds as \
    the model's own exact step of the perturbation from rest (no gravity), exact to round-off; \
    the Bridge's contact positions and speeds enter through the mode shapes and are central \
    differences of its exact step (truncation about 1e-14 relative). The last step is part of the \
    FMU state.</p>\n";

/// Writes one FMU for `kind` with the shared library bytes `so` into `out_dir`, named after
/// [`ModelKind::file_stem`] (`Bridge.fmu`, `Bridge4.fmu` for 4 contacts, `Vehicle.fmu`, …).
pub fn build_fmu(kind: ModelKind, so: &[u8], out_dir: &Path) -> Result<PathBuf> {
    let path = out_dir.join(format!("{}.fmu", kind.file_stem()));
    let file = std::fs::File::create(&path)
        .map_err(|e| Error::io(format!("create {}", path.display()), e))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .large_file(false)
        .last_modified_time(zip::DateTime::default());
    let zerr = |e: zip::result::ZipError| Error::Msg(format!("{}: {e}", path.display()));
    let xml = model_description(kind).into_bytes();
    let doc = documentation_html(kind).into_bytes();
    let entries: [(String, &[u8], u32); 3] = [
        ("modelDescription.xml".into(), &xml, 0o644),
        (
            format!("binaries/linux64/{}.so", kind.identifier()),
            so,
            0o755,
        ),
        ("documentation/index.html".into(), &doc, 0o644),
    ];
    for (name, data, mode) in entries {
        zip.start_file(name, opts.unix_permissions(mode))
            .map_err(zerr)?;
        zip.write_all(data)
            .map_err(|e| Error::io(format!("write {}", path.display()), e))?;
    }
    zip.finish().map_err(zerr)?;
    Ok(path)
}

/// Writes `Bridge.fmu`, `Vehicle.fmu` and `MovingForce.fmu` into `out_dir` (created if needed),
/// with the cdylib found by [`find_cdylib`]; returns the paths written.
pub fn build_fmus(out_dir: &Path) -> Result<Vec<PathBuf>> {
    build_fmus_of(&ModelKind::ALL, out_dir)
}

/// Writes the FMU of each of `kinds` into `out_dir` (created if needed), with the cdylib found by
/// [`find_cdylib`]; returns the paths written.
pub fn build_fmus_of(kinds: &[ModelKind], out_dir: &Path) -> Result<Vec<PathBuf>> {
    let so_path = find_cdylib()?;
    let so =
        std::fs::read(&so_path).map_err(|e| Error::io(format!("read {}", so_path.display()), e))?;
    std::fs::create_dir_all(out_dir)
        .map_err(|e| Error::io(format!("create {}", out_dir.display()), e))?;
    kinds.iter().map(|&k| build_fmu(k, &so, out_dir)).collect()
}

/// The FMUs of `vbi fmu build --contacts K`: the three of docs/design.md §2 and, for K > 1, the Bridge
/// with K contacts (`Bridge<K>.fmu`); an error naming `--contacts` outside 1..=64.
pub fn fmu_set(contacts: usize) -> Result<Vec<ModelKind>> {
    let c = Contacts::new(contacts).map_err(|_| {
        Error::param(
            "--contacts",
            format!("must be in 1..={MAX_CONTACTS} (contacts of the Bridge), got {contacts}"),
        )
    })?;
    let mut kinds = ModelKind::ALL.to_vec();
    if c.get() > 1 {
        kinds.push(ModelKind::Bridge(c));
    }
    Ok(kinds)
}

/// The models whose modelDescription.xml is checked in under `modelDescription/` (and written by
/// `vbi fmu xml`): the three FMUs and the 4-contact Bridge (`Bridge4.xml`).
pub fn checked_in_models() -> Vec<ModelKind> {
    let mut kinds = ModelKind::ALL.to_vec();
    kinds.extend(Contacts::new(4).ok().map(ModelKind::Bridge));
    kinds
}

/// Writes `<file stem>.xml` of each of `kinds` into `dir` (created if needed).
pub fn write_xml(kinds: &[ModelKind], dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(format!("create {}", dir.display()), e))?;
    kinds
        .iter()
        .map(|&k| {
            let p = dir.join(format!("{}.xml", k.file_stem()));
            std::fs::write(&p, model_description(k))
                .map_err(|e| Error::io(format!("write {}", p.display()), e))?;
            Ok(p)
        })
        .collect()
}
