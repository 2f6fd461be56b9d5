"""Parts the readers share: the CSV table parser, time units, the invalid / duplicate / gap
policies applied in the same order by every reader (each report appended to ``policies``)."""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np

from swell.errors import InvalidArgumentError, MotionDataError
from swell.motion.validation import handle_gaps, handle_invalid, require_increasing

TimeUnit = Literal["s", "ms", "us", "ns"]
TimeOrigin = Literal["first", "absolute"]
TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}
LENGTH_UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}


def read_table(
    path: Path, wanted: Mapping[str, str], delimiter: str = ","
) -> tuple[dict[str, np.ndarray], np.ndarray, int]:
    """Parse the CSV columns in ``wanted`` (name -> column) to float arrays, cells separated by
    ``delimiter`` (one character: ``","``, ``";"``, ``"\\t"``...).

    Returns the arrays, the 1-based file line of each row and the count of blank lines skipped.
    Empty cells become NaN (handled by the ``invalid`` policy); non-numeric cells raise.
    """
    check_delimiter(delimiter)
    if not path.exists():
        raise FileNotFoundError(f"{path}: no such file")
    reader = csv.reader(io.StringIO(decode_text(path), newline=""), delimiter=delimiter)
    records = _records(path, reader)
    header = None
    for _, header in records:
        if any(cell.strip() for cell in header):
            break
    else:
        header = None
    if header is None:
        raise MotionDataError(f"{path}: file is empty (no header, no data)", source=str(path))
    header = [h.strip() for h in header]
    missing = [col for col in wanted.values() if col not in header]
    if missing:
        raise MotionDataError(
            f"{path}: missing column(s) {missing}; the file has {header[:20]}. "
            + _delimiter_hint(header, delimiter),
            source=str(path),
        )
    index = {name: header.index(col) for name, col in wanted.items()}
    values: dict[str, list[float]] = {name: [] for name in wanted}
    rows: list[int] = []
    blank = 0
    for line_no, record in records:
        if not any(cell.strip() for cell in record):
            blank += 1
            continue
        for name, j in index.items():
            cell = record[j].strip() if j < len(record) else ""
            if cell == "" or cell.lower() in ("nan", "na", "null"):
                values[name].append(np.nan)
                continue
            try:
                values[name].append(float(cell))
            except ValueError:
                raise MotionDataError(
                    f"{path}: row {line_no}, column '{wanted[name]}': cannot read "
                    f"{cell[:40]!r} as a number",
                    source=str(path),
                    row=line_no,
                ) from None
        rows.append(line_no)
    if not rows:
        raise MotionDataError(f"{path}: no data rows after the header", source=str(path))
    return (
        {k: np.asarray(v, dtype=float) for k, v in values.items()},
        np.asarray(rows, dtype=int),
        blank,
    )


CSV_DELIMITERS = (",", ";", "\t", "|", " ")
"""The delimiters a header is tried with when its columns are not found (for the hint)."""


def check_delimiter(delimiter: object) -> None:
    """``delimiter`` must be one character that cannot be part of a number or a quote
    (``InvalidArgumentError`` naming ``delimiter``)."""
    bad = (
        not isinstance(delimiter, str)
        or len(delimiter) != 1
        or delimiter.isalnum()
        or delimiter in "\"'.+-\r\n"
    )
    if bad:
        raise InvalidArgumentError(
            f"delimiter must be one character that is not a letter, digit, sign, point, quote "
            f"or line break (e.g. ',', ';', '\\t'), got {delimiter!r}",
            name="delimiter",
        )


def _delimiter_hint(header: list[str], delimiter: str) -> str:
    """What to pass: the delimiter that splits a one-cell header into columns, if one does;
    else a column mapping."""
    if len(header) == 1:
        for other in CSV_DELIMITERS:
            if other != delimiter and len(header[0].split(other)) > 1:
                return (
                    f"The header is one cell with {other!r} in it: the file looks "
                    f"{other!r}-delimited; pass delimiter={other!r} (--delimiter '{other}')."
                )
    return (
        "Pass a column mapping (columns={...}, --columns t=time,x=pos_x) naming the file's "
        f"columns, or the delimiter if it is not {delimiter!r}."
    )


