"""The throughput figures of README.md, docs/performance.md and docs/physics.md, written from the benchmark's JSON.

`make bench` (benchmarks/throughput.py) writes `benchmarks/results/throughput.json`; the
committed copy of that file is the source of every `make bench` figure the README,
docs/performance.md and docs/physics.md state. Each figure block in those pages sits between

    <!-- figures: NAME (benchmarks/results/throughput.json) -->
    ...
    <!-- /figures -->

and is rendered here from the JSON. `--check` fails when a page's block differs from what the
JSON gives (tests/test_docs_figures.py runs that check), so a figure cannot drift from its
measurement; after a new `make bench`, run this script to rewrite the blocks.

Run:  .venv/bin/python benchmarks/perf_doc.py            # rewrite the blocks
      .venv/bin/python benchmarks/perf_doc.py --check    # exit 1 if a page is stale
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable

from common import REPO, RESULTS_DIR
from peers import kilo as k

SOURCE = RESULTS_DIR / "throughput.json"
PAGES = (REPO / "README.md", REPO / "docs" / "performance.md", REPO / "docs" / "physics.md")
BLOCK = re.compile(
    r"(<!-- figures: (?P<name>[\w-]+) \(benchmarks/results/throughput\.json\) -->\n)(?P<body>.*?)(<!-- /figures -->)",
    re.S,
)


def _rate(data: dict, key: str) -> float:
    return data["results"][key]["median"]


def when(data: dict) -> str:
    m = data["machine"]
    loads = [round(x[0], 1) for x in data["load_average_per_round"]]
    return (f"`make bench` at {m['time'][:16].replace('T', ' ')} UTC ({data['repeats']} interleaved rounds of "
            f"{data['seconds']:g} s; 1-minute load {min(loads):g}–{max(loads):g} over the rounds; MuJoCo "
            f"{m.get('mujoco', '?')})")


def readme_table(data: dict) -> str:
    """The README's speed table: each peer row with ours over it (1 env on 1 thread against one
    process; 64 envs on 2 threads against two processes or 64 rollout envs)."""
    r = data["results"]
    rows = [
        ("mj1_e004", "MuJoCo, elliptic, noslip, dt 0.004, 1 process", "w1_1x1", True),
        ("mj1_e005", "MuJoCo, elliptic, noslip, dt 0.005, 1 process (misses only the drift tolerance)", "w1_1x1", False),
        ("mj1_e005n", "MuJoCo, elliptic, no noslip, dt 0.005, 1 process (the same)", "w1_1x1", False),
        ("mj1_002", "MuJoCo, soft, dt 0.002, 1 process", "w1_1x1", False),
        ("mj1_005", "MuJoCo, soft, dt 0.005, 1 process", "w1_1x1", False),
        ("mj2_005", "MuJoCo, soft, dt 0.005, 2 processes", "w1_64x2", True),
        ("rollout_005", "`mujoco.rollout`, soft, dt 0.005, 64 envs, 2 threads", "w1_64x2", False),
        ("pb2", "PyBullet, dt 0.002, 2 processes", "w1_64x2", False),
    ]
    out = ["| engine, setup | env steps/s | ours / it |", "|---|---|---|"]
    for key, label, ours, bold in rows:
        if key not in r or ours not in r:
            continue
        ratio = f"{_rate(data, ours) / _rate(data, key):.2f}×"
        note = " (1 env, 1 thread)" if ours == "w1_1x1" else " (64 envs, 2 threads)"
        out.append(f"| {label} | {k(_rate(data, key))} | {f'**{ratio}**' if bold else ratio}{note if bold else ''} |")
    for key, label in (("w1_1x1", "ours, `Simulator`, 1 env, 1 thread"), ("w1_64x2", "ours, `Simulator`, 64 envs, 2 threads"),
                       ("task_64x2", "ours, `A1PostureVectorEnv` (the task), 64 envs, 2 threads")):
        if key in r:
            out.append(f"| {label} | {k(_rate(data, key))} | |")
    return "\n".join(out) + f"\n\n{when(data)}.\n"


def summary_table(data: dict) -> str:
    """docs/performance.md's summary: the ratios the speed targets are read on."""
    t, r = data["targets"], data["results"]
    out = [f"{when(data)}:", "", "| measure | figure | target |", "|---|---|---|"]
    if "w1_1x1_vs_mj1_e004" in t:
        x = t["w1_1x1_vs_mj1_e004"]
        out.append("| W1, 1 env, 1 thread against MuJoCo at its fastest setting of the same fidelity (elliptic, "
                   f"impratio 100, noslip, dt 0.004), 1 process | **{x['of_medians']:.2f}×** (per-round median "
                   f"{x['median_per_round']:.2f}): {k(_rate(data, 'w1_1x1'))} against {k(_rate(data, 'mj1_e004'))} env "
                   "steps/s | ≥ 1.5× |")
    if "w1_64x2_vs_mj2_005" in t:
        x = t["w1_64x2_vs_mj2_005"]
        out.append(f"| W1, 64 envs × 2 threads against MuJoCo soft dt 0.005 in 2 processes | **{x['of_medians']:.2f}×** "
                   f"(per round {x['median_per_round']:.2f}): {k(_rate(data, 'w1_64x2'))} against "
                   f"{k(_rate(data, 'mj2_005'))} | ≥ 1.5× |")
    if "w1_64x2_vs_mj2_002" in t:
        out.append(f"| the same against MuJoCo soft dt 0.002 in 2 processes | {t['w1_64x2_vs_mj2_002']['of_medians']:.2f}× | |")
    if "w1_64x2_vs_pb2" in t:
        out.append(f"| PyBullet, 64 × 2 against 2 processes | {t['w1_64x2_vs_pb2']['of_medians']:.1f}× | |")
    if "scaling_w1_64" in t and "scaling_task_64" in t:
        out.append(f"| 2 threads / 1 thread at N = 64 (per-round medians) | W1 {t['scaling_w1_64']['median_per_round']:.2f}, "
                   f"task {t['scaling_task_64']['median_per_round']:.2f} | ≥ 1.8 |")
    if "task_64x2" in r:
        robust = ""
        if "robust_64x2" in t:
            robust = (f"; `randomize=\"robust\"` {k(_rate(data, 'task_robust_64x2'))} "
                      f"({t['robust_64x2']['median_per_round']:.2f}× per round)")
        out.append(f"| the task (`A1PostureVectorEnv`) at 64 × 2 | {k(_rate(data, 'task_64x2'))} env steps/s{robust} | "
                   "robust ≥ 0.9× |")
    ov = [t.get(f"overhead_{key}_64x{n}") for key in ("task", "w1") for n in (1, 2)]
    if all(ov):
        f = [f"{100 * o['fraction']:.1f} %" for o in ov]
        out.append(f"| time outside the Rust step at N = 64 | task {f[0]} (1 thread) and {f[1]} (2); W1 {f[2]} and {f[3]} | "
                   "≤ 5 % |")
    mem = [t.get(f"memory_{kind}") for kind in ("task", "w1")]
    if all(mem):
        out.append(f"| RSS growth from 10^5 to 10^6 batched env steps (N = 64) | task {100 * mem[0]['growth']:+.1f} %, "
                   f"W1 {100 * mem[1]['growth']:+.1f} % | < 1 % |")
    return "\n".join(out) + "\n"


