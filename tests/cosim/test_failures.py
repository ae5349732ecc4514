"""A run that fails ends with a clear message and non-zero exit, its logs readable up to that step.

The FMU is the real one. To make it fail mid-run, the controller is wrapped so that from t = 1 s it
asks for a NaN current, which the FMU refuses with fmi2Error; a NaN output is injected into the
buffer the real fmi2GetReal call fills; signals and crashes are in test_faults.py.
"""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cosim import fmu as fmu_mod
from cosim import master, scenario
from cosim.recorders import read_mcap, read_mcap_summary, read_rrd

FAIL_AT = 100  # sample index: t = 1.0 s


def check_logs_up_to(summary, samples):
    rrd, mcap = read_rrd(summary.logs["rrd"]), read_mcap(summary.logs["mcap"])
    assert mcap["t"].size == rrd["t"].size == samples
    np.testing.assert_array_equal(rrd["position_true"], mcap["position_true"])
    stored = read_mcap_summary(summary.logs["mcap"])
    assert stored["summary"]["status"] == "failed"
    assert stored["error"] == summary.error
    assert stored["samples"] == samples
    on_disk = json.loads(Path(summary.logs["summary"]).read_text())
    assert on_disk["status"] == "failed" and on_disk["steps"] == samples


def test_fmu_error_mid_run(tmp_path, monkeypatch):
    real = master.build_controller

    def nan_after_one_second(s, kind=None):
        controller = real(s, kind)
        step = controller.step

        def wrapped(y, ref):
            result = step(y, ref)
            if wrapped.k >= FAIL_AT:
                result = result._replace(u=np.array([math.nan]))  # a ControlStep is a named tuple
            wrapped.k += 1
            return result

        wrapped.k = 0
        controller.step = wrapped
        return controller

    monkeypatch.setattr(master, "build_controller", nan_after_one_second)
    with pytest.raises(master.RunFailed) as info:
        master.run(scenario.load("motor"), out=tmp_path / "fmu-error")
    message = str(info.value)
    assert message.startswith("fmi2SetReal returned ERROR at t = 1 s")
    assert "u" in message and "nan" in message.lower()
    assert info.value.summary.steps == FAIL_AT
    check_logs_up_to(info.value.summary, FAIL_AT)


def test_nan_output(tmp_path, monkeypatch):
    prepare = fmu_mod.Plant._prepare_hot_path

    def poisoned(self):
        prepare(self)
        get, calls = self._get, [0]

        def get_then_poison():
            status = get()
            calls[0] += 1
            if calls[0] > FAIL_AT:
                self._values[0] = math.nan
            return status

        self._get = get_then_poison

    monkeypatch.setattr(fmu_mod.Plant, "_prepare_hot_path", poisoned)
    with pytest.raises(master.RunFailed) as info:
        master.run(scenario.load("motor"), out=tmp_path / "nan")
    assert str(info.value) == "linear_motor.fmu: output 'position' is nan at t = 1 s"
    check_logs_up_to(info.value.summary, FAIL_AT)


def test_a_recorder_failing_to_close_costs_the_others_nothing(tmp_path, monkeypatch):
    """The real recorders and summary are finalised although another recorder's close() fails."""
    real_open = master.open_recorders

    class Broken:
        def sample(self, t, s):
            pass

        def close(self, summary=None, error=None):
            raise OSError("disk full")

    monkeypatch.setattr(master, "open_recorders", lambda kinds, stem, info: [Broken(), *real_open(kinds, stem, info)])
    with pytest.raises(master.RunFailed) as info:
        master.run(scenario.load("motor"), out=tmp_path / "broken")
    assert str(info.value) == "the logs could not be finalised: Broken: disk full"
    summary = info.value.summary
    assert summary.status == "ok" and summary.steps == 250
    assert read_mcap(summary.logs["mcap"])["t"].size == read_rrd(summary.logs["rrd"])["t"].size == 250
    assert read_mcap_summary(summary.logs["mcap"])["summary"]["energy_A2"] == summary.energy_A2
    assert json.loads(Path(summary.logs["summary"]).read_text())["energy_A2"] == summary.energy_A2