def decode_text(path: Path) -> str:
    """The file's text (UTF-8, a byte-order mark skipped); a file that is not text (binary, or
    another encoding) raises, naming the file, the row and the byte."""
    data = path.read_bytes()
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        row = data[: exc.start].count(b"\n") + 1
        raise MotionDataError(
            f"{path}: row {row}: byte 0x{data[exc.start]:02x} at offset {exc.start} is not "
            "UTF-8 text; is this a binary file, or a log in another format?",
            source=str(path),
            row=row,
        ) from None


def _records(path: Path, reader: Any) -> Iterator[tuple[int, list[str]]]:
    """``(line number, cells)`` of each record of a ``csv.reader``; a ``csv.Error`` (a field
    over the size limit, say) becomes a :class:`MotionDataError` naming the file and line."""
    while True:
        try:
            record = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            line = reader.line_num + 1
            raise MotionDataError(
                f"{path}: row {line}: not a readable CSV line ({exc})", source=str(path), row=line
            ) from None
        yield reader.line_num, record


def time_seconds(t_raw: np.ndarray, unit: str, origin: str) -> tuple[np.ndarray, dict]:
    """Timestamps in ``unit`` -> seconds from the first finite one (``origin="first"``) or as
    given (``"absolute"``), and the conversion record for metadata."""
    if unit not in TIME_UNITS:
        raise InvalidArgumentError(
            f"time_unit must be one of {sorted(TIME_UNITS)}, got {unit!r}", name="time_unit"
        )
    if origin not in ("first", "absolute"):
        raise InvalidArgumentError(
            f"time_origin must be 'first' or 'absolute', got {origin!r}", name="time_origin"
        )
    finite = t_raw[np.isfinite(t_raw)]
    t0 = float(finite[0]) if (origin == "first" and finite.size) else 0.0
    t = (t_raw - t0) * TIME_UNITS[unit]
    return t, {
        "time": f"{unit} -> s, origin {'first sample' if origin == 'first' else 'as given'}",
        "t0_raw": t0,
    }


def check_time_order(
    t: np.ndarray,
    rows: np.ndarray,
    duplicates: str,
    source: str,
    policies: list,
    *arrays: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Apply the ``duplicates`` policy to ``t`` (raises on time going backwards), appending its
    report to ``policies``; returns ``t``, ``rows`` and each of ``arrays`` with the kept rows."""
    keep, report = require_increasing(t, rows=rows, duplicates=duplicates, source=source)
    if report is not None:
        policies.append(report)
    return tuple(a[keep] for a in (t, rows, *arrays))


def clean_samples(
    t: np.ndarray,
    values: np.ndarray,
    names: list[str],
    rows: np.ndarray,
    source: str,
    policies: list,
    invalid: str = "error",
    duplicates: str = "error",
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The ``invalid`` policy (NaN/inf in a column ``names[j]``), then the ``duplicates`` policy
    on the times; reports go to ``policies``. Returns the kept ``t``, ``values`` and ``rows``."""
    t, values, rows, report = handle_invalid(t, values, names, invalid, rows, source)
    if report:
        policies.append(report)
    t, rows, values = check_time_order(t, rows, duplicates, source, policies, values)
    return t, values, rows


def fill_gaps(
    t: np.ndarray,
    values: np.ndarray,
    max_gap: float | None,
    gaps: str,
    rows: np.ndarray,
    source: str,
    policies: list,
) -> tuple[np.ndarray, np.ndarray]:
    """The ``gaps`` policy (see :func:`~swell.motion.validation.handle_gaps`), its report
    appended to ``policies``."""
    t, values, report = handle_gaps(t, values, max_gap, gaps, rows, source)
    if report:
        policies.append(report)
    return t, values
