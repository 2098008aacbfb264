"""The gait generator and its constraint solver."""

from typing import Optional

from . import _core


def walk(step_length: float, direction: float, rotation: float, duration: float,
         dt: float = 0.02, gait_toml: Optional[str] = None,
         robot_toml: Optional[str] = None) -> dict:
    """Run the generator under a constant command (v m per step, φ rad, θ rad per step).

    Returns ``t`` (N), ``feet`` (N×6×3 m, body frame), ``joints`` (N×6×3 rad) and
    ``swinging`` (N×6 bool).
    """
    return _core.walk(step_length, direction, rotation, duration, dt, gait_toml, robot_toml)


def resolve(step_length: float, direction: float, rotation: float, numeric: bool = False,
            robot_toml: Optional[str] = None) -> dict:
    """Resolve a command against the reach, domain and joint constraints.

    Returns ``granted`` (v, φ, θ), ``limited``, the reasons, and ``aep`` / ``pep`` (6×2 m).
    """
    return _core.resolve(step_length, direction, rotation, numeric, robot_toml)
