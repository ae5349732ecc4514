"""A third axis plant, made by another tool than this project's C FMUs: a pythonfmu co-simulation
slave (FMI 2.0). A carriage driven by a motor current, with viscous damping, Coulomb friction with
stiction, and an optional spring to ground, in its own names and parameters:

    carriage_mass v' = kt iq - viscous v - spring x + f,   f: friction force [N]

Moving, f = -sign(v) coulomb_force; at rest the carriage stays while |kt iq - spring x| <=
stiction_force and breaks away towards the net force otherwise. Each communication step is split
into substeps of at most `substep` seconds; over a substep the force is constant and the
mass-damper is solved exactly (the spring term held at the substep's start), a stop inside a
substep located in closed form. Built by the tests with `pythonfmu build -f carriage.py`.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Carriage(Fmi2Slave):
    author = "offset-free-eompc tests"
    description = "Carriage with viscous damping and Coulomb friction (pythonfmu)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.iq = 0.0
        self.x_carriage = 0.0
        self.v_carriage = 0.0
        self.carriage_mass = 4.0  # kg
        self.viscous = 80.0  # N s / m
        self.kt = 18.0  # N / A
        self.coulomb_force = 5.0  # N (0.278 A)
        self.stiction_force = 5.0  # N
        self.spring = 0.0  # N / m
        self.substep = 1e-4  # s
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(Real("iq", causality=Fmi2Causality.input, description="motor current [A]"))
        self.register_variable(Real("x_carriage", causality=Fmi2Causality.output, description="position [m]"))
        self.register_variable(Real("v_carriage", causality=Fmi2Causality.output, description="velocity [m/s]"))
        for name in ("carriage_mass", "viscous", "kt", "coulomb_force", "stiction_force", "spring", "substep"):
            self.register_variable(Real(name, **fixed))

    def _advance(self, h):
        m, b = self.carriage_mass, self.viscous
        x, v = self.x_carriage, self.v_carriage
        drive = self.kt * self.iq - self.spring * x
        if v == 0.0:
            if abs(drive) <= self.stiction_force:
                return  # held by static friction
            direction = math.copysign(1.0, drive)
        else:
            direction = math.copysign(1.0, v)
        a = b / m
        f = (drive - direction * self.coulomb_force) / m
        decay = math.exp(-a * h)
        v_end = v * decay + f / a * (1.0 - decay)
        if v_end * direction < 0.0:  # the carriage stops inside the substep: there, and at rest
            t_stop = -math.log(f / (f - a * v)) / a
            decay = math.exp(-a * t_stop)
            self.x_carriage = x + (v - f / a) * (1.0 - decay) / a + f * t_stop / a
            self.v_carriage = 0.0
            return
        self.x_carriage = x + (v - f / a) * (1.0 - decay) / a + f * h / a
        self.v_carriage = v_end

    def do_step(self, current_time, step_size):
        n = max(1, math.ceil(step_size / self.substep - 1e-9))
        for _ in range(n):
            self._advance(step_size / n)
        return True
