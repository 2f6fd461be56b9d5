"""``swell forecast``: evaluate base-motion forecasters on a log or on generated motion."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.console import Console

from swell.cli import log_options
from swell.cli.common import (
    check_output_folder,
    list_options_command,
    prepare_output_folder,
    progress_bar,
    reports_errors,
    split_list,
)
from swell.errors import InvalidArgumentError

forecast_app = typer.Typer(
    help="Base-motion forecasting (thesis Chapter 3): rolling-origin evaluation.",
    no_args_is_help=True,
)

DEFAULT_MODELS = "arma:40,0 arma:40,1 fourier:5 fourier:10 gp:matern gp:prq last"
DEFAULT_RATE = 50.0  # Hz, of generated motion (the thesis's AUV IMU)
RATE_HELP = (
    f"Sample rate (Hz, > 0): of the generated motion (default {DEFAULT_RATE:g}), or to resample "
    "--data to."
)
MODELS_HELP = (
    f"Model specs, space separated (quoted or not) or repeated (default: '{DEFAULT_MODELS}')."
)
LEADS_HELP = (
    "Leads in seconds, space/comma separated or repeated (default: the thesis's 0.02, 0.2, "
    "0.6 ... 5, those the sample rate resolves). A lead that is not a whole number of samples "
    "is evaluated and labelled at the nearest one, with a warning; one under half a sample is "
    "refused."
)
DOFS_HELP = "DOFs, comma or space separated: x y z roll pitch yaw (default: the measured ones)."
CAL_PER_LEAD_HELP = "Calibration errors kept per lead length (0: keep every error)."
CAL_DECORRELATION_HELP = (
    "Lead fraction after which errors count as independent (0: no small-sample widening)."
)


def _split_specs(values: list[str] | None, default: str) -> list[str]:
    """Model specs are separated by spaces only (``arma:10,0`` holds a comma)."""
    return split_list(values or [default], r"\s+")


def _split_leads(values: list[str] | None) -> list[float] | None:
    if not values:
        return None
    out: list[float] = []
    for s in split_list(values):
        try:
            lead = float(s)
        except ValueError:
            lead = math.nan
        if not (math.isfinite(lead) and lead > 0):
            raise InvalidArgumentError(
                f"--leads: {s!r} is not a positive, finite number of seconds", "--leads"
            )
        out.append(lead)
    return out


def _check_positive(value: float, option: str, unit: str) -> None:
    if not (math.isfinite(value) and value > 0):
        raise InvalidArgumentError(
            f"{option} must be a positive, finite number ({unit}), got {value!r}", option
        )


def _window(traj, start: float | None, end: float | None):
    """The part of ``traj`` from ``--start`` to ``--end`` (seconds from its first sample), both
    inside the data: a window past the data is refused, never cut to fit."""
    length = float(traj.t[-1] - traj.t[0])
    for value, option in ((start, "--start"), (end, "--end")):
        if value is None:
            continue
        if not (math.isfinite(value) and 0 <= value <= length):
            raise InvalidArgumentError(
                f"{option} {value:g} s is outside the data, which runs from 0 to {length:.6g} s "
                "(seconds from its first sample)",
                option,
            )
    lo = 0.0 if start is None else start
    hi = length if end is None else end
    if hi <= lo:
        raise InvalidArgumentError(f"--end ({hi:g} s) must come after --start ({lo:g} s)", "--end")
    return traj.slice(traj.t[0] + lo, traj.t[0] + hi)


# evaluate_trajectory's argument names -> the options that set them
_OPTIONS = {
    "leads": "--leads",
    "dofs": "--dofs",
    "stride": "--stride",
    "rate": "--rate",
    "gp_refit_every": "--gp-refit-every",
    "gp_fit_window": "--gp-fit-window",
    "gp_restarts": "--gp-restarts",
    "cal_memory": "--cal-memory",
    "cal_per_lead": "--cal-per-lead",
    "per_lead": "--cal-per-lead",
    "memory": "--cal-memory",
    "min_count": "--cal-memory",
    "decorrelation": "--cal-decorrelation",
    "cal_decorrelation": "--cal-decorrelation",
}


@forecast_app.command("evaluate", cls=list_options_command("--models", "--leads", "--dofs"))
@reports_errors
def evaluate_cmd(
    data: Path | None = typer.Option(None, "--data", help="Base-motion file to evaluate on."),
    format: str | None = typer.Option(None, "--format", help=log_options.FORMAT_HELP),
    invalid: str | None = log_options.INVALID_OPTION,
    duplicates: str | None = log_options.DUPLICATES_OPTION,
    gaps: str | None = log_options.GAPS_OPTION,
    columns: str | None = log_options.COLUMNS_OPTION,
    delimiter: str | None = log_options.DELIMITER_OPTION,
    preset: str | None = typer.Option(None, help="Generate motion instead: antarctic_auv or spir."),
    duration: float = typer.Option(60.0, "--duration", help="Generated duration (s)."),
    rate: float | None = typer.Option(None, "--rate", help=RATE_HELP),
    seed: int = typer.Option(0, "--seed", help="Seed of the generated motion."),
    models: list[str] | None = typer.Option(None, "--models", help=MODELS_HELP),
    leads: list[str] | None = typer.Option(None, "--leads", help=LEADS_HELP),
    dofs: list[str] | None = typer.Option(None, "--dofs", help=DOFS_HELP),
    out: Path = typer.Option(
        Path("runs/forecast_eval"), "--out", help="Output folder (a new one, or --force)."
    ),
    force: bool = typer.Option(False, "--force", help="clear an earlier evaluation's --out first"),
    stride: int = typer.Option(1, "--stride", help="Samples between forecast origins."),
    gp_refit_every: int = typer.Option(
        1000, "--gp-refit-every", help="Refit GP hyperparameters every K origins."
    ),
    gp_fit_window: int = typer.Option(
        300, "--gp-fit-window", help="Samples per GP hyperparameter fit (thesis: 600)."
    ),
    gp_restarts: int = typer.Option(1, "--gp-restarts", help="Random restarts per GP fit."),
    cal_memory: int = typer.Option(500, "--cal-memory", help="Calibration error slots per lead."),
    cal_per_lead: float = typer.Option(50.0, "--cal-per-lead", help=CAL_PER_LEAD_HELP),
    cal_decorrelation: float = typer.Option(
        0.15, "--cal-decorrelation", help=CAL_DECORRELATION_HELP
    ),
    start: float | None = typer.Option(None, "--start", help="Use data from this time (s)."),
    end: float | None = typer.Option(None, "--end", help="Use data up to this time (s)."),
) -> None:
    """Rolling-origin evaluation: Theil's U, sigma_SE, 95% coverage (raw and calibrated)."""
    from swell.forecast.evaluate import THESIS_LEADS, evaluate_trajectory, warmup_samples
    from swell.forecast.outputs import write_all
    from swell.forecast.specs import parse_spec

    console = Console(stderr=True)
    specs = _split_specs(models, DEFAULT_MODELS)
    for spec in specs:
        parse_spec(spec)  # a bad spec is an error before anything runs
    lead_list = _split_leads(leads)
    if rate is not None:
        _check_positive(rate, "--rate", "Hz")
    if (data is None) == (preset is None):
        raise InvalidArgumentError("give exactly one of --data FILE or --preset NAME", "--data")
    policies = log_options.policy_options(invalid, duplicates, gaps, columns, delimiter)
    given = [flag for flag, (_, value) in policies.items() if value is not None]
    if given and data is None:
        raise InvalidArgumentError(f"{given[0]} applies to --data (a log), not --preset", given[0])
    check_output_folder(out, force)  # the arguments first, then the folder, then the work
    import swell.motion as motion

    if preset is not None:
        if preset not in motion.PRESETS:
            raise InvalidArgumentError(
                f"--preset: unknown sea-state preset {preset!r}; presets: {sorted(motion.PRESETS)}",
                "--preset",
            )
        _check_positive(duration, "--duration", "seconds")
        traj = motion.generate(preset, duration, DEFAULT_RATE if rate is None else rate, seed)
        resample = None
    else:
        if not data.exists():
            raise InvalidArgumentError(f"--data: no such file or directory: {data}", "--data")
        fmt = format or log_options.guess_format(data)
        options = log_options.reader_options(fmt, policies)
        traj = motion.read(data, fmt, **options)
        if not isinstance(traj, motion.BaseTrajectory):
            traj = motion.imu_to_trajectory(traj)
        resample = rate
    if start is not None or end is not None:
        traj = _window(traj, start, end)
    dof_list = split_list(dofs) or None
    n_dofs = len(dof_list) if dof_list else len(traj.metadata.get("measured_dofs", [1] * 6))
    r = resample or traj.rate
    n_samples = int(round(traj.duration * r)) + 1
    warm = max(warmup_samples(s, None, gp_fit_window) for s in specs)
    longest = max(lead_list) if lead_list else THESIS_LEADS[-1]
    total = len(specs) * n_dofs * max(n_samples - int(longest * r), warm)
    # the bar starts with the first model run, after every up-front check of the library: a
    # refused input is the one error line, not a bar at 0% and then the error
    prog = progress_bar(console, label_width=17, remaining=True)
    task = prog.add_task("forecast evaluate", total=total)

    def advance(k: int) -> None:
        if not prog.live.is_started:
            prog.start()
        prog.advance(task, k)

    try:
        res = evaluate_trajectory(
            traj,
            specs,
            lead_list,
            dofs=dof_list,
            rate=resample,
            stride=stride,
            gp_refit_every=gp_refit_every,
            gp_fit_window=gp_fit_window,
            gp_restarts=gp_restarts,
            cal_memory=cal_memory,
            cal_per_lead=cal_per_lead or None,
            cal_decorrelation=cal_decorrelation,
            progress=advance,
        )
        prog.update(task, completed=total)
    except InvalidArgumentError as exc:
        option = _OPTIONS.get(exc.name)
        if option is None:
            raise
        raise InvalidArgumentError(f"{option}: {exc}", option) from exc
    finally:
        if prog.live.is_started:
            prog.stop()
    for note in res.meta["notes"]:
        console.print(f"warning: {note}", markup=False, highlight=False, soft_wrap=True)
    paths = write_all(res, prepare_output_folder(out, force))
    console.print(res.summary(_summary_leads(res.leads)), markup=False)
    console.print(f"wrote {len(paths)} files to {out}/", markup=False)


SUMMARY_LEADS = 4  # leads in the console summary (every one is in the files)


def _summary_leads(leads) -> list[float]:
    """The evaluated leads the console summary shows: all of them, or ``SUMMARY_LEADS`` spread
    from the shortest to the longest."""
    leads = [float(v) for v in leads]
    if len(leads) <= SUMMARY_LEADS:
        return leads
    picks = {round(i * (len(leads) - 1) / (SUMMARY_LEADS - 1)) for i in range(SUMMARY_LEADS)}
    return [leads[i] for i in sorted(picks)]


def register(app: typer.Typer) -> None:
    """Add the ``forecast`` command group to the ``swell`` app."""
    app.add_typer(forecast_app, name="forecast")
