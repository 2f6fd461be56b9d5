"""The 3-D view of a run (``swell view``, ``swell run --view``): the Rerun recording read back.

A small scenario runs through the CLI with ``--view``; its ``view.rrd`` is read with
``rerun.chunk.RrdReader`` and checked against the run's own log: every method's arm, base,
trail and reference are there at every frame, and the arm's frames composed from the recording
(T_world_base * T_base_J) are where Pinocchio's forward kinematics and the loop's logged
end-effector put them. A UR3 run draws its URDF's meshes; a folder without a log is refused.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from swell.cli import app
from swell.control import PID, JointResolver
from swell.errors import InvalidArgumentError, SwellError
from swell.motion import generate
from swell.report import write_run
from swell.report.view import ViewerMissingError, entity_name, frame_ticks, write_view
from swell.report.view_run import load_run_motion
from swell.report.view_scene import arm_shapes, frame_poses, link_capsules
from swell.sim import LoopConfig, run_closed_loop, run_metrics, straight_line
from swell.sim.result import MethodResult, ScenarioResult

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

SMALL = """
name = "small"
robot = "sawyer"
rate = 50.0
duration = 1.0
warmup = 2.0
skip = 0.2

[base]
kind = "preset"
preset = "antarctic_auv"

[reference]
kind = "fixed"
position = [0.6, 0.0, 0.3]
rpy = [3.14159265, 0.0, 0.0]

[forecast]
model = "arma:5,0"
window = 100

[[methods]]
name = "pid"
controller = "pid"

