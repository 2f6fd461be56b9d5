"""Gravity: the one value every part of swell uses.

``GRAVITY_ACCELERATION`` = 9.80665 m/s^2, standard gravity (the CGPM definition: what "1 g" means
for an accelerometer, and the value for dynamics at sea level to within the 0.3% that gravity
varies over the Earth's surface). ``STANDARD_GRAVITY`` = [0, 0, -9.80665] m/s^2 is the gravity
vector in the world frame (z up) that every controller and plant defaults to, and the IMU
synthesis, the g-unit readers and the wave dispersion use the same magnitude.

``STANDARD_GRAVITY`` is read-only: a controller or plant that keeps a gravity vector keeps its own
copy (``swell.robots.validation.check_vector`` returns one), so no caller can change another's
gravity by writing into it.
"""

from __future__ import annotations

import numpy as np

GRAVITY_ACCELERATION = 9.80665  # m/s^2, standard gravity
STANDARD_GRAVITY = np.array([0.0, 0.0, -GRAVITY_ACCELERATION])
STANDARD_GRAVITY.setflags(write=False)
