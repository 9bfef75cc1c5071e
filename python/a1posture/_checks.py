"""Input checks shared by the Python front: clear errors before anything reaches Rust."""

from __future__ import annotations

from typing import Any

import numpy as np


def _is_int(value: Any) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def num_envs_arg(num_envs: Any) -> int:
    """A batch size: an integer >= 1."""
    if not _is_int(num_envs) or num_envs < 1:
        raise ValueError(f"num_envs: expected an integer >= 1, got {num_envs!r}")
    return int(num_envs)


def num_threads_arg(num_threads: Any) -> int | None:
    """A thread count: None (all cores) or an integer >= 1."""
    if num_threads is not None and (not _is_int(num_threads) or num_threads < 1):
        raise ValueError(f"num_threads: expected None or an integer >= 1, got {num_threads!r}")
    return None if num_threads is None else int(num_threads)


def seed_arg(seed: Any) -> int | None:
    """A seed: None (fresh entropy or the env's own generator) or a non-negative integer."""
    if seed is not None and (not _is_int(seed) or seed < 0):
        raise ValueError(f"seed: expected None or a non-negative integer, got {seed!r}")
    return None if seed is None else int(seed)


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


#: The packages of each optional extra, as `pyproject.toml` declares them (a test keeps the two
#: equal). Error messages give the pip command for them, which works for a wheel and a checkout
#: alike, since the project is not on a package index.
EXTRAS: dict[str, tuple[str, ...]] = {
    "render": ("imageio>=2.30", "imageio-ffmpeg>=0.4", "matplotlib>=3.7", "pygame>=2.1.3", "moviepy>=1.0"),
    "training": ("stable-baselines3>=2.3", "torch", "tensorboard", "tqdm", "rich", "pyyaml", "matplotlib>=3.7"),
    "onnx": ("onnx>=1.14", "onnxruntime>=1.16"),
    "mujoco": ("mujoco>=3.1",),
    "rllib": ("ray[rllib]>=2.50", "torch", "pyyaml", "tqdm", "matplotlib>=3.7"),
    "rsl_rl": ("rsl-rl-lib>=5,<6", "torch", "pyyaml", "tqdm", "matplotlib>=3.7"),
}

#: Import names whose distribution is named otherwise.
_DISTS = {"rsl_rl": "rsl-rl-lib"}


def missing_extra(module: str, extra: str, purpose: str) -> ImportError:
    """The ImportError for an optional `module` of `extra` that is not installed: it names the
    extra and the pip commands that install the package alone and the whole extra."""
    top = module.split(".")[0]
    dist = _DISTS.get(top, top.replace("_", "-"))
    reqs = EXTRAS[extra]
    req = next((r for r in reqs if r.split(">")[0].split("=")[0].split("[")[0] == dist), dist)
    return ImportError(
        f"{purpose} needs {dist}, which is not installed (it is in a1posture's '{extra}' extra). "
        f"Install it with: pip install '{req}' (the whole extra: pip install {' '.join(repr(r) for r in reqs)})"
    )


def require(module: str, extra: str, purpose: str) -> Any:
    """Imports `module`, or raises `missing_extra(module, extra, purpose)`."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise missing_extra(module, extra, purpose) from e
