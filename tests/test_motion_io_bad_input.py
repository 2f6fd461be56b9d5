"""Readers given bad input: every class of bad value, unit or file, each reported naming the row
and column (or the limit and its override), on the Python API and as a one-line CLI error; the
plausibility limits of ``swell.motion.io.plausibility`` and their documentation page."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from swell.errors import InvalidArgumentError
from swell.motion import MotionDataError, read


# ---------------------------------------------------------------------------- bad input
def _pose_csv(tmp_path: Path, rows: list[str], header: str = "t,x,y,z,roll,pitch,yaw") -> Path:
    path = tmp_path / "poses.csv"
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


def _good_rows(n: int = 40, dt: float = 0.1, yaw_deg: bool = False) -> list[str]:
    rows = []
    for k in range(n):
        t = k * dt
        yaw = 170.0 + 2.0 * k if yaw_deg else 0.01 * np.sin(t)
        if yaw_deg and yaw > 180:
            yaw -= 360.0
        rows.append(f"{t:.3f},{0.01 * np.sin(t):.6f},0,0,{0.02 * np.sin(2 * t):.6f},0,{yaw:.6f}")
    return rows


def test_nan_reports_row_and_column_or_drops_on_request(tmp_path: Path) -> None:
    rows = _good_rows()
    rows[5] = "0.500,nan,0,0,0,0,0"
    path = _pose_csv(tmp_path, rows)
    with pytest.raises(MotionDataError, match=r"NaN in column 'x' at row 7 \(t = 0.5 s\)") as err:
        read(path, "pose-csv")
    assert (err.value.source, err.value.row, err.value.time) == (str(path), 7, 0.5)
    tr = read(path, "pose-csv", invalid="drop")
    report = tr.metadata["policies"][0]
    assert report["dropped_samples"] == 1 and report["dropped_rows"] == [7]
    assert len(tr) == 39


def test_inf_is_reported(tmp_path: Path) -> None:
    rows = _good_rows()
    rows[3] = "0.300,0,0,0,inf,0,0"
    with pytest.raises(MotionDataError, match="infinite value in column 'roll' at row 5"):
        read(_pose_csv(tmp_path, rows), "pose-csv")


def test_non_monotonic_timestamps(tmp_path: Path) -> None:
    rows = _good_rows()
    rows[10], rows[11] = rows[11], rows[10]
    with pytest.raises(MotionDataError, match="timestamps go backwards at row 13"):
        read(_pose_csv(tmp_path, rows), "pose-csv")


def test_duplicate_timestamps(tmp_path: Path) -> None:
    rows = _good_rows()
    rows.insert(8, rows[7])
    path = _pose_csv(tmp_path, rows)
    with pytest.raises(MotionDataError, match="duplicate timestamp at row 10"):
        read(path, "pose-csv")
    tr = read(path, "pose-csv", duplicates="drop")
    assert tr.metadata["policies"][0]["dropped_rows"] == [10]


def test_gaps_error_or_interpolate_with_report(tmp_path: Path) -> None:
    rows = [r for k, r in enumerate(_good_rows()) if not 15 <= k < 20]
    path = _pose_csv(tmp_path, rows)
    with pytest.raises(MotionDataError, match=r"gap of 0.6 s between row 16 \(t = 1.4 s\)"):
        read(path, "pose-csv")
    tr = read(path, "pose-csv", gaps="interpolate")
    gap = tr.metadata["policies"][0]
    assert gap["n_gaps"] == 1 and gap["inserted_samples"] == 5
    assert len(tr) == 40
    kept = read(path, "pose-csv", gaps="keep")
    assert len(kept) == 35 and kept.metadata["policies"][0]["policy"] == "gaps=keep"


def test_degrees_declared_as_radians(tmp_path: Path) -> None:
    path = _pose_csv(tmp_path, _good_rows(yaw_deg=True))
    with pytest.raises(MotionDataError, match="declared in radians.*look like degrees"):
        read(path, "pose-csv", angle_unit="rad")
    tr = read(path, "pose-csv", angle_unit="deg")
    yaw = tr.dof_series()["yaw"]
    assert np.all(np.diff(yaw) > 0)  # unwrapped through +/-180
    assert tr.metadata["conversions"]["unwrapped"] == {"yaw": 1}


def test_radians_declared_as_degrees(tmp_path: Path) -> None:
    rows = []
    for k in range(40):
        yaw = np.angle(np.exp(1j * (3.0 + 0.05 * k)))  # wraps at +pi
        rows.append(f"{k * 0.1:.3f},0,0,0,0,0,{yaw:.6f}")
    with pytest.raises(MotionDataError, match="looks like radians"):
        read(_pose_csv(tmp_path, rows), "pose-csv", angle_unit="deg")


def test_gyro_in_deg_s_declared_rad_s_and_accel_in_g(tmp_path: Path) -> None:
    header = "t,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z"
    path = tmp_path / "imu.csv"
    rows = [f"{k * 0.02:.2f},{40 * np.sin(k / 5):.4f},0,0,0,0,9.81" for k in range(50)]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(MotionDataError, match="looks like deg/s"):
        read(path, "imu-csv")
    rows = [f"{k * 0.02:.2f},0.1,0,0,0,0,1.0" for k in range(50)]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(MotionDataError, match="that is gravity in g"):
        read(path, "imu-csv")
    assert read(path, "imu-csv", accel_unit="g").specific_force[0, 2] == pytest.approx(9.80665)


def test_missing_columns_empty_file_header_only_and_garbage(tmp_path: Path) -> None:
    path = _pose_csv(tmp_path, _good_rows(), header="t,x,y,z,roll,pitch,heading")
    with pytest.raises(MotionDataError, match=r"missing column\(s\) \['yaw'\]"):
        read(path, "pose-csv")
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    with pytest.raises(MotionDataError, match="file is empty"):
        read(empty, "pose-csv")
    header_only = tmp_path / "header.csv"
    header_only.write_text("t,x,y,z,roll,pitch,yaw\n")
    with pytest.raises(MotionDataError, match="no data rows"):
        read(header_only, "pose-csv")
    rows = _good_rows()
    rows[2] = "0.2,0,0,0,abc,0,0"
    with pytest.raises(MotionDataError, match="row 4, column 'roll': cannot read 'abc'"):
        read(_pose_csv(tmp_path, rows), "pose-csv")
    empty_nmea = tmp_path / "empty.nmea"
    empty_nmea.write_text("")
    with pytest.raises(MotionDataError, match="empty"):
        read(empty_nmea, "nmea")
    with pytest.raises(InvalidArgumentError, match="unknown format"):
        read(path, "xlsx")


# ---------------------------------------------------------------------------- plausibility
def _rows_of(t: np.ndarray, roll: np.ndarray, x: np.ndarray | None = None) -> list[str]:
    x = np.zeros_like(t) if x is None else x
    return [f"{a:.6f},{b:.6g},0,0,{r:.6f},0,0" for a, b, r in zip(t, x, roll, strict=True)]


def test_huge_position_is_refused_naming_row_limit_and_override(tmp_path: Path) -> None:
    t = np.arange(100) * 0.1
    x = 0.1 * np.sin(t)
    x[40] = 1e300  # a corrupted cell used to give std inf and accelerations of 1e304
    path = _pose_csv(tmp_path, _rows_of(t, 0.01 * np.sin(t), x))
    with pytest.raises(MotionDataError, match=r"poses.csv: column 'x' holds 1e\+300 m at row 42"):
        read(path, "pose-csv")
    x[40] = 2e6  # 2000 km: beyond max_abs_position_m, accepted once the limit is raised
    path = _pose_csv(tmp_path, _rows_of(t, 0.01 * np.sin(t), x))
    with pytest.raises(MotionDataError, match=r"limits=\{'max_abs_position_m'"):
        read(path, "pose-csv")
    assert read(path, "pose-csv", limits={"max_abs_position_m": 1e7}).position[40, 0] == 2e6


def test_degrees_read_as_radians_with_a_small_amplitude(tmp_path: Path) -> None:
    t = np.arange(600) * 0.1
    path = _pose_csv(tmp_path, _rows_of(t, 1.2 * np.sin(2 * np.pi * t / 8)))  # degrees really
    with pytest.raises(
        MotionDataError, match=r"std of 0.8\d+ rad.*max_tilt_std_rad.*look like deg"
    ):
        read(path, "pose-csv")
    tr = read(path, "pose-csv", angle_unit="deg")
    assert np.degrees(tr.euler[:, 0]).max() == pytest.approx(1.2, abs=1e-3)
    assert len(read(path, "pose-csv", limits={"max_tilt_std_rad": 1.0})) == 600


def test_degrees_read_as_radians_beyond_gimbal_lock_says_degrees(shared_data: Path) -> None:
    if not shared_data.is_dir():
        pytest.skip("shared data absent")
    with pytest.raises(
        MotionDataError, match=r"tank_platform_pose.csv: column 'roll'.*max_abs_tilt_rad.*degrees"
    ):
        read(shared_data / "tank_platform_pose.csv", "tank-pose-csv", angle_unit="rad")


def test_radians_declared_as_degrees_on_a_long_calm_log_warns(tmp_path: Path) -> None:
    from swell.motion.io.plausibility import MotionDataWarning

    t = np.arange(1200) * 0.1
    path = _pose_csv(tmp_path, _rows_of(t, 0.05 * np.sin(t)))  # 0.05 rad = 2.9 deg of roll
    with pytest.warns(MotionDataWarning, match="calm_tilt_range_deg.*angle_unit='rad'"):
        tr = read(path, "pose-csv", angle_unit="deg")
    assert len(tr.metadata["warnings"]) == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", MotionDataWarning)
        assert read(path, "pose-csv").metadata["warnings"] == []  # declared right: no warning
        short = _pose_csv(tmp_path, _rows_of(t[:300], 0.05 * np.sin(t[:300])))
        assert read(short, "pose-csv", angle_unit="deg").metadata["warnings"] == []  # 30 s


def test_milliseconds_read_as_seconds_and_a_span_over_a_day(tmp_path: Path) -> None:
    t = np.arange(600) * 0.1
    path = _pose_csv(tmp_path, _rows_of(1000 * t, 0.01 * np.sin(t)))
    with pytest.raises(MotionDataError, match=r"0.01 Hz.*look like 'ms' \(time_unit='ms'"):
        read(path, "pose-csv")
    assert read(path, "pose-csv", time_unit="ms").duration == pytest.approx(59.9)
    assert read(path, "pose-csv", limits={"min_rate_hz": 0.001}).duration == pytest.approx(59900)
    t2 = np.r_[t[:-1], 2 * 86400.0]
    with pytest.raises(MotionDataError, match="max_span_s"):
        read(_pose_csv(tmp_path, _rows_of(t2, 0.01 * np.sin(t))), "pose-csv", gaps="keep")


def test_binary_file_and_wrong_reader_name_the_file(tmp_path: Path) -> None:
    binary = tmp_path / "blob.csv"
    binary.write_bytes(b"t,x\n" + bytes(range(11, 256)) * 4)  # 0x80 on line 2
    for fmt in ("pose-csv", "imu-csv"):
        with pytest.raises(MotionDataError, match=r"blob.csv: row 2: byte 0x80.*not UTF-8") as e:
            read(binary, fmt)
        assert e.value.row == 2
    csv_path = _pose_csv(tmp_path, _good_rows())
    for fmt in ("rosbag", "npz", "nmea"):
        with pytest.raises(MotionDataError, match="poses.csv"):
            read(csv_path, fmt)


def test_limits_are_checked_by_name_and_value(tmp_path: Path) -> None:
    path = _pose_csv(tmp_path, _good_rows())
    with pytest.raises(InvalidArgumentError, match=r"unknown limit\(s\) \['max_pos'\]"):
        read(path, "pose-csv", limits={"max_pos": 1.0})
    with pytest.raises(InvalidArgumentError, match="must be >= 0"):
        read(path, "pose-csv", limits={"min_rate_hz": -1})


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path: Path) -> None:
    from swell.cli import app

    runner = CliRunner()
    res = runner.invoke(
        app, ["motion", "generate", "--duration", "5", "--out", str(tmp_path / "no" / "x.npz")]
    )
    assert res.exit_code == 2 and "--out" in res.output and "does not exist" in res.output
    csv_path = _pose_csv(tmp_path, _good_rows())
    out = str(tmp_path / "o.npz")
    res = runner.invoke(app, ["motion", "import", str(csv_path), "-f", "rosbag", "-o", out])
    assert res.exit_code == 2 and "poses.csv: not a readable ROS" in res.output
    res = runner.invoke(
        app, ["motion", "import", str(csv_path), "-f", "nmea", "--angle-unit", "deg", "-o", out]
    )
    assert res.exit_code == 2 and "--angle-unit does not apply to --format nmea" in res.output
    t = np.arange(600) * 0.1
    ms = _pose_csv(tmp_path, _rows_of(1000 * t, 0.01 * np.sin(t)))
    res = runner.invoke(app, ["motion", "import", str(ms), "-f", "pose-csv", "-o", out])
    assert res.exit_code == 2 and "--time-unit ms" in res.output and "Traceback" not in res.output
    args = ["motion", "import", str(ms), "-f", "pose-csv", "-o", out]
    res = runner.invoke(app, [*args, "--limit", "min_rate_hz=0.001"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, [*args, "--limit", "min_rate_hz"])
    assert res.exit_code == 2 and "NAME=VALUE" in res.output
    calm = _pose_csv(tmp_path, _rows_of(np.arange(1200) * 0.1, 0.05 * np.sin(np.arange(1200))))
    res = runner.invoke(
        app, ["motion", "import", str(calm), "-f", "pose-csv", "--angle-unit", "deg", "-o", out]
    )
    assert res.exit_code == 0 and "warning: " in res.output and "calm_tilt_range_deg" in res.output


def test_every_limit_is_documented_on_the_reading_logs_page() -> None:
    import dataclasses

    from swell.motion.io.plausibility import Limits

    page = (Path(__file__).resolve().parents[1] / "docs" / "reading-logs.md").read_text()
    for field in dataclasses.fields(Limits):
        assert f"`{field.name}`" in page, f"{field.name} missing from docs/reading-logs.md"
