"""The docs' stated counts, defaults and measured figures against their sources.

* The vendored rapier's patches: vendor/README.md numbers them, each naming files of
  vendor/rapier3d-0.36.1-a1posture.patch, and every file the patch changes is named by one;
  the README and vendor/README.md state that many.
* The defaults the docs name are the code's: the physics default's settings (docs/physics.md
  and the README), `IMPULSE_JOINTS`, the command generator the env uses.
* Instruction counts per W1 step (callgrind) are benchmarks/results/step_cost.json's
  (written by benchmarks/step_cost.py; nothing here runs callgrind).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from a1posture import ENV_KWARGS, IMPULSE_JOINTS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
VENDOR = ROOT / "vendor"
WORDS = ["no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten", "eleven", "twelve"]
FIGURE = re.compile(r"(\d+\.\d\d) M\b")


def text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def numbered_patches() -> list[str]:
    """The items of vendor/README.md's numbered list under "## The patches"."""
    section = text(VENDOR / "README.md").split("## The patches", 1)[1].split("\n## ", 1)[0]
    return re.split(r"^\d+\. ", section, flags=re.M)[1:]


def patched_files() -> list[str]:
    patch = text(next(VENDOR.glob("rapier3d-*-a1posture.patch")))
    return [line.split()[1].split("/src/", 1)[1] for line in patch.splitlines() if line.startswith("+++ ")]


def test_every_patch_names_patched_files_and_every_patched_file_a_patch():
    items, files = numbered_patches(), patched_files()
    named = [set(re.findall(r"`([\w/]+\.rs)`", item)) for item in items]
    for k, names in enumerate(named, 1):
        assert any(f.endswith(n) for n in names for f in files), f"patch {k} names no file of the patch: {names}"
    # dynamics/mod.rs holds only the switches that turn the patches off one by one
    for f in files:
        if f != "dynamics/mod.rs":
            assert any(f.endswith(n) for names in named for n in names), f"{f} is patched but no patch names it"


def test_the_stated_patch_count_is_the_patches():
    n = len(numbered_patches())
    stated = f"{WORDS[n]} patches"
    assert stated in text(README), f"README should say {stated!r}"
    assert stated in text(VENDOR / "README.md").splitlines()[0]
    for page in [*PAGES, VENDOR / "README.md"]:
        for word in re.findall(r"\b(\w+) patches\b", text(page)):
            if word in WORDS and word != WORDS[n]:
                pytest.fail(f"{page.name} speaks of {word} patches; there are {n}")


def test_the_physics_default_named_in_the_docs_is_the_code_s():
    k = ENV_KWARGS
    phrase = (f"{k['solver_iterations']} substeps × {k['pgs_iterations']} PGS sweeps, "
              f"{k['contact_frequency']:g} Hz contacts")
    assert phrase in text(README)
    impulse = {**ENV_KWARGS, **IMPULSE_JOINTS}
    assert (f"({impulse['solver_iterations']} substeps × {impulse['pgs_iterations']} sweeps, "
            f"{impulse['contact_frequency']:g} Hz)") in text(README)
    rows = dict(re.findall(r"^\| `(\w+)`[^|]*\| ([^|]+) \|", text(ROOT / "docs" / "physics.md"), re.M))
    assert rows["joint_model"] == f'`"{k["joint_model"]}"`'
    assert rows["physics_dt"] == f"{k['physics_dt']:g} s"
    assert rows["solver_iterations"] == str(k["solver_iterations"])
    assert rows["pgs_iterations"] == str(k["pgs_iterations"])
    assert rows["contact_frequency"] == f"{k['contact_frequency']:g} Hz, {k['contact_damping_ratio']:g}"
    assert rows["contact_prediction"] == f"{k['contact_prediction'] * 1000:g} mm"
    assert rows["kp"] == f"{k['kp']:g} N·m/rad, {k['kd']:g} N·m·s/rad"


def test_the_command_generator_named_in_the_docs_is_the_one_the_env_uses():
    named = re.search(r"The default\s+draw \(`task::(\w+(?:::\w+)?)`", text(ROOT / "docs" / "task.md"))
    assert named, "docs/task.md names the default command generator"
    source = "".join(text(p) for p in (ROOT / "rust" / "core" / "src").rglob("*.rs"))
    call = named[1] + "("
    # the env's reset builds it for CommandMode::Random
    random_arm = source[source.index("CommandMode::Random =>"):][:600]
    assert call in random_arm, f"docs/task.md names {named[1]}, the env calls another generator"


@pytest.fixture(scope="module")
def step_cost() -> dict[str, float]:
    rows = json.loads(text(ROOT / "benchmarks" / "results" / "step_cost.json"))["rows"]
    return {name: r["instructions_per_step"] / 1e6 for name, r in rows.items()}


def figures(select) -> list[tuple[str, str]]:
    """(where, figure) of every `x.xx M` on the lines of README and docs that `select` keeps."""
    out = []
    for page in PAGES:
        for n, line in enumerate(text(page).splitlines(), 1):
            if select(line):
                out += [(f"{page.name}:{n}", m) for m in FIGURE.findall(line)]
    return out


def test_the_step_costs_in_the_docs_are_the_measured_ones(step_cost):
    def default(line):
        return "M instructions" in line and "default" in line and "impulse" not in line

    def impulse(line):
        return "impulse" in line and "M" in line and "upstream" not in line

    def articulated(line):
        return "articulated" in line and "4 × 8" in line or "with the articulated solver" in line

    for name, select in (("default", default), ("impulse_joints", impulse), ("articulated", articulated)):
        found = figures(select)
        assert found, f"no {name} step cost found in the docs"
        want = f"{step_cost[name]:.2f}"
        wrong = [(where, f) for where, f in found if f != want]
        assert not wrong, f"{name}: step_cost.json has {want} M instructions, the docs say {wrong}"
