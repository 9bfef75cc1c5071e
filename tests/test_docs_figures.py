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
    random_arm = source[source.index("CommandMode::Random => {"):][:600]
    assert call in random_arm, f"docs/task.md names {named[1]}, the env calls another generator"


@pytest.fixture(scope="module")
def step_cost() -> dict[str, float]:
    rows = json.loads(text(ROOT / "benchmarks" / "results" / "step_cost.json"))["rows"]
    return {name: r["instructions_per_step"] / 1e6 for name, r in rows.items()}


KEYWORDS = {"default": "default", "impulse": "impulse_joints", "articulated": "articulated"}
#: Table rows (their first cell) that state one of the three settings' step cost.
ROWS = {"impulse 8 × 16": "impulse_joints", "impulse joints (`IMPULSE_JOINTS`)": "impulse_joints",
        "articulated 4 × 8": "articulated", "articulated 4 × 8 (§6)": "articulated",
        "4 × 4, 100 Hz (default)": "default"}


def statements(page: Path) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """(where, text) of each table row and of each prose sentence of `page`."""
    rows, sentences, para, start = [], [], [], 0
    for n, line in enumerate([*text(page).splitlines(), ""], 1):
        if line.startswith("|"):
            rows.append((f"{page.name}:{n}", line))
        elif line.strip():
            start = start if para else n
            para.append(line)
            continue
        if para:
            joined = " ".join(para)
            sentences += [(f"{page.name}:{start}", x) for x in re.split(r"(?<=[.;])\s+(?=[A-Z(`])", joined)]
            para = []
    return rows, sentences


def step_cost_claims() -> list[tuple[str, str, str]]:
    """(where, setting, figure) of every stated step cost of the default, the impulse joints
    and the articulated solver: a table row named in ROWS, or an `x.xx M` in a sentence about
    instructions whose nearest setting word (within 80 characters) names the setting."""
    out = []
    for page in PAGES:
        rows, sentences = statements(page)
        for where, row in rows:
            setting = ROWS.get(row.split("|")[1].strip().strip("*"))
            out += [(where, setting, f) for f in FIGURE.findall(row)] if setting else []
        for where, s in sentences:
            if "instruction" not in s or "upstream" in s:
                continue
            for m in FIGURE.finditer(s):
                near = [(abs(k.start() - m.start()), KEYWORDS[k[0]]) for k in re.finditer("|".join(KEYWORDS), s)]
                near = [d for d in near if d[0] <= 80]
                if near:
                    out.append((where, min(near)[1], m[1]))
    return out


def test_the_step_costs_in_the_docs_are_the_measured_ones(step_cost):
    claims = step_cost_claims()
    for name in step_cost:
        assert any(setting == name for _, setting, _ in claims), f"no {name} step cost found in the docs"
    wrong = [(where, setting, f) for where, setting, f in claims if f != f"{step_cost[setting]:.2f}"]
    assert not wrong, f"step_cost.json has {step_cost}; the docs say (where, setting, M instructions) {wrong}"


def test_the_one_env_call_time_in_the_docs_is_the_measured_one():
    measured = json.loads(text(ROOT / "benchmarks" / "results" / "step_cost.json"))["rows"]["default"]["call_us"]
    stated = re.search(r"`Simulator\.step` call took (\d+) µs", text(ROOT / "docs" / "performance.md"))
    assert stated and int(stated[1]) == round(measured), (stated and stated[1], measured)


def test_the_throughput_figures_in_the_docs_are_the_committed_benchmark_run():
    """README.md, docs/performance.md and docs/physics.md state `make bench`'s figures only
    inside blocks that benchmarks/perf_doc.py renders from benchmarks/results/throughput.json,
    and every such block is what that JSON gives."""
    from _scripts import import_script

    perf_doc = import_script("benchmarks", "perf_doc")
    blocks = [m["name"] for p in perf_doc.PAGES for m in perf_doc.BLOCK.finditer(text(p))]
    assert {"readme-speed", "summary", "table", "overhead", "memory"} <= set(blocks), blocks
    assert perf_doc.stale() == [], "run benchmarks/perf_doc.py after make bench"


def test_no_throughput_table_outside_a_generated_block():
    """A table with an env steps/s column in the README or docs/ sits inside a figures block
    (history under docs/notes/ excepted)."""
    from _scripts import import_script

    perf_doc = import_script("benchmarks", "perf_doc")
    for page in PAGES:
        body = perf_doc.BLOCK.sub("", text(page))
        loose = [line for line in body.splitlines() if line.startswith("|") and "env steps/s |" in line]
        assert not loose, f"{page.name}: a throughput table outside a generated block: {loose}"
