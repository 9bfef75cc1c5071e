"""The repository's script modules (benchmarks/, tools/, training/), imported by the tests."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[1]
FOLDERS = ("benchmarks", "tools", "training")
# Each folder's modules by their bare names: benchmarks/common.py and training/common.py are
# both `common` to their scripts, so only one folder's modules are in sys.modules at a time.
_LOADED: dict[str, dict[str, ModuleType]] = {f: {} for f in FOLDERS}


def _folder_of(module: ModuleType) -> str | None:
    path = getattr(module, "__file__", None)
    parent = Path(path).resolve().parent if path else None
    return next((f for f in FOLDERS if parent == REPO / f), None)


def import_script(folder: str, name: str) -> ModuleType:
    """`<repo>/<folder>/<name>.py` as a module, its folder on sys.path only while it loads and
    the other folder's modules out of sys.modules meanwhile, so that a bare `import common`
    in it finds its own folder's."""
    if folder not in FOLDERS:
        raise ValueError(f"import_script: expected a folder in {FOLDERS}, got {folder!r}")
    if name in _LOADED[folder]:
        return _LOADED[folder][name]
    for key, module in list(sys.modules.items()):
        if (owner := _folder_of(module)) not in (None, folder):
            _LOADED[owner][key] = sys.modules.pop(key)
    sys.modules.update(_LOADED[folder])
    sys.path.insert(0, str(REPO / folder))
    try:
        module = importlib.import_module(name)
    finally:
        sys.path.pop(0)
    for key, mod in sys.modules.items():
        if _folder_of(mod) == folder:
            _LOADED[folder][key] = mod
    return module
