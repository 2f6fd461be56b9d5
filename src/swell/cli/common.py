"""What every ``swell`` command shares: the error policy, consoles and the progress bar.

Also: output folders (``prepare_output_folder``: a file is refused, an earlier run's folder
needs ``--force``, which clears it first) and list options that take space-separated values
unquoted (``list_options_command``).

Error policy: a ``SwellError`` (swell refused the input: a bad scenario key, an unknown robot,
an unreadable motion log...) and a missing or unreadable user-given file end the command with a
one-line ``error: MESSAGE`` on stderr and exit status 2. Anything else is a bug in swell and
surfaces as a traceback. Every command is wrapped in ``reports_errors``. Messages are printed
as plain text, never as rich markup: ``unknown key(s) ['lagg'] in [sensor]`` prints literally.
"""

from __future__ import annotations

import functools
import math
import re
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, ParamSpec, TypeVar

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.text import Text
from typer.core import TyperCommand

from swell.errors import InvalidArgumentError, SwellError

if TYPE_CHECKING:
    from swell.sim.scenario import Scenario

SCENARIO_HELP = "a shipped scenario name (see `swell scenarios`) or a .toml file"
EXIT_USAGE = 2  # a SwellError or a bad path: the user's input, not a bug
# A path the user gave that cannot be read or written: their input, not a bug.
PATH_ERRORS = (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError)

P = ParamSpec("P")
R = TypeVar("R")


def console(width: int = 160) -> Console:
    """The console a command prints its results on (stdout)."""
    return Console(width=width)


def error_message(exc: BaseException) -> str:
    """One line: the exception's message, its line breaks folded; for an ``OSError`` with a
    file name, ``strerror: filename``."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.strerror}: {exc.filename}"
    else:
        text = str(exc) or type(exc).__name__
    return re.sub(r"\s*\n\s*", " ", text.strip())


def fail(message: str) -> NoReturn:
    """Print ``error: message`` (literally, on one line) on stderr and exit with status 2."""
    line = Text("error: ", style="red") + Text(message)
    Console(stderr=True, highlight=False).print(line, soft_wrap=True)
    raise typer.Exit(EXIT_USAGE)


def reports_errors(command: Callable[P, R]) -> Callable[P, R]:
    """Wrap a command: ``SwellError`` and ``PATH_ERRORS`` -> ``fail``; anything else propagates."""

    @functools.wraps(command)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        try:
            return command(*args, **kwargs)
        except (SwellError, *PATH_ERRORS) as exc:
            fail(error_message(exc))

    return wrapper


def progress_bar(
    out: Console, label_width: int = 24, counts: bool = False, remaining: bool = False
) -> Progress:
    """A ``rich`` progress bar on ``out``: label, bar, percentage (or done/total with
    ``counts``), elapsed time (or the time remaining with ``remaining``)."""
    return Progress(
        TextColumn(f"{{task.description:<{label_width}}}"),
        BarColumn(),
        MofNCompleteColumn() if counts else TextColumn("{task.percentage:>5.1f}%"),
        TimeRemainingColumn() if remaining else TimeElapsedColumn(),
        console=out,
        transient=False,
    )


def check_seconds(value: float, option: str) -> float:
    """``value`` of ``option`` must be a positive, finite number of seconds
    (``InvalidArgumentError`` naming the option)."""
    if not (math.isfinite(value) and value > 0):
        raise InvalidArgumentError(
            f"{option} must be a positive, finite number of seconds, got {value!r}", option
        )
    return value


def scenario_with_duration(scenario: Scenario, duration: float, out: Console) -> Scenario:
    """The scenario run for ``--duration`` seconds, shorter or longer than its own
    (``Scenario.with_duration``: generated base motion is generated that long, a motion log too
    short for it is refused when the base is built). A cut ``skip`` is printed on ``out``."""
    changed = scenario.with_duration(check_seconds(duration, "--duration"))
    if changed.skip != scenario.skip:
        out.print(
            f"note: --duration {duration:g} s: the metrics leave out the first {changed.skip:g} "
            f"s (the scenario's skip of {scenario.skip:g} s, cut to 20% of the run)",
            markup=False,
        )
    return changed


# ---------------------------------------------------------------------------- output folders
OUTPUT_MARKER = ".swell-output"
"""The file swell writes in every results folder it prepares: ``--force`` clears only such a
folder (or one holding the files of an earlier swell version's run), never any other."""
RESULT_FILES = ("metrics.json", "sweep.json", "summary.json")
"""Files that mark a results folder of ``swell run``, ``swell sweep``, ``swell forecast
evaluate`` written before the marker existed."""


def is_results_folder(path: Path) -> bool:
    """Whether ``path`` is a folder swell wrote results to (its marker, or a result file)."""
    return any((path / name).is_file() for name in (OUTPUT_MARKER, *RESULT_FILES))


def check_output_folder(out: Path, force: bool, option: str = "--out") -> None:
    """Refuse, before anything runs, an ``out`` that is a file, and an existing folder that is
    not empty unless ``force`` (then only a results folder swell wrote, and not the current
    folder or one above it, since ``prepare_output_folder`` will clear it).
    ``InvalidArgumentError`` naming ``option``."""
    if out.exists() and not out.is_dir():
        raise InvalidArgumentError(
            f"{option} {out}: is a file; give a folder for the results (it will be created)",
            option,
        )
    if not (out.is_dir() and any(out.iterdir())):
        return
    if not force:
        raise InvalidArgumentError(
            f"{option} {out}: the folder exists and is not empty (an earlier run's results "
            "would mix with these); give --force to clear it first, or a new folder",
            option,
        )
    resolved, here = out.resolve(), Path.cwd().resolve()
    if resolved == here or resolved in here.parents or not is_results_folder(out):
        raise InvalidArgumentError(
            f"{option} {out}: --force clears only a results folder swell wrote (with "
            f"{OUTPUT_MARKER} or {', '.join(RESULT_FILES)} in it), and not the current folder "
            "or one above it; give a new folder",
            option,
        )


def prepare_output_folder(out: Path, force: bool, option: str = "--out") -> Path:
    """Make ``out`` ready for the results, just before they are written: checked again
    (``check_output_folder``), cleared if ``force`` and not empty, created with its parents and
    marked as a results folder (``OUTPUT_MARKER``). Returns ``out``."""
    check_output_folder(out, force, option)
    if out.is_dir() and any(out.iterdir()):
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / OUTPUT_MARKER).write_text("results written by swell; `--force` may clear this folder\n")
    return out


