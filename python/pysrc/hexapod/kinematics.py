"""Forward and inverse kinematics of the seed's robot (or a robot TOML's text)."""

from typing import Optional, Tuple

import numpy as np

from . import _core


def ik(targets, leg: str, robot_toml: Optional[str] = None) -> Tuple[np.ndarray, np.ndarray]:
    """Joint angles (N×3, rad) for N body-frame foot targets (N×3, m) of one leg ("L1"…"R3").

    Returns ``(angles, reachable)``: unreachable rows are NaN in ``angles`` and False in the
    mask; nothing raises for an unreachable target.
    """
    return _core.ik(np.ascontiguousarray(np.atleast_2d(targets), dtype=np.float64), leg, robot_toml)


def fk(angles, leg: str, robot_toml: Optional[str] = None) -> np.ndarray:
    """Body-frame foot positions (N×3, m) for N×3 joint angles (rad) of one leg."""
    return _core.fk(np.ascontiguousarray(np.atleast_2d(angles), dtype=np.float64), leg, robot_toml)


def standing(robot_toml: Optional[str] = None) -> dict:
    """The standing pose: ``angles`` (6×3), ``feet`` (6×3), ``height``, ``mass``, ``legs``."""
    return _core.standing(robot_toml)
