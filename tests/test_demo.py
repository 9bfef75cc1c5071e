"""The posture-slider demo: sliders that cannot leave the feasible set, headless and in a window."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from _scripts import import_script
from a1posture import ENV_KWARGS, demo
from a1posture.kinematics import AXES, feasible_range, nominal_posture, posture_ik, posture_limits

ROOT = Path(__file__).resolve().parents[1]
LO, HI = posture_limits()


def feasible(p) -> bool:
    return bool(np.asarray(posture_ik(*p)[1]).reshape(-1)[0])


def orange_pixels(img: np.ndarray) -> int:
    f = img[..., :3].astype(int)
    r, g, b = f[..., 0], f[..., 1], f[..., 2]
    return int(((r > 120) & (r - b > 90) & (r - g > 50)).sum())


def colour_bands(img: np.ndarray, colour: str, tol: int = 30, min_per_row: int = 15) -> list[tuple[int, int]]:
    """Row bands (first, last) where at least `min_per_row` pixels have `colour`."""
    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)])
    hit = (np.abs(img[..., :3].astype(int) - rgb).max(axis=-1) <= tol).sum(axis=1) >= min_per_row
    bands, start = [], None
    for y, h in enumerate(np.append(hit, False)):
        if h and start is None:
            start = y
        elif not h and start is not None:
            bands.append((start, y - 1))
            start = None
    return bands


def test_sliders_never_leave_the_feasible_set(rng):
    m = demo.SliderModel()
    clamped = 0
    for _ in range(400):
        a = int(rng.integers(4))
        span = HI[a] - LO[a]
        value = rng.uniform(LO[a] - span, HI[a] + span)  # half the requests are outside the box
        lo, hi = m.range(a)
        accepted, was_clamped = m.request(a, value)
        clamped += was_clamped
        assert lo - 1e-9 <= accepted <= hi + 1e-9
        assert was_clamped == (not lo <= value <= hi) or abs(accepted - value) < 1e-9
        assert feasible(m.values), m.values
        assert np.all(m.values >= LO - 1e-9) and np.all(m.values <= HI + 1e-9)
        ranges = m.ranges()
        assert np.all(ranges[:, 0] <= m.values + 1e-9) and np.all(m.values <= ranges[:, 1] + 1e-9)
    assert clamped > 100  # the test did push against the edges


def test_request_beyond_the_range_stops_at_its_edge():
    m = demo.SliderModel()
    accepted, clamped = m.request("height", 0.6)
    assert clamped and accepted == pytest.approx(HI[3])
    m.request("height", 0.28)
    m.request("pitch", 0.30)
    # Pitching the trunk lowers the reachable height: the height slider's range shrinks.
    _, hi = m.range("height")
    assert hi < HI[3] - 0.02
    accepted, clamped = m.request("height", 0.5)
    assert clamped and accepted == pytest.approx(hi, abs=1e-6)
    v = m.values
    assert accepted == pytest.approx(float(np.asarray(feasible_range("height", v[0], v[1], v[2], 0.28)[1]).reshape(-1)[0]), abs=1e-6)
    assert feasible(m.values)
    assert [c["axis"] for c in m.clamps] == ["height", "height"]


def test_mouse_on_a_slider_stops_at_the_feasible_edge():
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.backend_bases import MouseEvent

    d = demo.SliderDemo(width=64, height=48)
    try:
        d.request("pitch", 0.30)
        _, hi = d.model.range("height")
        assert hi < HI[3] - 0.02
        d.fig.canvas.draw()
        bb = d.sliders[3].ax.bbox
        for name in ("button_press_event", "button_release_event"):  # a click at the track's right end
            d.fig.canvas.callbacks.process(name, MouseEvent(name, d.fig.canvas, bb.x1 - 1, (bb.y0 + bb.y1) / 2, button=1))
        assert d.model.values[3] == pytest.approx(hi, abs=1e-6)
        assert d.sliders[3].val == pytest.approx(hi * 1000, abs=1e-3)
        assert feasible(d.model.values)
        # The other sliders' ranges followed: at the height's edge roll has no room left.
        r_lo, r_hi = d.model.range("roll")
        assert r_hi - r_lo < 0.01
    finally:
        d.close()


def test_live_robot_tracks_the_sliders():
    robot = demo.LiveRobot(width=64, height=48)
    m = demo.SliderModel()
    m.set_all([0.15, -0.15, 0.2, 0.24])
    for _ in range(100):
        robot.step(m.values)
    assert robot.falls == 0 and robot.clamped_commands == 0
    np.testing.assert_allclose(robot.command, m.values, atol=1e-12)
    err = robot.measured - robot.command
    assert np.all(np.abs(np.degrees(err[:2])) < 4.0), np.degrees(err)
    assert abs(err[3]) < 0.03
    assert robot.frame().shape == (48, 64, 3)
    robot.close()


def test_live_robot_runs_past_the_default_episode_length_without_a_reset():
    robot = demo.LiveRobot(width=32, height=24)
    steps = ENV_KWARGS["max_episode_steps"] + 20
    for _ in range(steps):
        robot.step(nominal_posture())
    assert robot.falls == 0 and robot.env.elapsed_steps == steps
    assert abs(robot.measured[3] - 0.28) < 0.03


def test_headless_script_runs_clamps_and_writes_frames(tmp_path):
    out = tmp_path / "frames"
    s = demo.run_headless(out=out, gif=tmp_path / "demo.gif", every=75, width=160, height=120)
    assert s["falls"] == 0 and s["clamped_commands"] == 0
    assert s["seconds"] == pytest.approx(demo.SCRIPT_SECONDS)
    # Every drag marked "beyond" in the script was clamped, and stopped inside the box.
    assert {c["axis"] for c in s["clamps"]} == set(AXES)
    for c in s["clamps"]:
        a = AXES.index(c["axis"])
        assert LO[a] - 1e-9 <= c["accepted"] <= HI[a] + 1e-9
        assert abs(c["requested"] - c["accepted"]) > 0.05
    # Back at nominal at the end.
    assert s["sliders"] == pytest.approx(dict(zip(AXES, nominal_posture())), abs=1e-9)
    meas = np.array([s["measured"][a] for a in AXES])
    assert np.all(np.abs(np.degrees(meas[:3])) < 4.0) and abs(meas[3] - 0.28) < 0.03
    pngs = sorted(out.glob("frame_*.png"))
    steps = round(demo.SCRIPT_SECONDS / demo.DT)
    assert len(pngs) == s["frames"] == 1 + steps // 75 + (steps % 75 > 0)  # every 75th step and the last
    from PIL import Image

    img = np.asarray(Image.open(pngs[len(pngs) // 2]).convert("RGB"))
    assert orange_pixels(img) > 200
    assert len(colour_bands(img, demo.SLIDER_COLOR)) >= 3
    assert json.loads((out / "summary.json").read_text())["falls"] == 0
    assert (tmp_path / "demo.gif").stat().st_size > 1000


def test_headless_cli(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "a1posture.demo", "--headless", "--seconds", "1", "--every", "25",
         "--size", "160x120", "--out", str(tmp_path)],
        check=False, capture_output=True, text=True, timeout=120, env={**os.environ, "MPLBACKEND": "Agg"},
    )
    assert r.returncode == 0, r.stderr
    assert "falls 0" in r.stdout
    assert len(list(tmp_path.glob("frame_*.png"))) == 3


def test_window_needs_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if not sys.platform.startswith("linux"):
        pytest.skip("the display check is for Linux")
    with pytest.raises(SystemExit, match="headless"):
        demo.run_window(seconds=0.1)


def test_stills_and_bench(tmp_path):
    paths = import_script("tools", "doc_images").write_stills(tmp_path, settle=0.2)
    from PIL import Image

    frame = np.asarray(Image.open(paths[0]).convert("RGB"))
    views = np.asarray(Image.open(paths[1]).convert("RGB"))
    assert frame.shape == (480, 640, 3) and views.shape == (600, 1200, 3)
    assert orange_pixels(frame) > 5000
    for k, view in enumerate(demo.VIEWS):
        tile = views[300 * (k // 3):300 * (k // 3 + 1), 400 * (k % 3):400 * (k % 3 + 1)].astype(int)
        if view == "bottom":  # seen through the tinted glass floor: brownish, not orange
            assert ((tile[..., 0] - tile[..., 2]) > 40).sum() > 1000
        else:
            assert orange_pixels(tile) > 1000, view
    r = import_script("benchmarks", "render_frames").bench_frames(3, 64, 48, views=("follow",))
    assert r["follow"]["frames"] == 3 and r["follow"]["median_ms"] > 0


def test_window_under_xvfb_shows_robot_and_sliders(xvfb, tmp_path):
    pytest.importorskip("tkinter", reason="matplotlib's TkAgg needs Tk (apt-get install python3-tk)")
    shot = tmp_path / "window.png"
    env = {**os.environ, "DISPLAY": xvfb, "MPLBACKEND": "TkAgg"}
    r = subprocess.run(
        [sys.executable, "-m", "a1posture.demo", "--script", "--seconds", "4", "--screenshot", str(shot)],
        check=False, capture_output=True, text=True, timeout=120, env=env, cwd=tmp_path,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    assert "window open (backend tkagg)" in r.stdout.lower(), r.stdout
    assert shot.exists(), r.stdout
    from PIL import Image, features

    if features.check("xcb"):
        assert "X11 grab of the window" in r.stdout, r.stdout  # pixels from the X server, not savefig
    img = np.asarray(Image.open(shot).convert("RGB"))
    h, w = img.shape[:2]
    assert w > 600 and h > 350
    # The robot: orange trunk pixels in the picture area (upper left).
    assert orange_pixels(img[: int(0.75 * h), : int(0.62 * w)]) > 2000
    # The four sliders: bands of the slider colour, one per slider, stacked below the picture.
    bands = colour_bands(img, demo.SLIDER_COLOR)
    assert len(bands) >= 4, bands
    assert all(b[0] > 0.6 * h for b in bands[-4:])
    # The script ran in the window: the measured posture moved (squat and stand, 4 s).
    assert "falls 0" in r.stdout
