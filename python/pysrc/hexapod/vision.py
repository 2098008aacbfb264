"""The seed's line detector on any image, with every stage for plotting; camera calibration
(the full DLT and the floor homography) and the back-projection of image points to the floor.

Image points are px (u right, v down); world and floor points are m in the body frame.
"""

from typing import Tuple

import numpy as np

from . import _core
from ._arrays import rows as _pts


def detect(image, downsample: bool = True, luminance: bool = False) -> dict:
    """Detect the line in an H×W×3 uint8 RGB (or H×W grey uint8) image.

    Returns a dict: ``goals`` and ``goals_input`` (K×2 px, processed and input image),
    ``line_ends`` and ``line_ends_input`` (where the line ends inside the frame, a dead end),
    ``crossroad``, ``no_line``, ``thresholds``, and the stages ``intensity``, ``smoothed``,
    ``magnitude``, ``directions``, ``classes`` (0 none, 1 weak, 2 strong), ``edges``,
    ``labels`` (cluster per pixel, −1 none), ``segments`` (S×4: ax, ay, bx, by),
    ``junctions`` (J×2), ``chains`` (lists of segment indices) and ``chain_ends`` (E×2).
    """
    a = np.asarray(image)
    if a.dtype != np.uint8:
        raise TypeError(f"image: expected a uint8 array, found dtype {a.dtype} "
                        "(scale floats in [0, 1] by 255 and convert with .astype(np.uint8))")
    return _core.detect(np.ascontiguousarray(a), downsample, luminance)


def seed_projection() -> np.ndarray:
    """The seed's camera matrix P̃ (§15), 3×4, for the 352×288 calibration image, world in m."""
    return _core.seed_projection()


def seed_floor_pairs() -> Tuple[np.ndarray, np.ndarray, float]:
    """Table D.1: image points (13×2 px), floor points (13×2 m) and the floor's z (m)."""
    return _core.seed_floor_pairs()


def dlt(image, world) -> np.ndarray:
    """A 3×4 camera matrix by the DLT from ≥ 6 image (N×2) / world (N×3) pairs off one plane."""
    return _core.dlt(_pts(image, 2, "image"), _pts(world, 3, "world"))


def fit_homography(image, floor) -> np.ndarray:
    """A 3×3 floor homography (image px → floor m) from ≥ 4 pairs not on one line."""
    return _core.fit_homography(_pts(image, 2, "image"), _pts(floor, 2, "floor"))


def back_project(points, projection=None, height: float = 0.15, roll: float = 0.0,
                 pitch: float = 0.0) -> np.ndarray:
    """Floor points (N×3 m, body frame) seen at image points (N×2 px), eq. 15.16.

    ``projection`` is a 3×4 camera matrix (default the seed's); the floor lies ``height`` m
    below the body, tilted by the body's ``roll`` and ``pitch`` (rad). Rows whose ray misses
    the floor are NaN.
    """
    p = seed_projection() if projection is None else np.asarray(projection, dtype=np.float64)
    return _core.back_project(_pts(points, 2, "points"), np.ascontiguousarray(p), height, roll,
                              pitch)


def homography_to_floor(points, homography) -> np.ndarray:
    """Floor points (N×2 m) of image points (N×2 px) through a 3×3 floor homography."""
    return _core.homography_to_floor(_pts(points, 2, "points"),
                                     np.ascontiguousarray(homography, dtype=np.float64))
