"""Periodic training checkpoints that a run resumes from, written so that a kill never leaves a
truncated one.

A checkpoint is a directory `<logdir>/checkpoints/step_<timesteps>/` holding

- `model.zip`: the SB3 model (policy and optimiser state, timestep and update counts),
- `vecnormalize.pkl`: the observation and reward normalisation statistics (if any),
- `policy.npz` / `policy.json`: the deployable policy at that point (a1posture.policies),
- `trainer.pkl`: the training loop's own state (the evaluation and checkpoint schedule, the
  learning curve so far, the best evaluation) and the Python, NumPy and torch RNG states,
- `manifest.json`, written last: the size and SHA-256 of every file above.

An RLlib run's checkpoint (`save_rllib`, training/train_rllib.py) holds `algo/` (RLlib's own
checkpoint of the algorithm) in place of the SB3 files, and the manifest covers every file
under it.

It is first written into a temporary sibling directory (`.step_<timesteps>.tmp-<pid>`), each
file flushed and fsynced, then renamed into place in one `os.replace`, so a process killed at
any point leaves either the complete checkpoint or none (the temporary directory is removed on
the next save). Loading checks every file against the manifest and raises `CheckpointError`
naming the file that is missing, truncated or altered.

On resume the learning-rate and clip schedules go on from the checkpoint's timestep count (SB3
computes them from `num_timesteps / total_timesteps`), and the environments are reseeded from
the run's seed and that count: a resumed run is reproducible from its checkpoint, though not
bit-identical to the uninterrupted run (whose episodes in progress at the checkpoint went on).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import pickle
import random
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

MANIFEST = "manifest.json"
TRAINER = "trainer.pkl"
PREFIX = "step_"
# The training loop's state saved with each checkpoint (attributes of its callback).
CALLBACK_STATE = ("next_eval", "next_ck", "eval_seconds", "rollout_seconds", "rows", "best")


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be loaded: a missing, truncated or altered file (named)."""


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def rng_state() -> dict[str, Any]:
    """The Python, NumPy and torch random generators' states."""
    import torch

    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state()}


def set_rng_state(state: dict[str, Any]) -> None:
    import torch

    random.setstate(state["python"])
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])


def _begin(directory: Path) -> Path:
    """A fresh temporary sibling of `directory` to write a checkpoint into (stale ones left by
    a process killed while writing are removed)."""
    parent = directory.parent
    parent.mkdir(parents=True, exist_ok=True)
    for stale in parent.glob(f".{PREFIX}*.tmp-*"):
        shutil.rmtree(stale, ignore_errors=True)
    tmp = parent / f".{directory.name}.tmp-{os.getpid()}"
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir()
    return tmp


def _commit(tmp: Path, directory: Path, trainer: dict[str, Any], num_timesteps: int, wall_seconds: float,
            before_rename=None) -> Path:
    """Writes `trainer` (pickled) and the manifest of every file under `tmp` (relative paths,
    sizes, SHA-256), fsyncs them and renames `tmp` to `directory` in one step."""
    with (tmp / TRAINER).open("wb") as f:
        pickle.dump(trainer, f)
    files = sorted(p for p in tmp.rglob("*") if p.is_file())
    for p in files:
        _fsync(p)
    manifest = {"num_timesteps": int(num_timesteps), "wall_seconds": float(wall_seconds),
                "files": {p.relative_to(tmp).as_posix(): {"bytes": p.stat().st_size, "sha256": _sha256(p)}
                          for p in files}}
    (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2) + "\n")
    _fsync(tmp / MANIFEST)
    if before_rename is not None:
        before_rename(tmp)
    if directory.exists():
        shutil.rmtree(directory)
    os.replace(tmp, directory)
    _fsync(directory.parent)
    return directory


def save(directory: Path, model, vecnormalize, policy, callback, wall_seconds: float, *,
         before_rename=None) -> Path:
    """Writes a checkpoint of `model` (and `vecnormalize`, `policy`, the state of `callback`,
    the run's `wall_seconds` so far) into `directory` atomically; returns it.
    `before_rename(tmp)` is called with the complete temporary directory just before it is
    renamed (the tests kill the process there)."""
    directory = Path(directory)
    tmp = _begin(directory)
    policy.save(tmp)
    model.save(tmp / "model.zip")
    if vecnormalize is not None:
        vecnormalize.save(str(tmp / "vecnormalize.pkl"))
    trainer = {
        "callback": {k: getattr(callback, k) for k in CALLBACK_STATE},
        "num_timesteps": int(model.num_timesteps),
        "rng": rng_state(),
    }
    return _commit(tmp, directory, trainer, int(model.num_timesteps), wall_seconds, before_rename)


def save_rllib(directory: Path, algo, policy, state: dict[str, Any], num_timesteps: int, wall_seconds: float, *,
               before_rename=None) -> Path:
    """A periodic checkpoint of an RLlib run, written as `save` writes one: the algorithm's
    own checkpoint (`algo.save_to_path`, in `algo/`: learner, optimiser, module, the env
    runners' connector state such as the observation filter, and the metrics behind the
    schedules), the deployable `policy`, the training loop's `state` and the RNG states."""
    directory = Path(directory)
    tmp = _begin(directory)
    policy.save(tmp)
    algo.save_to_path(str((tmp / "algo").resolve()))
    trainer = {"loop": state, "num_timesteps": int(num_timesteps), "rng": rng_state()}
    return _commit(tmp, directory, trainer, num_timesteps, wall_seconds, before_rename)


