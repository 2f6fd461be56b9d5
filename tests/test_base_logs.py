"""Any base log (issue 13): recentring a log on its mean pose or a given origin
(``swell.motion.recentre``), ``base.file`` read from the scenario file's folder, the reader's
policies, column mapping and delimiter as ``[base]`` keys, and a ``;``-delimited CSV read from
Python. The tank log of ``../shared/data`` (at (3.4, 3.4) m in its own frame) runs with the
shipped reference."""

from __future__ import annotations

import copy
import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from shared_data import DATA
from swell.errors import MotionDataError, ScenarioError, UnreachableError
from swell.motion import generate, read_pose_csv, write_pose_csv
from swell.motion.recentre import Origin, mean_pose, recentre
from swell.sim.scenario import load_scenario, load_scenario_data, parse_scenario
from swell.sim.setup import build_base
from swell.sim.study import run_scenario

TANK = DATA / "tank_platform_pose.csv"
OFFSET = pin.SE3(Rotation.from_euler("z", 2.9).as_matrix(), np.array([3.4, -2.1, 0.4]))


def _offset(trajectory, T_log_world: pin.SE3):
    """``trajectory`` as a recorder whose frame is ``T_log_world`` away would log it, built
    here with numpy (not with ``recentre``): p_log = R p + t, R_log = R R_world, twists R v."""
    from swell.motion import BaseTrajectory

    R, t = T_log_world.rotation, T_log_world.translation
    quat = (Rotation.from_matrix(R) * Rotation.from_quat(trajectory.quaternion)).as_quat()
    twist = np.column_stack([trajectory.twist_world[:, :3] @ R.T,
                             trajectory.twist_world[:, 3:] @ R.T])  # fmt: skip
    acc = np.column_stack([trajectory.acceleration_world[:, :3] @ R.T,
                           trajectory.acceleration_world[:, 3:] @ R.T])  # fmt: skip
    return BaseTrajectory(trajectory.t, trajectory.position @ R.T + t, quat, twist, acc,
                          dict(trajectory.metadata))  # fmt: skip


@pytest.fixture(scope="module")
def sea():
    return generate("antarctic_auv", duration=8.0, rate=50.0, seed=3)


def test_a_given_origin_undoes_the_offset_exactly(sea):
    log = _offset(sea, OFFSET)
    back = recentre(log, Origin.from_se3(OFFSET))
    np.testing.assert_allclose(back.position, sea.position, atol=1e-9)
    np.testing.assert_allclose(back.rotation, sea.rotation, atol=1e-9)
    np.testing.assert_allclose(back.twist_world, sea.twist_world, atol=1e-9)
    np.testing.assert_allclose(back.acceleration_world, sea.acceleration_world, atol=1e-9)
    assert back.metadata["policies"][-1]["policy"] == "recentred"


def test_the_mean_pose_is_the_mean_position_and_the_chordal_mean_heading(sea):
    log = _offset(sea, OFFSET)
    centred = recentre(log)  # "mean" is the default
    np.testing.assert_allclose(centred.position.mean(axis=0), 0.0, atol=1e-12)
    mean_heading = Rotation.from_quat(centred.quaternion).mean().as_euler("ZYX")[0]
    assert abs(mean_heading) < 1e-9
    # a level recentring keeps roll and pitch (the tilt against gravity is motion) and the motion
    np.testing.assert_allclose(centred.euler[:, :2], sea.euler[:, :2], atol=1e-9)
    np.testing.assert_allclose(centred.position - centred.position[0],
                               (sea.position - sea.position[0]) @ _yaw(sea, centred).T,
                               atol=1e-9)  # fmt: skip
    assert recentre(log, "none") is log


def _yaw(sea, centred) -> np.ndarray:
    """The rotation about z between ``sea`` and its recentred offset copy."""
    angle = centred.euler[0, 2] - sea.euler[0, 2]
    return Rotation.from_euler("z", angle).as_matrix()


def test_the_mean_heading_does_not_care_where_angles_wrap():
    from swell.motion import BaseTrajectory

    t = np.linspace(0.0, 10.0, 501)
    yaw = np.pi + 0.2 * np.sin(2 * np.pi * 0.3 * t)  # about +/-180 deg: wraps every half cycle
    wrapped = np.angle(np.exp(1j * yaw))
    log = BaseTrajectory.from_poses(t, np.zeros((t.size, 3)),
                                    np.column_stack([0 * t, 0 * t, wrapped]),
                                    orientation_format="rpy")  # fmt: skip
    heading = mean_pose(log).rpy[2]
    assert abs(abs(heading) - np.pi) < 1e-3  # 180 deg, where the naive mean of wrapped yaw is ~0
    assert abs(np.mean(wrapped)) < 1.0


def test_a_semicolon_csv_reads_from_python_and_the_error_says_which_delimiter(tmp_path, sea):
    comma = write_pose_csv(sea, tmp_path / "comma.csv")
    semicolon = tmp_path / "semicolon.csv"
    semicolon.write_text(comma.read_text().replace(",", ";"))
    read = read_pose_csv(semicolon, delimiter=";")
    np.testing.assert_allclose(read.position, read_pose_csv(comma).position)
    with pytest.raises(MotionDataError, match="delimiter=';'"):
        read_pose_csv(semicolon)
    with pytest.raises(ValueError, match="delimiter"):
        read_pose_csv(semicolon, delimiter="1")


