"""Pictures of a LongiControl episode for `render_mode="rgb_array"`.

One image shows speed (km/h) over position (m): the track's speed limits as a red step line, the
150 m preview window ahead of the car shaded, the speed profile driven so far in blue and the car
as a black marker at its current position and speed. Drawn with matplotlib's Agg canvas directly
(no pyplot), so rendering works headless and never touches a global backend.
"""

from __future__ import annotations

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from dlreward.envs.track import KMH_PER_MS, PREVIEW_DISTANCE_M, Track

FIGURE_SIZE_INCHES = (6.4, 3.2)
DOTS_PER_INCH = 100  # 640 x 320 pixels
SPEED_AXIS_MAX_KMH = 140.0  # 100 km/h is the highest limit; leave room for speeding


class TrackRenderer:
    """Draws track, limits, driven profile and car into an RGB array; reuse one per environment."""

    def __init__(self):
        self._figure = Figure(figsize=FIGURE_SIZE_INCHES, dpi=DOTS_PER_INCH)
        self._canvas = FigureCanvasAgg(self._figure)
        self._axes = self._figure.add_subplot(1, 1, 1)

    def draw(
        self,
        track: Track,
        position: float,
        speed: float,
        driven_positions: list[float],
        driven_speeds: list[float],
    ) -> np.ndarray:
        """Return the picture as an (H, W, 3) uint8 array."""
        axes = self._axes
        axes.clear()
        self._draw_limits(axes, track)
        axes.axvspan(position, position + PREVIEW_DISTANCE_M, color="0.9", zorder=0)
        axes.plot(
            driven_positions, np.asarray(driven_speeds) * KMH_PER_MS, color="tab:blue", lw=1.5
        )
        axes.plot([position], [speed * KMH_PER_MS], marker="s", color="black", markersize=8)
        axes.set_xlim(0.0, track.length)
        axes.set_ylim(0.0, SPEED_AXIS_MAX_KMH)
        axes.set_xlabel("position (m)")
        axes.set_ylabel("speed (km/h)")
        axes.set_title(f"p = {position:6.1f} m   v = {speed * KMH_PER_MS:5.1f} km/h", fontsize=9)
        self._figure.tight_layout()
        self._canvas.draw()
        rgba = np.asarray(self._canvas.buffer_rgba())
        return np.ascontiguousarray(rgba[:, :, :3])  # a copy: the canvas buffer is reused

    @staticmethod
    def _draw_limits(axes, track: Track) -> None:
        """The limits as a step line, each sign labelled with its km/h value."""
        edges = np.append(track.sign_positions, track.length)
        limits_kmh = track.speed_limits_kmh
        axes.stairs(limits_kmh, edges, color="tab:red", lw=2, baseline=None)
        for sign_position, limit_kmh in zip(track.sign_positions, limits_kmh, strict=True):
            axes.annotate(
                f"{limit_kmh:.0f}",
                (sign_position, limit_kmh),
                textcoords="offset points",
                xytext=(2, 3),
                fontsize=8,
                color="tab:red",
            )

    def close(self) -> None:
        """Release the figure."""
        self._figure.clear()
