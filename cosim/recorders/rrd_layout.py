"""What the Rerun recording holds and how the viewer shows it: the timeline, one entity per panel
with its series (names and colours), the plan entities, and the default blueprint.

Entities (timeline `sim_time`, simulated seconds), one per panel; each logs `rr.Scalars` with one
value per series and row, named and coloured by a static `rr.SeriesLines` (see `PANELS`):
- `motion_time`: the motion time T still to go (Fig. 4a)
- `position`: reference, measured, true (Fig. 4b); `velocity`
- `current`: applied, u_min, u_max, target u_ref (Fig. 4c)
- `error`: reference - true position, reference - measurement (Fig. 4d)
- `disturbance`: acting, estimate (Fig. 5 and 6)
- `horizon`: N, K*; `solver`: solve time (s), QPs, iterations; `solver/status` (text, when it changes)
- `plan/position`, `plan/current`: the controller's plan at each step, as bar charts (float32) over
  the time ahead k * dt
- `run/scenario`, `run/summary` (static documents), `run/events` (the error of a failed run)
"""

from __future__ import annotations

from typing import Any

import rerun.blueprint as rrb

TIMELINE = "sim_time"
APPLICATION_ID = "cosim"

_GREY = (150, 150, 150)
_BLUE = (31, 119, 180)
_ORANGE = (255, 127, 14)
_GREEN = (44, 160, 44)
_RED = (214, 39, 40)
_PURPLE = (148, 103, 189)

# The plotted signals, one entity per panel: each entity logs `rr.Scalars` with one value per series
# and row (its series names and colours are logged once, statically, as `rr.SeriesLines`).
# (entity path, ((field of Signals or derived, series name, colour), ...))
PANELS: tuple[tuple[str, tuple[tuple[str, str, tuple[int, int, int]], ...]], ...] = (
    ("motion_time", (("motion_time_remaining", "motion time remaining T (s)", _BLUE),)),
    (
        "position",
        (
            ("position_ref", "reference y_ref (m)", _GREY),
            ("position_measured", "measured y (m)", _ORANGE),
            ("position_true", "true position (m)", _BLUE),
        ),
    ),
    (
        "current",
        (
            ("current", "applied current u (A)", _BLUE),
            ("current_min", "u_min (A)", _PURPLE),
            ("current_max", "u_max (A)", _RED),
            ("current_target", "target u_ref (A)", _GREEN),
        ),
    ),
    ("error", (("error", "y_ref - true position (m)", _BLUE), ("error_measured", "y_ref - measured (m)", _ORANGE))),
    (
        "disturbance",
        (
            ("disturbance_acting", "acting disturbance d (A)", _RED),
            ("disturbance_estimate", "estimated disturbance d^ (A)", _BLUE),
        ),
    ),
    ("horizon", (("horizon", "horizon N", _BLUE), ("k_star", "K* (samples to arrival)", _ORANGE))),
    (
        "solver",
        (
            ("solve_time_s", "controller time (s)", _BLUE),
            ("qps", "QPs per step", _ORANGE),
            ("iterations", "solver iterations", _GREEN),
        ),
    ),
    ("velocity", (("velocity", "velocity (m/s)", _BLUE),)),
)
# (field, entity path, series name, colour), one per series
SERIES: tuple[tuple[str, str, str, tuple[int, int, int]], ...] = tuple(
    (field, entity, name, colour) for entity, series in PANELS for field, name, colour in series
)
# entity path -> the fields of its values, in order
FIELDS_OF_ENTITY: dict[str, tuple[str, ...]] = {
    entity: tuple(field for field, _, _ in series) for entity, series in PANELS
}
PLAN_ENTITIES = ("plan/position", "plan/current")
PLAN_COLOURS: dict[str, tuple[int, int, int]] = {"plan/position": _BLUE, "plan/current": _GREEN}


def default_blueprint() -> rrb.Blueprint:
    """The paper's Fig. 4 (a)-(d) on the left, Fig. 5 and 6 and the controller on the right."""

    def series(
        origin: str, name: str, legend: rrb.Corner2D = rrb.Corner2D.RightTop, **kwargs: Any
    ) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name, plot_legend=rrb.PlotLegend(corner=legend), **kwargs)

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                series("/motion_time", "(a) motion time T (s)"),
                series("/position", "(b) position (m)", rrb.Corner2D.RightBottom),
                series("/current", "(c) current (A)", rrb.Corner2D.RightBottom),
                series("/error", "(d) output error (m)"),
            ),
            rrb.Vertical(
                series("/disturbance", "Fig. 5 disturbance (A)"),
                series(
                    "/disturbance",
                    "Fig. 6 disturbance, last 1.5 s before the cursor (A)",
                    time_ranges=rrb.VisibleTimeRange(
                        TIMELINE,
                        start=rrb.TimeRangeBoundary.cursor_relative(seconds=-1.5),
                        end=rrb.TimeRangeBoundary.cursor_relative(),
                    ),
                ),
                rrb.Tabs(
                    series("/horizon", "horizon N and K*"),
                    rrb.BarChartView(origin="/plan/position", name="plan: position (m) vs time ahead (s)"),
                    rrb.BarChartView(origin="/plan/current", name="plan: current (A) vs time ahead (s)"),
                    series("/solver", "controller time, QPs"),
                    series("/velocity", "velocity (m/s)"),
                    rrb.TextDocumentView(origin="/run/summary", name="run summary"),
                ),
            ),
            column_shares=[1.0, 1.0],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
