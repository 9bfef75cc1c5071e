"""rgb_array frames of the env and the vector env, and the videos made from them."""

from __future__ import annotations

import sys
from pathlib import Path

import a1posture
import gymnasium as gym
import numpy as np
import pytest
from _scripts import import_script
from a1posture.evaluation import named_scenarios
from a1posture.kinematics import nominal_posture

VIEWS = ("follow", "side", "front", "rear", "top", "bottom")
ROOT = Path(__file__).resolve().parents[1]
NOM = nominal_posture()


def orange(frame: np.ndarray) -> np.ndarray:
    """Mask of the trunk and hips (orange, whatever the shading)."""
    f = frame.astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return (r > 120) & (r - b > 90) & (r - g > 50)


def robot(frame: np.ndarray) -> np.ndarray:
    """Mask of the robot: orange trunk and hips, dark legs and feet (the floor and sky are light)."""
    return orange(frame) | (frame.max(axis=-1) < 80)


def tilt_deg(mask: np.ndarray) -> float:
    """Angle of the mask's principal axis from the image's horizontal, in (-90, 90]."""
    ys, xs = np.nonzero(mask)
    _, v = np.linalg.eigh(np.cov(np.stack([xs, ys]).astype(float)))
    a = np.degrees(np.arctan2(v[1, -1], v[0, -1]))
    return float((a + 90.0) % 180.0 - 90.0)


def settled_frame(posture, view: str = "side", steps: int = 75, size=(320, 240)):
    """The frame after the IK controller moved from nominal to `posture` (commanded at step 10)."""
    env = gym.make("A1Posture-v0", residual=True, render_mode="rgb_array", camera_view=view,
                   render_width=size[0], render_height=size[1])
    s = np.repeat(NOM[None], steps, axis=0)
    s[10:] = posture
    env.reset(seed=0, options={"command_schedule": s})
    info = {}
    for _ in range(steps - 1):
        _, _, term, _, info = env.step(np.zeros(12, np.float32))
        assert not term
    frame = env.render()
    env.close()
    return frame, info["posture"]


def offset(axis: int, value: float) -> np.ndarray:
    p = NOM.copy()
    p[axis] += value
    return p


@pytest.fixture(scope="module")
def hold_side():
    return settled_frame(NOM, "side")[0]


