#!/usr/bin/env python3
"""Check that vendor/rapier3d is the crates.io rapier3d release plus our patch, nothing else.

Fetches the release with cargo (a throwaway project depending on ``rapier3d = "=VERSION"``,
no patch section), checks the ``.crate`` against the checksum recorded in
``vendor/rapier3d-VERSION.crate.sha256``, unpacks it, applies
``vendor/rapier3d-VERSION-a1posture.patch``, adds the files listed in ``vendor/ADDED``
(files that are not in the crate, each with its sha256) and compares the result with
``vendor/rapier3d`` file by file. Exits 1 with a message on any difference.

Needs only cargo (and crates.io), ``patch`` and ``diff``. ``--write-patch`` first rewrites
the patch as the diff from the release to ``vendor/rapier3d`` (after an edit there);
``--upstream DIR`` leaves the unpatched release in DIR (for rebasing onto a new release).
"""

from __future__ import annotations

import argparse
import filecmp
import hashlib
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
VENDOR = ROOT / "vendor"
CRATE = "rapier3d"
VERSION = "0.36.1"


def fail(msg: str) -> None:
    print(f"vendor-check: FAILED: {msg}", file=sys.stderr)
    sys.exit(1)


def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def recorded_checksum() -> str:
    text = (VENDOR / f"{CRATE}-{VERSION}.crate.sha256").read_text().split()
    return text[0]


def fetch_crate(work: Path) -> tuple[Path, str]:
    """Fetches the release with cargo; returns the .crate path and the index checksum."""
    proj = work / "probe"
    (proj / "src").mkdir(parents=True)
    (proj / "Cargo.toml").write_text(
        '[package]\nname = "vendor-check-probe"\nversion = "0.0.0"\nedition = "2021"\n\n'
        f'[dependencies]\n{CRATE} = "={VERSION}"\n\n[workspace]\n'
    )
    (proj / "src" / "lib.rs").write_text("")
    env = dict(os.environ, CARGO_TARGET_DIR=str(work / "target"))
    res = subprocess.run(
        ["cargo", "fetch", "--quiet"], cwd=proj, env=env, capture_output=True, text=True
    )
    if res.returncode != 0:
        fail(f"cargo fetch of {CRATE} {VERSION} failed:\n{res.stderr}")
    lock = (proj / "Cargo.lock").read_text()
    entry = lock.split(f'name = "{CRATE}"\nversion = "{VERSION}"\n', 1)
    if len(entry) != 2 or "checksum = " not in entry[1].split("[[package]]")[0]:
        fail(f"no checksum for {CRATE} {VERSION} in the probe's Cargo.lock")
    index_sum = entry[1].split('checksum = "', 1)[1].split('"', 1)[0]
    cargo_home = Path(os.environ.get("CARGO_HOME", Path.home() / ".cargo"))
    crates = sorted(cargo_home.glob(f"registry/cache/*/{CRATE}-{VERSION}.crate"))
    if not crates:
        fail(f"cargo fetched {CRATE} {VERSION} but no .crate is under {cargo_home}/registry/cache")
    for c in crates:
        if sha256(c) == index_sum:
            return c, index_sum
    return crates[0], index_sum


def compare(expected: Path, actual: Path) -> list[str]:
    """Paths (relative) that differ, or exist on one side only."""
    diffs: list[str] = []

    def walk(cmp: filecmp.dircmp, prefix: str) -> None:
        diffs.extend(f"only upstream+patch: {prefix}{n}" for n in sorted(cmp.left_only))
        diffs.extend(f"only in vendor/rapier3d: {prefix}{n}" for n in sorted(cmp.right_only))
        diffs.extend(f"differs: {prefix}{n}" for n in sorted(cmp.funny_files))
        _, mismatch, errors = filecmp.cmpfiles(
            cmp.left, cmp.right, cmp.common_files, shallow=False
        )
        diffs.extend(f"differs: {prefix}{n}" for n in sorted(mismatch + errors))
        for name, sub in sorted(cmp.subdirs.items()):
            walk(sub, f"{prefix}{name}/")

    walk(filecmp.dircmp(expected, actual, ignore=[]), "")
    return diffs


def added_files() -> list[tuple[str, str]]:
    """(sha256, path) of each file vendor/ADDED lists."""
    out = []
    for line in (VENDOR / "ADDED").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            digest, rel = line.split(maxsplit=1)
            out.append((digest, rel))
    return out


