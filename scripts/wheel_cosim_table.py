#!/usr/bin/env python3
"""The co-simulation table of the wheel vehicle in README ("Vehicle with a wheel"): error of each
explicit scheme against the monolithic solution over the macro step H, and whether it is stable.

    .venv/bin/python scripts/wheel_cosim_table.py [path/to/vbi]

Two cases, both the `wheel` preset (m_w = 2200 kg, k_h = 2.29e9 N/m) on the seed's bridge:

* the passage at 160 km/h (t-end 2.4 s, a multiple of every H, so that `vbi cosim` and
  `vbi simulate --dt H` (RK45, rtol 1e-11) sample the same instants): max error of w_mid and of
  the contact force F, relative to their peaks, and the lift-offs the Vehicle FMU counts (the
  monolithic solution has none);
* the vehicle standing at midspan for 3 s (dropped onto the bridge at t = 0, in contact all the
  time, so that the coupling acts all the time; the monolithic F oscillation decays to 1/3 from
  0.5-1 s to 2.5-3 s): stable when the co-simulated F oscillates less over 2.5-3 s than over
  0.5-1 s (peak to peak) and the wheel never lifts off. An unstable scheme grows until the wheel
  bounces (hundreds of lift-offs); a stable first-order one may still damp far less than the
  monolithic solution (Gauss-Seidel p=0 at 0.05 ms: 0.7 instead of 0.3), which the error columns
  show. The largest stable H is the largest H below which every H of the list is stable.

Needs numpy (in the test venv). Prints two Markdown tables: one row per scheme (the README's), then
one row per scheme and H with the lift-off counts and the decay ratio behind the verdict.
"""

import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

VBI = sys.argv[1] if len(sys.argv) > 1 else str(Path(__file__).resolve().parents[1] / "target/release/vbi")
STEPS = [8e-3, 4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4, 1e-4, 5e-5]
SCHEMES = [(a, p) for a in ["jacobi", "gauss-seidel"] for p in [0, 1, 2]]


def run(args):
    out = subprocess.run([VBI] + args, check=True, capture_output=True, text=True)
    return out.stdout


def csv(path):
    return np.genfromtxt(path, delimiter=",", names=True)


def cosim(tmp, scenario_args, h, alg, p, t_end, name):
    path = Path(tmp) / f"{name}.csv"
    out = run(["cosim", "--vehicle", "wheel", *scenario_args, "--t-end", str(t_end),
               "--macro-step", repr(h), "--algorithm", alg, "--extrapolation", str(p),
               "--no-compare", "--out", str(path)])
    m = re.search(r"report\w*: (\d+) lift-off", out)
    if not m:
        sys.exit(f"no lift-off count in the output of vbi cosim:\n{out}")
    return csv(path), int(m.group(1))


def mono(tmp, scenario_args, h, t_end, name):
    path = Path(tmp) / f"{name}.csv"
    run(["simulate", "--vehicle", "wheel", *scenario_args, "--t-end", str(t_end), "--dt", repr(h),
         "--rtol", "1e-11", "--atol", "1e-15", "--out", str(path)])
    return csv(path)


def largest_text(largest, alg, p):
    h = largest.get((alg, p))
    return f"{h * 1e3:g} ms" if h else f"< {STEPS[-1] * 1e3:g} ms"


def decay(r):
    """Peak-to-peak of F over 2.5-3 s over that over 0.5-1 s."""
    t = r["t"]
    early = np.ptp(r["F"][(t >= 0.5) & (t < 1.0)])
    late = np.ptp(r["F"][t >= 2.5])
    return late / early if early > 0 else np.inf


def main():
    rows, largest = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        stand = Path(tmp) / "stand.json"
        stand.write_text('{"speed_kmh": 0, "x0": 15}')
        for h in STEPS:
            ref = mono(tmp, [], h, 2.4, "ref")
            ref_s = mono(tmp, ["--scenario", str(stand)], h, 3.0, "ref_s")
            pw, pf = np.max(np.abs(ref["w_mid"])), np.max(np.abs(ref["F"]))
            for alg, p in SCHEMES:
                c, lifts = cosim(tmp, [], h, alg, p, 2.4, "c")
                ew = np.max(np.abs(c["w_mid"] - ref["w_mid"])) / pw
                ef = np.max(np.abs(c["F"] - ref["F"])) / pf
                s, lifts_s = cosim(tmp, ["--scenario", str(stand)], h, alg, p, 3.0, "s")
                g = decay(s)
                stable = lifts_s == 0 and np.isfinite(g) and g < 1.0
                rows.append((alg, p, h, ew, ef, lifts, lifts_s, g, stable))
            mono_decay = decay(ref_s)
    for alg, p, h, *_, stable in sorted(rows, key=lambda r: (r[0], r[1], -r[2])):
        if stable:
            largest.setdefault((alg, p), h)
        else:
            largest.pop((alg, p), None)
    print("Error of w_mid / of F against the monolithic passage, relative to their peaks; "
          "**unstable** where the standing vehicle's coupling diverges:")
    print()
    print("| scheme | " + " | ".join(f"H = {h * 1e3:g} ms" for h in STEPS) + " | largest stable H |")
    print("|---|" + "---|" * (len(STEPS) + 1))
    for alg, p in SCHEMES:
        cells = []
        for h in STEPS:
            (ew, ef, stable), = [(r[3], r[4], r[8]) for r in rows if r[:3] == (alg, p, h)]
            cell = f"{100 * ew:.2g} / {100 * ef:.2g} %"
            cells.append(cell if stable else f"**unstable** ({cell})")
        cells.append(largest_text(largest, alg, p))
        print(f"| {alg} p={p} | " + " | ".join(cells) + " |")
    print()
    print(f"(monolithic standing F oscillation late/early: {mono_decay:.3g})")
    print()
    print("| scheme | H (ms) | err w_mid | err F | lift-offs: passage | standing | "
          "standing F oscillation late/early | stable |")
    print("|---|---|---|---|---|---|---|---|")
    for alg, p, h, ew, ef, lifts, lifts_s, g, stable in sorted(rows, key=lambda r: (r[0], r[1], -r[2])):
        print(f"| {alg} p={p} | {h * 1e3:g} | {100 * ew:.3g} % | {100 * ef:.3g} % | {lifts} | {lifts_s} | "
              f"{g:.3g} | {'yes' if stable else 'no'} |")


if __name__ == "__main__":
    main()
