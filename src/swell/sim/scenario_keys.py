"""Every table and key of a scenario file (the declarations ``swell.sim.schema`` reads).

``TABLES`` is the whole schema in document order; ``docs/scenario-keys.md`` is generated from it.
A method table's keys per controller come from the controller registry
(``swell.sim.controllers.REGISTRY``).
"""

from __future__ import annotations

from swell.errors import ScenarioError
from swell.sim.controllers import REGISTRY
from swell.sim.faults import FAULT_KINDS, FAULT_STREAMS
from swell.sim.scenario_base import BASE
from swell.sim.scenario_robot import ROBOT, builtin_robot
from swell.sim.schema import REQUIRED, Key, TableSchema

REFERENCE_KINDS = ("line", "shuttle", "waypoints", "fixed")
WRENCH_FRAMES = ("world", "base", "local")
SENSOR_NOISES = (
    "position_noise",
    "angle_noise",
    "linear_velocity_noise",
    "angular_velocity_noise",
    "linear_acceleration_noise",
    "angular_acceleration_noise",
)
_NOISE_DOCS = {
    "position_noise": "m RMS per axis",
    "angle_noise": "rad RMS per axis",
    "linear_velocity_noise": "m/s RMS per axis",
    "angular_velocity_noise": "rad/s RMS per axis",
    "linear_acceleration_noise": "m/s^2 RMS per axis (what torque-level methods use)",
    "angular_acceleration_noise": "rad/s^2 RMS per axis",
}


def _probability(value: float, where: str) -> None:
    if not value < 1.0:
        raise ScenarioError(f"{where!r} must be a probability below 1, got {value!r}", where)


def _nonneg(name: str, default: float, doc: str) -> Key:
    return Key(name, "float", default, doc, minimum=0.0)


TOP = TableSchema(
    "",
    (
        Key("name", "str", doc="the scenario's name (output folder runs/NAME)"),
        Key("description", "str", "", "one line for `swell scenarios` and the report"),
        Key("robot", "str or table", doc="a built-in robot (see `swell robots`), or a [robot] "
            "table: your own URDF or MJCF file", check=builtin_robot),
        Key("rate", "float", doc="control rate (Hz); also the sensor and forecast rate",
            minimum=0.0, strict=True),
        Key("duration", "float", doc="controlled time (s)", minimum=0.0, strict=True),
        _nonneg("warmup", 2.0, "time before control for an online forecaster to fill its "
                "window (s)"),
        _nonneg("skip", 1.0, "start-up transient left out of the metrics (s); shorter than "
            "`duration`"),
        Key("baseline", "str", None, "the method improvements are reported against (default: "
            "the first method)"),
        Key("methods", "list", doc="the methods to compare: an array of [[methods]] tables"),
    ),
    tables=("base", "reference", "forecast", "sensor", "plant", "pd", "limits", "pid",
            "tuning", "sweep", "wrench", "initial", "mismatch"),
)  # fmt: skip


_START = Key("start", "vector", doc="first end of the line, world frame (m)", length=3)
_END = Key("end", "vector", doc="second end of the line, world frame (m)", length=3)
_T_START = _nonneg("t_start", 0.0, "when the motion starts, after control starts (s)")
REFERENCE = TableSchema(
    "reference",
    (
        Key("kind", "str", doc="the end-effector task, in the world frame",
            choices=REFERENCE_KINDS),
        Key("rpy", "vector", [0.0, 0.0, 0.0], "orientation of the desired frame (roll, pitch, "
            "yaw; rad)", length=3),
    ),
    "The end-effector reference (minimum-jerk segments at a fixed orientation).",
    selector="kind",
    by_kind={
        "line": (_START, _END, _T_START,
                 Key("duration", "float", doc="time to travel the line (s)", minimum=0.0,
                     strict=True)),
        "shuttle": (
            _START, _END, _T_START,
            Key("leg", "float", doc="time per pass along the line (s)", minimum=0.0,
                strict=True),
            _nonneg("pause", 0.0, "time held at each end (s)"),
            Key("legs", "int", doc="passes along the line", minimum=1),
        ),
        "waypoints": (
            Key("points", "list", doc="[x, y, z] points, world frame (m)"),
            Key("times", "list", doc="one strictly increasing time per point (s)"),
        ),
        "fixed": (Key("position", "vector", doc="the held position (m)", length=3),),
    },
)  # fmt: skip

