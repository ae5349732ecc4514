"""The second plant through the whole product: the flexible-axis FMU, a model identified from it, and
offset-free EOMPC on it. Real FMU, real identification experiment, real controllers."""

import numpy as np
import pytest
from scipy.linalg import expm

from cosim import identify as idm
from cosim import master, scenario
from cosim.fmu import Mapping

M1, M2, K, C, B1, B2, KF, DT = 3.0, 2.0, 1e4, 2.0, 30.0, 1.0, 20.0, 0.01  # the FMU's defaults


def exact_poles() -> np.ndarray:
    """Poles of the exact ZOH model of the linear two-mass axis, state [x1, v1, x2, v2]."""
    A = np.array(
        [
            [0, 1, 0, 0],
            [-K / M1, -(B1 + C) / M1, K / M1, C / M1],
            [0, 0, 0, 1],
            [K / M2, C / M2, -K / M2, -(B2 + C) / M2],
        ]
    )
    return np.linalg.eigvals(expm(A * DT))


def sorted_poles(p: np.ndarray) -> np.ndarray:
    return np.array(sorted(p, key=lambda z: (round(abs(z), 6), z.imag)))


def test_the_shipped_model_is_what_identification_finds():
    import models

    fmu = models.ensure_fmu("flexible_axis", 2)
    found = idm.identify(
        fmu,
        Mapping("motor_current", "load_position", None, None),
        order=4,
        dt=DT,
        parameters={"friction": "off"},
        settings=idm.IdentifySettings(clock=0.02, amplitude=0.75),
    )
    np.testing.assert_allclose(sorted_poles(found.poles), sorted_poles(exact_poles()), rtol=1e-4, atol=1e-6)
    resonance = [p for p in found.poles if p.imag > 0][0]
    assert abs(np.log(resonance)) / (2 * np.pi * DT) == pytest.approx(14.5, abs=0.1)  # Hz
    assert found.dc_gain == pytest.approx(KF / (B1 + B2), rel=1e-3)  # m/s per A
    shipped = scenario.load("flexible").controller.model
    np.testing.assert_allclose(
        sorted_poles(np.linalg.eigvals(np.array(shipped.A))), sorted_poles(exact_poles()), rtol=1e-4, atol=1e-6
    )


STUCK_MODE_HZ = np.sqrt(K / M2) / (2 * np.pi)  # the load ringing on a held motor, 11.25 Hz
COUPLED_MODE_HZ = 14.51  # the resonance of the free axis


def resonance_amplitude(a: dict, f_hz: float, after: float = 1.2) -> float:
    """Amplitude [m] of the true position error at f_hz from `after` (0.2 s past the arrival) to the
    end: a lock-in on the error, blind to the static offset and to the broadband noise."""
    m = a["t"] >= after
    e = (a["position_ref"] - a["position_true"])[m]
    return 2.0 * abs(np.mean((e - e.mean()) * np.exp(-2j * np.pi * f_hz * a["t"][m])))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_without_friction_it_arrives_on_time_and_the_resonance_stays_quiet(seed):
    s = scenario.load("flexible", ["plant.parameters.friction=off", f"noise.seed={seed}"])
    result = master.run(s, logs=[])
    summary, a = result.summary, result.arrays
    assert abs(summary.moves[0].error_at_arrival_m) < 5e-6
    assert summary.rms_error_m <= 2e-6
    for f in (STUCK_MODE_HZ, COUPLED_MODE_HZ):  # measured at most 0.3 um (seeds 1-5)
        assert resonance_amplitude(a, f) < 1e-6


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5])
def test_with_motor_friction_it_arrives_on_time_and_ends_at_the_noise_level(seed):
    """On the flexible axis with motor stick-slip, offset-free EOMPC with the identified model
    arrives in the requested motion time, ends at the noise level (RMS over the last 0.5 s at most
    2 um; 1.47 um at worst over seeds 1-30) and leaves both resonances quiet after the arrival."""
    result = master.run(scenario.load("flexible", [f"noise.seed={seed}"]), logs=[])
    summary, a = result.summary, result.arrays
    assert summary.moves[0].planned_motion_time_s == pytest.approx(0.6, abs=1e-9)
    assert abs(summary.moves[0].error_at_arrival_m) < 5e-6  # 1.78 um at worst over seeds 1-30
    assert summary.rms_error_m <= 2e-6
    assert summary.max_abs_current_A < 3.0
    for f in (STUCK_MODE_HZ, COUPLED_MODE_HZ):  # measured at most 0.6 um (seeds 1-5)
        assert resonance_amplitude(a, f) < 1e-6
    after = a["t"] >= 1.2
    assert np.ptp((a["position_ref"] - a["position_true"])[after]) < 4e-6


def test_eompc_keeps_an_offset_on_the_flexible_axis():
    s = scenario.load("flexible")
    eompc = master.run(s, kind="eompc", logs=[]).summary
    assert eompc.rms_error_m > 1e-3  # 2.2 mm


def test_a_stop_that_slides_past_the_arrival_leaves_the_load_ringing_on_the_stuck_motor():
    """Why the scenario pins N_min = n/m = 4: with N_min = 5 the last plans end after t = 1.0 s, the
    motor comes to rest on its own, sticks, and the load rings at sqrt(k/m2) (12.0 um measured)."""
    s = scenario.load("flexible", ["controller.by_kind.offset-free-eompc.n_min=5"])
    a = master.run(s, logs=[]).arrays
    assert resonance_amplitude(a, STUCK_MODE_HZ) > 5e-6
