"""Random cases of issue 11's class on the stick-slip `motor` scenario: how much of the class meets the targets.

The robustness grid (`grid_stick_slip.py`) varies one factor at a time around the nominal move; a
tuning can fit its 24 points and still miss the class (an approach window tried in session 6 met 5
more grid cases and none more of the class). This draws whole cases at random from the class the
issue defines, all factors at once:

- move: magnitude log-uniform in [10 um, 0.24 m], either direction, requested at 0.4 s;
- motion time: uniform from about the time-optimal limit (0.42 s sqrt(|move| / 0.2 m), at least
  0.05 s) to 1 s. A request below the plant's true limit becomes a time-optimal move (the summary
  says so); such a run is judged at the arrival it planned, not at the one requested;
- plant: mass 5 kg +-20 %, damping 92.5 N s/m +-30 %, cogging x0..x2, pole pitch 10, 15, 20 or 30 mm;
- noise: 0.5 um (half the cases), 1 or 2 um;
- friction: `known` keeps the plant's Coulomb level 0.3 A = the model's and no breakaway above it;
  `off` draws the Coulomb level 0.3 A +-30 % and a breakaway 0-50 % above it (the model keeps 0.3 A);
  `coulomb` draws the same cases as `off` and gives the controller the Coulomb level (as a model file
  from `cosim identify` would), not the breakaway: what the breakaway alone costs.

Each case runs on noise seeds 1..S (runs last until 1 s after the requested arrival). A run meets the
targets when its true RMS error over the last 0.5 s is at most max(1.5 um, 3 noise std), its error at
the requested arrival at most 50 um and it settles inside 2 um at most 0.2 s after the arrival. The
cases are drawn from a fixed seed (`--draw`), so two runs of this script judge the same cases.

    python benchmarks/grid_stick_slip_random.py [--cases 150] [--seeds 3] [--friction known|off|coulomb] [--jobs 2]
        [--set KEY=VALUE ...] [--save runs.json] [--against runs.json]

A change's gain on the class is small next to the churn of a stick-slip landing (session 8's friction
fix: 148 runs fixed, 119 broken), so a tuning is judged run by run: `--save` writes every run's
figures, `--against` a file saved before compares the same runs (fixed, broken, and the sign test's
p-value), and `--set` tries a setting on every case (e.g.
`--set controller.by_kind.offset-free-eompc.estimator_moving.bandwidth_hz=40`).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from cosim import master, scenario

P = "plant.parameters."
PITCHES = (0.01, 0.015, 0.02, 0.03)
NOISES = (0.5e-6, 0.5e-6, 1e-6, 2e-6)
KNOWN = "controller.by_kind.offset-free-eompc.friction_coulomb"
"""The controller's Coulomb level (friction `coulomb`)."""
DRAW = 12345
"""The seed the cases are drawn from."""


def cases(count: int, friction: str, draw: int = DRAW) -> list[list[str]]:
    """`count` cases of the class, as `--set` overrides of the `motor` scenario."""
    rng = np.random.default_rng(draw)
    out = []
    for _ in range(count):
        size = 10 ** rng.uniform(math.log10(1e-5), math.log10(0.24))
        target = size * rng.choice([-1.0, 1.0])
        limit = max(0.05, 0.42 * math.sqrt(size / 0.2))
        case = [
            f"moves.0.target={target:.6g}",
            f"moves.0.motion_time={round(rng.uniform(limit, 1.0), 2)}",
            f"{P}mass={5 * rng.uniform(0.8, 1.2):.4g}",
            f"{P}damping={92.5 * rng.uniform(0.7, 1.3):.4g}",
            f"{P}cogging_scale={rng.uniform(0.0, 2.0):.3g}",
            f"{P}cogging_period={rng.choice(PITCHES)}",
            f"noise.std={rng.choice(NOISES)}",
        ]
        if friction in ("off", "coulomb"):
            coulomb = 0.3 * rng.uniform(0.7, 1.3)
            case += [f"{P}coulomb_current={coulomb:.4g}", f"{P}static_current={coulomb * rng.uniform(1.0, 1.5):.4g}"]
            if friction == "coulomb":
                case.append(f"{KNOWN}={coulomb:.4g}")
        out.append(case)
    return out


