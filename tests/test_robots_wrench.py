"""The external wrench (Eqs. 6.1, 6.2, 6.20-6.22): ``ExternalWrench`` and its one joint-torque
function J^T R w, against Pinocchio's RNEA with the reaction as external forces."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from swell.errors import InvalidArgumentError, RobotModelError
from swell.robots import (
    STANDARD_GRAVITY,
    BaseState,
    ExternalWrench,
    torque_split,
    wrench_joint_torque,
)
from swell.robots.wrench import check_wrench, frame_jacobian, wrench_as_fext

R_BASE = pin.rpy.rpyToMatrix(0.1, -0.2, 0.3)
W = np.array([3.0, -2.0, 40.0, 0.5, -1.0, 0.2])


def _rnea_wrench_torque(robot, q, wrench, R_world_base):
    """The joint torque of ``wrench`` from two free-flyer RNEAs (with and without the reaction
    -w as fext), base still with orientation R_world_base: an independent route to J^T R w."""
    ff_model, ff_data = robot.free_flyer()
    q_ff = np.concatenate((np.zeros(3), pin.Quaternion(R_world_base).coeffs(), q))
    zero = np.zeros(ff_model.nv)
    ff_model.gravity.linear = np.zeros(3)
    fext = wrench_as_fext(robot, ff_model, q, wrench, R_world_base)
    with_w = pin.rnea(ff_model, ff_data, q_ff, zero, zero, fext)[6:].copy()
    without = pin.rnea(ff_model, ff_data, q_ff, zero, zero)[6:].copy()
    return with_w - without


@pytest.mark.parametrize("expressed_in", ["world", "base", "local"])
def test_wrench_torque_matches_rnea_with_fext(sawyer, expressed_in):
    rng = np.random.default_rng(4)
    q = sawyer.random_configuration(rng, 0.2)
    wrench = ExternalWrench(W, None, expressed_in)
    ours = wrench_joint_torque(sawyer, q, wrench, R_BASE)
    np.testing.assert_allclose(ours, _rnea_wrench_torque(sawyer, q, wrench, R_BASE), atol=1e-9)
    assert np.abs(ours).max() > 1.0
    # the frame matters: the same numbers in another frame give another torque
    other = "base" if expressed_in != "base" else "world"
    assert (
        np.abs(wrench_joint_torque(sawyer, q, ExternalWrench(W, None, other), R_BASE) - ours).max()
        > 1e-3
    )
    # torque_split reports the same J^T R w, and its total contains it
    dq = rng.normal(size=7)
    base = BaseState(R_BASE)
    with_w = torque_split(sawyer, q, dq, np.zeros(7), base, wrench=wrench)
    without = torque_split(sawyer, q, dq, np.zeros(7), base)
    np.testing.assert_allclose(with_w.external, ours, atol=1e-12)
    np.testing.assert_allclose(with_w.total - without.total, ours, atol=1e-9)


def test_nozzle_wrench_on_the_blasting_arm_matches_rnea(blasting):
    """The 25 N along z of the nozzle frame (Eqs. 6.21-6.22); the virtual joints feel none."""
    q = blasting.random_configuration(np.random.default_rng(6), 0.2)
    wrench = ExternalWrench(np.array([0, 0, 25.0, 0, 0.2, 0]), "nozzle", "local")
    ours = wrench_joint_torque(blasting, q, wrench)
    np.testing.assert_allclose(ours, _rnea_wrench_torque(blasting, q, wrench, np.eye(3)), atol=1e-9)
    np.testing.assert_allclose(ours[blasting.virtual], 0.0, atol=1e-12)
    # a local force along z is R_base_nozzle e_z in the base frame
    rot = blasting.fk(q, "nozzle").rotation
    in_base = ExternalWrench(np.r_[rot @ [0, 0, 25.0], rot @ [0, 0.2, 0]], "nozzle", "base")
    np.testing.assert_allclose(wrench_joint_torque(blasting, q, in_base), ours, atol=1e-12)


def test_given_jacobian_gives_the_same_torque(sawyer):
    q = sawyer.home
    for where in ("world", "base", "local"):
        wrench = ExternalWrench(W, "right_l4", where)
        fid = wrench.frame_id(sawyer)
        jac = frame_jacobian(sawyer, q, fid)
        np.testing.assert_array_equal(
            wrench_joint_torque(sawyer, q, wrench, R_BASE, jac, fid),
            wrench_joint_torque(sawyer, q, wrench, R_BASE),
        )


def test_world_is_the_default_frame_and_payload_is_weight_held_up():
    assert ExternalWrench(W).expressed_in == "world"
    w = ExternalWrench.payload(5.0)
    assert w.expressed_in == "world"
    np.testing.assert_allclose(w.wrench, [0, 0, 5.0 * 9.80665, 0, 0, 0])
    np.testing.assert_allclose(ExternalWrench.payload(2.0, np.array([0, 0, -1.0])).wrench[2], 2.0)


def test_wrench_is_a_read_only_copy():
    given = W.copy()
    wrench = ExternalWrench(given)
    given[0] = 99.0
    assert wrench.wrench[0] == W[0]
    with pytest.raises(ValueError, match="read-only"):
        wrench.wrench[0] = 1.0


def test_bad_wrench_names_the_argument(sawyer, blasting):
    with pytest.raises(InvalidArgumentError, match="wrench must be 6") as err:
        ExternalWrench(np.zeros(3))
    assert err.value.name == "wrench"
    with pytest.raises(InvalidArgumentError, match="wrench must be finite"):
        ExternalWrench(np.array([0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(InvalidArgumentError, match="expressed_in"):
        ExternalWrench(np.zeros(6), expressed_in="tool")
    with pytest.raises(InvalidArgumentError, match="payload mass"):
        ExternalWrench.payload(-1.0)
    with pytest.raises(RobotModelError, match="no_such_frame") as err:
        wrench_joint_torque(sawyer, sawyer.home, ExternalWrench(W, "no_such_frame"))
    assert err.value.robot == "sawyer"
    with pytest.raises(RobotModelError, match="virtual joints"):
        check_wrench(blasting, ExternalWrench(np.ones(6), "virtual_ee", "local"))
    with pytest.raises(InvalidArgumentError, match="an ExternalWrench"):
        check_wrench(sawyer, W)
    assert STANDARD_GRAVITY[2] == -9.80665
