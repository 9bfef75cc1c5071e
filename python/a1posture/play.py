"""Play: drive any policy live with posture sliders, keys or a game controller, in real time.

    python -m a1posture.play                                         # the IK controller
    python -m a1posture.play --policy training/checkpoints/residual_ppo --policy baseline
    python -m a1posture.play --policy training/checkpoints/residual_ppo/policy.onnx
    python -m a1posture.play --policy runs/residual_ppo_rsl_rl --record runs/play.mp4
    python -m a1posture.play --headless --script --policy baseline --policy training/checkpoints/residual_ppo

A pygame window: the rendered robot, four posture sliders (roll, pitch, yaw, height; the
parts of each track outside the feasible set, given the other three, shaded red: a slider
cannot leave it, as in `a1posture.demo`), and side by side for each axis the goal (the
sliders), the command the env tracks (`info["command"]`: the goal after the env's command
filter) and the measured posture, with each foot's slip over the last second.

Policies (`--policy`, repeatable; the first one drives at the start): `baseline` (the IK
controller: the zero action of the residual env), `feedback` (that controller plus PID posture
feedback, `a1posture.policies.FeedbackController`), a checkpoint directory (or its policy.json
or model.zip) as `a1posture.policies.load_policy` reads it (SB3, rsl_rl and RLlib runs all
write one), or an exported `.onnx` file (run with ONNX Runtime; the `onnx` extra). Each runs
in its deployment env (`a1posture.evaluation.deployment_kwargs` of the settings it was
trained with). Switching (Tab, or keys 1-9) between policies that share an action interface
(the same deployment settings) keeps the robot where it is and only changes who acts;
switching to one with other settings rebuilds the env and re-seats the robot at rest in the
current command, and the status line says so.

Controls: A/D roll, W/S pitch, Q/E yaw, R/F height (held keys move the goal at 30 deg/s and
0.1 m/s; the arrow keys move roll and pitch too), mouse on a slider, Space back to nominal,
Tab / 1-9 switch policy, V next camera view, Esc quit. A game controller, where one is
plugged in (pygame's joystick support): left stick roll and pitch, right stick yaw and
height, button 0 nominal, button 1 next policy.

`--record PATH` writes the window as a video (MP4 or GIF, `a1posture.video.VideoWriter`) at
the control rate, one frame per control step, so it plays in real time. `--headless
--script` runs the same loop with no display (an off-screen surface) and the demo's scripted
slider sequence (`a1posture.demo.SCRIPT`; with several policies it also switches to the
next one at even intervals) as fast as it computes, and prints a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import require
from .demo import SCRIPT, SCRIPT_SECONDS, UNIT_SCALE, UNITS, VIEWS, SliderModel, _Drag
from .env import A1PostureEnv
from .evaluation import deployment_kwargs, env_mismatch
from .kinematics import AXES, nominal_posture
from .policies import action_dim, load_policy

__all__ = ["Controls", "Panel", "PlayPolicy", "Session", "load_play_policy", "main", "run"]

#: Default window size (pixels): the robot view, then the panel on its right.
WINDOW = (1080, 600)
VIEW_SIZE = (640, 480)
#: Goal speed of a held key or a full stick: rad/s for the angles, m/s for the height.
KEY_RATE = np.array([math.radians(30.0)] * 3 + [0.1])
DEADZONE = 0.15
#: Keys per axis: (decrease, increase), pygame key names.
KEYS = {0: (("a", "left"), ("d", "right")), 1: (("s", "down"), ("w", "up")), 2: (("e",), ("q",)),
        3: (("f",), ("r",))}
BG, FG, DIM, GRID = (24, 26, 30), (230, 232, 235), (140, 146, 155), (60, 64, 72)
SLIDER, INFEASIBLE, KNOB = (47, 109, 181), (190, 90, 85), (245, 245, 245)
GOAL_C, CMD_C, MEAS_C = (120, 180, 255), (235, 235, 235), (255, 140, 60)


# ----------------------------------------------------------------------------- policies
@dataclass
class PlayPolicy:
    """A policy the window can switch to: `name`, the deployment env settings it acts in,
    and `act(obs) -> action` for one observation."""

    name: str
    env_kwargs: dict[str, Any]
    act: Any
    source: str

    def interface(self) -> dict[str, Any]:
        """The settings that define its actions and observations (its deployment env)."""
        return deployment_kwargs(self.env_kwargs)


def load_play_policy(spec: str) -> PlayPolicy:
    """`baseline`, `feedback`, a checkpoint (directory, policy.json, model.zip) or an `.onnx` file."""
    if spec == "baseline":
        dim = action_dim({"residual": True})
        zero = np.zeros(dim, np.float32)
        return PlayPolicy("baseline (IK controller)", {"residual": True}, lambda obs: zero, "baseline")
    if spec == "feedback":
        from .policies import FeedbackController

        controller = FeedbackController.default()
        return PlayPolicy("feedback (IK + PID posture feedback)", dict(controller.env_kwargs),
                          lambda obs: controller.predict(obs)[0], "feedback")
    path = Path(spec)
    if path.suffix == ".onnx":
        if not path.is_file():
            raise FileNotFoundError(f"policy: no such ONNX file {spec!r}")
        ort = require("onnxruntime", "onnx", "running an ONNX policy")
        from .onnx_export import load_onnx_metadata

        meta = load_onnx_metadata(path)
        session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        kw = dict(meta["env_kwargs_given"])
        return PlayPolicy(f"{path.parent.name}/{path.name}", kw,
                          lambda obs: session.run(["action"], {"observation": obs[None].astype(np.float32)})[0][0],
                          str(path))
    if not path.exists():
        raise FileNotFoundError(
            f"policy: expected 'baseline', 'feedback', a checkpoint directory, a policy.json, a model.zip or an .onnx file; "
            f"got {spec!r}, which does not exist")
    policy = load_policy(path)
    name = path.name if path.is_dir() else f"{path.parent.name}/{path.name}"
    algo = policy.metadata.get("algorithm") or policy.metadata.get("algo")
    return PlayPolicy(f"{name}" + (f" ({algo})" if algo else ""), dict(policy.env_kwargs),
                      lambda obs: policy.predict(obs)[0], str(path))


# ------------------------------------------------------------------------------ session
class Session:
    """The live robot under one of `policies`, tracking the sliders' goal; no drawing.

    `step()` advances one control step: the goal (the sliders) becomes the env's live command
    (projected onto the feasible set; the env's command filter then limits its rates), the
    active policy acts on the observation. A fall (which the feasible set should prevent) is
    counted and answered by re-seating the robot at rest in the current command.
    """

    def __init__(self, policies: list[PlayPolicy], view: str = "follow", size: tuple[int, int] = VIEW_SIZE):
        if not policies:
            raise ValueError("policies: expected at least one policy")
        self.policies = policies
        self.view = view
        self.size = size
        self.model = SliderModel()
        self.active = 0
        self.env: A1PostureEnv | None = None
        self.steps = 0
        self.falls = 0
        self.switches: list[dict[str, Any]] = []
        self.message = f"driving: {policies[0].name}"
        self.command = nominal_posture()
        self.measured = self.command.copy()
        self.slip = deque(maxlen=50)  # per-step foot slip (4,) m over the last second
        self.slip_total = np.zeros(4)
        self._build(policies[0], nominal_posture())

    @property
    def policy(self) -> PlayPolicy:
        return self.policies[self.active]

    @property
    def dt(self) -> float:
        return self.env.dt

    @property
    def time(self) -> float:
        return self.steps * self.dt

    def _build(self, policy: PlayPolicy, posture: np.ndarray) -> None:
        if self.env is not None:
            self.env.close()
        w, h = self.size
        self.env = A1PostureEnv(**policy.interface(), commands="live", render_mode="rgb_array",
                                render_width=w, render_height=h, camera_view=self.view)
        self._seat(posture)

    def _seat(self, posture: np.ndarray) -> None:
        posture = np.asarray(posture, np.float64)
        self.obs, _ = self.env.reset(seed=0, options={"command_schedule": posture[None]})
        self.env.set_command(*posture)
        self.obs = self.env.observation()
        self.command = posture.copy()
        self.measured = posture.copy()

    def switch(self, index: int) -> str:
        """Makes policy `index` the active one; returns what happened (also `message`)."""
        index = int(index) % len(self.policies)
        if index == self.active:
            return self.message
        new, old = self.policies[index], self.policy
        diff = env_mismatch(old.interface(), new.interface())
        entry = {"t": round(self.time, 3), "from": old.name, "to": new.name, "reset": bool(diff),
                 "settings_differing": sorted(diff)}
        self.active = index
        if diff:
            self._build(new, self.command)
            self.message = (f"switched to {new.name}: its action interface differs ({', '.join(sorted(diff))}), "
                            f"so the robot was re-seated at the current command")
        else:
            self.message = f"switched to {new.name}: same action interface, robot not reset"
        self.switches.append(entry)
        return self.message

    def step(self) -> dict[str, Any]:
        """One control step towards the sliders' goal; returns the step info."""
        self.env.set_command(*self.model.values)
        action = np.asarray(self.policy.act(self.obs), np.float32)
        self.obs, _, terminated, _, info = self.env.step(action)
        self.steps += 1
        self.command = np.asarray(info["command"], np.float64)
        self.measured = np.asarray(info["posture"], np.float64)
        slip = np.asarray(info["foot_slip"], np.float64)
        self.slip.append(slip)
        self.slip_total += slip
        if terminated:
            self.falls += 1
            self._seat(self.command)
            self.message = f"fell at t={self.time:.1f} s: re-seated at the current command"
        return info

    def slip_last_second_mm(self) -> np.ndarray:
        return 1000.0 * np.sum(np.array(self.slip), axis=0) if self.slip else np.zeros(4)

    def frame(self) -> np.ndarray:
        return self.env.frame(view=self.view)

    def next_view(self) -> None:
        self.view = VIEWS[(VIEWS.index(self.view) + 1) % len(VIEWS)]

    def close(self) -> None:
        if self.env is not None:
            self.env.close()
            self.env = None


# ------------------------------------------------------------------------------ drawing
class Panel:
    """Draws the session into a pygame surface: robot view, sliders, goal/command/measured
    table, foot slip, policy list and status; maps mouse positions to slider values."""

    def __init__(self, pygame: Any, surface: Any):
        self.pg = pygame
        self.surface = surface
        self.font = pygame.font.Font(None, 22)
        self.small = pygame.font.Font(None, 18)
        self.big = pygame.font.Font(None, 26)
        w, _ = surface.get_size()
        self.x0 = VIEW_SIZE[0] + 20
        self.track_w = w - self.x0 - 24
        self.slider_y = [62 + 62 * a for a in range(4)]
        self._text_cache: dict[tuple, Any] = {}

    def text(self, s: str, pos: tuple[int, int], color=FG, font=None) -> None:
        font = font or self.font
        key = (s, color, id(font))
        img = self._text_cache.get(key)
        if img is None:
            if len(self._text_cache) > 2000:
                self._text_cache.clear()
            img = self._text_cache[key] = font.render(s, True, color)
        self.surface.blit(img, pos)

    def track(self, a: int) -> tuple[int, int, int]:
        """(x, y, width) of slider a's track."""
        return self.x0, self.slider_y[a] + 22, self.track_w

    def value_at(self, a: int, x: float, box) -> float:
        tx, _, tw = self.track(a)
        f = min(max((x - tx) / tw, 0.0), 1.0)
        return float(box[0][a] + f * (box[1][a] - box[0][a]))

    def hit(self, pos: tuple[int, int]) -> int | None:
        """The slider under `pos`, or None."""
        for a in range(4):
            tx, ty, tw = self.track(a)
            if tx - 8 <= pos[0] <= tx + tw + 8 and ty - 12 <= pos[1] <= ty + 12:
                return a
        return None

    def draw(self, s: Session, ranges: np.ndarray, fps: float, joystick: str | None, recording: bool) -> None:
        pg, surf = self.pg, self.surface
        surf.fill(BG)
        frame = s.frame()
        img = pg.image.frombuffer(frame.tobytes(), (frame.shape[1], frame.shape[0]), "RGB")
        surf.blit(img, (0, 0))
        box = s.model.box
        self.text("posture goal (sliders)", (self.x0, 14), FG, self.big)
        for a in range(4):
            tx, ty, tw = self.track(a)
            k = UNIT_SCALE[a]
            lo_b, hi_b = box[0][a], box[1][a]
            to_x = lambda v: tx + tw * (v - lo_b) / (hi_b - lo_b)  # noqa: B023
            lo, hi = ranges[a]
            pg.draw.rect(surf, INFEASIBLE, (tx, ty - 5, tw, 10))
            pg.draw.rect(surf, SLIDER, (to_x(lo), ty - 5, max(to_x(hi) - to_x(lo), 1), 10))
            for v, c, r in ((s.measured[a], MEAS_C, 4), (s.command[a], CMD_C, 4)):
                pg.draw.line(surf, c, (to_x(v), ty - 11), (to_x(v), ty + 11), 2 if r else 1)
            pg.draw.circle(surf, KNOB, (int(to_x(s.model.values[a])), ty), 8)
            self.text(f"{AXES[a]}", (tx, ty - 24), FG)
            self.text(f"feasible [{lo * k:+.0f}, {hi * k:+.0f}] {UNITS[a].strip()}", (tx + 70, ty - 22), DIM,
                      self.small)
        y = self.slider_y[-1] + 52
        cols = (self.x0 + 78, self.x0 + 168, self.x0 + 258)
        self.text("axis", (self.x0, y), DIM)
        for c, (label, color) in zip(cols, (("goal", GOAL_C), ("tracked", CMD_C), ("measured", MEAS_C))):
            self.text(label, (c, y), color)
        for a in range(4):
            yy = y + 22 + 20 * a
            k = UNIT_SCALE[a]
            self.text(f"{AXES[a]} ({'mm' if a == 3 else 'deg'})", (self.x0, yy), FG, self.small)
            for c, v in zip(cols, (s.model.values[a], s.command[a], s.measured[a])):
                self.text(f"{v * k:+8.1f}", (c, yy), FG)
        y += 22 + 20 * 4 + 8
        slip = s.slip_last_second_mm()
        self.text("foot slip, last 1 s (mm):", (self.x0, y), DIM)
        self.text("  ".join(f"{n} {v:4.1f}" for n, v in zip(("FR", "FL", "RR", "RL"), slip)), (self.x0, y + 20), FG)
        self.text(f"total {1000 * s.slip_total.sum():.0f} mm   falls {s.falls}", (self.x0, y + 40), DIM, self.small)
        y += 66
        self.text("policies (Tab / 1-9):", (self.x0, y), DIM)
        for i, p in enumerate(s.policies[:9]):
            self.text(f"{'>' if i == s.active else ' '} {i + 1} {p.name}"[:52], (self.x0, y + 20 + 18 * i),
                      FG if i == s.active else DIM, self.small)
        # bottom strip under the robot view
        by = VIEW_SIZE[1] + 8
        self.text(s.message[:96], (10, by), FG, self.small)
        self.text(f"t {s.time:7.1f} s   view {s.view} (V)   {fps:4.0f} fps"
                  + (f"   controller: {joystick}" if joystick else "") + ("   REC" if recording else ""),
                  (10, by + 22), DIM, self.small)
        self.text("keys: A/D roll  W/S pitch  Q/E yaw  R/F height  Space nominal  Esc quit", (10, by + 44), DIM,
                  self.small)
        self.text("knob: goal    white tick: tracked command    orange tick: measured", (10, by + 66), DIM, self.small)


class Controls:
    """Keyboard, mouse and game-controller input of the window, applied to a `Session`.

    `handle(event)` takes one pygame event (returns "quit" for Esc or a closed window);
    `move_goal()` moves the goal by one control step of the held keys and sticks.
    """

    def __init__(self, pygame: Any, session: Session, panel: Panel):
        self.pg = pygame
        self.session = session
        self.panel = panel
        self.held: set[str] = set()
        self.dragging: int | None = None
        self.sticks: dict[int, Any] = {}
        pygame.joystick.init()
        for i in range(pygame.joystick.get_count()):
            self._add_stick(i)

    def _add_stick(self, index: int) -> None:
        j = self.pg.joystick.Joystick(index)
        self.sticks[j.get_instance_id()] = j
        self.session.message = f"game controller connected: {j.get_name()}"

    def joystick_name(self) -> str | None:
        return next(iter(self.sticks.values())).get_name() if self.sticks else None

    def handle(self, ev: Any) -> str | None:
        pg, s = self.pg, self.session
        if ev.type == pg.QUIT:
            return "quit"
        if ev.type == pg.KEYDOWN:
            name = pg.key.name(ev.key)
            if name == "escape":
                return "quit"
            if name == "space":
                s.model.set_all(nominal_posture(), s.time)
            elif name == "tab":
                s.switch(s.active + 1)
            elif len(name) == 1 and name in "123456789" and int(name) <= len(s.policies):
                s.switch(int(name) - 1)
            elif name == "v":
                s.next_view()
            else:
                self.held.add(name)
        elif ev.type == pg.KEYUP:
            self.held.discard(pg.key.name(ev.key))
        elif ev.type == pg.MOUSEBUTTONDOWN and ev.button == 1:
            self.dragging = self.panel.hit(ev.pos)
            self._drag(ev.pos)
        elif ev.type == pg.MOUSEBUTTONUP and ev.button == 1:
            self.dragging = None
        elif ev.type == pg.MOUSEMOTION:
            self._drag(ev.pos)
        elif ev.type == getattr(pg, "JOYDEVICEADDED", -1):
            self._add_stick(ev.device_index)
        elif ev.type == getattr(pg, "JOYDEVICEREMOVED", -1):
            self.sticks.pop(ev.instance_id, None)
        elif ev.type == pg.JOYBUTTONDOWN:
            if ev.button == 0:
                s.model.set_all(nominal_posture(), s.time)
            elif ev.button == 1:
                s.switch(s.active + 1)
        return None

    def _drag(self, pos: tuple[int, int]) -> None:
        if self.dragging is not None:
            a = self.dragging
            self.session.model.request(a, self.panel.value_at(a, pos[0], self.session.model.box), self.session.time)

    def rates(self) -> np.ndarray:
        """The goal's rate per axis in [-1, 1] (times `KEY_RATE`): held keys plus sticks."""
        rate = np.zeros(4)
        for a, (dec, inc) in KEYS.items():
            rate[a] += float(any(k in self.held for k in inc)) - float(any(k in self.held for k in dec))
        for j in self.sticks.values():
            ax = [j.get_axis(i) if i < j.get_numaxes() else 0.0 for i in range(4)]
            ax = [0.0 if abs(v) < DEADZONE else v for v in ax]
            rate += np.array([ax[0], -ax[1], -ax[2], -ax[3]])
        return np.clip(rate, -1.0, 1.0)

    def move_goal(self) -> None:
        rate = self.rates()
        s = self.session
        if np.any(rate):
            goal = s.model.values.copy()
            for a in np.flatnonzero(rate):
                s.model.request(int(a), goal[a] + rate[a] * KEY_RATE[a] * s.dt, s.time)


# ---------------------------------------------------------------------------------- run
def _script_events(n_policies: int) -> list[tuple[float, int]]:
    if n_policies < 2:
        return []
    return [(SCRIPT_SECONDS * k / n_policies, k % n_policies) for k in range(1, n_policies + 1)][:-1] + \
        [(SCRIPT_SECONDS - 1.0, 0)]


def run(policies: list[str], headless: bool = False, script: bool = False, seconds: float | None = None,
        record: str | Path | None = None, screenshot: str | Path | None = None, view: str = "follow",
        window: tuple[int, int] = WINDOW) -> dict[str, Any]:
    """Runs the play loop (see the module doc); returns a summary (fps, switches, falls, ...)."""
    if headless:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    elif not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY") and sys.platform.startswith("linux"):
        raise SystemExit("a1posture.play: no display (DISPLAY is not set); use --headless --script, "
                         "or run under xvfb-run")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    pygame = require("pygame", "render", "the play window")
    loaded = [load_play_policy(p) for p in policies]
    session = Session(loaded, view=view)
    pygame.init()
    if headless:
        surface = pygame.Surface(window)
    else:
        surface = pygame.display.set_mode(window)
        pygame.display.set_caption("a1posture play")
    panel = Panel(pygame, surface)
    writer = None
    if record is not None:
        from .video import VideoWriter

        writer = VideoWriter(record, fps=1.0 / session.dt)
    drags = [_Drag(*d) for d in SCRIPT] if script else []
    switches = _script_events(len(loaded)) if script else []
    controls = Controls(pygame, session, panel)
    ranges = session.model.ranges()
    frame_times: list[float] = []
    fps_shown = 0.0
    t0 = time.perf_counter()
    t_begin = last = t0
    cpu0 = time.process_time()
    total_steps = None  # headless: simulated time; the window: wall clock
    if headless:
        total_steps = round((SCRIPT_SECONDS if seconds is None else seconds) / session.dt)
    running = True
    try:
        while running:
            # -- input
            for ev in pygame.event.get():
                if controls.handle(ev) == "quit":
                    running = False
            # -- how many control steps are due
            now = time.perf_counter()
            if headless:
                due = 1
            else:  # real time: the control steps due by the wall clock, one frame drawn after them
                behind = int((now - t0) / session.dt) - session.steps
                if behind > 5:  # fell behind: drop the backlog rather than stall
                    t0 = now - (session.steps + 5) * session.dt
                due = min(max(behind, 0), 5)
                if due == 0:
                    time.sleep(max(t0 + (session.steps + 1) * session.dt - now, 0.0))
                    continue
            for _ in range(due):
                controls.move_goal()
                t = session.time
                for d in drags:
                    if d.start <= t < d.start + d.duration + 1e-9:
                        if not d.origin:
                            d.origin = {k: float(session.model.values[AXES.index(k)]) for k in d.targets}
                        f = min((t - d.start + session.dt) / d.duration, 1.0)
                        for k, v in d.targets.items():
                            session.model.request(k, d.origin[k] + f * (v - d.origin[k]), t)
                while switches and t >= switches[0][0]:
                    session.switch(switches.pop(0)[1])
                session.step()
                if total_steps is not None and session.steps >= total_steps:
                    running = False
                    break
            ranges = session.model.ranges()
            # -- draw
            panel.draw(session, ranges, fps_shown, controls.joystick_name(), writer is not None)
            if not headless:
                pygame.display.flip()
            if writer is not None and due:
                img = pygame.surfarray.pixels3d(surface).transpose(1, 0, 2).copy()
                for _ in range(due):
                    writer.append(img)
            now = time.perf_counter()
            frame_times.append(now - last)
            last = now
            if len(frame_times) % 10 == 0:
                fps_shown = 1.0 / max(float(np.median(frame_times[-30:])), 1e-6)
            if not headless and seconds is not None and now - t_begin >= seconds:
                running = False
        if screenshot is not None:
            Path(screenshot).parent.mkdir(parents=True, exist_ok=True)
            pygame.image.save(surface, str(screenshot))
    finally:
        if writer is not None:
            writer.close()
        pygame.quit()
    wall = last - t_begin
    cpu = time.process_time() - cpu0
    intervals = np.array(frame_times[1:]) if len(frame_times) > 1 else np.array([np.nan])
    summary = {
        "policies": [p.name for p in loaded],
        "active": session.policy.name,
        "seconds_simulated": round(session.time, 3),
        "steps": session.steps,
        "frames": len(frame_times),
        "wall_seconds": round(wall, 2),
        "median_fps": round(float(1.0 / np.median(intervals)), 1),
        "p10_fps": round(float(1.0 / np.percentile(intervals, 90)), 1),
        "mean_fps": round(float(len(frame_times) / max(wall, 1e-9)), 1),
        # CPU time of this process (all its threads) per frame drawn: what a free core would allow
        "cpu_seconds": round(cpu, 2),
        "cpu_ms_per_frame": round(1000.0 * cpu / max(len(frame_times), 1), 2),
        "window": list(window),
        "falls": session.falls,
        "switches": session.switches,
        "sliders": dict(zip(AXES, map(float, session.model.values))),
        "command": dict(zip(AXES, map(float, session.command))),
        "measured": dict(zip(AXES, map(float, session.measured))),
        "clamped_requests": len(session.model.clamps),
        "foot_slip_total_mm": round(float(1000 * session.slip_total.sum()), 1),
        "record": None if record is None else str(record),
    }
    session.close()
    return summary


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 1080x600, got {text!r}") from None
    if w < VIEW_SIZE[0] + 360 or h < VIEW_SIZE[1] + 100:
        raise argparse.ArgumentTypeError(f"expected at least {VIEW_SIZE[0] + 360}x{VIEW_SIZE[1] + 100}, got {text!r}")
    return w, h


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m a1posture.play", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--policy", action="append", default=None, metavar="POLICY",
                    help="baseline, feedback, a checkpoint directory (policy.json, model.zip) or an .onnx file; repeat to "
                         "switch between several (default: baseline)")
    ap.add_argument("--headless", action="store_true", help="no display: an off-screen surface, as fast as it runs")
    ap.add_argument("--script", action="store_true", help="move the sliders (and switch policies) by the script")
    ap.add_argument("--seconds", type=float, default=None,
                    help="stop after this many seconds (window: wall clock; headless: simulated, "
                         f"default {SCRIPT_SECONDS:g} with --script)")
    ap.add_argument("--record", type=Path, default=None, help="write the session as a video (.mp4 or .gif)")
    ap.add_argument("--screenshot", type=Path, default=None, help="save the window as PNG when it closes")
    ap.add_argument("--view", choices=VIEWS, default="follow", help="camera view (default follow)")
    ap.add_argument("--window", type=_size, default=WINDOW, help=f"window size WxH (default {WINDOW[0]}x{WINDOW[1]})")
    ap.add_argument("--json", type=Path, default=None, help="write the summary here")
    args = ap.parse_args(argv)
    if args.seconds is not None and not (math.isfinite(args.seconds) and args.seconds > 0):
        ap.error(f"--seconds: expected a number > 0, got {args.seconds}")
    if args.headless and not args.script and args.seconds is None:
        ap.error("--headless needs --script or --seconds (nobody is at the keys)")
    try:
        summary = run(args.policy or ["baseline"], args.headless, args.script, args.seconds, args.record,
                      args.screenshot, args.view, args.window)
    except (FileNotFoundError, ValueError, ImportError) as e:
        raise SystemExit(f"a1posture.play: {e}") from None
    text = json.dumps(summary, indent=2)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(text)
    return 0 if summary["falls"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
