#!/usr/bin/env python3
"""External loading of the Bridge FMU in fmpy: a moving concentrated force as an input table.

Bridge.fmu alone is driven by fmpy with the time table of a force P = M g moving at 160 km/h
(inputs contact.F, contact.x, contact.vx); the undamped midspan deflection is compared with
Fryba's closed form while the force is on the span,

    w(L/2, t) = sum_n 2 P L^3 / (pi^4 E I n^4) [sin(n W t) - (a/n) sin(w_n t)] / (1 - a^2/n^2)
                * sin(n pi / 2),   W = pi v / L,  a = W / w_1.

Usage: python examples/fmpy_external_load.py [--fmu target/fmu/Bridge.fmu] [--modes 1 5]
                                             [--no-plot] [--csv OUT.csv]
Plots with matplotlib when it is installed (and --no-plot is not given); otherwise writes a CSV.
Build the FMUs first with `vbi fmu build --out target/fmu`.
"""

import argparse
import math
import os
import sys

import numpy as np
from fmpy import simulate_fmu

# The seed's case (docs/design.md §1, Table 1 of the paper).
L, E, I, m = 30.0, 205e9, 0.08143, 2971.0
P = 17000.0 * 9.81
V = 160.0 / 3.6


def fryba_midspan(t, n_modes, v=V):
    """Fryba's closed-form undamped midspan deflection (m) for 0 <= t <= L/v."""
    omega1 = (math.pi / L) ** 2 * math.sqrt(E * I / m)
    big_omega = math.pi * v / L
    alpha = big_omega / omega1
    w = np.zeros_like(t)
    for n in range(1, n_modes + 1):
        amp = 2 * P * L**3 / (math.pi**4 * E * I * n**4)
        q = amp * (np.sin(n * big_omega * t) - alpha / n * np.sin(n * n * omega1 * t)) / (1 - alpha**2 / n**2)
        w += q * math.sin(n * math.pi / 2)
    return w


def moving_force_table(t_end, v=V, force=P):
    """Input time table of the moving force: contact.F, contact.x, contact.vx (linear in t)."""
    t = np.array([0.0, t_end])
    sig = np.zeros(2, dtype=[("time", np.float64), ("contact.F", np.float64),
                             ("contact.x", np.float64), ("contact.vx", np.float64)])
    sig["time"] = t
    sig["contact.F"] = force
    sig["contact.x"] = v * t
    sig["contact.vx"] = v
    return sig


def run_bridge(fmu, n_modes, damping=0.0, t_end=L / V, step=0.002, set_input_derivatives=False):
    """Runs Bridge.fmu under the moving force; returns fmpy's result (time, midspan.w, ...)."""
    return simulate_fmu(
        fmu,
        start_time=0.0,
        stop_time=t_end,
        output_interval=step,
        start_values={"n_modes": n_modes, "c": damping},
        input=moving_force_table(max(t_end, L / V) + 1.0),
        output=["midspan.w", "contact.w", "contact.v", "midspan.a"],
        set_input_derivatives=set_input_derivatives,
    )


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_fmu = os.path.join(os.environ.get("VBI_FMU_DIR", "target/fmu"), "Bridge.fmu")
    ap.add_argument("--fmu", default=default_fmu)
    ap.add_argument("--modes", type=int, nargs="+", default=[1, 5])
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--csv", default=None, help="write t, FMU and closed-form deflections here")
    a = ap.parse_args(argv)
    if not os.path.isfile(a.fmu):
        sys.exit(f"error: {a.fmu} not found; build it with `vbi fmu build --out target/fmu`")

    static = P * L**3 / (48 * E * I)
    curves = {}
    for n in a.modes:
        r = run_bridge(a.fmu, n)
        exact = fryba_midspan(r["time"], n)
        err = np.max(np.abs(r["midspan.w"] - exact))
        peak = np.max(np.abs(exact))
        print(f"{n} mode(s): peak midspan deflection {peak * 1e3:.4f} mm "
              f"(static {static * 1e3:.4f} mm), max |FMU - Fryba| = {err:.3e} m "
              f"= {err / peak:.2e} of the peak")
        curves[n] = (r["time"], r["midspan.w"], exact)

    plotted = False
    if not a.no_plot:
        try:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt
            fig, ax = plt.subplots(figsize=(8, 4.5))
            for n, (t, w, exact) in curves.items():
                ax.plot(t, w * 1e3, label=f"Bridge.fmu in fmpy, {n} mode(s)")
                ax.plot(t, exact * 1e3, "k--", lw=0.8, label=f"Fryba, {n} mode(s)")
            ax.set_xlabel("t (s)")
            ax.set_ylabel("midspan deflection (mm, downward)")
            ax.set_title("Moving force P = Mg at 160 km/h over the seed's 30 m span (c = 0)")
            ax.legend()
            fig.tight_layout()
            fig.savefig("fmpy_external_load.png", dpi=120)
            print("wrote fmpy_external_load.png")
            plotted = True
        except ImportError:
            pass
    if a.csv or not plotted:
        path = a.csv or "fmpy_external_load.csv"
        n0 = a.modes[0]
        t = curves[n0][0]
        cols = [t] + [c for n in a.modes for c in curves[n][1:]]
        header = "t," + ",".join(f"w_fmu_{n},w_fryba_{n}" for n in a.modes)
        np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
