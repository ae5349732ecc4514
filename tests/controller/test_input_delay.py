"""A controller that knows its input reaches the plant late (`input_delay`): the delayed model, its
estimator and the checks of the setting."""

import numpy as np
import pytest

import controller as ctl
from controller.model import with_input_delay


@pytest.mark.parametrize("samples", [1, 2, 3])
def test_the_delayed_model_is_the_model_with_its_input_shifted(samples: int) -> None:
    model = ctl.LTIModel(A=[[1.0, 0.01], [0.0, 0.9]], B=[[0.0], [0.02]], C=[[1.0, 0.0]], dt=0.01)
    delayed = with_input_delay(model, samples)
    assert (delayed.n, delayed.m, delayed.p) == (model.n + samples, 1, 1)
    u = np.random.default_rng(samples).normal(size=40)
    x, z = np.zeros(model.n), np.zeros(delayed.n)
    shifted = np.r_[np.zeros(samples), u]
    for k in range(40):
        np.testing.assert_allclose(delayed.C @ z, model.C @ x, rtol=0, atol=1e-15)
        x = model.A @ x + model.B[:, 0] * shifted[k]
        z = delayed.A @ z + delayed.B[:, 0] * u[k]


def test_no_delay_is_the_model_itself() -> None:
    assert with_input_delay(ctl.PAPER_MODEL, 0) is ctl.PAPER_MODEL


@pytest.mark.parametrize("kind", ["offset-free-eompc", "eompc"])
def test_the_inputs_in_flight_are_known_states(kind: str) -> None:
    """The estimator is designed without the delay and the input in flight gets no correction. With
    no disturbance (EOMPC) its poles stay and the delay adds one at 0; the input disturbance of the
    offset-free kind enters through the delay and moves them, inside the unit circle."""
    gain = ctl.EstimatorSettings(gain=ctl.PAPER_ESTIMATOR_GAIN) if kind != "eompc" else ctl.EstimatorSettings()
    plain = ctl.make_controller(kind, ctl.PAPER_MODEL, ctl.ControllerSettings(estimator=gain))
    late = ctl.make_controller(kind, ctl.PAPER_MODEL, ctl.ControllerSettings(estimator=gain, input_delay=1))
    n = ctl.PAPER_MODEL.n
    assert late.model.n == n + 1 and late.plant_model is ctl.PAPER_MODEL
    assert np.all(late.estimator.L[n] == 0.0)
    assert "in flight known" in late.estimator_source
    if kind == "eompc":
        expected = np.sort_complex(np.r_[plain.estimator_poles, 0.0])
        np.testing.assert_allclose(np.sort_complex(late.estimator_poles), expected, atol=1e-9)
    else:
        assert np.all(np.abs(late.estimator_poles) < 0.8)


def test_a_plan_for_the_delay_reaches_the_target_through_the_delayed_plant() -> None:
    """Nominal plant, input applied one sample late: EOMPC with input_delay = 1 lands on the target at
    the requested time (to 1e-9 m); without it, it does not (N_min = 3, so that the last plans end at
    the requested time, docs/conventions.md §5)."""
    model = ctl.PAPER_MODEL
    errors = {}
    for delay in (0, 1):
        ctrl = ctl.make_controller("eompc", model, ctl.ControllerSettings(input_delay=delay, n_min=3))
        x, applied, y = np.zeros(model.n), 0.0, 0.0
        ctrl.reset([0.0])
        for k in range(100):
            step = ctrl.step([y], ctl.Reference(np.array([0.1]), max(0, 60 - k)))
            x = model.A @ x + model.B[:, 0] * applied
            applied = float(step.u[0])
            y = float((model.C @ x)[0])
            if k == 60:
                errors[delay] = abs(y - 0.1)
    assert errors[1] < 1e-9 < 1e-4 < errors[0]


@pytest.mark.parametrize("value", [-1, 11, 1.5, True, "1"])
def test_a_bad_input_delay_is_refused(value: object) -> None:
    with pytest.raises(ctl.SettingsError, match=r"input_delay: expected 0 to 10 samples but found"):
        ctl.ControllerSettings(input_delay=value)
