#!/usr/bin/env python3
"""Builds examples/bridge_vehicle.ssp: the checked-in SSP 1.0 system structure
(examples/bridge_vehicle.ssd, stored as SystemStructure.ssd) with resources/Bridge.fmu and
resources/Vehicle.fmu from the current build, and runs it with fmpy's simulate_ssp.

    vbi fmu build --out target/fmu
    python examples/make_ssp.py --fmu-dir target/fmu --out examples/bridge_vehicle.ssp --run

fmpy 0.3.32's simulate_ssp is a fixed-step Jacobi master with zero-order hold: connector values
start at 0 (no initial exchange), each FMU's outputs are read right after its own fmi2DoStep (so
the Vehicle's contact.F, which depends directly on contact.w and contact.v, is evaluated with the
inputs of the previous communication point), a result row stamped t holds the values at t + H,
and the SSD's ParameterBindings are not applied (only its parameter_set argument is).

The SSD also carries OMSimulator's own annotation of the system (a weakly coupled system with the
fixed-step master "oms-ma", H = 1 ms), which OMSimulator needs to accept the SSP; other tools
ignore it.
"""

import argparse
import zipfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SSD = HERE / "bridge_vehicle.ssd"


def build_ssp(fmu_dir, out):
    fmu_dir, out = Path(fmu_dir), Path(out)
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        z.write(SSD, "SystemStructure.ssd")
        for name in ("Bridge.fmu", "Vehicle.fmu"):
            z.write(fmu_dir / name, "resources/" + name)
    return out


def parameter_set_from_ssd(ssp):
    """The SSD's inline ParameterBindings as one fmpy parameter set (names `component.variable`),
    so that simulate_ssp applies them."""
    from fmpy.ssp.ssd import find_components, read_ssd

    class P:
        def __init__(self, name, value):
            self.name, self.value = name, value

    class S:
        parameters = []

    s = S()
    s.parameters = []
    for comp in find_components(read_ssd(str(ssp)).system):
        for b in comp.parameterBindings:
            for ps in b.parameterValues:
                for p in ps.parameters:
                    s.parameters.append(P(f"{comp.name}.{p.name}", p.value))
    return s


def simulate(ssp, stop_time, step_size):
    from fmpy.ssp.simulation import simulate_ssp

    return simulate_ssp(str(ssp), stop_time=stop_time, step_size=step_size,
                        parameter_set=parameter_set_from_ssd(ssp))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default="target/fmu")
    ap.add_argument("--out", default=str(HERE / "bridge_vehicle.ssp"))
    ap.add_argument("--run", action="store_true", help="simulate it with fmpy's simulate_ssp")
    ap.add_argument("--macro-step", type=float, default=1e-3)
    a = ap.parse_args()
    p = build_ssp(a.fmu_dir, a.out)
    print(f"wrote {p}")
    if a.run:
        r = simulate(p, 2.675, a.macro_step)
        w = r["bridge.midspan.w"]
        print(f"simulate_ssp: {len(r)} steps, peak midspan deflection {abs(w).max() * 1e3:.4f} mm")


if __name__ == "__main__":
    main()
