"""A vehicle FMU made with pythonfmu (pinned in requirements.txt) couples with our Bridge in
`vbi cosim --vehicle-fmu`: its binary expects libpython from the host, which the importer finds
(VBI_LIBPYTHON, the FMU's resources/, the python3 on PATH) and loads with RTLD_GLOBAL first.

The model is examples/pythonfmu_vehicle.py, the sprung-mass Vehicle of docs/design.md §1 with the
Vehicle's ports; coupled like our own Vehicle.fmu (Jacobi, zero-order hold, H = 1 ms) it must
give the same time histories within 1 % (both hold the same inputs over a step; only the
pythonfmu model's RK4 error differs, ~1e-12).
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
VBI = os.environ.get("VBI_BIN", str(ROOT / "target" / "release" / "vbi"))
FMU_DIR = os.environ.get("VBI_FMU_DIR", str(ROOT / "target" / "fmu"))
SCRIPT = ROOT / "examples" / "pythonfmu_vehicle.py"


def build(dest, *project_files):
    subprocess.run(
        [sys.executable, "-m", "pythonfmu", "build", "-f", str(SCRIPT), "-d", str(dest), *project_files],
        check=True,
        capture_output=True,
        timeout=300,
    )
    return Path(dest) / "SprungMassVehicle.fmu"


@pytest.fixture(scope="module")
def python_vehicle(tmp_path_factory):
    return build(tmp_path_factory.mktemp("pythonfmu"))


def this_libpython():
    """The shared libpython of the interpreter running the tests (the one that built the FMU)."""
    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    assert path.is_file(), f"the test Python has no shared libpython at {path}"
    return path


def environment(**extra):
    """The test environment with the venv's python3 first on PATH (as an activated venv has it)."""
    env = {k: v for k, v in os.environ.items() if k != "VBI_LIBPYTHON"}
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env.update(extra)
    return env


def cosim(tmp_path, name, env, *args):
    out = tmp_path / f"{name}.csv"
    r = subprocess.run(
        [VBI, "cosim", "--fmu-dir", FMU_DIR, "--t-end", "1.5", "--out", str(out), *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    return r, out


def load(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def test_a_pythonfmu_vehicle_couples_within_one_percent_of_our_vehicle(python_vehicle, tmp_path):
    env = environment()
    r, py_csv = cosim(tmp_path, "python", env, "--vehicle-fmu", str(python_vehicle))
    assert r.returncode == 0, r.stderr
    info = [line for line in r.stderr.splitlines() if line.startswith("info:")]
    assert len(info) == 1, r.stderr
    assert "SprungMassVehicle.so needs the Python runtime from its host" in info[0]
    assert "libpython3" in info[0] and "RTLD_GLOBAL" in info[0], info[0]
    assert "against the monolithic solution" in r.stdout, r.stdout
    ours, own_csv = cosim(tmp_path, "own", env)
    assert ours.returncode == 0, ours.stderr
    a, b = load(py_csv), load(own_csv)
    assert len(a) == len(b) == 1501
    for col in ("w_mid", "u", "F", "w_contact", "x", "a_mid"):
        err = np.max(np.abs(a[col] - b[col])) / np.max(np.abs(b[col]))
        assert err < 0.01, f"{col}: {err:.3e} of the peak"
        assert err < 1e-8, f"{col}: {err:.3e}: the same held inputs should leave only RK4's error"


def test_vbi_libpython_is_used_when_set(python_vehicle, tmp_path):
    lib = this_libpython()
    r, _ = cosim(tmp_path, "env", environment(VBI_LIBPYTHON=str(lib)), "--vehicle-fmu", str(python_vehicle), "--no-compare")
    assert r.returncode == 0, r.stderr
    assert f"loaded {lib} (from VBI_LIBPYTHON)" in r.stderr, r.stderr


def test_a_wrong_vbi_libpython_is_a_one_line_error(python_vehicle, tmp_path):
    for bad in (tmp_path / "missing.so", SCRIPT):
        r, _ = cosim(tmp_path, "bad", environment(VBI_LIBPYTHON=str(bad)), "--vehicle-fmu", str(python_vehicle))
        assert r.returncode != 0
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
        assert "needs the Python runtime" in lines[0] and "VBI_LIBPYTHON" in lines[0], lines[0]


def test_no_python_anywhere_is_a_one_line_error_saying_what_to_do(python_vehicle, tmp_path):
    r, _ = cosim(tmp_path, "none", environment(PATH=str(tmp_path)), "--vehicle-fmu", str(python_vehicle))
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "no libpython was found" in lines[0], r.stderr
    assert "VBI_LIBPYTHON" in lines[0] and "resources/" in lines[0], lines[0]


def test_libpython_shipped_in_the_fmus_resources_is_found(tmp_path):
    # No python3 on PATH and no VBI_LIBPYTHON: the copy in resources/ is the only one.
    shutil.copy(this_libpython(), tmp_path / this_libpython().name)
    fmu = build(tmp_path / "fmu", str(tmp_path / this_libpython().name))
    r, _ = cosim(tmp_path, "res", environment(PATH=str(tmp_path)), "--vehicle-fmu", str(fmu), "--no-compare")
    assert r.returncode == 0, r.stderr
    assert "shipped in the FMU's resources/" in r.stderr, r.stderr
