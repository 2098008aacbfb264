"""The seed's line detector on any image, with every stage for plotting."""

import numpy as np

from . import _core


def detect(image, downsample: bool = True, luminance: bool = False) -> dict:
    """Detect the line in an H×W×3 uint8 RGB (or H×W grey) image.

    Returns a dict: ``goals`` and ``goals_input`` (K×2 px, processed and input image),
    ``crossroad``, ``no_line``, ``thresholds``, and the stages ``intensity``, ``smoothed``,
    ``magnitude``, ``directions``, ``classes``, ``edges``, ``labels`` (cluster per pixel, −1
    none) and ``segments`` (S×4: ax, ay, bx, by).
    """
    return _core.detect(np.ascontiguousarray(image, dtype=np.uint8), downsample, luminance)
