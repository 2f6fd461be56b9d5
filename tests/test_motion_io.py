"""Readers on good data: real logs in ../shared/data, ROS bags written here, NMEA headings, the
pose CSV round trip and the `swell motion` commands (bad input: test_motion_io_bad_input.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import needs_data
from swell.motion import (
    BaseTrajectory,
    ImuSeries,
    MotionDataError,
    dominant_period,
    generate,
    read,
    synthesize_imu,
    write_pose_csv,
)


@pytest.fixture(scope="module")
def tank(shared_data: Path) -> BaseTrajectory:
    return read(shared_data / "tank_platform_pose.csv", "tank-pose-csv")


# ---------------------------------------------------------------------------- real data
@needs_data
def test_tank_file_units_resampling_and_roll_period(tank: BaseTrajectory) -> None:
    assert tank.rate == pytest.approx(10.0)
    assert tank.duration == pytest.approx(24 * 60, rel=0.02)
    assert tank.metadata["measured_dofs"] == ["x", "y", "roll", "pitch", "yaw"]
    assert tank.metadata["conversions"]["angles"] == "deg -> rad"
    e = tank.euler
    assert np.abs(e[:, :2]).max() < np.radians(12)  # roll/pitch within ~11 deg: radians now
    assert np.degrees(e[:, 2]).min() == pytest.approx(-179.1, abs=0.2)
    roll = tank.dof_series()["roll"]
    # The wave-band roll period (periods of 1-10 s) is the ~2.2 s of the wave maker ...
    assert 2.0 <= dominant_period(roll, tank.rate, band=(1.0, 10.0)) <= 2.4
    # ... but the single highest roll peak in this file is a ~0.73 s oscillation (about two
    # thirds of the roll variance); keep that fact visible rather than hide it.
    assert 0.65 <= dominant_period(roll, tank.rate) <= 0.85


@needs_data
def test_tank_resampling_does_not_invent_high_frequencies(shared_data: Path) -> None:
    from scipy.signal import lombscargle

    native = read(shared_data / "tank_platform_pose.csv", "tank-pose-csv", rate=None).slice(0, 300)
    assert native.rate == pytest.approx(10.84, abs=0.05)  # jittery native stream kept as is
    r = native.dof_series()["roll"]
    freqs = np.linspace(0.01, 5.4, 2000)
    p_native = lombscargle(native.t, r - r.mean(), 2 * np.pi * freqs)
    top_band_native = p_native[freqs > 4.0].sum() / p_native.sum()  # mocap noise near Nyquist
    up = native.resample(50.0).dof_series()["roll"]
    spec = np.abs(np.fft.rfft(up - up.mean())) ** 2
    f = np.fft.rfftfreq(up.size, 1 / 50.0)
    above_native_nyquist = spec[f > 6.0].sum() / spec[f > 0].sum()
    # the cubic interpolant's images stay an order of magnitude below what the data carry
    assert above_native_nyquist < 0.2 * top_band_native
    assert above_native_nyquist < 5e-3


@needs_data
@pytest.mark.parametrize("name", ["usv_rtk_gps_2024-12-04_0950", "usv_rtk_gps_2024-12-05_1037"])
def test_nmea_heave_and_skip_report(shared_data: Path, name: str) -> None:
    tr = read(shared_data / f"{name}.nmea", "nmea")
    nm = tr.metadata["nmea"]
    assert nm["skipped"]["malformed"] >= 1  # the file begins mid-sentence
    assert nm["first_skipped_line"]["malformed"] == 1
    assert {"RMC", "VTG", "HDT"} <= set(nm["other_sentences"])
    assert nm["gga_used"] == len(tr)
    assert tr.rate == pytest.approx(5.0)
    assert 0.01 <= np.std(tr.dof_series()["z"]) <= 0.05
    # yaw from the HDT sentences (issue 14: they used to be ignored)
    assert tr.metadata["measured_dofs"] == ["x", "y", "z", "yaw"]
    assert nm["hdt_used"] >= 0.99 * len(tr)
    assert tr.metadata["conversions"]["start_utc"].startswith("2024-12-0")


def test_nmea_counts_checksum_nofix_and_duplicates(tmp_path: Path) -> None:
    import pynmea2

    def gga(time: str, alt: float, qual: int = 4) -> str:
        body = (
            f"GPGGA,{time},2234.03471823,N,11431.92619837,E,{qual},25,0.6,{alt:.4f},M,"
            "-1.3414,M,01,0000"
        )
        return f"${body}*{pynmea2.NMEASentence.checksum(body):02X}"

    lines = ["4.03471823,N,11431.9,E,4,25*00"]  # mid-sentence start
    lines += [gga(f"0950{s:02d}.00", 3.4 + 0.01 * np.sin(s)) for s in range(10)]
    lines.append(gga("095010.00", 3.4)[:-2] + "00")  # bad checksum
    lines.append(gga("095011.00", 3.4, qual=0))  # no fix
    lines.append(gga("095009.00", 3.41))  # duplicate epoch time
    lines += [gga(f"0950{s:02d}.00", 3.4) for s in range(12, 16)]
    path = tmp_path / "log.nmea"
    path.write_text("\n".join(lines) + "\n")
    tr = read(path, "nmea")
    nm = tr.metadata["nmea"]
    assert nm["skipped"] == {"malformed": 1, "checksum": 1, "no_fix": 1}
    dup = [p for p in tr.metadata["policies"] if p["policy"] == "duplicates=drop"]
    assert dup and dup[0]["dropped_samples"] == 1
    with pytest.raises(MotionDataError, match="gap of 3 s"):
        read(path, "nmea", max_gap=2.5)
    filled = read(path, "nmea", max_gap=2.5, gaps="interpolate")
    gap = [p for p in filled.metadata["policies"] if p["policy"] == "gaps=interpolate"][0]
    assert gap["inserted_samples"] == 2 and len(filled) == len(tr) + 2


# ---------------------------------------------------------------------------- ROS bags
def _write_bag(path: Path, ros: int, imu: ImuSeries, traj: BaseTrajectory) -> None:
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE if ros == 2 else Stores.ROS1_NOETIC)
    T = store.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Quat, Vec3, Point = (
        T["geometry_msgs/msg/Quaternion"],
        T["geometry_msgs/msg/Vector3"],
        T["geometry_msgs/msg/Point"],
    )
    Imu, Pose, PoseStamped = (
        T["sensor_msgs/msg/Imu"],
        T["geometry_msgs/msg/Pose"],
        T["geometry_msgs/msg/PoseStamped"],
    )

    def header(t: float, frame: str):
        stamp = Time(sec=int(100 + t), nanosec=int(round((100 + t) % 1 * 1e9)))
        if ros == 1:
            return Header(seq=0, stamp=stamp, frame_id=frame)
        return Header(stamp=stamp, frame_id=frame)

    if ros == 2:
        from rosbags.rosbag2 import Writer

        writer = Writer(path, version=9)
        ser = store.serialize_cdr
    else:
        from rosbags.rosbag1 import Writer

        writer = Writer(path)
        ser = store.serialize_ros1
    cov = np.zeros(9)
    no_orientation = np.r_[-1.0, np.zeros(8)]
    with writer:
        c_imu = writer.add_connection("/imu/data", Imu.__msgtype__, typestore=store)
        c_pose = writer.add_connection("/base/pose", PoseStamped.__msgtype__, typestore=store)
        for k in range(len(imu)):
            w, f = imu.angular_velocity[k], imu.specific_force[k]
            msg = Imu(
                header=header(imu.t[k], "imu"),
                orientation=Quat(x=0.0, y=0.0, z=0.0, w=1.0),
                orientation_covariance=no_orientation,
                angular_velocity=Vec3(x=w[0], y=w[1], z=w[2]),
                angular_velocity_covariance=cov,
                linear_acceleration=Vec3(x=f[0], y=f[1], z=f[2]),
                linear_acceleration_covariance=cov,
            )
            writer.write(c_imu, int((100 + imu.t[k]) * 1e9), ser(msg, Imu.__msgtype__))
        for k in range(len(traj)):
            p, q = traj.position[k], traj.quaternion[k]
            msg = PoseStamped(
                header=header(traj.t[k], "world"),
                pose=Pose(
                    position=Point(x=p[0], y=p[1], z=p[2]),
                    orientation=Quat(x=q[0], y=q[1], z=q[2], w=q[3]),
                ),
            )
            writer.write(c_pose, int((100 + traj.t[k]) * 1e9), ser(msg, PoseStamped.__msgtype__))


@pytest.mark.parametrize("ros", [1, 2])
def test_rosbag_imu_and_pose_topics(tmp_path: Path, ros: int) -> None:
    truth = generate("antarctic_auv", duration=10.0, rate=20.0, seed=4)
    imu = synthesize_imu(truth, rate=50.0)
    path = tmp_path / ("motion.bag" if ros == 1 else "motion_ros2")
    _write_bag(path, ros, imu, truth)
    with pytest.raises(MotionDataError, match="several"):
        read(path, "rosbag")
    got_imu = read(path, "rosbag", topic="/imu/data")
    assert isinstance(got_imu, ImuSeries) and got_imu.orientation is None
    np.testing.assert_allclose(got_imu.t, imu.t, atol=1e-6)
    np.testing.assert_allclose(got_imu.specific_force, imu.specific_force, atol=1e-9)
    pose = read(path, "rosbag", topic="/base/pose")
    assert isinstance(pose, BaseTrajectory)
    np.testing.assert_allclose(pose.position, truth.position, atol=1e-9)
    np.testing.assert_allclose(pose.euler, truth.euler, atol=1e-9)
    with pytest.raises(MotionDataError, match="not in the bag"):
        read(path, "rosbag", topic="/nope")


def test_pose_csv_round_trip_with_mapping_and_units(tmp_path: Path) -> None:
    truth = generate("spir", duration=20.0, rate=10.0, seed=2)
    path = write_pose_csv(truth, tmp_path / "p.csv", angle_unit="deg")
    tr = read(path, "pose-csv", angle_unit="deg")
    np.testing.assert_allclose(tr.position, truth.position, atol=1e-9)
    np.testing.assert_allclose(tr.euler, truth.euler, atol=1e-9)
    mapping = {"t": "t", "x": "x", "y": None, "z": "z", "roll": None, "pitch": "pitch", "yaw": None}
    part = read(path, "pose-csv", columns=mapping, angle_unit="deg", length_unit="m")
    assert part.metadata["measured_dofs"] == ["x", "z", "pitch"]
    assert np.all(part.position[:, 1] == 0.0)


# ---------------------------------------------------------------------------- CLI
def test_cli_generate_import_show(tmp_path: Path) -> None:
    from swell.cli import app

    runner = CliRunner()
    out = tmp_path / "gen.npz"
    imu_csv = tmp_path / "imu.csv"
    res = runner.invoke(
        app,
        [
            "motion",
            "generate",
            "--preset",
            "antarctic_auv",
            "--duration",
            "20",
            "--rate",
            "50",
            "--seed",
            "1",
            "--out",
            str(out),
            "--imu-csv",
            str(imu_csv),
        ],
    )
    assert res.exit_code == 0, res.output
    assert BaseTrajectory.load(out).metadata["seed"] == 1
    res = runner.invoke(
        app,
        [
            "motion",
            "import",
            str(imu_csv),
            "--format",
            "imu-csv",
            "--out",
            str(tmp_path / "imu.npz"),
        ],
    )
    assert res.exit_code == 0, res.output
    png = tmp_path / "show.png"
    res = runner.invoke(app, ["motion", "show", str(out), "--out", str(png)])
    assert res.exit_code == 0, res.output
    assert "dominant period" in res.output and png.stat().st_size > 10_000
    res = runner.invoke(
        app,
        [
            "motion",
            "import",
            str(tmp_path / "missing.csv"),
            "--format",
            "pose-csv",
            "--out",
            str(tmp_path / "x.npz"),
        ],
    )
    assert res.exit_code == 2 and "no such file" in res.output


def _nmea_log(tmp_path: Path, headings: list[float | None]) -> Path:
    import pynmea2

    def sentence(body: str) -> str:
        return f"${body}*{pynmea2.NMEASentence.checksum(body):02X}"

    lines = []
    for k, hdg in enumerate(headings):
        tod = f"0950{k // 5:02d}.{(k % 5) * 20:02d}"
        lines.append(
            sentence(
                f"GPGGA,{tod},2234.03471823,N,11431.92619837,E,4,25,0.6,{3.4 + 0.01 * k:.4f},M,"
                "-1.3414,M,01,0000"
            )
        )
        if hdg is not None:
            lines.append(sentence(f"GNHDT,{hdg:.4f},T"))
    path = tmp_path / "hdt.nmea"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_nmea_hdt_heading_becomes_measured_yaw(tmp_path: Path) -> None:
    hdg = [350.0 + 2.0 * k for k in range(20)]  # crosses north: 350 -> 28 deg
    hdg = [h % 360 for h in hdg]
    with_missing = [None if k == 7 else h for k, h in enumerate(hdg)]
    tr = read(_nmea_log(tmp_path, with_missing), "nmea")
    assert tr.metadata["measured_dofs"] == ["x", "y", "z", "yaw"]
    yaw = tr.dof_series()["yaw"]
    expected = np.unwrap(np.pi / 2 - np.radians(hdg))  # ENU yaw from east, about up
    assert np.all(np.abs(np.diff(yaw)) < 0.1)  # unwrapped across north
    np.testing.assert_allclose(np.angle(np.exp(1j * (yaw - expected))), 0.0, atol=1e-6)
    report = [p for p in tr.metadata["policies"] if p["policy"] == "heading interpolated"][0]
    assert report["epochs_without_hdt"] == 1
    assert tr.metadata["nmea"]["hdt_used"] == 19
    off = read(_nmea_log(tmp_path, with_missing), "nmea", heading=False)
    assert off.metadata["measured_dofs"] == ["x", "y", "z"]
    long_gap = [None if 5 <= k < 12 else h for k, h in enumerate(hdg)]
    with pytest.raises(MotionDataError, match=r"hdt.nmea: no HDT heading for 1.6 s after row"):
        read(_nmea_log(tmp_path, long_gap), "nmea")
    assert (
        "yaw"
        in read(_nmea_log(tmp_path, long_gap), "nmea", gaps="interpolate").metadata["measured_dofs"]
    )
    none = read(_nmea_log(tmp_path, [None] * 20), "nmea")
    assert none.metadata["measured_dofs"] == ["x", "y", "z"]


def test_imu_yaw_is_not_listed_as_measured(tmp_path: Path) -> None:
    from swell.motion import write_imu_csv

    truth = generate("antarctic_auv", duration=10.0, rate=25.0, seed=2)
    path = write_imu_csv(synthesize_imu(truth, rate=25.0), tmp_path / "imu.csv")
    tr = read(path, "imu-csv").to_trajectory()
    assert tr.metadata["measured_dofs"] == ["x", "y", "z", "roll", "pitch"]
    assert "drifting" in tr.metadata["dof_notes"]["yaw"]
