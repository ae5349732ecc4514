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


def alternating(offset, spread, n):
    """Measurements offset +- spread in turn: a hold whose mean is known exactly at every sample."""
    return [offset + spread * (1.0 if k % 2 else -1.0) for k in range(n)]


def learned(std, samples=40, seed=2):
    """A model that rested ``samples`` samples on the set point with white noise of ``std``, then moved."""
    model, rng = held(), np.random.default_rng(seed)
    for y in std * rng.standard_normal(samples):
        model.disturbance(at_rest(y, 0.0), y, 0.0, 0)
    model.disturbance(at_rest(0.0, 0.0), 0.0, 0.0, 5)  # a move ends the hold
    return model


def samples_held(model, measurements):
    """Samples until the hold ends (None: it held throughout); the first sample begins the hold."""
    for k, y in enumerate(measurements, start=1):
        model.disturbance(at_rest(y, 0.0), y, 0.0, 0)
        if k > 1 and not model.holding:
            return k
    return None


def test_a_hold_learns_the_noise_at_rest_and_the_band_is_at_least_that():
    """40 held samples give the noise to 40 % on 20 seeds (0.66-1.35 of it): 2 um noise widens the 1 um
    band to it, 0.5 um leaves it; before 10 samples nothing is known; a new run forgets it."""
    for seed in range(20):
        assert learned(2e-6, seed=seed).noise_std == pytest.approx(2e-6, rel=0.4)
        assert learned(0.5e-6, seed=seed).band() == 1e-6
    model, rng = held(), np.random.default_rng(3)
    for k, y in enumerate(2e-6 * rng.standard_normal(40), start=1):
        model.disturbance(at_rest(y, 0.0), y, 0.0, 0)
        assert (model.noise_std > 0.0) == (k >= 10)
    assert model.band() == model.noise_std > 1e-6
    model.reset()
    assert model.noise_std == 0.0 and model.band() == 1e-6


def test_a_carriage_that_drifts_while_held_does_not_widen_the_band():
    """A plant without static friction drifts while 'held' (the `paper` plant's servo hold moved 318 um):
    300 um at a constant acceleration over 40 samples, with 0.5 um noise, still gives 0.5 um (to 40 %),
    from the second differences of the measurements (their plain spread is about 90 um)."""
    for seed in range(10):
        model, rng = held(band=1.0), np.random.default_rng(seed)  # a wide band: the hold is not ended
        k = np.arange(40)
        for y in 300e-6 * (k / 39.0) ** 2 + 0.5e-6 * rng.standard_normal(40):
            model.disturbance(at_rest(y, 0.0), y, 0.0, 0)
        assert model.holding and model.noise_std == pytest.approx(0.5e-6, rel=0.4)


def test_a_carriage_resting_inside_the_noise_is_not_corrected():
    """Resting 1.5 um off, its mean known exactly: with 2 um noise learned (band 1.96 um) the hold holds
    for 2000 samples; with 0.5 um noise (band 1 um) it ends at the fifth sample."""
    wide = learned(2e-6)
    assert wide.band() == pytest.approx(1.96e-6, abs=0.01e-6)
    assert samples_held(wide, alternating(1.5e-6, 2e-6, 2000)) is None
    assert samples_held(learned(0.5e-6), alternating(1.5e-6, 0.5e-6, 2000)) == 5


def test_with_the_noise_known_a_carriage_off_target_is_seen_sooner():
    """3 um off with 2 um noise, 20 seeds: 3 standard errors of the learned noise end the hold after 6
    samples (median); not yet known, 5 standard errors of the hold's own spread after 8."""
    learned_noise, own_spread = [], []
    for seed in range(20):
        ys = list(3e-6 + 2e-6 * np.random.default_rng(100 + seed).standard_normal(300))
        learned_noise.append(samples_held(learned(2e-6, seed=seed), ys))
        own_spread.append(samples_held(held(), ys))
    assert None not in learned_noise and None not in own_spread
    assert np.median(learned_noise) == 6 and np.median(own_spread) == 8


def test_from_the_arrival_the_friction_is_in_the_models_units():
    """Gain error g = -0.2 after a move in +: d^ gives up the -g Fc it took while moving, the level
    from rest and the hold's band count 1 + g times, and a new move restores the plant's units."""
    model = FrictionModel(0.3, 1e-6, 1e-3, ROWS)
    model.reset()
    x = np.array([0.0, 0.05, 0.1])
    model.disturbance(x, 0.0, 0.2, 10)  # moving in +: the direction of the last motion
    x_hat = np.array([0.2 - 10e-6, 0.0, 0.1])
    model.arrive(-0.2, x_hat)
    assert x_hat[2] == pytest.approx(0.1 - 0.2 * 0.3 * 1.0, abs=1e-15)
    known, u_hold = model.disturbance(x_hat, 0.2 - 10e-6, 0.2, 0)  # 10 um short, at rest: not held
    assert u_hold is None and known == pytest.approx(-0.3 * 0.8, abs=1e-15)
    rest = at_rest(0.2, -0.2)
    model._start_hold()
    known, u_hold = model.disturbance(rest, 0.2, 0.2, 0)
    assert u_hold == pytest.approx(0.2 - 0.5 * 0.3 * 0.8, abs=1e-15)  # clip(0, -d^ - Fc (1 + g) / 2, ...)
    known, u_hold = model.disturbance(x, 0.0, 0.4, 10)
    assert model.scale == 1.0 and known == pytest.approx(-0.3, abs=1e-15)


