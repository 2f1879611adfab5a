"""The sprung-mass Vehicle of docs/design.md §1, written with pythonfmu (a vehicle FMU as users
make one in a few lines of Python).

Build the FMU (in the test venv, which pins pythonfmu):

    .venv/bin/python -m pythonfmu build -f examples/pythonfmu_vehicle.py -d target/fmu

and couple it with our Bridge:

    ./target/release/vbi cosim --vehicle-fmu target/fmu/SprungMassVehicle.fmu

A pythonfmu binary expects its host to provide libpython; `vbi` finds it (VBI_LIBPYTHON, the
FMU's resources/, or the python3 on PATH) and says which one it loaded.

Ports (the Vehicle contract, docs/design.md §2): inputs contact.w, contact.v (bridge deflection and
its total time derivative at the contact, downward positive); outputs contact.F (force on the
bridge, downward), contact.x, contact.vx (contact position and speed), u (body displacement
from static equilibrium) and a (body acceleration); parameters M, k, c, v, x0, g.

    M ü + c (u̇ − ẇ) + k (u − w) = 0,   F = M g + c (u̇ − ẇ) + k (u − w),   x = x0 + v t

Inputs are held over a macro step (pythonfmu cannot interpolate inputs: use extrapolation
order 0); the body is integrated with classical RK4 on sub-steps of at most 0.1 ms, so its own
error (ω h)^4 ~ 1e-12 is far below the coupling error.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

MAX_SUBSTEP = 1e-4


class SprungMassVehicle(Fmi2Slave):
    author = "vbi-cosim"
    description = "Sprung-mass vehicle (seed Fig. 1) moving at constant speed, pythonfmu"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # Parameters (the seed's Table 1, 160 km/h).
        self.M = 17000.0
        self.k = 2762950.0
        self.c = 20762.0
        self.v = 160.0 / 3.6
        self.x0 = 0.0
        self.g = 9.81
        # Inputs, state, time.
        self.w = 0.0
        self.wdot = 0.0
        self.u = 0.0
        self.udot = 0.0
        self.time = 0.0
        param = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.tunable)
        for name in ("M", "k", "c", "v", "x0", "g"):
            self.register_variable(Real(name, **param))

        def setter(attr):
            return lambda value: setattr(self, attr, value)

        inp = dict(causality=Fmi2Causality.input, variability=Fmi2Variability.continuous)
        self.register_variable(Real("contact.w", getter=lambda: self.w, setter=setter("w"), **inp))
        self.register_variable(Real("contact.v", getter=lambda: self.wdot, setter=setter("wdot"), **inp))
        out = dict(causality=Fmi2Causality.output, variability=Fmi2Variability.continuous)
        self.register_variable(Real("contact.F", getter=self.force, **out))
        self.register_variable(Real("contact.x", getter=lambda: self.x0 + self.v * self.time, **out))
        self.register_variable(Real("contact.vx", getter=lambda: self.v, **out))
        self.register_variable(Real("u", **out))
        self.register_variable(Real("a", getter=self.acceleration, **out))

    def spring(self, u, udot):
        """Suspension force on the body, downward positive on the bridge."""
        return self.c * (udot - self.wdot) + self.k * (u - self.w)

    def force(self):
        return self.M * self.g + self.spring(self.u, self.udot)

    def acceleration(self):
        return -self.spring(self.u, self.udot) / self.M

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.time = start_time

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / MAX_SUBSTEP - 1e-9))
        h = step_size / n
        u, ud = self.u, self.udot
        acc = lambda u, ud: -self.spring(u, ud) / self.M
        for _ in range(n):
            k1u, k1v = ud, acc(u, ud)
            k2u, k2v = ud + 0.5 * h * k1v, acc(u + 0.5 * h * k1u, ud + 0.5 * h * k1v)
            k3u, k3v = ud + 0.5 * h * k2v, acc(u + 0.5 * h * k2u, ud + 0.5 * h * k2v)
            k4u, k4v = ud + h * k3v, acc(u + h * k3u, ud + h * k3v)
            u += h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u)
            ud += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        self.u, self.udot = u, ud
        self.time = current_time + step_size
        return True