def write_patch(work: Path, pristine: Path, patch: Path, added: list[tuple[str, str]]) -> None:
    """Rewrites `patch` as `diff -ruN a b` from the release (a) to vendor/rapier3d (b)."""
    shutil.copytree(pristine, work / "a")
    shutil.copytree(VENDOR / CRATE, work / "b")
    for _, rel in added:
        (work / "b" / rel).unlink()
    res = subprocess.run(["diff", "-ruN", "a", "b"], cwd=work, capture_output=True, text=True)
    if res.returncode > 1:
        fail(f"diff failed: {res.stderr}")
    # No timestamps in the file headers: the patch then changes only with the code.
    lines = [
        line.split("\t", 1)[0] if line.startswith(("--- ", "+++ ")) else line
        for line in res.stdout.splitlines(keepends=True)
    ]
    patch.write_text("".join(line if line.endswith("\n") else line + "\n" for line in lines))
    print(f"vendor-check: wrote {patch.relative_to(ROOT)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--upstream", type=Path, help="leave the unpatched release here")
    ap.add_argument(
        "--write-patch",
        action="store_true",
        help="rewrite the patch as the diff from the release to vendor/rapier3d, then check",
    )
    args = ap.parse_args()

    want = recorded_checksum()
    with tempfile.TemporaryDirectory(prefix="vendor-check-") as tmp:
        work = Path(tmp)
        crate, index_sum = fetch_crate(work)
        if index_sum != want:
            fail(
                f"the crates.io index lists {CRATE} {VERSION} with sha256 {index_sum}, "
                f"vendor/ records {want}"
            )
        got = sha256(crate)
        if got != want:
            fail(f"{crate} has sha256 {got}, vendor/ records {want}")

        with tarfile.open(crate) as tar:
            try:
                tar.extractall(work / "src", filter="data")
            except TypeError:  # Python < 3.11.4 has no extraction filters
                tar.extractall(work / "src")
        pristine = work / "src" / f"{CRATE}-{VERSION}"
        if args.upstream:
            shutil.rmtree(args.upstream, ignore_errors=True)
            shutil.copytree(pristine, args.upstream)
        patch = VENDOR / f"{CRATE}-{VERSION}-a1posture.patch"
        added = added_files()
        if args.write_patch:
            write_patch(work, pristine, patch, added)
        tree = work / "tree"
        shutil.copytree(pristine, tree)
        res = subprocess.run(
            ["patch", "-p1", "--quiet", "--batch", "--no-backup-if-mismatch", "-d", str(tree)],
            stdin=patch.open("rb"),
            capture_output=True,
            text=True,
        )
        if res.returncode != 0:
            fail(f"{patch.name} does not apply to the crates.io release:\n{res.stdout}{res.stderr}")

        for digest, rel in added:
            src = VENDOR / CRATE / rel
            if not src.is_file():
                fail(f"vendor/ADDED lists {rel}, which is not in vendor/{CRATE}")
            if sha256(src) != digest:
                fail(f"vendor/{CRATE}/{rel} has sha256 {sha256(src)}, vendor/ADDED records {digest}")
            if (tree / rel).exists():
                fail(f"vendor/ADDED lists {rel}, but the crate ships it: drop it from ADDED")
            (tree / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, tree / rel)

        diffs = compare(tree, VENDOR / CRATE)
        if diffs:
            for d in [d for d in diffs if d.startswith("differs: ")][:3]:
                rel = d.removeprefix("differs: ")
                out = subprocess.run(
                    ["diff", "-u", str(tree / rel), str(VENDOR / CRATE / rel)],
                    capture_output=True,
                    text=True,
                ).stdout.splitlines()
                print("\n".join(out[:30]), file=sys.stderr)
            shown = "\n  ".join(diffs[:40])
            more = f"\n  ... and {len(diffs) - 40} more" if len(diffs) > 40 else ""
            fail(
                f"vendor/{CRATE} is not the crates.io {CRATE} {VERSION} + {patch.name}:\n  "
                f"{shown}{more}\nEither regenerate the patch (vendor/README.md, 'Changing "
                "the patches') or undo the edit."
            )
    print(f"vendor-check: vendor/{CRATE} = crates.io {CRATE} {VERSION} (sha256 {want[:16]}…) + patch")


if __name__ == "__main__":
    main()
