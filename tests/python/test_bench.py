"""`vbi bench` with the fmpy masters: the lean fmpy loop (examples/fmpy_lean_loop.py) is a plain
Jacobi hold whose result lies within the coupling error of `vbi cosim`, and the benchmark prints
the Rust master against both fmpy masters. No test here depends on timing.

Environment (set by scripts/test-all.sh): VBI_FMU_DIR (FMUs from `vbi fmu build`), VBI_BIN.
"""

import re
import subprocess
import sys

import numpy as np

import fmpy_lean_loop  # noqa: E402  (examples/ is on sys.path, see conftest.py)


def test_lean_loop_is_a_jacobi_hold_within_the_coupling_error(vbi_bin, fmu_dir, tmp_path):
    h, t_end = 1e-3, 1.0
    steps, _, w_end = fmpy_lean_loop.run(fmu_dir, h, 160.0, t_end)
    assert steps == 1000
    out = tmp_path / "vbi.csv"
    r = subprocess.run([str(vbi_bin), "cosim", "--fmu-dir", str(fmu_dir), "--no-compare",
                        "--no-restart", "--macro-step", str(h), "--t-end", str(t_end),
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    a = np.loadtxt(out, delimiter=",", skiprows=1)
    peak = np.abs(a[:, 1]).max()
    # Both are first-order hold schemes at H = 1 ms (errors ~ 5e-3 of the peak, README): they
    # agree to that order, not to round-off (the lean loop exchanges in one pass).
    assert abs(w_end - a[-1, 1]) < 1e-2 * peak, (w_end, a[-1, 1], peak)
    assert abs(w_end - a[-1, 1]) > 0.0


def test_bench_reports_both_fmpy_masters(vbi_bin, fmu_dir):
    r = subprocess.run([str(vbi_bin), "bench", "--python", sys.executable, "--fmu-dir",
                        str(fmu_dir), "--repeats", "1", "--t-end", "0.3"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    for label in ("fmpy, generic master", "fmpy, lean loop", "ratio fmpy generic / Rust",
                  "ratio fmpy lean loop / Rust"):
        m = re.search(re.escape(label) + r"\s*:\s*([0-9.]+)", r.stdout)
        assert m and float(m.group(1)) > 0, (label, r.stdout)


def test_lean_loop_refuses_bad_input(fmu_dir):
    for args in (["--macro-step", "0"], ["--repeats", "0"], ["--t-end", "nan"]):
        r = subprocess.run([sys.executable, fmpy_lean_loop.__file__, "--fmu-dir", str(fmu_dir),
                            *args], capture_output=True, text=True)
        assert r.returncode != 0 and r.stderr.strip().startswith("error:"), (args, r.stderr)
