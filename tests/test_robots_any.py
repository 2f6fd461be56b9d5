"""Any robot: URDF/MJCF files with locked joints and continuous joints (nq != nv), from Python
and from a scenario's [robot] table."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from swell.errors import RobotModelError, ScenarioError
from swell.robots import (
    STANDARD_GRAVITY,
    forward_dynamics,
    from_mjcf,
    from_urdf,
    gravity_torque,
    load,
    solve_ik,
)
from swell.robots.loaders import example_robot_data_path
from swell.sim.kinematic_plant import KinematicPlant
from swell.sim.scenario import load_scenario
from swell.sim.study import run_scenario
from swell.sim.torque_plant import BaseSamples, TorquePlant

PANDA = example_robot_data_path("panda_description/urdf/panda.urdf")
JACO = example_robot_data_path("kinova_description/robots/kinova.urdf")
FINGERS = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.03}
PANDA_HOME = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
JACO_HOME = [4.80, 2.92, 1.00, 4.19, 1.44, 1.31]  # Kinova's home pose, rad
JACO_EE = "j2s6s200_end_effector"

MJCF = """<mujoco model="two_link">
  <compiler angle="radian"/>
  <worldbody>
    <body name="link1" pos="0 0 0.1">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
      <body name="link2" pos="0.3 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" range="-2 2" limited="true"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"/>
        <body name="tool" pos="0.3 0 0">
          <joint name="grip" type="slide" axis="1 0 0" range="0 0.05" limited="true"/>
          <geom type="sphere" size="0.02" mass="0.1"/>
          <site name="tip" pos="0.05 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


@pytest.fixture(scope="module")
def jaco():
    return from_urdf(JACO, JACO_EE)


def wrap(angle):
    return np.arctan2(np.sin(angle), np.cos(angle))


# ---------------------------------------------------------------------- locked joints
def test_locked_fingers_leave_the_seven_arm_joints_with_the_same_kinematics():
    full = from_urdf(PANDA, "panda_hand_tcp")
    arm = from_urdf(PANDA, "panda_hand_tcp", locked_joints=FINGERS)
    assert (full.nv, arm.nv, arm.nq) == (9, 7, 7)
    assert arm.joint_names == [f"panda_joint{i}" for i in range(1, 8)]
    assert "locked" in arm.source
    q = np.array(PANDA_HOME)
    q_full = np.concatenate((q, [FINGERS["panda_finger_joint1"], FINGERS["panda_finger_joint2"]]))
    for frame in ("panda_hand_tcp", "panda_leftfinger", "panda_rightfinger"):
        assert arm.fk(q, frame).isApprox(full.fk(q_full, frame), 1e-12)
    np.testing.assert_allclose(arm.jacobian(q), full.jacobian(q_full)[:, :7], atol=1e-12)
    np.testing.assert_array_equal(arm.velocity_limit, full.velocity_limit[:7])


def test_the_visual_model_follows_the_locked_model_and_names_its_meshes():
    arm = from_urdf(PANDA, "panda_hand_tcp", locked_joints=FINGERS)
    visual = arm.visual_model
    assert visual is arm.visual_model  # built once
    assert visual.ngeoms == 11
    assert all(Path(g.meshPath).is_file() for g in visual.geometryObjects)
    assert max(g.parentJoint for g in visual.geometryObjects) == arm.model.njoints - 1


def test_built_in_robots_from_files_keep_their_visual_meshes():
    ur3 = load("ur3")
    assert ur3.visual_model.ngeoms == 7 and ur3.copy().visual_model.ngeoms == 7
    assert load("robolink_blasting").visual_model is None  # built in code


def test_an_unknown_locked_joint_is_named():
    with pytest.raises(RobotModelError, match="panda_finger_joint9"):
        from_urdf(PANDA, "panda_hand_tcp", locked_joints={"panda_finger_joint9": 0.0})


# ---------------------------------------------------------------------- continuous joints
def test_continuous_joints_are_unbounded_and_stored_on_the_circle(jaco):
    assert (jaco.nq, jaco.nv) == (9, 6)
    np.testing.assert_array_equal(jaco.continuous, [True, False, False, True, False, True])
    assert np.all(np.isinf(jaco.lower[jaco.continuous]))
    assert np.all(np.isfinite(jaco.lower[~jaco.continuous]))
    positions = np.array([3.0, 2.9, 1.0, -3.0, 1.4, 0.5])
    q = jaco.configuration(positions)
    assert q.shape == (9,)
    np.testing.assert_allclose(jaco.joint_positions(q), positions, atol=1e-15)
    assert jaco.within_limits(q) and jaco.within_limits(jaco.neutral())
    with pytest.raises(ValueError, match="shape"):
        jaco.fk(positions)  # joint positions are not a configuration


