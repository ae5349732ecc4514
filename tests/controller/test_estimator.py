"""Estimator poles: the paper's L, pole placement, Kalman filter, and the EOMPC rule."""

import numpy as np
import pytest

from controller import (
    PAPER_ESTIMATOR_GAIN,
    PAPER_MODEL,
    ControllerSettings,
    EstimatorSettings,
    Reference,
    SettingsError,
    augment,
    bandwidth_poles,
    make_controller,
)
from controller.estimator import design_estimator

DT = 0.01


def decay_hz(z):
    return -np.log(np.abs(z)) / (2 * np.pi * DT)


def test_paper_gain_is_a_predictor_gain_with_poles_at_about_13_5_hz():
    aug = augment(PAPER_MODEL)
    est = design_estimator(aug, EstimatorSettings(gain=PAPER_ESTIMATOR_GAIN), allow_bandwidth_fallback=False)
    L = PAPER_ESTIMATOR_GAIN.reshape(3, 1)
    predictor_poles = np.linalg.eigvals(aug.A - L @ aug.C)
    np.testing.assert_allclose(np.sort_complex(est.poles), np.sort_complex(predictor_poles), atol=1e-9)
    assert np.all(np.abs(np.abs(est.poles) - 0.42) < 0.012)  # |z| ~ 0.42 (0.419 and 0.429)
    assert np.all(np.abs(decay_hz(est.poles) - 13.5) < 0.4)  # 13.46, 13.46 and 13.86 Hz
    # used literally as a filter gain the poles would be elsewhere (docs/conventions.md §3): one near -0.93
    literal = np.linalg.eigvals((np.eye(3) - L @ aug.C) @ aug.A)
    assert np.min(literal.real) == pytest.approx(-0.9345, abs=1e-3)


@pytest.mark.parametrize("form", ["filter", "predictor"])
def test_pole_placement_for_13_hz_gives_the_requested_poles(form):
    aug = augment(PAPER_MODEL)
    requested = bandwidth_poles(13.0, 3, DT)
    np.testing.assert_allclose(np.abs(requested), np.exp(-2 * np.pi * 13.0 * DT), rtol=1e-15)
    est = design_estimator(aug, EstimatorSettings(bandwidth_hz=13.0), allow_bandwidth_fallback=False)
    np.testing.assert_allclose(np.sort_complex(est.poles), np.sort_complex(requested), atol=1e-9)
    # an explicit gain of either form reproduces them too
    L = est.L if form == "filter" else aug.A @ est.L
    est2 = design_estimator(aug, EstimatorSettings(gain=L, gain_form=form), allow_bandwidth_fallback=False)
    np.testing.assert_allclose(np.sort_complex(est2.poles), np.sort_complex(requested), atol=1e-9)
    explicit = design_estimator(aug, EstimatorSettings(poles=tuple(requested)), allow_bandwidth_fallback=False)
    np.testing.assert_allclose(np.sort_complex(explicit.poles), np.sort_complex(requested), atol=1e-9)


def steady_state_kalman_gain(A, C, Q, R, steps=20000):
    """The filter-form gain the time-varying Kalman filter converges to, by running its covariance
    recursion (a-priori P): L_k = P_k C' inv(C P_k C' + R), P_k+1 = A (I - L_k C) P_k A' + Q."""
    P = Q.copy()
    for _ in range(steps):
        L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
        P_next = A @ (P - L @ C @ P) @ A.T + Q
        P_next = 0.5 * (P_next + P_next.T)
        if np.max(np.abs(P_next - P)) <= 1e-15 * np.max(np.abs(P)):
            break
        P = P_next
    return P @ C.T @ np.linalg.inv(C @ P @ C.T + R)


def test_kalman_filter_gain_is_the_limit_of_the_kalman_recursion():
    aug = augment(PAPER_MODEL)
    Q, R = np.diag([1e-6, 1e-6, 1e-4]), np.array([[(0.5e-6) ** 2]])
    est = design_estimator(aug, EstimatorSettings(kalman_q=np.diag(Q), kalman_r=R), allow_bandwidth_fallback=False)
    assert est.source == "kalman"
    assert np.all(np.abs(est.poles) < 1.0)
    np.testing.assert_allclose(est.L, steady_state_kalman_gain(aug.A, aug.C, Q, R), rtol=1e-6)
    # and the poles reported are those of the filter's error dynamics (I - L C) A
    np.testing.assert_allclose(
        np.sort_complex(est.poles), np.sort_complex(np.linalg.eigvals((np.eye(3) - est.L @ aug.C) @ aug.A)), atol=1e-12
    )


def test_only_one_gain_source_may_be_given():
    with pytest.raises(SettingsError, match="at most one of gain, poles, kalman"):
        EstimatorSettings(gain=PAPER_ESTIMATOR_GAIN, poles=(0.4, 0.41, 0.42))
    with pytest.raises(SettingsError, match="kalman_q, kalman_r: expected both"):
        EstimatorSettings(kalman_q=1.0)


def test_eompc_places_its_own_estimator_when_the_gain_is_for_the_augmented_model():
    ctrl = make_controller(
        "eompc", PAPER_MODEL, ControllerSettings(estimator=EstimatorSettings(gain=PAPER_ESTIMATOR_GAIN))
    )
    assert ctrl.estimator_poles.shape == (2,)
    assert ctrl.estimator_source.startswith("bandwidth 13.5 Hz")
    np.testing.assert_allclose(
        np.sort_complex(ctrl.estimator_poles), np.sort_complex(bandwidth_poles(13.5, 2, DT)), atol=1e-9
    )
    offset_free = make_controller(
        "offset-free-eompc", PAPER_MODEL, ControllerSettings(estimator=EstimatorSettings(gain=PAPER_ESTIMATOR_GAIN))
    )
    assert offset_free.estimator_poles.dtype == complex and offset_free.estimator_poles.shape == (3,)


def test_disturbance_estimate_converges_to_a_constant_input_disturbance(paper_controller, sim):
    ctrl = paper_controller("offset-free-eompc")
    run = sim.run(ctrl, moves=(), duration=1.0, disturbance=lambda y: 0.369)
    assert run.steps[-1].d_hat[0] == pytest.approx(0.369, abs=1e-9)


def test_the_controller_estimate_is_the_prediction_and_correction_of_eq_3_4(paper_controller):
    """The controller folds Eq. (3)-(4) into one map on its sample vector: check it step by step."""
    ctrl = paper_controller("offset-free-eompc")
    est = ctrl.estimator
    A, B, C = est.A, est.B, est.C
    ctrl.reset([0.0])
    x = np.zeros(3)  # x~_0|0 at rest at 0 (d^ = 0)
    u = np.zeros(1)
    for k, y in enumerate([0.0, 1e-4, 3e-4, 2e-4, 5e-4]):
        step = ctrl.step(np.array([y]), Reference(np.array([0.2]), 60 - k))
        x_pred = A @ x + B @ u  # Eq. (3)
        x = x_pred + est.L @ (np.array([y]) - C @ x_pred)  # Eq. (4)
        np.testing.assert_allclose(np.concatenate([step.x_hat, step.d_hat]), x, rtol=1e-12, atol=1e-15)
        u = step.u
