"""The condensed prediction maps of `Predictor` against the plain step-by-step simulation of the model
on linear maps (`stepwise_maps`, the benchmark's baseline)."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.controller_baselines import stepwise_maps
from controller import PAPER_MODEL, ControllerSettings, LTIModel
from controller.base import resolve_bounds
from controller.model import augment
from controller.prediction import Layout, Predictor
from controller.target import TargetCalculator


def flexible_model() -> LTIModel:
    from cosim import scenario

    m = scenario.load("flexible").controller.model
    return LTIModel(A=np.array(m.A), B=np.array(m.B), C=np.array(m.C), dt=m.dt)


@pytest.mark.parametrize("model_name", ["paper", "flexible"])
@pytest.mark.parametrize("disturbance", [True, False])
def test_every_horizon_equals_the_step_by_step_simulation(model_name, disturbance):
    model = PAPER_MODEL if model_name == "paper" else flexible_model()
    aug = augment(model, None, None, disturbance=disturbance)
    layout = Layout(n=model.n, nd=aug.nd, m=model.m, p=model.p)
    bounds = resolve_bounds(model, ControllerSettings())
    target = TargetCalculator(aug)
    n_max = 80
    predictor = Predictor(aug, target, layout, bounds, n_max)
    for N in (1, 2, 5, 37, 79, 80):
        maps = predictor.maps(N)
        x_all, plan, bounded = stepwise_maps(aug, target, layout, bounds, N, n_max)
        scale = np.abs(plan).max()
        np.testing.assert_allclose(maps.x_all, x_all, rtol=0, atol=1e-12 * np.abs(x_all).max())
        np.testing.assert_allclose(maps.plan, plan, rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(maps.bounded, bounded, rtol=0, atol=1e-12 * scale)
        np.testing.assert_array_equal(maps.x_N, maps.x_all[N])
        assert maps.plan.shape == (n_max * model.m + (n_max + 1) * model.p, layout.nv + N * model.m)
