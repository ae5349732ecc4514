"""Robustness grid of offset-free EOMPC on the stick-slip `motor` scenario (issue 11).

Each case is a list of `--set` overrides of the `motor` scenario, run over noise seeds 1..S; the table
gives the worst over the seeds of: the true RMS error over the last 0.5 s, |error| at the requested
arrival, the settling time inside 2 um counted from the requested arrival, and the energy, with the
targets of issue 11 (RMS <= max(1.5 um, 3 noise std), arrival <= 50 um, settled <= 0.2 s after).

    python benchmarks/grid_stick_slip.py [--seeds 10] [--full] [--cases "NAME,NAME"] [--set KEY=VALUE ...]

`--full` adds the one-factor-at-a-time corners of the class (moves 10 um .. 0.24 m both ways, motion
times, mass +-20 %, damping +-30 %, Coulomb +-30 %, breakaway up to +50 %, cogging x0..x2, noise) and
two joint corners (Coulomb -30 % and +30 %, each with a breakaway 50 % above it). `--cases` runs only
the named cases (of either table), e.g. the issue's 10 seeds on the failing ones. `--set` adds a
scenario override to every case, to try a setting on the grid (as on the class at random,
`grid_stick_slip_random.py --set`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from cosim import master, scenario

P = "plant.parameters."
LISTED: dict[str, list[str]] = {
    "nominal 0.2 m in 0.6 s": [],
    "10 um move": ["moves.0.target=1e-5"],
    "0.2 mm move": ["moves.0.target=2e-4"],
    "0.05 m move": ["moves.0.target=0.05"],
    "-0.2 m move": ["moves.0.target=-0.2"],
    "mass 6 kg": [P + "mass=6"],
    "mass 4.2 kg": [P + "mass=4.2"],
    "damping 120": [P + "damping=120"],
    "breakaway 0.36 A": [P + "static_current=0.36"],
    "noise 2 um": ["noise.std=2e-6"],
}
FULL: dict[str, list[str]] = {
    "0.24 m move": ["moves.0.target=0.24"],
    "-10 um move": ["moves.0.target=-1e-5"],
    "0.2 m in 0.42 s (time-optimal limit)": ["moves.0.motion_time=0.42"],
    "0.2 m in 1 s": ["moves.0.motion_time=1.0"],
    "mass 4 kg": [P + "mass=4"],
    "damping 65": [P + "damping=65"],
    "Coulomb 0.21 A": [P + "coulomb_current=0.21", P + "static_current=0.21"],
    "Coulomb 0.39 A": [P + "coulomb_current=0.39", P + "static_current=0.39"],
    "breakaway 0.45 A": [P + "static_current=0.45"],
    "Coulomb 0.21 A with breakaway 0.315 A": [P + "coulomb_current=0.21", P + "static_current=0.315"],
    "Coulomb 0.39 A with breakaway 0.585 A": [P + "coulomb_current=0.39", P + "static_current=0.585"],
    "cogging x0": [P + "cogging_scale=0"],
    "cogging x2": [P + "cogging_scale=2"],
    "pole pitch 20 mm": [P + "cogging_period=0.02"],
}


@dataclass
class Worst:
    rms: float = 0.0
    arrival: float = 0.0
    settle: float | None = 0.0
    energy: float = 0.0
    noise: float = 0.5e-6

    def add(self, overrides: list[str], seed: int) -> None:
        s = scenario.load("motor", [*overrides, f"noise.seed={seed}"])
        self.noise = s.noise.std
        summary = master.run(s, logs=[]).summary
        move = summary.moves[0]
        self.rms = max(self.rms, summary.rms_error_true_m)
        self.arrival = max(self.arrival, abs(move.error_at_arrival_m or float("inf")))
        after = None if move.settling_time_s is None else move.settling_time_s - move.motion_time_s
        self.settle = None if after is None or self.settle is None else max(self.settle, after)
        self.energy = max(self.energy, summary.energy_A2)

    def ok(self) -> bool:
        return (
            self.rms <= max(1.5e-6, 3.0 * self.noise) + 1e-12
            and self.arrival <= 50e-6
            and self.settle is not None
            and self.settle <= 0.2 + 1e-9
        )


def grid(cases: dict[str, list[str]], seeds: int) -> dict[str, Worst]:
    out = {}
    for name, overrides in cases.items():
        worst = Worst()
        for seed in range(1, seeds + 1):
            worst.add(overrides, seed)
        out[name] = worst
    return out


def select(names: str) -> dict[str, list[str]]:
    """The cases named in ``names`` (comma-separated), in that order; an unknown name is an error."""
    known = {**LISTED, **FULL}
    wanted = [name.strip() for name in names.split(",") if name.strip()]
    unknown = [name for name in wanted if name not in known]
    if unknown:
        raise SystemExit(f"--cases: expected names of the grid's cases but found {', '.join(map(repr, unknown))}")
    return {name: known[name] for name in wanted}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--full", action="store_true")
    parser.add_argument("--cases", default="", help="comma-separated case names (of either table)")
    parser.add_argument(
        "--set", dest="sets", action="append", default=[], metavar="KEY=VALUE", help="added to every case (repeatable)"
    )
    args = parser.parse_args()
    cases = select(args.cases) if args.cases else {**LISTED, **(FULL if args.full else {})}
    cases = {name: [*overrides, *args.sets] for name, overrides in cases.items()}
    head = "true RMS [um] | error at arrival [um] | settled after arrival [s] | energy [A^2] | meets"
    print(f"| case (worst of {args.seeds} seeds) | {head} |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, w in grid(cases, args.seeds).items():
        settle = "never" if w.settle is None else f"{w.settle:.2f}"
        print(
            f"| {name} | {w.rms * 1e6:.2f} | {w.arrival * 1e6:.1f} | {settle} | {w.energy:.1f} | "
            f"{'yes' if w.ok() else 'no'} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
