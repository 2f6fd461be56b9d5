"""``swell motion``: generate, import and inspect base motion.

- ``swell motion generate --preset antarctic_auv --duration 60 --rate 100 --seed 1 --out FILE``
- ``swell motion import FILE --format tank-pose-csv|pose-csv|imu-csv|nmea|rosbag [--topic T]
  [--limit NAME=VALUE ...] --out FILE``: a log whose rate, span, units or magnitudes look wrong
  is refused, naming the limit (:mod:`swell.motion.io.plausibility`); ``--limit`` overrides it.
  Doubts that may be right (a calm log declared in degrees) are printed as ``warning:`` lines.
- ``swell motion show FILE [--format F] [--out PNG]``: summary (std and dominant period per DOF)
  and a plot of position and orientation over time (like Fig. 4.5 of the thesis), of a swell
  ``.npz`` file or of a log read as ``import`` reads it.

Reading a log takes the reader policies (``--invalid``, ``--duplicates``, ``--gaps``), a column
mapping over the format's own (``--columns t=time,x=pos_x``), the CSV ``--delimiter`` and
``--recentre mean`` (:mod:`swell.cli.log_options`); an option the format's reader does not take
is refused, naming it.

Output files are ``BaseTrajectory`` ``.npz`` files (format in :mod:`swell.motion.trajectory`).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import typer
from rich.console import Console
from rich.text import Text

from swell.cli import log_options
from swell.cli.common import console, fail, reports_errors

motion_app = typer.Typer(
    name="motion",
    help="Base motion: synthetic sea states, readers for real logs, summaries and plots.",
    no_args_is_help=True,
)


@motion_app.command("generate")
@reports_errors
def generate_cmd(
    out: Path = typer.Option(..., "--out", "-o", help="Output .npz trajectory file."),
    preset: str = typer.Option("antarctic_auv", help="Sea-state preset (or a TOML file)."),
    duration: float = typer.Option(60.0, help="Duration in seconds."),
    rate: float = typer.Option(100.0, help="Sample rate in Hz."),
    seed: int = typer.Option(0, help="Random seed (same seed, same motion)."),
    imu_csv: Path | None = typer.Option(None, help="Also write synthetic IMU samples as CSV."),
    imu_rate: float = typer.Option(50.0, help="IMU rate in Hz (the thesis used 50 Hz)."),
    imu_noise: bool = typer.Option(False, help="Add consumer-MEMS noise and bias to the IMU."),
) -> None:
    """Generate wave-excited base motion from a sea-state preset."""
    _check_out_folder(out, "--out")
    if imu_csv is not None:
        _check_out_folder(imu_csv, "--imu-csv")
    from swell.motion import PRESETS, ImuNoise, generate, load_sea_state, synthesize_imu
    from swell.motion.io import write_imu_csv
    from swell.report.motion import motion_summary_table

    if preset in PRESETS:
        config = preset
    elif Path(preset).suffix == ".toml" and Path(preset).exists():
        config = load_sea_state(preset)
    else:
        fail(f"unknown preset {preset!r}; available: {', '.join(sorted(PRESETS))} or a .toml")
    traj = generate(config, duration=duration, rate=rate, seed=seed)
    path = traj.save(out)
    out_console = console(120)
    out_console.print(f"wrote {path} ({len(traj)} samples at {rate:g} Hz)", markup=False)
    if imu_csv is not None:
        imu = synthesize_imu(
            traj, rate=imu_rate, noise=ImuNoise.consumer_mems() if imu_noise else None, seed=seed
        )
        write_imu_csv(imu, imu_csv)
        out_console.print(
            f"wrote {imu_csv} ({len(imu)} IMU samples at {imu_rate:g} Hz)", markup=False
        )
    out_console.print(motion_summary_table(traj, f"{traj.metadata.get('preset')} seed {seed}"))


@motion_app.command("import")
@reports_errors
def import_cmd(
    file: Path = typer.Argument(..., help="Input log (CSV, NMEA, ROS bag)."),
    format: str = typer.Option(
        ..., "--format", "-f", help="tank-pose-csv | pose-csv | imu-csv | nmea | rosbag"
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Output .npz trajectory file."),
    topic: str | None = typer.Option(None, help="ROS bag topic (Imu or PoseStamped)."),
    rate: float | None = typer.Option(None, help="Resample to this rate (Hz)."),
    gaps: str | None = log_options.GAPS_OPTION,
    max_gap: float | None = typer.Option(None, help="Gap threshold in s (default 5x median)."),
    invalid: str | None = log_options.INVALID_OPTION,
    duplicates: str | None = log_options.DUPLICATES_OPTION,
    columns: str | None = log_options.COLUMNS_OPTION,
    delimiter: str | None = log_options.DELIMITER_OPTION,
    angle_unit: str | None = typer.Option(None, help="pose-csv angles: rad | deg."),
    time_unit: str | None = typer.Option(None, help="CSV time unit: s | ms | us | ns."),
    length_unit: str | None = typer.Option(None, help="pose-csv positions: m | cm | mm."),
    gyro_unit: str | None = typer.Option(None, help="imu-csv gyro: rad/s | deg/s."),
    accel_unit: str | None = typer.Option(None, help="imu-csv accelerometer: m/s^2 | g."),
    heading: bool = typer.Option(True, help="nmea: yaw from HDT true heading (--no-heading: off)."),
    limit: list[str] = typer.Option([], "--limit", help=log_options.LIMIT_HELP),
    recentre: str = log_options.RECENTRE_OPTION,
) -> None:
    """Read a real log into a BaseTrajectory (IMU logs go through attitude + integration)."""
    from swell.motion import FORMATS
    from swell.report.motion import motion_summary_table

    if format not in FORMATS or format == "npz":
        fail(f"unknown format {format!r}; use one of {', '.join(f for f in FORMATS if f != 'npz')}")
    _check_out_folder(out, "--out")
    given = {
        "--topic": ("topic", topic),
        "--angle-unit": ("angle_unit", angle_unit),
        "--time-unit": ("time_unit", time_unit),
        "--length-unit": ("length_unit", length_unit),
        "--gyro-unit": ("gyro_unit", gyro_unit),
        "--accel-unit": ("accel_unit", accel_unit),
        "--max-gap": ("max_gap", max_gap),
        "--no-heading": ("heading", None if heading else False),
        "--limit": ("limits", log_options.parse_limits(limit) if limit else None),
        **log_options.policy_options(invalid, duplicates, gaps, columns, delimiter),
    }
    traj = _read_log(file, format, given, rate, log_options.check_recentre(recentre))
    path = traj.save(out)
    out_console = console(120)
    out_console.print(
        f"wrote {path} ({len(traj)} samples, ~{traj.rate:.3g} Hz, "
        f"{traj.duration:.1f} s); measured DOFs: {traj.metadata['measured_dofs']}",
        markup=False,
    )
    _print_policies(traj, out_console)
    out_console.print(motion_summary_table(traj, str(file)))


def _read_log(file: Path, format: str, given: dict, rate: float | None, recentre: str):
    """The log ``file`` as a ``BaseTrajectory``: read with the options ``given`` (each checked
    against the format's reader), its warnings printed once on stderr, an IMU log turned into a
    trajectory, resampled to ``rate`` and recentred (``--recentre``)."""
    from swell.motion import ImuSeries, read
    from swell.motion.io.plausibility import MotionDataWarning
    from swell.motion.recentre import recentre as recentred

    imu_rate = format == "imu-csv" and rate is not None  # IMU: resample the trajectory below
    reader_rate = {} if imu_rate else {"--rate": ("rate", rate)}
    options = log_options.reader_options(format, {**given, **reader_rate})
    with warnings.catch_warnings():
        # the reader records each warning in metadata["warnings"]; printed once, below
        warnings.simplefilter("ignore", MotionDataWarning)
        data = read(file, format, **options)
    for message in data.metadata.get("warnings", []):
        Console(stderr=True, highlight=False).print(
            Text("warning: ", style="yellow") + Text(message), soft_wrap=True
        )
    traj = data.to_trajectory() if isinstance(data, ImuSeries) else data
    if imu_rate:
        traj = traj.resample(rate)
    return recentred(traj, recentre)


def _print_policies(traj, out_console: Console) -> None:
    """Each policy the reader applied, and an NMEA log's sentence counts."""
    for report in traj.metadata.get("policies", []):
        out_console.print(f"  policy applied: {report}", markup=False)
    if "nmea" in traj.metadata:
        nm = traj.metadata["nmea"]
        out_console.print(
            f"  NMEA: {nm['gga_used']} GGA fixes used, {nm['hdt_used']} HDT headings; skipped "
            f"{nm['skipped']}; other sentences {nm['other_sentences']}",
            markup=False,
        )


def _check_out_folder(path: Path, flag: str) -> None:
    """Fail, naming ``flag``, if the folder ``path`` is to be written in does not exist."""
    folder = path.parent
    if not folder.is_dir():
        fail(f"{flag} {path}: folder {folder} does not exist (create it first)")


@motion_app.command("show")
@reports_errors
def show_cmd(
    file: Path = typer.Argument(..., help="A swell .npz file or a log (any --format)."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the plot to this PNG."),
    format: str | None = typer.Option(None, "--format", "-f", help=log_options.FORMAT_HELP),
    invalid: str | None = log_options.INVALID_OPTION,
    duplicates: str | None = log_options.DUPLICATES_OPTION,
    gaps: str | None = log_options.GAPS_OPTION,
    columns: str | None = log_options.COLUMNS_OPTION,
    delimiter: str | None = log_options.DELIMITER_OPTION,
    recentre: str = log_options.RECENTRE_OPTION,
) -> None:
    """Print std and dominant period per DOF, and plot position and orientation over time."""
    from swell.motion import BaseTrajectory, ImuSeries, load
    from swell.motion.recentre import recentre as recentred
    from swell.report.motion import motion_summary_table, plot_motion

    if out is not None:
        _check_out_folder(out, "--out")
    log_options.check_recentre(recentre)
    fmt = format or ("npz" if not file.exists() else log_options.guess_format(file))
    policies = log_options.policy_options(invalid, duplicates, gaps, columns, delimiter)
    if fmt == "npz":
        log_options.reader_options(fmt, policies)  # none applies: each given is refused
        data = load(file)
        traj = data.to_trajectory() if isinstance(data, ImuSeries) else data
        if not isinstance(traj, BaseTrajectory):
            fail(f"{file} holds no base trajectory")
        traj = recentred(traj, recentre)
    else:
        traj = _read_log(file, fmt, policies, None, recentre)
    out_console = console(120)
    out_console.print(
        f"{file}: {len(traj)} samples over {traj.duration:.2f} s (~{traj.rate:.3g} Hz); "
        f"source {traj.metadata.get('source')}",
        markup=False,
    )
    if fmt != "npz":
        _print_policies(traj, out_console)
    out_console.print(motion_summary_table(traj, str(file)))
    if out is not None:
        plot_motion(traj, out)
        out_console.print(f"wrote {out}", markup=False)


def register(app: typer.Typer) -> None:
    """Add the ``motion`` command group to the ``swell`` app."""
    app.add_typer(motion_app, name="motion")
