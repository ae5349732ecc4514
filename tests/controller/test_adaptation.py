"""The gain and damping adaptation (controller/adaptation.py) and the horizon while moving (n_min_moving)."""

from __future__ import annotations

import numpy as np
import pytest

import controller as ctl
from controller import adaptation
from controller.eompc import EnergyOptimalPlanner
from cosim import master, scenario

MODEL = ctl.PAPER_MODEL


def _velocity(x: np.ndarray) -> float:
    return float((MODEL.C @ (MODEL.A - np.eye(MODEL.n)) @ x)[0]) / MODEL.dt


def _closed_loop(settings: ctl.ControllerSettings, g: float = 0.0, h: float = 0.0, c: float = 0.0):
    """The paper's move on the model with the exact structure of the adaptation's error: the plant's
    input is (1 + g) u + h v + c (v the model's own velocity row), no noise."""
    ctrl = ctl.make_controller("offset-free-eompc", MODEL, settings)
    x, y, currents, positions = np.zeros(MODEL.n), 0.0, [], []
    ctrl.reset([0.0])
    for k in range(190):  # at rest for 0.4 s (the estimate takes the constant c), then 0.2 m in 0.6 s
        step = ctrl.step([y], ctl.Reference(np.array([0.2 if k >= 40 else 0.0]), min(60, max(0, 100 - k))))
        u = float(step.u[0])
        x = MODEL.A @ x + MODEL.B[:, 0] * ((1.0 + g) * u + h * _velocity(x) + c)
        y = float((MODEL.C @ x)[0])
        currents.append(u)
        positions.append(y)
    return ctrl, np.array(currents), np.array(positions)


def test_on_the_nominal_plant_the_adaptation_changes_nothing() -> None:
    """No model error: d^ stays 0, so the fit stays 0 and the currents are those without it (1e-12 A)."""
    _, plain, _ = _closed_loop(ctl.ControllerSettings(n_min=3))
    ctrl, adapted, _ = _closed_loop(ctl.ControllerSettings(n_min=3, adaptation=True))
    np.testing.assert_allclose(adapted, plain, rtol=0, atol=1e-12)
    assert ctrl.adaptation is not None and np.allclose(ctrl.adaptation.theta, 0.0, atol=1e-9)


@pytest.mark.parametrize(("g", "h"), [(-0.17, 0.0), (0.25, 0.0), (0.0, -2.0), (0.1, 1.5)])
def test_the_fit_moves_to_the_plants_gain_and_damping_error(g: float, h: float) -> None:
    """With the error of exactly the fitted structure and a constant disturbance, one move takes the
    cautious fit more than half way to g and h (measured: 63-120 %), and the arrival is within 50 um
    (measured 7-16 um) where without the fit it is not (next test: 173-277 um)."""
    ctrl, _, y = _closed_loop(ctl.ControllerSettings(n_min=3, n_min_moving=2, adaptation=True), g, h, 0.1)
    assert ctrl.adaptation is not None
    fit = ctrl.adaptation.theta
    for true, found in ((g, fit[0]), (h, fit[1])):
        if true:
            assert 0.5 < found / true < 1.25
    assert abs(y[100] - 0.2) < 50e-6 and np.max(np.abs(y[120:] - 0.2)) < 1e-6


