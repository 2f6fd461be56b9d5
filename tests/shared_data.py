"""Where the real logs of ``../shared/data`` are, for tests (the project ships none of them).

Looked up in order: ``$SWELL_SHARED_DATA``; ``shared/data`` beside the repository (the layout
of the development machine); ``/work/shared/data`` (where CI's fresh clone finds it on that
machine). Tests that need the data are skipped, saying so, only if none exists.
"""

from __future__ import annotations

import os
from pathlib import Path


def find_shared_data() -> Path:
    candidates = []
    if os.environ.get("SWELL_SHARED_DATA"):
        candidates.append(Path(os.environ["SWELL_SHARED_DATA"]))
    candidates += [
        Path(__file__).resolve().parents[2] / "shared" / "data",
        Path("/work/shared/data"),
    ]
    for path in candidates:
        if (path / "tank_platform_pose.csv").is_file():
            return path
    return candidates[0]


DATA = find_shared_data()
