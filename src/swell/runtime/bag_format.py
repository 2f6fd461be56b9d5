"""What a swell recording holds, topic by topic, and how each runtime object becomes a ROS 2
message and back (``swell.runtime.recording`` writes them, ``swell.runtime.replay`` reads
them).

Standard topics (any ROS 2 tool reads them):

- ``/swell/base/pose`` (``geometry_msgs/PoseStamped``): every new base sample, ``T_world_base``
  (frame ``world``); the quaternion is (x, y, z, w) from the rotation matrix;
- ``/swell/base/imu`` (``sensor_msgs/Imu``): every IMU reading, when the base source offers
  them (``add_imu_listener``, ``swell.runtime.recording``);
- ``/joint_states`` (``sensor_msgs/JointState``): every new joint state (effort empty when not
  measured, the ROS convention);
- the command topic (``std_msgs/Float64MultiArray``): every command sent, joint velocities
  (rad/s) on ``/forward_velocity_controller/commands`` or joint torques (N m) on
  ``/forward_effort_controller/commands``, as a ros2_control forward controller takes them;
  one layout dimension, labelled ``joint_velocity`` or ``joint_torque``;
- ``/swell/status`` (``diagnostic_msgs/DiagnosticStatus``): one per command sent, in the same
  order: level OK, WARN (a limit clipped it) or ERROR (the controlled stop); the message is the
  command's status (``stop: stale_base: ...`` says why it stopped); values ``step`` (the index
  of the controller step whose output this command is, -1 for a command the controller did not
  compute this tick), ``fallback``, ``saturated``.

Swell topics (what replay needs to re-run the controller bit for bit), ``std_msgs/
Float64MultiArray`` in the *field encoding* below:

- ``/swell/controller/input``: every ``Controller.step`` call's inputs, exactly as the
  controller got them: ``step`` (its index), ``resets`` (the controller's ``reset`` calls
  before it), ``priming`` (a step before the run started: the runtime's priming call), ``tau``
  (the run time of the reference asked for last, s; NaN if none), ``arm`` (``ArmState``),
  ``base`` (the base measurement), ``forecast`` and ``reference``;
- ``/swell/controller/output``: each step's ``command`` (before the safety stage), or
  ``raised`` (the exception's type and message).

Why not the standard messages alone: the controller got a rotation matrix, which a quaternion
does not return to the bit, and forecasts and references have no standard message.

The field encoding. ``data`` is the fields' values one after the other (float64); layout
dimension i describes field i: ``label`` is ``NAME=KIND`` and ``size`` the number of values it
takes in ``data`` (``stride`` is set to the same; ``data_offset`` is 0). Kinds:

- ``array:3x3`` a float64 array of that shape (``array:`` for a 0-d one), row-major;
- ``float``, ``int``, ``bool``: one value;
- ``none`` (size 0): None;
- ``str:TEXT`` (size 0): the string TEXT (the rest of the label);
- ``SE3`` (12 values): a ``pinocchio.SE3``, rotation row-major then translation;
- ``obj:CLASS`` (size 0): an object of CLASS (one of ``CLASSES``); its fields follow, named
  ``NAME.FIELD``.

Times. Stamps and bag times are ROS times (ns since the epoch): runtime clock time t maps to
``epoch_ns + round((t - origin) 1e9)``, with (origin, epoch_ns) taken when the recording starts
and stored in ``swell.json`` (``ClockMap``). Bag times are when the runtime got or sent each
message, made strictly increasing (a tie moves the later message on by 1 ns), so the bag's
order is the order things happened.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import pinocchio as pin

from swell.control.acceleration import AccelerationReference, BaseMotionMeasurement
from swell.control.base import ArmState, BaseMeasurement, Command, Reference, StaticForecast
from swell.errors import RecordingError

POSE_TOPIC = "/swell/base/pose"
IMU_TOPIC = "/swell/base/imu"
JOINT_TOPIC = "/joint_states"
VELOCITY_COMMAND_TOPIC = "/forward_velocity_controller/commands"
EFFORT_COMMAND_TOPIC = "/forward_effort_controller/commands"
STATUS_TOPIC = "/swell/status"
INPUT_TOPIC = "/swell/controller/input"
OUTPUT_TOPIC = "/swell/controller/output"

POSE_MSG = "geometry_msgs/msg/PoseStamped"
IMU_MSG = "sensor_msgs/msg/Imu"
JOINT_MSG = "sensor_msgs/msg/JointState"
ARRAY_MSG = "std_msgs/msg/Float64MultiArray"
STATUS_MSG = "diagnostic_msgs/msg/DiagnosticStatus"

WORLD_FRAME = "world"
BASE_FRAME = "base"

CLASSES = {
    cls.__name__: cls
    for cls in (
        ArmState,
        BaseMeasurement,
        BaseMotionMeasurement,
        StaticForecast,
        Reference,
        AccelerationReference,
        Command,
    )
}
"""The classes the field encoding carries (a recording names them; replay rebuilds them)."""


@lru_cache(maxsize=1)
def typestore():
    """The rosbags typestore (ROS 2 Humble definitions; these messages are the same in later
    distributions). ``RecordingError`` naming the package if rosbags is not installed."""
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise RecordingError(
            "recording and replay need the rosbags package: pip install rosbags (it comes with "
            "swell's ros extra: pip install 'swell[ros]')"
        ) from None

    return get_typestore(Stores.ROS2_HUMBLE)


@dataclass(frozen=True)
class ClockMap:
    """Runtime clock time (s) to ROS time (ns since the epoch): ``epoch_ns`` is the ROS time
    of clock time ``origin``."""

    origin: float
    epoch_ns: int

    def ns(self, t: float) -> int:
        return self.epoch_ns + round((t - self.origin) * 1e9)

    def seconds(self, ns: int) -> float:
        """The clock time of ROS time ``ns`` (to the nanosecond the map keeps)."""
        return self.origin + (ns - self.epoch_ns) * 1e-9


# ---------------------------------------------------------------- snapshots (the hot path)
@lru_cache(maxsize=64)
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.init)


def snapshot(value: object) -> object:
    """A copy of ``value`` that later changes to its arrays cannot reach: arrays are copied
    (as float64), ``SE3`` poses and objects of ``CLASSES`` are taken apart into
    (marker, parts). Cheap enough for the loop (microseconds for a step's inputs: one
    dictionary look-up per value); ``encode`` turns it into a message later, off the loop."""
    copier = _COPIERS.get(type(value))
    if copier is not None:
        return copier(value)
    cls = type(value)
    if CLASSES.get(cls.__name__) is cls:
        _COPIERS[cls] = _object_copier(cls)
        return _COPIERS[cls](value)
    if isinstance(value, np.bool_ | np.integer | np.floating):
        return value.item()
    if isinstance(value, np.ndarray):  # a subclass
        return np.array(value, dtype=float)
    return _Unsupported(cls.__qualname__)


def _object_copier(cls: type):
    """The copier of a class of ``CLASSES``: its fields' values in order, arrays and plain
    values handled inline (the common case, on the loop), the rest by ``snapshot``."""
    names = _field_names(cls)
    plain = (type(None), bool, int, float, str)
    ndarray, float64 = np.ndarray, np.float64

    def copy(value):
        parts = []
        for name in names:
            x = getattr(value, name)
            kind = type(x)
            if kind is ndarray and x.dtype == float64:
                parts.append(x.copy())
            elif kind in plain:
                parts.append(x)
            else:
                parts.append(snapshot(x))
        return (cls, tuple(parts))

    return copy


def _keep(value: object) -> object:
    return value


def _copy_array(value: np.ndarray) -> np.ndarray:
    return value.copy() if value.dtype == np.float64 else value.astype(np.float64)


_COPIERS = {
    type(None): _keep,
    bool: _keep,
    int: _keep,
    float: _keep,
    str: _keep,
    np.ndarray: _copy_array,
    pin.SE3: lambda T: (pin.SE3, T.homogeneous),  # a new 4 x 4 array (rotation is a view)
}
"""How ``snapshot`` copies each type (the classes of ``CLASSES`` are added at first use)."""


@dataclass(frozen=True)
class _Unsupported:
    """A value the encoding cannot carry (reported by ``encode``, off the hot path)."""

    type_name: str


# ---------------------------------------------------------------- the field encoding
def encode(fields: list[tuple[str, object]]) -> tuple[list[tuple[str, int]], np.ndarray]:
    """The (label, size) dimensions and the data of ``fields`` [(name, snapshot)] (module
    docstring). ``RecordingError`` names a field the encoding cannot carry."""
    dims: list[tuple[str, int]] = []
    chunks: list[np.ndarray] = []
    for name, value in fields:
        _encode_one(name, value, dims, chunks)
    data = np.concatenate(chunks) if chunks else np.zeros(0)
    return dims, data


def _encode_one(name: str, value: object, dims: list, chunks: list) -> None:
    if value is None:
        dims.append((f"{name}=none", 0))
    elif isinstance(value, bool):
        dims.append((f"{name}=bool", 1))
        chunks.append(np.array([float(value)]))
    elif isinstance(value, int):
        dims.append((f"{name}=int", 1))
        chunks.append(np.array([float(value)]))
    elif isinstance(value, float):
        dims.append((f"{name}=float", 1))
        chunks.append(np.array([value]))
    elif isinstance(value, str):
        dims.append((f"{name}=str:{value}", 0))
    elif isinstance(value, np.ndarray):
        dims.append((f"{name}=array:{'x'.join(str(n) for n in value.shape)}", value.size))
        chunks.append(value.ravel())
    elif isinstance(value, tuple) and value[0] is pin.SE3:
        H = value[1]
        dims.append((f"{name}=SE3", 12))
        chunks.extend((H[:3, :3].ravel(), H[:3, 3]))
    elif isinstance(value, tuple) and isinstance(value[0], type):
        cls, parts = value
        dims.append((f"{name}=obj:{cls.__name__}", 0))
        for field_name, part in zip(_field_names(cls), parts, strict=True):
            _encode_one(f"{name}.{field_name}", part, dims, chunks)
    elif isinstance(value, _Unsupported):
        raise RecordingError(
            f"cannot record {name!r}: a {value.type_name} (the recording carries None, numbers, "
            f"strings, arrays, pinocchio.SE3 and {', '.join(sorted(CLASSES))})"
        )
    else:
        raise RecordingError(f"cannot record {name!r}: a {type(value).__qualname__}")


def decode(dims: list[tuple[str, int]], data: np.ndarray, where: str = "") -> dict[str, object]:
    """The top-level fields of a field-encoded message, objects rebuilt (``RecordingError``
    naming ``where`` for a message that does not follow the encoding)."""
    data = np.asarray(data, dtype=float)
    entries = []
    offset = 0
    for label, size in dims:
        name, sep, kind = label.partition("=")
        if not sep or not name:
            raise RecordingError(f"{where}: layout label {label!r} is not NAME=KIND")
        entries.append((name, kind, data[offset : offset + size]))
        offset += size
    if offset != data.size:
        raise RecordingError(
            f"{where}: the layout covers {offset} values, the data has {data.size}"
        )
    out: dict[str, object] = {}
    i = 0
    while i < len(entries):
        name, value, i = _decode_at(entries, i, where)
        out[name] = value
    return out


def _decode_at(entries: list, i: int, where: str) -> tuple[str, object, int]:
    """The value at entry i (an object takes the entries of its fields too), and the next i."""
    name, kind, values = entries[i]
    if kind.startswith("obj:"):
        cls = CLASSES.get(kind[4:])
        if cls is None:
            raise RecordingError(
                f"{where}: {name!r} is a {kind[4:]!r}, not one of {sorted(CLASSES)}"
            )
        kwargs = {}
        i += 1
        prefix = f"{name}."
        while i < len(entries) and entries[i][0].startswith(prefix):
            field_name, value, i = _decode_at(entries, i, where)
            kwargs[field_name[len(prefix) :]] = value
        try:
            return name, cls(**kwargs), i
        except TypeError as exc:
            raise RecordingError(f"{where}: cannot rebuild {name!r} ({exc})") from None
    if kind == "none":
        return name, None, i + 1
    if kind.startswith("str:"):
        return name, kind[4:], i + 1
    if kind in ("float", "int", "bool"):
        if values.size != 1:
            raise RecordingError(f"{where}: {name!r} ({kind}) has {values.size} values")
        x = float(values[0])
        return name, {"float": x, "int": int(x), "bool": bool(x)}[kind], i + 1
    if kind == "SE3":
        if values.size != 12:
            raise RecordingError(f"{where}: {name!r} (SE3) has {values.size} values, not 12")
        return name, pin.SE3(values[:9].reshape(3, 3).copy(), values[9:].copy()), i + 1
    if kind.startswith("array:"):
        shape = tuple(int(n) for n in kind[6:].split("x")) if kind[6:] else ()
        if math.prod(shape) != values.size:
            raise RecordingError(f"{where}: {name!r} ({kind}) has {values.size} values")
        return name, values.reshape(shape).copy(), i + 1
    raise RecordingError(f"{where}: {name!r} has an unknown kind {kind!r}")


# ---------------------------------------------------------------- messages
def _time(ns: int):
    Time = typestore().types["builtin_interfaces/msg/Time"]
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns: int, frame_id: str):
    Header = typestore().types["std_msgs/msg/Header"]
    return Header(stamp=_time(ns), frame_id=frame_id)


def array_message(dims: list[tuple[str, int]], data: np.ndarray):
    """A ``Float64MultiArray`` of the given (label, size) dimensions and data."""
    types = typestore().types
    Dim = types["std_msgs/msg/MultiArrayDimension"]
    Layout = types["std_msgs/msg/MultiArrayLayout"]
    layout = Layout(
        dim=[Dim(label=label, size=size, stride=size) for label, size in dims], data_offset=0
    )
    return types[ARRAY_MSG](layout=layout, data=np.asarray(data, dtype=float))


def array_dims(msg) -> list[tuple[str, int]]:
    """The (label, size) dimensions of a ``Float64MultiArray``."""
    return [(d.label, int(d.size)) for d in msg.layout.dim]


def pose_message(stamp_ns: int, rotation: np.ndarray, translation: np.ndarray):
    """A ``PoseStamped`` of ``T_world_base`` (frame ``world``)."""
    types = typestore().types
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    p = np.asarray(translation, dtype=float)
    Point, Quat = types["geometry_msgs/msg/Point"], types["geometry_msgs/msg/Quaternion"]
    pose = types["geometry_msgs/msg/Pose"](
        position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
        orientation=Quat(x=float(x), y=float(y), z=float(z), w=float(w)),
    )
    return types[POSE_MSG](header=_header(stamp_ns, WORLD_FRAME), pose=pose)


def joint_message(stamp_ns: int, names, q, dq, effort):
    """A ``JointState`` (effort empty when None)."""
    effort = np.zeros(0) if effort is None else np.asarray(effort, dtype=float)
    return typestore().types[JOINT_MSG](
        header=_header(stamp_ns, ""),
        name=list(names),
        position=np.asarray(q, dtype=float),
        velocity=np.asarray(dq, dtype=float),
        effort=effort,
    )


def imu_message(stamp_ns: int, angular_velocity, linear_acceleration, orientation=None):
    """A ``sensor_msgs/Imu`` in the base frame; no orientation (``orientation_covariance[0] =
    -1``, the ROS convention) when ``orientation`` is None; covariances unknown (zero)."""
    types = typestore().types
    Vec, Quat = types["geometry_msgs/msg/Vector3"], types["geometry_msgs/msg/Quaternion"]
    w = np.asarray(angular_velocity, dtype=float)
    a = np.asarray(linear_acceleration, dtype=float)
    cov = np.zeros(9)
    orientation_cov = np.zeros(9)
    if orientation is None:
        quat = Quat(x=0.0, y=0.0, z=0.0, w=1.0)
        orientation_cov[0] = -1.0
    else:
        o = np.asarray(orientation, dtype=float)
        quat = Quat(x=float(o[0]), y=float(o[1]), z=float(o[2]), w=float(o[3]))
    return types[IMU_MSG](
        header=_header(stamp_ns, BASE_FRAME),
        orientation=quat,
        orientation_covariance=orientation_cov,
        angular_velocity=Vec(x=float(w[0]), y=float(w[1]), z=float(w[2])),
        angular_velocity_covariance=cov.copy(),
        linear_acceleration=Vec(x=float(a[0]), y=float(a[1]), z=float(a[2])),
        linear_acceleration_covariance=cov.copy(),
    )


def command_message(values: np.ndarray, torque_level: bool):
    """The command as a ros2_control forward controller takes it."""
    label = "joint_torque" if torque_level else "joint_velocity"
    values = np.asarray(values, dtype=float)
    return array_message([(label, values.size)], values)


def status_message(status: str, fallback: bool, saturated: bool, step: int):
    """The ``DiagnosticStatus`` of one command sent (module docstring)."""
    types = typestore().types
    Status, KeyValue = types[STATUS_MSG], types["diagnostic_msgs/msg/KeyValue"]
    level = Status.ERROR if fallback else Status.WARN if saturated else Status.OK
    values = [
        KeyValue(key="step", value=str(step)),
        KeyValue(key="fallback", value=str(bool(fallback)).lower()),
        KeyValue(key="saturated", value=str(bool(saturated)).lower()),
    ]
    return Status(level=level, name="swell/safety", message=status, hardware_id="", values=values)


def status_values(msg) -> dict[str, str]:
    """The key-value pairs of a ``DiagnosticStatus``."""
    return {kv.key: kv.value for kv in msg.values}
