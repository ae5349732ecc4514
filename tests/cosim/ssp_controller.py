"""The project's Python controller as a co-simulation FMU (FMI 2.0, pythonfmu), with the controller
FMU's variables and timing contract (brief of issue 15): the tests run it in libcosim from the
exported system (`cosim.export.ssp`) as they run the C controller FMU.

Inputs position_measured, target, motion_time, move_request (a change is a new move: K* =
round(motion_time / dt) then, one less each sample, never below 0; before the first move the
reference is y_0 with K* = 0, as `controller.reference_at` gives); parameter sample_offset; outputs
current, disturbance_estimate, current_target, horizon, k_star, status (0: optimal, 1: time-optimal,
2: a fallback), qps, iterations. Sample 0 is computed in initialization from the y set then
(committed at exit), sample k at the start of the doStep whose currentCommunicationPoint +
sample_offset is k dt. The controller is the scenario's, from resources/controller.json
({"scenario": name or path, "overrides": [...], "kind": ...}). Built by the tests with
`pythonfmu build -f ssp_controller.py controller.json`.
"""

import json
import math
from pathlib import Path

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real

STATUS = {"optimal": 0, "time-optimal": 1}


class PythonController(Fmi2Slave):
    author = "offset-free-eompc tests"
    description = "The project's Python controller with the controller FMU's interface (pythonfmu)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.position_measured = 0.0
        self.target = 0.0
        self.motion_time = 0.0
        self.move_request = 0
        self.sample_offset = 0.0
        self.current = 0.0
        self.disturbance_estimate = 0.0
        self.current_target = 0.0
        self.horizon = 0
        self.k_star = 0
        self.status = 0
        self.qps = 0
        self.iterations = 0
        for name in ("position_measured", "target", "motion_time"):
            self.register_variable(Real(name, causality=Fmi2Causality.input))
        self.register_variable(
            Integer("move_request", causality=Fmi2Causality.input, variability=Fmi2Variability.discrete)
        )
        self.register_variable(
            Real("sample_offset", causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        )
        for name in ("current", "disturbance_estimate", "current_target"):
            self.register_variable(Real(name, causality=Fmi2Causality.output))
        for name in ("horizon", "k_star", "status", "qps", "iterations"):
            self.register_variable(Integer(name, causality=Fmi2Causality.output, variability=Fmi2Variability.discrete))
        self._controller = None
        self._next = 0  # the next sample to compute

    def _build(self):
        from cosim import master, scenario

        config = json.loads((Path(self.resources) / "controller.json").read_text())
        s = scenario.load(config["scenario"], config.get("overrides", []))
        self._controller = master.build_controller(s, config.get("kind"))
        self.dt = self._controller.dt

    def exit_initialization_mode(self):
        self._build()
        self._y0 = self.position_measured
        self._controller.reset(self._y0)
        self._seen_request = 0
        self._ref = (self._y0, 0)
        self._compute()
        return True

    def do_step(self, current_time, step_size):
        k = (current_time + self.sample_offset) / self.dt
        if abs(k - round(k)) <= 1e-9 / self.dt and round(k) == self._next:
            self._compute()
        return True

    def _compute(self):
        import controller as ctl

        if self.move_request != self._seen_request:
            self._seen_request = self.move_request
            self._ref = (self.target, int(round(self.motion_time / self.dt)))
        elif self._next > 0:
            self._ref = (self._ref[0], max(0, self._ref[1] - 1))
        y_ref, k_star = self._ref
        step = self._controller.step(self.position_measured, ctl.Reference(np.array([y_ref]), k_star))
        self.current = float(step.u[0])
        self.disturbance_estimate = float(step.d_hat[0]) if step.d_hat.size else 0.0
        self.current_target = float(step.u_ref[0])
        self.horizon, self.k_star, self.qps, self.iterations = step.n, step.k_star, step.qps, step.iterations
        self.status = STATUS.get(step.status, 2)
        self._next += 1
        if not math.isfinite(self.current):
            raise ValueError(f"current = {self.current} at sample {self._next - 1}")
