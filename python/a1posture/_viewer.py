"""A pygame window for `render_mode="human"`, as Gymnasium's `HumanRendering` draws one."""

from __future__ import annotations

import os
import sys

import numpy as np

from ._checks import require


def _no_display() -> bool:
    """True on Linux without an X or Wayland display (and no SDL driver chosen by the user)."""
    return (
        sys.platform.startswith("linux")
        and not os.environ.get("DISPLAY")
        and not os.environ.get("WAYLAND_DISPLAY")
        and not os.environ.get("SDL_VIDEODRIVER")
    )


class Window:
    """Shows (H, W, 3) uint8 frames in one pygame window, at most `fps` a second, so that
    stepping and rendering in a loop plays in real time."""

    def __init__(self, title: str, fps: float):
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        pygame = require("pygame", "render", "render_mode='human'")
        if _no_display():
            raise RuntimeError(
                "render_mode='human' needs a display: expected DISPLAY or WAYLAND_DISPLAY to be set, "
                "got neither; use render_mode='rgb_array' for frames without a window"
            )
        try:
            pygame.display.init()
        except pygame.error as e:
            raise RuntimeError(f"render_mode='human' could not open a window ({e}); use render_mode='rgb_array'") from e
        driver = pygame.display.get_driver()
        if driver in ("offscreen", "dummy") and not os.environ.get("SDL_VIDEODRIVER"):
            # SDL falls back to a window-less driver when the display does not answer.
            pygame.display.quit()
            raise RuntimeError(
                f"render_mode='human' could not open a window: expected a display at "
                f"DISPLAY={os.environ.get('DISPLAY')!r} / WAYLAND_DISPLAY={os.environ.get('WAYLAND_DISPLAY')!r}, "
                f"got SDL's window-less {driver!r} driver; use render_mode='rgb_array'"
            )
        self._pygame = pygame
        self._title = title
        self.fps = float(fps)
        self._clock = pygame.time.Clock()
        self._screen = None

    def show(self, frame: np.ndarray) -> None:
        pygame = self._pygame
        h, w = frame.shape[:2]
        if self._screen is None or self._screen.get_size() != (w, h):
            self._screen = pygame.display.set_mode((w, h))
            pygame.display.set_caption(self._title)
        image = pygame.image.frombuffer(np.ascontiguousarray(frame, dtype=np.uint8).tobytes(), (w, h), "RGB")
        self._screen.blit(image, (0, 0))
        pygame.event.pump()
        self._clock.tick(self.fps)
        pygame.display.flip()

    def pixels(self) -> np.ndarray:
        """What the window shows now, (H, W, 3) uint8."""
        return np.ascontiguousarray(self._pygame.surfarray.array3d(self._screen).swapaxes(0, 1))

    def close(self) -> None:
        if self._pygame is not None:
            self._pygame.display.quit()
            self._pygame = self._screen = None
