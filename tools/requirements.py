"""Print the requirements pyproject.toml declares, one a line, for `pip install -r`.

    python tools/requirements.py test,render,dev > requirements.txt

Prints the build requirements, the package's dependencies and those of each named extra
(comma-separated, or none), in that order and without repeats, so the Makefile installs
exactly what pyproject.toml lists and no list of its own. An unknown extra is an error.
"""

from __future__ import annotations

import sys
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"


def requirements(extras: list[str], pyproject: Path = PYPROJECT) -> list[str]:
    """Build requirements, dependencies and the named extras' requirements, deduplicated."""
    meta = tomllib.loads(pyproject.read_text(encoding="utf-8"))
    optional = meta["project"].get("optional-dependencies", {})
    unknown = [e for e in extras if e not in optional]
    if unknown:
        raise SystemExit(f"unknown extra(s) {unknown}: pyproject.toml declares {sorted(optional)}")
    out: list[str] = []
    for req in [*meta["build-system"]["requires"], *meta["project"]["dependencies"],
                *(r for e in extras for r in optional[e])]:
        if req not in out:
            out.append(req)
    return out


def main(argv: list[str]) -> int:
    extras = [e for arg in argv for e in arg.split(",") if e]
    print("\n".join(requirements(extras)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
