"""The repository's script modules (benchmarks/, training/), imported by the tests."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from types import ModuleType

REPO = Path(__file__).resolve().parents[1]


def import_script(folder: str, name: str) -> ModuleType:
    """`<repo>/<folder>/<name>.py` as a module, its folder on sys.path only while it loads."""
    sys.path.insert(0, str(REPO / folder))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.pop(0)
