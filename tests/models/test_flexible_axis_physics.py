"""The flexible-axis FMU against analytic results: the exact ZOH solution of the 4-state linear model,
its documented poles and resonance, and motor stick-slip against an independent event-driven reference
(scipy expm and brentq)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from flexible_axis_harness import DEFAULTS, VERSIONS, motion_input, state_matrices, states, zoh
from scipy.linalg import expm
from scipy.optimize import brentq

from models import build as models_build

README = Path(models_build.__file__).resolve().parent / "flexible_axis" / "README.md"
# documented in README.md (12 significant digits), from the eigenvalues of A with the default parameters
NATURAL_HZ = 14.5099016927  # |lambda| / (2 pi) of the resonant pair
DAMPING_RATIO = 0.0326347318372  # -Re(lambda) / |lambda|
DAMPED_HZ = 14.5021729251  # Im(lambda) / (2 pi)
REAL_POLE = -6.21615402123  # 1/s, the rigid-body velocity mode; the other real pole is 0 (the position)
STATIC = DEFAULTS["static_current"]


def resonance(poles: np.ndarray) -> tuple[float, float, float]:
    pair = poles[np.argmax(poles.imag)]
    return abs(pair) / (2 * math.pi), -pair.real / abs(pair), pair.imag / (2 * math.pi)


def test_documented_poles_are_the_eigenvalues_of_the_default_model():
    poles = np.linalg.eigvals(state_matrices()[0])
    natural, ratio, damped = resonance(poles)
    assert natural == pytest.approx(NATURAL_HZ, rel=1e-9)
    assert ratio == pytest.approx(DAMPING_RATIO, rel=1e-9)
    assert damped == pytest.approx(DAMPED_HZ, rel=1e-9)
    real = np.sort(poles[poles.imag == 0].real)
    assert real[0] == pytest.approx(REAL_POLE, rel=1e-9) and abs(real[1]) < 1e-12
    assert 10.0 <= natural <= 20.0 and 0.02 <= ratio <= 0.05  # a lightly damped resonance in 10-20 Hz
    text = README.read_text()
    for value in (NATURAL_HZ, DAMPING_RATIO, DAMPED_HZ, REAL_POLE):
        assert f"{value:.12g}" in text, f"{value:.12g} is not in {README.name}"


@pytest.mark.parametrize("version", VERSIONS)
def test_poles_identified_from_the_fmu_are_the_documented_ones(axis_sim, version):
    """Friction off, the outputs are the full state: X+ = Ad X + Bd u fitted by least squares on the
    FMU's own trajectory; the continuous poles log(eig(Ad)) / h give the resonance to 1e-9 relative."""
    h = 0.01
    s = axis_sim(version, friction="off")
    rng = np.random.default_rng(6)
    currents = rng.uniform(-1.5, 1.5, 120)
    xs = [states(s)]
    for u in currents:
        s.set("motor_current", u)
        s.step(h)
        xs.append(states(s))
    xs = np.array(xs)
    regressors = np.column_stack([xs[:-1], currents])
    fitted, *_ = np.linalg.lstsq(regressors, xs[1:], rcond=None)
    ad = fitted[:4].T
    poles = np.log(np.linalg.eigvals(ad).astype(complex)) / h
    natural, ratio, damped = resonance(poles)
    print(f"FMI {version}: identified {natural:.12g} Hz, damping ratio {ratio:.12g}, poles {np.sort_complex(poles)}")
    assert natural == pytest.approx(NATURAL_HZ, rel=1e-9)
    assert ratio == pytest.approx(DAMPING_RATIO, rel=1e-9)
    assert damped == pytest.approx(DAMPED_HZ, rel=1e-9)
    real = np.sort(poles[np.abs(poles.imag) < 1e-9].real)
    assert real[0] == pytest.approx(REAL_POLE, rel=1e-9) and abs(real[1]) < 1e-9


