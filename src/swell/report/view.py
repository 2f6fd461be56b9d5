"""A 3-D view of a run: the arm on its moving base, the reference and the end-effector trail, for
each method, scrubbable in time. Written from the run's folder (``swell.report.view_run``), not
by the loop, as a Rerun recording (``.rrd``).

Why Rerun. The view must open on a laptop with one command, be saved to a file on a machine
without a screen, and be checkable by a test. Rerun (``pip install 'swell[view]'``, the
``rerun-sdk`` package) does all three: the wheel ships the viewer, ``rerun FILE.rrd`` opens a
recording with a time line to scrub and play, one 3-D panel per method side by side; the
recording is one binary file with every pose at every frame, and ``rerun.chunk.RrdReader``
reads it back as Arrow tables, which is how ``tests/test_report_view.py`` checks the arm's frame
poses against forward kinematics. viser is a live server: its HTML export needs a recording
replayed through its own client build; meshcat's static HTML export works, but its Python
package has had no release since 2021 and its files can only be inspected in a browser.

What the recording holds (entity paths; ``M`` is a method, ``J`` a joint name; time line
``time``, the run's time in s, sampled at ``rate`` frames per second):

    world                              right-handed, z up (the world frame {I})
    world/reference/path               the whole reference path (static)
    world/reference/now                the reference position at each frame
    world/M/base                       T_world_base at each frame (the moving base {B})
    world/M/base/deck                  a thin plate under the arm (static, in {B})
    world/M/base/links/J               T_base_J at each frame (data.oMi of joint J)
    world/M/base/links/J/SHAPE         the solids fixed to joint J (static: meshes of the URDF's
                                       visual geometry, or capsules, ``swell.report.view_scene``)
    world/M/base/ee                    T_base_ee at each frame, drawn as axes
    world/M/ee_trail                   the end-effector's last ``trail`` s, world frame
    world/M/ee_path                    its whole path (static, faint)
    plots/position_error_mm/M          the position error norm (mm) at each frame

Translations and rotations are stored as float32 (Rerun's types): about 1e-7 relative.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from swell._extras import MissingExtraError, require
from swell.errors import InvalidArgumentError
from swell.report.plotting import COLORS
from swell.report.view_run import MethodMotion, RunMotion
from swell.report.view_scene import Shape, arm_shapes, frame_poses, quaternions_xyzw

APPLICATION_ID = "swell"
TIMELINE = "time"
VIEW_FILE = "view.rrd"
DEFAULT_RATE = 30.0  # frames per second of run time
DEFAULT_TRAIL = 3.0  # s of end-effector trail


ViewerMissingError = MissingExtraError  # the name this module has always raised


def require_rerun() -> ModuleType:
    """The ``rerun`` module; ``MissingExtraError`` naming the ``view`` extra if it is absent."""
    return require("rerun", extra="view", feature="the 3-D view")


def entity_name(name: str) -> str:
    """``name`` as one entity-path part: characters other than letters, digits, ``_`` and
    ``-`` become ``_`` (``pid@20ms+noise`` -> ``pid_20ms_noise``)."""
    return re.sub(r"[^A-Za-z0-9_-]", "_", name) or "_"


def frame_ticks(t: np.ndarray, rate: float) -> np.ndarray:
    """Indices of the ticks drawn: the first tick at or after each multiple of 1/``rate`` s,
    and the last tick (so the view ends where the run did)."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    if not (np.isfinite(rate) and rate > 0):
        raise InvalidArgumentError(
            f"--rate: the view's rate must be > 0 frames per second, got {rate}", "rate"
        )
    wanted = np.arange(t[0], t[-1] + 1e-12, 1.0 / rate)
    ticks = np.searchsorted(t, wanted - 1e-9)
    return np.unique(np.append(ticks[ticks < len(t)], len(t) - 1))


