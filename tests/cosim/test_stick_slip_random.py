"""Random cases of issue 11's class (benchmarks/grid_stick_slip_random.py): the draw stays inside the
class the issue defines, and a fast subset, real FMU and real solver, keeps the class's pass rates
(session 7: friction known 86.4 % of 450 runs, 38 of this subset's 40 (36 in session 6); friction off
the model 27.8 % of 450, 11 of this subset's 30 (10). Session 8, the friction in the plant's units
from the arrival: 38 of 40 and 10 of 30, RMS met on 16 of the 30 instead of 18 while the whole class
with 6 seeds stays at 47 % (46 % before, 900 runs)). The thresholds allow a run or two less."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from benchmarks.grid_stick_slip_random import (
    NOISES,
    PITCHES,
    Paired,
    cases,
    check_same_runs,
    evaluate,
    load,
    paired,
    runs_of,
    save,
)


def _values(case: list[str]) -> dict[str, float]:
    return {key.split(".")[-1]: float(value) for key, value in (item.split("=") for item in case)}


@pytest.mark.parametrize("friction", ["known", "off", "coulomb"])
def test_the_cases_are_drawn_from_the_class_and_the_same_each_time(friction: str) -> None:
    drawn = cases(300, friction)
    assert drawn == cases(300, friction)
    assert drawn != cases(300, friction, draw=1)
    targets = []
    for case in drawn:
        v = _values(case)
        targets.append(v["target"])
        limit = max(0.05, 0.42 * math.sqrt(abs(v["target"]) / 0.2))
        assert 1e-5 * (1 - 1e-5) <= abs(v["target"]) <= 0.24 * (1 + 1e-5)
        assert round(limit, 2) - 0.005 <= v["motion_time"] <= 1.0
        assert 4.0 * (1 - 1e-3) <= v["mass"] <= 6.0 * (1 + 1e-3)
        assert 64.75 * (1 - 1e-3) <= v["damping"] <= 120.25 * (1 + 1e-3)
        assert 0.0 <= v["cogging_scale"] <= 2.0
        assert v["cogging_period"] in PITCHES and v["std"] in NOISES
        if friction != "known":
            assert 0.21 * (1 - 1e-3) <= v["coulomb_current"] <= 0.39 * (1 + 1e-3)
            assert 1.0 - 1e-3 <= v["static_current"] / v["coulomb_current"] <= 1.5 + 1e-3
        else:
            assert "coulomb_current" not in v and "static_current" not in v
        if friction == "coulomb":  # the cases of `off`, and the controller knows the Coulomb level
            assert v["friction_coulomb"] == v["coulomb_current"]
    if friction == "coulomb":
        assert [case[:-1] for case in drawn] == cases(300, "off")
    assert min(targets) < -0.1 and max(targets) > 0.1  # both directions, large moves too
    assert min(abs(t) for t in targets) < 1e-4  # and micrometre moves


def test_the_friction_known_class_keeps_its_pass_rate() -> None:
    runs = [o for per_case in evaluate(cases(40, "known"), seeds=1) for o in per_case]
    assert sum(o.rms_ok for o in runs) == len(runs)
    assert sum(o.arrival_ok for o in runs) == len(runs)
    # 36 measured: settling after the arrival is what misses (38 before the estimate was set at rest at a
    # hold's end, session 10; over 2700 runs of three draws that change met 75 runs more, 158 fixed, 83 broken)
    assert sum(o.ok for o in runs) >= 34


def test_the_class_with_friction_off_the_model_keeps_its_pass_rate() -> None:
    runs = [o for per_case in evaluate(cases(30, "off"), seeds=1) for o in per_case]
    assert sum(o.arrival_ok for o in runs) == len(runs)
    # 14 measured (16 before session 10): a breakaway above the model's level hunts
    assert sum(o.rms_ok for o in runs) >= 13
    assert sum(o.ok for o in runs) >= 8  # 9 measured (10 before)


def test_with_a_breakaway_above_the_coulomb_level_the_landing_decides() -> None:
    """Session 9 (README, "Where the class is decided: the landing"): with only the Coulomb level known,
    the runs already inside the 2 um band at the requested arrival meet every target in 81 % of 450,
    the others in 20 %. This subset: 14 of the 17 that land, 6 of the 23 that do not (16 of 20 and 7 of
    20 before session 10's estimate at rest at a hold's end)."""
    runs = [o for per_case in evaluate(cases(40, "coulomb"), seeds=1) for o in per_case]
    landed = [o for o in runs if o.landed]
    missed = [o for o in runs if not o.landed]
    assert len(landed) >= 16 and sum(o.ok for o in landed) >= 0.7 * len(landed)
    assert sum(o.ok for o in missed) <= 0.45 * len(missed)


def test_runs_saved_and_compared_run_by_run(tmp_path: Path) -> None:
    """`--save` and `--against`: the real runs written and read back whole; the same runs again change
    nothing (the runs are deterministic); a run made to fail before counts as fixed, one made to fail
    after as broken; another draw or another number of runs is refused, naming what differs."""
    drawn = cases(3, "known")
    outcomes = evaluate(drawn, seeds=2)
    path = tmp_path / "runs.json"
    save(path, drawn, ["noise.std=5e-7"], outcomes)
    before = load(path)
    assert before == runs_of(drawn, outcomes)
    again = runs_of(drawn, evaluate(drawn, seeds=2))
    check_same_runs(before, drawn, 2)
    same = paired(before, again)
    assert (same.runs, same.before, same.fixed, same.broken, same.p_value) == (6, same.after, [], [], 1.0)
    assert same.before == sum(o.ok for per_case in outcomes for o in per_case) >= 4
    ok = sorted(k for k, (_, o) in before.items() if o.ok)
    failed = dataclasses.replace(before[ok[0]][1], settle=None)
    assert not failed.ok
    changed = paired({**before, ok[0]: (before[ok[0]][0], failed)}, again)
    assert (changed.fixed, changed.broken, changed.after - changed.before) == ([ok[0]], [], 1)
    changed = paired(before, {**again, ok[1]: (again[ok[1]][0], failed)})
    assert (changed.fixed, changed.broken) == ([], [ok[1]])
    with pytest.raises(ValueError, match=r"expected 3 cases x 3 seeds = 9 runs but the file has 6 \(3 cases\)"):
        check_same_runs(before, drawn, 3)
    with pytest.raises(ValueError, match="case 0 is another case there"):
        check_same_runs(before, cases(3, "known", draw=1), 2)


def test_the_sign_test_of_a_paired_comparison() -> None:
    """Session 8's friction fix, 148 runs fixed and 119 broken of 2700: p = 0.086 (two-sided), not
    significant at 5 %; 20 fixed and 5 broken: p = 0.0041."""
    keys = [(i, 1) for i in range(300)]
    assert Paired(2700, 0, 0, keys[:148], keys[148:267]).p_value == pytest.approx(0.0864, abs=5e-4)
    assert Paired(2700, 0, 0, keys[:20], keys[20:25]).p_value == pytest.approx(0.00408, abs=5e-5)
