"""LQG scheduled on the measured running speed and the estimated mean crosswind.

The classical counterpart of the learned wind schedule (:mod:`maglev_env.control.schedule`):
a bank of :class:`~maglev_env.control.lqr.LQGController` designs, one per running speed anchor
and wind regime, blended on board as the learned experts are (gain scheduling; Rugh and Shamma
2000, Automatica 36(10), 1401-1425):

    a = sum_i sum_j h_i(V) w_j(U_hat) a_ij,

with h the hat functions of the measured speed V (channel ``speed``) on ``speed_anchors_kmh``,
w those of the estimated mean crosswind U_hat on the regimes' anchors (:class:`WindSchedule`:
the Kalman filter's rolling moment on the cabin, low-passed, mapped to the wind by Eq. 8-9), and
a_ij the action of the design for speed i and regime j. Each design's Kalman filter is made for
its own speed and its regime's design wind (:func:`maglev_env.estimation.physical_model`: the
rail process spectrum in time scales with the speed, the wind force states' spread with the
mean load at the wind), and each regime has its own LQR cost scales and
ride / main blend, tuned on its own winds by ``python -m agents.tools.tuning lqr --regime NAME``
(agents/tuned/lqg_NAME.md; the choices are REGIME_DESIGNS). Every design acts on every step
on the sensor channels, so that its filter stays current when the blend hands over to it.

It reads the ``"estimate"`` observation (the sensors first, then the on-board estimate whose
wind moment the schedule needs), the observation the learned experts read.

Compare the benchmark's ``lqr`` (:class:`~maglev_env.control.lqr.LQGController` made for each
scenario's environment): its filter is designed for the scenario's own speed and mean wind, which
the benchmark fixes, so it is told what this controller has to estimate.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..config import TaskConfig
from .lqr import DEFAULT_BAND, DEFAULT_RIDE, DEFAULT_SCALES, LQGController
from .protocol import frame_size as _frame_size
from .schedule import ScheduleSpec, WindSchedule
from .skyhook import ObservationLayout, as_batch


@dataclass(frozen=True)
class RegimeDesign:
    """One wind regime of the scheduled LQG.

    Attributes:
        name: the regime's name (``agents.tools.tuning --regime NAME``).
        anchor_ms: the estimated mean crosswind (m/s) at which this regime's designs act alone.
        design_wind_ms: the mean wind (m/s) the regime's Kalman filters are designed for (the
            top of the regime's winds, as its tuning sweep's filters are).
        gains: keyword arguments of :class:`LQGController` (cost scales, ride design, blend).
    """

    name: str
    anchor_ms: float
    design_wind_ms: float
    gains: Mapping[str, Any] = field(default_factory=dict)


def _lqg_gains(
    gap_scale: float = DEFAULT_SCALES["gap_scale"],
    ride_gap_scale: float | None = 1.0,
    blend_band: tuple[float, float] = DEFAULT_BAND,
) -> dict[str, Any]:
    ride = None
    if ride_gap_scale is not None:
        ride = dict(DEFAULT_RIDE or {}, gap_scale=ride_gap_scale)
    return {"gap_scale": gap_scale, "ride_scales": ride, "blend_band": blend_band}


REGIME_DESIGNS: tuple[RegimeDesign, ...] = (
    # One soft design in calm air; in wind a band-holding main design (gap_scale 30) blended
    # with a ride design, softer in light wind.
    RegimeDesign("calm", 1.0, 0.0, _lqg_gains(gap_scale=1.0, ride_gap_scale=None)),
    RegimeDesign("light", 3.5, 6.0, _lqg_gains(gap_scale=30.0, ride_gap_scale=1.0)),
    RegimeDesign("moderate", 9.0, 14.0, _lqg_gains(gap_scale=30.0, ride_gap_scale=3.0)),
    RegimeDesign("strong", 18.0, 25.0, _lqg_gains(gap_scale=30.0, ride_gap_scale=3.0)),
)
"""The regimes and their designs: the anchors of the learned four-expert schedule
(agents/schedules/wind4.yml); the gains are the per-regime sweeps' choices
(agents/tuned/lqg_calm.md, ..._light, ..._moderate, ..._strong)."""

SPEED_ANCHORS_KMH = (60.0, 100.0, 140.0)
"""Running speeds (km/h) of the designs' Kalman filters: the benchmark's span and its middle."""


class FusedLQGBank:
    """The designs of a :class:`ScheduledLQG` stepped as one stack: the same filters, gains,
    gap envelopes and integrals as each :class:`LQGController` alone, every design's matrices
    stacked along a leading axis so that a step is a few batched products instead of a dozen
    controllers' worth of small ones (the same arithmetic regrouped: actions within rounding,
    ``tests/control/test_lqg_schedule.py``).

    Per design d, with z = [y, a_prev] the measurements and the previous action:

        x+ = s (x A'_d + a_prev B'_d) + z Z_d      (the filter update of LQGController,
                                                     s = 1 once the member has started)
        a_d = -(x+ K_d + iota_d J_d)               (its LQR law on q - S (rho + T d), q')

    with A'_d = A^T (I - C^T L^T), B'_d = B^T (I - C^T L^T), Z_d = [L^T; -D^T L^T] and K_d the
    gains of the main and ride designs applied to the estimate's state; the two actions are
    blended by each design's gap envelope (beta 1 for a design without a ride design). Needs
    designs of equal shapes without Wk / Wd comfort filter states (``weighting="none"``,
    vertical control: the schedule's designs); :meth:`supports` says whether a bank can.
    """

    def __init__(self, designs: Sequence[LQGController]) -> None:
        if not self.supports(designs):
            raise ValueError("designs must share their shapes and have no comfort filter states")
        first = designs[0]
        self.layout = first.layout
        self.meas = first._meas
        self.dt = first.dt
        a_x, a_p, z_in, k_x, k_i, maps = [], [], [], [], [], []
        lo, hi, decay, has_env, bounds = [], [], [], [], []
        for d in designs:
            kf, m = d.kf, d.kf.model
            n = kf.a.shape[0]
            left = np.eye(n) - kf.c.T @ kf.gain.T  # x+ = prior (I - C^T L^T) + ...
            a_x.append(kf.a.T @ left)
            a_p.append(kf.b.T @ left)
            z_in.append(np.vstack([kf.gain.T, -kf.d.T @ kf.gain.T]))
            # q - S (rho + T d) and q' as maps of the filter state.
            eye = np.eye(n)
            rail = m.rail(eye)  # (n, n_gap): row i the rail positions of unit state i
            q_rel = eye[:, m.index("q")] - rail @ d.rail_static_t
            v = eye[:, m.index("v")]
            blocks = d._blocks if len(d._blocks) == 2 else [d._blocks[0]] * 2
            k_x.append(np.hstack([q_rel @ b[0].T + v @ b[1].T for b in blocks]))
            k_i.append(np.hstack([b[2].T for b in blocks]))
            maps.append(d.int_map.T)
            bounds.append(d.int_bound)
            env = d.envelope
            has_env.append(env is not None)
            lo.append(0.0 if env is None else env.lo)
            hi.append(1.0 if env is None else env.hi)
            decay.append(0.0 if env is None else env.decay)
        self.a_x, self.a_p, self.z_in = np.stack(a_x), np.stack(a_p), np.stack(z_in)
        self.k_x, self.k_i, self.int_map = np.stack(k_x), np.stack(k_i), np.stack(maps)
        self.int_bound = np.asarray(bounds)[:, None, None]
        self.lo, self.hi = np.asarray(lo)[:, None], np.asarray(hi)[:, None]
        self.decay = np.asarray(decay)[:, None]
        self.has_env = np.asarray(has_env)[:, None]
        self.n_actions = first.n_actions
        self.n_designs = len(designs)
        self.batch = 0

    @staticmethod
    def supports(designs: Sequence[LQGController]) -> bool:
        """Whether the designs can share a bank (equal shapes, no comfort filter states)."""
        if not designs:
            return False
        first = designs[0]

        def shape(d: LQGController) -> tuple[Any, ...]:
            kf = d.kf
            return (kf.a.shape, kf.c.shape, d.int_map.shape, d.layout.size, tuple(d._meas))

        return all(
            d.wk is None and d.wd is None and len(d._blocks) in (1, 2) and shape(d) == shape(first)
            for d in designs
        )

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear the designs' states (of the members in ``mask``)."""
        if mask is None or self.batch == 0:
            self.batch = 0
            return
        m = np.asarray(mask, dtype=bool).reshape(-1)
        if m.size != self.batch:
            raise ValueError(f"mask must have {self.batch} entries, got {m.size}")
        for state in (self.x, self.iota, self.peak):
            state[:, m] = 0.0
        self.started[m] = False

    def _ensure(self, batch: int) -> None:
        if batch != self.batch:
            self.batch = batch
            d, n = self.n_designs, self.a_x.shape[1]
            self.x = np.zeros((d, batch, n))
            self.iota = np.zeros((d, batch, self.int_map.shape[2]))
            self.peak = np.zeros((d, batch))
            self.started = np.zeros(batch, dtype=bool)

    def act(self, sensors: FloatArray) -> FloatArray:
        """Every design's action (D, B, n_actions), each clipped to [-1, 1] and rounded to
        float32 as :meth:`LQGController.act` returns it, for sensor frames (B, frame)."""
        lay = self.layout
        self._ensure(sensors.shape[0])
        prev = lay.get(sensors, "prev_action")
        z = np.hstack([*(lay.get(sensors, k) for k in self.meas), prev])
        x = z @ self.z_in
        if self.started.any():
            x += self.started[None, :, None] * (self.x @ self.a_x + prev @ self.a_p)
        self.x = x
        gap = lay.get(sensors, "gap")
        both = -(x @ self.k_x + self.iota @ self.k_i)  # (D, B, 2 n_actions): main, ride
        self.peak = np.maximum(np.abs(gap).max(axis=1)[None, :], self.decay * self.peak)
        beta = np.where(self.has_env, np.clip((self.peak - self.lo) / (self.hi - self.lo), 0, 1), 1)
        na = self.n_actions
        action = beta[..., None] * both[..., :na] + (1.0 - beta[..., None]) * both[..., na:]
        bound = self.int_bound
        self.iota = np.clip(self.iota + self.dt * gap @ self.int_map, -bound, bound)
        self.started[:] = True
        return np.clip(action, -1.0, 1.0).astype(np.float32).astype(np.float64)


class ScheduledLQG:
    """LQG designs blended by the measured speed and the estimated crosswind (module docstring).

    Args:
        config: the environment's TaskConfig with ``observation="estimate"``, ``history=1``.
        regimes: the wind regimes, in increasing anchor order.
        speed_anchors_kmh: the speeds of the designs' filters, increasing.
        tau_s: the wind schedule's low-pass time constant (s).
        name: label for benchmarks.
        fused: step the designs as one :class:`FusedLQGBank` where they allow it (the
            schedule's do; some five times faster at 64 members); False: each design's own
            :meth:`LQGController.act` in turn (the reference the bank is tested against).
    """

    def __init__(
        self,
        config: TaskConfig,
        regimes: Sequence[RegimeDesign] = REGIME_DESIGNS,
        speed_anchors_kmh: Sequence[float] = SPEED_ANCHORS_KMH,
        tau_s: float = 1.0,
        name: str = "lqg-scheduled",
        fused: bool = True,
    ) -> None:
        if config.history != 1:
            raise ValueError(f"history must be 1 for ScheduledLQG, got {config.history!r}")
        speeds = np.asarray(speed_anchors_kmh, dtype=float)
        if speeds.ndim != 1 or speeds.size < 1 or np.any(np.diff(speeds) <= 0):
            raise ValueError(
                f"speed_anchors_kmh must be increasing speeds, got {tuple(speed_anchors_kmh)!r}"
            )
        if not regimes:
            raise ValueError("regimes must name at least one wind regime")
        # One regime alone is a wind schedule of one anchor: the hat functions need two, so a
        # single regime gets a second anchor with the same designs.
        anchors = [float(r.anchor_ms) for r in regimes]
        spec_anchors = tuple(anchors) if len(anchors) > 1 else (anchors[0], anchors[0] + 1.0)
        self.wind = WindSchedule(config, ScheduleSpec(spec_anchors, tau_s))
        self.layout = ObservationLayout.from_config(config)
        sensors = replace(config, observation="sensors", history=1, deck_observer=False)
        self.frame = _frame_size(sensors)
        self.speeds = speeds
        self.regimes = tuple(regimes)
        self.designs = [
            [
                LQGController(
                    replace(
                        sensors,
                        speed_kmh=(float(v), float(v)),
                        wind_speed=(float(r.design_wind_ms), float(r.design_wind_ms)),
                    ),
                    name=f"lqg-{r.name}-{v:g}",
                    **dict(r.gains),
                )
                for r in self.regimes
            ]
            for v in speeds
        ]
        flat = [design for row in self.designs for design in row]
        self.bank = FusedLQGBank(flat) if fused and FusedLQGBank.supports(flat) else None
        self.name = name
        self.n_actions = config.n_actions
        self.last_wind_ms: FloatArray | None = None

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Clear every design's and the schedule's state (of the members in ``mask``)."""
        self.wind.reset(mask)
        if self.bank is not None:
            self.bank.reset(mask)
        for row in self.designs:
            for design in row:
                design.reset(mask)

    def speed_weights(self, speed_kmh: FloatArray) -> FloatArray:
        """(B, I) hat-function weights of the speed anchors for speeds (B,), rows summing to 1."""
        eye = np.eye(self.speeds.size)
        return np.stack(
            [np.interp(speed_kmh, self.speeds, eye[i]) for i in range(self.speeds.size)], axis=-1
        )

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions in [-1, 1] for one observation or a batch (B, obs_dim)."""
        x, single = as_batch(obs, self.layout)
        wind_ms = self.wind.update(x)
        self.last_wind_ms = wind_ms
        w_wind = self.wind.weights(wind_ms)
        if len(self.regimes) == 1:
            w_wind = w_wind.sum(axis=1, keepdims=True)
        s0, _, scale = self.layout.slices["speed"]
        w_speed = self.speed_weights(x[:, s0] * scale)
        sensors = x[:, : self.frame]
        if self.bank is not None:
            # (B, D) weights in the bank's order: speed anchor i, then regime j.
            w = (w_speed[:, :, None] * w_wind[:, None, :]).reshape(x.shape[0], -1)
            action = np.einsum("bd,dba->ba", w, self.bank.act(sensors))
            out = np.clip(action, -1.0, 1.0).astype(np.float32)
            return out[0] if single else out
        action = np.zeros((x.shape[0], self.n_actions))
        for i, row in enumerate(self.designs):
            for j, design in enumerate(row):
                a = np.asarray(design.act(sensors), dtype=float)
                action += (w_speed[:, i] * w_wind[:, j])[:, None] * a
        out = np.clip(action, -1.0, 1.0).astype(np.float32)
        return out[0] if single else out
