"""Sweeps on the real FMU and controllers: the energy-versus-motion-time curve against the closed-form
minimum-energy move, local processes against a Dask LocalCluster, resume, failing runs, no temporary
folders left behind.

The workers get their own TMPDIR (inherited by the spawned processes), so that the check for extracted
FMUs left behind sees only this test's workers, not other processes using /tmp at the same time.
"""

from __future__ import annotations

import csv
import re
import shutil
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linprog

from cosim.scenario import ScenarioError
from cosim.sweep import (
    RESULTS,
    TIMING_COLUMNS,
    SweepError,
    figure_columns,
    flatten,
    grid,
    parse_vary,
    sweep,
    time_optimal_limit,
)

# The FMU's mass-damper (docs/conventions.md §2): m x'' = Kf u - b x', x = [position, velocity].
MASS, DAMPING, FORCE_CONSTANT, DT = 5.0, 92.5, 20.93, 0.01
TARGET, U_MAX = 0.2, 3.0
KINDS = ("eompc", "offset-free-eompc")
# The robustness grid: the FMU refuses mass = -1 (out of range), the other points run.
PAPER_GRID = dict(vary=["plant.parameters.mass=5.0,-1,5.5"], seeds=2, controllers=["offset-free-eompc", "eompc"])


def zoh() -> tuple[np.ndarray, np.ndarray]:
    """The exact zero-order-hold discretisation of the mass-damper."""
    ac = np.array([[0.0, 1.0], [0.0, -DAMPING / MASS]])
    bc = np.array([[0.0], [FORCE_CONSTANT / MASS]])
    m = expm(np.block([[ac, bc], [np.zeros((1, 3))]]) * DT)
    return m[:2, :2], m[:2, 2:]


def reach(k: int) -> np.ndarray:
    """x_K = reach(K) @ [u_0 ... u_K-1] from rest at 0."""
    a, b = zoh()
    return np.hstack([np.linalg.matrix_power(a, k - 1 - j) @ b for j in range(k)])


def least_norm_move(k: int) -> np.ndarray:
    """min sum u^2 subject to x_K = [0.2, 0]: the closed-form minimum-energy move, no bounds."""
    return np.linalg.pinv(reach(k)) @ np.array([TARGET, 0.0])


def shortest_feasible(k_max: int = 200) -> int:
    """The fewest samples in which |u| <= 3 A can bring the carriage from rest at 0 to rest at 0.2 m."""
    for k in range(2, k_max):
        lp = linprog(np.zeros(k), A_eq=reach(k), b_eq=[TARGET, 0.0], bounds=[(-U_MAX, U_MAX)] * k, method="highs")
        if lp.status == 0:
            return k
    raise AssertionError("no feasible move")


def toml_matrix(x: np.ndarray) -> str:
    return "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in x) + "]"


@pytest.fixture(scope="module")
def nominal(tmp_path_factory) -> Path:
    """The paper's move on the nominal model: no friction, no noise, the controller's model exact."""
    a, b = zoh()
    path = tmp_path_factory.mktemp("scenario") / "nominal.toml"
    path.write_text(
        f"""name = "nominal"
duration = 1.5
[plant]
fmu = "builtin:linear_motor"
[plant.parameters]
friction_model = "off"
mass = {MASS}
damping = {DAMPING}
force_constant = {FORCE_CONSTANT}
[controller]
kind = "eompc"
n_min = 2
[controller.model]
dt = {DT}
A = {toml_matrix(a)}
B = {toml_matrix(b)}
C = [[1.0, 0.0]]
[controller.estimator]
gain = []
[[moves]]
time = 0.4
target = {TARGET}
motion_time = 0.6
[noise]
std = 0.0
""",
        encoding="utf-8",
    )
    return path


@pytest.fixture(scope="module")
def worker_tmp(tmp_path_factory):
    """TMPDIR of the worker processes started in this module."""
    path = tmp_path_factory.mktemp("worker-tmp")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TMPDIR", str(path))
        yield path


