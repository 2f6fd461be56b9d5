"""Reading robot files: a URDF or MJCF model, its locked joints, its visual geometry."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from swell.errors import RobotModelError

PARSERS: dict[str, Callable[[str], pin.Model]] = {
    "URDF": pin.buildModelFromUrdf,
    "MJCF": pin.buildModelFromMJCF,
}


def read_model(path: Path, kind: str, build: Callable[[str], pin.Model] | None = None) -> pin.Model:
    """The ``pinocchio.Model`` of robot file ``path`` (``kind``: ``"URDF"`` or ``"MJCF"``);
    ``RobotModelError`` naming the file if it does not parse."""
    build = PARSERS[kind] if build is None else build
    try:
        return build(str(path))
    except (RuntimeError, ValueError) as exc:
        raise RobotModelError(f"could not parse {kind} {path}: {exc}", robot=str(path)) from exc


def lock_joints(model: pin.Model, locked_joints: Mapping[str, float], label: str = "") -> pin.Model:
    """``model`` with the joints of ``locked_joints`` fixed at the given positions (rad or m;
    a continuous joint's angle): ``pinocchio.buildReducedModel``, the other joints at their
    neutral configuration while reducing (their values do not change the reduced model).

    The locked joints' links stay in the model as frames (same names), fixed to their parent
    joint at the locked pose, so a frame beyond a locked joint (a gripper's fingertip) can
    still be the end-effector. ``RobotModelError`` for a name that is not a joint of the model.
    """
    label = label or model.name
    names = list(model.names)[1:]
    unknown = [n for n in locked_joints if n not in names]
    if unknown:
        raise RobotModelError(
            f"locked joints {unknown} are not joints of {label!r}; joints: {names}", robot=label
        )
    reference = pin.neutral(model)
    ids = []
    for joint_name, value in locked_joints.items():
        jid = model.getJointId(joint_name)
        joint = model.joints[jid]
        value = float(value)
        if not np.isfinite(value):
            raise RobotModelError(
                f"locked joint {joint_name!r} of {label!r}: value must be finite, got {value}",
                robot=label,
            )
        if joint.nq == 2 and joint.nv == 1:  # continuous: (cos, sin)
            reference[joint.idx_q : joint.idx_q + 2] = (np.cos(value), np.sin(value))
        elif joint.nq == 1:
            reference[joint.idx_q] = value
        else:
            raise RobotModelError(
                f"locked joint {joint_name!r} of {label!r} is a {joint.shortname()}: only "
                "1-DOF joints can be locked at a number",
                robot=label,
            )
        ids.append(jid)
    return pin.buildReducedModel(model, sorted(ids), reference)


def _package_dirs(path: Path) -> list[str]:
    """Where ``package://NAME/...`` mesh paths of a robot file are looked for: the file's folder
    and every folder above it (example-robot-data's URDFs name their meshes from its share
    folder)."""
    folder = path.resolve().parent
    return [str(folder), *(str(p) for p in folder.parents)]


def visual_loader(path: Path, kind: str) -> Callable[[pin.Model], pin.GeometryModel]:
    """A loader of the visual geometry of robot file ``path`` for a model built from it."""

    def load(model: pin.Model) -> pin.GeometryModel:
        try:
            if kind == "URDF":
                return pin.buildGeomFromUrdf(
                    model, str(path), pin.GeometryType.VISUAL, package_dirs=_package_dirs(path)
                )
            return pin.buildGeomFromMJCF(model, str(path), pin.GeometryType.VISUAL)
        except (RuntimeError, ValueError) as exc:
            raise RobotModelError(
                f"could not read the visual geometry of {kind} {path}: {exc}", robot=str(path)
            ) from exc

    return load
