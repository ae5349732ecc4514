"""When the controller FMU computes a sample, through fmpy as any master would call it: once per
sample, in initialization mode for the start (recomputed from the reset state after every input
change: a master's init iterations leave no trace), else at the start of the doStep on the sample
grid (shifted by sample_offset), outputs held in between, a reset starting over."""

from __future__ import annotations

import ctypes
import shutil
import tempfile

import pytest
from export_fmu_builds import controller_fmu
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException, calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.fmi3 import FMU3Slave
from fmpy.logging import addLoggerProxy

DT = 0.01


class Controller:
    """A controller FMU instance through fmpy's own calls (FMI 2.0 or 3.0)."""

    def __init__(self, version: int, sample_offset: float = 0.0, start: float = 0.0) -> None:
        path = controller_fmu("paper", "offset-free-eompc", version)
        md = read_model_description(path)
        self.version = version
        self.unzipped = extract(path, unzipdir=tempfile.mkdtemp(prefix="controller-timing-"))
        slave = FMU2Slave if version == 2 else FMU3Slave
        self.fmu = slave(guid=md.guid, unzipDirectory=self.unzipped, modelIdentifier=md.coSimulation.modelIdentifier)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages: list[str] = []
        if version == 2:
            callbacks = fmi2CallbackFunctions()
            callbacks.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: self.messages.append(msg))
            callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            addLoggerProxy(ctypes.byref(callbacks))
            self.callbacks = callbacks  # alive as long as the instance
            self.fmu.instantiate(callbacks=callbacks)
        else:
            self.fmu.instantiate(logMessage=lambda env, status, cat, msg: self.messages.append(msg))
        self.initialise(start, sample_offset)

    def initialise(self, start: float, sample_offset: float = 0.0) -> None:
        if self.version == 2:
            self.fmu.setupExperiment(startTime=start)
            self.fmu.enterInitializationMode()
        else:
            self.fmu.enterInitializationMode(startTime=start)
        if sample_offset:
            self.set_real(sample_offset=sample_offset)

    def set_real(self, **values: float) -> None:
        setter = self.fmu.setReal if self.version == 2 else self.fmu.setFloat64
        setter([self.vr[n] for n in values], list(values.values()))

    def request(self, number: int, target: float, motion_time: float) -> None:
        self.set_real(target=target, motion_time=motion_time)
        setter = self.fmu.setInteger if self.version == 2 else self.fmu.setInt32
        setter([self.vr["move_request"]], [number])

    def outputs(self) -> tuple[float, float, int, int, int]:
        """current, current_target, horizon, k_star, status"""
        get_real = self.fmu.getReal if self.version == 2 else self.fmu.getFloat64
        get_int = self.fmu.getInteger if self.version == 2 else self.fmu.getInt32
        u, u_ref = get_real([self.vr["current"], self.vr["current_target"]])
        n, k_star, status = get_int([self.vr["horizon"], self.vr["k_star"], self.vr["status"]])
        return u, u_ref, n, k_star, status

    def step(self, t: float, h: float = DT) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self.unzipped, ignore_errors=True)


@pytest.fixture(params=[2, 3])
def version(request):
    return request.param


def test_initialization_iterations_leave_no_trace(version):
    iterated, fresh = Controller(version), Controller(version)
    try:
        for y in (0.05, -0.02):  # what an iterating master may try first, read back each time
            iterated.set_real(position_measured=y)
            iterated.request(1, 0.2, 0.6)
            assert iterated.outputs()[2:4] == (60, 60)
        iterated.set_real(position_measured=0.0)
        fresh.set_real(position_measured=0.0)
        fresh.request(1, 0.2, 0.6)
        for c in (iterated, fresh):
            c.fmu.exitInitializationMode()
        for k in range(30):
            assert iterated.outputs() == fresh.outputs(), k
            for c in (iterated, fresh):
                c.set_real(position_measured=1e-4 * k)
                c.step(k * DT)
    finally:
        iterated.close()
        fresh.close()


def test_sub_steps_compute_on_the_grid_only_and_hold_the_outputs_between(version):
    c = Controller(version)
    try:
        c.request(1, 0.2, 0.6)
        c.fmu.exitInitializationMode()
        assert c.outputs()[2:4] == (60, 60)  # sample 0, computed at initialization
        seen = []
        for i in range(8):  # four samples in steps of dt / 4
            t = i * DT / 4
            if i % 4 == 2:
                c.set_real(position_measured=0.123)  # between samples: not taken until the next sample
            c.step(t, DT / 4)
            seen.append(c.outputs()[3])
        assert seen == [60, 60, 60, 60, 59, 59, 59, 59]  # K* of sample 0, then of sample 1 from t = dt
    finally:
        c.close()


def test_sample_offset_moves_the_grid(version):
    c = Controller(version, sample_offset=DT / 2)
    try:
        c.request(1, 0.2, 0.6)
        c.set_real(position_measured=0.0)
        c.fmu.exitInitializationMode()
        assert c.outputs()[2] == 0  # t = 0 is not on the shifted grid: nothing computed yet
        c.step(0.0, DT / 2)
        assert c.outputs()[2] == 0
        c.step(DT / 2, DT)  # t + sample_offset = dt: the first sample, with the request
        assert c.outputs()[2:4] == (60, 60)
        c.step(1.5 * DT, DT)
        assert c.outputs()[3] == 59
        with pytest.raises(FMICallException, match="DoStep failed with status 3"):
            c.step(2.5 * DT, 0.7 * DT)  # not dt / n
        message = c.messages[-1].decode() if isinstance(c.messages[-1], bytes) else c.messages[-1]
        assert "DoStep(t = 0.025, h = 0.0069999999999999993): the step size must be the controller's sample" in message
    finally:
        c.close()


def test_reset_starts_over(version):
    c = Controller(version)
    try:
        c.request(1, 0.2, 0.6)
        c.fmu.exitInitializationMode()
        first = c.outputs()
        for k in range(1, 20):
            c.step((k - 1) * DT)
        assert c.outputs() != first
        c.fmu.reset()
        c.initialise(0.0)
        c.request(1, 0.2, 0.6)
        c.fmu.exitInitializationMode()
        assert c.outputs() == first
    finally:
        c.close()