# The end of a hold (FrictionModel.rest_state): ROWS' model rests at output 1 in the state [1, 0].
REST = np.array([1.0, 0.0])


def resting(std=0.5e-6, seed=3):
    """A model with rest_state that has learned the noise (40 samples on the set point), then moved."""
    model, rng = FrictionModel(0.3, 1e-6, 1e-3, ROWS, rest_state=REST), np.random.default_rng(seed)
    model.reset()
    for y in std * rng.standard_normal(40):
        model.disturbance(at_rest(y, 0.0), y, 0.0, 0)
    model.disturbance(at_rest(0.0, 0.0), 0.0, 0.0, 5)  # a move ends that hold
    return model


def hold_until_broken(model, measurements, estimate_error):
    """Hold on ``measurements`` (the estimate off each by ``estimate_error``) until the hold ends; the
    estimate of the sample that ended it, after the call, and the known disturbance."""
    model.disturbance(at_rest(measurements[0], 0.02), measurements[0], 0.0, 0)  # arrived, at rest: held
    assert model.holding
    for y in measurements[1:]:
        x_hat = at_rest(y + estimate_error, 0.02)
        known, _ = model.disturbance(x_hat, y, 0.0, 0)
        if not model.holding:
            return x_hat, known
    raise AssertionError("the hold did not end")


def test_a_hold_that_ends_off_target_sets_the_estimate_at_rest_at_its_mean():
    """Stuck 1.8 um off (measurements 1.8 +- 0.3 um; entered inside 2 bands, ended beyond 1), the estimate
    1.2 um off them: the correction starts from the mean of the hold's measurements, at rest, and d^ is
    left as it was."""
    model = resting()
    measurements = alternating(1.8e-6, 0.3e-6, 12)
    x_hat, known = hold_until_broken(model, measurements, 1.2e-6)
    n = model._count
    assert x_hat[0] == pytest.approx(np.mean(measurements[:n]), abs=1e-15)
    assert x_hat[1] == 0.0 and x_hat[2] == 0.02
    assert known == pytest.approx(+0.3)  # the direction from the mean: back towards the set point


def test_a_carriage_that_moved_while_held_keeps_its_estimate():
    """The hold's measurements spread wider than 2 sigma^ (a carriage creeping 1 um a sample while held,
    with 0.5 um noise): they are not a carriage at rest, and the estimate is not moved."""
    model = resting()
    measurements = [1.5e-6 + 1e-6 * k for k in range(12)]
    x_hat, _ = hold_until_broken(model, measurements, 0.7e-6)
    n = model._count
    assert x_hat[0] == pytest.approx(measurements[n - 1] + 0.7e-6, abs=1e-15)


def test_before_the_noise_is_known_a_hold_keeps_its_estimate():
    """No hold of 10 samples yet, so no sigma^ to tell rest from motion: the estimate is not moved."""
    model = FrictionModel(0.3, 1e-6, 1e-3, ROWS, rest_state=REST)
    model.reset()
    measurements = alternating(1.8e-6, 0.3e-6, 9)
    x_hat, _ = hold_until_broken(model, measurements, 1.2e-6)
    assert model.noise_std == 0.0
    assert x_hat[0] == pytest.approx(measurements[model._count - 1] + 1.2e-6, abs=1e-15)


def test_the_rest_state_is_the_models_state_at_rest_at_output_one():
    """The paper's model integrates: its rest state at y = 1 has C x = 1 and no velocity. A model with a
    spring does not rest at every output with no input: it has none."""
    controller = ctl.make_controller("offset-free-eompc", ctl.PAPER_MODEL, ctl.ControllerSettings(friction_coulomb=0.3))
    rest = controller.friction.rest_state
    model = ctl.PAPER_MODEL
    assert (model.C @ rest)[0] == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(model.A @ rest, rest, rtol=0, atol=1e-12)
    spring = ctl.LTIModel(A=[[0.9, 0.05], [0.0, 0.8]], B=[[0.0], [0.1]], C=[[1.0, 0.0]], dt=0.01)
    with_spring = ctl.make_controller("offset-free-eompc", spring, ctl.ControllerSettings(friction_coulomb=0.3))
    assert with_spring.friction.rest_state is None
