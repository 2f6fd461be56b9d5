"""Scripted base motions of Section 4.3.2: pose, twist and acceleration agree."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.motion.scripted import hand_moved_board, relative_target


@pytest.mark.parametrize(
    "trajectory",
    [hand_moved_board(rate=1000.0, repeats=2), relative_target(6.0, rate=1000.0)],
    ids=["hand_moved_board", "relative_target"],
)
def test_derivatives_agree_with_finite_differences(trajectory):
    dt = trajectory.t[1] - trajectory.t[0]
    vel_fd = np.gradient(trajectory.position, dt, axis=0)
    np.testing.assert_allclose(trajectory.twist_world[1:-1, :3], vel_fd[1:-1], atol=2e-4)
    acc_fd = np.gradient(trajectory.twist_world, dt, axis=0)
    np.testing.assert_allclose(trajectory.acceleration_world[1:-1], acc_fd[1:-1], atol=5e-3)
    R = trajectory.rotation
    omega_fd = np.array([pin.log3(R[k + 1] @ R[k - 1].T) / (2 * dt) for k in range(1, len(R) - 1)])
    np.testing.assert_allclose(trajectory.twist_world[1:-1, 3:], omega_fd, atol=2e-4)


def test_hand_moved_board_phases():
    board = hand_moved_board(rate=100.0)
    rpy = board.euler
    t = board.t
    roll_phase = (t > 1.0) & (t < 9.0)
    assert np.abs(rpy[roll_phase, 0]).max() == pytest.approx(np.radians(10), rel=0.05)
    assert np.abs(rpy[roll_phase, 1]).max() < 1e-12  # one axis at a time
    assert np.abs(board.position[t < 19.0]).max() < 1e-12  # circles come last
    assert np.linalg.norm(board.twist_world[-1]) < 1e-9  # ends at rest
