"""The Vehicle FMU with a wheel in fmpy: a track that falls away faster than the wheel can follow
(an fmpy input table, held over each step) lifts the wheel; fmpy records the contact force, the
wheel displacement and the Integer outputs lift_off_count and in_contact, and the FMU's log has
one line per loss and return of contact with its time.

Environment as in test_fmpy_fmus.py (VBI_FMU_DIR, VBI_BIN).
"""

import numpy as np
from fmpy import simulate_fmu

WHEEL = {"m_w": 2200.0, "k_h": 2.29e9}
WEIGHT = (17000.0 + 2200.0) * 9.81


def test_wheel_on_a_still_track_presses_with_its_weight(fmu_dir):
    r = simulate_fmu(str(fmu_dir / "Vehicle.fmu"), start_values=WHEEL, stop_time=1.0,
                     output=["contact.F", "z", "lift_off_count", "in_contact"])
    assert np.allclose(r["contact.F"], WEIGHT, rtol=1e-12)
    assert np.all(r["z"] == 0)
    assert np.all(r["lift_off_count"] == 0) and np.all(r["in_contact"] == 1)


def test_a_track_dropping_away_lifts_the_wheel_counted_and_logged(fmu_dir):
    # The track steps down by 1 mm between 0.100 s and 0.101 s (held values): far more than the
    # wheel's static compression (82 um), and faster than it can fall.
    sig = np.array([(0.0, 0.0, 0.0), (0.1, 0.0, 0.0), (0.101, 1e-3, 0.0), (0.5, 1e-3, 0.0)],
                   dtype=[("time", float), ("contact.w", float), ("contact.v", float)])
    lines = []

    def logger(_component, _instance, _status, category, message):
        lines.append((category.decode(), message.decode()))

    r = simulate_fmu(str(fmu_dir / "Vehicle.fmu"), start_values=WHEEL, input=sig, stop_time=0.5,
                     step_size=1e-3, output_interval=1e-3, debug_logging=True,
                     logger=logger, output=["contact.F", "z", "lift_off_count", "in_contact",
                                            "airborne_time"])
    lost = [m for c, m in lines if c == "logEvents" and m.startswith("wheel lost contact")]
    back = [m for c, m in lines if c == "logEvents" and m.startswith("wheel back in contact")]
    n = int(r["lift_off_count"][-1])
    assert n >= 1 and len(lost) == n, (n, lost)
    assert back, lines
    assert lost[0].startswith("wheel lost contact at t = 0.10"), lost[0]
    # While in the air the force is zero; the wheel then lands on the lower track.
    air = r["in_contact"] == 0
    assert np.any(air) and np.all(r["contact.F"][air] == 0.0)
    assert r["in_contact"][-1] == 1
    # It bounces on (the Hertz spring has no damping): 0.18 s in the air in total, measured.
    assert 0.0 < r["airborne_time"][-1] < 0.4
    assert abs(r["z"][-1] - 1e-3) < 2e-4