def test_frame_is_rgb_uint8_and_not_blank():
    env = gym.make("A1Posture-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    colours = np.unique(frame.reshape(-1, 3), axis=0)
    assert len(colours) > 300, f"only {len(colours)} distinct colours"
    assert orange(frame).sum() > 5000, "no trunk in the frame"
    assert frame.std() > 20
    again = env.render()
    np.testing.assert_array_equal(frame, again)  # same state, same frame


def test_size_override_and_env_settings():
    env = gym.make("A1Posture-v0", render_mode="rgb_array", render_width=200, render_height=150, camera_view="top")
    env.reset(seed=0)
    assert env.render().shape == (150, 200, 3)
    f = env.unwrapped.frame(view="side", width=96, height=64)
    assert f.shape == (64, 96, 3) and f.dtype == np.uint8
    with pytest.raises(ValueError, match="view"):
        env.unwrapped.frame(view="isometric")


@pytest.mark.parametrize("view", VIEWS)
def test_every_view_renders_the_robot(view):
    env = gym.make("A1Posture-v0", render_mode="rgb_array", render_width=320, render_height=240, camera_view=view)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 100
    assert orange(frame).sum() > 800, f"{view}: no trunk"
    ys, xs = np.nonzero(robot(frame))
    assert 0.25 * 320 < xs.mean() < 0.75 * 320 and 0.25 * 240 < ys.mean() < 0.75 * 240, f"{view}: robot not centred"


def test_views_differ():
    env = gym.make("A1Posture-v0", render_mode="rgb_array", render_width=160, render_height=120)
    env.reset(seed=0)
    frames = {v: env.unwrapped.frame(view=v).astype(int) for v in VIEWS}
    for i, a in enumerate(VIEWS):
        for b in VIEWS[i + 1:]:
            changed = np.any(frames[a] != frames[b], axis=-1).mean()
            assert changed > 0.03, f"{a} and {b} look the same ({changed:.1%} of pixels differ)"


def test_pitch_tilts_the_trunk_in_the_side_view(hold_side):
    base = tilt_deg(orange(hold_side))
    up, p_up = settled_frame(offset(1, 0.3), "side")
    down, p_down = settled_frame(offset(1, -0.3), "side")
    assert p_up[1] > 0.2 and p_down[1] < -0.2  # the controller did pitch the trunk
    t_up, t_down = tilt_deg(orange(up)) - base, tilt_deg(orange(down)) - base
    # The trunk's long axis turns by about the measured pitch, in opposite senses.
    assert np.sign(t_up) == -np.sign(t_down)
    assert abs(abs(t_up) - np.degrees(p_up[1])) < 6.0, (t_up, np.degrees(p_up[1]))
    assert abs(abs(t_down) - np.degrees(-p_down[1])) < 6.0, (t_down, np.degrees(p_down[1]))
    changed = np.any(up != hold_side, axis=-1).mean()
    assert changed > 0.02, f"only {changed:.1%} of the pixels changed"


def test_height_moves_the_feet_relative_to_the_trunk(hold_side):
    # The camera follows the trunk, so a squat brings the feet (the robot's lowest pixels) up.
    bottom = np.nonzero(robot(hold_side))[0].max()
    squat, p_squat = settled_frame(offset(3, -0.1), "side")
    tall, p_tall = settled_frame(offset(3, 0.06), "side")
    assert p_squat[3] < NOM[3] - 0.06 and p_tall[3] > NOM[3] + 0.03
    assert np.nonzero(robot(squat))[0].max() < bottom - 15
    assert np.nonzero(robot(tall))[0].max() > bottom + 8
    ys_hold, ys_squat = np.nonzero(robot(hold_side))[0], np.nonzero(robot(squat))[0]
    assert ys_squat.mean() < ys_hold.mean() - 3  # the robot's pixel centroid moves up


def test_yaw_turns_the_trunk_in_the_top_view_and_roll_in_the_front_view():
    hold_top, _ = settled_frame(NOM, "top")
    yawed, p = settled_frame(offset(2, 0.5), "top")
    turn = (tilt_deg(orange(yawed)) - tilt_deg(orange(hold_top)) + 90) % 180 - 90
    assert abs(abs(turn) - np.degrees(p[2])) < 8.0, (turn, np.degrees(p[2]))
    hold_front, _ = settled_frame(NOM, "front")
    rolled, p = settled_frame(offset(0, 0.3), "front")
    turn = tilt_deg(orange(rolled)) - tilt_deg(orange(hold_front))
    assert abs(turn) > 5.0 and p[0] > 0.2


def test_vector_env_frames_per_env():
    s_hold = np.repeat(NOM[None], 80, axis=0)
    s_pitch = s_hold.copy()
    s_pitch[10:, 1] = 0.3
    v = a1posture.A1PostureVectorEnv(num_envs=3, residual=True, render_mode="rgb_array", render_width=320, render_height=240)
    v.reset(seed=0)
    v.set_command_schedule(0, s_hold, 0)
    v.set_command_schedule(1, s_pitch, 1)
    v.set_command_schedule(2, s_hold, 2)
    single = gym.make("A1Posture-v0", residual=True, render_mode="rgb_array", render_width=320, render_height=240)
    single.reset(seed=1, options={"command_schedule": s_pitch})
    for _ in range(60):
        v.step(np.zeros((3, 12), np.float32))
        single.step(np.zeros(12, np.float32))
    frames = v.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    for f in frames:
        assert f.shape == (240, 320, 3) and f.dtype == np.uint8 and orange(f).sum() > 500
    assert np.abs(frames[0].astype(int) - frames[1]).mean() > 1.0  # the pitched env looks different
    np.testing.assert_array_equal(frames[0], frames[2])  # same schedule, same frame
    np.testing.assert_array_equal(frames[1], single.render())  # env i of the batch = the single env
    side = v.frame(1, view="side")
    assert side.shape == (240, 320, 3) and not np.array_equal(side, frames[1])
    v.close()


def test_vector_env_without_render_mode_warns():
    v = a1posture.A1PostureVectorEnv(num_envs=1)
    v.reset(seed=0)
    with pytest.warns(UserWarning):
        assert v.render() is None


# -- videos -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def imageio():
    """imageio, to read the videos back; without it only the tests that read videos skip."""
    return pytest.importorskip("imageio", reason="reading videos back needs imageio: pip install imageio")


def _frames(n=12, size=(96, 64)):
    env = gym.make("A1Posture-v0", residual=True, render_mode="rgb_array", render_width=size[0], render_height=size[1])
    env.reset(seed=0)
    out = []
    for _ in range(n):
        env.step(np.zeros(12, np.float32))
        out.append(env.render())
    return out


def test_write_gif_reads_back(tmp_path, imageio):
    from a1posture.video import write_video

    frames = _frames()
    path = write_video(tmp_path / "clip.gif", frames, fps=25)
    back = imageio.v3.imread(path, index=None)
    assert back.shape[0] == len(frames) and back.shape[1:3] == (64, 96)
    assert np.abs(back[..., :3].astype(int) - np.stack(frames)).mean() < 8  # 64-colour palette


def gif_timing(path) -> tuple[int, int]:
    """(frames, total duration in ms) of a GIF, read back with Pillow."""
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        durations = [f.info["duration"] for f in ImageSequence.Iterator(im)]
    return len(durations), sum(durations)


def test_gif_durations_add_up_to_the_clip_length():
    from a1posture.video import gif_durations

    assert gif_durations(5, 1 / 0.06) == [60] * 5  # 16.67 fps: 6 cs each, not truncated to 5
    assert gif_durations(6, 30.0) == [30, 40, 30, 30, 40, 30]  # 1/30 s: 3, 3, 4 cs spread evenly
    assert gif_durations(4, 50.0) == [20] * 4
    for fps in (7.0, 12.5, 1 / 0.06, 24.0, 30.0, 33.3):
        d = gif_durations(301, fps)
        assert all(v % 10 == 0 and v > 0 for v in d)
        assert sum(d) == 10 * round(301 * 100 / fps)


@pytest.mark.parametrize("fps, frame_ms", [(1 / 0.06, [60] * 9), (30.0, [30, 40, 30] * 3)])
def test_gif_reads_back_with_exact_frame_durations(tmp_path, fps, frame_ms):
    from a1posture.video import write_video

    frames = _frames(n=9, size=(48, 32))
    path = write_video(tmp_path / "clip.gif", frames, fps=fps)
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        assert [f.info["duration"] for f in ImageSequence.Iterator(im)] == frame_ms
    assert gif_timing(path) == (9, round(9 * 1000 / fps, -1))


def test_write_mp4_reads_back(tmp_path, imageio):
    pytest.importorskip("imageio_ffmpeg", reason="MP4 needs imageio-ffmpeg")
    from a1posture.video import write_video

    frames = _frames(size=(97, 63))  # odd sizes are padded to even for yuv420p
    path = write_video(tmp_path / "clip.mp4", frames, fps=50)
    reader = imageio.v2.get_reader(path)
    back = [f for f in reader]
    reader.close()
    assert len(back) == len(frames) and back[0].shape == (64, 98, 3)
    assert np.abs(back[-1][:63, :97].astype(int) - frames[-1]).mean() < 10


@pytest.mark.parametrize("suffix", [".mp4", ".mkv", ".mov", ".avi"])
def test_ffmpeg_containers_read_back_with_their_length(tmp_path, imageio, suffix):
    pytest.importorskip("imageio_ffmpeg", reason="these containers need imageio-ffmpeg")
    from a1posture.video import write_video

    frames = _frames(n=15, size=(64, 48))
    path = write_video(tmp_path / f"clip{suffix}", frames, fps=1 / 0.06)
    reader = imageio.v2.get_reader(path)
    meta = reader.get_meta_data()
    back = [f for f in reader]
    reader.close()
    assert len(back) == 15 and back[0].shape == (48, 64, 3)
    assert meta["fps"] == pytest.approx(1 / 0.06, rel=1e-3)
    assert len(back) / meta["fps"] == pytest.approx(0.9, abs=1e-3)


def test_video_writer_rejects_bad_input(tmp_path):
    from a1posture.video import VideoWriter

    with pytest.raises(ValueError, match="path"):
        VideoWriter(tmp_path / "clip.png")
    with pytest.raises(ValueError, match=r"expected a file ending in one of .*'\.mp4'.*got '.*clip\.webm'"):
        VideoWriter(tmp_path / "clip.webm")  # no VP9 encoder is bundled; H.264 cannot go into WebM
    with VideoWriter(tmp_path / "clip.gif") as w:
        w.append(np.zeros((8, 8, 3), np.uint8))
        with pytest.raises(ValueError, match="shape"):
            w.append(np.zeros((8, 9, 3), np.uint8))
        with pytest.raises(ValueError, match="uint8"):
            w.append(np.zeros((8, 8, 3), np.float32))


@pytest.fixture
def evaluate_main():
    return import_script("training", "evaluate").main


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_evaluate_video(tmp_path, evaluate_main, suffix, capsys, imageio):
    if suffix == ".mp4":
        pytest.importorskip("imageio_ffmpeg", reason="MP4 needs imageio-ffmpeg")
    out = tmp_path / f"eval{suffix}"
    rc = evaluate_main(["--policy", "baseline", "--episodes", "0", "--episode", "steps", "--video", str(out),
                        "--video-size", "160x120", "--video-every", "5",
                        "--json", str(tmp_path / "e.json"), "--plot", str(tmp_path / "e.png")])
    assert rc == 0 and out.exists()
    err = capsys.readouterr().err
    assert "max |posture - evaluated posture| 0" in err  # the replay is the evaluated episode
    reader = imageio.v2.get_reader(out)
    frames = [f for f in reader]
    reader.close()
    steps = len(named_scenarios()["steps"])
    assert len(frames) == 1 + steps // 5  # the reset frame, then every 5th step
    assert frames[0].shape[:2] == (120, 160)
    if suffix == ".gif":  # 5 steps of 20 ms a frame: 100 ms each, played in real time
        assert gif_timing(out) == (len(frames), 100 * len(frames))


def test_evaluate_rejects_webm(tmp_path, evaluate_main, capsys):
    with pytest.raises(SystemExit):
        evaluate_main(["--policy", "baseline", "--episodes", "0", "--video", str(tmp_path / "e.webm")])
    assert "--video: expected a path ending in one of .mp4, .mkv, .mov, .avi, .gif" in capsys.readouterr().err


def test_record_episode_replays_the_evaluated_episode_with_a_policy(tmp_path, imageio):
    from a1posture import evaluation
    from a1posture.policies import IKBaseline
    from a1posture.video import record_episode

    policy = IKBaseline()
    schedule = named_scenarios()["fast_drag"][:120]
    metrics, trace = evaluation.evaluate(policy, policy.env_kwargs, {"fast_drag": schedule}, seed=7, record="fast_drag")
    rec = record_episode(tmp_path / "drag.gif", policy, policy.env_kwargs, schedule, seed=7, width=80, height=60,
                         every=4, progress=False)
    assert rec["posture"].shape == (120, 4) and not metrics[0].fell
    np.testing.assert_allclose(rec["posture"], trace["posture"], atol=1e-9)
    np.testing.assert_allclose(rec["command"], trace["command"], atol=1e-12)
    assert len(imageio.v3.imread(tmp_path / "drag.gif", index=None)) == 1 + 120 // 4


def _human_env(monkeypatch, display=None, driver=None):
    for var in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(var, raising=False)
    if display:
        monkeypatch.setenv("DISPLAY", display)
    if driver:
        monkeypatch.setenv("SDL_VIDEODRIVER", driver)
    return gym.make("A1Posture-v0", residual=True, render_mode="human", render_width=160, render_height=120)


def _shows_the_frames(env):
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.zeros(env.action_space.shape, np.float32))
        assert env.render() is None
        window = env.unwrapped._window
        np.testing.assert_array_equal(window.pixels(), env.unwrapped.frame())
    assert window.fps == env.metadata["render_fps"] == 50  # the window plays in real time
    env.close()
    assert env.unwrapped._window is None


def test_human_render_needs_a_display(monkeypatch):
    pytest.importorskip("pygame")
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux")
    env = _human_env(monkeypatch)
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"render_mode='human' needs a display: expected DISPLAY or WAYLAND_DISPLAY"):
        env.render()


def test_human_render_with_a_display_that_does_not_answer(monkeypatch, tmp_path):
    pytest.importorskip("pygame")
    if not sys.platform.startswith("linux"):
        pytest.skip("X11 displays are for Linux")
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))  # no Wayland compositor there either
    env = _human_env(monkeypatch, display=":4097")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match=r"render_mode='human' could not open a window"):
        env.render()


def test_human_render_shows_frames_in_a_pygame_window(monkeypatch):
    pytest.importorskip("pygame")
    _shows_the_frames(_human_env(monkeypatch, driver="dummy"))  # SDL's window-less driver


def test_human_render_under_xvfb(monkeypatch, xvfb):
    pytest.importorskip("pygame")
    _shows_the_frames(_human_env(monkeypatch, display=xvfb))
