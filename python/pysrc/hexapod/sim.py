"""The simulator (the seed's thesis model) as time series for notebooks."""

from . import _core


def walk(step_length: float, direction: float, rotation: float, duration: float,
         control_dt: float = 0.02, sim_dt: float = 0.002, stick_slip: bool = False) -> dict:
    """Walk the gait under a constant command on the simulated robot, starting from standing.

    Returns arrays per control period: ``t``, ``position`` (N×3 m), ``rpy`` (N×3 rad),
    ``joints`` and ``torques`` (N×6×3), ``foot_forces`` (N×6×3 N), ``in_contact`` (N×6),
    ``zmp_margin`` (N m, NaN with no support), and the robot's ``mass`` (kg).
    """
    return _core.simulate(step_length, direction, rotation, duration, control_dt, sim_dt,
                          stick_slip)
