#!/usr/bin/env python3
"""Bridge-Vehicle co-simulation written with fmpy's FMU2Slave over vbi's FMUs.

A plain co-simulation master in Python: Jacobi or Gauss-Seidel, input extrapolation of order
0, 1 or 2 (sent as fmi2SetRealInputDerivatives), macro step H. It follows the same steps as the
Rust master of `vbi cosim` (see crates/vbi-master/src/master/mod.rs), so both give the same numbers to round-off:

  * communication points: the uniform grid 0 .. t_end (t_end = time on the span + 2 s by
    default), plus a point 1e-9 s after the exit from the span, where the contact velocity jumps
    (the extrapolation history restarts there);
  * exchange at each point: in the order (vehicle, bridge), set a component's connected inputs
    from its sources' latest outputs and read its outputs; two passes (four at t = 0), so that
    the Vehicle's contact.F (direct feedthrough of contact.w, contact.v) is consistent;
  * Jacobi: every input gets the derivatives of the polynomial through its source's last p + 1
    exchanged values (fewer at the start), then both FMUs step;
  * Gauss-Seidel: the vehicle steps first (extrapolated inputs), the bridge then gets the
    polynomial through the vehicle's new outputs and the last p exchanged values (p = 0: holds
    the new value).

Usage:
    python examples/fmpy_cosim.py --fmu-dir target/fmu --algorithm gauss-seidel --macro-step 1e-3 \
        --extrapolation 1 --out cosim_fmpy.csv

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

# The seed's case (Table 1 of the paper), as vbi's default scenario.
SEED = {
    "L": 30.0, "E": 205.0e9, "I": 0.08143, "m": 2971.0, "c": 1744.0, "n_modes": 1,
    "M": 17000.0, "k": 2762.95e3, "c_v": 20.762e3, "g": 9.81, "speed_kmh": 160.0, "x0": 0.0,
}

COLUMNS = ["t", "w_mid", "u", "F", "w_contact", "x", "a_mid"]
RECORD = [("w_mid", "bridge", "midspan.w"), ("u", "vehicle", "u"), ("F", "vehicle", "contact.F"),
          ("w_contact", "bridge", "contact.w"), ("x", "vehicle", "contact.x"),
          ("a_mid", "bridge", "midspan.a")]
# (source component, output) -> (destination component, input), in vbi's order.
CONNECTIONS = [
    (("vehicle", "contact.F"), ("bridge", "contact.F")),
    (("vehicle", "contact.x"), ("bridge", "contact.x")),
    (("vehicle", "contact.vx"), ("bridge", "contact.vx")),
    (("bridge", "contact.w"), ("vehicle", "contact.w")),
    (("bridge", "contact.v"), ("vehicle", "contact.v")),
]
HIST = 3


class Component:
    """One FMU instance with its exchange buffers."""

    def __init__(self, path, name, params, t0, t_end):
        md = read_model_description(str(path), validate=False)
        self.name = name
        self.vars = {v.name: v for v in md.modelVariables}
        self.dir = extract(str(path))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=t0, stopTime=t_end)
        self.fmu.enterInitializationMode()
        for k, v in params.items():
            var = self.vars[k]
            if var.type == "Integer":
                self.fmu.setInteger([var.valueReference], [int(v)])
            else:
                self.fmu.setReal([var.valueReference], [float(v)])
        self.fmu.exitInitializationMode()
        self.out_vrs, self.out_vals = [], []
        self.in_vrs, self.in_vals, self.in_conn = [], [], []
        self.rec_vrs, self.rec_cols = [], []

    def vr(self, name):
        return self.vars[name].valueReference

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def grid_points(t_end, h):
    """vbi's output grid: n intervals of equal length, the last point exactly t_end."""
    n = max(1, math.ceil(t_end / h - 1e-9))
    dt = t_end / n
    return [0.0 + dt * i for i in range(n + 1)], dt


def communication_points(grid, restart_times):
    """Grid points plus a point just after each restart time; (t, grid row or None, restart)."""
    t_end = grid[-1]
    rs = sorted(t + 1e-9 * (1.0 + abs(t)) for t in restart_times)
    rs = [t for t in rs if 0.0 < t < t_end]
    pts, ri = [], 0
    for i, t in enumerate(grid):
        eps = 0.5e-9 * (1.0 + abs(t))
        while ri < len(rs) and rs[ri] < t - eps:
            pts.append((rs[ri], None, True))
            ri += 1
        restart = False
        while ri < len(rs) and rs[ri] <= t + eps:
            restart = True
            ri += 1
        pts.append((t, i, restart))
    return pts


