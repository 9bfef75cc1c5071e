"""Videos of A1Posture: write frames to MP4 or GIF, and record one episode of a policy.

    from a1posture.video import record_episode
    record_episode("out.mp4", policy=None, env_kwargs={"residual": True}, schedule=S)

MP4 (also .mkv, .mov, .avi: H.264 in each) goes through imageio's ffmpeg plugin (the
`imageio-ffmpeg` package ships the ffmpeg binary), GIF through Pillow with one shared palette.
Both are in the `render` extra; a missing one raises ImportError with the pip command that
installs it.
"""

from __future__ import annotations

from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ._checks import require

__all__ = ["VideoWriter", "gif_durations", "overlay", "record_episode", "write_video"]

#: Containers written with H.264 (WebM is left out: it takes only VP8/VP9/AV1).
FFMPEG_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi")
GIF_SUFFIXES = (".gif",)


def _imageio():
    return require("imageio.v2", "render", "writing videos")


class VideoWriter:
    """Appends (H, W, 3) uint8 frames to an MP4 or GIF file; use as a context manager.

    MP4 frames are streamed to ffmpeg (H.264 at imageio's `quality` 0-10, yuv420p, odd sizes
    padded to even). GIF frames are kept and written on `close` with one palette of `colors`
    colours for the whole clip, without dithering, which keeps the file small. GIF stores
    delays in whole 1/100 s, so the frames get whole centiseconds that add up to the clip's
    exact length (`gif_durations`: 30 fps plays as 3, 3, 4 cs); above 50 fps some delays
    fall under 2 cs, which most viewers slow down.
    """

    def __init__(self, path: str | Path, fps: float = 50.0, quality: float = 7.0, colors: int = 64):
        self.path = Path(path)
        suffix = self.path.suffix.lower()
        if suffix not in FFMPEG_SUFFIXES + GIF_SUFFIXES:
            raise ValueError(
                f"path: expected a file ending in one of {FFMPEG_SUFFIXES + GIF_SUFFIXES}, got {str(path)!r}"
            )
        if not np.isfinite(fps) or fps <= 0:
            raise ValueError(f"fps: expected a number > 0, got {fps!r}")
        self.fps = float(fps)
        if not isinstance(colors, (int, np.integer)) or not 2 <= colors <= 256:
            raise ValueError(f"colors: expected an integer in [2, 256], got {colors!r}")
        self.colors = int(colors)
        self.gif = suffix in GIF_SUFFIXES
        self.frames = 0
        self._shape: tuple[int, ...] | None = None
        self._gif_frames: list[np.ndarray] = []
        self._writer = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not self.gif:
            iio2 = _imageio()
            require("imageio_ffmpeg", "render", f"writing {suffix}")
            self._writer = iio2.get_writer(
                str(self.path), format="FFMPEG", mode="I", fps=self.fps, codec="libx264", quality=quality,
                pixelformat="yuv420p", macro_block_size=1, ffmpeg_log_level="error",
                output_params=["-preset", "faster"],
            )

    def append(self, frame: np.ndarray) -> None:
        """Adds one (H, W, 3) uint8 frame; every frame must have the first one's shape."""
        f = np.asarray(frame)
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"frame: expected an (H, W, 3) uint8 array, got {f.dtype} {f.shape}")
        if self._shape is None:
            self._shape = f.shape
        elif f.shape != self._shape:
            raise ValueError(f"frame: expected shape {self._shape} like the first frame, got {f.shape}")
        if self.gif:
            self._gif_frames.append(f.copy())
        else:
            h, w = f.shape[:2]
            if h % 2 or w % 2:  # yuv420p needs even sizes
                f = np.pad(f, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
            self._writer.append_data(f)
        self.frames += 1

    def close(self) -> Path:
        """Finishes the file and returns its path."""
        if self.gif:
            if self._gif_frames:
                _write_gif(self.path, self._gif_frames, self.fps, self.colors)
                self._gif_frames = []
        elif self._writer is not None:
            self._writer.close()
            self._writer = None
        return self.path

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _write_gif(path: Path, frames: list[np.ndarray], fps: float, colors: int) -> None:
    from PIL import Image

    # One palette from frames spread over the clip: no per-frame palette flicker, and frames
    # that share a palette let Pillow store only the part that changed.
    pick = np.unique(np.linspace(0, len(frames) - 1, min(len(frames), 8)).round().astype(int))
    sample = Image.fromarray(np.concatenate([frames[i] for i in pick], axis=0))
    palette = sample.quantize(colors=colors, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    images[0].save(
        path, format="GIF", save_all=True, append_images=images[1:], duration=gif_durations(len(frames), fps),
        loop=0, optimize=True,
    )


def gif_durations(frames: int, fps: float) -> list[int]:
    """Per-frame GIF delays in ms, each a whole number of centiseconds (what GIF stores),
    such that the first k frames last round(100 k / fps) cs: the rounding never accumulates,
    so `frames` frames last frames / fps s to the nearest centisecond."""
    ends = np.round(np.arange(1, frames + 1) * 100.0 / fps).astype(np.int64)
    return (10 * np.diff(ends, prepend=0)).tolist()


def write_video(path: str | Path, frames: Iterable[np.ndarray], fps: float = 50.0) -> Path:
    """Writes the frames to `path` (.mp4 or .gif, see `VideoWriter`) and returns the path."""
    with VideoWriter(path, fps=fps) as w:
        for f in frames:
            w.append(f)
    return w.path


@lru_cache(maxsize=8)
def _font(size: int):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow < 10.1: one small bitmap font
        return ImageFont.load_default()


def overlay(frame: np.ndarray, lines: list[str], size: int | None = None) -> np.ndarray:
    """A copy of the frame with `lines` of text in a translucent white box at its top left."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    size = size or max(9, round(h / 30))
    font = _font(size)
    pad, step = max(2, size // 3), size + max(2, size // 4)
    probe = ImageDraw.Draw(Image.new("L", (1, 1)))
    bw = min(w, int(max((probe.textlength(t, font=font) for t in lines), default=0)) + 2 * pad)
    bh = min(h, pad + step * len(lines))
    out = np.array(frame, dtype=np.uint8, copy=True)
    box = Image.fromarray(out[:bh, :bw]).convert("RGBA")
    layer = Image.new("RGBA", box.size, (255, 255, 255, 170))
    draw = ImageDraw.Draw(layer)
    for i, t in enumerate(lines):
        draw.text((pad, pad + i * step), t, fill=(20, 20, 25, 255), font=font)
    out[:bh, :bw] = np.asarray(Image.alpha_composite(box, layer).convert("RGB"))
    return out


def _posture_text(name: str, p: np.ndarray) -> str:
    return f"{name} r{np.degrees(p[0]):+5.1f}° p{np.degrees(p[1]):+5.1f}° y{np.degrees(p[2]):+5.1f}° h{1000 * p[3]:4.0f}mm"


def record_episode(
    path: str | Path,
    policy: Any = None,
    env_kwargs: dict[str, Any] | None = None,
    schedule: np.ndarray | None = None,
    seed: int = 0,
    *,
    view: str = "follow",
    width: int = 640,
    height: int = 480,
    every: int = 1,
    distance: float = 1.2,
    label: str | None = None,
    text: bool = True,
    progress: bool = True,
) -> dict[str, np.ndarray]:
    """Runs one episode of `policy` in a rendering `A1Posture-v0` and writes its video.

    `policy` has SB3's `predict` (None: the zero action, i.e. the IK controller when
    `env_kwargs` has `residual=True`); `schedule` (T, 4) fixes the commands (None: drawn from
    `seed`). Every `every`-th control step becomes a frame, played at 1 / (control_dt * every)
    fps, so the video runs in real time. Returns the episode's per-step `posture` and `command` (T, 4).
    """
    import gymnasium as gym

    if not isinstance(every, (int, np.integer)) or every < 1:
        raise ValueError(f"every: expected an integer >= 1, got {every!r}")
    env = gym.make(
        "A1Posture-v0", render_mode="rgb_array", render_width=width, render_height=height,
        camera_view=view, camera_distance=distance, **(env_kwargs or {}),
    )
    options = None if schedule is None else {"command_schedule": np.asarray(schedule, dtype=np.float64)}
    obs, info = env.reset(seed=seed, options=options)
    total = len(options["command_schedule"]) if options else env.spec.max_episode_steps
    dt = float(env.unwrapped.config["control_dt"])
    bar = None
    if progress:
        try:
            from tqdm.auto import tqdm

            bar = tqdm(total=total, desc=f"video {Path(path).name}", unit="step", leave=False, disable=None)
        except ImportError:
            bar = None
    postures, commands = [], []
    step = 0

    def add(writer: VideoWriter, posture, command) -> None:
        frame = env.render()
        if text:
            lines = [f"{label or 'A1Posture-v0'}  t = {step * dt:5.2f} s"]
            if command is not None:
                lines += [_posture_text("cmd ", command), _posture_text("meas", posture)]
            frame = overlay(frame, lines)
        writer.append(frame)

    try:
        with VideoWriter(path, fps=1.0 / (dt * every)) as writer:
            add(writer, None, None)
            done = False
            while not done:
                if policy is None:
                    action = np.zeros(env.action_space.shape, np.float32)
                else:
                    action, _ = policy.predict(obs, deterministic=True)
                obs, _, term, trunc, info = env.step(np.asarray(action, dtype=np.float32).reshape(env.action_space.shape))
                step += 1
                postures.append(info["posture"])
                commands.append(info["command"])
                done = term or trunc
                if step % every == 0 or done:
                    add(writer, info["posture"], info["command"])
                if bar is not None:
                    bar.update(1)
    finally:
        if bar is not None:
            bar.close()
        env.close()
    return {"posture": np.array(postures), "command": np.array(commands)}
