"""The simulator: open-loop gait walks as time series, the full autonomous mission (the same
run as ``hexapodd --sim``), and the simulated camera's view."""

import json
import os
import tempfile
from typing import Optional, Sequence, Union

import numpy as np

from . import _core


def walk(step_length: float, direction: float, rotation: float, duration: float,
         control_dt: float = 0.02, sim_dt: Optional[float] = None, stick_slip: bool = False,
         model: str = "thesis") -> dict:
    """Walk the gait under a constant command on the simulated robot, starting from standing.

    ``model`` is ``"thesis"`` (the seed's dynamic model, step 0.5 ms by default) or
    ``"rapier"`` (the rigid-body engine, 1 ms); ``stick_slip`` selects Coulomb friction for the
    thesis model's feet instead of the seed's viscous friction.

    Returns arrays per control period: ``t``, ``position`` (N×3 m), ``rpy`` (N×3 rad),
    ``joints`` and ``torques`` (N×6×3), ``foot_forces`` (N×6×3 N), ``in_contact`` (N×6),
    ``zmp_margin`` (N m, NaN with no support), and the robot's ``mass`` (kg).
    """
    return _core.simulate(step_length, direction, rotation, duration, control_dt, sim_dt,
                          "stick-slip" if stick_slip else "viscous", model)


def mission(goals: Optional[Sequence[Union[int, str]]] = None, start: int = 0,
            duration: float = 1200.0, log_path: Optional[str] = None,
            course_toml: Optional[str] = None, robot_toml: Optional[str] = None,
            gait_toml: Optional[str] = None, model: str = "thesis",
            sim_dt: Optional[float] = None, stick_slip: bool = False,
            step_length: float = 0.05, control_hz: float = 50.0,
            image_hz: float = 2.0) -> dict:
    """Run the autonomous mission in simulation, as ``hexapodd --sim`` does.

    Goals are node ids or edge names (default the seed's [8, 15, 11, 16]) from node ``start``.
    The run is logged as MCAP to ``log_path`` (default a temporary file, removed after
    reading), with camera frames at ``image_hz`` per simulated second. Returns ``summary`` (the keys of ``hexapodd --summary``) and ``log``: every topic
    as arrays (:func:`hexapod.log.read`).
    """
    from . import log as _log

    names = None if goals is None else [str(g) for g in goals]
    tmp = None
    if log_path is None:
        fd, tmp = tempfile.mkstemp(suffix=".mcap")
        os.close(fd)
    path = log_path or tmp
    try:
        summary = json.loads(_core.mission(path, names, start, duration, course_toml,
                                           robot_toml, gait_toml, model, sim_dt,
                                           "stick-slip" if stick_slip else "viscous",
                                           step_length, control_hz, image_hz))
        topics = _log.read(path)
    finally:
        if tmp is not None:
            os.unlink(tmp)
    if tmp is not None:
        summary["log_path"] = None
    return {"summary": summary, "log": topics}


def render(x: float, y: float, yaw: float, course_toml: Optional[str] = None,
           realistic: bool = True, frame_index: int = 0) -> np.ndarray:
    """The simulated camera's 176×143 RGB frame (H×W×3 uint8) with the body at (x, y) m, yaw
    rad on the course, standing; ``realistic`` adds the blur, noise and floor texture the
    mission's camera sees (``frame_index`` picks the noise)."""
    return _core.render(x, y, yaw, course_toml, realistic, frame_index)
