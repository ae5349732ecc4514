"""The case selection of benchmarks/grid_stick_slip.py (`--cases`): the issue asks for 10 seeds on the
stick-slip cases, which `--cases` runs without the rest of the grid."""

import pytest

from benchmarks.grid_stick_slip import FULL, LISTED, select

P = "plant.parameters."


def test_named_cases_of_either_table_come_back_in_the_order_given():
    cases = select("Coulomb 0.39 A with breakaway 0.585 A, noise 2 um")
    assert list(cases) == ["Coulomb 0.39 A with breakaway 0.585 A", "noise 2 um"]
    assert cases["noise 2 um"] is LISTED["noise 2 um"]
    assert cases["Coulomb 0.39 A with breakaway 0.585 A"] == [P + "coulomb_current=0.39", P + "static_current=0.585"]


def test_the_joint_corners_put_the_breakaway_50_percent_above_the_coulomb_level():
    for name in ("Coulomb 0.21 A with breakaway 0.315 A", "Coulomb 0.39 A with breakaway 0.585 A"):
        values = dict(item.removeprefix(P).split("=") for item in FULL[name])
        assert float(values["static_current"]) == pytest.approx(1.5 * float(values["coulomb_current"]), rel=1e-12)


def test_an_unknown_case_is_a_one_line_error_naming_it():
    with pytest.raises(SystemExit, match=r"^--cases: expected names of the grid's cases but found 'nope'$"):
        select("noise 2 um,nope")