def load_rllib(directory: Path, algo) -> dict[str, Any]:
    """Restores the RLlib checkpoint in `directory` into `algo` (built from the run's config)
    and the RNG states; returns the training loop's state. Raises `CheckpointError` for a
    corrupt checkpoint."""
    directory = Path(directory)
    verify(directory)
    try:
        with (directory / TRAINER).open("rb") as f:
            trainer = pickle.load(f)
        algo.restore_from_path(str((directory / "algo").resolve()))
    except Exception as e:  # a file that passed its checksum but does not load
        raise CheckpointError(f"{directory}: cannot load the checkpoint ({type(e).__name__}: {e})") from e
    set_rng_state(trainer["rng"])
    return trainer["loop"]


def verify(directory: Path) -> dict[str, Any]:
    """The manifest of the checkpoint in `directory` after checking every file against it;
    `CheckpointError` naming the first file that is missing, truncated or altered."""
    directory = Path(directory)
    mpath = directory / MANIFEST
    try:
        manifest = json.loads(mpath.read_text())
        files = manifest["files"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise CheckpointError(f"{mpath}: expected a checkpoint manifest, got {type(e).__name__}: {e}") from None
    for name, want in files.items():
        p = directory / name
        if not p.is_file():
            raise CheckpointError(f"{p}: missing from the checkpoint")
        size = p.stat().st_size
        if size != want["bytes"]:
            raise CheckpointError(f"{p}: expected {want['bytes']} bytes, got {size} (truncated or altered)")
        if _sha256(p) != want["sha256"]:
            raise CheckpointError(f"{p}: its SHA-256 does not match the manifest (corrupt)")
    return manifest


def checkpoints(logdir: Path) -> list[Path]:
    """The complete checkpoint directories of a run, oldest first (by timestep count)."""
    root = Path(logdir) / "checkpoints"
    if not root.is_dir():
        return []
    found = [p for p in root.iterdir() if p.is_dir() and p.name.startswith(PREFIX) and (p / MANIFEST).is_file()]
    return sorted(found, key=lambda p: int(p.name[len(PREFIX):]))


def latest(logdir: Path) -> Path:
    """The last periodic checkpoint of the run logging to `logdir`."""
    found = checkpoints(logdir)
    if not found:
        raise CheckpointError(f"{Path(logdir) / 'checkpoints'}: expected a periodic checkpoint to resume from, "
                              "found none")
    return found[-1]


def load(directory: Path, algo_cls, venv, callback) -> Any:
    """Restores the checkpoint in `directory`: returns the model (bound to `venv`), with the
    normalisation statistics copied into `venv`'s VecNormalize, the callback's state and the
    RNG states restored. Raises `CheckpointError` for a corrupt checkpoint."""
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    directory = Path(directory)
    verify(directory)
    try:
        with (directory / TRAINER).open("rb") as f:
            trainer = pickle.load(f)
        model = algo_cls.load(directory / "model.zip", env=venv)
        vn_path = directory / "vecnormalize.pkl"
        v = venv
        while isinstance(v, VecEnvWrapper) and not isinstance(v, VecNormalize):
            v = v.venv
        if vn_path.is_file() and isinstance(v, VecNormalize):
            with vn_path.open("rb") as f:
                saved = pickle.load(f)
            v.obs_rms, v.ret_rms = saved.obs_rms, saved.ret_rms
    except CheckpointError:
        raise
    except Exception as e:  # a file that passed its checksum but does not load
        raise CheckpointError(f"{directory}: cannot load the checkpoint ({type(e).__name__}: {e})") from e
    for k, value in trainer["callback"].items():
        setattr(callback, k, value)
    set_rng_state(trainer["rng"])
    return model


def run_config(run: Path, timesteps: int | None = None) -> dict[str, Any]:
    """The config of the run whose output directory is `run` (its config.yaml, as train.py
    wrote it), with `timesteps` as the new total if given."""
    import yaml

    path = Path(run) / "config.yaml"
    try:
        cfg = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise CheckpointError(f"{path}: expected the config of a training run, got {type(e).__name__}: {e}") from None
    if not isinstance(cfg, dict) or not cfg.get("logdir") or not cfg.get("out"):
        raise CheckpointError(f"{path}: expected a training run's config with 'out' and 'logdir'")
    if timesteps is not None:
        cfg["total_timesteps"] = int(timesteps)
    return cfg


def resume(cfg: dict[str, Any], logdir: Path, curve_path: Path, make_env, make_callback):
    """The model, environments, callback and start time of a run resumed from its last
    periodic checkpoint in `logdir` (`make_env(cfg, seed)` and `make_callback(cfg, venv,
    curve_path, logdir, t_start)` as in training/train.py). The learning curve file is rewritten
    with the rows up to the checkpoint, and the wall clock goes on from the checkpoint's."""
    if cfg["algo"] == "ppo":
        from stable_baselines3 import PPO as algo_cls
    else:
        from stable_baselines3 import SAC as algo_cls
    ck = latest(logdir)
    manifest = verify(ck)
    n = int(manifest["num_timesteps"])
    venv = make_env(cfg, resume_seed(cfg["seed"], n))
    t_start = time.perf_counter() - float(manifest["wall_seconds"])
    cb = make_callback(cfg, venv, curve_path, logdir, t_start)
    model = load(ck, algo_cls, venv, cb)
    with Path(curve_path).open("w", newline="") as f:
        if cb.rows:
            w = csv.DictWriter(f, list(cb.rows[0]))
            w.writeheader()
            w.writerows(cb.rows)
    print(f"resuming from {ck} at {n} timesteps", file=sys.stderr)
    return model, venv, cb, t_start


def resume_seed(seed: int, num_timesteps: int) -> int:
    """The environments' seed for a run resumed at `num_timesteps`."""
    return (int(seed) * 1_000_003 + int(num_timesteps)) % (2**31)
