"""LTI model: shape checks, zero-order hold, augmentation and the offset-free condition."""

import numpy as np
import pytest

from controller import PAPER_MODEL, LTIModel, ModelError, OffsetFreeError, ShapeError, TargetError, augment
from controller.target import TargetCalculator


def test_shape_error_names_matrix_expected_and_found():
    with pytest.raises(ShapeError, match=r"B: expected \(2, 1\) but found \(1, 2\)"):
        LTIModel(A=np.eye(2), B=np.zeros((1, 2)), C=np.ones((1, 2)), dt=0.01)
    with pytest.raises(ShapeError, match=r"C: expected \(1, 2\) but found \(1, 3\)"):
        LTIModel(A=np.eye(2), B=[0.0156, 0.0], C=np.ones((1, 3)), dt=0.01)


def test_sizes_and_default_D():
    assert (PAPER_MODEL.n, PAPER_MODEL.m, PAPER_MODEL.p) == (2, 1, 1)
    np.testing.assert_array_equal(PAPER_MODEL.D, np.zeros((1, 1)))
    assert PAPER_MODEL.dt == 0.01


def test_zero_order_hold_of_a_mass_damper_is_exact():
    a, kf, dt = 18.50, 4.187, 0.01  # b/m (1/s) and Kf/m (m/s^2/A), docs/conventions.md §2
    model = LTIModel.from_continuous(A=[[0, 1], [0, -a]], B=[[0], [kf]], C=[[1, 0]], dt=dt)
    e = np.exp(-a * dt)
    A_exact = np.array([[1, (1 - e) / a], [0, e]])
    B_exact = np.array([[kf / a * (dt - (1 - e) / a)], [kf / a * (1 - e)]])
    np.testing.assert_allclose(model.A, A_exact, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.B, B_exact, rtol=1e-10, atol=0)
    # same poles as the identified model (docs/conventions.md §2): 1 and 0.8311
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(model.A)), [0.8311, 1.0], atol=1e-4)


def test_paper_augmentation_is_eq_13():
    aug = augment(PAPER_MODEL)
    np.testing.assert_array_equal(aug.A, [[1.8311, -0.8311, 0.0156], [1, 0, 0], [0, 0, 1]])
    np.testing.assert_array_equal(aug.B, [[0.0156], [0], [0]])
    np.testing.assert_array_equal(aug.C, [[0.0144, 0.0101, 0]])
    assert (aug.n, aug.nd, aug.na) == (2, 1, 3)


def test_output_disturbance_on_an_integrating_plant_fails_the_offset_free_rank():
    with pytest.raises(OffsetFreeError, match=r"rank \[I - A, -Bd; C, Cd\]: expected n \+ nd = 3 but found 2"):
        augment(PAPER_MODEL, bd=[[0.0], [0.0]], cd=[[1.0]])


def test_undetectable_model_and_feedthrough_are_rejected():
    with pytest.raises(ModelError, match="detectable"):
        augment(LTIModel(A=np.eye(2), B=[[1.0], [0.0]], C=[[1.0, 0.0]], dt=0.01))
    with pytest.raises(ModelError, match="D: expected zeros"):
        augment(LTIModel(A=PAPER_MODEL.A, B=PAPER_MODEL.B, C=PAPER_MODEL.C, D=[[1.0]], dt=0.01))


def test_target_of_an_input_disturbance_cancels_it():
    target = TargetCalculator(augment(PAPER_MODEL))
    x_ref, u_ref = target.solve([0.369], [0.2])
    np.testing.assert_allclose(u_ref, [-0.369], atol=1e-12)
    np.testing.assert_allclose(PAPER_MODEL.C @ x_ref, [0.2], atol=1e-14)
    # at rest: x_ref = A x_ref + B (u_ref + d)
    np.testing.assert_allclose(PAPER_MODEL.A @ x_ref + PAPER_MODEL.B @ (u_ref + 0.369), x_ref, atol=1e-12)


def test_singular_target_is_a_clear_error():
    stable = LTIModel(A=np.diag([0.5, 0.5]), B=[[1.0], [0.0]], C=[[0.0, 1.0]], dt=0.01)  # u never reaches y
    with pytest.raises(TargetError, match=r"expected a nonsingular matrix \(rank 3\) but found rank 2"):
        TargetCalculator(augment(stable, disturbance=False))
