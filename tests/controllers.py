"""Controllers and actions the tests share."""

from __future__ import annotations

from typing import Any

import numpy as np


class Constant:
    """Every actuator at one normalised force (``Constant(0.0)`` is the passive suspension).

    ``resets`` counts the calls of ``reset``.
    """

    def __init__(self, value: float, n_actions: int = 6) -> None:
        self.name, self.value, self.n_actions = f"constant {value}", value, n_actions
        self.resets = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.full((*np.shape(obs)[:-1], self.n_actions), self.value, dtype=np.float32)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.resets += 1


def random_actions(steps: int, seed: int, bound: float = 1.0) -> np.ndarray:
    """``steps`` actions (steps, 6), uniform in [-bound, bound] (beyond the box if bound > 1)."""
    return np.random.default_rng(seed).uniform(-bound, bound, (steps, 6)).astype(np.float32)


def obs_at_wind(sched: Any, wind_ms: float, speed_kmh: float = 100.0) -> np.ndarray:
    """An observation for the :class:`~maglev_env.control.schedule.WindSchedule` ``sched``
    whose measured speed is ``speed_kmh`` and whose estimated rolling moment is the
    quasi-steady one of ``wind_ms`` (Eq. 8-9), every other channel zero."""
    start, _, scale = sched.layout.slices["est_wind"]
    s0, _, s_scale = sched.layout.slices["speed"]
    obs = np.zeros(sched.layout.size)
    obs[s0] = speed_kmh / s_scale
    moment = sched.aero.forces(np.array([wind_ms]), np.array([speed_kmh / 3.6]))[0, 2]
    obs[start + 2] = moment / scale
    return obs