def divided(y0, y1, t0, t1):
    return (y0 - y1) / (t0 - t1)


def cosimulate(fmu_dir, algorithm="jacobi", h=1e-3, p=0, sc=None, t_end=None, restart=True):
    """Runs the Bridge-Vehicle co-simulation; returns (rows, columns, seconds in the loop)."""
    sc = dict(SEED if sc is None else sc)
    fmu_dir = Path(fmu_dir)
    v = sc["speed_kmh"] / 3.6
    t_exit = (sc["L"] - sc["x0"]) / v if v > 0 else None
    if t_end is None:
        t_end = t_exit + 2.0 if t_exit is not None and t_exit > 0 else 20.0
    grid, _ = grid_points(t_end, h)
    restarts = []
    if restart and v > 0:
        restarts = [t for t in ((0.0 - sc["x0"]) / v, t_exit) if t > 0.0]
    points = communication_points(grid, restarts)

    bridge = Component(fmu_dir / "Bridge.fmu", "bridge",
                       {k: sc[k] for k in ("L", "E", "I", "m", "c", "n_modes")}, 0.0, t_end)
    vehicle = Component(fmu_dir / "Vehicle.fmu", "vehicle",
                        {"M": sc["M"], "k": sc["k"], "c": sc["c_v"], "v": v, "x0": sc["x0"],
                         "g": sc["g"]}, 0.0, t_end)
    comps = [bridge, vehicle]
    index = {"bridge": 0, "vehicle": 1}
    order = [1, 0]  # vehicle first
    pos = {c: i for i, c in enumerate(order)}
    gs = algorithm == "gauss-seidel"
    conns = []  # (src, src_slot, dst, interp)
    for (sn, sv), (dn, dv) in CONNECTIONS:
        s, d = index[sn], index[dn]
        src, dst = comps[s], comps[d]
        svr = src.vr(sv)
        if svr not in src.out_vrs:
            src.out_vrs.append(svr)
            src.out_vals.append(0.0)
        dst.in_vrs.append(dst.vr(dv))
        dst.in_vals.append(0.0)
        dst.in_conn.append(len(conns))
        conns.append((s, src.out_vrs.index(svr), d, gs and pos[s] < pos[d]))
    for col, (name, var) in enumerate((r[1], r[2]) for r in RECORD):
        c = comps[index[name]]
        c.rec_vrs.append(c.vr(var))
        c.rec_cols.append(col)

    hist_t = [0.0] * HIST
    hist_y = [[0.0] * HIST for _ in conns]
    hist_len = 0
    new_y = [0.0] * len(conns)
    rows = [None] * len(grid)

    def exchange(sweeps):
        for _ in range(sweeps):
            for ci in order:
                c = comps[ci]
                for slot, k in enumerate(c.in_conn):
                    s, ss, _, _ = conns[k]
                    c.in_vals[slot] = comps[s].out_vals[ss]
                if c.in_vrs:
                    c.fmu.setReal(c.in_vrs, c.in_vals)
                if c.out_vrs:
                    c.out_vals = list(c.fmu.getReal(c.out_vrs))

    def push_history(t, restart_here):
        nonlocal hist_len
        if restart_here:
            hist_len = 0
        hist_t[1:] = hist_t[:-1]
        hist_t[0] = t
        for k, (s, ss, _, _) in enumerate(conns):
            hist_y[k][1:] = hist_y[k][:-1]
            hist_y[k][0] = comps[s].out_vals[ss]
        hist_len = min(hist_len + 1, HIST)

    def record(row, t):
        vals = [0.0] * len(RECORD)
        for c in comps:
            if c.rec_vrs:
                for col, x in zip(c.rec_cols, c.fmu.getReal(c.rec_vrs)):
                    vals[col] = x
        rows[row] = [t] + vals

    def input_derivatives(k, interp, tn):
        y, t = hist_y[k], hist_t
        d = [0.0, 0.0]
        if interp:
            yn = new_y[k]
            pe = min(p, hist_len)
            if pe == 1:
                d[0] = divided(yn, y[0], tn, t[0])
            elif pe == 2:
                f0n = divided(yn, y[0], tn, t[0])
                f01 = divided(y[0], y[1], t[0], t[1])
                f0n1 = (f0n - f01) / (tn - t[1])
                d[0] = f0n + f0n1 * (t[0] - tn)
                d[1] = 2.0 * f0n1
        else:
            pe = min(p, max(hist_len - 1, 0))
            if pe == 1:
                d[0] = divided(y[0], y[1], t[0], t[1])
            elif pe == 2:
                f01 = divided(y[0], y[1], t[0], t[1])
                f12 = divided(y[1], y[2], t[1], t[2])
                f012 = (f01 - f12) / (t[0] - t[2])
                d[0] = f01 + f012 * (t[0] - t[1])
                d[1] = 2.0 * f012
        return d, pe

    def step_component(ci, t, tn, no_interp):
        c = comps[ci]
        dv, do, dx = [], [], []
        for slot, k in enumerate(c.in_conn):
            interp = conns[k][3] and not no_interp
            c.in_vals[slot] = new_y[k] if (interp and p == 0) else hist_y[k][0]
            if p > 0:
                d, pe = input_derivatives(k, interp, tn)
                for j in range(pe):
                    dv.append(c.in_vrs[slot])
                    do.append(j + 1)
                    dx.append(d[j])
        if c.in_vrs:
            c.fmu.setReal(c.in_vrs, c.in_vals)
        if dv:
            c.fmu.setRealInputDerivatives(dv, do, dx)
        c.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=tn - t)

    exchange(2 + len(comps))
    push_history(points[0][0], False)
    record(0, points[0][0])
    t0 = time.perf_counter()
    for i in range(len(points) - 1):
        t, tn = points[i][0], points[i + 1][0]
        ends_at_restart = points[i + 1][2]
        if gs:
            for ci in order:
                step_component(ci, t, tn, ends_at_restart)
                c = comps[ci]
                if c.out_vrs:
                    c.out_vals = list(c.fmu.getReal(c.out_vrs))
                for k, (s, ss, _, _) in enumerate(conns):
                    if s == ci:
                        new_y[k] = c.out_vals[ss]
        else:
            for ci in range(len(comps)):
                step_component(ci, t, tn, True)
        exchange(2)
        push_history(tn, ends_at_restart)
        if points[i + 1][1] is not None:
            record(points[i + 1][1], tn)
    seconds = time.perf_counter() - t0
    for c in comps:
        c.close()
    return rows, COLUMNS, seconds, len(points) - 1


