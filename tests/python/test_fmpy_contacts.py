"""The Bridge with K contacts in fmpy: `vbi fmu build --contacts 4` writes Bridge4.fmu, which fmpy
validates and simulates under a four-axle train given as an input table (contact[k].F, .x, .vx);
the undamped midspan deflection is Fryba's closed form summed over the axles (achieved 1.9e-15
of the peak; the test asks for 1e-8).

Environment: VBI_BIN, the `vbi` binary (see conftest.py).
"""

import subprocess

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

import fmpy_external_load as ext

# Two bogies of two axles: distance behind the first axle (m) and load (N).
AXLES = [(0.0, 1.4e5), (2.5, 1.4e5), (11.0, 1.7e5), (13.5, 1.7e5)]


@pytest.fixture(scope="module")
def bridge4(vbi_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu4")
    subprocess.run([str(vbi_bin), "fmu", "build", "--contacts", "4", "--out", str(out)], check=True)
    return out / "Bridge4.fmu"


def test_bridge4_validates_and_has_structured_contact_arrays(bridge4):
    assert validate_fmu(str(bridge4)) == []
    md = read_model_description(str(bridge4))
    assert md.coSimulation.modelIdentifier == "Bridge"
    names = {v.name for v in md.modelVariables}
    for k in range(1, 5):
        for f in ["F", "x", "vx", "w", "v"]:
            assert f"contact[{k}].{f}" in names
    assert {"midspan.w", "midspan.v", "midspan.a", "zeta", "f1"} <= names
    assert "contact.F" not in names


def train_table(t_end):
    """Input table of the train: axle k at v t - d_k with its load (linear in t)."""
    fields = [("time", np.float64)]
    for k in range(1, len(AXLES) + 1):
        fields += [(f"contact[{k}].{f}", np.float64) for f in ("F", "x", "vx")]
    t = np.array([0.0, t_end])
    sig = np.zeros(2, dtype=fields)
    sig["time"] = t
    for k, (d, p) in enumerate(AXLES, start=1):
        sig[f"contact[{k}].F"] = p
        sig[f"contact[{k}].x"] = ext.V * t - d
        sig[f"contact[{k}].vx"] = ext.V
    return sig


def test_a_train_over_bridge4_is_frybas_closed_form_summed_over_the_axles(bridge4):
    t_end = ext.L / ext.V  # until the first axle leaves the span
    r = simulate_fmu(str(bridge4), start_time=0.0, stop_time=t_end, output_interval=0.002,
                     start_values={"n_modes": 5, "c": 0.0}, input=train_table(t_end + 1.0),
                     output=["midspan.w", "contact[1].w", "contact[4].w"])
    t = r["time"]
    exact = np.zeros_like(t)
    for d, p in AXLES:
        tau = t - d / ext.V
        exact += np.where(tau > 0, ext.fryba_midspan(np.maximum(tau, 0.0), 5) * p / ext.P, 0.0)
    peak = np.max(np.abs(exact))
    assert peak > 0.02
    err = np.max(np.abs(r["midspan.w"] - exact))
    print(f"Bridge4 in fmpy: error {err / peak:.2e} of the peak {peak:.4e} m")
    assert err <= 1e-8 * peak
    # The last axle enters at 13.5 / v: it sees no deflection before.
    assert np.all(r["contact[4].w"][t < 13.5 / ext.V - 0.002] == 0.0)
    assert np.all(r["contact[1].w"][1:-1] > 0.0)  # 0 at both supports
