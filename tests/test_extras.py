"""Missing optional packages: each raises ImportError naming its extra and a pip command."""

from __future__ import annotations

import importlib
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import tomllib
from _scripts import import_script
from a1posture._checks import EXTRAS, missing_extra, require

ROOT = Path(__file__).resolve().parents[1]
MESSAGE = r"needs {dist}, which is not installed \(it is in a1posture's '{extra}' extra\)\. Install it with: pip install"


def block(monkeypatch, *modules):
    """Makes `import m` raise ImportError for each module, as if it were not installed."""
    for m in modules:
        for name in [k for k in sys.modules if k == m or k.startswith(m + ".")]:
            monkeypatch.delitem(sys.modules, name)
        monkeypatch.setitem(sys.modules, m, None)


def test_extras_match_pyproject():
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    for extra, reqs in EXTRAS.items():
        assert tuple(declared[extra]) == reqs


def test_message_names_the_extra_and_pip_commands():
    msg = str(missing_extra("imageio_ffmpeg", "render", "writing .mp4"))
    assert msg.startswith("writing .mp4 needs imageio-ffmpeg")
    assert "pip install 'imageio-ffmpeg>=0.4'" in msg
    assert "pip install 'imageio>=2.30' 'imageio-ffmpeg>=0.4' 'matplotlib>=3.7' 'pygame>=2.1.3'" in msg
    with pytest.raises(ImportError, match=MESSAGE.format(dist="no-such-module", extra="render")):
        require("no_such_module", "render", "x")


def test_human_render_without_pygame(monkeypatch):
    block(monkeypatch, "pygame")
    monkeypatch.setenv("DISPLAY", ":99")
    env = gym.make("A1Posture-v0", render_mode="human", render_width=32, render_height=24)
    env.reset(seed=0)
    with pytest.raises(ImportError, match=r"render_mode='human' " + MESSAGE.format(dist="pygame", extra="render")):
        env.render()


@pytest.mark.parametrize("module, dist", [("imageio", "imageio"), ("imageio_ffmpeg", "imageio-ffmpeg")])
def test_mp4_video_without_imageio(monkeypatch, tmp_path, module, dist):
    from a1posture.video import VideoWriter

    if module != "imageio":
        pytest.importorskip("imageio")
    block(monkeypatch, module)
    with pytest.raises(ImportError, match=MESSAGE.format(dist=dist, extra="render")):
        VideoWriter(tmp_path / "x.mp4")


def test_demo_without_matplotlib(monkeypatch, tmp_path):
    from a1posture import demo

    block(monkeypatch, "matplotlib")
    with pytest.raises(ImportError, match="the posture demo " + MESSAGE.format(dist="matplotlib", extra="render")):
        demo.run_headless(seconds=0.1, out=tmp_path)


def test_sb3_adapter_without_stable_baselines3(monkeypatch):
    block(monkeypatch, "stable_baselines3")
    monkeypatch.delitem(sys.modules, "a1posture.sb3", raising=False)
    with pytest.raises(ImportError, match="a1posture.sb3 " + MESSAGE.format(dist="stable-baselines3", extra="training")):
        importlib.import_module("a1posture.sb3")


def test_rsl_rl_adapter_without_rsl_rl(monkeypatch):
    block(monkeypatch, "rsl_rl")
    monkeypatch.delitem(sys.modules, "a1posture.rsl_rl", raising=False)
    with pytest.raises(ImportError, match="a1posture.rsl_rl " + MESSAGE.format(dist="rsl-rl-lib", extra="rsl_rl")) as e:
        importlib.import_module("a1posture.rsl_rl")
    assert "pip install 'rsl-rl-lib>=5,<6'" in str(e.value)


def test_rllib_configs_without_ray(monkeypatch):
    from a1posture import rllib

    block(monkeypatch, "ray")
    for make in (rllib.ppo_config, rllib.sac_config):
        with pytest.raises(ImportError, match="a1posture.rllib " + MESSAGE.format(dist="ray", extra="rllib")):
            make({"residual": True})


def test_evaluate_checks_matplotlib_before_printing_its_table(monkeypatch, capsys, tmp_path):
    evaluate = import_script("training", "evaluate")
    block(monkeypatch, "matplotlib")
    monkeypatch.setattr(evaluate.evaluation, "evaluate", lambda *a, **k: pytest.fail("evaluated before the check"))
    with pytest.raises(ImportError, match=MESSAGE.format(dist="matplotlib", extra="render")):
        evaluate.main(["--episodes", "0", "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.png")])
    assert capsys.readouterr().out == ""


def test_onnx_export_without_onnx(monkeypatch, tmp_path):
    from a1posture.policies import TrainedPolicy

    block(monkeypatch, "onnx")
    layers = [(np.zeros((12, 56)), np.zeros(12), "Identity")]
    with pytest.raises(ImportError, match="ONNX export " + MESSAGE.format(dist="onnx", extra="onnx")):
        TrainedPolicy(layers, {"residual": True}).to_onnx(tmp_path / "p.onnx")
    TrainedPolicy(layers, {"residual": True}).save(tmp_path / "ckpt")
    script = import_script("training", "export_onnx")
    with pytest.raises(SystemExit, match="export_onnx.py: ONNX export " + MESSAGE.format(dist="onnx", extra="onnx")):
        script.main([str(tmp_path / "ckpt")])


def test_plain_sb3_zip_without_stable_baselines3(monkeypatch, tmp_path):
    from a1posture.policies import load_policy

    (tmp_path / "model.zip").write_bytes(b"PK\x05\x06" + bytes(18))  # an empty zip, no policy.json beside
    block(monkeypatch, "stable_baselines3")
    with pytest.raises(ImportError, match="reading a stable-baselines3 zip " + MESSAGE.format(
            dist="stable-baselines3", extra="training")):
        load_policy(tmp_path / "model.zip")
