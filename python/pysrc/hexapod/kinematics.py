"""Forward and inverse kinematics of the seed's robot (or a robot TOML's text), the standing
pose, the zero-moment point and the stability margin.

Legs are named ``"L1"``, ``"L2"``, ``"L3"``, ``"R1"``, ``"R2"``, ``"R3"``; arrays over all six
legs use that order. Lengths are m, angles rad, in the body frame (x forward, z up).
"""

from typing import Optional, Tuple

import numpy as np

from . import _core
from ._arrays import poses as _poses
from ._arrays import rows as _rows

LEGS = ("L1", "L2", "L3", "R1", "R2", "R3")


def ik(targets, leg: str, robot_toml: Optional[str] = None,
       strict: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """Joint angles (N×3, rad) for N body-frame foot targets (N×3, m) of one leg.

    Returns ``(angles, reachable)``: unreachable rows are NaN in ``angles`` and False in the
    mask. With ``strict=True`` the first unreachable row raises ``ValueError`` with the reason
    instead. A non-finite target raises ``ValueError``.
    """
    return _core.ik(_rows(targets, 3, "targets"), leg, robot_toml, strict)


def fk(angles, leg: str, robot_toml: Optional[str] = None) -> np.ndarray:
    """Body-frame foot positions (N×3, m) for N×3 joint angles (rad) of one leg."""
    return _core.fk(_rows(angles, 3, "angles"), leg, robot_toml)


def ik_all(feet, robot_toml: Optional[str] = None) -> Tuple[np.ndarray, np.ndarray]:
    """Joint angles (N×6×3, rad) of all six legs for N poses of foot targets (N×6×3, m).

    Returns ``(angles, reachable)`` with the mask N×6; unreachable legs are NaN.
    """
    return _core.ik_all(_poses(feet, "feet"), robot_toml)


def fk_all(angles, robot_toml: Optional[str] = None) -> np.ndarray:
    """Body-frame foot positions (N×6×3, m) of all six legs for N×6×3 joint angles (rad)."""
    return _core.fk_all(_poses(angles, "angles"), robot_toml)


def standing(robot_toml: Optional[str] = None) -> dict:
    """The standing pose: ``angles`` (6×3), ``feet`` (6×3), ``height``, ``mass``, ``legs``."""
    return _core.standing(robot_toml)


def zmp(masses, positions, accelerations, gravity: float = 9.81,
        floor_z: float = 0.0) -> Optional[Tuple[float, float]]:
    """The zero-moment point (x, y) on the floor of point masses (seed eqs. 9.4–9.5).

    ``masses`` (M, kg), ``positions`` (M×3, m) and ``accelerations`` (M×3, m/s²) of the bodies'
    centres. ``None`` when they carry no vertical load (free fall).
    """
    m = np.ascontiguousarray(np.atleast_1d(masses), dtype=np.float64)
    return _core.zmp(m, _rows(positions, 3, "positions"),
                     _rows(accelerations, 3, "accelerations"), gravity, floor_z)


def stability_margin(contacts, point) -> Optional[float]:
    """Signed distance (m) from ``point`` (x, y) to the boundary of the support polygon of up to
    six foot contacts (K×2, m): positive inside, negative outside, ``None`` with no contact."""
    p = np.asarray(point, dtype=np.float64).reshape(2)
    return _core.stability_margin(_rows(contacts, 2, "contacts"), (float(p[0]), float(p[1])))