class Watch:
    """A progress callback that also counts the extracted FMUs present while the sweep runs."""

    def __init__(self, tmp: Path) -> None:
        self.tmp, self.calls, self.most_fmus = tmp, [], 0

    def __call__(self, done: int, failed: int, total: int) -> None:
        self.calls.append((done, failed, total))
        self.most_fmus = max(self.most_fmus, len(fmu_dirs(self.tmp)))


def fmu_dirs(tmp: Path) -> list[Path]:
    """Extracted FMUs in TMPDIR, or in the folder of a local worker there (cosim-worker-*)."""
    return sorted([*tmp.glob("cosim-fmu-*"), *tmp.glob("cosim-worker-*/cosim-fmu-*")])


def comparable(rows: list[dict], error_time: bool = True) -> dict[str, dict]:
    """Rows by run id without the timing columns; `error_time=False` drops the time from error texts."""

    def error(text: str) -> str:
        return text if error_time else re.sub(r" at t = [0-9.e+-]+ s", "", text)

    return {
        r["run_id"]: {k: error(v) if k == "error" else v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows
    }


@pytest.fixture(scope="module")
def paper_local(tmp_path_factory, worker_tmp):
    out = tmp_path_factory.mktemp("paper-local")
    watch = Watch(worker_tmp)
    result = sweep("paper", **PAPER_GRID, workers=2, out=out, progress=watch)
    return result, watch


# --------------------------------------------------------------------------------------------------


def test_ranges_are_exact_decimals_and_include_the_stop():
    values = parse_vary("moves.0.motion_time=0.15:1.0:0.05").values
    assert len(values) == 18
    assert values[0] == 0.15 and values[3] == 0.3 and values[-1] == 1.0  # exact: no 0.30000000000000004
    assert parse_vary("noise.seed=1:5:2").values == (1, 3, 5)
    assert all(isinstance(v, int) for v in parse_vary("controller.n_min=2:6:1").values)
    assert parse_vary("moves.0.motion_time=0.8:0.6:-0.1").values == (0.8, 0.7, 0.6)
    assert parse_vary("plant.parameters.mass=4.5,5,5.5").values == (4.5, 5, 5.5)
    assert parse_vary("plant.parameters.friction_model=off,paper").values == ("off", "paper")
    for bad in (
        "moves.0.motion_time=0.1:0.2",
        "moves.0.motion_time=0.1:0.5:0",
        "moves.0.motion_time=0.5:0.1:0.1",
        "moves.0.motion_time",
        "=1,2",
    ):
        with pytest.raises(SweepError, match="bad --vary"):
            parse_vary(bad)


def test_list_values_keep_the_commas_inside_quotes_and_brackets():
    assert parse_vary('description="x,y","x,z"').values == ("x,y", "x,z")
    assert parse_vary('description=plain,"a, b"').values == ("plain", "a, b")
    assert parse_vary("controller.estimator.poles=[0.4, 0.4, 0.5],[0.3, 0.3, 0.3]").values == (
        [0.4, 0.4, 0.5],
        [0.3, 0.3, 0.3],
    )
    axes, runs = grid("paper", ['description="x,y","x,z"'])
    assert [r.scenario.description for r in runs] == ["x,y", "x,z"]


def test_a_set_value_is_read_as_the_scenario_reads_it():
    """The run id hashes the --set values: they must be the values the scenario gets, commas and all."""
    _, runs = grid("paper", ["noise.seed=1,2"], overrides=["description=a, b"])
    assert {r.scenario.description for r in runs} == {"a, b"}
    _, same = grid("paper", ["noise.seed=1,2"], overrides=['description="a, b"'])
    assert [r.run_id for r in same] == [r.run_id for r in runs]


def test_the_columns_are_the_figures_a_real_run_has():
    """figure_columns (from the summary's fields) names the CSV columns, flatten (from a summary's
    values) fills them: both in one order, for a real run with two moves."""
    from cosim import master, scenario

    moves = "[{time = 0.4, target = 0.2, motion_time = 0.6}, {time = 1.5, target = 0.1, motion_time = 0.5}]"
    s = scenario.load("paper", [f"moves={moves}", "duration=3.0"])
    summary = master.run(s, logs=[]).summary
    assert len(summary.moves) == 2
    assert list(flatten(summary)) == figure_columns(2)
    assert all(not isinstance(v, (dict, list)) for v in flatten(summary).values())


def test_a_bad_grid_point_fails_before_any_run(tmp_path):
    with pytest.raises(ScenarioError, match=r"unknown key 'motion_tim' \(did you mean 'motion_time'\?\)"):
        sweep("paper", ["moves.0.motion_tim=0.3,0.4"], out=tmp_path / "a")
    with pytest.raises(ScenarioError, match=r"moves\.0\.motion_time \(from --set\): expected a motion time >= 0"):
        sweep("paper", ["moves.0.motion_time=0.3,-0.1"], out=tmp_path / "b")
    with pytest.raises(ScenarioError, match="unknown controller kind 'mpc'"):
        sweep("paper", ["noise.seed=1,2"], controllers=["mpc"], out=tmp_path / "c")
    assert not any(tmp_path.iterdir())  # nothing written, no worker started


def category_against_the_closed_form(row: dict, k_min: int) -> str:
    """Check one run of the motion-time sweep against the minimum-energy move; which case it is."""
    requested = row["moves.0.motion_time"]
    k = round(requested / DT)
    u = least_norm_move(k)
    closed_form = float(u @ u)
    if k < k_min:  # too short: the controller moves as fast as it can and arrives later than requested
        assert row["move0_time_optimal"]
        assert row["move0_planned_motion_time_s"] == pytest.approx(k_min * DT, abs=1e-12)
        assert row["move0_planned_motion_time_s"] > requested
        assert row["move0_settling_time_s"] == pytest.approx(k_min * DT, abs=1e-9)
        return "time-optimal"
    assert abs(row["move0_error_at_arrival_m"]) < 1e-9
    assert not row["move0_time_optimal"]
    assert row["move0_planned_motion_time_s"] == pytest.approx(requested, abs=1e-12)
    if np.max(np.abs(u)) <= U_MAX - 1e-6:
        assert row["energy_A2"] == pytest.approx(closed_form, rel=1e-6), row
        return "closed form"
    # feasible, but the least-norm move would exceed 3 A: the bound costs energy
    assert row["energy_A2"] > closed_form * (1 + 1e-6)
    assert row["max_abs_current_A"] == pytest.approx(U_MAX, abs=1e-9)
    return "bound active"


def test_energy_against_motion_time_follows_the_minimum_energy_move(nominal, tmp_path, worker_tmp):
    watch = Watch(worker_tmp)
    result = sweep(
        nominal, ["moves.0.motion_time=0.15:0.8:0.05"], controllers=KINDS, workers=2, out=tmp_path, progress=watch
    )
    assert (result.executed, result.failed) == (28, 0)
    k_min = shortest_feasible()
    assert k_min == 37  # 0.37 s for 0.2 m under |u| <= 3 A
    categories = Counter(category_against_the_closed_form(row, k_min) for row in result.rows)
    assert categories == {"closed form": 16, "bound active": 2, "time-optimal": 10}
    fastest = [r["energy_A2"] for r in result.rows if r["move0_time_optimal"]]
    slower = [r["energy_A2"] for r in result.rows if not r["move0_time_optimal"]]
    assert min(fastest) > max(slower)  # the shortest feasible move costs more than any longer one
    assert max(fastest) - min(fastest) <= 1e-9 * max(fastest)  # and is the same move for every request
    assert time_optimal_limit(result.rows) == pytest.approx({k: k_min * DT for k in KINDS}, abs=1e-12)
    assert [p.name for p in result.figures] == ["energy-vs-motion-time.png"]
    assert result.figures[0].stat().st_size > 10_000
    assert (watch.calls[0], watch.calls[-1]) == ((0, 0, 28), (28, 0, 28))
    assert watch.most_fmus >= 1  # the workers extracted their FMU into this TMPDIR ...
    assert fmu_dirs(worker_tmp) == []  # ... and removed it when they stopped


def test_a_failing_grid_point_is_recorded_and_the_others_complete(paper_local, worker_tmp):
    result, watch = paper_local
    assert len(result.rows) == 12 and result.executed == 12 and result.failed == 4
    for row in result.rows:
        assert set(row) == {
            "run_id",
            "plant.parameters.mass",
            "controller",
            "seed",
            "status",
            "error",
            *figure_columns(1),
        }
        if row["plant.parameters.mass"] == -1:
            assert row["status"] == "failed"
            assert "mass = -1 is out of range" in row["error"], row["error"]
            assert row["energy_A2"] is None
        else:
            assert row["status"] == "ok" and row["error"] == ""
            assert 50 < row["energy_A2"] < 500  # a real paper run
    assert {r["seed"] for r in result.rows} == {1, 2}
    assert watch.calls[-1] == (12, 4, 12)
    assert [p.name for p in result.figures] == ["robustness.png"]
    assert fmu_dirs(worker_tmp) == []
    with result.table.open(newline="") as f:  # the file holds the same rows as the result
        assert sorted(r["run_id"] for r in csv.DictReader(f)) == sorted(r["run_id"] for r in result.rows)


@pytest.fixture(scope="module")
def paper_dask(tmp_path_factory, worker_tmp):
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed")
    out = tmp_path_factory.mktemp("paper-dask")
    watch = Watch(worker_tmp)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        result = sweep("paper", **PAPER_GRID, scheduler=cluster, out=out, progress=watch)
    return result, watch


def test_local_processes_and_dask_give_the_same_table(paper_local, paper_dask, worker_tmp):
    local, _ = paper_local
    result, watch = paper_dask
    assert result.executed == 12 and result.failed == 4
    assert comparable(result.rows, error_time=False) == comparable(local.rows, error_time=False)  # exact floats
    assert watch.most_fmus >= 1
    assert fmu_dirs(worker_tmp) == []  # the worker plugin closed the sessions at teardown


def test_error_texts_do_not_depend_on_the_worker(paper_local, paper_dask):
    assert comparable(paper_dask[0].rows) == comparable(paper_local[0].rows)


def test_a_sweep_started_again_skips_the_runs_done(paper_local, tmp_path, worker_tmp):
    local, _ = paper_local
    shutil.copy(local.out / "sweep.json", tmp_path / "sweep.json")
    lines = local.table.read_text(encoding="utf-8").splitlines(keepends=True)
    (tmp_path / RESULTS).write_text("".join(lines[:6]) + lines[6][:20], encoding="utf-8")  # 5 rows and half a row
    watch = Watch(worker_tmp)
    again = sweep("paper", **PAPER_GRID, workers=2, out=tmp_path, progress=watch)
    assert (again.executed, again.skipped) == (7, 5)
    assert watch.calls[-1][2] == 7
    assert comparable(again.rows) == comparable(local.rows)
    watch = Watch(worker_tmp)
    third = sweep("paper", **PAPER_GRID, workers=2, out=tmp_path, progress=watch)
    assert (third.executed, third.skipped) == (0, 12)
    assert watch.calls == [(0, 0, 0)]
    assert len(third.table.read_text(encoding="utf-8").splitlines()) == 1 + 12


def test_an_output_folder_of_another_sweep_is_refused(paper_local):
    local, _ = paper_local
    with pytest.raises(SweepError, match="holds a sweep with another scenario"):
        sweep("motor", **PAPER_GRID, out=local.out)
    with pytest.raises(SweepError, match=r"other --vary keys \(plant.parameters.mass there, noise.std here\)"):
        sweep("paper", ["noise.std=0.0,1e-6"], out=local.out)