FORECAST = TableSchema(
    "forecast",
    (
        Key("model", "str", "arma:5,0", "a swell.forecast model spec, or \"perfect\" (the true "
            "future motion)"),
        Key("window", "int", 100, "moving window (samples): at least what the model needs "
            "(ARMA(p, 0): 2p + 1), checked at load"),
        Key("kalman", "bool", True, "Kalman correction of state and forecasts (Eq. 3.12), "
            "ARMA only"),
    ),
    "The base forecaster of the predictive methods.",
)  # fmt: skip

SENSOR_KINDS = ("pose", "imu_fixes")
SENSINGS = ("estimated", "raw")
SENSOR = TableSchema(
    "sensor",
    (
        Key("kind", "str", "pose", "how the base is sensed: its pose and twist with white noise "
            "at the control rate (pose), or an IMU and pose fixes at their own rates "
            "(imu_fixes: [sensor.imu], [sensor.fixes]), fused by the base state estimator unless "
            "a method asks for `sensing = \"raw\"`", choices=SENSOR_KINDS),
        _nonneg("latency", 0.0, "base measurement latency (s, rounded to whole control steps); "
                "imu_fixes: the latency of the whole sensing chain, added to each sensor's own"),
    ),
    "How the base is measured: pose, twist and acceleration, late and noisy (both levels).",
    selector="kind",
    by_kind={
        "pose": (
            *(_nonneg(name, 0.0, _NOISE_DOCS[name]) for name in SENSOR_NOISES),
            Key("seed", "int", 0, "seed of the measurement noise"),
        ),
        "imu_fixes": (),
    },
    tables=("imu", "fixes", "faults"),
)  # fmt: skip

IMU_PRESETS = ("mems", "tactical", "ideal")
_IMU_FIGURES = (
    ("gyro_noise_density", "gyro white noise (rad/s/sqrt(Hz))"),
    ("accel_noise_density", "accelerometer white noise (m/s^2/sqrt(Hz))"),
    ("gyro_bias_instability", "gyro bias instability, Gauss-Markov std (rad/s)"),
    ("accel_bias_instability", "accelerometer bias instability (m/s^2)"),
    ("gyro_bias_correlation_time", "gyro bias correlation time (s)"),
    ("accel_bias_correlation_time", "accelerometer bias correlation time (s)"),
    ("gyro_bias_random_walk", "gyro bias random walk (rad/s/sqrt(s))"),
    ("accel_bias_random_walk", "accelerometer bias random walk (m/s^2/sqrt(s))"),
)
SENSOR_IMU = TableSchema(
    "sensor.imu",
    (
        Key("preset", "str", "mems", "noise and bias figures of a named part "
            "(swell.motion.imu.ImuNoise: mems, tactical; ideal: none)", choices=IMU_PRESETS),
        Key("rate", "float", 200.0, "sampling rate (Hz)", minimum=0.0, strict=True),
        _nonneg("latency", 0.0, "its own transport latency (s)"),
        Key("seed", "int", 0, "seed of its noise and bias"),
        *(
            Key(name, "float", None, f"override of the preset's {doc}", minimum=0.0)
            for name, doc in _IMU_FIGURES
        ),
        Key("gyro_bias", "vector", None, "override of the preset's turn-on gyro bias (rad/s, "
            "base frame)", length=3),
        Key("accel_bias", "vector", None, "override of the preset's turn-on accelerometer bias "
            "(m/s^2, base frame)", length=3),
    ),
    "The base IMU (gyro and accelerometer at the base origin, axes along the base frame); any "
    "figure given overrides the preset's (swell.motion.imu.ImuNoise).",
)  # fmt: skip

SENSOR_FIXES = TableSchema(
    "sensor.fixes",
    (
        Key("rate", "float", 20.0, "fix rate (Hz)", minimum=0.0, strict=True),
        _nonneg("latency", 0.0, "from the moment a pose is true to its fix's arrival (s)"),
        _nonneg("position_noise", 0.001, "m RMS per axis"),
        _nonneg("angle_noise", 0.001745, "rad RMS per axis (a small rotation in the base frame)"),
        Key("dropout", "float", 0.0, "probability that a fix is lost (< 1)", minimum=0.0,
            check=_probability),
        Key("seed", "int", 0, "seed of the fix noise and dropouts"),
    ),
    "Pose fixes (motion capture, RTK-GNSS, vision): position and attitude at a lower rate.",
)  # fmt: skip

