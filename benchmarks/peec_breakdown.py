"""Where PEEC's constrained step spends its time, piece by piece, each against the kinematic floor.

    python benchmarks/peec_breakdown.py [--json FILE] [--ticks N]

``control_step.py`` times the whole step; this script times its pieces, so that the step's ratio
to the floor can be read: which part is Pinocchio, which is Python and numba's call, which is
the compiled arithmetic. Each piece is timed in a group of its own with the company the step
has in ``control_step.py`` (the two floors, the pose forecaster and pink's IK, interleaved on
the same recorded ticks, ``timing.interleave``), so that it finds the caches as the step does:
cold, after the other callables' work. Pieces timed alone with warm caches cost two to three
times less, so they do not add up to the step as measured cold.

Pieces, on the recorded ticks of ``control_step.py``'s constrained setting (10 RPM, Q = 0.1):

- ``peec_step``: the whole ``PEEC.step``, as in ``control_step.py``;
- ``frame_jacobian``: its one Pinocchio call, ``computeFrameJacobian`` (LOCAL_WORLD_ALIGNED);
- ``base_pose_matrix``: the measured base pose's 4 x 4 (``T_world_base.homogeneous``);
- ``inputs_read``: reading the tick's ten arrays off the arm state, measurement, reference and
  forecast (the attribute reads ``step`` makes, into a tuple);
- ``numba_call_empty``: those ten arrays passed to a compiled function that does nothing: what
  numba's dispatcher costs for the tick kernel's arguments (types, unboxing), beyond reading
  them;
- ``jacobian+tick_kernel``: the Jacobian, then the tick's compiled kernel
  (``_peec_tick.peec_tick_native_bare``: checks, errors over the horizon, J^+, the box and, on
  44% of the ticks, DAQP) on the tick's arrays (the base pose's 4 x 4 made beforehand); the
  kernel reads the end-effector's placement that the Jacobian's call leaves in Pinocchio's
  data, so the two are timed together and the kernel's share is the difference;
- ``command``: the ``Command`` the step returns, with its two arrays copied out of the
  workspace.

What is left of ``peec_step`` beyond the pieces is the step's own Python: its settings checks,
the choice of kernel and the reading of its result.
"""

from __future__ import annotations

from numba import njit

from control_step import CONSTRAINED, HORIZON, WARMUP, pink_ik, record
from floors import FK_JACOBIAN_FLOOR, KINEMATIC_FLOOR, fk_jacobian_floor, kinematic_floor
from swell.control import _peec_fast
from swell.control.base import Command
from swell.robots import load
from timing import Report, arguments, interleave


@njit(cache=True)
def _takes_ten(q, dq, T, ref_p, ref_R, ref_twist, fc_p, fc_R, jac, state):  # noqa: ARG001
    return 0


def _primed_peec(rec):
    """A PEEC on its own robot, its fast path bound and its kernel compiled (one tick run)."""
    peec, _ = CONSTRAINED.peec(load("sawyer"))
    peec.step(rec.arms[0], rec.measurements[0], rec.forecasts[0], rec.references[0])
    return peec


def pieces(rec) -> dict:
    """The callables of the pieces (module docstring), each on its own PEEC or robot."""
    arms, meas, fcs, refs = rec.arms, rec.measurements, rec.forecasts, rec.references
    whole, bound = _primed_peec(rec), _primed_peec(rec)
    robot = load("sawyer")
    model, frame, lwa = robot.model, robot.ee_frame_id, _peec_fast._LWA
    _, data, _, state, bare, target, dq, scale = bound._fast._hot
    if bare is None:
        raise RuntimeError("the bare tick kernel is not in use (no native DAQP binding?)")
    matrices = [m.T_world_base.homogeneous for m in meas]

    def arrays(i: int) -> tuple:
        arm, ref, fc = arms[i], refs[i], fcs[i]
        return (arm.q, arm.dq, matrices[i], ref.positions, ref.rotations, ref.twist_world,
                fc.positions, fc.rotations)  # fmt: skip

    def jacobian(i: int):
        return _peec_fast._frame_jacobian(model, robot.data, arms[i].q, frame, lwa)

    def inputs(i: int):
        arm, base, ref, fc = arms[i], meas[i], refs[i], fcs[i]
        return (arm.q, arm.dq, base.T_world_base, ref.positions, ref.rotations,
                ref.twist_world, fc.positions, fc.rotations)  # fmt: skip

    jacobians = [jacobian(i) for i in range(len(arms))]
    _takes_ten(*arrays(0), jacobians[0], state)

    def empty_call(i: int):
        return _takes_ten(*arrays(i), jacobians[i], state)

    def jacobian_and_kernel(i: int):
        jac = _peec_fast._frame_jacobian(model, data, arms[i].q, frame, lwa)
        return bare(*arrays(i), jac, state)

    def command(i: int):
        s = scale.item(0)
        saturated = s < 1.0 - 1e-6
        return Command(dq.copy(), None, None, target.copy(), saturated, s, False,
                       "scaled" if saturated else "ok")  # fmt: skip

    return {
        "peec_step": lambda i: whole.step(arms[i], meas[i], fcs[i], refs[i]),
        "frame_jacobian": jacobian,
        "base_pose_matrix": lambda i: meas[i].T_world_base.homogeneous,
        "inputs_read": inputs,
        "numba_call_empty": empty_call,
        "jacobian+tick_kernel": jacobian_and_kernel,
        "command": command,
    }


def main() -> None:
    args = arguments(__doc__, "peec_breakdown", ticks=1500)
    report = Report(
        "peec_breakdown",
        robot="sawyer",
        horizon=HORIZON,
        kinematic_floor=KINEMATIC_FLOOR,
        fk_jacobian_floor=FK_JACOBIAN_FLOOR,
    )
    rec = record(CONSTRAINED, WARMUP + args.ticks)
    floor, fk_floor = kinematic_floor(load("sawyer")), fk_jacobian_floor(load("sawyer"))
    pink = pink_ik(CONSTRAINED, rec, report)
    arms, pos, quat = rec.arms, rec.positions, rec.quaternions
    shares = {}
    for name, piece in pieces(rec).items():
        forecaster = rec.forecaster()  # each group from the recorded forecaster's start
        calls = {
            "kinematic_floor": lambda i: floor(arms[i].q),
            "fk_jacobian_floor": lambda i: fk_floor(arms[i].q),
            "forecast": lambda i, f=forecaster: (f.update(pos[i], quat[i]), f.forecast(HORIZON)),
            name: piece,
        }
        if pink is not None:
            calls["pink_ik"] = pink
        group = interleave(calls, args.ticks, reference="kinematic_floor", warmup=WARMUP)
        report.add_group(name, group, f"{name}, in the step's company")
        shares[name] = group.ratio(name)
    shares["tick_kernel (difference)"] = shares["jacobian+tick_kernel"] - shares["frame_jacobian"]
    shares["numba_call beyond reading (difference)"] = (
        shares["numba_call_empty"] - shares["inputs_read"]
    )
    report.figures["x_kinematic_floor"] = {k: round(v, 3) for k, v in shares.items()}
    report.finish(args.json)


if __name__ == "__main__":
    main()