def test_integrate_and_difference_are_pinocchios(jaco):
    rng = np.random.default_rng(3)
    for _ in range(5):
        q0 = jaco.random_configuration(rng)
        v = rng.normal(size=6) * 2.0
        q1 = jaco.integrate(q0, v, 0.7)
        np.testing.assert_allclose(q1, pin.integrate(jaco.model, q0, 0.7 * v), atol=1e-15)
        step = 0.7 * v
        step[jaco.continuous] = wrap(step[jaco.continuous])  # the shorter way round
        np.testing.assert_allclose(jaco.difference(q0, q1), step, atol=1e-12)
        np.testing.assert_allclose(
            jaco.difference(q0, q1), pin.difference(jaco.model, q0, q1), atol=1e-15
        )
        expected = jaco.joint_positions(q0) + 0.7 * v
        expected[jaco.continuous] = wrap(expected[jaco.continuous])
        np.testing.assert_allclose(jaco.joint_positions(q1), expected, atol=1e-12)


def test_the_kinematic_plant_turns_a_continuous_joint_past_pi_and_stops_a_bounded_one(jaco):
    start = np.array([3.0, 1.0, 1.0, 0.0, 1.4, 0.0])
    plant = KinematicPlant(jaco, 0.01, jaco.configuration(start))
    speed = np.array([0.5, -0.5, 0.0, 0.0, 0.0, 0.0])
    for _ in range(100):  # 1 s: joint 1 turns 0.5 rad past pi, joint 2 runs into 0.82 rad
        plant.step(speed)
    positions = jaco.joint_positions(plant.q)
    assert positions[0] == pytest.approx(wrap(3.5), abs=1e-12)
    assert positions[1] == pytest.approx(jaco.lower[1])
    assert plant.limit_hits > 0 and plant.dq[1] == 0.0
    pairs = plant.q[jaco.coordinates.index[jaco.continuous, None] + [0, 1]]
    np.testing.assert_allclose(np.hypot(pairs[:, 0], pairs[:, 1]), 1.0, atol=1e-14)


def test_the_torque_plant_integrates_continuous_joints_like_an_ode_solver_on_angles(jaco):
    """RK4 with pinocchio.integrate against scipy's solve_ivp on the joint angles."""
    dt, ticks = 0.01, 20
    start = np.array(JACO_HOME) + 0.2
    dq0 = np.array([1.0, -0.1, 0.1, 1.5, 0.0, 2.0])  # continuous joints fast, others slow
    hold = gravity_torque(jaco, jaco.configuration(start), STANDARD_GRAVITY)
    tau = hold + np.array([2.0, 1.0, 0.5, 0.5, 0.2, 0.2])
    plant = TorquePlant(jaco, dt, jaco.configuration(start), dq0, substeps=4)
    for _ in range(ticks):
        plant.step(tau, BaseSamples.still(plant.samples_per_tick))

    def rhs(_, x):
        return np.concatenate(
            (x[6:], forward_dynamics(jaco, jaco.configuration(x[:6]), x[6:], tau))
        )

    exact = solve_ivp(rhs, (0, dt * ticks), np.concatenate((start, dq0)), rtol=1e-10, atol=1e-10)
    angles = exact.y[:6, -1]
    angles[jaco.continuous] = wrap(angles[jaco.continuous])
    assert plant.limit_hits == 0
    np.testing.assert_allclose(jaco.joint_positions(plant.q), angles, atol=1e-7)
    np.testing.assert_allclose(plant.dq, exact.y[6:, -1], atol=1e-6)


def test_inverse_kinematics_reaches_a_pose_with_continuous_joints(jaco):
    target = jaco.fk(jaco.configuration(np.array(JACO_HOME) + [0.3, -0.2, 0.1, 0.5, -0.2, 0.4]))
    q = solve_ik(jaco, target)
    assert q.shape == (9,)
    assert jaco.fk(q).isApprox(target, 1e-4)
    assert jaco.within_limits(q)


# ---------------------------------------------------------------------- MJCF
def test_an_mjcf_arm_with_a_locked_slide_and_an_unbounded_hinge(tmp_path):
    path = tmp_path / "arm.xml"
    path.write_text(MJCF)
    robot = from_mjcf(path, "tip", locked_joints={"grip": 0.05})
    assert robot.joint_names == ["j1", "j2"]
    assert np.isinf(robot.lower[0]) and robot.upper[1] == 2.0
    np.testing.assert_allclose(robot.fk(np.zeros(2)).translation, [0.7, 0.0, 0.1], atol=1e-12)
    assert robot.visual_model.ngeoms == 3