# ---------------------------------------------------------------------------- list options
def split_list(values: list[str] | str | None, separators: str = r"[\s,]+") -> list[str]:
    """The items of a list option, however typed: quoted (``"a b"``), unquoted (``a b``, which
    :class:`ListOptionsCommand` joins), repeated, or comma-separated where items hold no comma
    (``separators``)."""
    if values is None:
        return []
    items = [values] if isinstance(values, str) else values
    return [part for v in items for part in re.split(separators, v.strip()) if part]


def list_options_command(*names: str) -> type[TyperCommand]:
    """A command class whose options ``names`` take space-separated values unquoted: in
    ``--models arma:10,0 last --leads 1 2`` the words after an option up to the next one that
    starts with ``-`` (or ``--``) are joined with spaces into its one value. A positional
    argument after such an option is taken as a value too: give it before the option."""

    class ListOptionsCommand(TyperCommand):
        list_options = frozenset(names)

        def parse_args(self, ctx, args: list[str]) -> list[str]:
            return super().parse_args(ctx, join_list_values(args, self.list_options))

    return ListOptionsCommand


def join_list_values(args: list[str], names: frozenset[str] | set[str]) -> list[str]:
    """``args`` with the words that follow a list option (one of ``names``) joined into its
    value (see :func:`list_options_command`)."""
    out: list[str] = []
    i = 0
    while i < len(args):
        token = args[i]
        i += 1
        if token == "--":
            out += args[i - 1 :]
            break
        name, eq, first = token.partition("=")
        if name not in names:
            out.append(token)
            continue
        words = [first] if eq else []
        while i < len(args) and not args[i].startswith("-"):
            words.append(args[i])
            i += 1
        out += [name, " ".join(words)] if words else [token]
    return out
