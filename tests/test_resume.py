"""Training checkpoints survive kills: a SIGKILLed run resumes from its last periodic
checkpoint, a kill during a checkpoint write leaves the previous one intact, and a truncated
checkpoint file raises an error naming it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _scripts import import_script

ROOT = Path(__file__).resolve().parents[1]
TRAIN = ROOT / "training" / "train.py"
CONFIG = ROOT / "training" / "configs" / "residual_ppo.yaml"
SMALL = ["policy.net_arch=[16,16]", "num_envs=8", "num_threads=1", "ppo.n_steps=64", "ppo.batch_size=256",
         "ppo.n_epochs=2",
         "eval.every=100000000", "eval.random_episodes=1", "budget_seconds=null"]


def _checkpointing():
    return import_script("training", "checkpointing")


def _train_args(out: Path, logs: Path, timesteps: int, every: int) -> list[str]:
    args = [sys.executable, str(TRAIN), "--config", str(CONFIG), "--seed", "1", "--timesteps", str(timesteps),
            "--out", str(out), "--logdir", str(logs), "--no-progress", "--set", f"checkpoint_every={every}"]
    for s in SMALL:
        args += ["--set", s]
    return args


def test_a_sigkilled_run_resumes_from_its_last_checkpoint(tmp_path):
    pytest.importorskip("stable_baselines3")
    pytest.importorskip("yaml")
    ck = _checkpointing()
    out, logs = tmp_path / "run", tmp_path / "logs"
    proc = subprocess.Popen(_train_args(out, logs, 8192, 1024), cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 300
    while len(ck.checkpoints(logs)) < 2:
        assert proc.poll() is None, proc.stderr.read()[-3000:]
        assert time.monotonic() < deadline, "no checkpoint written in 300 s"
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    assert not (out / "train_info.json").exists()  # killed before the end
    last = ck.latest(logs)
    at = ck.verify(last)["num_timesteps"]
    assert 0 < at < 8192

    r = subprocess.run([sys.executable, str(TRAIN), "--resume", str(out), "--no-progress"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert f"resuming from {last} at {at} timesteps" in r.stderr
    info = json.loads((out / "train_info.json").read_text())
    assert info["timesteps"] >= 8192
    # The learning curve holds the rows before the kill and the final one after it.
    rows = (out / "learning_curve.csv").read_text().strip().splitlines()
    assert rows[0].startswith("timesteps,") and int(rows[1].split(",")[0]) == 0
    assert int(rows[-1].split(",")[0]) >= 8192
    # The checkpoint's model holds the count the run went on from (the shipped model.zip is
    # the selected policy's, which may be an earlier one).
    from stable_baselines3 import PPO

    assert PPO.load(last / "model.zip", device="cpu").num_timesteps == at


_WRITER = r"""
import sys, time, os
import checkpointing, numpy as np
from pathlib import Path

class Model:
    def __init__(self, n): self.num_timesteps = n
    def save(self, path): Path(path).write_bytes(os.urandom(1 << 16))

class Policy:
    def save(self, d): (Path(d) / "policy.npz").write_bytes(b"x" * 100)

class Callback:
    next_eval = next_ck = 0; eval_seconds = rollout_seconds = 0.0; rows = []; best = None

root = Path(sys.argv[2])
checkpointing.save(root / "step_000000100", Model(100), None, Policy(), Callback(), 1.0)
print("first", flush=True)
def stall(tmp):
    print("writing", flush=True)
    time.sleep(60)
checkpointing.save(root / "step_000000200", Model(200), None, Policy(), Callback(), 2.0, before_rename=stall)
"""


def test_a_kill_during_a_checkpoint_write_leaves_the_previous_one_intact(tmp_path):
    pytest.importorskip("torch")
    ck = _checkpointing()
    logs = tmp_path / "logs"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT / "training"), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(ROOT / "training"), str(logs / "checkpoints")],
                            stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout.readline().strip() == "first"
    assert proc.stdout.readline().strip() == "writing"  # the second checkpoint is being written
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stdout.close()
    found = ck.checkpoints(logs)
    assert [p.name for p in found] == ["step_000000100"]
    assert ck.verify(found[0])["num_timesteps"] == 100
    assert ck.latest(logs) == found[0]
    # The interrupted write left only its temporary directory, which the next save removes.
    assert [p.name.startswith(".step_000000200.tmp-") for p in (logs / "checkpoints").iterdir()].count(True) == 1


def test_a_truncated_checkpoint_raises_an_error_naming_the_file(tmp_path):
    ck = _checkpointing()
    d = tmp_path / "logs" / "checkpoints" / "step_000000100"
    d.mkdir(parents=True)
    for name, data in (("model.zip", os.urandom(4096)), ("trainer.pkl", b"y" * 64)):
        (d / name).write_bytes(data)
    files = {p.name: {"bytes": p.stat().st_size, "sha256": ck._sha256(p)} for p in d.iterdir()}
    (d / "manifest.json").write_text(json.dumps({"num_timesteps": 100, "wall_seconds": 1.0, "files": files}))
    assert ck.verify(d)["num_timesteps"] == 100
    with (d / "model.zip").open("r+b") as f:
        f.truncate(1000)
    with pytest.raises(ck.CheckpointError, match=r"model\.zip: expected 4096 bytes, got 1000"):
        ck.verify(d)
    (d / "model.zip").write_bytes(os.urandom(4096))  # same size, other bytes
    with pytest.raises(ck.CheckpointError, match=r"model\.zip: its SHA-256 does not match"):
        ck.verify(d)
    (d / "manifest.json").write_text('{"num_timesteps": 1')
    with pytest.raises(ck.CheckpointError, match=r"manifest\.json: expected a checkpoint manifest"):
        ck.verify(d)
    with pytest.raises(ck.CheckpointError, match="expected a periodic checkpoint to resume from"):
        ck.latest(tmp_path / "elsewhere")
