"""A built EOMPC controller as named constant tables: everything its step multiplies, for code generation.

The exported C step (``cosim export``) must take the decisions the Python step takes, so it is fed
the very arrays this package prepared, not a second derivation: the estimator map, the least-norm
candidate of every horizon N with its bound check, the terminal equalities Gamma_N and b_N, the
fallback QPs. Only the per-N exact QPs are not stored whole (their constraint rows grow as N^2);
they are rebuilt from the output impulse response (a block Toeplitz matrix) and the free response,
and :func:`controller_tables` checks that the rebuild equals the prepared rows (to rounding: numpy's
matmul may round a column differently as the matrix widens with N, by an ulp).

Glossary as in :mod:`controller.prediction` and :mod:`controller.horizon`: v the sample vector,
U the free inputs, N the horizon, nb the bounded rows (E u_k for k < N_max, then y_k or F x_k for
k = 1..N_max).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import adaptation, fallback, friction, landing, qp
from .base import Controller
from .eompc import EnergyOptimalPlanner
from .errors import SettingsError
from .horizon import Horizon
from .prediction import Predictor

__all__ = ["ControllerTables", "controller_tables"]


@dataclass(frozen=True, eq=False)
class ControllerTables:
    """Sizes (``sizes``: n, nd, na, m, p, nv, qu, qy, nb, n_min, n_max, has_f, friction), scalars
    (``scalars``: dt, tolerances, friction settings) and float64 arrays (``arrays``), by name."""

    kind: str
    sizes: dict[str, int]
    scalars: dict[str, float]
    arrays: dict[str, NDArray[np.float64]]


def _require(condition: bool, what: str) -> None:
    if not condition:
        raise SettingsError(f"export: {what}")


def controller_tables(ctrl: Controller) -> ControllerTables:
    """The tables of ``ctrl`` (offset-free EOMPC or EOMPC, single input and output, E = I)."""
    planner = ctrl.planner
    _require(isinstance(planner, EnergyOptimalPlanner), f"expected an EOMPC kind but found {ctrl.kind!r}")
    assert isinstance(planner, EnergyOptimalPlanner)
    _require(planner.n_min <= planner.n_max, "expected n_min <= n_max")
    setup, layout, bounds = planner.setup, ctrl.layout, planner.setup.bounds
    model = setup.model
    n, nd, na, m, p, nv = layout.n, layout.nd, layout.na, layout.m, layout.p, layout.nv
    _require(m == 1 and p == 1, f"expected a single-input single-output model but found m = {m}, p = {p}")
    _require(bounds.e_is_identity, "expected input bounds on u itself (E = I)")
    n_min, n_max = planner.n_low, planner.n_max  # n_min: the shortest horizon prepared
    qu, qy = bounds.qu, bounds.qy
    nb = n_max * (qu + qy)
    horizons = [planner.horizons[N] for N in range(n_min, n_max + 1)]
    full = planner.horizons[n_max]
    plan_size = setup.plan_size
    arrays: dict[str, NDArray[np.float64]] = {
        "estimate": ctrl._estimate_at_rest,
        "estimate_moving": ctrl._estimate_moving,  # while K* > 0 (estimator_moving; else the same)
        "input_target": ctrl._input_target,
        "reset_x": ctrl.target.Tx_y,
        "reset_u": ctrl.target.Tu_y,
        "lo_u": bounds.lo_u,
        "hi_u": bounds.hi_u,
        "lo_y": bounds.lo_y,
        "hi_y": bounds.hi_y,
        "u_ref_map": full.maps.u_ref,
        "x_ref_map": full.maps.x_ref,
        "C": model.plant.C,
        "Cd": model.Cd if nd else np.zeros((p, 1)),
        "F": bounds.F if bounds.F is not None else np.zeros((qy, n)),
        "R": np.asarray(planner.horizons[n_max].hessian[:m, :m] / 2.0),
        "lower": full.maps.lower,
        "upper": full.maps.upper,
    }
    # per horizon N = n_min..n_max: the least-norm candidate (u_0 row, then the nb bounded rows)
    arrays["candidate"] = np.stack(
        [np.vstack([h.candidate.map[:m], h.candidate.map[plan_size : plan_size + nb]]) for h in horizons]
    )
    _check_candidates(horizons, plan_size, nb)
    arrays["terminal_rhs"] = np.stack([h.terminal_rhs for h in horizons])
    arrays["gamma"] = np.concatenate([h.terminal_rows.ravel() for h in horizons])
    arrays["least_norm_gain"] = np.concatenate([h.least_norm_gain.ravel() for h in horizons])
    impulse, free_out = _toeplitz_parts(full, n_max, qu, qy, m, nv)
    _check_rebuild(horizons, impulse, free_out, n_max, qu, qy, m)
    arrays["impulse"], arrays["free_out"] = impulse, free_out
    arrays.update(_plan_parts(ctrl, planner))
    arrays.update(_fallback_parts(planner))
    sizes = dict(n=n, nd=nd, na=na, m=m, p=p, nv=nv, qu=qu, qy=qy, nb=nb, n_min=n_min, n_max=n_max)
    sizes["has_f"] = int(bounds.F is not None)
    sizes["n_min_settle"], sizes["n_min_moving"] = planner.n_min, planner.n_min_moving
    sizes["in_flight"] = ctrl.model.n - ctrl.plant_model.n  # inputs in flight (input_delay)
    scalars = dict(dt=ctrl.dt, feas_tol=qp.FEAS_TOL, daqp_primal_tol=qp.DAQP_PRIMAL_TOL)
    scalars["daqp_iter_limit"] = float(qp.DAQP_ITER_LIMIT)
    scalars["fallback_scale"] = float(planner._fallback._scale)
    scalars["fallback_energy_weight"] = fallback.FALLBACK_ENERGY_WEIGHT
    scalars["no_bound"] = 1e30
    sizes["friction"] = int(ctrl.friction is not None)
    if ctrl.friction is not None:
        fm = ctrl.friction
        scalars.update(coulomb=fm.coulomb, hold_band=fm.hold_band, rest_velocity=fm.rest_velocity)
        scalars.update(entry=friction._ENTRY, significance=friction._SIGNIFICANCE, decay=friction._DECAY)
        scalars.update(floor=fm.floor, min_hold_samples=float(friction._MIN_HOLD_SAMPLES))
        scalars.update(known_significance=friction._KNOWN_SIGNIFICANCE, noise_bands=friction._NOISE_BANDS)
        scalars["noise_samples"] = float(friction._NOISE_SAMPLES)
        scalars["rest_decay"] = float(fm.rest_decay)
        arrays["friction_rows"] = fm._rows
        scalars["rest_spread"] = friction._REST_SPREAD
        sizes["rest_n"] = 0 if fm.rest_state is None else fm.rest_state.size  # FrictionModel.rest_state
        if fm.rest_state is not None:
            arrays["friction_rest"] = fm.rest_state
        if fm.landing is not None:  # controller.landing: its physics and constants
            land = fm.landing
            scalars.update(landing=1.0, land_dt=land.dt, land_alpha=land.alpha, land_phi1=land.phi1)
            scalars.update(land_phi2=land.phi2, land_gain=land.gain, land_jump=land.jump)
            scalars.update(land_spreads=landing._SPREADS, land_brake=landing._BRAKE, land_reach=landing._REACH)
            scalars.update(land_max_samples=float(landing._MAX_SAMPLES))
    sizes["adaptation"] = int(ctrl.adaptation is not None)
    if ctrl.adaptation is not None:
        ad = ctrl.adaptation
        arrays.update(adapt_A=ad.A, adapt_B=ad.B, adapt_C=ad.C, adapt_velocity=ad.velocity_row)
        scalars.update(adapt_prior_g=ad.prior[0], adapt_prior_h=ad.prior[1], adapt_prior_c=ad.prior[2])
        scalars.update(adapt_gain_lo=ad.gain_range[0], adapt_gain_hi=ad.gain_range[1])
        scalars["adapt_noise_variance"] = adaptation._NOISE_VARIANCE
        scalars.update(adapt_damping_limit=ad.damping_limit, adapt_u_lo=ad.u_range[0], adapt_u_hi=ad.u_range[1])
    tables = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in arrays.items()}
    return ControllerTables(ctrl.kind, sizes, scalars, tables)


def _check_candidates(horizons: list[Horizon], plan_size: int, nb: int) -> None:
    """The candidate's last block is the negated bounded rows, its limits [upper; -lower] (the C step
    checks lower <= b <= upper on one block)."""
    for h in horizons:
        M = h.candidate.map
        if not np.array_equal(M[plan_size + nb :], -M[plan_size : plan_size + nb]):
            raise SettingsError(f"export: the candidate of N = {h.N} is not [plan; b; -b]")


def _toeplitz_parts(
    full: Horizon, n_max: int, qu: int, qy: int, m: int, nv: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """impulse[q] (qy x m): output row k, input j with k - j = q; free_out[k-1] (qy x nv): output row k on v."""
    inputs, sample = full.bounded_of_inputs, full.bounded_of_sample
    impulse = np.zeros((n_max + 1, qy, m))
    for q in range(1, n_max + 1):
        rows = slice(n_max * qu + (q - 1) * qy, n_max * qu + q * qy)
        impulse[q] = inputs[rows, 0:m]
    free_out = sample[n_max * qu :].reshape(n_max, qy, nv)
    return impulse, np.ascontiguousarray(free_out)


def _check_rebuild(
    horizons: list[Horizon],
    impulse: NDArray[np.float64],
    free_out: NDArray[np.float64],
    n_max: int,
    qu: int,
    qy: int,
    m: int,
) -> None:
    """The output rows k = 1..N-1 of every horizon's exact QP equal their rebuild (to 1e-13 relative)."""
    for h in horizons:
        N = h.N
        for k in range(1, N):
            rows = slice(n_max * qu + (k - 1) * qy, n_max * qu + k * qy)
            rebuilt = np.zeros((qy, N * m))
            for j in range(k):
                rebuilt[:, j * m : (j + 1) * m] = impulse[k - j]
            same_inputs = _close(h.bounded_of_inputs[rows], rebuilt)
            if not (same_inputs and _close(h.bounded_of_sample[rows], free_out[k - 1])):
                raise SettingsError(f"export: the output rows of N = {N} are not the block Toeplitz rebuild")


