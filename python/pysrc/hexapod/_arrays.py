"""Input checks shared by the wrappers: numeric arrays of the expected shape, as float64."""

import numpy as np


def rows(a, k: int, what: str) -> np.ndarray:
    """An N×k float64 array (one row may be given flat); TypeError for a non-numeric dtype,
    ValueError for another shape."""
    a = np.asarray(a)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{what}: expected a numeric array, found dtype {a.dtype}")
    a = np.ascontiguousarray(np.atleast_2d(a), dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != k:
        raise ValueError(f"{what}: expected an N×{k} array, found shape {a.shape}")
    return a


def poses(a, what: str) -> np.ndarray:
    """An N×6×3 float64 array (one 6×3 pose may be given alone)."""
    a = np.asarray(a)
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{what}: expected a numeric array, found dtype {a.dtype}")
    a = np.ascontiguousarray(a, dtype=np.float64)
    if a.ndim == 2:
        a = a[np.newaxis]
    if a.ndim != 3 or a.shape[1:] != (6, 3):
        raise ValueError(f"{what}: expected an N×6×3 (or 6×3) array, found shape {a.shape}")
    return a
