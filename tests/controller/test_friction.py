"""The hold of controller.friction: static friction holds a carriage at rest, the disturbance estimate
does not integrate while it is held, and only a significant mean error ends the hold."""

import numpy as np
import pytest

import controller as ctl
from controller.friction import FrictionModel

# States [position, velocity, d]: the rows pick the estimated output and velocity.
ROWS = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def held(band=1e-6):
    model = FrictionModel(0.3, band, 1e-3, ROWS)
    model.reset()
    return model


def at_rest(y, d_hat):
    return np.array([y, 0.0, d_hat])


def test_a_hold_on_target_survives_noise():
    """2 um noise around the set point, 2000 samples: the hold is never ended by chance."""
    model, rng = held(), np.random.default_rng(5)
    for y in 2e-6 * rng.standard_normal(2000):
        known, u_hold = model.disturbance(at_rest(y, 0.05), y, 0.0, 0)
        assert model.holding and u_hold == 0.0
        assert known == pytest.approx(-0.05)  # static friction cancels u + d^: the model rests


def test_a_carriage_stuck_off_target_ends_the_hold():
    """Stuck 3 um off with 0.5 um noise: the mean of the hold's samples ends it within 10 samples."""
    model, rng = held(), np.random.default_rng(1)
    samples = 0
    while model.holding and samples < 50:
        y = 3e-6 + 0.5e-6 * rng.standard_normal()
        known, u_hold = model.disturbance(at_rest(y, 0.0), y, 0.0, 0)
        samples += 1
    assert samples < 10 and u_hold is None
    assert known == pytest.approx(+0.3)  # moving back towards the set point (error < 0): friction +Fc


def test_a_new_move_ends_the_hold_and_friction_opposes_the_planned_direction():
    model = held()
    known, u_hold = model.disturbance(at_rest(0.0, 0.0), 0.0, 0.2, 60)
    assert not model.holding and u_hold is None and known == pytest.approx(-0.3)


def test_the_hold_current_is_the_least_norm_current_the_band_holds():
    """Cogging estimate beyond Fc/2 = 0.15 A: the hold current is the smallest that keeps u + d^ in the band."""
    model = held()
    _, u_hold = model.disturbance(at_rest(0.0, 0.25), 0.0, 0.0, 0)
    assert u_hold == pytest.approx(-0.1)


def test_paper_settings_build_no_friction_model():
    controller = ctl.make_controller("offset-free-eompc", ctl.PAPER_MODEL, ctl.ControllerSettings())
    assert controller.friction is None
    tuned = ctl.ControllerSettings(friction_coulomb=0.3)
    assert ctl.make_controller("eompc", ctl.PAPER_MODEL, tuned).friction is None  # no disturbance model
    assert ctl.make_controller("offset-free-mpc", ctl.PAPER_MODEL, tuned).friction is not None
