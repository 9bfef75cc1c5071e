"""Every Python block of README.md and docs/*.md runs, in order, one namespace per page.

A fenced block tagged `python` is run as a script, or as a doctest when it starts with `>>>`
(its output and exceptions checked, `...` matching anything). Every block must name its
language, so that no Python block goes untested untagged; `sh`, `text`, `rust` and other
blocks are not run. A block is skipped only with a marker on the line right before its fence:
`<!-- not-tested: why -->`. The pages run in a temporary directory, so the files they write
land there.
"""

from __future__ import annotations

import doctest
import re
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(?P<lang>[^\n`]*)\n(?P<code>.*?)^```[ \t]*$", re.S | re.M)
SKIP = re.compile(r"<!--\s*not-tested:\s*(?P<why>\S.*?)\s*-->\s*$")


@dataclass
class Block:
    page: Path
    line: int  # of the opening fence, 1-based
    lang: str
    code: str
    skip: str | None  # the reason given by a not-tested marker


def blocks(page: Path) -> list[Block]:
    text = page.read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        skip = SKIP.search(before)
        out.append(Block(page, text.count("\n", 0, m.start()) + 1, m["lang"].strip(), m["code"],
                         skip["why"] if skip else None))
    return out


def where(b: Block) -> str:
    return f"{b.page.relative_to(ROOT)}:{b.line}"


def python_pages() -> list[Path]:
    return [p for p in PAGES if any(b.lang == "python" for b in blocks(p))]


def test_every_block_names_its_language():
    untagged = [where(b) for p in PAGES for b in blocks(p) if not b.lang]
    assert not untagged, f"fenced blocks without a language (python, sh, text, ...): {untagged}"


def test_python_blocks_are_found():
    found = {p.name: sum(b.lang == "python" for b in blocks(p)) for p in python_pages()}
    assert found.get("README.md", 0) >= 2 and found.get("rendering.md", 0) >= 2 and found.get("spec.md", 0) >= 1


def test_skip_markers_give_a_reason():
    for p in PAGES:
        for line in p.read_text(encoding="utf-8").splitlines():
            if "not-tested" in line:
                assert SKIP.search(line), f"{p.name}: a not-tested marker needs a reason: {line!r}"


@pytest.mark.parametrize("page", python_pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_python_blocks_run(page, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    # Blocks are written to run from the checkout's root: its shipped checkpoints are there.
    (tmp_path / "training").symlink_to(ROOT / "training", target_is_directory=True)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    namespace: dict = {"__name__": "__docs__"}
    for b in blocks(page):
        if b.lang != "python" or b.skip:
            continue
        if b.code.lstrip().startswith(">>>"):
            test = doctest.DocTestParser().get_doctest(b.code, namespace, where(b), str(page), b.line)
            runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
            failures = []
            runner.run(test, out=failures.append, clear_globs=False)
            assert runner.failures == 0, f"{where(b)}:\n" + "".join(failures)
        else:
            # Blank lines up to the fence keep the traceback's line numbers those of the page.
            exec(compile("\n" * b.line + b.code, str(page), "exec"), namespace)
