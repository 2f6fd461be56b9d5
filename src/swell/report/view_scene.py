"""What the 3-D view draws of an arm: the shapes of its links, each in its parent joint's frame,
and the poses of the joint frames over a run.

Shapes (``arm_shapes``). Where the robot came from a URDF with ``<visual>`` elements, Pinocchio's
visual ``GeometryModel`` (``pin.buildGeomFromUrdf(model, urdf, pin.VISUAL, package_dirs)``) gives
them: each geometry object is a mesh, as coal loaded it (the triangles, the URDF's scale applied,
so any format assimp reads: STL, Collada, OBJ, ...), or a primitive (box, cylinder, sphere,
capsule), placed in its parent joint's frame (``GeometryObject.placement``). Otherwise (swell's
Sawyer and Robolink carry kinematics and dynamics only, no meshes) each link is a capsule from
its joint's origin to the origin of each child joint, and one to the end-effector frame.

Poses (``frame_poses``). For joint configuration q(t), Pinocchio's forward kinematics gives
``T_base_joint_j`` (``data.oMi[j]``, joint 0 being the base itself) and ``T_base_ee``
(``data.oMf[ee]``); the view places them on ``T_world_base(t)`` from the log, so the arm is drawn
at T_world_base(t) * T_base_joint_j(q(t)) (Eq. 1.4: x = f(q), on the moving base).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from swell.robots import Robot

logger = logging.getLogger(__name__)

LINK_RADIUS_FRACTION = 0.035  # capsule radius over the arm's reach
MIN_LINK_RADIUS = 0.01  # m
DEFAULT_RGBA = (0.62, 0.66, 0.72, 1.0)
PACKAGE_DIR_LEVELS = 5  # ancestors of a URDF searched for package:// paths


@dataclass(frozen=True)
class Shape:
    """One solid of the arm, fixed in the frame of joint ``joint`` (0: the base).

    ``translation`` (3,) and ``rotation`` (3, 3) are ``T_joint_shape``. By ``kind``:

    - ``"mesh"``: ``vertices`` (m, 3) in the shape frame (m), ``triangles`` (k, 3) indices;
    - ``"box"``: ``size`` = half extents along x, y, z (m);
    - ``"cylinder"``, ``"capsule"``: ``size`` = (radius, length), centred on the shape frame's
      origin, along its z axis (Pinocchio's and coal's convention);
    - ``"sphere"``: ``size`` = (radius,).
    """

    name: str
    joint: int
    kind: str
    translation: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    color: tuple[float, float, float, float] = DEFAULT_RGBA
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None


def model_file(robot: Robot) -> Path | None:
    """The URDF the robot was loaded from, when there is one: ``robot.source`` if it names an
    existing ``.urdf`` file, or the example-robot-data file a built-in model names in its source
    (``"example-robot-data ur3_robot.urdf + UR3 datasheet"``); None otherwise."""
    source = robot.source.strip()
    if source.lower().endswith(".urdf") and Path(source).is_file():
        return Path(source)
    prefix = "example-robot-data "
    if source.startswith(prefix):
        from swell.robots.loaders import example_robot_data_path

        try:
            return example_robot_data_path(source[len(prefix) :].split()[0])
        except (FileNotFoundError, IndexError):
            return None
    return None


def arm_shapes(robot: Robot) -> tuple[list[Shape], str]:
    """The solids to draw for ``robot`` and where they came from: ``(shapes, "meshes from
    URDF")`` from its visual geometry, else ``(capsules, "capsules between joint frames")``
    (module docstring)."""
    urdf = model_file(robot)
    if urdf is not None:
        shapes = _visual_shapes(robot, urdf)
        if shapes:
            return shapes, f"visual geometry of {urdf.name}"
    return link_capsules(robot), "capsules between joint frames (the model has no meshes)"


def _visual_shapes(robot: Robot, urdf: Path) -> list[Shape]:
    dirs = [str(p) for p in list(urdf.parents)[:PACKAGE_DIR_LEVELS]]
    try:
        geometry = pin.buildGeomFromUrdf(robot.model, str(urdf), pin.VISUAL, package_dirs=dirs)
    except (RuntimeError, ValueError) as exc:  # a mesh file missing or unreadable
        logger.warning("no visual geometry from %s (%s): drawing capsules", urdf, exc)
        return []
    shapes = []
    for obj in geometry.geometryObjects:
        shape = _shape(obj)
        if shape is None:
            logger.warning("visual %r of %s: unsupported geometry, left out", obj.name, urdf)
        else:
            shapes.append(shape)
    return shapes


def _shape(obj: pin.GeometryObject) -> Shape | None:
    geom = obj.geometry
    kind = type(geom).__name__
    common = {
        "name": obj.name,
        "joint": int(obj.parentJoint),
        "translation": np.array(obj.placement.translation),
        "rotation": np.array(obj.placement.rotation),
        "color": tuple(float(c) for c in obj.meshColor),
    }
    if kind.startswith("BVHModel"):
        vertices = np.array(geom.vertices(), dtype=float)
        triangles = np.array(
            [[geom.tri_indices(i)[k] for k in range(3)] for i in range(geom.num_tris)], dtype=int
        )
        return Shape(
            kind="mesh", size=np.zeros(0), vertices=vertices, triangles=triangles, **common
        )
    if kind == "Box":
        return Shape(kind="box", size=np.array(geom.halfSide, dtype=float), **common)
    if kind in ("Cylinder", "Capsule"):
        size = np.array([geom.radius, 2.0 * geom.halfLength])
        return Shape(kind=kind.lower(), size=size, **common)
    if kind == "Sphere":
        return Shape(kind="sphere", size=np.array([geom.radius]), **common)
    return None


def link_capsules(robot: Robot) -> list[Shape]:
    """A capsule per link: in each joint's frame, from its origin to the origin of each child
    joint (``model.jointPlacements``) and, on the end-effector's joint, to the end-effector
    frame (``frames[ee].placement``). Radius ``LINK_RADIUS_FRACTION`` of the reach."""
    model = robot.model
    radius = max(MIN_LINK_RADIUS, LINK_RADIUS_FRACTION * robot.reach)
    segments: list[tuple[int, str, np.ndarray]] = []
    for j in range(1, model.njoints):
        segments.append((int(model.parents[j]), model.names[j], model.jointPlacements[j]))
    ee = model.frames[robot.ee_frame_id]
    segments.append((int(ee.parentJoint), robot.ee_frame, ee.placement))
    shapes = []
    for parent, child, placement in segments:
        end = np.array(placement.translation)
        length = float(np.linalg.norm(end))
        if length < 1e-6:
            continue
        rotation = _z_to(end / length)
        shapes.append(
            Shape(
                name=f"to_{child}",
                joint=parent,
                kind="capsule",
                translation=0.5 * end,
                rotation=rotation,
                size=np.array([radius, length]),
            )
        )
    return shapes


def _z_to(direction: np.ndarray) -> np.ndarray:
    """A rotation taking the z axis onto the unit vector ``direction``."""
    q = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), direction)
    return q.toRotationMatrix()


@dataclass(frozen=True)
class FramePoses:
    """Poses of the arm's frames in the base frame at each of n ticks.

    ``joint_translation`` (n, njoints, 3) and ``joint_rotation`` (n, njoints, 3, 3):
    ``T_base_joint_j`` (j = 0 is the base: identity); ``ee_translation`` (n, 3) and
    ``ee_rotation`` (n, 3, 3): ``T_base_ee``.
    """

    joint_translation: np.ndarray
    joint_rotation: np.ndarray
    ee_translation: np.ndarray
    ee_rotation: np.ndarray


def frame_poses(robot: Robot, q: np.ndarray) -> FramePoses:
    """``FramePoses`` of ``robot`` at each row of ``q``, by Pinocchio's forward kinematics
    (Eq. 1.4): configurations (n, nq), or joint positions as the run log holds them (n, nv; a
    continuous joint as its angle)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if robot.nq != robot.nv and q.shape[1] == robot.nv:
        q = np.array([robot.configuration(row) for row in q])
    model, data = robot.model, robot.model.createData()
    n, nj = q.shape[0], model.njoints
    jt, jr = np.empty((n, nj, 3)), np.empty((n, nj, 3, 3))
    et, er = np.empty((n, 3)), np.empty((n, 3, 3))
    for k in range(n):
        pin.framesForwardKinematics(model, data, q[k])
        for j in range(nj):
            jt[k, j] = data.oMi[j].translation
            jr[k, j] = data.oMi[j].rotation
        et[k] = data.oMf[robot.ee_frame_id].translation
        er[k] = data.oMf[robot.ee_frame_id].rotation
    return FramePoses(jt, jr, et, er)


def quaternions_xyzw(rotations: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of rotation matrices (..., 3, 3)."""
    flat = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    out = np.array([pin.Quaternion(r).normalized().coeffs() for r in flat])
    return out.reshape(*np.shape(rotations)[:-2], 4)