[[methods]]
name = "peec"
controller = "peec"
horizon = 5
"""
RATE = 20.0  # frames per second asked of the view


def read_recording(path) -> dict[str, dict[str, list]]:
    """Every entity of a recording: its timed columns (``time`` in s and each component, one
    list entry per row) under ``"timed"``, and its static components under ``"static"``."""
    entities: dict[str, dict] = {}
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        entry = entities.setdefault(chunk.entity_path, {"timed": {}, "static": {}})
        target = entry["static"] if chunk.is_static else entry["timed"]
        for name in batch.schema.names:
            if name == "rerun.controls.RowId":
                continue
            values = batch.column(name).to_pylist()
            if name == "time":
                values = [v.total_seconds() for v in values]
            target.setdefault(name, []).extend(values)
    return entities


def timed_pose(entity: dict, row: int) -> pin.SE3:
    timed = entity["timed"]
    xyzw = np.array(timed["Transform3D:quaternion"][row], dtype=float).ravel()
    p = np.array(timed["Transform3D:translation"][row], dtype=float).ravel()
    return pin.SE3(pin.Quaternion(xyzw).normalized().toRotationMatrix(), p)


@pytest.fixture(scope="module")
def viewed_run(tmp_path_factory):
    """``swell run small.toml --view`` (no display here: written, not opened), then
    ``swell view --save`` at another rate: (run folder, recording, ``--save`` recording)."""
    folder = tmp_path_factory.mktemp("view")
    scenario = folder / "small.toml"
    scenario.write_text(SMALL)
    out = folder / "run"
    result = CliRunner().invoke(app, ["run", str(scenario), "--out", str(out), "--view"])
    assert result.exit_code == 0, result.output
    assert "view.rrd" in result.output and "rerun " in result.output
    saved = folder / "saved.rrd"
    args = ["view", str(out), "--save", str(saved), "--rate", str(RATE)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return out, out / "view.rrd", saved


def test_the_run_writes_robot_json_and_the_reference(viewed_run, sawyer):
    out, _, _ = viewed_run
    robot = json.loads((out / "robot.json").read_text())
    assert robot["name"] == "sawyer" and robot["joint_names"] == sawyer.joint_names
    series = np.load(out / "timeseries.npz")
    ref = series["pid/reference_position"]
    assert ref.shape == series["pid/ee_position"].shape
    np.testing.assert_allclose(ref, series["pid/ee_position"] + series["pid/position_error"])


def test_every_method_has_its_arm_base_trail_and_reference_at_every_frame(viewed_run, sawyer):
    out, _, saved = viewed_run
    entities = read_recording(saved)
    assert len(RrdReader(saved).blueprints()) == 1  # the layout: a 3-D panel per method
    text = entities["/run"]["static"]["TextDocument:text"][0][0]
    assert "robot sawyer, drawn as capsules" in text and "pid (50 ticks)" in text
    series = np.load(out / "timeseries.npz")
    for method in ("pid", "peec"):
        t = series[f"{method}/t"]
        ticks = frame_ticks(t, RATE)
        assert len(ticks) == int(round((t[-1] - t[0]) * RATE)) + 1  # 1 s at 20 frames/s
        root = f"/world/{method}"
        timed = [f"{root}/base", f"{root}/base/ee", f"{root}/ee_trail"]
        timed += [f"{root}/base/links/{entity_name(n)}" for n in sawyer.model.names]
        for path in timed:
            np.testing.assert_allclose(entities[path]["timed"]["time"], t[ticks], atol=1e-9)
        capsules = [
            path
            for path, e in entities.items()
            if path.startswith(f"{root}/base/links/") and "Capsules3D:lengths" in e["static"]
        ]
        assert len(capsules) == len(link_capsules(sawyer)) >= sawyer.nv  # no meshes: capsules
        trail = entities[f"{root}/ee_trail"]["timed"]["LineStrips3D:strips"]
        last = np.array(trail[-1][0])
        np.testing.assert_allclose(last[-1], series[f"{method}/ee_position"][-1], atol=1e-6)
        assert entities[f"/plots/position_error_mm/{method}"]["timed"]["Scalars:scalars"]
    ref = entities["/world/reference/now"]["timed"]["Points3D:positions"]
    np.testing.assert_allclose(
        np.array(ref).reshape(-1, 3),
        series["pid/reference_position"][frame_ticks(series["pid/t"], RATE)],
        atol=1e-6,
    )


def test_the_arm_frames_in_the_recording_match_forward_kinematics(viewed_run, sawyer):
    out, recording, _ = viewed_run
    entities = read_recording(recording)  # the default rate (30 frames/s)
    series = np.load(out / "timeseries.npz")
    t = series["peec/t"]
    ticks = frame_ticks(t, 30.0)
    root = "/world/peec"
    for row in (0, len(ticks) // 2, len(ticks) - 1):
        k = ticks[row]
        assert entities[f"{root}/base"]["timed"]["time"][row] == pytest.approx(t[k])
        T_world_base = timed_pose(entities[f"{root}/base"], row)
        np.testing.assert_allclose(
            T_world_base.translation, series["peec/base_position"][k], atol=1e-6
        )
        np.testing.assert_allclose(
            T_world_base.rotation, series["peec/base_rotation"][k], atol=1e-6
        )
        q = series["peec/q"][k]
        for name in sawyer.joint_names:
            T_base_joint = timed_pose(entities[f"{root}/base/links/{entity_name(name)}"], row)
            expected = sawyer.fk(q, frame=name)
            np.testing.assert_allclose(T_base_joint.translation, expected.translation, atol=1e-6)
            np.testing.assert_allclose(T_base_joint.rotation, expected.rotation, atol=1e-6)
        # the end-effector the view draws is where the loop logged it, in the world
        T_world_ee = T_world_base * timed_pose(entities[f"{root}/base/ee"], row)
        np.testing.assert_allclose(T_world_ee.translation, series["peec/ee_position"][k], atol=1e-5)


def test_the_capsules_drawn_join_the_arm_s_joints_in_the_world(viewed_run, sawyer):
    """Each capsule as Rerun draws it (from its origin along +z, placed by its static transform
    in its joint's frame) ends at joint origins that forward kinematics puts in the world."""
    out, recording, _ = viewed_run
    entities = read_recording(recording)
    series = np.load(out / "timeseries.npz")
    row = len(entities["/world/pid/base"]["timed"]["time"]) // 2
    k = frame_ticks(series["pid/t"], 30.0)[row]
    T_world_base = pin.SE3(series["pid/base_rotation"][k], series["pid/base_position"][k])
    q = series["pid/q"][k]
    names = list(sawyer.model.names)
    origins = [(T_world_base * sawyer.fk(q, frame=n)).translation for n in names[1:]]
    origins += [T_world_base.translation, (T_world_base * sawyer.fk(q)).translation]
    checked = 0
    for path, entity in entities.items():
        static = entity["static"]
        if not path.startswith("/world/pid/base/links/") or "Capsules3D:lengths" not in static:
            continue
        joint = path.split("/")[5]
        T_joint = timed_pose(entities[f"/world/pid/base/links/{joint}"], row)
        xyzw = np.array(static["Transform3D:quaternion"][0], dtype=float).ravel()
        place = np.array(static["Transform3D:translation"][0], dtype=float).ravel()
        T_shape = pin.SE3(pin.Quaternion(xyzw).normalized().toRotationMatrix(), place)
        length = float(np.ravel(static["Capsules3D:lengths"][0])[0])
        start = np.array(static["Capsules3D:translations"][0], dtype=float).ravel()
        for end in (start, start + [0.0, 0.0, length]):
            point = (T_world_base * T_joint * T_shape).act(end)
            assert min(np.linalg.norm(point - o) for o in origins) < 1e-5, path
        checked += 1
    assert checked == len(link_capsules(sawyer))


def test_link_capsules_join_the_joint_origins(sawyer):
    q = sawyer.random_configuration(np.random.default_rng(1))
    poses = frame_poses(sawyer, q[None])
    origins = [pose for pose in poses.joint_translation[0]] + [poses.ee_translation[0]]
    for shape in link_capsules(sawyer):
        R_joint, p_joint = (
            poses.joint_rotation[0, shape.joint],
            poses.joint_translation[0, shape.joint],
        )
        half = 0.5 * shape.size[1] * shape.rotation[:, 2]
        for end in (shape.translation - half, shape.translation + half):
            point = R_joint @ end + p_joint
            assert min(np.linalg.norm(point - o) for o in origins) < 1e-9


def test_a_ur3_run_draws_its_urdf_meshes(ur3, tmp_path):
    shapes, source = arm_shapes(ur3)
    assert source == "visual geometry of ur3_robot.urdf"
    assert [s.kind for s in shapes] == ["mesh"] * 7
    assert {s.joint for s in shapes} == set(range(ur3.model.njoints))
    for s in shapes:  # in metres (not mm: a link is cm to tens of cm), triangles index vertices
        assert 0.02 < np.abs(s.vertices).max() < ur3.reach
        assert s.triangles.min() >= 0 and s.triangles.max() < len(s.vertices)
    sea = generate("antarctic_auv", duration=3.0, rate=100, seed=3)
    T = ur3.fk(ur3.home)
    line = straight_line(T.translation, T.translation + [0, 0.02, 0], T.rotation, 0.2, 0.3)
    log = run_closed_loop(
        ur3, PID(ur3, JointResolver(ur3, 0.01)), sea, line, LoopConfig(dt=0.01, duration=0.3),
        name="pid",
    )  # fmt: skip
    result = ScenarioResult(
        "ur3", "", ur3, 0.01, {"pid": MethodResult("pid", log, run_metrics(log))}
    )
    write_run(result, tmp_path)
    path = write_view(load_run_motion(tmp_path), tmp_path / "ur3.rrd", rate=10.0)
    meshes = {
        p: e for p, e in read_recording(path).items() if "Mesh3D:vertex_positions" in e["static"]
    }
    assert len(meshes) == 7
    text = read_recording(path)["/run"]["static"]["TextDocument:text"][0][0]
    assert "drawn as visual geometry of ur3_robot.urdf" in text
    wrist = meshes["/world/pid/base/links/wrist_3_joint/wrist_3_link_0_6"]["static"]
    assert len(wrist["Mesh3D:vertex_positions"][0]) == len(shapes[6].vertices)


def test_a_folder_without_a_log_is_refused(tmp_path):
    with pytest.raises(InvalidArgumentError, match="has no timeseries.npz"):
        load_run_motion(tmp_path)
    with pytest.raises(InvalidArgumentError, match="is not a folder"):
        load_run_motion(tmp_path / "missing")
    result = CliRunner().invoke(app, ["view", str(tmp_path), "--save", str(tmp_path / "v.rrd")])
    assert result.exit_code == 2 and "has no timeseries.npz" in result.output
    assert not (tmp_path / "v.rrd").exists()


def test_a_folder_without_robot_json_asks_for_the_robot(viewed_run, tmp_path):
    out, _, _ = viewed_run
    (tmp_path / "timeseries.npz").write_bytes((out / "timeseries.npz").read_bytes())
    with pytest.raises(InvalidArgumentError, match="--robot NAME"):
        load_run_motion(tmp_path)
    args = ["view", str(tmp_path), "--robot", "sawyer", "--method", "pid", "--save"]
    result = CliRunner().invoke(app, [*args, str(tmp_path / "v.rrd")])
    assert result.exit_code == 0, result.output
    assert not any("/world/peec" in p for p in read_recording(tmp_path / "v.rrd"))
    with pytest.raises(InvalidArgumentError, match=r"no method\(s\) \['nope'\]"):
        load_run_motion(tmp_path, robot=None, methods=["nope"])


def test_without_rerun_the_view_names_the_extra(viewed_run, monkeypatch):
    out, _, _ = viewed_run
    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun fails as if absent
    result = CliRunner().invoke(app, ["view", str(out)])
    assert result.exit_code == 2 and "pip install 'swell[view]'" in result.output
    with pytest.raises(ViewerMissingError) as caught:
        write_view(load_run_motion(out), out / "x.rrd")
    assert isinstance(caught.value, SwellError)


def test_frame_ticks_sample_the_run_at_the_rate_and_keep_the_last_tick():
    t = np.arange(101) * 0.01  # 1 s at 100 Hz
    np.testing.assert_array_equal(frame_ticks(t, 10.0), np.arange(0, 101, 10))
    assert frame_ticks(t[:95], 10.0)[-1] == 94  # a run cut short ends on its last tick
    assert frame_ticks(t, 1000.0).tolist() == list(range(101))  # never more than the ticks
    with pytest.raises(SwellError, match="rate"):
        frame_ticks(t, 0.0)
    assert issubclass(InvalidArgumentError, SwellError)


def test_with_a_display_the_view_opens_and_with_save_it_does_not(viewed_run, monkeypatch):
    import swell.report.view as view

    out, _, _ = viewed_run
    opened = []
    monkeypatch.setattr(view, "has_display", lambda: True)
    monkeypatch.setattr(view, "open_viewer", opened.append)
    result = CliRunner().invoke(app, ["view", str(out), "--rate", "5"])
    assert result.exit_code == 0, result.output
    assert opened == [out / "view.rrd"] and "opened it in the Rerun viewer" in result.output
    result = CliRunner().invoke(app, ["view", str(out), "--save", str(out / "s.rrd")])
    assert result.exit_code == 0 and opened == [out / "view.rrd"]  # --save: written only
    assert "open it with: rerun" in result.output


def test_a_bad_rate_or_trail_is_refused(viewed_run, tmp_path):
    out, _, _ = viewed_run
    for option in ("--rate", "--trail"):
        args = ["view", str(out), option, "-1", "--save", str(tmp_path / "x.rrd")]
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 2 and option in result.output
        assert not (tmp_path / "x.rrd").exists()
