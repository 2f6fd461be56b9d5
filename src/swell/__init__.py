"""swell: control of robot arms on moving platforms.

Forecast the motion of the arm's base (ships, AUVs, drones, rovers) and use the forecast to hold
the end-effector steady in the world, or to let a redundant arm spend less joint torque.
Methods from J. Woolfrey, *Control of Manipulators on Moving Platforms Under Disturbance*
(UTS, 2020); equation numbers in docstrings refer to it.
"""

__version__ = "0.1.0"
