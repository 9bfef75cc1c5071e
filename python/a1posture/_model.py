"""The A1 model file (URDF): the text compiled into the native core, and a file holding it.

The core embeds `rust/core/assets/a1.urdf` (`_native.MODEL_URDF`), so the package ships no
separate model file. Loaders that want a path (MuJoCo, PyBullet) get `model_path()`: the same
text written once to a cache file named by its hash.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import lru_cache
from pathlib import Path

from . import _native


def _cache_dirs() -> list[Path]:
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return [base / "a1posture", Path(tempfile.gettempdir()) / "a1posture"]


def model_path() -> Path:
    """Path of a file holding the shipped A1 model (URDF), byte for byte `_native.MODEL_URDF`.

    Written on first use to `$XDG_CACHE_HOME/a1posture/` (default `~/.cache/a1posture/`), or
    to the temporary directory when that is not writable; the file name carries the text's
    hash, so versions never share a file.
    """
    data = _native.MODEL_URDF.encode("utf-8")
    name = f"a1-{hashlib.sha256(data).hexdigest()[:16]}.urdf"
    errors = []
    for d in _cache_dirs():
        path = d / name
        try:
            if path.is_file() and path.read_bytes() == data:
                return path
            d.mkdir(parents=True, exist_ok=True)
            # Written beside and renamed, so a concurrent reader never sees half a file.
            fd, tmp = tempfile.mkstemp(dir=d, prefix=name, suffix=".tmp")
            with os.fdopen(fd, "wb") as f:
                f.write(data)
            os.replace(tmp, path)
            return path
        except OSError as e:
            errors.append(f"{d}: {e}")
    raise OSError("model file: could not write the A1 URDF to any cache directory: " + "; ".join(errors))


@lru_cache(maxsize=8)
def model_text(path: str | None = None) -> str:
    """The URDF text of `path`, or of the shipped A1 model when `path` is None."""
    if path is None:
        return _native.MODEL_URDF
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"model file: expected an existing URDF file, got {str(p)!r}")
    return p.read_text(encoding="utf-8")