@dataclass(frozen=True)
class Outcome:
    """One run's figures against the targets."""

    rms: float  # true RMS error over the last 0.5 s [m]
    arrival: float  # |error| at the requested arrival [m]
    settle: float | None  # settled inside 2 um this long after the requested arrival [s]; None: never
    energy: float  # [A^2]
    noise: float  # the run's noise std [m]
    time_optimal: bool = False  # the request was below the plant's limit: judged at the planned arrival

    @property
    def rms_ok(self) -> bool:
        return self.rms <= max(1.5e-6, 3.0 * self.noise) + 1e-12

    @property
    def landed(self) -> bool:
        """At the requested arrival already inside the 2 um band: what a breakaway above the Coulomb level
        leaves no other way to settle (a stuck carriage cannot be moved by less than k (Fs - Fc) dt^2/2)."""
        return self.arrival <= 2e-6

    @property
    def arrival_ok(self) -> bool:
        return self.arrival <= 50e-6

    @property
    def settle_ok(self) -> bool:
        return self.settle is not None and self.settle <= 0.2 + 1e-9

    @property
    def ok(self) -> bool:
        return self.rms_ok and self.arrival_ok and self.settle_ok


def run(overrides: Sequence[str], seed: int) -> Outcome:
    """One case on one noise seed, lasting until 1 s after the requested arrival (2.5 s at least)."""
    s = scenario.load("motor", [*overrides, f"noise.seed={seed}"])
    arrival = s.moves[0].time + s.moves[0].motion_time
    s = scenario.load("motor", [*overrides, f"noise.seed={seed}", f"duration={max(2.5, round(arrival + 1.0, 2))}"])
    result = master.run(s, logs=[])
    summary, a = result.summary, result.arrays
    move = summary.moves[0]
    motion = move.planned_motion_time_s if move.time_optimal else move.motion_time_s
    settle = None if move.settling_time_s is None else move.settling_time_s - motion
    k = min(int(round((move.request_time_s + motion) / s.controller.model.dt)), a["t"].size - 1)
    arrived = abs(float(a["position_ref"][k] - a["position_true"][k]))
    return Outcome(summary.rms_error_true_m, arrived, settle, summary.energy_A2, s.noise.std, bool(move.time_optimal))


def _run(job: tuple[list[str], int]) -> Outcome:
    return run(*job)


def evaluate(drawn: list[list[str]], seeds: int, jobs: int = 1) -> list[list[Outcome]]:
    """Every case on seeds 1..`seeds`: outcomes[case][seed - 1]."""
    work = [(case, seed) for case in drawn for seed in range(1, seeds + 1)]
    if jobs > 1:
        with ProcessPoolExecutor(jobs) as pool:
            flat = list(pool.map(_run, work, chunksize=4))
    else:
        flat = [_run(job) for job in work]
    return [flat[i * seeds : (i + 1) * seeds] for i in range(len(drawn))]


def _label(case: list[str]) -> str:
    return ", ".join(item.removeprefix(P).removeprefix("moves.0.") for item in case)


def report(drawn: list[list[str]], outcomes: list[list[Outcome]]) -> str:
    """The class's pass rates and, for each figure, its worst run and the case it came from."""
    flat = [(case, o) for case, runs in zip(drawn, outcomes, strict=True) for o in runs]
    n = len(flat)

    def rate(test: str) -> str:
        return f"{sum(getattr(o, test) for _, o in flat) / n:.1%}"

    lines = [
        f"{len(drawn)} cases x {len(outcomes[0])} seeds = {n} runs, "
        f"{sum(o.time_optimal for _, o in flat)} of them time-optimal (judged at their planned arrival)",
        "",
        "| target | runs meeting it |",
        "| --- | --- |",
        f"| true RMS <= max(1.5 um, 3 noise std) | {rate('rms_ok')} |",
        f"| error at arrival <= 50 um | {rate('arrival_ok')} |",
        f"| settled inside 2 um <= 0.2 s after arrival | {rate('settle_ok')} |",
        f"| all three | {rate('ok')} |",
        "",
        f"error at the arrival <= 2 um (inside the band already): {rate('landed')}",
        "",
        "all three, by noise: "
        + ", ".join(
            f"{noise * 1e6:g} um {sum(o.ok for o in runs) / len(runs):.0%} of {len(runs)}"
            for noise in sorted({o.noise for _, o in flat})
            for runs in [[o for _, o in flat if o.noise == noise]]
        ),
        "",
    ]
    rms_case, rms = max(flat, key=lambda item: item[1].rms / max(1.5e-6, 3.0 * item[1].noise))
    arr_case, arr = max(flat, key=lambda item: item[1].arrival)
    never = [(case, o) for case, o in flat if o.settle is None]
    set_case, settle = never[0] if never else max(flat, key=lambda item: item[1].settle or 0.0)
    lines += [
        f"worst true RMS: {rms.rms * 1e6:.2f} um (noise {rms.noise * 1e6:g} um) at {_label(rms_case)}",
        f"worst error at arrival: {arr.arrival * 1e6:.1f} um at {_label(arr_case)}",
        "worst settling after arrival: "
        + (f"never ({len(never)} runs)" if never else f"{settle.settle:.2f} s")
        + f" at {_label(set_case)}",
    ]
    return "\n".join(lines)


