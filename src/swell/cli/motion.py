"""``swell motion``: generate, import and inspect base motion.

- ``swell motion generate --preset antarctic_auv --duration 60 --rate 100 --seed 1 --out FILE``
- ``swell motion import FILE --format tank-pose-csv|pose-csv|imu-csv|nmea|rosbag [--topic T]
  --out FILE``
- ``swell motion show FILE [--out PNG]``: summary (std and dominant period per DOF) and a plot
  of position and orientation over time (like Fig. 4.5 of the thesis).

Output files are ``BaseTrajectory`` ``.npz`` files (format in :mod:`swell.motion.trajectory`).
"""

from __future__ import annotations

from pathlib import Path

import typer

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
    gaps: str = typer.Option("error", help="Gap policy: error | interpolate | keep."),
    max_gap: float | None = typer.Option(None, help="Gap threshold in s (default 5x median)."),
    angle_unit: str | None = typer.Option(None, help="pose-csv angles: rad | deg."),
    time_unit: str | None = typer.Option(None, help="CSV time unit: s | ms | us | ns."),
) -> None:
    """Read a real log into a BaseTrajectory (IMU logs go through attitude + integration)."""
    from swell.motion import FORMATS, ImuSeries, read
    from swell.report.motion import motion_summary_table

    if format not in FORMATS or format == "npz":
        fail(f"unknown format {format!r}; use one of {', '.join(f for f in FORMATS if f != 'npz')}")
    options: dict = {"gaps": gaps, "max_gap": max_gap}
    if topic is not None:
        if format != "rosbag":
            fail("--topic only applies to --format rosbag")
        options["topic"] = topic
    if rate is not None:
        options["rate"] = rate
    if angle_unit is not None:
        options["angle_unit"] = angle_unit
    if time_unit is not None:
        options["time_unit"] = time_unit
    data = read(file, format, **options)
    if isinstance(data, ImuSeries):
        traj = data.to_trajectory()
        if rate is not None:
            traj = traj.resample(rate)
    else:
        traj = data
    path = traj.save(out)
    out_console = console(120)
    out_console.print(
        f"wrote {path} ({len(traj)} samples, ~{traj.rate:.3g} Hz, "
        f"{traj.duration:.1f} s); measured DOFs: {traj.metadata['measured_dofs']}",
        markup=False,
    )
    for report in traj.metadata.get("policies", []):
        out_console.print(f"  policy applied: {report}", markup=False)
    if "nmea" in traj.metadata:
        nm = traj.metadata["nmea"]
        out_console.print(
            f"  NMEA: {nm['gga_used']} GGA fixes used; skipped {nm['skipped']}; "
            f"other sentences {nm['other_sentences']}",
            markup=False,
        )
    out_console.print(motion_summary_table(traj, str(file)))


@motion_app.command("show")
@reports_errors
def show_cmd(
    file: Path = typer.Argument(..., help="A swell .npz trajectory file."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the plot to this PNG."),
) -> None:
    """Print std and dominant period per DOF, and plot position and orientation over time."""
    from swell.motion import BaseTrajectory, ImuSeries, load
    from swell.report.motion import motion_summary_table, plot_motion

    data = load(file)
    traj = data.to_trajectory() if isinstance(data, ImuSeries) else data
    if not isinstance(traj, BaseTrajectory):
        fail(f"{file} holds no base trajectory")
    out_console = console(120)
    out_console.print(
        f"{file}: {len(traj)} samples over {traj.duration:.2f} s (~{traj.rate:.3g} Hz); "
        f"source {traj.metadata.get('source')}",
        markup=False,
    )
    out_console.print(motion_summary_table(traj, str(file)))
    if out is not None:
        plot_motion(traj, out)
        out_console.print(f"wrote {out}", markup=False)


def register(app: typer.Typer) -> None:
    """Add the ``motion`` command group to the ``swell`` app."""
    app.add_typer(motion_app, name="motion")
