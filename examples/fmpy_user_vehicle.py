#!/usr/bin/env python3
"""Couple your own vehicle with vbi's 4-contact Bridge FMU in fmpy.

The vehicle here is user code: a four-axle rail vehicle written in Python with numpy and stepped
by this script (no FMU of ours on the vehicle side). Its equations are those of the RailCar of
docs/design.md §1 (body bounce/pitch, two bogies, four wheelsets, unilateral wheel-rail contact)
only so that the result can be checked against `vbi simulate --vehicle railcar`; replace
`FourAxleCar` with your model and keep the loop.

What the Bridge expects (Bridge4.fmu from `vbi fmu build --contacts 4 --out DIR`), per contact
k = 1..4, SI units, displacements and forces positive DOWNWARD:

  inputs   contact[k].F   force of wheelset k on the rail (N; the static wheel load included)
           contact[k].x   its position along the track (m; on the span for 0 <= x <= L)
           contact[k].vx  its speed along the track (m/s; the Bridge moves x by vx within a step)
  outputs  contact[k].w   rail deflection under wheelset k (m; exactly 0 off the span)
           contact[k].v   its total time derivative, convective term included (m/s)

Off the span a contact loads nothing and sees w = v = 0; so a vehicle may start before the span
(x < 0) and run past it (x > L). Where a wheelset enters or leaves the span, v jumps (the slope of
the deflected beam times vx), so the macro steps end exactly there (`communication_points`).

The coupling (Gauss-Seidel, vehicle first): at t_n read w_k, v_k from the Bridge; step the
vehicle to t_n + H over the rail w_k + v_k (t - t_n); give the Bridge the forces at t_n with their
slope to the vehicle's forces at t_n + H (fmi2SetRealInputDerivatives, the Bridge interpolates
inputs); step the Bridge. The wheel-rail contact is stiff (162 Hz with the defaults): the vehicle
sub-steps at <= 0.1 ms internally, and H of 0.25-1 ms keeps the coupling error below 0.2 %.

Usage:
    vbi fmu build --contacts 4 --out target/fmu
    python examples/fmpy_user_vehicle.py --bridge target/fmu/Bridge4.fmu --macro-step 5e-4 \\
        --out user_vehicle.csv
"""

import argparse
import math
import shutil
import sys

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

# docs/design.md §1, the RailCar defaults (a passenger coach; per bogie / per wheelset values).
COACH = {"M_c": 34500.0, "J_c": 1.5604e6, "M_b": 3500.0, "J_b": 1722.0, "M_w": 2200.0,
         "k1": 2.346e6, "c1": 3.92e4, "k2": 1.22e6, "c2": 1.96e4, "L_c": 8.75, "L_t": 1.25,
         "k_h": 2.29e9}
G = 9.81
COLUMNS = ["t", "w_mid", "z_c", "theta_c", "F1", "F2", "F3", "F4", "w1", "lifted"]


