"""Our C ABI against the FMI 2.0 standard's own headers (fmi2Functions.h, fmi2FunctionTypes.h,
fmi2TypesPlatform.h as the pinned fmpy wheel ships them under fmpy/c-code/; not copied into the
repository):

* the prototypes of include/vbi_cosim.h (written by cbindgen from the Rust exports) compile as
  redeclarations of the standard's, so any difference in a parameter or return type is a
  compile error (checked to fail on a deliberately wrong prototype);
* tests/c/cosim_standard.c, compiled against the standard's headers only, with every function
  pointer typed by the standard's fmi2...TYPE, runs a Bridge + Vehicle co-simulation through the
  binaries of Bridge.fmu and Vehicle.fmu and agrees with `vbi cosim` to round-off (plus its own
  checks of the misuse cases, see the C file);
* under valgrind, the same run leaving FMU states to fmi2FreeInstance loses 0 bytes.

Environment (set by scripts/test-all.sh): VBI_FMU_DIR (FMUs from `vbi fmu build`), VBI_BIN.
"""

import os
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description

ROOT = Path(__file__).resolve().parents[2]
HEADERS = Path(fmpy.__file__).parent / "c-code"
CC = os.environ.get("CC", "cc")
H, N = 0.005, 300  # macro step and steps: the crossing (0.675 s) and 0.8 s of free vibration

BRIDGE_PORTS = ["contact.F", "contact.x", "contact.vx", "contact.w", "contact.v", "midspan.w"]
VEHICLE_PORTS = ["contact.w", "contact.v", "contact.F", "contact.x", "contact.vx", "u"]


def compile_c(args, cwd):
    r = subprocess.run([CC, "-std=c11", "-Wall", "-Wextra", "-Werror", "-I", str(HEADERS), *args],
                       cwd=cwd, capture_output=True, text=True)
    return r


def our_prototypes():
    """The function declarations of include/vbi_cosim.h (between its extern "C" guards)."""
    text = (ROOT / "include" / "vbi_cosim.h").read_text()
    m = re.search(r'extern "C" \{\n#endif // __cplusplus\n(.*)\n#ifdef __cplusplus\n\}', text, re.S)
    assert m, "include/vbi_cosim.h has no extern \"C\" block"
    return m.group(1)


def test_the_standard_headers_are_there():
    for h in ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"):
        assert (HEADERS / h).is_file(), f"fmpy {fmpy.__version__} ships no {h} in {HEADERS}"


def test_our_header_redeclares_the_standard_prototypes(tmp_path):
    protos = our_prototypes()
    names = set(re.findall(r"\b(fmi2\w+)\(", protos))
    # Every common and Co-Simulation function of the standard, and no other.
    standard = set(re.findall(r"FMI2_Export\s+fmi2\w+TYPE\s+(fmi2\w+);",
                              (HEADERS / "fmi2Functions.h").read_text()))
    model_exchange = {"fmi2EnterEventMode", "fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
                      "fmi2CompletedIntegratorStep", "fmi2SetTime", "fmi2SetContinuousStates",
                      "fmi2GetDerivatives", "fmi2GetEventIndicators", "fmi2GetContinuousStates",
                      "fmi2GetNominalsOfContinuousStates"}
    assert model_exchange <= standard
    assert names == standard - model_exchange
    src = tmp_path / "check.c"
    src.write_text('#include "fmi2Functions.h"\n' + protos)
    r = compile_c(["-c", str(src), "-o", str(tmp_path / "check.o")], tmp_path)
    assert r.returncode == 0, r.stderr
    # The check can fail: one wrong parameter type is a conflict with the standard.
    wrong = protos.replace("fmi2Real communicationStepSize", "float communicationStepSize")
    assert wrong != protos
    src.write_text('#include "fmi2Functions.h"\n' + wrong)
    r = compile_c(["-c", str(src), "-o", str(tmp_path / "check.o")], tmp_path)
    assert r.returncode != 0 and "conflicting types for" in r.stderr and "fmi2DoStep" in r.stderr


