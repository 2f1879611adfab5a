#!/usr/bin/env python3
"""The leanest Bridge-Vehicle co-simulation loop in fmpy: a timing baseline for `vbi bench`.

Jacobi with zero-order hold and nothing else: per macro step two fmi2DoStep, two fmi2GetReal and
two fmi2SetReal (Vehicle contact.F/x/vx -> Bridge, Bridge contact.w/v -> Vehicle), no history, no
extrapolation, no restart point, no recording. It is the least any Python master built on fmpy's
FMU2Slave does per step, so `vbi bench` reports the Rust master against it as well as against
examples/fmpy_cosim.py (the same scheme as the Rust master, in Python). Its numbers are those of
a plain Jacobi hold with one exchange pass (the Vehicle's contact.F reaches the Bridge before the
Vehicle has seen the new contact.w), not those of `vbi cosim`.

Usage:
    python examples/fmpy_lean_loop.py --fmu-dir target/fmu --macro-step 1e-3

Build the FMUs first with `vbi fmu build --out target/fmu`.
"""

import argparse
import math
import shutil
import sys
import time
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

# The seed's case (Table 1 of the paper), as vbi's default scenario (docs/design.md §1).
BRIDGE = {"L": 30.0, "E": 205.0e9, "I": 0.08143, "m": 2971.0, "c": 1744.0, "n_modes": 1}
VEHICLE = {"M": 17000.0, "k": 2762.95e3, "c": 20.762e3, "x0": 0.0, "g": 9.81}


def open_fmu(path, name, params, t_end):
    """Instantiates and initialises one FMU; returns (slave, name -> value reference, folder)."""
    md = read_model_description(str(path), validate=False)
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    types = {v.name: v.type for v in md.modelVariables}
    folder = extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0, stopTime=t_end)
    fmu.enterInitializationMode()
    for k, v in params.items():
        if types[k] == "Integer":
            fmu.setInteger([vrs[k]], [int(v)])
        else:
            fmu.setReal([vrs[k]], [float(v)])
    fmu.exitInitializationMode()
    return fmu, vrs, folder


def run(fmu_dir, h, speed_kmh, t_end=None, modes=1):
    """Runs the loop; returns (macro steps, seconds in the loop, final midspan deflection)."""
    v = speed_kmh / 3.6
    if t_end is None:
        t_end = BRIDGE["L"] / v + 2.0 if v > 0 else 20.0
    n = max(1, math.ceil(t_end / h - 1e-9))
    dt = t_end / n
    fmu_dir = Path(fmu_dir)
    bridge, bv, bdir = open_fmu(fmu_dir / "Bridge.fmu", "bridge", dict(BRIDGE, n_modes=modes),
                                t_end)
    vehicle, vv, vdir = open_fmu(fmu_dir / "Vehicle.fmu", "vehicle", dict(VEHICLE, v=v), t_end)
    v_out = [vv["contact.F"], vv["contact.x"], vv["contact.vx"]]
    b_in = [bv["contact.F"], bv["contact.x"], bv["contact.vx"]]
    b_out = [bv["contact.w"], bv["contact.v"]]
    v_in = [vv["contact.w"], vv["contact.v"]]
    for _ in range(2):  # consistent start values (the Vehicle's contact.F feeds through)
        bridge.setReal(b_in, vehicle.getReal(v_out))
        vehicle.setReal(v_in, bridge.getReal(b_out))
    t0 = time.perf_counter()
    for i in range(n):
        t = i * dt
        vehicle.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        bridge.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        bridge.setReal(b_in, vehicle.getReal(v_out))
        vehicle.setReal(v_in, bridge.getReal(b_out))
    seconds = time.perf_counter() - t0
    w_mid = bridge.getReal([bv["midspan.w"]])[0]
    for fmu, folder in ((bridge, bdir), (vehicle, vdir)):
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(folder, ignore_errors=True)
    return n, seconds, w_mid


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default="target/fmu", help="folder with Bridge.fmu, Vehicle.fmu")
    ap.add_argument("--macro-step", type=float, default=1e-3)
    ap.add_argument("--speed-kmh", type=float, default=160.0)
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--modes", type=int, default=1, help="bridge modes N")
    ap.add_argument("--repeats", type=int, default=1, help="runs; the fastest is reported")
    a = ap.parse_args(argv)
    if not (math.isfinite(a.macro_step) and a.macro_step > 0):
        sys.exit(f"error: --macro-step must be a finite step > 0, got {a.macro_step}")
    if not (math.isfinite(a.speed_kmh) and a.speed_kmh >= 0):
        sys.exit(f"error: --speed-kmh must be a finite speed >= 0, got {a.speed_kmh}")
    if a.t_end is not None and not (math.isfinite(a.t_end) and a.t_end > 0):
        sys.exit(f"error: --t-end must be a finite time > 0, got {a.t_end}")
    if not 1 <= a.repeats <= 10000:
        sys.exit(f"error: --repeats must be in 1..=10000, got {a.repeats}")
    if not 1 <= a.modes <= 1000:
        sys.exit(f"error: --modes must be in 1..=1000, got {a.modes}")
    runs = [run(a.fmu_dir, a.macro_step, a.speed_kmh, a.t_end, a.modes)
            for _ in range(a.repeats)]
    steps, secs, w_mid = min(runs, key=lambda r: r[1])
    print(f"lean fmpy loop: Jacobi hold, {steps} macro steps in {secs * 1e3:.1f} ms, best of "
          f"{a.repeats} ({secs * 1e6 / steps:.3f} us per step); final w_mid {w_mid * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