SMALL = """
name = "offset_log"
robot = "sawyer"
rate = 50.0
duration = 1.0
warmup = 2.0
skip = 0.2

[base]
kind = "file"
file = "logs/offset.csv"
format = "pose-csv"
delimiter = ";"
columns = {{t = "time"}}
{extra}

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


def _offset_scenario(tmp_path, sea, extra: str = "") -> str:
    """A scenario file in ``tmp_path/study`` whose base is the offset sea as a ';' CSV with a
    ``time`` column in ``study/logs``, named relative to the scenario file."""
    folder = tmp_path / "study"
    (folder / "logs").mkdir(parents=True, exist_ok=True)
    text = write_pose_csv(_offset(sea, OFFSET), tmp_path / "offset.csv").read_text()
    (folder / "logs" / "offset.csv").write_text(text.replace(",", ";").replace("t;", "time;", 1))
    path = folder / "scenario.toml"
    path.write_text(SMALL.format(extra=extra))
    return str(path)


def test_a_log_relative_to_the_scenario_file_recentred_by_default_runs(tmp_path, monkeypatch, sea):
    path = _offset_scenario(tmp_path, sea)
    monkeypatch.chdir(tmp_path)  # not the scenario's folder: the path is read from the file's
    scenario = load_scenario(path)
    base = build_base(scenario, 3.0)
    np.testing.assert_allclose(base.position.mean(axis=0), 0.0, atol=2e-3)
    result = run_scenario(scenario)
    for method in ("pid", "peec"):
        error = result.methods[method].metrics["position_error_mm"]["mean"]
        assert math.isfinite(error) and error < 50.0


def test_without_recentring_the_offset_log_leaves_the_task_out_of_reach(tmp_path, sea):
    scenario = load_scenario(_offset_scenario(tmp_path, sea, 'recentre = "none"'))
    with pytest.raises(ScenarioError, match="not reachable") as caught:
        run_scenario(scenario)
    unreachable = caught.value.__cause__
    assert isinstance(unreachable, UnreachableError)
    assert unreachable.residual > 1.0  # m: the task is metres from the arm


def test_a_given_origin_in_the_scenario(tmp_path, sea):
    origin = "origin = {position = [3.4, -2.1, 0.4], rpy = [0.0, 0.0, 2.9]}"
    scenario = load_scenario(_offset_scenario(tmp_path, sea, f'recentre = "origin"\n{origin}'))
    np.testing.assert_allclose(build_base(scenario, 3.0).position[0], sea.position[0], atol=1e-6)


@pytest.mark.parametrize(
    "extra, key, words",
    [
        ('recentre = "origin"', "base.origin", "needs"),
        ("origin = {position = [1.0, 0.0, 0.0]}", "base.origin", "recentre"),
        ('recentre = "origin"\norigin = {position = [1.0, 0.0]}', "base.origin.position", "3"),
        ('recentre = "around"', "base.recentre", "one of"),
        ('invalid = "ignore"', "base.invalid", "one of"),
        ('reader = {time_unit = "ms", topic = "/imu"}', "base.reader.topic", "rosbag"),
        ('reader = {delimiter = ","}', "base.delimiter", "once"),
    ],
)
def test_bad_base_keys_are_named(tmp_path, sea, extra, key, words):
    with pytest.raises(ScenarioError) as caught:
        load_scenario(_offset_scenario(tmp_path, sea, extra))
    assert caught.value.key == key and words in str(caught.value), str(caught.value)


def test_a_policy_the_format_does_not_take_and_a_missing_file_are_named(tmp_path, sea):
    path = _offset_scenario(tmp_path, sea)
    data, source = load_scenario_data(path)
    nmea = copy.deepcopy(data)
    nmea["base"].update(format="nmea", file="logs/offset.csv")
    with pytest.raises(ScenarioError, match="'base.delimiter'.*only tank-pose-csv, pose-csv"):
        parse_scenario(nmea, source)
    unknown = copy.deepcopy(data)
    unknown["base"]["format"] = "excel"
    with pytest.raises(ScenarioError, match="unknown format 'excel'"):
        parse_scenario(unknown, source)
    missing = copy.deepcopy(data)
    missing["base"]["file"] = "logs/none.csv"
    with pytest.raises(ScenarioError, match="scenario file's folder") as caught:
        parse_scenario(missing, source)
    assert caught.value.key == "base.file" and str(tmp_path / "study") in str(caught.value)


@pytest.mark.skipif(not TANK.is_file(), reason=f"the tank log is not at {TANK}")
def test_the_tank_log_runs_with_the_shipped_reference():
    """The tank log sits at (3.4, 3.4) m, heading -163 deg: recentred on its mean pose the
    shipped ch4_unconstrained reference is reached; in the log's own frame it is not."""
    data, source = load_scenario_data("ch4_unconstrained")
    data["base"] = {"kind": "file", "file": str(TANK), "format": "tank-pose-csv"}
    data["methods"] = [m for m in data["methods"] if m["name"] in ("pid", "peec_L10")]
    del data["tuning"]
    scenario = parse_scenario(data, source).shortened(2.0)
    result = run_scenario(scenario)
    for method in ("pid", "peec_L10"):
        error = result.methods[method].metrics["position_error_mm"]["mean"]
        assert math.isfinite(error) and error < 50.0
    data["base"]["recentre"] = "none"
    with pytest.raises(ScenarioError, match="not reachable") as caught:
        run_scenario(parse_scenario(data, source).shortened(2.0))
    assert isinstance(caught.value.__cause__, UnreachableError)
    assert caught.value.__cause__.residual > 3.0  # m (4.94 m before recentring existed)