def full_table(data: dict) -> str:
    """Every row of the run, with its ratios to the peers."""
    r = data["results"]
    bases = [("mj1_e004", "MJ 1p ell .004"), ("mj2_002", "MJ 2p .002"), ("mj2_005", "MJ 2p .005"), ("pb2", "PB 2p")]
    head = ["workload", "engine", "setup", "procs x thr", "env steps/s", "per CPU-s", *(f"/ {n}" for _, n in bases)]
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for row in r.values():
        cells = [row.get("workload", ""), row["engine"], row["setup"], f"{row['processes']} x {row['threads']}",
                 k(row["median"]), k(row["per_cpu_second"])]
        cells += [f"{row['median'] / r[b]['median']:.2f}" if b in r else "—" for b, _ in bases]
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def overhead_table(data: dict) -> str:
    """The overhead probe: where a batch step's wall time goes, N = 64."""
    o = data["overhead"]
    out = ["| batch | threads | wall / step | in the core | outside Rust | of which Python | of which binding | fraction |",
           "|---|---|---|---|---|---|---|---|"]
    for kind, name in (("task", "A1PostureVectorEnv.step"), ("w1", "Simulator step + state")):
        for n in (1, 2):
            x = o.get(f"{kind}_64x{n}")
            if x:
                binding = " + ".join(f"{key} {v:.0f}" for key, v in x["binding_us"].items())
                out.append(f"| {name} | {n} | {x['wall_us']:.0f} µs | {x['core_us']:.0f} µs | {x['outside_us']:.0f} µs | "
                           f"{x['python_us']:.0f} µs | {binding} µs | {100 * x['fraction']:.1f} % |")
    return "\n".join(out) + "\n"


def memory_lines(data: dict) -> str:
    out = []
    for m in data["memory"]:
        name = "Task `A1PostureVectorEnv`" if m["kind"] == "task" else "W1 `Simulator`"
        out.append(f"- {name}: {m['rss_first_kib'] / 1024:.1f} MiB after {m['first_env_steps']:,} env steps and "
                   f"{m['rss_last_kib'] / 1024:.1f} MiB after {m['last_env_steps']:,} ({100 * m['growth']:+.2f} %).")
    return "\n".join(out) + "\n"


RENDER: dict[str, Callable[[dict], str]] = {
    "readme-speed": readme_table,
    "summary": summary_table,
    "table": full_table,
    "overhead": overhead_table,
    "memory": memory_lines,
}


def rendered(page_text: str, data: dict) -> str:
    """`page_text` with every figure block rendered from `data`."""
    def one(m: re.Match) -> str:
        name = m["name"]
        if name not in RENDER:
            raise KeyError(f"unknown figure block {name!r}; known: {sorted(RENDER)}")
        return m.group(1) + RENDER[name](data) + m.group(4)

    return BLOCK.sub(one, page_text)


def stale(data: dict | None = None) -> list[str]:
    """The pages whose figure blocks differ from the JSON's (empty when all agree)."""
    data = json.loads(SOURCE.read_text()) if data is None else data
    return [str(p.relative_to(REPO)) for p in PAGES if rendered(p.read_text(encoding="utf-8"), data) != p.read_text(encoding="utf-8")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true", help="exit 1 when a page differs from the JSON")
    args = ap.parse_args(argv)
    data = json.loads(SOURCE.read_text())
    if args.check:
        bad = stale(data)
        for page in bad:
            print(f"{page}: its throughput figures differ from {SOURCE.relative_to(REPO)}; run benchmarks/perf_doc.py")
        return 1 if bad else 0
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        new = rendered(text, data)
        blocks = len(BLOCK.findall(text))
        if new != text:
            page.write_text(new, encoding="utf-8")
        print(f"{page.relative_to(REPO)}: {blocks} figure block(s) {'rewritten' if new != text else 'up to date'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
