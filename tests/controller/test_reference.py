"""Moves and the reference (y_ref, K*) they give."""

import numpy as np
import pytest

from controller import Move, SettingsError, reference_at


def test_paper_move_counts_down_from_60_to_0():
    moves = [Move(request_time=0.4, target=0.2, motion_time=0.6)]
    assert reference_at(moves, 0.4, 0.01, 0.0).k_star == 60
    assert reference_at(moves, 0.1 * 4, 0.01, 0.0).k_star == 60  # 0.4000000000000001
    assert reference_at(moves, 0.41, 0.01, 0.0).k_star == 59
    assert reference_at(moves, 1.0, 0.01, 0.0).k_star == 0
    assert reference_at(moves, 1.7, 0.01, 0.0).k_star == 0
    np.testing.assert_array_equal(reference_at(moves, 0.5, 0.01, 0.0).y_ref, [0.2])


def test_before_any_move_the_reference_is_the_initial_output():
    ref = reference_at([Move(0.4, 0.2, 0.6)], 0.39, 0.01, 0.05)
    np.testing.assert_array_equal(ref.y_ref, [0.05])
    assert ref.k_star == 0


def test_the_last_requested_move_is_active():
    moves = [Move(0.4, 0.2, 0.6), Move(1.5, 0.0, 0.5)]
    assert reference_at(moves, 1.6, 0.01, 0.0).k_star == 40
    np.testing.assert_array_equal(reference_at(moves, 1.6, 0.01, 0.0).y_ref, [0.0])


def test_invalid_move_is_rejected():
    with pytest.raises(SettingsError, match="motion_time"):
        Move(0.4, 0.2, -1.0)
