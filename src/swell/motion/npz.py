"""swell's ``.npz`` motion files: the container ``BaseTrajectory`` and ``ImuSeries`` share.

A file is an uncompressed NumPy ``.npz`` holding the object's arrays, a string ``format``
(``"swell.BaseTrajectory"``, ``"swell.ImuSeries"``), an int ``version``, and JSON strings
``units_json`` (the units of every array) and ``metadata_json``. No pickles. Each class's
docstring lists its arrays.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np

from swell.errors import MotionDataError

__all__ = ["read_npz", "write_npz"]


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if dataclasses.is_dataclass(obj):
        return dataclasses.asdict(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot store {type(obj).__name__} in motion metadata")


def write_npz(
    path: str | Path,
    file_format: str,
    version: int,
    units: dict[str, str],
    metadata: dict,
    arrays: dict[str, np.ndarray],
) -> Path:
    """Write ``arrays`` and the header fields to ``path``; ``.npz`` is appended to a path without
    that suffix (``motion.v2`` -> ``motion.v2.npz``). Returns the path written."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    np.savez(
        path,
        format=np.array(file_format),
        version=np.array(version),
        **arrays,
        units_json=np.array(json.dumps(units)),
        metadata_json=np.array(json.dumps(metadata, default=_json_default)),
    )
    return path


def read_npz(
    path: str | Path, file_format: str, version: int, units: dict[str, str]
) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the metadata of a file written by :func:`write_npz`.

    Raises :class:`~swell.errors.MotionDataError` if the file is not of ``file_format``, has a
    newer version than ``version`` or records other units than ``units``.
    """
    path = Path(path)
    with np.load(path, allow_pickle=False) as data:
        fmt = str(data["format"]) if "format" in data else None
        if fmt != file_format:
            raise MotionDataError(
                f"{path} is not a {file_format} file (format = {fmt!r})", source=str(path)
            )
        found = int(data["version"])
        if found > version:
            raise MotionDataError(
                f"{path} has format version {found}, newer than supported {version}",
                source=str(path),
            )
        recorded = json.loads(str(data["units_json"]))
        if recorded != units:
            raise MotionDataError(
                f"{path} records units {recorded}, expected {units}", source=str(path)
            )
        header = ("format", "version", "units_json", "metadata_json")
        arrays = {k: data[k] for k in data.files if k not in header}
        return arrays, json.loads(str(data["metadata_json"]))
