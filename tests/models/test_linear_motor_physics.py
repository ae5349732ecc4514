"""The linear-motor FMU against analytic results: exact ZOH, stick-slip, the paper's disturbance, cogging."""

from __future__ import annotations

import math

import numpy as np
import pytest
from linear_motor_harness import DAMPING, KF, MASS, VERSIONS, table_cogging
from scipy.optimize import brentq

COULOMB, STATIC = 0.30, 0.30


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("x0", [0.0, 0.2, -0.0137])
@pytest.mark.parametrize("static", [STATIC, 0.36])
def test_physical_friction_holds_any_current_inside_the_static_band(sim, version, x0, static):
    cog = table_cogging(x0)
    for u in np.linspace(-static - cog, static - cog, 9)[1:-1]:
        s = sim(version, initial_position=x0, static_current=static)
        rows = s.run([u] * 100, 0.01)
        positions = np.array([r[0] for r in rows])
        assert np.max(np.abs(positions - x0)) <= 1e-12, f"u = {u}: moved by {np.max(np.abs(positions - x0)):.3e} m"
        assert all(r[1] == 0.0 for r in rows), f"u = {u}: velocity not exactly 0"
        assert all(r[4] for r in rows), f"u = {u}: stuck is not reported"
        # static friction cancels the current and the cogging: the disturbance is -u
        assert rows[-1][2] == pytest.approx(-u, abs=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("static", [STATIC, 0.36])
def test_physical_friction_breaks_away_just_above_the_static_band(sim, version, static):
    cog = table_cogging(0.0)
    for u, sign in ((static - cog + 0.01, 1.0), (-static - cog - 0.01, -1.0)):
        s = sim(version, static_current=static)
        rows = s.run([u] * 20, 0.01)
        assert sign * rows[-1][0] > 1e-5, f"u = {u}: position {rows[-1][0]} after 0.2 s"
        assert not rows[-1][4]


@pytest.mark.parametrize("version", VERSIONS)
def test_physical_reversal_changes_sign_once(sim, version):
    s = sim(version)
    s.run([1.0] * 30, 0.01)
    rows = s.run([-1.0] * 500, 0.001)
    signs = np.sign([r[1] for r in rows])
    signs = signs[signs != 0]
    assert np.count_nonzero(np.diff(signs)) == 1
    assert rows[-1][1] < -0.1


@pytest.mark.parametrize("version", VERSIONS)
def test_physical_stop_is_located_exactly(sim, version):
    """Coasting against Coulomb friction (cogging off) stops where the closed form says, to 1e-10 m."""
    s = sim(version, cogging_scale=0.0)
    s.run([1.0] * 20, 0.01)
    x1, v1 = s.get("position"), s.get("velocity")
    s.run([0.0] * 30, 0.01)
    a, k = DAMPING / MASS, KF / MASS
    f = -k * COULOMB
    t_stop = math.log1p(a * v1 / (k * COULOMB)) / a
    x_stop = x1 + v1 * (1 - math.exp(-a * t_stop)) / a + f * (t_stop - (1 - math.exp(-a * t_stop)) / a) / a
    assert 0.0 < t_stop < 0.3
    assert s.get("velocity") == 0.0
    assert s.get("position") == pytest.approx(x_stop, abs=1e-10)


@pytest.mark.parametrize("version", VERSIONS)
def test_paper_disturbance_at_0_2_m_positive_is_0_369_a(sim, version):
    s = sim(version, friction_model="paper", initial_position=0.2)
    assert s.get("disturbance") == pytest.approx(0.369, abs=1e-12)
    rows = s.run([-0.369] * 100, 0.01)  # the current that cancels it: the carriage stays at rest
    assert max(abs(r[0] - 0.2) for r in rows) < 1e-12
    assert rows[-1][2] == pytest.approx(0.369, abs=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("direction", [1.0, -1.0])
def test_paper_disturbance_at_rest_is_the_table_with_the_last_direction(sim, version, direction):
    s = sim(version, friction_model="paper", initial_position=0.05)
    s.run([direction * 2.0] * 10, 0.01)  # move for 0.1 s in `direction`
    x = s.get("position")
    # cancel the disturbance: the damping brings the carriage to rest, the direction is held
    for _ in range(200):
        s.set("u", -s.get("disturbance"))
        s.step(0.01)
    x, v, d = s.get("position"), s.get("velocity"), s.get("disturbance")
    assert abs(v) < 1e-9
    assert direction * (x - 0.05) > 1e-3
    assert d == pytest.approx(direction * COULOMB + table_cogging(x), abs=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
def test_paper_direction_is_not_flipped_by_slow_creep(sim, version):
    s = sim(version, friction_model="paper", initial_position=0.2)
    rows = s.run([-0.369 - 1e-4] * 200, 0.01)  # creeps backwards by ~45 um, far below direction_hysteresis
    assert rows[-1][1] < 0.0 and abs(rows[-1][1]) < 1e-3
    assert all(r[2] == pytest.approx(COULOMB + table_cogging(r[0]), abs=1e-12) for r in rows)


def paper_reversal(sim, version, n_back, **parameters):
    """Paper model from 0.2 m: 20 ms at +1 A, n_back ms at -1 A, then 300 ms cancelling the disturbance."""
    s = sim(version, friction_model="paper", initial_position=0.2, **parameters)
    rows = s.run([1.0] * 20 + [-1.0] * n_back, 0.001)
    for _ in range(300):
        s.set("u", -s.get("disturbance"))
        s.step(0.001)
        rows.append(s.outputs())
    x = np.array([r[0] for r in rows])
    top = int(np.argmax(x))
    return rows, x[top] - np.min(x[top:])


@pytest.mark.parametrize("version", VERSIONS)
def test_paper_reversal_shorter_than_the_hysteresis_keeps_the_direction(sim, version):
    """A settling correction: back by ~0.75 mm at up to 13 mm/s (a speed threshold of 1 mm/s would flip)."""
    rows, travel = paper_reversal(sim, version, 33)
    assert 0.5e-3 < travel < 0.9e-3, f"reverse travel {travel:.3e} m"
    assert min(r[1] for r in rows) < -5e-3
    assert all(r[2] == pytest.approx(COULOMB + table_cogging(r[0]), abs=1e-12) for r in rows)


@pytest.mark.parametrize("version", VERSIONS)
def test_paper_reversal_longer_than_the_hysteresis_flips_once(sim, version):
    rows, travel = paper_reversal(sim, version, 40)
    assert travel > 1.5e-3
    dirs = [round((r[2] - table_cogging(r[0])) / COULOMB, 9) for r in rows]
    assert set(dirs) == {1.0, -1.0}
    assert np.count_nonzero(np.diff(dirs)) == 1


def _flow(x: float, v: float, f: float, t: float) -> tuple[float, float]:
    """Closed-form solution of v' = f - a v over t."""
    a = DAMPING / MASS
    phi1 = -math.expm1(-a * t) / a
    return x + v * phi1 + f * (t - phi1) / a, v * math.exp(-a * t) + f * phi1


class PaperFlipReference:
    """Paper model, no cogging, from rest at x0 with dir = +1: +1 A for t_a, then -1 A. The carriage turns
    at t_turn (x_ext) and the direction flips where x = x_ext - hysteresis (exact, found by brentq)."""

    def __init__(self, x0: float, t_a: float, hysteresis: float):
        k = KF / MASS
        self.t_a, self.f = t_a, (k * (1 + COULOMB), k * (-1 + COULOMB), k * (-1 - COULOMB))
        self.state_a = _flow(x0, 0.0, self.f[0], t_a)
        a = DAMPING / MASS
        self.t_turn = math.log1p(a * self.state_a[1] / -self.f[1]) / a
        self.x_ext = _flow(*self.state_a, self.f[1], self.t_turn)[0]
        self.x_flip = self.x_ext - hysteresis
        if hysteresis == 0.0:
            tau = self.t_turn
        else:
            tau = brentq(
                lambda t: _flow(*self.state_a, self.f[1], t)[0] - self.x_flip,
                self.t_turn,
                self.t_turn + 1.0,
                xtol=1e-17,
                rtol=1e-15,
                maxiter=200,
            )
        self.t_flip = t_a + tau
        self.state_flip = (self.x_flip, _flow(*self.state_a, self.f[1], tau)[1])

    def __call__(self, t: float) -> tuple[float, float, float]:
        """(position, velocity, Coulomb part of the disturbance) at time t."""
        if t <= self.t_a:
            return (*_flow(0.2, 0.0, self.f[0], t), COULOMB)
        if t < self.t_flip:
            return (*_flow(*self.state_a, self.f[1], t - self.t_a), COULOMB)
        return (*_flow(*self.state_flip, self.f[2], t - self.t_flip), -COULOMB)


def paper_flip(hysteresis: float) -> tuple[PaperFlipReference, dict]:
    """The exact reference of a 0.1 s push and reversal from 0.2 m (cogging off), and the FMU's parameters."""
    ref = PaperFlipReference(0.2, 0.1, hysteresis)
    assert ref.t_turn > 0.02 and ref.t_flip - ref.t_a >= ref.t_turn
    params = dict(friction_model="paper", initial_position=0.2, cogging_scale=0.0, direction_hysteresis=hysteresis)
    return ref, params


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("hysteresis", [1e-3, 2.5e-4, 0.0])
def test_paper_direction_flips_exactly_when_the_reverse_travel_reaches_the_hysteresis(sim, version, hysteresis):
    # 10 ms steps: the flip falls inside an internal step; the trajectory after it is the exact one
    ref, params = paper_flip(hysteresis)
    s = sim(version, **params)
    worst = 0.0
    coulomb = []
    for k in range(60):
        s.set("u", 1.0 if k < 10 else -1.0)
        s.step(0.01)
        x, v, d = ref(s.time)
        assert s.get("disturbance") == pytest.approx(d, abs=1e-12), f"t = {s.time}"
        worst = max(worst, abs(s.get("position") - x), abs(s.get("velocity") - v))
        coulomb.append(s.get("disturbance"))
    assert s.time > ref.t_flip + 0.1
    assert np.count_nonzero(np.diff(coulomb)) == 1
    # a flip displaced by dx changes x 0.1 s later by ~ 0.6 A Kf/m dx / |v| 0.1 s ~ 10 dx
    assert worst < 1e-11, f"max deviation from the exact trajectory {worst:.3e}"


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("hysteresis", [1e-3, 2.5e-4, 0.0])
def test_paper_direction_flip_is_located_to_1e_9_m(sim, version, hysteresis):
    # stop 10 ns before and after the flip: the position there is x_ext - hysteresis to well below 1e-9 m
    ref, params = paper_flip(hysteresis)
    s = sim(version, **params)
    s.set("u", 1.0)
    for _ in range(10):
        s.step(0.01)
    s.set("u", -1.0)
    while s.time + 0.01 < ref.t_flip - 1e-8:
        s.step(0.01)
    s.step(ref.t_flip - 1e-8 - s.time)
    assert s.get("disturbance") == COULOMB
    assert s.get("position") - ref.x_flip == pytest.approx(0.0, abs=1e-9)
    if hysteresis > 0.0:
        assert s.get("position") > ref.x_flip  # the reverse travel is still short of the hysteresis
    else:
        assert s.get("velocity") > 0.0  # still moving along dir, just before the turning point
    s.step(2e-8)
    assert s.get("disturbance") == -COULOMB
    assert s.get("position") - ref.x_flip == pytest.approx(0.0, abs=1e-9)
    if hysteresis > 0.0:
        assert s.get("position") < ref.x_flip
    else:
        assert s.get("velocity") < 0.0


@pytest.mark.parametrize("version", VERSIONS)
def test_paper_hysteresis_0_is_the_sign_of_the_velocity(sim, version):
    s = sim(version, friction_model="paper", initial_position=0.05, direction_hysteresis=0.0)
    currents = [1.2 * math.sin(0.11 * k) + 0.25 * math.sin(0.53 * k) for k in range(400)]
    rows = s.run(currents, 0.01)
    moving = [r for r in rows if r[1] != 0.0]
    assert len(moving) == len(rows)
    assert np.count_nonzero(np.diff(np.sign([r[1] for r in rows]))) >= 4
    for x, v, d, _, _ in moving:
        assert d == pytest.approx(math.copysign(COULOMB, v) + table_cogging(x), abs=1e-12)


@pytest.mark.parametrize("version", VERSIONS)
def test_paper_direction_and_extreme_survive_state_save_and_restore(sim, version):
    """Save in the middle of a reversal (0.35 mm back): the continuation flips only once the travel since
    the saved extreme reaches 1 mm, in the same instance and in a fresh one that deserialises the state."""
    s = sim(version, friction_model="paper", initial_position=0.2)
    s.run([1.0] * 20 + [-1.0] * 30, 0.001)
    state = s.fmu.getFMUState()
    blob = s.fmu.serializeFMUState(state)
    t_saved = s.time
    continuation = [-1.0] * 25 + [0.4] * 30
    expected = s.run(continuation, 0.001)
    dirs = [round((r[2] - table_cogging(r[0])) / COULOMB, 9) for r in expected]
    assert dirs[0] == 1.0 and np.count_nonzero(np.diff(dirs)) == 1, "the continuation must flip once"

    s.run([0.7] * 50, 0.001)  # move elsewhere, then restore
    s.fmu.setFMUState(state)
    s.time = t_saved
    assert s.run(continuation, 0.001) == expected
    s.fmu.freeFMUState(state)

    fresh = sim(version, friction_model="paper", initial_position=0.2)
    deserialise = fresh.fmu.deSerializeFMUstate if version == 2 else fresh.fmu.deserializeFMUState
    restored = deserialise(blob)
    fresh.fmu.setFMUState(restored)
    fresh.fmu.freeFMUState(restored)
    fresh.time = t_saved
    assert fresh.run(continuation, 0.001) == expected


@pytest.mark.parametrize("version", VERSIONS)
def test_cogging_output_is_the_periodic_table(sim, version):
    for x in [0.0, 0.0123, 0.02, 0.0299, 0.2, 0.2175, -0.0071, -0.4567, 1.0001]:
        s = sim(version, initial_position=x)
        assert s.get("cogging") == pytest.approx(table_cogging(x), abs=1e-12), f"x = {x}"
        period = sim(version, initial_position=x + 0.03 * 7)
        assert period.get("cogging") == pytest.approx(table_cogging(x), abs=1e-9), f"x = {x} + 7 periods"
        scaled = sim(version, initial_position=x, cogging_period=0.06, cogging_scale=0.5)
        assert scaled.get("cogging") == pytest.approx(table_cogging(x, 0.06, 0.5), abs=1e-12), f"x = {x}, P = 0.06"
        s.free(), period.free(), scaled.free()


@pytest.mark.parametrize("version", VERSIONS)
def test_friction_off_has_no_cogging_and_no_disturbance(sim, version):
    s = sim(version, friction_model="off", initial_position=0.2)
    rows = s.run([0.5] * 10, 0.01)
    assert all(r[2] == 0.0 and r[3] == 0.0 and not r[4] for r in rows)