def write_csv(rows, columns, path):
    with open(path, "w") as f:
        f.write(",".join(columns) + "\n")
        for r in rows:
            f.write(f"{r[0]:.9f}," + ",".join(f"{x:.17e}" for x in r[1:]) + "\n")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu-dir", default="target/fmu", help="folder with Bridge.fmu, Vehicle.fmu")
    ap.add_argument("--algorithm", choices=["jacobi", "gauss-seidel"], default="jacobi")
    ap.add_argument("--macro-step", type=float, default=1e-3)
    ap.add_argument("--extrapolation", type=int, choices=[0, 1, 2], default=0)
    ap.add_argument("--speed-kmh", type=float, default=SEED["speed_kmh"])
    ap.add_argument("--modes", type=int, default=SEED["n_modes"], help="bridge modes N")
    ap.add_argument("--t-end", type=float, default=None)
    ap.add_argument("--no-restart", action="store_true",
                    help="do not end a macro step at the exit of the span")
    ap.add_argument("--out", default=None, help="CSV file (t,w_mid,u,F,w_contact,x,a_mid)")
    ap.add_argument("--repeats", type=int, default=1, help="runs; the fastest is reported")
    a = ap.parse_args(argv)
    if not (a.macro_step > 0 and math.isfinite(a.macro_step)):
        sys.exit(f"error: --macro-step must be a finite step > 0, got {a.macro_step}")
    if not 1 <= a.repeats <= 10000:
        sys.exit(f"error: --repeats must be in 1..=10000, got {a.repeats}")
    if not 1 <= a.modes <= 1000:
        sys.exit(f"error: --modes must be in 1..=1000, got {a.modes}")
    sc = dict(SEED, speed_kmh=a.speed_kmh, n_modes=a.modes)
    runs = [cosimulate(a.fmu_dir, a.algorithm, a.macro_step, a.extrapolation, sc, a.t_end,
                       not a.no_restart) for _ in range(a.repeats)]
    rows, cols, secs, steps = min(runs, key=lambda r: r[2])
    peak = max(abs(r[1]) for r in rows)
    print(f"fmpy master: {a.algorithm}, H = {rows[1][0]:.6g} s, extrapolation {a.extrapolation}: "
          f"{steps} macro steps in {secs * 1e3:.1f} ms, best of {a.repeats} "
          f"({secs * 1e6 / steps:.3f} us per step); peak w_mid {peak * 1e3:.4f} mm")
    if a.out:
        write_csv(rows, cols, a.out)
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