# ---------------------------------------------------------------------- scenarios
SCENARIO = """name = "{name}"
rate = 100.0
duration = 3.0
warmup = 1.2
skip = 1.0

[robot]
{robot}

[base]
kind = "preset"
preset = "antarctic_auv"
seed = 1

[reference]
kind = "line"
start = {start}
end = {end}
t_start = 1.0
duration = 2.0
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
{extra}"""

PANDA_TABLE = f"""urdf = "robots/panda.urdf"
ee_frame = "panda_hand_tcp"
locked_joints = {{ panda_finger_joint1 = 0.02, panda_finger_joint2 = 0.02 }}
home = {PANDA_HOME}"""

JACO_TABLE = f"""urdf = "robots/kinova.urdf"
ee_frame = "{JACO_EE}"
home = {JACO_HOME}"""


def write_scenario(tmp_path, name, robot, start, end, extra="") -> Path:
    (tmp_path / "robots").mkdir(exist_ok=True)
    shutil.copy(PANDA, tmp_path / "robots" / "panda.urdf")
    shutil.copy(JACO, tmp_path / "robots" / "kinova.urdf")
    path = tmp_path / f"{name}.toml"
    text = SCENARIO.format(name=name, robot=robot, start=start, end=end, extra=extra)
    path.write_text(text)
    return path


def peec_error(path: Path) -> tuple[dict, dict]:
    result = run_scenario(load_scenario(path))
    for method in result.methods.values():
        assert not method.metrics["diverged"]
        assert method.metrics["joint_speed_violations"] == 0 or method.log.effort_limit is not None
        assert np.isfinite(method.log.q[: method.log.n]).all()
    return {n: m.metrics["position_error_mm"] for n, m in result.methods.items()}, result.methods


def test_panda_with_locked_fingers_runs_peec_from_a_scenario_table(tmp_path, monkeypatch):
    monkeypatch.chdir(Path(__file__).parent)  # the urdf is found relative to the file
    path = write_scenario(tmp_path, "panda", PANDA_TABLE, [0.45, -0.15, 0.4], [0.45, 0.15, 0.4])
    errors, methods = peec_error(path)
    assert methods["peec"].log.q.shape[1] == 7
    assert errors["peec"]["mean"] < 1.0 and errors["peec"]["max"] < 5.0
    assert errors["peec"]["mean"] < 0.2 * errors["pid"]["mean"]


def test_jaco_with_continuous_joints_runs_peec_and_wln_from_a_scenario_table(tmp_path):
    wln = '\n[[methods]]\nname = "wln"\ncontroller = "wln"\n'
    path = write_scenario(tmp_path, "jaco", JACO_TABLE, [0.1, -0.4, 0.35], [-0.1, -0.4, 0.35], wln)
    errors, methods = peec_error(path)
    log = methods["peec"].log
    assert log.q.shape[1] == 6  # joint positions: angles for the continuous joints
    assert np.all(np.abs(log.q[: log.n, [0, 3, 5]]) <= np.pi)
    assert errors["peec"]["mean"] < 3.0 and errors["peec"]["max"] < 20.0
    assert errors["peec"]["mean"] < 0.2 * errors["pid"]["mean"]
    assert errors["wln"]["mean"] < 2.0  # torque level: the plant integrates on the circle too


def test_limit_overrides_and_home_from_the_table(tmp_path):
    table = JACO_TABLE + "\nvelocity_limits = { j2s6s200_joint_1 = 0.3 }\n"
    table += "position_limits = { j2s6s200_joint_2 = [1.0, 5.0] }\neffort_limits = "
    table += "{ j2s6s200_joint_6 = 5.0 }"
    robot = load_robot(write_scenario(tmp_path, "jaco", table, [0.1, -0.4, 0.35], [0, -0.4, 0.35]))
    assert robot.velocity_limit[0] == 0.3 and robot.effort_limit[5] == 5.0
    assert (robot.lower[1], robot.upper[1]) == (1.0, 5.0)
    home = np.array(JACO_HOME)
    home[robot.continuous] = wrap(home[robot.continuous])
    np.testing.assert_allclose(robot.joint_positions(robot.home), home, atol=1e-12)


def load_robot(path: Path):
    return load(load_scenario(path).robot)


