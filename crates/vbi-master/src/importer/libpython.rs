//! FMU binaries that expect the host process to provide libpython (pythonfmu's do): detecting
//! the need from the ELF, finding the matching libpython and loading it with RTLD_GLOBAL first.
//!
//! A pythonfmu binary embeds CPython but is not linked against libpython: its `Py…` symbols
//! are left for the host to provide, which a Python host (fmpy) does and a C/C++/Rust host does
//! not (`undefined symbol: _Py_NoneStruct`). [`python_need`] reads the binary's dynamic symbols
//! and `DT_NEEDED` entries; [`provide`] finds a libpython, in this order:
//!
//! 1. the `VBI_LIBPYTHON` environment variable (the path of the shared library; when set, it is
//!    used or the open fails: no silent fallback);
//! 2. a `libpython3*.so*` shipped in the FMU's `resources/` (or `resources/lib/`);
//! 3. the `python3` on `PATH`: its `sysconfig` `LIBDIR` / `INSTSONAME` (the interpreter whose
//!    environment the FMU's Python code then runs in).
//!
//! The library is loaded once per process and never unloaded; an info line on stderr says which
//! one and how it was found.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use object::elf::{FileHeader64, DT_NEEDED, SHN_UNDEF, SHT_DYNSYM};
use object::read::elf::{Dyn, FileHeader, Sym};
use object::Endianness;

use super::ffi::load_global;
use vbi_core::{Error, Result};

/// What a binary expects of libpython.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PythonNeed {
    /// Undefined dynamic symbols from the Python C API (`Py…`, `_Py…`).
    pub undefined: usize,
    /// One of them, for messages.
    pub example: Option<String>,
    /// A `DT_NEEDED` libpython entry, if the binary names one.
    pub needed: Option<String>,
}

/// The libpython loaded into this process.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct HostPython {
    pub path: PathBuf,
    /// How it was found (for messages).
    pub found_by: String,
}

/// The environment variable naming the libpython to load.
pub const LIBPYTHON_VAR: &str = "VBI_LIBPYTHON";

/// How long `python3 -c 'import sysconfig…'` may take.
const PYTHON_TIMEOUT: Duration = Duration::from_secs(30);

fn is_python_symbol(name: &[u8]) -> bool {
    name.starts_with(b"Py") || name.starts_with(b"_Py")
}

/// Reads the ELF dynamic section and symbols of `binary`: `None` when it needs no libpython.
pub fn python_need(binary: &Path) -> Result<Option<PythonNeed>> {
    let bad = |e: object::Error| {
        Error::Fmi(format!(
            "cannot read the ELF binary {}: {e}",
            binary.display()
        ))
    };
    let data = std::fs::read(binary)
        .map_err(|e| Error::Fmi(format!("cannot read {}: {e}", binary.display())))?;
    let data = &data[..];
    let elf = FileHeader64::<Endianness>::parse(data).map_err(bad)?;
    let endian = elf.endian().map_err(bad)?;
    let sections = elf.sections(endian, data).map_err(bad)?;
    let mut need = PythonNeed {
        undefined: 0,
        example: None,
        needed: None,
    };
    let symbols = sections.symbols(endian, data, SHT_DYNSYM).map_err(bad)?;
    for sym in symbols.iter() {
        let name = sym.name(endian, symbols.strings()).map_err(bad)?;
        if sym.st_shndx(endian) == SHN_UNDEF && is_python_symbol(name) {
            need.undefined += 1;
            // A data symbol such as _Py_NoneStruct is the one the dynamic loader names first.
            let data_symbol = name.starts_with(b"_Py");
            if need
                .example
                .as_ref()
                .is_none_or(|e| data_symbol && !e.starts_with("_Py"))
            {
                need.example = Some(String::from_utf8_lossy(name).into_owned());
            }
        }
    }
    if let Some((dyns, link)) = sections.dynamic(endian, data).map_err(bad)? {
        let strings = sections.strings(endian, data, link).map_err(bad)?;
        for d in dyns {
            if d.tag(endian) == DT_NEEDED {
                let name = d.string(endian, strings).map_err(bad)?;
                if name.starts_with(b"libpython") {
                    need.needed = Some(String::from_utf8_lossy(name).into_owned());
                }
            }
        }
    }
    Ok((need.undefined > 0 || need.needed.is_some()).then_some(need))
}