class FourAxleCar:
    """A 10-DOF four-axle vehicle, y = [z_c, th_c, z_b1, th_b1, z_b2, th_b2, z_w1..z_w4] and their
    rates, downward from the static equilibrium on rigid track; wheelset 1 leads at x0 + v t."""

    def __init__(self, p=None, speed=160.0 / 3.6, x0=0.0, g=G):
        self.p = dict(COACH, **(p or {}))
        q = self.p
        for k, val in q.items():
            if not (math.isfinite(val) and val > 0.0):
                raise ValueError(f"{k} must be finite and > 0, got {val}")
        if q["L_t"] >= q["L_c"]:
            raise ValueError(f"L_t = {q['L_t']} must be shorter than L_c = {q['L_c']}")
        self.speed, self.x0 = speed, x0
        lc, lt = q["L_c"], q["L_t"]
        self.s = np.array([lc, -lc])  # bogie centres ahead of the body centre
        self.r = np.array([lt, -lt, lt, -lt])  # wheelsets ahead of their bogie centre
        self.offsets = np.array([0.0, 2 * lt, 2 * lc, 2 * lc + 2 * lt])  # behind wheelset 1
        self.static = g * (q["M_c"] / 4 + q["M_b"] / 2 + q["M_w"])  # P_k, the static wheel load
        self.y = np.zeros(20)
        self.lift_offs = 0

    def positions(self, t):
        return self.x0 + self.speed * t - self.offsets

    def forces(self, y, w):
        """Contact forces F_k = max(0, P_k + k_h (z_wk - w_k)) on the rail."""
        return np.maximum(0.0, self.static + self.p["k_h"] * (y[6:10] - w))

    def rates(self, y, w):
        q, d, v = self.p, y[:10], y[10:]
        zc, thc, zb, thb, zw = d[0], d[1], d[[2, 4]], d[[3, 5]], d[6:10]
        vzc, vthc, vzb, vthb, vzw = v[0], v[1], v[[2, 4]], v[[3, 5]], v[6:10]
        sec = q["k2"] * (zc + self.s * thc - zb) + q["c2"] * (vzc + self.s * vthc - vzb)
        bog = np.repeat([0, 1], 2)
        pri = (q["k1"] * (zb[bog] + self.r * thb[bog] - zw)
               + q["c1"] * (vzb[bog] + self.r * vthb[bog] - vzw))
        acc = np.empty(10)
        acc[0] = -sec.sum() / q["M_c"]
        acc[1] = -(self.s * sec).sum() / q["J_c"]
        acc[[2, 4]] = (sec - pri.reshape(2, 2).sum(axis=1)) / q["M_b"]
        acc[[3, 5]] = -(self.r * pri).reshape(2, 2).sum(axis=1) / q["J_b"]
        acc[6:10] = (pri + self.static - self.forces(y, w)) / q["M_w"]
        return np.concatenate([v, acc])

    def step(self, h, w, v, max_sub=1e-4):
        """Advances h seconds over the rail w + v t (RK4, sub-steps <= max_sub)."""
        n = max(1, math.ceil(h / max_sub - 1e-9))
        dt = h / n
        y = self.y
        for i in range(n):
            t = i * dt
            pressing = self.forces(y, w + v * t) > 0.0
            k1 = self.rates(y, w + v * t)
            k2 = self.rates(y + 0.5 * dt * k1, w + v * (t + 0.5 * dt))
            k3 = self.rates(y + 0.5 * dt * k2, w + v * (t + 0.5 * dt))
            k4 = self.rates(y + dt * k3, w + v * (t + dt))
            y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            self.lift_offs += int(np.sum(pressing & (self.forces(y, w + v * (t + dt)) == 0.0)))
        self.y = y


def communication_points(t_end, h, events):
    """The uniform grid 0..t_end with step ~h, plus the event times (span entry/exit of each
    wheelset) strictly inside, even a nanosecond from a grid point; returns (times,
    is_grid_point)."""
    n = max(1, math.ceil(t_end / h - 1e-9))
    grid = [t_end * i / n for i in range(n + 1)]
    extra = {t for t in events if 0.0 < t < t_end} - set(grid)
    pts = sorted([(t, True) for t in grid] + [(t, False) for t in extra])
    return [t for t, _ in pts], [g for _, g in pts]


class Bridge:
    """The Bridge FMU through fmpy's FMU2Slave, with its contact ports by value reference."""

    def __init__(self, path, contacts, params, t_end):
        md = read_model_description(str(path), validate=False)
        self.vars = {v.name: v for v in md.modelVariables}
        for k in range(1, contacts + 1):
            if f"contact[{k}].F" not in self.vars:
                sys.exit(f"error: {path} has no contact[{k}].F: build it with "
                         f"`vbi fmu build --contacts {contacts}`")
        self.dir = extract(str(path))
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self.dir,
                             modelIdentifier=md.coSimulation.modelIdentifier,
                             instanceName="bridge")
        self.fmu.instantiate()
        self.fmu.setupExperiment(startTime=0.0, stopTime=t_end)
        self.fmu.enterInitializationMode()
        for name, val in params.items():
            var = self.vars[name]
            if var.type == "Integer":
                self.fmu.setInteger([var.valueReference], [int(val)])
            else:
                self.fmu.setReal([var.valueReference], [float(val)])
        self.fmu.exitInitializationMode()
        vr = lambda f: [self.vars[f"contact[{k}].{f}"].valueReference
                        for k in range(1, contacts + 1)]
        self.vr_f, self.vr_x, self.vr_vx, self.vr_w, self.vr_v = map(vr, ["F", "x", "vx", "w", "v"])
        self.vr_mid = self.vars["midspan.w"].valueReference
        self.length = self.vars["L"].start if "L" not in params else params["L"]

    def set_contacts(self, f, x, vx, df=None):
        self.fmu.setReal(self.vr_f + self.vr_x + self.vr_vx, [*f, *x, *vx])
        if df is not None:
            self.fmu.setRealInputDerivatives(self.vr_f, [1] * len(df), list(df))

    def rail(self):
        out = self.fmu.getReal(self.vr_w + self.vr_v + [self.vr_mid])
        n = len(self.vr_w)
        return np.array(out[:n]), np.array(out[n:2 * n]), out[-1]

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.dir, ignore_errors=True)


