"""The shipped model file, read from the installed package."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path


def model_path() -> Path:
    """Path of the A1 model file (URDF) inside the installed package."""
    return Path(str(resources.files("a1posture") / "assets" / "a1.urdf"))


@lru_cache(maxsize=8)
def model_text(path: str | None = None) -> str:
    """The URDF text of `path`, or of the shipped A1 model when `path` is None."""
    p = Path(path) if path is not None else model_path()
    if not p.is_file():
        raise FileNotFoundError(f"model file: expected an existing URDF file, got {str(p)!r}")
    return p.read_text(encoding="utf-8")
