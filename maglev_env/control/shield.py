"""A safety layer for any controller: near the gap band's edge the action blends into LQG's.

The applied action is

    a = (1 - beta) a_ctrl + beta a_guard,    beta = clip((m - lo) / (hi - lo), 0, 1)

with a_guard the action of a gap-holding controller (:class:`~maglev_env.control.LQGController`
with its default gains, which keeps every gap in the band on the benchmark's crossings) and m
the largest measured gap deviation relative to its band half-width, held by a peak detector
(:class:`~maglev_env.control.skyhook.GapEnvelope`: it rises at once and decays with the time
constant ``tau_s``, so that the blend does not flicker). While every gap is within ``lo`` of
its band the controller acts alone; from ``hi`` on the guard acts alone. This is a shield in
the sense of Alshiekh et al. (2018), "Safe Reinforcement Learning via Shielding", AAAI, with a
continuous hand-over instead of a switch, the same blend the LQG controller uses between its
ride and gap designs.

The guard runs on every step (also while beta = 0), so that its Kalman filter, gap integral
and weighting-filter states are current when it takes over. It reads the sensor channels of
the newest observation frame, as a base controller does (:func:`make_base`).
"""

from __future__ import annotations

import numbers
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..config import TaskConfig
from .residual import Controller, make_base
from .skyhook import GapEnvelope, ObservationLayout

GUARDS = ("lqg",)
"""Names of the controllers a shield hands over to (the ``shield`` argument of the envs)."""

DEFAULT_SHIELD_BAND: tuple[float, float] = (0.6, 0.9)
"""Hand-over band (lo, hi) as fractions of the gap band half-width: the guard starts to take
over at 60 % of the band (6 mm of the 10 mm default) and acts alone from 90 %."""

DEFAULT_SHIELD_TAU_S = 0.5
"""Release time constant of the peak detector (s): a few periods of the primary suspension's
heave mode (about 1-2 Hz), so that the guard stays in while a gust or a span pushes the gaps."""


@dataclass(frozen=True)
class ShieldSpec:
    """The ``shield`` argument of the environments and of a run, checked.

    Attributes:
        guard: the controller that takes over near the band edge (one of :data:`GUARDS`).
        band: (lo, hi), fractions of the gap band half-width: hand-over start and end.
        tau_s: release time constant of the gap peak detector (s), in (0, 60].
    """

    guard: str = "lqg"
    band: tuple[float, float] = DEFAULT_SHIELD_BAND
    tau_s: float = DEFAULT_SHIELD_TAU_S

    def __post_init__(self) -> None:
        if self.guard not in GUARDS:
            raise ValueError(f"shield guard must be one of {GUARDS}, got {self.guard!r}")
        band = self.band
        ok = (
            isinstance(band, (tuple, list))
            and len(band) == 2
            and all(isinstance(b, numbers.Real) and not isinstance(b, bool) for b in band)
            and 0.0 <= band[0] < band[1] <= 1.0
        )
        if not ok:
            raise ValueError(
                f"shield band must be (lo, hi) with 0 <= lo < hi <= 1 (fractions of the gap "
                f"band), got {band!r}"
            )
        object.__setattr__(self, "band", (float(band[0]), float(band[1])))
        tau = self.tau_s
        number = isinstance(tau, numbers.Real) and not isinstance(tau, bool)
        if not (number and np.isfinite(tau) and 0.0 < tau <= 60.0):
            raise ValueError(f"shield tau_s must be a number in (0, 60] s, got {tau!r}")
        object.__setattr__(self, "tau_s", float(tau))

    @classmethod
    def parse(cls, value: Any) -> ShieldSpec | None:
        """None (no shield), a guard name, a mapping of the fields, or a ShieldSpec."""
        if value is None or isinstance(value, ShieldSpec):
            return value
        if isinstance(value, str):
            return cls(guard=value)
        if isinstance(value, Mapping):
            unknown = sorted(map(str, set(value) - {"guard", "band", "tau_s"}))
            if unknown:
                raise ValueError(f"shield: unknown keys {unknown} (allowed: guard, band, tau_s)")
            return cls(**value)
        raise ValueError(
            f"shield must be None, a guard name {GUARDS} or a mapping with guard, band and "
            f"tau_s, got {value!r}"
        )

    def to_dict(self) -> dict[str, Any]:
        """The plain form recorded in a run's config.yml."""
        return {"guard": self.guard, "band": list(self.band), "tau_s": self.tau_s}