def test_a_0_15_m_move_in_0_5_s_needs_currents_well_inside_3_a(axis_sim):
    """The minimum-energy current (10 ms ZOH) that moves the axis by 0.15 m and stops it in 0.5 s peaks
    at about 1.07 A (+ 0.2 A Coulomb friction); applied to the FMU without friction, the load arrives."""
    h, n = 0.01, 50
    ad, bd = zoh(h)
    reach = np.column_stack([np.linalg.matrix_power(ad, n - 1 - j) @ bd for j in range(n)])
    currents = np.linalg.lstsq(reach, np.array([0.15, 0.0, 0.15, 0.0]), rcond=None)[0]
    peak = float(np.max(np.abs(currents)))
    s = axis_sim(3, friction="off")
    s.run(list(currents), h)
    print(f"minimum-energy 0.15 m in 0.5 s: peak {peak:.3f} A, rms {np.sqrt(np.mean(currents**2)):.3f} A")
    assert peak + DEFAULTS["coulomb_current"] < 1.5
    assert np.max(np.abs(states(s) - [0.15, 0.0, 0.15, 0.0])) < 1e-9


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("static", [STATIC, 0.25])
@pytest.mark.parametrize("x0", [0.0, 0.137])
def test_physical_friction_holds_any_current_inside_the_static_band(axis_sim, version, static, x0):
    for u in np.linspace(-static, static, 7):
        s = axis_sim(version, initial_position=x0, static_current=static)
        rows = s.run([u] * 100, 0.01)  # 1 s
        moved = max(max(abs(r[0] - x0), abs(r[2] - x0)) for r in rows)
        assert moved <= 1e-12, f"u = {u}: moved by {moved:.3e} m"
        assert all(r[1] == 0.0 and r[3] == 0.0 for r in rows), f"u = {u}: velocity not exactly 0"
        assert all(r[5] for r in rows), f"u = {u}: stuck is not reported"
        assert rows[-1][4] == pytest.approx(-u, abs=1e-15)  # static friction cancels the current


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("static", [STATIC, 0.25])
def test_physical_friction_breaks_away_just_above_the_static_band(axis_sim, version, static):
    for u, sign in ((static + 0.01, 1.0), (-static - 0.01, -1.0)):
        s = axis_sim(version, static_current=static)
        rows = s.run([u] * 20, 0.01)
        assert sign * rows[-1][0] > 1e-5, f"u = {u}: load position {rows[-1][0]} after 0.2 s"
        assert sign * rows[0][3] > 0.0 and not rows[-1][5]
        assert rows[-1][4] == -sign * DEFAULTS["coulomb_current"]  # Coulomb friction against the motion


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("internal_step", [3e-5, 7.7e-5, 1e-3])
def test_stick_slip_does_not_depend_on_the_internal_step(axis_sim, version, internal_step):
    """Stops and breakaways are located inside the internal steps: the trajectory with the default
    1e-4 s agrees with other step lengths to 1e-9 m (detection at step ends would differ by ~v dt)."""
    currents = motion_input(120)
    reference = np.array(axis_sim(version).run(currents, 0.01))
    rows = np.array(axis_sim(version, internal_step=internal_step).run(currents, 0.01))
    assert np.any(reference[:, 5]) and not np.all(reference[:, 5])
    worst = float(np.max(np.abs(rows[:, [0, 2]] - reference[:, [0, 2]])))
    print(f"internal_step {internal_step}: max position difference {worst:.2e} m")
    assert worst < 1e-9
    assert np.array_equal(rows[:, 5], reference[:, 5])


class Reference:
    """An independent event-driven solution of the friction model (README.md): the exact linear flows
    with scipy's expm, the first event of each regime bracketed on a fine grid and found by brentq."""

    def __init__(self, p: dict = DEFAULTS, grid: int = 16):
        self.p, self.grid = p, grid
        self.a, _ = state_matrices(p)
        self.m = np.zeros((5, 5))
        self.m[:4, :4] = self.a
        self.m[1, 4] = 1.0
        k, c, m2 = p["stiffness"], p["coupling_damping"], p["load_mass"]
        self.s = np.array([[0.0, 1.0], [-k / m2, -(c + p["load_damping"]) / m2]])

    def net(self, x, i):
        p = self.p
        return i + (-p["stiffness"] * (x[0] - x[2]) - p["coupling_damping"] * (x[1] - x[3])) / p["force_constant"]

    def regime(self, x, i):
        """(held, direction, friction current)"""
        fc, fs = self.p["coulomb_current"], self.p["static_current"]
        if x[1] != 0.0:
            d = 1.0 if x[1] > 0 else -1.0
        elif abs(self.net(x, i)) <= fs:
            return True, 0.0, -self.net(x, i)
        else:
            d = 1.0 if self.net(x, i) > 0 else -1.0
        return False, d, -d * fc

    def flow(self, x, held, acceleration, t):
        if held:
            q = expm(self.s * t) @ np.array([x[2] - x[0], x[3]])
            return np.array([x[0], 0.0, x[0] + q[0], q[1]])
        e = expm(self.m * t)
        return e[:4, :4] @ x + e[:4, 4] * acceleration

    def gauge(self, t, x, i, held, direction, acceleration):
        """At t after x: crosses zero at the next event, the breakaway when held, the stop when sliding."""
        y = self.flow(x, held, acceleration, t)
        return abs(self.net(y, i)) - self.p["static_current"] if held else -direction * y[1]

    def step(self, x, i, h):
        left = h
        fs = self.p["static_current"]
        for _ in range(50):
            held, direction, d = self.regime(x, i)
            a = self.p["force_constant"] * (i + d) / self.p["motor_mass"]
            event = (x, i, held, direction, a)
            ts = np.linspace(0.0, left, self.grid + 1)
            values = [self.gauge(t, *event) for t in ts[1:]]
            first = next((j for j, g in enumerate(values) if (g > 0 if held else g >= 0)), None)
            if first is None:
                return self.flow(x, held, a, left)
            lo, hi = ts[first], ts[first + 1]
            t = hi if values[first] == 0 else brentq(self.gauge, lo, hi, args=event, xtol=1e-20, rtol=8.9e-16)
            y = self.flow(x, held, a, t)
            while held and not abs(self.net(y, i)) > fs and t < hi:
                t = np.nextafter(t, hi)  # brentq may stop a rounding short of the breakaway
                y = self.flow(x, held, a, t)
            x = y
            if not held:
                x[1] = 0.0
            left -= t
            if left <= 0.0:
                return x
        raise AssertionError("more than 50 events in one step")


@pytest.mark.parametrize("version", VERSIONS)
def test_stick_slip_matches_an_independent_event_driven_reference(axis_sim, version):
    currents = motion_input(90, offset=20)
    s = axis_sim(version)
    reference = Reference()
    x = np.zeros(4)
    worst = 0.0
    stuck = []
    for u in currents:
        s.set("motor_current", u)
        s.step(0.01)
        x = reference.step(x, u, 0.01)
        stuck.append(s.get("stuck"))
        worst = max(worst, abs(s.get("motor_position") - x[0]), abs(s.get("load_position") - x[2]))
    print(f"FMI {version}: max position difference to the event-driven reference {worst:.2e} m")
    assert any(stuck) and not all(stuck)
    assert worst < 1e-9