def test_the_fit_finds_the_exact_structure_when_told_it_is_exact(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same regression with a small residual variance (the error is exactly g u + h v + c here)
    finds g and h to 1 %: the filters H reproduce d^ exactly (the fit's caution is its prior only)."""
    monkeypatch.setattr(adaptation, "_NOISE_VARIANCE", 0.0025)
    ctrl, _, _ = _closed_loop(ctl.ControllerSettings(n_min=3, n_min_moving=2, adaptation=True), 0.1, 1.5, 0.1)
    assert ctrl.adaptation is not None
    fit = ctrl.adaptation.theta
    assert abs(fit[0] - 0.1) < 0.01 and abs(fit[1] - 1.5) < 0.02 * 1.5


@pytest.mark.parametrize(("g", "h"), [(-0.17, 0.0), (0.0, -2.0)])
def test_without_the_adaptation_the_same_error_misses_the_arrival(g: float, h: float) -> None:
    """The cases above without the fit: the offset-free estimate alone lags the error (> 50 um)."""
    _, _, y = _closed_loop(ctl.ControllerSettings(n_min=3, n_min_moving=2), g, h, 0.1)
    assert abs(y[100] - 0.2) > 50e-6


@pytest.mark.parametrize(
    "overrides",
    [
        ["plant.parameters.mass=6"],
        ["plant.parameters.mass=4"],
        ["plant.parameters.damping=120"],
        ["plant.parameters.damping=65"],
    ],
)
def test_on_the_motor_fmu_a_20_to_30_percent_model_error_arrives_within_50_um(overrides: list[str]) -> None:
    """The default motor scenario (real FMU, stick-slip friction, cogging, 0.5 um noise) with mass
    +-20 % or damping +-30 %: the error at the requested arrival stays within 50 um (75-116 um
    without the adaptation, benchmarks/grid_stick_slip.py)."""
    summary = master.run(scenario.load("motor", overrides), logs=[]).summary
    assert abs(summary.moves[0].error_at_arrival_m or np.inf) <= 50e-6


def test_the_horizon_while_moving_keeps_the_requested_arrival() -> None:
    """K* = 2, 1 with n_min 6: the plans of N = n_min_moving = 2 (the last sample: 2, the least that
    reaches rest), not 6; after the arrival N = n_min."""
    ctrl = ctl.make_controller("eompc", MODEL, ctl.ControllerSettings(n_min=6, n_min_moving=2))
    ctrl.reset([0.0])
    horizons = [ctrl.step([0.0], ctl.Reference(np.array([1e-3]), k)).n for k in (5, 2, 1, 0)]
    assert horizons == [5, 2, 2, 6]


def test_n_min_moving_below_the_states_is_raised_to_them() -> None:
    """With input_delay = 1 the model has 3 states: n_min_moving = 2 becomes 3."""
    ctrl = ctl.make_controller("eompc", MODEL, ctl.ControllerSettings(n_min=6, n_min_moving=2, input_delay=1))
    assert isinstance(ctrl.planner, EnergyOptimalPlanner) and ctrl.planner.n_min_moving == 3


@pytest.mark.parametrize("value", [0, -1, 1.5, True, "2", 81])
def test_a_bad_n_min_moving_is_refused(value: object) -> None:
    with pytest.raises(ctl.SettingsError, match=r"^n_min_moving: expected"):
        ctl.ControllerSettings(n_min_moving=value)  # type: ignore[arg-type]


def test_adaptation_needs_no_delay_and_a_bool() -> None:
    with pytest.raises(ctl.SettingsError, match=r"^adaptation: expected .* no input_delay"):
        ctl.make_controller("offset-free-eompc", MODEL, ctl.ControllerSettings(adaptation=True, input_delay=1))
    with pytest.raises(ctl.SettingsError, match=r"^adaptation: expected true or false but found 1"):
        ctl.ControllerSettings(adaptation=1)  # type: ignore[arg-type]


def test_after_the_arrival_only_the_gain_is_corrected() -> None:
    """Gain error 0.25 and damping error 1.5: while moving the current is (w - h v^) / (1 + g), after
    the arrival w / (1 + g), w the planner's input (1e-12 A)."""
    settings = ctl.ControllerSettings(n_min=3, n_min_moving=2, adaptation=True)
    ctrl = ctl.make_controller("offset-free-eompc", MODEL, settings)
    assert ctrl.adaptation is not None
    x, y, after = np.zeros(MODEL.n), 0.0, 0
    ctrl.reset([0.0])
    for k in range(160):
        step = ctrl.step([y], ctl.Reference(np.array([0.2 if k >= 40 else 0.0]), min(60, max(0, 100 - k))))
        u, w = float(step.u[0]), float(step.u_plan[0, 0])
        if step.k_star == 0 and k > 100:
            assert u == pytest.approx(w / (1.0 + ctrl.adaptation.gain()), rel=0, abs=1e-12)
            after += 1
        x = MODEL.A @ x + MODEL.B[:, 0] * (1.25 * u + 1.5 * _velocity(x))
        y = float((MODEL.C @ x)[0])
    assert after == 59 and ctrl.adaptation.gain() > 0.1


def test_with_a_heavier_carriage_the_correction_from_rest_is_in_the_plants_current() -> None:
    """Mass 6 kg (the grid case, 20 % above the plant's default), noise seeds 1-10: d^ leaves the move
    with the friction's -g Fc in it, in the model's units, so read as a current of the plant it was too
    high at rest; a carriage stopped off target was pushed too weakly and crept. Settled within 0.2 s
    after the arrival on 4 of the 10 seeds before FrictionModel.arrive and Adaptation.correct_gain, on 9
    with them (measured; the worst 0.22 s, 0.29 s before)."""
    settled = 0
    for seed in range(1, 11):
        summary = master.run(scenario.load("motor", ["plant.parameters.mass=6", f"noise.seed={seed}"]), logs=[]).summary
        move = summary.moves[0]
        assert summary.rms_error_true_m <= 1.5e-6
        settled += move.settling_time_s is not None and move.settling_time_s - move.motion_time_s <= 0.2
    assert settled >= 8
