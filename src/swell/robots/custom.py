"""A robot of the user's: a URDF or MJCF file plus what its description does not say well.

``RobotFile`` is what a scenario's ``[robot]`` table gives (``swell.sim.scenario``): the file,
the end-effector frame, joints to lock (a gripper's fingers), joint limits that replace the
file's (a URDF that carries another model's speeds, a tighter workspace) and the home
configuration inverse kinematics starts from. ``RobotFile.load`` builds the ``Robot``; every
value it refuses is an ``InvalidArgumentError`` whose ``name`` is the field (``ee_frame``,
``locked_joints``...), so a scenario can name its key.

Joint values are given per joint name, in the joints' own units (rad or m; a continuous joint's
angle in rad). ``home`` may also be a list of every controlled joint's position in joint order;
joints a ``home`` table leaves out start mid-range (continuous ones at 0).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from swell.errors import InvalidArgumentError, RobotModelError
from swell.robots.files import lock_joints, read_model, visual_loader
from swell.robots.model import Robot

FORMATS = {"urdf": "URDF", "mjcf": "MJCF"}


def _number(value: object, where: str, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InvalidArgumentError(f"{where} must be a finite number, got {value!r}", name)
    return float(value)


@dataclass(frozen=True)
class RobotFile:
    """A robot described by a file (module docstring).

    Attributes:
        path: the URDF or MJCF file.
        format: ``"urdf"`` or ``"mjcf"``.
        ee_frame: the end-effector frame (a link or frame of the file).
        name: the robot's name (default: the model's).
        locked_joints: joint name -> the position it is locked at.
        velocity_limits: joint name -> speed limit (rad/s or m/s, > 0).
        effort_limits: joint name -> torque limit (N m or N, > 0).
        position_limits: joint name -> (lower, upper) (rad or m); not for continuous joints.
        home: joint name -> position, or every joint's position in order; None: mid-range.
    """

    path: Path
    format: str
    ee_frame: str
    name: str = ""
    locked_joints: Mapping[str, float] = field(default_factory=dict)
    velocity_limits: Mapping[str, float] = field(default_factory=dict)
    effort_limits: Mapping[str, float] = field(default_factory=dict)
    position_limits: Mapping[str, Sequence[float]] = field(default_factory=dict)
    home: Mapping[str, float] | Sequence[float] | None = None

    @property
    def label(self) -> str:
        return self.name or Path(self.path).stem

    def load(self) -> Robot:
        """The ``Robot``: the file parsed, joints locked, limits replaced, home set."""
        kind = FORMATS.get(self.format)
        if kind is None:
            raise InvalidArgumentError(
                f"robot file format must be one of {list(FORMATS)}, got {self.format!r}", "format"
            )
        path = Path(self.path)
        if not path.is_file():
            raise InvalidArgumentError(f"{kind} file not found: {path}", self.format)
        try:
            model = read_model(path, kind)
        except RobotModelError as exc:
            raise InvalidArgumentError(str(exc), self.format) from exc
        locked = self._joint_values(self.locked_joints, list(model.names)[1:], "locked_joints")
        if locked:
            model = lock_joints(model, locked, self.label)
        if not model.existFrame(self.ee_frame):
            frames = [f.name for f in model.frames]
            raise InvalidArgumentError(
                f"{kind} {path.name} has no frame {self.ee_frame!r}; frames: {frames}", "ee_frame"
            )
        self._override_limits(model)
        source = str(path) + (f" (locked: {locked})" if locked else "")
        try:
            robot = Robot(model, self.ee_frame, self.label, source=source,
                          visual_loader=visual_loader(path, kind))  # fmt: skip
        except RobotModelError as exc:  # a joint swell cannot control: lock it
            raise InvalidArgumentError(str(exc), "locked_joints") from exc
        robot.model_file, robot.locked_joints = str(path.resolve()), dict(locked)
        if self.home is not None:
            robot.home = self._home(robot)
        return robot

    def _joint_values(
        self, values: Mapping[str, object], joints: list[str], key: str
    ) -> dict[str, float]:
        """``values`` checked: a table of numbers by joint name, every name a joint of
        ``joints``."""
        if not isinstance(values, Mapping):
            raise InvalidArgumentError(
                f"{key} must be a table of joint name = value, got {values!r}", key
            )
        unknown = [n for n in values if n not in joints]
        if unknown:
            locked = [n for n in unknown if n in self.locked_joints]
            why = f" ({locked} are locked)" if locked and key != "locked_joints" else ""
            raise InvalidArgumentError(
                f"{key}: {unknown} are not joints of {self.label!r}{why}; joints: {joints}", key
            )
        return {n: _number(v, f"{key}.{n}", key) for n, v in values.items()}

    def _override_limits(self, model: pin.Model) -> None:
        """Write the limit overrides into ``model`` (the reduced one: indices are its own)."""
        joints = list(model.names)[1:]
        velocity, effort = model.velocityLimit.copy(), model.effortLimit.copy()
        for key, values, target in (
            ("velocity_limits", self.velocity_limits, velocity),
            ("effort_limits", self.effort_limits, effort),
        ):
            for joint_name, value in self._joint_values(values, joints, key).items():
                if not value > 0:
                    raise InvalidArgumentError(f"{key}.{joint_name} must be > 0, got {value}", key)
                target[model.joints[model.getJointId(joint_name)].idx_v] = value
        model.velocityLimit, model.effortLimit = velocity, effort
        if hasattr(model, "upperVelocityLimit"):  # Pinocchio 4 keeps both sides as well
            model.upperVelocityLimit, model.lowerVelocityLimit = velocity, velocity
            model.upperEffortLimit, model.lowerEffortLimit = effort, -effort
        lower, upper = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
        key = "position_limits"
        if not isinstance(self.position_limits, Mapping):
            raise InvalidArgumentError(f"{key} must be a table of joint name = [lower, upper]", key)
        unknown = [n for n in self.position_limits if n not in joints]
        if unknown:
            raise InvalidArgumentError(f"{key}: {unknown} are not joints of {self.label!r}; "
                                       f"joints: {joints}", key)  # fmt: skip
        for joint_name, bounds in self.position_limits.items():
            where = f"{key}.{joint_name}"
            if not isinstance(bounds, Sequence) or len(bounds) != 2:
                raise InvalidArgumentError(f"{where} must be [lower, upper], got {bounds!r}", key)
            lo, hi = (_number(b, where, key) for b in bounds)
            if not lo < hi:
                raise InvalidArgumentError(f"{where} must have lower < upper, got {bounds}", key)
            joint = model.joints[model.getJointId(joint_name)]
            if joint.nq != 1:
                raise InvalidArgumentError(
                    f"{where}: {joint_name!r} is a continuous joint, which has no position limit",
                    key,
                )
            lower[joint.idx_q], upper[joint.idx_q] = lo, hi
        model.lowerPositionLimit, model.upperPositionLimit = lower, upper

    def _home(self, robot: Robot) -> np.ndarray:
        """The home configuration q from ``home`` (module docstring), within the limits."""
        home = self.home
        if isinstance(home, Mapping):
            positions = robot.joint_positions(robot.neutral()).copy()
            for joint_name, value in self._joint_values(home, robot.joint_names, "home").items():
                positions[robot.joint_names.index(joint_name)] = value
        else:
            values = list(home) if isinstance(home, Sequence) and not isinstance(home, str) else []
            if len(values) != robot.nv:
                raise InvalidArgumentError(
                    f"home must be a table of joint name = position or a list of {robot.nv} "
                    f"positions (joints {robot.joint_names}), got {home!r}",
                    "home",
                )
            positions = np.array([_number(v, "home", "home") for v in values])
        q = robot.configuration(positions)
        if not robot.within_limits(q):
            raise InvalidArgumentError(
                f"home {positions.tolist()} is outside the joint limits of {self.label!r} "
                f"(lower {robot.lower.tolist()}, upper {robot.upper.tolist()})",
                "home",
            )
        return q
