"""The second plant through the whole product: the flexible-axis FMU, a model identified from it, and
offset-free EOMPC on it (issue 6). Real FMU, real identification experiment, real controllers."""

import numpy as np
import pytest
from scipy.linalg import expm

from cosim import identify as idm
from cosim import master, scenario
from cosim.fmu import Mapping

M1, M2, K, C, B1, B2, KF, DT = 3.0, 2.0, 1e4, 2.0, 30.0, 1.0, 20.0, 0.01  # the FMU's defaults


def exact_poles() -> np.ndarray:
    """Poles of the exact ZOH model of the linear two-mass axis, state [x1, v1, x2, v2]."""
    A = np.array([
        [0, 1, 0, 0],
        [-K / M1, -(B1 + C) / M1, K / M1, C / M1],
        [0, 0, 0, 1],
        [K / M2, C / M2, -K / M2, -(B2 + C) / M2],
    ])
    return np.linalg.eigvals(expm(A * DT))


def sorted_poles(p: np.ndarray) -> np.ndarray:
    return np.array(sorted(p, key=lambda z: (round(abs(z), 6), z.imag)))


def test_the_shipped_model_is_what_identification_finds():
    import models

    fmu = models.ensure_fmu("flexible_axis", 2)
    found = idm.identify(fmu, Mapping("motor_current", "load_position", None, None), order=4, dt=DT,
                         parameters={"friction": "off"}, settings=idm.IdentifySettings(clock=0.02))
    np.testing.assert_allclose(sorted_poles(found.poles), sorted_poles(exact_poles()), rtol=1e-4, atol=1e-6)
    resonance = [p for p in found.poles if p.imag > 0][0]
    assert abs(np.log(resonance)) / (2 * np.pi * DT) == pytest.approx(14.5, abs=0.1)  # Hz
    assert found.dc_gain == pytest.approx(KF / (B1 + B2), rel=1e-3)  # m/s per A
    shipped = scenario.load("flexible").controller.model
    np.testing.assert_allclose(sorted_poles(np.linalg.eigvals(np.array(shipped.A))), sorted_poles(exact_poles()),
                               rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_without_friction_it_arrives_on_time_and_the_resonance_stays_quiet(seed):
    s = scenario.load("flexible", ["plant.parameters.friction=off", f"noise.seed={seed}"])
    result = master.run(s, logs=[])
    summary, a = result.summary, result.arrays
    assert abs(summary.moves[0].error_at_arrival_m) < 20e-6
    assert summary.rms_error_m <= 2e-6
    after = a["t"] >= 1.2  # from 0.2 s after the arrival: no ringing of the 14.5 Hz mode
    error = (a["position_ref"] - a["position_true"])[after]
    assert np.ptp(error) < 4e-6


def test_with_motor_friction_it_arrives_on_time_and_eompc_keeps_an_offset():
    """With stick-slip on the motor the load rings once the motor sticks (the open part of issue 6):
    offset-free EOMPC still arrives on time, well inside 0.5 mm; EOMPC keeps a millimetre offset."""
    s = scenario.load("flexible")
    offset_free = master.run(s, logs=[]).summary
    eompc = master.run(s, kind="eompc", logs=[]).summary
    assert abs(offset_free.moves[0].error_at_arrival_m) < 0.5e-3
    assert offset_free.moves[0].planned_motion_time_s == pytest.approx(0.6, abs=1e-9)
    assert offset_free.max_abs_current_A < 3.0
    assert eompc.rms_error_m > 1e-3
    assert offset_free.rms_error_m < eompc.rms_error_m / 20