def _close(a: NDArray[np.float64], b: NDArray[np.float64]) -> bool:
    scale = max(float(np.abs(a).max(initial=0.0)), 1e-300)
    return bool(np.allclose(a, b, rtol=1e-13, atol=1e-13 * scale))


def _plan_parts(ctrl: Controller, planner: EnergyOptimalPlanner) -> dict[str, NDArray[np.float64]]:
    """For the plan diagnostics: y_k on v is
    (plan_free[k] + plan_tail[max(k - N, 0)]) v + sum_j plan_pulse[k - j] U_j."""
    setup = planner.setup
    predictor = Predictor(setup.model, setup.target, setup.layout, setup.bounds, setup.n_max)
    C = setup.model.plant.C
    Cd_d = setup.model.Cd @ setup.layout.dsel
    plan_free = np.einsum("pn,knv->kpv", C, predictor._free) + Cd_d[None]
    plan_tail = np.einsum("pn,knv->kpv", C, predictor._tail)
    plan_pulse = np.einsum("pn,knm->kpm", C, predictor._pulse)
    return {"plan_free": plan_free, "plan_tail": plan_tail, "plan_pulse": plan_pulse}


def _fallback_parts(planner: EnergyOptimalPlanner) -> dict[str, NDArray[np.float64]]:
    """The least-violation and least-overshoot QPs at N_max, as the fallback set them up."""
    fb = planner._fallback
    return {
        "fallback_f_map": -2.0 * fb.observed_gamma.T,
        "observability": fb.observability,
        "fallback_H": fb.qp.H,
        "fallback_A": fb.qp.A,
        "overshoot_H": fb.overshoot.H,
        "overshoot_A": fb.overshoot.A,
    }
