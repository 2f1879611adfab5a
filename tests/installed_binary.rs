//! A `vbi` binary copied out of the build tree (as `cargo install` puts it) never runs cargo: alone
//! it ends within seconds with a one-line error saying how to get the FMU library; with
//! `libvbi_fmu.so` beside it, or named by `VBI_FMU_LIB`, it works. PATH holds only a fake
//! `cargo` that leaves a mark if anything starts it.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// Held while a test writes an executable and while it starts one: a child forked by another
/// test thread between the write and its own exec would hold the file open for writing, and
/// executing it would fail with ETXTBSY ("Text file busy").
static EXEC_LOCK: Mutex<()> = Mutex::new(());

fn exec_lock() -> MutexGuard<'static, ()> {
    EXEC_LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// The FMU library of this build: next to the `vbi` binary or in its `deps/`, the newest.
fn fmu_library() -> PathBuf {
    let exe = Path::new(env!("CARGO_BIN_EXE_vbi"));
    let dir = exe.parent().unwrap();
    [dir.join("libvbi_fmu.so"), dir.join("deps/libvbi_fmu.so")]
        .into_iter()
        .filter(|p| p.is_file())
        .max_by_key(|p| std::fs::metadata(p).and_then(|m| m.modified()).ok())
        .expect("libvbi_fmu.so not built (cargo build --release -p vbi-fmu)")
}

/// An empty folder with a copy of `vbi` in `app/` (and of the FMU library when `with_library`),
/// and a `bin/` holding a fake `cargo` that writes `cargo-was-run` when started. `vbi` also looks
/// for the library in its folder's parent: `app/` keeps that parent our own folder, so a stray
/// `libvbi_fmu.so` in the system's temporary folder cannot change the outcome.
struct Install {
    dir: tempfile::TempDir,
}

impl Install {
    fn new(with_library: bool) -> Self {
        let _guard = exec_lock();
        let dir = tempfile::tempdir().unwrap();
        let app = dir.path().join("app");
        std::fs::create_dir(&app).unwrap();
        std::fs::copy(env!("CARGO_BIN_EXE_vbi"), app.join("vbi")).unwrap();
        if with_library {
            std::fs::copy(fmu_library(), app.join("libvbi_fmu.so")).unwrap();
        }
        let bin = dir.path().join("bin");
        std::fs::create_dir(&bin).unwrap();
        let mark = dir.path().join("cargo-was-run");
        let script = format!("#!/bin/sh\necho \"$@\" > '{}'\nexit 1\n", mark.display());
        let cargo = bin.join("cargo");
        std::fs::write(&cargo, script).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&cargo, std::fs::Permissions::from_mode(0o755)).unwrap();
        Install { dir }
    }

    /// Runs the copied `vbi` in the folder with PATH = bin/ only; kills it after `limit` (a guard
    /// against a hang on cargo's lock, not a speed check).
    fn run(&self, args: &[&str], env: &[(&str, &Path)]) -> Output {
        let mut cmd = Command::new(self.dir.path().join("app").join("vbi"));
        cmd.args(args)
            .current_dir(self.dir.path())
            .env_clear()
            .env("PATH", self.dir.path().join("bin"))
            .env("HOME", self.dir.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (k, v) in env {
            cmd.env(k, v);
        }
        let mut child = {
            let _guard = exec_lock();
            cmd.spawn().unwrap()
        };
        let (start, limit) = (Instant::now(), Duration::from_secs(120));
        while child.try_wait().unwrap().is_none() {
            if start.elapsed() > limit {
                let _ = child.kill();
                panic!("vbi {args:?} still running after {limit:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let out = child.wait_with_output().unwrap();
        let mark = self.dir.path().join("cargo-was-run");
        assert!(
            !mark.exists(),
            "vbi {args:?} ran cargo: {:?}",
            std::fs::read_to_string(&mark)
        );
        out
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn alone_it_says_how_to_get_the_fmu_library() {
    let inst = Install::new(false);
    let out_dir = inst.path("fmus");
    let demo_dir = inst.path("demo");
    for args in [
        vec!["fmu", "build", "--out", out_dir.to_str().unwrap()],
        vec!["cosim", "--t-end", "0.1"],
        vec!["demo", "--out-dir", demo_dir.to_str().unwrap()],
    ] {
        let o = inst.run(&args, &[]);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert_eq!(e.lines().count(), 1, "{args:?}: {e}");
        assert!(
            e.contains("libvbi_fmu.so") && e.contains("VBI_FMU_LIB") && e.contains("cargo build"),
            "{args:?}: {e}"
        );
    }
    // The monolithic solvers need no FMU library.
    let o = inst.run(&["simulate", "--t-end", "0.1"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let missing = inst.path("nowhere/libvbi_fmu.so");
    let o = inst.run(&["cosim", "--t-end", "0.1"], &[("VBI_FMU_LIB", &missing)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("VBI_FMU_LIB") && e.lines().count() == 1, "{e}");
}

#[test]
fn with_the_library_beside_it_or_named_it_works() {
    let inst = Install::new(true);
    let fmus = inst.path("fmus");
    let o = inst.run(&["fmu", "build", "--out", fmus.to_str().unwrap()], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["Bridge.fmu", "Vehicle.fmu", "MovingForce.fmu"] {
        assert!(fmus.join(f).is_file(), "{f} missing");
    }
    let o = inst.run(&["cosim", "--t-end", "0.2"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("max |w_mid error|"));

    let alone = Install::new(false);
    let lib = inst.path("app/libvbi_fmu.so");
    let o = alone.run(&["cosim", "--t-end", "0.2"], &[("VBI_FMU_LIB", &lib)]);
    assert!(o.status.success(), "{}", stderr(&o));
}
