"""A diagnostic for PJTM's gravity prediction (Section 5.3.2): a base that tilts far and slowly.

On the ``spir`` preset the base tilts 2-3 degrees, so the predicted change of gravity torque is
under 1 N m; this check gives the gravity term every chance: 10 degrees of roll (period 6 s) and
6 degrees of pitch (period 9 s), and runs PJTM at L = 10, 20, 30 with both signs of Delta tau_g
(``gravity_sign``, see ``swell.control.pjtm``) next to WLN and PJTM L = 0.

    python scripts/ch5_tilt_check.py runs/ch5_tilt     # writes base.npz and ch5_pjtm_tilt.toml
    swell run runs/ch5_tilt/ch5_pjtm_tilt.toml --out runs/ch5_tilt/out
"""

from __future__ import annotations

import sys
from importlib import resources
from pathlib import Path

import numpy as np

from swell.motion import BaseTrajectory


def main(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    t = np.arange(0.0, 25.0 + 1e-9, 0.005)
    rpy = np.stack(
        [
            np.deg2rad(10.0) * np.sin(2 * np.pi * t / 6.0),
            np.deg2rad(6.0) * np.sin(2 * np.pi * t / 9.0 + 1.0),
            np.zeros_like(t),
        ],
        axis=1,
    )
    base = BaseTrajectory.from_poses(t, np.zeros((t.size, 3)), rpy, orientation_format="rpy")
    base.save(folder / "base.npz")
    text = resources.files("swell.sim.scenarios").joinpath("ch5_pjtm.toml").read_text()
    text = text.replace('name = "ch5_pjtm"', 'name = "ch5_pjtm_tilt"')
    text = text.replace(
        'kind = "preset"\npreset = "spir"\nseed = 1',
        f'kind = "file"\nfile = "{(folder / "base.npz").resolve()}"\nformat = "npz"\n'
        'recentre = "none"  # generated in the world frame: keep it',
    )
    for old, new in (
        ("duration = 30.0           # controlled", "duration = 20.0           # controlled"),
        ("duration = 26.0           # s along", "duration = 16.0           # s along"),
        ("duration = 30.0          # the whole", "duration = 20.0          # the whole"),
    ):
        if old not in text:
            raise SystemExit(f"ch5_pjtm.toml changed: cannot find {old!r}")
        text = text.replace(old, new)
    for L in (10, 20, 30):
        text += (
            f'\n[[methods]]\nname = "pjtm_L{L}_follow"\ncontroller = "pjtm"\nhorizon = {L}\n'
            f'gamma = 0.5\ngravity_sign = -1\nlabel = "PJTM (L = {L}, gravity_sign -1)"\n'
        )
    (folder / "ch5_pjtm_tilt.toml").write_text(text)
    print(f"wrote {folder / 'base.npz'} and {folder / 'ch5_pjtm_tilt.toml'}")


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "runs/ch5_tilt"))
