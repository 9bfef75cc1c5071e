"""Posture sliders: roll, pitch, yaw and height driving the IK controller in the live simulator.

    python -m a1posture.demo                              # a window (needs a display)
    python -m a1posture.demo --script --seconds 20        # the window, sliders moved by the script
    python -m a1posture.demo --headless --out runs/demo --gif runs/demo/demo.gif

The report's slider demo let a slider ask for a pose the legs cannot reach and the robot fell.
Here no slider can leave the feasible set: whenever one slider moves, every slider's range is
set to `kinematics.feasible_range(axis, <the other three>)` (the infeasible parts of each track
are shaded red) and a request beyond it, by mouse or by script, stops at the edge.

How the robot is driven: one `A1PostureEnv(residual=True, commands="live")` is the live
rapier simulator and the renderer. It is reset once, at rest in the nominal posture, and at
every control step the demo moves the env's live command towards the sliders at a bounded
rate (default 1.5 rad/s, 0.25 m/s) with `set_command`; the env projects it onto the feasible
set and its IK controller (the zero residual action) tracks it. The episode never truncates
(the env is built without `max_episode_steps`); a fall (which the feasible set should
prevent) is counted and answered by re-seating the robot at rest in its current command.

`--headless` runs a scripted slider sequence with no window (matplotlib's Agg backend),
including drags past the ends of the feasible ranges, which are clamped, and writes the figure
as PNG frames (`--out DIR`) and/or a GIF (`--gif PATH`, half size); it prints a summary.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import require
from .env import A1PostureEnv
from .kinematics import AXES, feasible_range, nominal_posture, posture_limits, project
from .spec import ENV_KWARGS

__all__ = [
    "SCRIPT",
    "LiveRobot",
    "SliderDemo",
    "SliderModel",
    "main",
    "run_headless",
    "run_window",
]

#: The demo's control step: the env's declared default `control_dt`.
DT = float(ENV_KWARGS["control_dt"])
DEFAULT_RATE = (1.5, 1.5, 1.5, 0.25)  # rad/s for roll, pitch, yaw; m/s for height
VIEWS = ("follow", "side", "front", "rear", "top", "bottom")
#: Slider units: degrees for the angles, millimetres for the height.
UNIT_SCALE = np.array([np.degrees(1.0)] * 3 + [1000.0])
UNITS = ("°", "°", "°", " mm")
SLIDER_COLOR = "#2f6db5"
INFEASIBLE_COLOR = "#f2b8b5"

#: The scripted slider sequence of --headless and --script: (start s, duration s, {axis: value}),
#: each a drag from where the slider is to `value` (radians, metres). The drags marked "beyond"
#: ask for more than the feasible set allows and end clamped at its edge.
SCRIPT: list[tuple[float, float, dict[str, float]]] = [
    (1.0, 1.5, {"height": 0.16}),   # squat
    (2.5, 1.5, {"height": 0.28}),
    (4.0, 1.5, {"pitch": 0.30}),    # nose down 17°
    (5.5, 1.5, {"height": 0.50}),   # beyond: the box ends at 0.36 m and pitch 17° allows 0.32 m
    (7.0, 1.0, {"height": 0.26}),
    (8.0, 1.5, {"roll": -1.20}),    # beyond: roll ends at -38°
    (9.5, 1.0, {"roll": -0.20}),
    (10.5, 1.5, {"yaw": 1.50}),     # beyond: yaw stops where a foot would leave its reach
    (12.0, 1.5, {"pitch": -0.90}),  # beyond
    (13.5, 2.0, {"roll": 0.0, "pitch": 0.0, "yaw": 0.0, "height": 0.28}),  # back to nominal
]
SCRIPT_SECONDS = 16.5


def _scalar(x) -> float:
    return float(np.asarray(x, dtype=np.float64).reshape(-1)[0])


def _feasible(p: np.ndarray) -> bool:
    # The env's feasible set (reach, stability, clearance): what project() leaves unchanged.
    _, clamped = project(p[0], p[1], p[2], p[3])
    return not bool(np.asarray(clamped).reshape(-1)[0])


class SliderModel:
    """The values of the four sliders (radians, metres), which never leave the feasible set.

    `request(axis, value)` moves one slider: the value is clamped to `feasible_range` of that
    axis with the other three held (the interval containing the slider's current value), so
    every reachable setting of the sliders is a posture the legs can hold.
    """

    def __init__(self, posture=None):
        self.box = posture_limits()
        p = nominal_posture() if posture is None else np.asarray(posture, dtype=np.float64).copy()
        if not _feasible(p):
            p = np.asarray(project(p[0], p[1], p[2], p[3])[0], dtype=np.float64).reshape(4)
        self.values = p
        self.clamps: list[dict[str, Any]] = []

    def range(self, axis: int | str) -> tuple[float, float]:
        """Feasible (low, high) of one slider with the others where they are."""
        a = AXES.index(axis) if isinstance(axis, str) else int(axis)
        v = self.values
        lo, hi = feasible_range(a, v[0], v[1], v[2], v[3])
        lo, hi = _scalar(lo), _scalar(hi)
        if not (np.isfinite(lo) and np.isfinite(hi)):  # numerically on the edge: stay put
            return float(v[a]), float(v[a])
        return max(lo, float(self.box[0][a])), min(hi, float(self.box[1][a]))

    def ranges(self) -> np.ndarray:
        """(4, 2): the feasible range of each slider."""
        return np.array([self.range(a) for a in range(4)])

    def request(self, axis: int | str, value: float, t: float | None = None) -> tuple[float, bool]:
        """Moves slider `axis` towards `value`; returns (accepted value, whether it was clamped)."""
        a = AXES.index(axis) if isinstance(axis, str) else int(axis)
        value = float(value)
        lo, hi = self.range(a)
        accepted = min(max(value, lo), hi)
        trial = self.values.copy()
        trial[a] = accepted
        if not _feasible(trial):  # float round-off at the edge: back off towards the current value
            good, bad = float(self.values[a]), accepted
            for _ in range(30):
                mid = 0.5 * (good + bad)
                trial[a] = mid
                good, bad = (mid, bad) if _feasible(trial) else (good, mid)
            accepted = good
            trial[a] = accepted
        self.values = trial
        clamped = abs(accepted - value) > 1e-9
        if clamped:
            self.clamps.append({"t": t, "axis": AXES[a], "requested": value, "accepted": accepted})
        return accepted, clamped

    def set_all(self, posture, t: float | None = None) -> np.ndarray:
        """Requests every axis in turn (roll, pitch, yaw, height); returns the values."""
        for a in range(4):
            self.request(a, float(posture[a]), t)
        return self.values.copy()


class LiveRobot:
    """The A1 in the live simulator under the IK controller, tracking a posture target.

    Each `step(target)` moves the env's live command towards `target` by at most
    `rate * dt` per axis; the env projects it onto the feasible set and tracks it.
    """

    def __init__(self, view: str = "follow", width: int = 480, height: int = 360,
                 rate=DEFAULT_RATE, distance: float = 1.2):
        self.rate = np.asarray(rate, dtype=np.float64)
        self.env = A1PostureEnv(
            residual=True, commands="live", render_mode="rgb_array", render_width=width,
            render_height=height, camera_view=view, camera_distance=distance,
        )
        self.dt = self.env.dt
        self.view = view
        self.falls = 0
        self.steps = 0
        self.clamped_commands = 0
        self.command = nominal_posture()
        self.measured = self.command.copy()
        self._seat(self.command)

    @property
    def time(self) -> float:
        return self.steps * self.dt

    def _seat(self, posture: np.ndarray) -> None:
        posture = np.asarray(posture, dtype=np.float64)
        self.env.reset(seed=0, options={"command_schedule": posture[None]})
        self.env.set_command(*posture)

    def reset(self, posture=None) -> None:
        """Re-seats the robot at rest in `posture` (default nominal)."""
        self.command = nominal_posture() if posture is None else np.asarray(posture, dtype=np.float64).copy()
        self.measured = self.command.copy()
        self._seat(self.command)

    def step(self, target) -> dict[str, Any]:
        """One control step towards `target` (roll, pitch, yaw, height); returns the info."""
        target = np.asarray(target, dtype=np.float64)
        cmd = self.command + np.clip(target - self.command, -self.rate * self.dt, self.rate * self.dt)
        out = self.env.set_command(*cmd)
        self.clamped_commands += int(out["command_clamped"])
        self.command = np.asarray(out["command"], dtype=np.float64)
        _, _, terminated, _, info = self.env.step(np.zeros(12, np.float32))
        self.steps += 1
        self.measured = np.asarray(info["posture"], dtype=np.float64)
        if terminated:
            self.falls += 1
            self._seat(self.command)
        return info

    def frame(self, view: str | None = None, width: int | None = None, height: int | None = None) -> np.ndarray:
        """The rendered robot, (H, W, 3) uint8."""
        return self.env.frame(view=view or self.view, width=width, height=height)

    def close(self) -> None:
        self.env.close()


@dataclass
class _Drag:
    start: float
    duration: float
    targets: dict[str, float]
    origin: dict[str, float] = field(default_factory=dict)


class SliderDemo:
    """The figure: rendered robot, four posture sliders, a view selector and live plots."""

    def __init__(self, view: str = "follow", width: int = 480, height: int = 360, script: bool = False,
                 history_seconds: float = 8.0, rate=DEFAULT_RATE):
        require("matplotlib", "render", "the posture demo")
        import matplotlib.pyplot as plt
        from matplotlib.widgets import Button, RadioButtons, Slider

        self.plt = plt
        self.robot = LiveRobot(view=view, width=width, height=height, rate=rate)
        self.model = SliderModel(self.robot.command)
        self.script = [_Drag(*d) for d in SCRIPT] if script else []
        self.history: deque = deque(maxlen=round(history_seconds / DT))
        self.history_seconds = history_seconds
        self._updating = False

        fig = plt.figure(figsize=(11.0, 6.0), dpi=80)
        self.fig = fig
        try:
            fig.canvas.manager.set_window_title("a1posture demo: posture sliders")
        except AttributeError:
            pass
        self.ax_img = fig.add_axes([0.01, 0.30, 0.56, 0.64])
        self.ax_img.set_axis_off()
        self.image = self.ax_img.imshow(self.robot.frame(), interpolation="nearest")
        self.title = self.ax_img.set_title("", fontsize=10, loc="left")

        lo, hi = self.model.box
        self.sliders = []
        self.spans = []
        for a, name in enumerate(AXES):
            ax = fig.add_axes([0.08, 0.215 - a * 0.055, 0.32, 0.04])
            s = Slider(ax, name, lo[a] * UNIT_SCALE[a], hi[a] * UNIT_SCALE[a],
                       valinit=self.model.values[a] * UNIT_SCALE[a], color=SLIDER_COLOR, initcolor="none",
                       valfmt="%+.1f")
            s.label.set_fontsize(11)
            s.valtext.set_fontsize(9)
            s.drawon = False  # one draw per frame, not one per slider update
            left = ax.axvspan(lo[a] * UNIT_SCALE[a], lo[a] * UNIT_SCALE[a], 0.25, 0.75, color=INFEASIBLE_COLOR)
            right = ax.axvspan(hi[a] * UNIT_SCALE[a], hi[a] * UNIT_SCALE[a], 0.25, 0.75, color=INFEASIBLE_COLOR)
            s.on_changed(lambda val, a=a: self._on_slider(a, val))
            self.sliders.append(s)
            self.spans.append((left, right))

        ax_radio = fig.add_axes([0.585, 0.02, 0.095, 0.21])
        ax_radio.set_title("view", fontsize=9)
        self.radio = RadioButtons(ax_radio, VIEWS, active=VIEWS.index(view))
        self.radio.on_clicked(self._on_view)
        ax_button = fig.add_axes([0.585, 0.29, 0.095, 0.05])
        self.button = Button(ax_button, "nominal")
        self.button.on_clicked(lambda _: self.go_nominal())

        self.ax_plot = []
        self.lines = []
        names = ["roll (°)", "pitch (°)", "yaw (°)", "height (mm)"]
        for a in range(4):
            ax = fig.add_axes([0.73, 0.78 - a * 0.165, 0.25, 0.14])
            ax.set_xlim(-history_seconds, 0.0)
            ax.set_ylim(lo[a] * UNIT_SCALE[a], hi[a] * UNIT_SCALE[a])
            ax.set_ylabel(names[a], fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            if a < 3:
                ax.tick_params(labelbottom=False)
            (cmd,) = ax.plot([], [], "k--", lw=1.2, label="command")
            (meas,) = ax.plot([], [], color="#d9480f", lw=1.4, label="measured")
            self.ax_plot.append(ax)
            self.lines.append((cmd, meas))
        self.ax_plot[0].legend(fontsize=7, loc="upper left", ncol=2)
        self.ax_plot[0].set_title("command vs measured", fontsize=9)
        self.ax_plot[-1].set_xlabel("time (s)", fontsize=8)
        self.status = fig.text(0.73, 0.02, "", fontsize=8, family="monospace", va="bottom")
        self._refresh_sliders()
        self._refresh_view()

    # -- slider logic -------------------------------------------------------------------------
    def _on_slider(self, axis: int, val: float) -> None:
        if self._updating:
            return
        self.model.request(axis, val / UNIT_SCALE[axis], self.robot.time)
        self._refresh_sliders()

    def request(self, axis: int | str, value: float) -> float:
        """Moves one slider as a user would (radians, metres); returns the accepted value."""
        accepted, _ = self.model.request(axis, value, self.robot.time)
        self._refresh_sliders()
        return accepted

    def go_nominal(self) -> None:
        self.model.set_all(nominal_posture(), self.robot.time)
        self._refresh_sliders()

    def _refresh_sliders(self) -> None:
        """Puts each slider at its value and shades what lies outside its feasible range."""
        ranges = self.model.ranges()
        box_lo, box_hi = self.model.box
        self._updating = True
        try:
            for a, s in enumerate(self.sliders):
                lo, hi = ranges[a]
                k = UNIT_SCALE[a]
                s.valmin, s.valmax = lo * k, hi * k  # mouse drags stop at the feasible edge
                s.set_val(self.model.values[a] * k)
                _set_span(s.poly, lo * k, hi * k)  # the blue bar is the feasible range, the knob the value
                s.valtext.set_text(f"{self.model.values[a] * k:+6.1f}{UNITS[a]}  [{lo * k:+.0f}, {hi * k:+.0f}]")
                left, right = self.spans[a]
                _set_span(left, box_lo[a] * k, lo * k)
                _set_span(right, hi * k, box_hi[a] * k)
        finally:
            self._updating = False

    def _on_view(self, label: str) -> None:
        self.robot.view = label

    # -- time -----------------------------------------------------------------------------------
    def _apply_script(self) -> None:
        """Drags the sliders of the current script entry; after its drag it keeps asking for
        its end values (a user holding the slider there) until the next entry starts."""
        t = self.robot.time
        current = None
        for d in self.script:
            if d.start <= t:
                current = d
        if current is None:
            return
        d = current
        if not d.origin:
            d.origin = {k: float(self.model.values[AXES.index(k)]) for k in d.targets}
        s = min(1.0, (t - d.start) / d.duration)
        for k, v in d.targets.items():
            self.model.request(k, d.origin[k] + s * (v - d.origin[k]), t)
        self._refresh_sliders()

    def advance(self, steps: int = 1) -> None:
        """Steps the robot `steps` control steps, running the script if there is one."""
        for _ in range(steps):
            if self.script:
                self._apply_script()
            self.robot.step(self.model.values)
            self.history.append((self.robot.time, self.robot.command.copy(), self.robot.measured.copy()))

    def _refresh_view(self) -> None:
        self.image.set_data(self.robot.frame())
        r = self.robot
        self.title.set_text(
            f"t = {r.time:5.1f} s   view: {r.view}   IK controller, rapier3d at 50 Hz"
        )
        if self.history:
            t = np.array([h[0] for h in self.history]) - r.time
            cmd = np.array([h[1] for h in self.history])
            meas = np.array([h[2] for h in self.history])
            for a, (lc, lm) in enumerate(self.lines):
                lc.set_data(t, cmd[:, a] * UNIT_SCALE[a])
                lm.set_data(t, meas[:, a] * UNIT_SCALE[a])
        rows = ["          slider  command measured"]
        for a, name in enumerate(AXES):
            k = UNIT_SCALE[a]
            rows.append(f"{name:<7}{self.model.values[a] * k:+8.1f}{r.command[a] * k:+9.1f}{r.measured[a] * k:+9.1f}")
        rows.append(f"clamped requests {len(self.model.clamps)}  falls {r.falls}")
        self.status.set_text("\n".join(rows))

    # -- drawing in a window: blit the moving parts over a cached background ----------------------
    def _dynamic_artists(self) -> list:
        arts = [self.image, self.title, self.status]
        arts += [ln for pair in self.lines for ln in pair]
        for s, spans in zip(self.sliders, self.spans):  # in drawing order
            arts += [*spans, s.poly, s.valtext]
            if getattr(s, "_handle", None) is not None:
                arts.append(s._handle)
        return arts

    def enable_blit(self) -> None:
        """Redraws only the image, plots, texts and slider knobs each frame (a full draw of the
        figure takes ~0.1-0.3 s; a blitted frame a few ms plus the image)."""
        self._animated = self._dynamic_artists()
        for a in self._animated:
            a.set_animated(True)
        self._background = None
        self.fig.canvas.mpl_connect("draw_event", self._on_draw)

    def _on_draw(self, event) -> None:
        canvas = self.fig.canvas
        self._background = canvas.copy_from_bbox(self.fig.bbox)
        for a in self._animated:
            self.fig.draw_artist(a)

    def blit(self) -> None:
        canvas = self.fig.canvas
        if getattr(self, "_background", None) is None:
            canvas.draw_idle()  # its draw_event caches the background
            return
        canvas.restore_region(self._background)
        for a in self._animated:
            self.fig.draw_artist(a)
        canvas.blit(self.fig.bbox)
        canvas.flush_events()

    def rgb(self) -> np.ndarray:
        """The whole figure as an (H, W, 3) uint8 image (draws it)."""
        self.fig.canvas.draw()
        return np.asarray(self.fig.canvas.buffer_rgba())[..., :3].copy()

    def summary(self) -> dict[str, Any]:
        r = self.robot
        tail = [h for h in self.history if h[0] > r.time - 1.0]
        err = np.max(np.abs(np.array([h[2] - h[1] for h in tail])), axis=0) if tail else np.full(4, np.nan)
        return {
            "seconds": r.time,
            "steps": r.steps,
            "falls": r.falls,
            "clamped_commands": r.clamped_commands,
            "clamped_requests": len(self.model.clamps),
            "clamps": _clamp_digest(self.model.clamps),
            "sliders": dict(zip(AXES, map(float, self.model.values))),
            "command": dict(zip(AXES, map(float, r.command))),
            "measured": dict(zip(AXES, map(float, r.measured))),
            "max_error_last_second": dict(zip(AXES, map(float, err))),
        }

    def close(self) -> None:
        self.plt.close(self.fig)
        self.robot.close()


def _set_span(patch, x0: float, x1: float, y0: float = 0.25, y1: float = 0.75) -> None:
    """Spans [x0, x1] of a slider track (axvspan and Slider.poly: Rectangle in matplotlib >= 3.9,
    Polygon before)."""
    x1 = max(x0, x1)
    if hasattr(patch, "set_x") and hasattr(patch, "set_width"):
        patch.set_x(x0)
        patch.set_width(x1 - x0)
    else:
        patch.set_xy([[x0, y0], [x0, y1], [x1, y1], [x1, y0], [x0, y0]])


def _clamp_digest(clamps: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One entry per run of consecutive clamps of one axis: the farthest request and where it stopped."""
    out: list[dict[str, Any]] = []
    for c in clamps:
        if out and out[-1]["axis"] == c["axis"] and c["t"] is not None and out[-1]["t_end"] is not None \
                and c["t"] - out[-1]["t_end"] <= 2 * DT:
            o = out[-1]
            o["t_end"] = c["t"]
            o["count"] += 1
            if abs(c["requested"] - c["accepted"]) > abs(o["requested"] - o["accepted"]):
                o["requested"], o["accepted"] = c["requested"], c["accepted"]
        else:
            out.append({"axis": c["axis"], "t_start": c["t"], "t_end": c["t"], "count": 1,
                        "requested": c["requested"], "accepted": c["accepted"]})
    return out


def run_headless(seconds: float | None = None, out: str | Path | None = None, gif: str | Path | None = None,
                 every: int = 5, view: str = "follow", width: int = 480, height: int = 360) -> dict[str, Any]:
    """Runs the scripted slider sequence without a window; writes figure frames; returns a summary."""
    matplotlib = require("matplotlib", "render", "the posture demo")
    matplotlib.use("Agg", force=True)
    if not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every: expected an integer >= 1, got {every!r}")
    demo = SliderDemo(view=view, width=width, height=height, script=True)
    total = round((SCRIPT_SECONDS if seconds is None else min(seconds, 1e9)) / DT)
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    writer = None
    if gif is not None:
        from .video import VideoWriter

        writer = VideoWriter(gif, fps=1.0 / (DT * every))
    frames = 0
    try:
        for k in range(total + 1):
            if k:
                demo.advance(1)
            if k % every and k != total:
                continue
            demo._refresh_view()
            img = demo.rgb()
            if out is not None:
                _save_png(out / f"frame_{frames:04d}.png", img)
            if writer is not None:
                writer.append(_half(img))
            frames += 1
    finally:
        if writer is not None:
            writer.close()
    summary = demo.summary()
    summary["frames"] = frames
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2))
    demo.close()
    return summary


