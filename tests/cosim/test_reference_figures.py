"""This project's own figures, pinned: Table I on `paper` and the README's runs on `motor` and `flexible`.

The stored figures (``data/reference_figures.json``) are what the code gave when they were last
changed on purpose; a change of behaviour anywhere in the loop (plant, controller, QP, estimator,
summary) moves them. Regenerate them only for a change that is meant to alter the results, and say
why in the commit: ``python tests/cosim/test_reference_figures.py``.

The comparison with the paper's published Table I is a separate, wider band
(:func:`test_paper_table_one_within_the_documented_band`): our FMU is not the authors' motor.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import pytest

from cosim import master, scenario

STORED = Path(__file__).with_name("data") / "reference_figures.json"
KINDS = ("offset-free-eompc", "eompc", "offset-free-mpc")
CASES = [(name, kind) for name in ("paper", "motor", "flexible") for kind in KINDS]
RELATIVE = 1e-9  # the same code on the same inputs: only summation order could move a figure
ABSOLUTE_M = 1e-13
"""For positions that are (close to) zero, and for the micrometre RMS errors taken from 0.2 m
positions: another build of numpy and scipy (session 9's install: numpy 2.4.6, scipy 1.17.1) moved
`rms_error_m` by 1.9e-15 m (motor, offset-free MPC) and 1.5e-15 m (flexible, offset-free EOMPC), a
few units in the last place of the positions; 1e-13 m is still 0.1 pm."""

# The paper's Table I, as published, and how far this project's `paper` scenario may lie from it.
# Offset-free EOMPC spends 10 % more than the table: our cogging table puts a ripple along the path
# that the paper's Fig. 2 shows but does not give as data (docs/conventions.md, "Cogging"); with a
# constant 0.369 A disturbance the same loop spends 125.7 A^2, 3 % above. The baselines lie within 2 %
# (offset-free MPC 1.4 % below since the servo hold before t = 0: it no longer fights its own start).
PUBLISHED_ENERGY_A2 = {"offset-free-eompc": 122.52, "eompc": 139.04, "offset-free-mpc": 200.81}
PAPER_BAND = {"offset-free-eompc": (0.08, 0.12), "eompc": (0.0, 0.02), "offset-free-mpc": (-0.02, 0.02)}


def figures(name: str, kind: str) -> dict[str, float | None]:
    s = master.run(scenario.load(name), kind=kind, logs=[]).summary
    move = s.moves[0]
    values = {
        "energy_A2": s.energy_A2,
        "rms_error_m": s.rms_error_m,
        "rms_error_true_m": s.rms_error_true_m,
        "max_abs_current_A": s.max_abs_current_A,
        "error_at_arrival_m": move.error_at_arrival_m,
        "settling_time_s": move.settling_time_s,
        "planned_motion_time_s": move.planned_motion_time_s,
        "final_disturbance_estimate_A": s.final_disturbance_estimate_A,
        "qps_per_step": s.qps_per_step,
    }
    return {key: None if v is None or math.isnan(v) else v for key, v in values.items()}  # JSON has no NaN


@pytest.fixture(scope="module")
def stored() -> dict:
    return json.loads(STORED.read_text(encoding="utf-8"))


@pytest.mark.parametrize(("name", "kind"), CASES)
def test_figures_are_the_stored_ones(stored, name, kind):
    expected = stored[f"{name}/{kind}"]
    got = figures(name, kind)
    assert set(got) == set(expected)
    for key, value in expected.items():
        if value is None:
            assert got[key] is None, key
        else:
            assert got[key] == pytest.approx(value, rel=RELATIVE, abs=ABSOLUTE_M), key


def test_paper_table_one_within_the_documented_band(stored):
    for kind, published in PUBLISHED_ENERGY_A2.items():
        low, high = PAPER_BAND[kind]
        excess = stored[f"paper/{kind}"]["energy_A2"] / published - 1.0
        assert low <= excess <= high, (kind, excess)
    of_eompc, mpc = (stored[f"paper/{k}"] for k in ("offset-free-eompc", "offset-free-mpc"))
    assert of_eompc["energy_A2"] <= 0.70 * mpc["energy_A2"]  # the paper's point: about a third less
    assert of_eompc["rms_error_true_m"] <= 1e-6 and mpc["rms_error_true_m"] <= 1e-6  # Table I: 1 um


if __name__ == "__main__":  # regenerate the stored figures
    STORED.parent.mkdir(exist_ok=True)
    data = {f"{name}/{kind}": figures(name, kind) for name, kind in CASES}
    STORED.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    sys.stdout.write(f"wrote {STORED}\n")