def write_view(
    run: RunMotion,
    path: str | Path,
    rate: float = DEFAULT_RATE,
    trail: float = DEFAULT_TRAIL,
) -> Path:
    """Write the recording of ``run`` (module docstring) to ``path``; the path."""
    rr = require_rerun()
    if not (np.isfinite(trail) and trail >= 0):
        raise InvalidArgumentError(f"--trail: must be >= 0 s, got {trail}", "trail")
    frame_ticks(np.zeros(1), rate)  # a bad rate refused before the file is opened
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    shapes, drawn_as = arm_shapes(run.robot)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=f"{run.scenario}:{run.run_dir}")
    rec.save(str(path), default_blueprint=_blueprint(rr, run))
    try:
        rec.log("run", rr.TextDocument(_description(run, drawn_as, rate)), static=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        _log_reference(rr, rec, run, rate)
        for i, motion in enumerate(run.methods.values()):
            _log_method(rr, rec, run, motion, shapes, COLORS[i % len(COLORS)], rate, trail)
        rec.flush()
    except BaseException:  # no half-written recording left behind
        rec.disconnect()
        path.unlink(missing_ok=True)
        raise
    rec.disconnect()
    return path


def _description(run: RunMotion, drawn_as: str, rate: float) -> str:
    """The ``run`` entity's text: what the recording shows and where it came from."""
    methods = ", ".join(f"{name} ({m.n} ticks)" for name, m in run.methods.items())
    return (
        f"scenario {run.scenario} from {run.run_dir}\n"
        f"robot {run.robot.name}, drawn as {drawn_as}\n"
        f"methods: {methods}\n"
        f"{rate:g} frames per second of run time; world frame right-handed, z up"
    )


def _times(rr, t: np.ndarray):
    return [rr.TimeColumn(TIMELINE, duration=np.asarray(t, dtype=float))]


def _log_reference(rr, rec, run: RunMotion, rate: float) -> None:
    longest = max(run.methods.values(), key=lambda m: m.n)
    if longest.reference_position is None or longest.n == 0:
        return
    ref = np.asarray(longest.reference_position, dtype=float)
    rec.log(
        "world/reference/path",
        rr.LineStrips3D([ref], colors=[(30, 30, 30)], radii=[0.002]),
        static=True,
    )
    ticks = frame_ticks(longest.t, rate)
    rec.send_columns(
        "world/reference/now",
        indexes=_times(rr, longest.t[ticks]),
        columns=rr.Points3D.columns(positions=ref[ticks]).partition(np.ones(len(ticks), int)),
    )
    rec.log(
        "world/reference/now",
        rr.Points3D.from_fields(colors=[(0, 0, 0)], radii=[0.008]),
        static=True,
    )


def _log_method(
    rr,
    rec,
    run: RunMotion,
    motion: MethodMotion,
    shapes: list[Shape],
    color: str,
    rate: float,
    trail: float,
) -> None:
    if motion.n == 0:
        return
    robot = run.robot
    root = f"world/{entity_name(motion.name)}"
    ticks = frame_ticks(motion.t, rate)
    times = _times(rr, motion.t[ticks])
    ones = np.ones(len(ticks), dtype=int)
    rgb = tuple(int(color[k : k + 2], 16) for k in (1, 3, 5))
    # the moving base
    rec.send_columns(
        f"{root}/base",
        indexes=times,
        columns=rr.Transform3D.columns(
            translation=motion.base_position[ticks],
            quaternion=quaternions_xyzw(motion.base_rotation[ticks]),
        ),
    )
    rec.log(f"{root}/base", rr.TransformAxes3D(axis_length=0.15 * robot.reach), static=True)
    half = 0.45 * robot.reach
    rec.log(
        f"{root}/base/deck",
        rr.Boxes3D(
            half_sizes=[(half, half, 0.004)],
            centers=[(0.0, 0.0, -0.004)],
            colors=[(*rgb, 60)],
            fill_mode="solid",
        ),
        static=True,
    )
    # the arm's joint frames and their solids
    poses = frame_poses(robot, motion.q[ticks])
    links = f"{root}/base/links"
    for j in range(robot.model.njoints):
        path = f"{links}/{entity_name(robot.model.names[j])}"
        rec.send_columns(
            path,
            indexes=times,
            columns=rr.Transform3D.columns(
                translation=poses.joint_translation[:, j],
                quaternion=quaternions_xyzw(poses.joint_rotation[:, j]),
            ),
        )
    for k, shape in enumerate(shapes):
        joint = entity_name(robot.model.names[shape.joint])
        _log_shape(rr, rec, f"{links}/{joint}/{entity_name(shape.name)}_{k}", shape, rgb)
    rec.send_columns(
        f"{root}/base/ee",
        indexes=times,
        columns=rr.Transform3D.columns(
            translation=poses.ee_translation, quaternion=quaternions_xyzw(poses.ee_rotation)
        ),
    )
    rec.log(f"{root}/base/ee", rr.TransformAxes3D(axis_length=0.08 * robot.reach), static=True)
    # the end-effector's trail and path (world frame)
    ee = motion.ee_position
    rec.log(
        f"{root}/ee_path",
        rr.LineStrips3D([ee], colors=[(*rgb, 90)], radii=[0.001]),
        static=True,
    )
    span = max(1, int(round(trail * rate)))
    strips = [ee[ticks[max(0, i - span) : i + 1]] for i in range(len(ticks))]
    rec.send_columns(
        f"{root}/ee_trail",
        indexes=times,
        columns=rr.LineStrips3D.columns(strips=strips).partition(ones),
    )
    rec.log(
        f"{root}/ee_trail", rr.LineStrips3D.from_fields(colors=[rgb], radii=[0.003]), static=True
    )
    if motion.position_error is not None:
        err_mm = 1000.0 * np.linalg.norm(motion.position_error[ticks], axis=1)
        rec.send_columns(
            f"plots/position_error_mm/{entity_name(motion.name)}",
            indexes=times,
            columns=rr.Scalars.columns(scalars=err_mm),
        )
        rec.log(
            f"plots/position_error_mm/{entity_name(motion.name)}",
            rr.SeriesLines(colors=[rgb], names=[motion.name]),
            static=True,
        )


def _log_shape(rr, rec, path: str, shape: Shape, method_rgb: tuple[int, int, int]) -> None:
    """A solid fixed to its joint: its placement, then its geometry, all static."""
    rec.log(
        path,
        rr.Transform3D(translation=shape.translation, quaternion=quaternions_xyzw(shape.rotation)),
        static=True,
    )
    rgba = tuple(int(round(255 * c)) for c in shape.color)
    if shape.kind == "mesh":
        archetype = rr.Mesh3D(
            vertex_positions=shape.vertices,
            triangle_indices=shape.triangles,
            vertex_normals=vertex_normals(shape.vertices, shape.triangles),
            albedo_factor=rgba,
        )
    elif shape.kind == "box":
        archetype = rr.Boxes3D(half_sizes=[shape.size], colors=[rgba], fill_mode="solid")
    elif shape.kind == "sphere":
        r = float(shape.size[0])
        archetype = rr.Ellipsoids3D(half_sizes=[(r, r, r)], colors=[rgba], fill_mode="solid")
    elif shape.kind == "cylinder":
        radius, length = map(float, shape.size)
        archetype = rr.Cylinders3D(
            lengths=[length], radii=[radius], colors=[rgba], fill_mode="solid"
        )
    else:  # capsule: Rerun's runs from the origin along +z, swell's is centred
        radius, length = map(float, shape.size)
        archetype = rr.Capsules3D(
            lengths=[length],
            radii=[radius],
            translations=[(0.0, 0.0, -0.5 * length)],
            colors=[(*method_rgb, 255)],
            fill_mode="solid",
        )
    rec.log(path, archetype, static=True)


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit normals per vertex: the sum of the area-weighted normals of its triangles."""
    v = np.asarray(vertices, dtype=float)
    tri = np.asarray(triangles, dtype=int)
    face = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    normals = np.zeros_like(v)
    for corner in range(3):
        np.add.at(normals, tri[:, corner], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)


def _blueprint(rr, run: RunMotion):
    """One 3-D panel per method (its arm and the reference), the position errors beside."""
    import rerun.blueprint as rrb

    panels = [
        rrb.Spatial3DView(
            name=name,
            origin="/world",
            contents=["+ /world/reference/**", f"+ /world/{entity_name(name)}/**"],
        )
        for name in run.methods
    ]
    plots = rrb.TimeSeriesView(name="position error (mm)", origin="/plots/position_error_mm")
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Grid(*panels), plots, column_shares=[3, 1]),
        rrb.TimePanel(state="expanded"),
    )


def has_display() -> bool:
    """True where a viewer window can open: macOS and Windows, or an X11/Wayland display."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def viewer_command(path: str | Path) -> list[str]:
    """The command that opens a recording: ``rerun FILE.rrd`` (the viewer of the rerun-sdk
    wheel, run through this Python when ``rerun`` is not on the PATH)."""
    exe = shutil.which("rerun")
    return [exe, str(path)] if exe else [sys.executable, "-m", "rerun", str(path)]


def open_viewer(path: str | Path) -> subprocess.Popen:
    """Start the Rerun viewer on ``path`` in the background (it outlives this process)."""
    require_rerun()
    return subprocess.Popen(viewer_command(path), start_new_session=True)
