"""Side-view frames for ``render_mode="rgb_array"`` (matplotlib, Agg canvas).

Gymnasium's ``RecordVideo`` takes one frame per control step and plays them at the
environment's ``render_fps``, the control rate (100 per second by default), so that the video
runs in real time. Drawing is kept cheap twice over:

- a new picture is drawn at most ``DRAWN_FPS`` times per simulated second; in between,
  ``frame`` returns the last one again (the same read-only array: a recording holds each
  picture once);
- the figure, its axes and artists are made once; the axes, ticks, labels and legend are drawn
  only when they change (a new route, another exaggeration of the deflection, a larger
  acceleration range) and kept as a background image, over which each picture draws the moving
  parts alone (blitting).
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

import numpy as np

from ..physics.vehicle import HEAVE
from ..task import SuspensionTask

HISTORY_S = 5.0
"""Seconds of cabin acceleration shown under the side view."""

N_POINTS = 800
"""Points of the drawn guideway."""

MIN_ACC_RANGE = 0.1
"""Smallest half-range of the acceleration axis (m/s^2)."""

DRAWN_FPS = 25.0
"""New pictures per simulated second, at most (a film's rate)."""


class SideViewRenderer:
    """Guideway deflection (exaggerated, with its scale), the vehicle and recent cabin heave."""

    def __init__(self, width_px: int = 800, height_px: int = 450) -> None:
        try:  # matplotlib is an optional extra (plots), imported where a frame is drawn
            from matplotlib.backends.backend_agg import FigureCanvasAgg
            from matplotlib.figure import Figure
            from matplotlib.patches import Rectangle
        except ImportError as exc:  # pragma: no cover - depends on the installation
            raise ImportError(
                "render_mode='rgb_array' needs matplotlib: pip install 'maglev_env[plots]'"
            ) from exc
        dpi = 100
        self.figure = Figure(figsize=(width_px / dpi, height_px / dpi), dpi=dpi)
        self.canvas = FigureCanvasAgg(self.figure)
        self.t: deque[float] = deque()
        self.acc: deque[float] = deque()
        top, bottom = self.figure.subplots(2, 1, gridspec_kw={"height_ratios": [2, 1]})
        self.top, self.bottom = top, bottom
        # The moving parts (animated: left out of the background, drawn over it every frame).
        (self.rail,) = top.plot([], [], color="0.3", lw=2, label="guideway", animated=True)
        self.vehicle = Rectangle(
            (0.0, 0.0), 14.0, 25.0, color="tab:orange", label="vehicle", animated=True
        )
        top.add_patch(self.vehicle)
        self.title = top.set_title("", fontsize=9, animated=True)
        (self.acc_line,) = bottom.plot([], [], color="tab:red", lw=1, animated=True)
        top.set_ylim(-120.0, 120.0)
        top.set_xlabel("x along the route (m)")
        bottom.set_xlim(-HISTORY_S, 0.0)
        bottom.set_xlabel("time before now (s)")
        bottom.set_ylabel("cabin z'' (m/s$^2$)")
        self._span: Any = None
        self._legend: Any = None
        self._layout: tuple | None = None  # what the background shows
        self._background: Any = None
        self._acc_range = MIN_ACC_RANGE
        self._route: tuple | None = None
        self._x = np.zeros(0)
        self._rail_matrix: np.ndarray | None = None
        self._last: np.ndarray | None = None  # the last picture, and its simulated time
        self._last_t = 0.0

    def clear(self) -> None:
        self.t.clear()
        self.acc.clear()
        self._acc_range = MIN_ACC_RANGE
        self._last = None

    def record(self, task: SuspensionTask) -> None:
        e = task.engine
        n = e.system.n_bridge
        self.t.append(float(e.t[0]))
        self.acc.append(float(e.state.a[0, n + HEAVE]))
        while self.t and self.t[-1] - self.t[0] > HISTORY_S:
            self.t.popleft()
            self.acc.popleft()

    def _rail_shape(self, task: SuspensionTask) -> tuple[np.ndarray, np.ndarray | None]:
        """Drawn x and the matrix from the bridge's modal coordinates to the rail deflection
        there (the mode shapes of one route, evaluated once)."""
        e = task.engine
        offset = float(task.config.simulation.deck.track_eccentricity_m)
        route = (id(e.bridge), e.x_start, e.x_end, e.system.n_bridge, offset)
        if route != self._route:
            self._route = route
            self._x = np.linspace(e.x_start, e.x_end, N_POINTS)
            self._rail_matrix = None
            if e.system.n_bridge:
                shapes = e.bridge.shapes_at(self._x)
                self._rail_matrix = shapes[:, 0, :] + offset * shapes[:, 2, :]
        return self._x, self._rail_matrix

    def frame(self, task: SuspensionTask) -> np.ndarray:
        e = task.engine
        now = float(e.t[0])
        # (The tolerance: a step's time is a sum of floats.)
        if self._last is not None and 0.0 <= now - self._last_t < 1.0 / DRAWN_FPS - 1e-9:
            return self._last
        self._last = self._draw(task)
        self._last.setflags(write=False)
        self._last_t = now
        return self._last

    def _draw(self, task: SuspensionTask) -> np.ndarray:
        e = task.engine
        n = e.system.n_bridge
        x, matrix = self._rail_shape(task)
        rail = matrix @ e.state.u[0, :n] if matrix is not None else np.zeros_like(x)
        peak = max(float(np.max(np.abs(rail))), 1e-3)
        exaggeration = 10.0 ** np.floor(np.log10(20.0 / peak))  # deflection drawn ~10-100 m
        t = np.asarray(self.t)
        acc = np.asarray(self.acc)
        if acc.size:
            # Grows within an episode, in 1-2-5 steps: the axis is redrawn a few times only.
            self._acc_range = max(self._acc_range, _nice_ceiling(float(np.max(np.abs(acc)))))
        layout = (e.x_start, e.x_end, e.bridge_length, e.on_bridge, exaggeration, self._acc_range)
        if layout != self._layout:
            self._draw_background(layout)

        xv = float(e.position()[0])
        zv = float(np.interp(xv, x, rail)) * exaggeration
        self.rail.set_data(x, rail * exaggeration)
        self.vehicle.set_xy((xv - 7.0, zv + 4.0))
        self.title.set_text(
            f"t = {e.t[0]:5.1f} s   V = {e.speed_kmh[0]:.0f} km/h   "
            f"U = {e.wind_speed[0]:.0f} m/s   rail deflection under vehicle "
            f"{zv / exaggeration * 1000:+.1f} mm"
        )
        self.acc_line.set_data(t - t[-1] if t.size else t, acc)
        self.canvas.restore_region(self._background)
        for artist in (self.rail, self.vehicle, self.title):
            self.top.draw_artist(artist)
        self.bottom.draw_artist(self.acc_line)
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()

    def _draw_background(self, layout: tuple) -> None:
        x_start, x_end, bridge_length, on_bridge, exaggeration, acc_range = layout
        top, bottom = self.top, self.bottom
        if self._span is not None:
            self._span.remove()
        self._span = top.axvspan(
            0.0,
            bridge_length,
            color="tab:blue",
            alpha=0.08,
            label="bridge" if on_bridge else "rigid guideway section",
        )
        top.set_xlim(x_start, x_end)
        top.set_ylabel(f"deflection x {exaggeration:g}")
        bottom.set_ylim(-acc_range, acc_range)
        if self._legend is not None:
            self._legend.remove()
        # In the background (drawing it over the moving parts would double the cost of a frame).
        self._legend = top.legend(loc="upper right", fontsize=8)
        self.title.set_text("t")  # a title's height for the layout
        self.figure.tight_layout()
        self.canvas.draw()
        self._background = self.canvas.copy_from_bbox(self.figure.bbox)
        self._layout = layout

    def close(self) -> None:
        self.figure.clear()
        self._layout = self._background = self._last = None


def _nice_ceiling(value: float) -> float:
    """The smallest of 1, 2, 5 times a power of ten that is >= ``value`` (and >= the minimum)."""
    if not math.isfinite(value) or value <= MIN_ACC_RANGE:
        return MIN_ACC_RANGE
    power = 10.0 ** math.floor(math.log10(value))
    for step in (1.0, 2.0, 5.0, 10.0):
        if step * power >= value:
            return step * power
    return 10.0 * power  # pragma: no cover - the loop always returns
