"""Offset-free MPC (Eq. 6): zero offset, saturation and energy ordering of the paper's comparison."""

import numpy as np
import pytest


def test_offset_free_mpc_removes_a_constant_input_disturbance(paper_controller, sim):
    run = sim.run(paper_controller("offset-free-mpc"), disturbance=lambda y: 0.3, duration=4.0)
    assert np.max(np.abs(run.y[-50:] - 0.2)) < 1e-9
    assert run.steps[-1].d_hat[0] == pytest.approx(0.3, abs=1e-9)
    assert all(s.n == 80 for s in run.steps)


def test_paper_comparison_ordering(paper_controller, sim):
    """docs/conventions.md §5: offset-free MPC saturates at 3 A and spends the most energy; EOMPC keeps an
    offset of the order of 1 mm; offset-free EOMPC arrives within 0.5 mm at 1.0 s and then stays at
    the noise level."""
    runs = {
        kind: sim.run(paper_controller(kind), disturbance=sim.cogging, noise=0.5e-6)
        for kind in ("offset-free-eompc", "eompc", "offset-free-mpc")
    }
    ofe, eo, mpc = runs["offset-free-eompc"], runs["eompc"], runs["offset-free-mpc"]
    assert np.max(np.abs(mpc.u)) == pytest.approx(3.0, abs=1e-9)
    assert np.max(np.abs(ofe.u)) < 2.9
    assert mpc.energy > ofe.energy and mpc.energy > eo.energy
    assert abs(ofe.y_at(1.0) - 0.2) < 0.5e-3
    rms_after = np.sqrt(np.mean((ofe.y[int(1.15 / 0.01) :] - 0.2) ** 2))
    assert rms_after < 2e-6
    assert 0.3e-3 < np.mean(np.abs(eo.y[-50:] - 0.2)) < 3e-3
    assert np.sqrt(np.mean((mpc.y[-30:] - 0.2) ** 2)) < 2e-6
    assert abs(mpc.y_at(1.0) - 0.2) > abs(ofe.y_at(1.0) - 0.2)