SENSOR_FAULT = TableSchema(
    "sensor.faults[]",
    (
        Key("kind", "str", doc="dropout, outlier, frozen or clock_jump (swell.sim.faults)",
            choices=FAULT_KINDS),
        Key("stream", "str", doc="the stream it hits: imu or fixes (sensor.kind = "
            "\"imu_fixes\"), pose (sensor.kind = \"pose\")", choices=FAULT_STREAMS),
        _nonneg("start", REQUIRED, "when it starts (s from the start of control)"),
        _nonneg("duration", 0.0, "how long it lasts (s; 0: one sample, or a clock jump that "
                "stays)"),
        Key("magnitude", "float", 0.0, "outlier size (m; m/s^2 on the IMU) or clock offset (s)"),
        Key("seed", "int", 0, "seed of an outlier's direction"),
    ),
    "One scripted sensor fault; `[[sensor.faults]]` lists them in order.",
)  # fmt: skip

PLANT = TableSchema(
    "plant",
    (
        Key("lag", "float", 0.0, "kinematic plant: first-order time constant of the joint "
            "velocity loop (s)", minimum=0.0, level="kinematic"),
        Key("delay_steps", "int", 0, "kinematic plant: command delay (control steps)",
            minimum=0, level="kinematic"),
        Key("substeps", "int", 3, "torque plant: RK4 substeps per control tick (3 keep the "
            "integration error under 1e-7 rad over 10 s: scripts/torque_plant_accuracy.py)",
            minimum=1, level="torque"),
        Key("torque_delay_steps", "int", 0, "torque plant: ticks between a torque command and "
            "the actuators", minimum=0, level="torque"),
        Key("torque_lag", "float", 0.0, "torque plant: time constant of the first-order torque "
            "loop (s)", minimum=0.0, level="torque"),
        Key("torque_noise", "float", 0.0, "torque plant: RMS torque noise per joint (N m)",
            minimum=0.0, level="torque"),
        Key("seed", "int", 0, "torque plant: seed of the torque noise", level="torque"),
        Key("end_stops", "bool", True, "torque plant: stop joints at their position limits "
            "(false: let them pass, as the thesis's simulations did, and count the ticks "
            "beyond; such a run is marked invalid)", level="torque"),
    ),
    "The simulated arm.",
    tables=("model",),
)  # fmt: skip

_PLANT_MODEL_KEYS = (
    _nonneg(
        "payload_mass_scale",
        1.0,
        "the carried payload's mass over the one the controller is told ([wrench] payload_mass)",
    ),
    Key(
        "payload_com_offset",
        "vector",
        [0.0, 0.0, 0.0],
        "the payload's centre of mass from the "
        "end-effector origin, in its axes (m); the controller assumes 0",
        length=3,
    ),
    _nonneg("payload_radius", 0.0, "radius of the payload sphere (m; 0: a point mass)"),
    Key(
        "payload_inertia",
        "bool",
        False,
        "carry the told payload as a rigid body even when it "
        "matches (its inertia, Eq. 6.19, which the controllers neglect)",
    ),
    Key(
        "link_mass_scale",
        "numbers",
        1.0,
        "true link masses and inertias over the model's: one factor or one per joint",
        minimum=0.0,
    ),
    Key(
        "viscous_friction",
        "numbers",
        0.0,
        "joint viscous friction (N m s/rad): one value or one per joint",
        minimum=0.0,
    ),
    Key(
        "coulomb_friction",
        "numbers",
        0.0,
        "joint Coulomb friction (N m): one value or one per joint",
        minimum=0.0,
    ),
    Key(
        "coulomb_velocity",
        "float",
        0.02,
        "speed over which the Coulomb sign is smoothed "
        "(rad/s; widened per joint for stability, see swell.sim.plant_model)",
        minimum=0.0,
        strict=True,
    ),
)

PLANT_MODEL = TableSchema(
    "plant.model",
    _PLANT_MODEL_KEYS,
    "How the true arm differs from the controllers' model, for every run (default: exact).",
    level="torque",
)

MISMATCH = TableSchema(
    "mismatch",
    (
        Key(
            "methods",
            "list",
            doc="names of the methods to run again on the mismatched plant "
            "(reported as NAME@mismatch)",
        ),
        *_PLANT_MODEL_KEYS,
    ),
    "A second run of some methods on a plant that is not the model (keys as [plant.model]).",
    level="torque",
)

INITIAL = TableSchema(
    "initial",
    (
        Key(
            "q",
            "list",
            None,
            "the initial joint positions (rad), one per joint; the arm starts at rest there",
        ),
        Key(
            "seed",
            "int",
            None,
            "a random start with the end-effector on the reference at "
            "t = 0: inverse kinematics from a seeded random configuration (another point of the "
            "null space)",
        ),
    ),
    "Where the arm starts (default: inverse kinematics from the robot's home configuration). "
    "Give `q` or `seed`, not both.",
)

