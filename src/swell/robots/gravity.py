"""Gravity: the one world-frame gravity vector every controller and plant defaults to.

``STANDARD_GRAVITY`` = [0, 0, -9.81] m/s^2 in the world frame (z up), the value the thesis's
simulations and every shipped scenario's dynamics use. It is read-only: a controller or plant
that keeps a gravity vector keeps its own copy (``check_vector`` returns one), so no caller can
change another's gravity by writing into it.

(``swell.motion`` converts accelerometer readings in g and computes wave dispersion with the
standard gravity 9.80665 m/s^2, ``swell.motion.trajectory.GRAVITY``; the two values are kept as
they are, both being on result paths.)
"""

from __future__ import annotations

import numpy as np

GRAVITY_ACCELERATION = 9.81  # m/s^2, magnitude of STANDARD_GRAVITY
STANDARD_GRAVITY = np.array([0.0, 0.0, -GRAVITY_ACCELERATION])
STANDARD_GRAVITY.setflags(write=False)
