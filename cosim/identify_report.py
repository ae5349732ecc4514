"""The rows of the identification report that `cosim identify` prints: the experiment, the fit on
held-out data, the friction and the integrator decision (the poles and the DC gain are printed by
`cosim.report.print_identification`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from cosim.identify import Identification

__all__ = ["identification_rows"]


def identification_rows(result: Identification) -> list[tuple[str, str]]:
    """(figure, value) rows, in the report's order."""
    s, f, e = result.settings, result.friction, result.evidence
    experiment = (
        f"triangle +-{s.travel * 1e3:.4g} mm at {s.speed:g} m/s, PRBS +-{s.amplitude:g} A (clock {s.clock:g} s), "
        f"kp {s.kp:g} A/m, {s.duration:g} s, band +-{s.band * 1e3:.4g} mm; moved "
        f"{abs(result.y - result.y[0]).max() * 1e3:.3g} mm at most, peak current {abs(result.u).max():.3g} A"
    )
    breakaway = "not seen" if f.breakaway_A is None else f"{f.breakaway_A:.4g} A (largest current held at standstill)"
    return [
        ("experiment", experiment),
        (
            "fit on validation data",
            f"{result.fit_percent:.2f} % (NRMSE {result.nrmse:.3g}), friction included, over one-direction motion",
        ),
        ("samples used", f"{100 * result.used_fraction:.0f} % of the estimation record (one-direction motion)"),
        ("Coulomb friction", f"{f.coulomb_A:.4g} A (d = offset - coulomb sign(v) at the current input)"),
        ("friction offset", f"{f.offset_A:.3g} A"),
        ("breakaway", breakaway),
        ("integrator", e.reason()),
    ]
