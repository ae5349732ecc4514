"""`cosim run --actuation-delay`: the plant gets each computed current a sample late (the loop of a
parallel co-simulation master such as libcosim), and a controller told so (`input_delay`) keeps its
accuracy on the real plant FMUs."""

import json
import subprocess
import sys

import numpy as np
import pytest

from cosim import master
from cosim import scenario as sc
from cosim.actuation import ActuationDelay

# each scenario's offset-free EOMPC with the delay modelled; N_min one above the scenario's, for the
# sample the first planned current spends in flight (the motor's N_min 3 then hunts: 69 um RMS)
# measured 0.43, 1.00, 1.50 um; the motor's is where static friction stops the carriage, which moves
# with the plant's numerics (0.29 um with the former cogging rule at 0.1 ms, 0.50 um converged at 1 us;
# models/linear_motor/README.md): the 1.5 um is its bound
RMS_LIMIT = {"paper": 1.0e-6, "motor": 1.5e-6, "flexible": 2.0e-6}
DELAYED = {
    "paper": ["controller.input_delay=1"],
    "motor": [
        "controller.input_delay=1",
        "controller.by_kind.offset-free-eompc.n_min=6",
        "controller.adaptation=false",
    ],
    "flexible": ["controller.input_delay=1", "controller.by_kind.offset-free-eompc.n_min=5"],
}


def test_the_delay_applies_each_current_one_sample_late() -> None:
    delay = ActuationDelay(1)
    assert [delay(u) for u in (1.0, 2.0, 3.0, 4.0)] == [1.0, 1.0, 2.0, 3.0]
    assert [ActuationDelay(0)(u) for u in (1.0, 2.0)] == [1.0, 2.0]
    two = ActuationDelay(2)
    assert [two(u) for u in (1.0, 2.0, 3.0, 4.0)] == [1.0, 1.0, 1.0, 2.0]
    with pytest.raises(ValueError, match="expected 0 to 100 samples but found 101"):
        ActuationDelay(101)


def test_the_run_records_what_the_plant_got_and_what_was_computed() -> None:
    # without the servo hold before t = 0 (test_start_hold.py: with it, the queue is full at t = 0)
    result = master.run(sc.load("paper", [*DELAYED["paper"], "settle_before=0"]), logs=[], actuation_delay=1)
    a = result.arrays
    np.testing.assert_array_equal(a["current"][1:], a["current_computed"][:-1])
    assert a["current"][0] == a["current_computed"][0]
    assert result.summary.actuation_delay == 1
    assert result.summary.energy_A2 == pytest.approx(float(np.sum(a["current"] ** 2)), rel=1e-12)


@pytest.mark.parametrize("name", DELAYED)
def test_a_controller_that_models_the_delay_keeps_micrometre_accuracy(name: str) -> None:
    """With the delay modelled: true RMS error over the last 0.5 s within RMS_LIMIT and settled inside
    2 um; the same delay not modelled leaves ten times that or more (paper 3.4 mm)."""
    modelled = master.run(sc.load(name, DELAYED[name]), logs=[], actuation_delay=1).summary
    unmodelled = master.run(sc.load(name), logs=[], actuation_delay=1).summary
    assert modelled.rms_error_true_m < RMS_LIMIT[name]
    assert modelled.moves[0].settling_time_s is not None
    assert unmodelled.rms_error_true_m > 10 * modelled.rms_error_true_m


def test_the_cli_option_and_its_bounds() -> None:
    cmd = [sys.executable, "-c", "from cosim.entry import main; main()", "run", "paper", "--no-logs", "--json"]
    done = subprocess.run([*cmd, "--actuation-delay", "1"], capture_output=True, text=True, check=True)
    assert json.loads(done.stdout.strip().splitlines()[-1])["actuation_delay"] == 1
    bad = subprocess.run([*cmd, "--actuation-delay", "101"], capture_output=True, text=True)
    assert bad.returncode == 2 and "--actuation-delay" in bad.stderr and "Traceback" not in bad.stderr