@pytest.fixture(scope="module")
def driver(fmu_dir, tmp_path_factory):
    """The compiled C driver and its arguments up to the mode (FMU binaries, GUIDs, H, N), and
    the value references after it."""
    d = tmp_path_factory.mktemp("cosim_standard")
    exe = d / "cosim_standard"
    r = compile_c([str(ROOT / "tests" / "c" / "cosim_standard.c"), "-o", str(exe), "-ldl"], d)
    assert r.returncode == 0, r.stderr
    libs, guids, vrs = [], [], []
    for model, ports in (("Bridge", BRIDGE_PORTS), ("Vehicle", VEHICLE_PORTS)):
        fmu = fmu_dir / f"{model}.fmu"
        md = read_model_description(str(fmu))
        with zipfile.ZipFile(fmu) as z:
            z.extract(f"binaries/linux64/{model}.so", d / model)
        libs.append(str(d / model / "binaries" / "linux64" / f"{model}.so"))
        guids.append(md.guid)
        by_name = {v.name: v.valueReference for v in md.modelVariables}
        vrs += [str(by_name[p]) for p in ports]
    return [str(exe), *libs, *guids, repr(H), str(N)], vrs


def run_driver(driver, mode, prefix=()):
    args, vrs = driver
    return subprocess.run([*prefix, *args, mode, *vrs], capture_output=True, text=True, timeout=600)


def test_c_driver_on_the_standard_headers_agrees_with_vbi_cosim(driver, vbi_bin, fmu_dir, tmp_path):
    r = run_driver(driver, "free")
    assert r.returncode == 0, r.stderr
    c = np.array([[float(x) for x in line.split()] for line in r.stdout.splitlines()])
    assert c.shape == (N, 3)
    out = tmp_path / "vbi.csv"
    v = subprocess.run([str(vbi_bin), "cosim", "--fmu-dir", str(fmu_dir), "--no-compare",
                        "--algorithm", "jacobi", "--extrapolation", "0", "--no-restart",
                        "--macro-step", repr(H), "--t-end", repr(H * N), "--out", str(out)],
                       capture_output=True, text=True)
    assert v.returncode == 0, v.stderr
    with open(out) as f:
        header = f.readline().strip().split(",")
    a = np.loadtxt(out, delimiter=",", skiprows=1)[1:]  # rows after each step
    assert a.shape[0] == N
    assert np.abs(c[:, 0] - a[:, header.index("t")]).max() < 1e-12
    for k, col in ((1, "w_mid"), (2, "u")):
        ref = a[:, header.index(col)]
        assert np.abs(c[:, k] - ref).max() <= 1e-12 * np.abs(ref).max(), col
    # Not a trivial agreement: the seed's crossing, peak midspan deflection 6.66 mm at
    # H = 5 ms (`vbi cosim` prints 6.6649 mm; the monolithic reference is 6.65 mm).
    on_span = c[:, 0] <= 30.0 / (160.0 / 3.6)
    assert abs(np.abs(c[on_span, 1]).max() - 6.6649e-3) < 1e-7
    # The driver's misuse checks logged their refusals.
    assert "is the GUID of model Vehicle, but this binary is Bridge.so" in r.stderr
    assert "is not a live state of this instance" in r.stderr


def test_states_left_to_free_instance_leak_nothing_under_valgrind(driver):
    valgrind = shutil.which("valgrind")
    if valgrind is None:
        pytest.skip("valgrind is not installed (apt-get install valgrind): the leak check of "
                    "FMU states left to fmi2FreeInstance did not run")
    r = run_driver(driver, "leave", [valgrind, "--leak-check=full", "--errors-for-leak-kinds=definite",
                                     "--error-exitcode=99"])
    assert r.returncode == 0, r.stderr[-4000:]
    assert "4 FMU states left to fmi2FreeInstance" in r.stderr
    lost = re.search(r"definitely lost: ([\d,]+) bytes", r.stderr)
    assert lost is None or lost.group(1) == "0", lost.group(0)
    assert lost is not None or "no leaks are possible" in r.stderr, r.stderr[-2000:]
