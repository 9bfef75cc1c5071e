"""python -m a1posture.play: the scripted headless loop, policy switching, the controls, the
recording and the window under Xvfb."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pygame = pytest.importorskip("pygame")

from a1posture import play  # noqa: E402
from a1posture.kinematics import nominal_posture  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "training" / "checkpoints" / "residual_ppo"


@pytest.fixture
def headless(monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    pygame.init()
    yield
    pygame.quit()


def test_headless_script_switches_policies_and_returns_to_nominal(tmp_path):
    pytest.importorskip("onnxruntime")
    out = tmp_path / "summary.json"
    res = subprocess.run(
        [sys.executable, "-m", "a1posture.play", "--headless", "--script", "--policy", str(CKPT),
         "--policy", str(CKPT / "policy.onnx"), "--policy", "baseline", "--json", str(out)],
        capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    s = json.loads(out.read_text())
    assert s["falls"] == 0 and s["steps"] == round(play.SCRIPT_SECONDS / 0.02)
    assert s["clamped_requests"] > 0  # the script drags past the feasible ranges
    resets = [(w["from"].split(" ")[0], w["to"].split(" ")[0], w["reset"]) for w in s["switches"]]
    # checkpoint -> its ONNX export: one action interface, no reset; -> baseline and back: re-seated
    assert resets == [("residual_ppo", "residual_ppo/policy.onnx", False),
                      ("residual_ppo/policy.onnx", "baseline", True), ("baseline", "residual_ppo", True)]
    assert "action_head" in s["switches"][1]["settings_differing"]
    meas = np.array(list(s["measured"].values()))
    np.testing.assert_allclose(meas[:3], 0.0, atol=np.radians(2.0))
    assert abs(meas[3] - nominal_posture()[3]) < 0.02


def test_switching_within_an_interface_keeps_the_robot(headless):
    pytest.importorskip("onnxruntime")
    s = play.Session([play.load_play_policy(str(CKPT)), play.load_play_policy(str(CKPT / "policy.onnx")),
                      play.load_play_policy("baseline")])
    s.model.request("pitch", 0.2)
    for _ in range(40):
        s.step()
    env, steps, posture = s.env, s.env.elapsed_steps, s.measured.copy()
    msg = s.switch(1)
    assert "not reset" in msg and s.env is env and s.env.elapsed_steps == steps
    s.step()
    assert s.env.elapsed_steps == steps + 1 and abs(s.measured[1] - posture[1]) < np.radians(1.0)
    msg = s.switch(2)
    assert "re-seated at the current command" in msg and s.env is not env
    assert s.env.elapsed_steps == 0
    np.testing.assert_allclose(s.measured, s.command)  # seated at rest in the command it was tracking
    assert abs(s.command[1] - posture[1]) < np.radians(2.0)
    s.close()


def test_keys_and_the_mouse_move_the_goal(headless):
    surface = pygame.Surface(play.WINDOW)
    s = play.Session([play.load_play_policy("baseline")])
    panel = play.Panel(pygame, surface)
    c = play.Controls(pygame, s, panel)
    c.handle(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_w))
    c.handle(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_a))
    for _ in range(25):  # half a second
        c.move_goal()
        s.step()
    assert s.model.values[1] == pytest.approx(np.radians(15.0), abs=1e-6)  # W: pitch up at 30 deg/s
    assert s.model.values[0] == pytest.approx(-np.radians(15.0), abs=1e-6)  # A: roll down
    c.handle(pygame.event.Event(pygame.KEYUP, key=pygame.K_w))
    c.handle(pygame.event.Event(pygame.KEYUP, key=pygame.K_a))
    before = s.model.values.copy()
    c.move_goal()
    np.testing.assert_array_equal(s.model.values, before)
    assert s.command[1] > np.radians(5.0)  # the tracked command follows the goal
    # a click at the right end of the height track asks for the top of the box: it stops at the feasible edge
    x, y, w = panel.track(3)
    c.handle(pygame.event.Event(pygame.MOUSEBUTTONDOWN, button=1, pos=(x + w, y)))
    lo, hi = s.model.range(3)
    assert s.model.values[3] == pytest.approx(hi, abs=1e-5) and s.model.clamps
    c.handle(pygame.event.Event(pygame.MOUSEBUTTONUP, button=1, pos=(x + w, y)))
    c.handle(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_SPACE))
    np.testing.assert_allclose(s.model.values, nominal_posture())
    assert c.handle(pygame.event.Event(pygame.KEYDOWN, key=pygame.K_ESCAPE)) == "quit"
    panel.draw(s, s.model.ranges(), 50.0, None, False)  # draws without a display
    s.close()


def test_record_writes_a_video_of_the_session(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    imageio = pytest.importorskip("imageio")
    video = tmp_path / "play.mp4"
    res = subprocess.run([sys.executable, "-m", "a1posture.play", "--headless", "--seconds", "1.0",
                          "--record", str(video)], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    reader = imageio.get_reader(str(video), format="FFMPEG")
    n = reader.count_frames()
    shape = reader.get_data(0).shape
    reader.close()
    assert n == 50 and shape == (play.WINDOW[1], play.WINDOW[0], 3)


def test_bad_policy_is_a_clear_error(tmp_path):
    res = subprocess.run([sys.executable, "-m", "a1posture.play", "--headless", "--script", "--policy",
                          str(tmp_path / "nothing")], capture_output=True, text=True, timeout=120)
    assert res.returncode != 0 and "expected 'baseline', 'feedback', a checkpoint directory" in res.stderr


def test_the_window_opens_under_xvfb(xvfb, tmp_path):
    shot = tmp_path / "play.png"
    env = dict(os.environ, DISPLAY=xvfb)
    env.pop("SDL_VIDEODRIVER", None)
    res = subprocess.run([sys.executable, "-m", "a1posture.play", "--policy", str(CKPT), "--seconds", "3",
                          "--screenshot", str(shot), "--json", str(tmp_path / "s.json")],
                         capture_output=True, text=True, timeout=300, env=env, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["frames"] >= 2 and s["falls"] == 0 and s["median_fps"] > 0
    img = pygame.image.load(str(shot))
    assert img.get_size() == play.WINDOW
