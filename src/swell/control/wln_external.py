"""WLN with the external wrench (Section 6.3.1, Eqs. 6.5-6.6), the baseline of Chapter 6.

With the wrench w the arm applies (``swell.robots.wrench``), the torque is
tau = M qdd + tau_c + tau_b + tau_g + J^T R w (Eq. 6.1). Minimising 1/2 tau'^T M^-1 tau' subject to
J qdd + Jdot qd = xdd, with tau' = M qdd + tau_c + tau_b + J^T R w + gamma M qd (gravity excluded
as in Nedungadi & Kazerounian), gives by Lagrange multipliers

    qdd = J_M^+ (xdd - Jdot qd) - N_M (M^-1 (tau_c + tau_b + J^T R w) + gamma qd).

The printed Eqs. 6.5-6.6 have "+ N_M M^-1 (...)" and "N_M (M^-1 (...) - gamma qd)": the sign of the
torque term is flipped against Eq. 5.11/5.12 and against the Lagrange solution; the tests check the
form above against a direct KKT solve. It is Eq. 5.12 (``swell.control.wln``) with J^T R w added
to tau_c + tau_b. With massless virtual joints M^-1 is the M~^-1 of Eq. 6.23, whose virtual block
is zero: the virtual joints then never move (the WLN baseline on the 9-DOF blasting model is the
exact 6-DOF solution).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swell.control.acceleration import desired_acceleration
from swell.control.base import (
    ArmState,
    BaseMeasurement,
    Command,
    ForecastInput,
    Reference,
)
from swell.control.wln import WLN, wln_acceleration
from swell.robots.model import Robot
from swell.robots.wrench import ExternalWrench, check_wrench, wrench_joint_torque


class WLNExternal(WLN):
    """WLN with the external wrench (Eq. 6.6, sign corrected: see the module docstring).

    Args:
        robot, dt, gamma: as ``WLN``; ``options`` are ``WLN``'s keyword arguments (``gains``,
            ``damping``, ``effort_limit``, ``gravity_world``, ``damping_energy``).
        wrench: the wrench the arm applies (``ExternalWrench``).
    """

    def __init__(
        self, robot: Robot, dt: float, wrench: ExternalWrench, gamma: float = 0.2, **options: Any
    ) -> None:
        super().__init__(robot, dt, gamma, **options)
        self.wrench = check_wrench(robot, wrench)
        self._wrench_frame = self.wrench.frame_id(robot)
        # a world or base wrench at the end-effector: the tick's terms carry its Jacobian
        self._shares_jacobian = (
            self._wrench_frame == robot.ee_frame_id and self.wrench.expressed_in != "local"
        )

    def step(
        self, arm: ArmState, base: BaseMeasurement, forecast: ForecastInput, reference: Reference
    ) -> Command:
        """One tick: PD (Eq. 5.20), Eq. 6.6, tau of Eq. 6.1; ``forecast`` is ignored. Bad input:
        the safe command, gravity compensation holding the wrench too (``swell.control.wln``)."""
        checked = self._check(arm, base, reference)
        if checked.fault is not None:
            return self._safe(checked, checked.fault)
        terms, notes = self._terms(checked)
        jac = terms.jacobian if self._shares_jacobian else None
        ext = wrench_joint_torque(
            self.robot, checked.q, self.wrench, terms.R_world_base, jac, self._wrench_frame
        )
        task = terms.task_error(desired_acceleration(terms, checked.reference, self.gains))
        res, lam2 = self._resolution(terms.jacobian, terms.mass_inv)
        gamma = self.effective_gamma(terms)
        ddq = wln_acceleration(res, task, terms.mass_inv, terms.bias + ext, terms.dq, gamma)
        return self._command(checked, terms, ddq, notes, lam2, ext)

    def _hold_external(self, q: np.ndarray, R_world_base: np.ndarray) -> np.ndarray:
        """J^T R w at ``q``: the safe command holds the wrench too (Eq. 6.1)."""
        return wrench_joint_torque(self.robot, q, self.wrench, R_world_base)