def save(path: Path, drawn: list[list[str]], sets: Sequence[str], outcomes: list[list[Outcome]]) -> None:
    """Every run's figures, with its case's overrides (as drawn) and the `--set` items, as JSON."""
    runs = [
        {"case": i, "seed": seed, "overrides": case, "sets": list(sets), **asdict(o)}
        for i, (case, per_case) in enumerate(zip(drawn, outcomes, strict=True))
        for seed, o in enumerate(per_case, 1)
    ]
    path.write_text(json.dumps(runs, indent=1))


Runs = dict[tuple[int, int], tuple[list[str], Outcome]]
"""Runs by (case, seed): the case's overrides as drawn, and the outcome."""


def load(path: Path) -> Runs:
    """The runs `save` wrote."""
    fields = set(Outcome.__dataclass_fields__)
    return {
        (r["case"], r["seed"]): (r["overrides"], Outcome(**{k: v for k, v in r.items() if k in fields}))
        for r in json.loads(path.read_text())
    }


def runs_of(drawn: list[list[str]], outcomes: list[list[Outcome]]) -> Runs:
    return {(i, seed): (case, o) for i, case in enumerate(drawn) for seed, o in enumerate(outcomes[i], 1)}


@dataclass(frozen=True)
class Paired:
    """Two evaluations of the same runs: how many meet every target in each, and which changed."""

    runs: int
    before: int
    after: int
    fixed: list[tuple[int, int]]  # (case, seed) meeting every target only after
    broken: list[tuple[int, int]]  # ... only before

    @property
    def p_value(self) -> float:
        """Two-sided sign test of fixed against broken (1 when nothing changed)."""
        from scipy.stats import binomtest

        changed = len(self.fixed) + len(self.broken)
        return 1.0 if changed == 0 else float(binomtest(len(self.fixed), changed).pvalue)


def check_same_runs(before: Runs, drawn: list[list[str]], seeds: int) -> None:
    """A ValueError unless `before` holds the runs of these cases (as drawn) on seeds 1..`seeds`."""
    expected = {(i, seed) for i in range(len(drawn)) for seed in range(1, seeds + 1)}
    if before.keys() != expected:
        raise ValueError(
            f"--against: expected {len(drawn)} cases x {seeds} seeds = {len(expected)} runs but the file has "
            f"{len(before)} ({len({k[0] for k in before})} cases)"
        )
    for (i, _seed), (case, _) in sorted(before.items()):
        if case != drawn[i]:
            raise ValueError(f"--against: case {i} is another case there: {_label(case)} against {_label(drawn[i])}")


def paired(before: Runs, after: Runs) -> Paired:
    """The same runs in two evaluations (`check_same_runs`), compared one by one."""
    keys = sorted(after)
    fixed = [k for k in keys if after[k][1].ok and not before[k][1].ok]
    broken = [k for k in keys if before[k][1].ok and not after[k][1].ok]
    return Paired(len(keys), sum(before[k][1].ok for k in keys), sum(after[k][1].ok for k in keys), fixed, broken)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=150, help="cases drawn (default 150)")
    parser.add_argument("--seeds", type=int, default=3, help="noise seeds per case (default 3)")
    parser.add_argument("--friction", choices=("known", "off", "coulomb"), default="known")
    parser.add_argument("--draw", type=int, default=DRAW, help=f"seed the cases are drawn from (default {DRAW})")
    parser.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scenario override added to every case (repeatable)",
    )
    parser.add_argument("--save", type=Path, help="write every run's figures to this JSON file")
    parser.add_argument("--against", type=Path, help="compare run by run with a file --save wrote before")
    args = parser.parse_args(argv)
    drawn = cases(args.cases, args.friction, args.draw)
    before = load(args.against) if args.against else None
    if before is not None:
        try:
            check_same_runs(before, drawn, args.seeds)
        except ValueError as exc:
            raise SystemExit(str(exc)) from None
    print(f"friction {args.friction}: ", end="", flush=True)
    run = [case + args.sets for case in drawn]  # the cases as run; `drawn` names them in the saved file
    outcomes = evaluate(run, args.seeds, args.jobs)
    print(report(run, outcomes))
    if args.save:
        save(args.save, drawn, args.sets, outcomes)
    if before is not None:
        c = paired(before, runs_of(drawn, outcomes))
        print(
            f"\nagainst {args.against}: every target met by {c.before} -> {c.after} of {c.runs} runs; "
            f"{len(c.fixed)} fixed, {len(c.broken)} broken (sign test p = {c.p_value:.2g})"
        )


if __name__ == "__main__":
    sys.exit(main())
