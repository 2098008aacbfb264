"""The gait generator, its constraint solver, the swing profile, and the seed's trajectory
optimization (§19) with its cost breakdown.

A command is (v, φ, θ): v the stride in m per step, φ its direction (rad, 0 forward, positive
to the left) and θ the body's rotation per step (rad).
"""

import json
from typing import Optional, Sequence, Tuple

import numpy as np

from . import _core

#: The performance function's terms, in the order of the seed's eqs. 19.21–19.27.
TERMS = ("stability", "tangential", "clearance", "torques", "displacement", "impact",
         "smoothness")


def walk(step_length: float, direction: float, rotation: float, duration: float,
         dt: float = 0.02, gait_toml: Optional[str] = None,
         robot_toml: Optional[str] = None) -> dict:
    """Run the generator under a constant command from standing for ``duration`` s.

    Returns what :func:`follow` returns.
    """
    if not (np.isfinite(duration) and duration >= 0):
        raise ValueError(f"duration: expected a time ≥ 0 s, found {duration}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a value > 0, found {dt}")
    n = int(round(duration / dt))
    commands = np.tile([step_length, direction, rotation], (n, 1)).astype(np.float64)
    return follow(commands, dt, gait_toml, robot_toml)


def follow(commands, dt: float = 0.02, gait_toml: Optional[str] = None,
           robot_toml: Optional[str] = None) -> dict:
    """Run the generator from standing through one command per tick (N×3: v, φ, θ) at ``dt``.

    Returns ``t`` (N), ``feet`` (N×6×3 m, body frame), ``joints`` (N×6×3 rad), ``swinging``
    (N×6 bool), ``phase`` (N, in [0, 1)), ``granted`` (N×3, the commands after the
    constraints and the ramp) and ``limited`` (N bool).
    """
    c = np.asarray(commands)
    if c.dtype.kind not in "fiu":
        raise TypeError(f"commands: expected a numeric array, found dtype {c.dtype}")
    if c.size == 0:
        c = np.zeros((0, 3))
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"commands: expected an N×3 array (v, φ, θ), found shape {c.shape}")
    return _core.follow(np.ascontiguousarray(c, dtype=np.float64), dt, gait_toml, robot_toml)


def resolve(step_length: float, direction: float, rotation: float, numeric: bool = False,
            robot_toml: Optional[str] = None) -> dict:
    """Resolve a command against the reach, domain and joint constraints (seed ch. 18).

    Returns ``granted`` (v, φ, θ), ``limited``, the reasons, and ``aep`` / ``pep`` (6×2 m).
    ``numeric`` selects the numeric solver instead of App. C's closed forms.
    """
    return _core.resolve(step_length, direction, rotation, numeric, robot_toml)


def profile(heights: Optional[Sequence[float]] = None,
            n: int = 101) -> Tuple[np.ndarray, np.ndarray]:
    """The swing foot's height over the swing: ``(s, z)`` at ``n`` points of s ∈ [0, 1].

    ``heights`` are the profile's knots in m (default: the seed's optimized five).
    """
    return _core.profile(None if heights is None else [float(h) for h in heights], n)


def _terms(d: dict) -> dict:
    return {k: d[k] for k in TERMS}


def measure(heights: Sequence[float], step: float = 0.05, settle_s: float = 0.5,
            walk_s: float = 4.0, dt: float = 0.002, control_hz: float = 50.0,
            gait_toml: Optional[str] = None, robot_toml: Optional[str] = None) -> dict:
    """The performance terms of a simulated tripod walk with swing knots ``heights`` (m).

    Returns ``terms`` (the seven raw terms), ``zmp_margin_min_m``, ``commanded_m`` and
    ``moved_m``.
    """
    m = json.loads(_core.measure_profile([float(h) for h in heights], step, settle_s, walk_s,
                                         dt, control_hz, gait_toml, robot_toml))
    m["terms"] = _terms(m["terms"])
    return m


def optimize(max_evals: int = 300, step: float = 0.05, settle_s: float = 0.5,
             walk_s: float = 4.0, dt: float = 0.002, control_hz: float = 50.0,
             gait_toml: Optional[str] = None, robot_toml: Optional[str] = None) -> dict:
    """The seed's trajectory optimization: Nelder–Mead over the swing knots from the square wave.

    Returns ``heights`` (the optimized knots, m), ``reference_heights`` and ``seed_heights``,
    ``weights`` (the k of eqs. 19.12–19.18), ``weighted`` and ``raw``: the terms of the
    ``"reference"``, ``"optimized"`` and ``"seed"`` profiles, ``total``: their weighted sums,
    ``zmp_margin_min_m`` of each, ``evaluations``, ``iterations`` and ``wall_time_s``.
    """
    r = json.loads(_core.optimize(max_evals, step, settle_s, walk_s, dt, control_hz, gait_toml,
                                  robot_toml))
    runs = ("reference", "optimized", "seed")
    weighted = {k: _terms(r[f"{k}_weighted"]) for k in runs}
    return {
        "heights": np.asarray(r["heights_m"]),
        "reference_heights": np.asarray(r["reference_heights_m"]),
        "seed_heights": np.asarray(r["seed_heights_m"]),
        "weights": _terms(r["weights"]),
        "weighted": weighted,
        "raw": {k: _terms(r[k]["terms"]) for k in runs},
        "total": {k: sum(weighted[k].values()) for k in runs},
        "zmp_margin_min_m": {k: r[k]["zmp_margin_min_m"] for k in runs},
        "walk": r["walk"],
        "evaluations": r["evaluations"],
        "iterations": r["iterations"],
        "threads": r["threads"],
        "wall_time_s": r["wall_time_s"],
    }