def cosimulate(bridge_fmu, h=5e-4, t_end=None, speed_kmh=160.0, n_modes=1, car=None, x0=0.0):
    """Runs the vehicle over the Bridge; returns (rows on the uniform grid, columns, car)."""
    car = FourAxleCar(car, speed_kmh / 3.6, x0)
    bridge = Bridge(bridge_fmu, 4, {"n_modes": n_modes}, t_end or 1.0)
    span = float(bridge.length)
    # Entry and exit of each wheelset (x_k = 0 and x_k = L), a nanosecond late so that the
    # Bridge sees the wheelset already on (entry) or off (exit) the span at the new point and
    # reports the rate v of the step that follows.
    events = [(e + car.offsets[k] - x0) / car.speed for k in range(4) for e in (0.0, span)]
    if t_end is None:
        t_end = max(events) + 1.0  # the last wheelset leaves, then 1 s of free vibration
    events = [t + 1e-9 * (1.0 + t) for t in events]
    times, on_grid = communication_points(t_end, h, events)
    vx = [car.speed] * 4
    w = np.zeros(4)
    f = car.forces(car.y, w)
    bridge.set_contacts(f, car.positions(0.0), vx)
    w, v, mid = bridge.rail()
    rows = []

    def record(t, w, mid):
        f = car.forces(car.y, w)
        rows.append([t, mid, car.y[0], car.y[1], *f, w[0], float(np.sum(f == 0.0))])

    record(0.0, w, mid)
    try:
        for t, tn, grid_row in zip(times[:-1], times[1:], on_grid[1:]):
            dt = tn - t
            f0 = car.forces(car.y, w)
            car.step(dt, w, v)
            f1 = car.forces(car.y, w + v * dt)  # the rail the car was stepped over, at tn
            bridge.set_contacts(f0, car.positions(t), vx, (f1 - f0) / dt)
            bridge.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            w, v, mid = bridge.rail()
            if grid_row:
                record(tn, w, mid)
    finally:
        bridge.close()
    return rows, COLUMNS, car


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bridge", default="target/fmu/Bridge4.fmu",
                    help="the 4-contact Bridge (vbi fmu build --contacts 4)")
    ap.add_argument("--macro-step", type=float, default=5e-4)
    ap.add_argument("--speed-kmh", type=float, default=160.0)
    ap.add_argument("--modes", type=int, default=1, help="bridge modes N")
    ap.add_argument("--t-end", type=float, default=None,
                    help="end time (default: the last wheelset leaves + 1 s)")
    ap.add_argument("--out", default=None, help="CSV file (" + ",".join(COLUMNS) + ")")
    a = ap.parse_args(argv)
    if not (math.isfinite(a.macro_step) and 0.0 < a.macro_step <= 0.1):
        sys.exit(f"error: --macro-step must be in (0, 0.1] s, got {a.macro_step}")
    if not (math.isfinite(a.speed_kmh) and 0.0 < a.speed_kmh <= 500.0):
        sys.exit(f"error: --speed-kmh must be in (0, 500], got {a.speed_kmh}")
    if not 1 <= a.modes <= 1000:
        sys.exit(f"error: --modes must be in 1..=1000, got {a.modes}")
    if a.t_end is not None and not (math.isfinite(a.t_end) and 0.0 < a.t_end <= 60.0):
        sys.exit(f"error: --t-end must be in (0, 60] s, got {a.t_end}")
    rows, cols, car = cosimulate(a.bridge, a.macro_step, a.t_end, a.speed_kmh, a.modes)
    r = np.array(rows)
    print(f"user vehicle over {a.bridge}: {len(rows) - 1} macro steps of {r[1, 0]:.6g} s; "
          f"peak w_mid {np.abs(r[:, 1]).max() * 1e3:.4f} mm, peak |z_c| "
          f"{np.abs(r[:, 2]).max() * 1e3:.4f} mm, F1 {r[:, 4].min() / 1e3:.1f}.."
          f"{r[:, 4].max() / 1e3:.1f} kN, {car.lift_offs} lift-offs")
    if a.out:
        np.savetxt(a.out, r, delimiter=",", header=",".join(cols), comments="", fmt="%.12e")
        print(f"wrote {a.out}")


if __name__ == "__main__":
    main()