def _half(img: np.ndarray) -> np.ndarray:
    from PIL import Image

    h, w = img.shape[:2]
    return np.asarray(Image.fromarray(img).resize((w // 2 - (w // 2) % 2, h // 2 - (h // 2) % 2), Image.LANCZOS))


def _save_png(path: Path, img: np.ndarray) -> None:
    from PIL import Image

    Image.fromarray(img).save(path)


def run_window(seconds: float | None = None, script: bool = False, screenshot: str | Path | None = None,
               view: str = "follow", width: int = 480, height: int = 360) -> dict[str, Any]:
    """Opens the slider window; the robot runs in real time until the window closes (or `seconds`)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"):
        raise SystemExit("a1posture.demo: no display (DISPLAY is not set); use --headless, or run under xvfb-run")
    matplotlib = require("matplotlib", "render", "the posture demo")
    import matplotlib.pyplot as plt

    backend = matplotlib.get_backend()
    if backend.lower() in ("agg", "pdf", "svg", "ps", "cairo", "template"):
        raise SystemExit(f"a1posture.demo: matplotlib backend {backend!r} cannot open a window; "
                         "install Tk (python3-tk) or set MPLBACKEND=TkAgg / QtAgg, or use --headless")
    demo = SliderDemo(view=view, width=width, height=height, script=script)
    print(f"a1posture.demo: window open (backend {backend}); sliders: {', '.join(AXES)}", flush=True)
    demo.enable_blit()
    t0 = time.perf_counter()
    state = {"done": False}

    def tick() -> None:
        if state["done"]:
            return
        wall = time.perf_counter() - t0
        due = int(wall / DT) - demo.robot.steps
        demo.advance(min(max(due, 0), 25))  # real time; fall behind rather than stall the window
        demo._refresh_view()
        demo.blit()
        if seconds is not None and wall >= seconds:
            state["done"] = True
            timer.stop()
            if screenshot is not None:
                how = _screenshot(demo, Path(screenshot))
                print(f"a1posture.demo: screenshot {screenshot} ({how})", flush=True)
            plt.close(demo.fig)

    timer = demo.fig.canvas.new_timer(interval=int(DT * 1000))
    timer.add_callback(tick)
    timer.start()
    plt.show()
    summary = demo.summary()
    demo.robot.close()
    return summary


def _screenshot(demo: SliderDemo, path: Path) -> str:
    """Grabs the window from the X display (Tk backends) or falls back to savefig; returns how."""
    fig = demo.fig
    path.parent.mkdir(parents=True, exist_ok=True)
    window = getattr(fig.canvas.manager, "window", None)
    if window is not None and hasattr(window, "winfo_rootx") and os.environ.get("DISPLAY"):
        try:
            from PIL import ImageGrab

            window.update()
            x, y = window.winfo_rootx(), window.winfo_rooty()
            w, h = window.winfo_width(), window.winfo_height()
            ImageGrab.grab(bbox=(x, y, x + w, y + h), xdisplay=os.environ["DISPLAY"]).convert("RGB").save(path)
            return f"X11 grab of the window, {w}x{h} at ({x}, {y}) on {os.environ['DISPLAY']}"
        except Exception as e:  # noqa: BLE001  (no XCB in Pillow, no X server, a Tcl error)
            reason = f"{type(e).__name__}: {e}"
    else:
        reason = "not a Tk window"
    for a in getattr(demo, "_animated", []):
        a.set_animated(False)
    fig.savefig(path, dpi=fig.dpi)
    return f"savefig of the figure ({reason})"


def frame_size(text: str) -> tuple[int, int]:
    """`WxH` (each 16-4096) as (width, height); argparse's type for a frame size."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 480x360, got {text!r}") from None
    if not (16 <= w <= 4096 and 16 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"expected sizes within 16-4096, got {text!r}")
    return w, h


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m a1posture.demo", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--headless", action="store_true", help="no window: run the scripted sliders and write frames")
    ap.add_argument("--script", action="store_true", help="in the window, let the script move the sliders")
    ap.add_argument("--seconds", type=float, default=None,
                    help=f"stop after this many seconds (headless: simulated, default {SCRIPT_SECONDS:g}; window: wall clock)")
    ap.add_argument("--out", type=Path, default=None, help="headless: write figure frames frame_NNNN.png and summary.json here")
    ap.add_argument("--gif", type=Path, default=None, help="headless: also write the frames as a GIF (half size)")
    ap.add_argument("--every", type=int, default=5, help="headless: one frame every n control steps (default 5: 10 fps)")
    ap.add_argument("--view", choices=VIEWS, default="follow", help="camera view (default follow)")
    ap.add_argument("--size", type=frame_size, default=(480, 360), help="rendered robot size WxH (default 480x360)")
    ap.add_argument("--screenshot", type=Path, default=None, help="window: save a screenshot when --seconds ends")
    args = ap.parse_args(argv)
    if args.seconds is not None and not (np.isfinite(args.seconds) and args.seconds > 0):
        ap.error(f"--seconds: expected a number > 0, got {args.seconds}")
    if args.every < 1:
        ap.error(f"--every: expected >= 1, got {args.every}")
    w, h = args.size
    if args.headless:
        if args.screenshot is not None:
            ap.error("--screenshot needs the window; in --headless use --out/--gif")
        t0 = time.perf_counter()
        summary = run_headless(args.seconds, args.out, args.gif, args.every, args.view, w, h)
        wall = time.perf_counter() - t0
    else:
        if args.out is not None or args.gif is not None:
            ap.error("--out/--gif are for --headless")
        t0 = time.perf_counter()
        summary = run_window(args.seconds, args.script, args.screenshot, args.view, w, h)
        wall = time.perf_counter() - t0
    _print_summary(summary, wall, args)
    return 0 if summary["falls"] == 0 else 1


def _print_summary(s: dict[str, Any], wall: float, args) -> None:
    print(f"a1posture.demo: {s['seconds']:.2f} s simulated ({s['steps']} steps) in {wall:.1f} s; "
          f"falls {s['falls']}, clamped slider requests {s['clamped_requests']}")
    for c in s["clamps"]:
        a = AXES.index(c["axis"])
        k, u = UNIT_SCALE[a], UNITS[a]
        print(f"  clamped {c['axis']}: asked {c['requested'] * k:+.1f}{u}, held at {c['accepted'] * k:+.1f}{u} "
              f"(t {c['t_start']:.2f}-{c['t_end']:.2f} s)")
    meas = ", ".join(f"{k} {v * UNIT_SCALE[i]:+.1f}{UNITS[i]}" for i, (k, v) in enumerate(s["measured"].items()))
    print(f"  final measured posture: {meas}")
    if getattr(args, "headless", False):
        where = [str(p) for p in (args.out, args.gif) if p is not None]
        print(f"  wrote {s['frames']} frames" + (f" to {', '.join(where)}" if where else " (no --out/--gif: none saved)"))


if __name__ == "__main__":
    sys.exit(main())
