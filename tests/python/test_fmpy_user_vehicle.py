"""A user's own vehicle on our 4-contact Bridge in fmpy (examples/fmpy_user_vehicle.py): a
four-axle vehicle written in Python, coupled with Bridge4.fmu by the script's Gauss-Seidel loop,
agrees with the monolithic `vbi simulate --vehicle railcar` (the same equations) and converges
with order 2 in the macro step. Measured (160 km/h, 1 mode, t_end 1.5 s): w_mid 7.3e-4 / 1.8e-4
of the peak at H = 0.5 / 0.25 ms (order 2.01), the wheel forces 1.3e-3 / 3.0e-4; no lift-off.

Environment: VBI_BIN, the `vbi` binary (see conftest.py).
"""

import subprocess

import numpy as np
import pytest

import fmpy_user_vehicle as uv

T_END = 1.5


@pytest.fixture(scope="module")
def fmus4(vbi_bin, tmp_path_factory):
    out = tmp_path_factory.mktemp("fmu4")
    subprocess.run([str(vbi_bin), "fmu", "build", "--contacts", "4", "--out", str(out)],
                   check=True, capture_output=True)
    return out


def monolithic(vbi_bin, tmp_path, h):
    out = tmp_path / f"railcar_{h}.csv"
    r = subprocess.run([str(vbi_bin), "simulate", "--vehicle", "railcar", "--t-end", str(T_END),
                        "--dt", str(h), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return np.genfromtxt(out, delimiter=",", names=True)


def errors(rows, ref):
    a = np.array(rows)
    assert a.shape[0] == ref.shape[0]
    assert np.allclose(a[:, 0], ref["t"], rtol=0, atol=1e-12)
    col = {c: i for i, c in enumerate(uv.COLUMNS)}

    def rel(c):
        return np.abs(a[:, col[c]] - ref[c]).max() / np.abs(ref[c]).max()

    return rel("w_mid"), max(rel(f"F{k}") for k in range(1, 5)), rel("z_c")


def test_the_user_vehicle_agrees_with_the_monolithic_railcar_with_order_two(vbi_bin, fmus4,
                                                                             tmp_path):
    bridge = fmus4 / "Bridge4.fmu"
    found = {}
    for h in (5e-4, 2.5e-4):
        rows, cols, car = uv.cosimulate(bridge, h, T_END)
        assert cols == uv.COLUMNS
        found[h] = errors(rows, monolithic(vbi_bin, tmp_path, h))
        assert car.lift_offs == 0
        print(f"H = {h}: w_mid {found[h][0]:.2e}, F {found[h][1]:.2e}, z_c {found[h][2]:.2e}")
    w1, f1, z1 = found[5e-4]
    w2, f2, z2 = found[2.5e-4]
    assert w1 < 1.5e-3 and f1 < 2e-3 and z1 < 3e-4
    order = np.log2(w1 / w2)
    assert 1.8 < order < 2.2, order
    assert 1.8 < np.log2(f1 / f2) < 2.2


def test_the_contract_at_entry_and_exit(fmus4):
    rows, _, car = uv.cosimulate(fmus4 / "Bridge4.fmu", 1e-3, T_END)
    a = np.array(rows)
    t, w1, f = a[:, 0], a[:, 8], a[:, 4:8]
    # Before the first wheelset enters, every wheelset presses with its static load P_k and the
    # rail is undeflected; F1 starts at the same value.
    assert car.static == pytest.approx(9.81 * (34500 / 4 + 3500 / 2 + 2200))
    assert np.all(f[0] == car.static)
    # On the span the rail under wheelset 1 deflects downward (w > 0); after it leaves it is 0.
    t_exit = 30.0 / car.speed
    assert np.all(w1[(t > 0.05) & (t < t_exit - 0.05)] > 0.0)
    assert np.all(w1[t > t_exit + 1e-6] == 0.0)


def test_a_car_at_rest_on_rigid_track_stays_in_static_equilibrium():
    car = uv.FourAxleCar()
    w = np.zeros(4)
    for _ in range(100):
        car.step(1e-3, w, w)
    assert np.abs(car.y).max() == 0.0
    assert np.all(car.forces(car.y, w) == car.static)


def test_bad_input_is_refused(fmus4):
    with pytest.raises(ValueError, match="L_t"):
        uv.FourAxleCar({"L_t": 9.0})
    with pytest.raises(ValueError, match="M_w"):
        uv.FourAxleCar({"M_w": -1.0})
    with pytest.raises(SystemExit, match="contact\\[1\\].F"):
        uv.cosimulate(fmus4 / "Bridge.fmu", 1e-3, 0.1)
    with pytest.raises(SystemExit, match="--macro-step"):
        uv.main(["--bridge", str(fmus4 / "Bridge4.fmu"), "--macro-step", "0"])
