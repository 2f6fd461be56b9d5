"""Time what one controller step needs from the robot layer, for Sawyer on a moving base.

    python benchmarks/robot_step.py [--json FILE] [--repeats N]

Times fk, the Jacobian, its time derivative, M, the full moving-base torque split (Eqs. 1.2,
5.8, 6.1) each on their own, and the whole set as a controller would call it (one kinematic pass
for pose, J and Jdot, then M and the torque split). Median and p99 in microseconds.
Target (DESIGN.md / issue 2): the whole set under 50 us median.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

sys.path.insert(0, str(Path(__file__).resolve().parent))
from swell.robots import BaseState, load, mass_matrix, torque_split  # noqa: E402
from timing import time_call, write_json  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", help="write results to this JSON file")
    parser.add_argument("--repeats", type=int, default=3000)
    args = parser.parse_args()

    robot = load("sawyer")
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng)
    dq = rng.normal(size=robot.nv) * 0.3
    ddq = rng.normal(size=robot.nv)
    base = BaseState(pin.exp3(np.array([0.05, -0.03, 0.1])), rng.normal(size=6), rng.normal(size=6))

    def whole_set() -> None:
        robot.kinematics(q, dq)
        mass_matrix(robot, q)
        torque_split(robot, q, dq, ddq, base)

    n = args.repeats
    results = {
        "robot": "sawyer",
        "fk": time_call(lambda: robot.fk(q), n),
        "jacobian": time_call(lambda: robot.jacobian(q), n),
        "jacobian_dot": time_call(lambda: robot.jacobian_dot(q, dq), n),
        "kinematics_fk_jacobian_jacobian_dot": time_call(lambda: robot.kinematics(q, dq), n),
        "mass_matrix": time_call(lambda: mass_matrix(robot, q), n),
        "torque_split_moving_base": time_call(lambda: torque_split(robot, q, dq, ddq, base), n),
        "whole_step_set": time_call(whole_set, n),
        "target_whole_step_p50_us": 50.0,
    }
    write_json(results, args.json)


if __name__ == "__main__":
    main()