/// The libpython of this process, loaded by the first FMU that needed one.
static LOADED: Mutex<Option<HostPython>> = Mutex::new(None);

/// Makes libpython available to `binary` (which has `need`): loads it (once per process) from
/// the first source that has one (see the module docs). `resources` is the FMU's unpacked
/// `resources/` folder.
pub fn provide(binary: &Path, resources: &Path, need: &PythonNeed) -> Result<HostPython> {
    let mut loaded = LOADED.lock().unwrap_or_else(|p| p.into_inner());
    if let Some(h) = loaded.as_ref() {
        return Ok(h.clone());
    }
    let what = describe(binary, need);
    let host = find(resources).map_err(|why| Error::Fmi(format!("{what}, and {why}")))?;
    load_global(&host.path).map_err(|e| {
        Error::Fmi(format!(
            "{what}; cannot load {} ({}): {e}",
            host.path.display(),
            host.found_by
        ))
    })?;
    eprintln!(
        "info: {what}: loaded {} ({}) with RTLD_GLOBAL before it",
        host.path.display(),
        host.found_by
    );
    *loaded = Some(host.clone());
    Ok(host)
}

/// "X.so needs the Python runtime from its host (…)".
fn describe(binary: &Path, need: &PythonNeed) -> String {
    let name = binary.file_name().unwrap_or_default().to_string_lossy();
    let mut why = Vec::new();
    if need.undefined > 0 {
        let example = need.example.as_deref().unwrap_or("Py…");
        why.push(format!(
            "{} undefined Python C API symbols such as {example}, as pythonfmu leaves them",
            need.undefined
        ));
    }
    if let Some(n) = &need.needed {
        why.push(format!("it links {n}"));
    }
    format!(
        "{name} needs the Python runtime from its host ({})",
        why.join("; ")
    )
}

/// The libpython to load, or why there is none (a clause: "no libpython was found: …").
fn find(resources: &Path) -> std::result::Result<HostPython, String> {
    if let Some(p) = std::env::var_os(LIBPYTHON_VAR) {
        let path = PathBuf::from(&p);
        if !path.is_file() {
            return Err(format!(
                "{LIBPYTHON_VAR}={} is not a file (set it to the path of libpython3.X.so)",
                path.display()
            ));
        }
        return Ok(HostPython {
            path,
            found_by: format!("from {LIBPYTHON_VAR}"),
        });
    }
    if let Some(path) = in_resources(resources) {
        return Ok(HostPython {
            path,
            found_by: "shipped in the FMU's resources/".into(),
        });
    }
    from_sysconfig().map_err(|why| {
        format!(
            "no libpython was found: {why}; set {LIBPYTHON_VAR} to the path of libpython3.X.so, \
             put a python3 with a shared libpython on PATH, or ship libpython3.X.so in the \
             FMU's resources/"
        )
    })
}

/// A `libpython3*.so*` in `resources/` or `resources/lib/` (the first by name).
fn in_resources(resources: &Path) -> Option<PathBuf> {
    let mut found: Vec<PathBuf> = [resources.to_path_buf(), resources.join("lib")]
        .iter()
        .filter_map(|d| std::fs::read_dir(d).ok())
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.file_name().unwrap_or_default().to_string_lossy();
            p.is_file() && name.starts_with("libpython3") && name.contains(".so")
        })
        .collect();
    found.sort();
    found.into_iter().next()
}