@pytest.mark.parametrize(
    ("table", "key", "words"),
    [
        ('urdf = "robots/nothing.urdf"\nee_frame = "x"', "robot.urdf", "not found"),
        ('urdf = "robots/kinova.urdf"\nee_frame = "hand"', "robot.ee_frame", "no frame 'hand'"),
        (JACO_TABLE + "\nlocked_joints = { finger_9 = 0.0 }", "robot.locked_joints", "finger_9"),
        (JACO_TABLE + "\nlocked_joints = { j2s6s200_joint_1 = 'x' }", "robot.locked_joints",
         "finite number"),
        ('urdf = "robots/kinova.urdf"\nee_frame = 3', "robot.ee_frame", "must be str"),
        (JACO_TABLE + "\nlocked_joints = 'all'", "robot.locked_joints", "must be table"),
        (JACO_TABLE + "\nlock = {}", "robot.lock", "unknown key(s) ['lock'] in [robot]"),
        (JACO_TABLE + '\nmjcf = "arm.xml"', "robot.urdf", "one robot file"),
        (JACO_TABLE + "\nposition_limits = { j2s6s200_joint_1 = [-1.0, 1.0] }",
         "robot.position_limits", "continuous joint"),
        (JACO_TABLE.replace("4.8, 2.92", "4.8, 0.1"), "robot.home", "outside the joint limits"),
        (JACO_TABLE + "\nvelocity_limits = { j2s6s200_joint_1 = -1.0 }", "robot.velocity_limits",
         "> 0"),
    ],
)  # fmt: skip
def test_a_bad_robot_table_names_the_key_and_the_scenario_file(tmp_path, table, key, words):
    path = write_scenario(tmp_path, "bad", table, [0.1, -0.4, 0.35], [0, -0.4, 0.35])
    with pytest.raises(ScenarioError) as err:
        load_scenario(path)
    assert err.value.key == key
    assert words in str(err.value) and str(path) in str(err.value)


def test_a_robot_name_is_still_a_built_in_one(tmp_path):
    path = write_scenario(tmp_path, "named", JACO_TABLE, [0.1, -0.4, 0.35], [0, -0.4, 0.35])
    text = path.read_text().replace("[robot]\n" + JACO_TABLE, "")
    path.write_text('robot = "sawyr"\n' + text)
    with pytest.raises(ScenarioError, match="unknown robot 'sawyr'"):
        load_scenario(path)
    path.write_text('robot = "sawyer"\n' + text)
    assert load_scenario(path).robot == "sawyer"


def test_an_mjcf_table_with_speed_limits_for_its_unlimited_joints(tmp_path):
    (tmp_path / "arm.xml").write_text(MJCF)
    table = 'mjcf = "arm.xml"\nee_frame = "tip"\nlocked_joints = { grip = 0.0 }\n'
    table += "velocity_limits = { j1 = 1.5, j2 = 2.5 }\nhome = { j2 = 0.5 }"
    robot = load_robot(write_scenario(tmp_path, "mjcf", table, [0.5, 0, 0.2], [0.6, 0, 0.2]))
    assert robot.joint_names == ["j1", "j2"]
    np.testing.assert_array_equal(robot.velocity_limit, [1.5, 2.5])
    np.testing.assert_array_equal(robot.joint_positions(robot.home), [0.0, 0.5])


def test_the_runtime_runs_an_arm_with_continuous_joints_as_the_offline_loop(tmp_path):
    """``swell serve --sim`` on the Jaco: joint states carry joint positions (angles, as ROS
    sends them), the controller gets the configuration back; on a fake clock the runtime is
    the offline loop tick for tick."""
    from swell.runtime import FakeClock
    from swell.runtime.scenario_method import choose_method
    from swell.runtime.sim import build_sim
    from swell.sim.study import ScenarioRunner

    path = write_scenario(tmp_path, "jaco", JACO_TABLE, [0.1, -0.4, 0.35], [-0.1, -0.4, 0.35])
    scenario = load_scenario(path).with_duration(1.0)
    offline = ScenarioRunner(scenario).run(choose_method(scenario, "peec")).log
    rig = build_sim(scenario, FakeClock(), method="peec", seconds=1.0)
    summary = rig.runtime().run(1.0)
    assert summary.stats["ticks"] == 100 and summary.safety["stopped"] is None
    np.testing.assert_allclose(
        rig.world.errors[:100], offline.position_error_norm[:100], rtol=0, atol=1e-12
    )


def test_peec_on_continuous_joints_takes_the_general_path(jaco):
    """PEEC's compiled fast path compares q with the limits entry by entry; with continuous
    joints q holds cos and sin, so those ticks must go to the general path."""
    from swell.control import PEEC, JointResolver

    assert not PEEC(jaco, JointResolver(jaco, 0.01), 5)._fast.enabled
