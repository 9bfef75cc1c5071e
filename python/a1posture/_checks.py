"""Input checks shared by the Python front: clear errors before anything reaches Rust."""

from __future__ import annotations

from typing import Any

import numpy as np


def float_array(name: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """`value` as a C-contiguous float64 array, checked for dtype, shape and finiteness.

    Raises TypeError for non-numeric input (strings, objects, complex, bool) and ValueError
    for a wrong shape or NaN/inf, each saying what was expected and what arrived.
    """
    arr = np.asarray(value)
    if arr.dtype.kind not in "fiu":
        raise TypeError(
            f"{name}: expected a real-valued numeric array (float32/float64), "
            f"got dtype {arr.dtype} ({type(value).__name__})"
        )
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {arr.shape}")
    arr = np.asarray(arr, dtype=np.float64, order="C")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"{name}: expected finite values, got {arr[tuple(bad)]} at index {tuple(int(i) for i in bad)}"
        )
    return arr