PD = TableSchema(
    "pd",
    tuple(
        _nonneg(name, default, doc)
        for name, default, doc in (
            ("kp", 30.0, "position stiffness (Eq. 5.20, Table 5.1)"),
            ("kv", 12.0, "linear velocity damping"),
            ("ko", 30.0, "orientation stiffness (see swell.control.acceleration)"),
            ("kw", 12.0, "angular velocity damping"),
        )
    ),
    "Gains of the task-space PD law of the torque-level methods (Eq. 5.20).",
    level="torque",
)

LIMITS = TableSchema(
    "limits",
    (
        Key("joint_speed_rpm", "float", None, "cap on every joint's speed (RPM; the robot's "
            "own limit if lower)", minimum=0.0, strict=True),
    ),
    "Limits of the velocity-level methods.",
    level="kinematic",
)  # fmt: skip

PID = TableSchema(
    "pid",
    (
        _nonneg("kp", 10.0, "position gain (Table 4.1)"),
        _nonneg("ki", 3.0, "integral gain"),
        _nonneg("ko", 10.0, "orientation gain"),
        _nonneg("ki_orientation", 1.0, "integral gain on the orientation error (App. C eq. 54)"),
    ),
    "The thesis's PID gains (the `pid` and `pid_feedforward` methods).",
    level="kinematic",
)

TUNING = TableSchema(
    "tuning",
    (
        Key("kp", "list", None, "PID kp values to try (required if a PID method is tuned)",
            level="kinematic"),
        Key("ki", "list", None, "PID ki values to try", level="kinematic"),
        Key("ko", "list", None, "PID ko values to try", level="kinematic"),
        Key("duration", "float", None, "seconds of each tuning run (default: the scenario's "
            "duration)", minimum=0.0, strict=True),
        Key("gamma", "list", [], "null-space damping values to try for a tuned WLN",
            level="torque"),
    ),
    "The grids of the `tuned = true` baselines, scored on the scenario itself.",
)  # fmt: skip

SWEEP = TableSchema(
    "sweep",
    (
        Key("latency_ms", "list", doc="sensor latencies to run (ms)"),
        Key("methods", "list", doc="names of the methods to run at each latency"),
    ),
    "A latency study: each listed method at each latency, without and with sensor noise.",
    tables=("noise",),
)

SWEEP_NOISE = TableSchema(
    "sweep.noise",
    tuple(_nonneg(name, 0.0, _NOISE_DOCS[name]) for name in SENSOR_NOISES[:4]),
    "The sensor noise of the noisy condition.",
)

WRENCH = TableSchema(
    "wrench",
    (
        Key("payload_mass", "float", None, "a payload's mass (kg): force = m g downwards in "
            "the world (Eq. 6.20)", minimum=0.0),
        Key("force", "vector", None, "the force the arm applies (N), unless payload_mass",
            length=3),
        Key("moment", "vector", [0.0, 0.0, 0.0], "the moment it applies (N m)", length=3),
        Key("frame", "str", "", "the frame it acts at (\"\": the end-effector)"),
        Key("expressed_in", "str", "world", "the frame the wrench is expressed in",
            choices=WRENCH_FRAMES),
    ),
    "An external wrench the arm applies (Chapter 6): a payload's weight or a tool's force.",
    level="torque",
)  # fmt: skip

METHOD = TableSchema(
    "methods[]",
    (
        Key("name", "str", doc="unique name (metrics.json key)"),
        Key("controller", "str", doc="which controller", choices=tuple(REGISTRY)),
        Key("label", "str", None, "human-readable name (default: name)"),
        Key(
            "sensing",
            "str",
            "estimated",
            'with sensor.kind = "imu_fixes": the base state '
            "estimator's output (estimated) or the raw streams (raw)",
            choices=SENSINGS,
        ),
    ),
    "One entry per method compared; the keys depend on the controller.",
    selector="controller",
    by_kind={name: kind.keys for name, kind in REGISTRY.items()},
)

TABLES: tuple[TableSchema, ...] = (
    TOP, ROBOT, BASE, REFERENCE, FORECAST, SENSOR, SENSOR_IMU, SENSOR_FIXES, SENSOR_FAULT, PLANT,
    PLANT_MODEL,
    INITIAL, PD, LIMITS, PID, TUNING, SWEEP, SWEEP_NOISE, WRENCH, MISMATCH, METHOD,
)  # fmt: skip
BY_PATH = {t.path: t for t in TABLES}
