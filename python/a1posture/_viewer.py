"""A matplotlib window for `render_mode="human"`; needs a display."""

from __future__ import annotations

import os

import numpy as np

from ._checks import require


class Window:
    """Shows frames in one matplotlib figure, updated in place."""

    def __init__(self, title: str):
        require("matplotlib", "render", "render_mode='human'")
        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            raise RuntimeError("render_mode='human' needs a display (DISPLAY is not set); use 'rgb_array'")
        import matplotlib.pyplot as plt

        self._plt = plt
        plt.ion()
        self._fig, self._ax = plt.subplots(num=title)
        self._ax.set_axis_off()
        self._image = None

    def show(self, frame: np.ndarray) -> None:
        if self._image is None:
            self._image = self._ax.imshow(frame)
            self._fig.tight_layout()
        else:
            self._image.set_data(frame)
        self._fig.canvas.draw_idle()
        self._plt.pause(0.001)

    def close(self) -> None:
        self._plt.close(self._fig)
