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
from typing import TYPE_CHECKING

import numpy as np
import typer
from rich.console import Console
from rich.table import Table

if TYPE_CHECKING:
    from swell.motion import BaseTrajectory

motion_app = typer.Typer(
    name="motion",
    help="Base motion: synthetic sea states, readers for real logs, summaries and plots.",
    no_args_is_help=True,
)


def _console() -> Console:
    return Console(width=120)


def _fail(message: str) -> None:
    _console().print(f"[red]error:[/red] {message}")
    raise typer.Exit(code=2)


def summary_table(trajectory: BaseTrajectory, title: str) -> Table:
    """Std (mm / deg) and dominant period per DOF, marking DOFs the source does not measure."""
    from swell.motion.summary import summarize

    table = Table(title=title)
    for column in ("DOF", "std", "dominant period s", "wave-band (1-25 s) period s", "measured"):
        table.add_column(column)
    for name, row in summarize(trajectory).items():
        linear = name in ("x", "y", "z")
        std = row["std"] * (1000.0 if linear else 180.0 / np.pi)
        unit = "mm" if linear else "deg"
        period = row["dominant_period"]
        if not np.isfinite(period):
            period_text = "-"
        elif row["record_limited"]:
            period_text = f">= {period:.0f} (drift/trend)"
        else:
            period_text = f"{period:.3f}"
        table.add_row(
            name,
            f"{std:.3f} {unit}",
            period_text,
            "-" if not np.isfinite(row["wave_band_period"]) else f"{row['wave_band_period']:.3f}",
            "yes" if row["measured"] else "no",
        )
    return table


def plot_trajectory(trajectory: BaseTrajectory, out: Path) -> Path:
    """Position (mm) and orientation (deg) over time in two panels, saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = trajectory.t
    fig, (ax_p, ax_o) = plt.subplots(2, 1, sharex=True, figsize=(9, 5.5))
    for j, name in enumerate(("x", "y", "z")):
        ax_p.plot(t, 1000.0 * trajectory.position[:, j], lw=0.9, label=name)
    for j, name in enumerate(("roll", "pitch", "yaw")):
        ax_o.plot(t, np.degrees(trajectory.euler[:, j]), lw=0.9, label=name)
    ax_p.set_ylabel("position (mm)")
    ax_o.set_ylabel("orientation (deg)")
    ax_o.set_xlabel("time (s)")
    for ax in (ax_p, ax_o):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", ncol=3, fontsize=8)
    fig.suptitle(str(trajectory.metadata.get("source", "base motion")), fontsize=9)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out


@motion_app.command("generate")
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

    if preset in PRESETS:
        config = preset
    elif Path(preset).suffix == ".toml" and Path(preset).exists():
        config = load_sea_state(preset)
    else:
        _fail(f"unknown preset {preset!r}; available: {', '.join(sorted(PRESETS))} or a .toml")
    try:
        traj = generate(config, duration=duration, rate=rate, seed=seed)
    except ValueError as exc:
        _fail(str(exc))
    path = traj.save(out)
    console = _console()
    console.print(f"wrote {path} ({len(traj)} samples at {rate:g} Hz)")
    if imu_csv is not None:
        imu = synthesize_imu(
            traj, rate=imu_rate, noise=ImuNoise.consumer_mems() if imu_noise else None, seed=seed
        )
        write_imu_csv(imu, imu_csv)
        console.print(f"wrote {imu_csv} ({len(imu)} IMU samples at {imu_rate:g} Hz)")
    console.print(summary_table(traj, f"{traj.metadata.get('preset')} seed {seed}"))


@motion_app.command("import")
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

    if format not in FORMATS or format == "npz":
        _fail(
            f"unknown format {format!r}; use one of {', '.join(f for f in FORMATS if f != 'npz')}"
        )
    options: dict = {"gaps": gaps, "max_gap": max_gap}
    if topic is not None:
        if format != "rosbag":
            _fail("--topic only applies to --format rosbag")
        options["topic"] = topic
    if rate is not None:
        options["rate"] = rate
    if angle_unit is not None:
        options["angle_unit"] = angle_unit
    if time_unit is not None:
        options["time_unit"] = time_unit
    try:
        data = read(file, format, **options)
        if isinstance(data, ImuSeries):
            traj = data.to_trajectory()
            if rate is not None:
                traj = traj.resample(rate)
        else:
            traj = data
    except (ValueError, FileNotFoundError) as exc:
        _fail(str(exc))
    path = traj.save(out)
    console = _console()
    console.print(
        f"wrote {path} ({len(traj)} samples, ~{traj.rate:.3g} Hz, "
        f"{traj.duration:.1f} s); measured DOFs: {traj.metadata['measured_dofs']}"
    )
    for report in traj.metadata.get("policies", []):
        console.print(f"  policy applied: {report}")
    if "nmea" in traj.metadata:
        nm = traj.metadata["nmea"]
        console.print(
            f"  NMEA: {nm['gga_used']} GGA fixes used; skipped {nm['skipped']}; "
            f"other sentences {nm['other_sentences']}"
        )
    console.print(summary_table(traj, str(file)))


@motion_app.command("show")
def show_cmd(
    file: Path = typer.Argument(..., help="A swell .npz trajectory file."),
    out: Path | None = typer.Option(None, "--out", "-o", help="Write the plot to this PNG."),
) -> None:
    """Print std and dominant period per DOF, and plot position and orientation over time."""
    from swell.motion import BaseTrajectory, ImuSeries, load

    try:
        data = load(file)
    except (ValueError, FileNotFoundError, OSError) as exc:
        _fail(str(exc))
    traj = data.to_trajectory() if isinstance(data, ImuSeries) else data
    if not isinstance(traj, BaseTrajectory):
        _fail(f"{file} holds no base trajectory")
    console = _console()
    console.print(
        f"{file}: {len(traj)} samples over {traj.duration:.2f} s (~{traj.rate:.3g} Hz); "
        f"source {traj.metadata.get('source')}"
    )
    console.print(summary_table(traj, str(file)))
    if out is not None:
        plot_trajectory(traj, out)
        console.print(f"wrote {out}")


def register(app: typer.Typer) -> None:
    """Add the ``motion`` command group to the ``swell`` app."""
    app.add_typer(motion_app, name="motion")
