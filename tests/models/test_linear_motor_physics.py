"""The linear-motor FMU against analytic results: exact ZOH, stick-slip, the paper's disturbance, cogging."""

from __future__ import annotations

import math

import numpy as np
import pytest
from linear_motor_harness import VERSIONS, table_cogging
from scipy.linalg import expm

MASS, DAMPING, KF = 5.0, 92.5, 20.93
COULOMB, STATIC = 0.30, 0.30


def zoh(h: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation of m x'' = Kf u - b x' over h."""
    a = np.array([[0.0, 1.0], [0.0, -DAMPING / MASS]])
    b = np.array([[0.0], [KF / MASS]])
    block = expm(np.block([[a, b], [np.zeros((1, 3))]]) * h)
    return block[:2, :2], block[:2, 2]


def current(t: float) -> float:
    """A test input that changes at every step: a sine with an offset and a sign change."""
    return 0.4 + 1.5 * math.sin(2 * math.pi * 1.3 * t)


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("h", [0.01, 0.001, 0.0033])
def test_friction_off_matches_exact_zoh_to_1e_9_m_over_1_s(sim, version, h):
    s = sim(version, friction_model="off")
    n_full = int(math.floor(1.0 / h + 1e-9))
    steps = [h] * n_full
    rest = 1.0 - n_full * h
    if rest > 1e-12:
        steps.append(rest)  # 3.3 ms: 303 steps then one of 0.1 ms, ending exactly at 1 s
    state = np.zeros(2)
    worst_x = worst_v = 0.0
    t = 0.0
    for step in steps:
        u = current(t)
        s.set("u", u)
        s.step(step)
        ad, bd = zoh(step)
        state = ad @ state + bd * u
        t += step
        worst_x = max(worst_x, abs(s.get("position") - state[0]))
        worst_v = max(worst_v, abs(s.get("velocity") - state[1]))
    assert s.get("time") == pytest.approx(1.0, abs=1e-12)
    assert abs(state[0]) > 0.01, "the test input must move the carriage"
    assert worst_x < 1e-9, f"max |x - x_zoh| = {worst_x:.3e} m"
    assert worst_v < 1e-9, f"max |v - v_zoh| = {worst_v:.3e} m/s"
    print(f"FMI {version}, h = {h}: max |x - x_zoh| = {worst_x:.2e} m, max |v - v_zoh| = {worst_v:.2e} m/s")


@pytest.mark.parametrize("version", VERSIONS)
def test_steps_shorter_than_and_not_multiples_of_the_internal_step_end_exactly(sim, version):
    s = sim(version, friction_model="off", internal_step=1e-4)
    steps = [3.7e-5, 2.5e-4, 1.23e-4, 1e-4, 7e-6, 0.01, 0.00333] * 5
    state = np.zeros(2)
    t = 0.0
    worst = 0.0
    for k, step in enumerate(steps):
        u = 2.0 if k % 3 else -1.0
        s.set("u", u)
        s.step(step)
        t += step
        ad, bd = zoh(step)
        state = ad @ state + bd * u
        assert s.get("time") == t  # the FMU advances exactly by each requested step
        worst = max(worst, abs(s.get("position") - state[0]))
    assert worst < 1e-12, f"max |x - x_zoh| = {worst:.3e} m"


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
@pytest.mark.parametrize("static", [STATIC, 0.36])
def test_physical_friction_stops_without_sign_chattering(sim, version, static):
    s = sim(version, static_current=static)
    s.run([1.0] * 30, 0.01)  # accelerate for 0.3 s
    rows = s.run([0.05] * 1000, 0.001)  # coast to rest and stay: 0.05 A is inside the band
    velocities = np.array([r[1] for r in rows])
    assert np.all(velocities >= 0.0), "velocity changed sign at rest"
    stop = int(np.argmax(velocities == 0.0))
    assert 0 < stop < 500
    after = np.array([r[0] for r in rows[stop:]])
    assert np.all(velocities[stop:] == 0.0)
    assert np.max(np.abs(after - after[0])) <= 1e-12
    assert all(r[4] for r in rows[stop:])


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
    rows = s.run([-0.369 - 1e-4] * 200, 0.01)  # creeps backwards, far below direction_threshold
    assert rows[-1][1] < 0.0 and abs(rows[-1][1]) < 1e-3
    assert all(r[2] == pytest.approx(COULOMB + table_cogging(r[0]), abs=1e-12) for r in rows)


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