class Shield:
    """The hand-over of a controller's action to the guard near the band edge.

    Args:
        config: the task configuration the observations come from.
        spec: the guard, the hand-over band and the release time constant.

    ``filter(obs, action)`` returns the applied actions for a batch (or one observation) and
    keeps ``beta`` (the guard's share on the last step, per member) for diagnostics.
    """

    def __init__(self, config: TaskConfig, spec: ShieldSpec | None = None) -> None:
        self.spec = spec or ShieldSpec()
        self.guard: Controller = make_base(self.spec.guard, config)
        self.name = self.spec.guard
        frame = replace(config, history=1)
        self.layout = ObservationLayout.from_config(frame)
        self.guidance = self.layout.guidance
        limits = [config.gap_limit_m] * 6
        if self.guidance:
            limits += [config.lateral_band_m] * 6
        self.inv_limits = 1.0 / np.asarray(limits)
        # Deviations enter relative to their band, so the envelope works on a unit half-width.
        self.envelope = GapEnvelope(1.0, self.spec.band, self.spec.tau_s, config.control_dt)
        self.peak = np.zeros(0)
        self.beta = np.zeros(0)

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the guard's and the envelope's state (of the members in ``mask``)."""
        self.guard.reset(mask)
        if mask is None:
            self.peak = np.zeros(0)
        elif self.peak.size:
            self.peak[np.asarray(mask, dtype=bool)] = 0.0

    def _relative_gaps(self, obs: FloatArray) -> FloatArray:
        frame = obs[:, -self.layout.size :] if obs.shape[1] != self.layout.size else obs
        gap = self.layout.get(frame, "gap")
        if self.guidance:
            gap = np.hstack([gap, self.layout.get(frame, "lat_gap")])
        return gap * self.inv_limits

    def filter(
        self, obs: np.ndarray, action: np.ndarray, authority: np.ndarray | None = None
    ) -> np.ndarray:
        """The applied action for the controller's ``action`` on the observation ``obs``;
        ``authority`` (B,), in [0, 1], scales the guard's share: the part of the controller
        still acting (a wind schedule's experts after their fades), None for all of it."""
        x = np.asarray(obs, dtype=np.float64)
        single = x.ndim == 1
        x2 = x[None, :] if single else x
        a = np.asarray(action, dtype=np.float64).reshape(x2.shape[0], -1)
        a = np.clip(a, -1.0, 1.0)
        a_guard = np.asarray(self.guard.act(x[None, :] if single else x), dtype=np.float64)
        a_guard = a_guard.reshape(a.shape)
        if self.peak.shape != (x2.shape[0],):
            self.peak = np.zeros(x2.shape[0])
        self.peak, self.beta = self.envelope.update(self.peak, self._relative_gaps(x2))
        if authority is not None:
            self.beta = self.beta * np.asarray(authority, dtype=np.float64).reshape(-1)
        out = (1.0 - self.beta[:, None]) * a + self.beta[:, None] * a_guard
        out = np.clip(out, -1.0, 1.0).astype(np.float32)
        return out[0] if single else out


class ShieldedController:
    """A controller with a :class:`Shield`: ``act(obs)`` is the shield's filter of its action."""

    def __init__(self, controller: Controller, shield: Shield, name: str | None = None) -> None:
        self.controller, self.shield = controller, shield
        self.name = name or f"{controller.name}+shield"

    def act(self, obs: np.ndarray) -> np.ndarray:
        action = self.controller.act(obs)
        # A wind schedule's faded experts hand their share to the passive suspension, the
        # guard's share included (maglev_env.control.schedule, ``active_share``).
        authority = getattr(self.controller, "active_share", None)
        return self.shield.filter(obs, action, authority)

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.controller.reset(mask)
        self.shield.reset(mask)