/// Asks `python3` (on PATH) where its shared libpython is.
fn from_sysconfig() -> std::result::Result<HostPython, String> {
    const SCRIPT: &str = "import sys, sysconfig, os\n\
        v = sysconfig.get_config_var\n\
        print(sys.executable)\n\
        print(v('Py_ENABLE_SHARED') or 0)\n\
        for n in (v('INSTSONAME'), v('LDLIBRARY')):\n\
        \x20   if n: print(os.path.join(v('LIBDIR') or '', n))\n";
    let out = run_with_timeout(Command::new("python3").args(["-c", SCRIPT]))?;
    let mut lines = out.lines();
    let exe = lines.next().unwrap_or("python3").to_string();
    if lines.next() != Some("1") {
        return Err(format!(
            "{exe} has no shared libpython (Python built without --enable-shared)"
        ));
    }
    let path = lines
        .map(PathBuf::from)
        .find(|p| p.is_file() && p.to_string_lossy().contains(".so"))
        .ok_or_else(|| format!("{exe} names no existing shared libpython"))?;
    Ok(HostPython {
        path,
        found_by: format!("the libpython of {exe}, from its sysconfig"),
    })
}

/// Runs `cmd` with its standard output captured; an error if it cannot start, fails, or takes
/// longer than [`PYTHON_TIMEOUT`].
fn run_with_timeout(cmd: &mut Command) -> std::result::Result<String, String> {
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .map_err(|e| format!("cannot run python3 ({e})"))?;
    let start = Instant::now();
    let status = loop {
        match child.try_wait() {
            Ok(Some(s)) => break s,
            Ok(None) if start.elapsed() < PYTHON_TIMEOUT => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Ok(None) => {
                let _ = child.kill();
                let _ = child.wait();
                return Err(format!(
                    "python3 did not answer within {} s",
                    PYTHON_TIMEOUT.as_secs()
                ));
            }
            Err(e) => return Err(format!("waiting for python3 failed ({e})")),
        }
    };
    let mut text = String::new();
    if let Some(mut o) = child.stdout.take() {
        use std::io::Read;
        o.read_to_string(&mut text)
            .map_err(|e| format!("cannot read python3's answer ({e})"))?;
    }
    if !status.success() {
        return Err(format!("python3 -c 'import sysconfig…' failed ({status})"));
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_binary_of_this_crate_needs_no_python() {
        // The test executable itself: an ELF with undefined libc symbols, none from Python.
        let exe = std::env::current_exe().unwrap();
        assert_eq!(python_need(&exe).unwrap(), None);
    }

    #[test]
    fn a_file_that_is_not_elf_is_a_clear_error() {
        let dir = std::env::temp_dir().join(format!("vbi-libpython-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("Model.so");
        std::fs::write(&f, b"not an ELF file at all").unwrap();
        let e = python_need(&f).unwrap_err().to_string();
        assert!(
            e.contains("cannot read the ELF binary") && e.contains("Model.so"),
            "{e}"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_message_names_the_symbols_and_the_library() {
        let need = PythonNeed {
            undefined: 43,
            example: Some("_Py_NoneStruct".into()),
            needed: Some("libpython3.11.so.1.0".into()),
        };
        let m = describe(Path::new("/x/binaries/linux64/Vehicle.so"), &need);
        assert!(
            m.starts_with("Vehicle.so needs the Python runtime from its host"),
            "{m}"
        );
        assert!(
            m.contains("43 undefined") && m.contains("_Py_NoneStruct"),
            "{m}"
        );
        assert!(m.contains("links libpython3.11.so.1.0"), "{m}");
    }

    #[test]
    fn libpython_shipped_in_resources_is_found() {
        let dir = std::env::temp_dir().join(format!("vbi-libpython-res-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("lib")).unwrap();
        assert_eq!(in_resources(&dir), None);
        std::fs::write(dir.join("model.py"), b"").unwrap();
        std::fs::write(dir.join("lib").join("libpython3.11.so.1.0"), b"").unwrap();
        assert_eq!(
            in_resources(&dir),
            Some(dir.join("lib").join("libpython3.11.so.1.0"))
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
