"""Gain scheduling of several controllers on the mean crosswind the vehicle estimates.

Each expert is a controller made for one wind regime (a policy trained in calm air, another in
wind). The applied action blends the two experts whose anchor wind speeds bracket the estimated
mean crosswind U_hat, linearly in U_hat (gain scheduling: Rugh and Shamma 2000, "Research on
gain scheduling", Automatica 36(10), 1401-1425; the same blend the LQG controller uses between
its ride and gap designs):

    a = sum_k w_k(U_hat) f_k(U_hat) a_k,    w: piecewise-linear hat functions on the anchors

(below the first anchor the first expert acts alone, above the last the last one). f_k is 1
unless the expert has a fade (``ScheduleSpec.fades_ms``): above the winds it was made for, its
action falls linearly to zero, the passive suspension. Behind a shield the guard's authority
falls with it (:attr:`ScheduledController.active_share`), so that a wholly faded expert is the
passive vehicle, not the passive vehicle behind the guard. An expert may also have a speed gate
(``ScheduleSpec.speed_gates_kmh``): above a measured running speed its share w_k closes
linearly and goes to the ungated experts of its route, blended among themselves by the wind
(:meth:`WindSchedule.weights`): the two-dimensional schedule of the scheduled LQG
(:mod:`maglev_env.control.lqg_schedule`) in its simplest form, one expert kept to low speeds.

U_hat is what the vehicle can compute on board: the Kalman filter's rolling moment on the cabin
(``observation="estimate"``, the third channel of ``est_wind``, :mod:`maglev_env.estimation`)
low-passed with the time constant ``tau_s`` (the gusts average out, the mean load stays), then
mapped to the mean crosswind whose quasi-steady rolling moment at the measured running speed
(channel ``speed``) it is (Eq. 8-9 of Kwon et al. 2008, the cabin's coefficient table of
:class:`~maglev_env.physics.aero.VehicleAerodynamics`). The rolling moment is the wind load the
filter sees best: it tilts the cabin on its secondary springs, which the gap sensors and the
roll gyro measure, while with heave-only control the mean side force is carried by the
guidance magnets where no sensor sees it (measured at 10-30 m/s on the ground: the filtered
estimate within 0.1-4 % of the model's mean moment, that of the side force 0-1 % of it). The moment
grows monotonically with the crosswind at every running speed, so the map is inverted by
interpolation on a grid of wind speeds.

Every expert acts on every step, so that experts with a state (a filter, a base controller)
stay current when the blend hands over to them.
"""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..config import TaskConfig
from ..physics.aero import VehicleAerodynamics
from .protocol import Controller
from .skyhook import ObservationLayout, as_batch

DEFAULT_SCHEDULE_TAU_S = 1.0
"""Low-pass time constant of the moment estimate (s). Measured with LQG at 60 and 140 km/h in
10 m/s: the wind estimate passes 5 m/s 1.2-1.3 s after the start and stays above 8.7 m/s from
3 s on (3 s: 2.4 s, and above 6.2 m/s); in calm air it stays at 0. The gusts' effect on the
filtered moment is small because the Kalman filter's wind states already follow only the
slow part of the load (:mod:`maglev_env.estimation`)."""

WIND_GRID_MS = np.linspace(0.0, 60.0, 241)
"""Mean crosswinds (m/s) of the moment map's inversion (0.25 m/s apart)."""

ROLL = 2  # the rolling moment in ``est_wind`` (side force, lift, roll, yaw moment)
ROUTES = ("ground", "bridge")
"""The guideways an expert of a route schedule is trained for (:class:`ScheduleSpec`)."""
MAX_GATE_KMH = 600.0
"""The highest speed a gate's edges may name (km/h): far above the task's running speeds."""


@dataclass(frozen=True)
class ScheduleSpec:
    """The wind schedule of a :class:`ScheduledController`, checked.

    Attributes:
        anchors_ms: the mean crosswind (m/s) each expert is made for, one per expert, at
            least two, increasing strictly (with routes: on each route, at least one, and a
            route's one expert acts alone); between two anchors the action blends linearly.
        tau_s: low-pass time constant of the moment estimate (s), in (0, 60].
        routes: per expert, the guideway it acts on, ``"ground"`` (the rigid guideway) or
            ``"bridge"`` (the bridge route), or None for both; None for the whole tuple: every
            expert acts on both. The vehicle knows which line it runs on, as it knows the
            bridge's modal data: a route schedule blends only the experts trained for it.
        fades_ms: per expert, the estimated mean crosswinds ``(start, end)`` (m/s) over which
            its action fades linearly to zero (the passive suspension) above the winds it was
            trained for, or None for an expert that acts at every wind; None for the whole
            tuple: no expert fades. An expert is made for an envelope; beyond it the magnets
            are better left to the gap controller than to a policy that never felt that
            wind (docs/learning.md, "Robustness").
        speed_gates_kmh: per expert, the measured running speeds ``(open_below, shut_above)``
            (km/h) over which its share of the blend closes linearly with the speed, or None
            for an expert that acts at every speed; None for the whole tuple: no gates. The
            share a gated expert gives up goes to the ungated experts of its route, blended
            among themselves by the wind (:meth:`WindSchedule.weights`), so that every route
            needs one. A controller better than the others only at low speed (skyhook on the
            bridge in strong wind, docs/learning.md "Strong wind on the bridge") gets its share
            there and nowhere else.
    """

    anchors_ms: tuple[float, ...]
    tau_s: float = DEFAULT_SCHEDULE_TAU_S
    routes: tuple[str | None, ...] | None = None
    fades_ms: tuple[tuple[float, float] | None, ...] | None = None
    speed_gates_kmh: tuple[tuple[float, float] | None, ...] | None = None

    def __post_init__(self) -> None:
        anchors = self.anchors_ms
        least = 2 if self.routes is None else 1  # a route's one expert is a schedule
        if not isinstance(anchors, tuple) or len(anchors) < least:
            words = "two wind speeds" if least == 2 else "one wind speed"
            raise ValueError(
                f"schedule anchors_ms must be a tuple of at least {words}, got {anchors!r}"
            )
        for value in anchors:
            if not _real(value) or not 0.0 <= float(value) <= float(WIND_GRID_MS[-1]):
                raise ValueError(
                    f"schedule anchors_ms must be wind speeds in [0, {WIND_GRID_MS[-1]:g}] m/s, "
                    f"got {anchors!r}"
                )
        if self.routes is not None:
            if not isinstance(self.routes, tuple) or len(self.routes) != len(anchors):
                raise ValueError(
                    f"schedule routes must be a tuple of one route per expert ({len(anchors)}), "
                    f"got {self.routes!r}"
                )
            bad = [r for r in self.routes if r not in (*ROUTES, None)]
            if bad:
                raise ValueError(
                    f"schedule routes must each be one of {list(ROUTES)} or None, got {bad!r}"
                )
        if self.routes is None and any(b <= a for a, b in itertools.pairwise(anchors)):
            raise ValueError(f"schedule anchors_ms must increase strictly, got {anchors!r}")
        for route in ROUTES if self.routes is not None else ():
            # A route may have one expert, which acts alone there at every wind.
            own = [anchors[i] for i in self.experts_for(route == "bridge")]
            if any(b <= a for a, b in itertools.pairwise(own)):
                raise ValueError(
                    f"schedule anchors_ms on the {route} route must increase strictly, got {own!r}"
                )
        if not _real(self.tau_s) or not 0.0 < float(self.tau_s) <= 60.0:
            raise ValueError(f"schedule tau_s must be in (0, 60] s, got {self.tau_s!r}")
        _check_intervals("fades_ms", self.fades_ms, len(anchors), ("start", "end"), "m/s")
        gates = self.speed_gates_kmh
        _check_intervals(
            "speed_gates_kmh", gates, len(anchors), ("open_below", "shut_above"), "km/h"
        )
        if gates is not None:
            # The share a gated expert gives up goes to the ungated ones of its route.
            lines: tuple[str | None, ...] = ROUTES if self.routes is not None else (None,)
            for line in lines:
                members = self.experts_for(line == "bridge")  # every expert without routes
                if members and all(gates[i] is not None for i in members):
                    where = "" if line is None else f" on the {line} route"
                    raise ValueError(
                        f"schedule speed_gates_kmh: every expert{where} is gated; the share a "
                        f"gated expert gives up goes to the ungated ones, so one must have no "
                        f"gate, got {gates!r}"
                    )

    def experts_for(self, on_bridge: bool) -> list[int]:
        """The indices of the experts that act on the bridge route (True) or the ground."""
        route = "bridge" if on_bridge else "ground"
        if self.routes is None:
            return list(range(len(self.anchors_ms)))
        return [i for i, r in enumerate(self.routes) if r in (route, None)]

    def for_route(self, on_bridge: bool) -> ScheduleSpec:
        """The schedule of the experts of one route (:meth:`experts_for`), each marked with
        that route (so that a route's one expert stays a valid schedule)."""
        own = self.experts_for(on_bridge)
        route = "bridge" if on_bridge else "ground"
        if not own:
            raise ValueError(f"the schedule has no expert for the {route} route")
        fades = None if self.fades_ms is None else tuple(self.fades_ms[i] for i in own)
        gates = (
            None if self.speed_gates_kmh is None else tuple(self.speed_gates_kmh[i] for i in own)
        )
        return ScheduleSpec(
            tuple(self.anchors_ms[i] for i in own), self.tau_s, (route,) * len(own), fades, gates
        )

    @classmethod
    def parse(cls, value: Any) -> ScheduleSpec:
        """From a mapping ``{anchors_ms: [...], tau_s: ...}`` (a run's ``schedule.yml``)."""
        if isinstance(value, ScheduleSpec):
            return value
        if not isinstance(value, Mapping):
            raise ValueError(f"schedule must be a mapping with anchors_ms, got {value!r}")
        unknown = set(value) - {"anchors_ms", "tau_s", "routes", "fades_ms", "speed_gates_kmh"}
        if unknown:
            raise ValueError(f"schedule has unknown key(s) {sorted(unknown)}")
        if "anchors_ms" not in value:
            raise ValueError("schedule needs anchors_ms (the wind speed of each expert)")
        anchors = value["anchors_ms"]
        if not isinstance(anchors, (list, tuple)):
            raise ValueError(f"schedule anchors_ms must be a list, got {anchors!r}")
        routes = value.get("routes")
        if routes is not None and not isinstance(routes, (list, tuple)):
            raise ValueError(f"schedule routes must be a list, got {routes!r}")
        fades = value.get("fades_ms")
        if fades is not None:
            if not isinstance(fades, (list, tuple)):
                raise ValueError(f"schedule fades_ms must be a list, got {fades!r}")
            fades = tuple(tuple(f) if isinstance(f, (list, tuple)) else f for f in fades)
        gates = value.get("speed_gates_kmh")
        if gates is not None:
            if not isinstance(gates, (list, tuple)):
                raise ValueError(f"schedule speed_gates_kmh must be a list, got {gates!r}")
            gates = tuple(tuple(g) if isinstance(g, (list, tuple)) else g for g in gates)
        return cls(
            tuple(anchors),
            value.get("tau_s", DEFAULT_SCHEDULE_TAU_S),
            None if routes is None else tuple(routes),
            fades,
            gates,
        )

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "anchors_ms": [float(a) for a in self.anchors_ms],
            "tau_s": float(self.tau_s),
        }
        if self.routes is not None:
            out["routes"] = list(self.routes)
        if self.fades_ms is not None:
            out["fades_ms"] = [
                None if f is None else [float(f[0]), float(f[1])] for f in self.fades_ms
            ]
        if self.speed_gates_kmh is not None:
            out["speed_gates_kmh"] = [
                None if g is None else [float(g[0]), float(g[1])] for g in self.speed_gates_kmh
            ]
        return out


def _hats(wind_ms: FloatArray, anchors: FloatArray) -> FloatArray:
    """(B, K) hat functions on the K anchors at the winds (B,) (the first and last held
    beyond the ends; one anchor: 1 everywhere)."""
    eye = np.eye(anchors.size)
    return np.stack([np.interp(wind_ms, anchors, eye[j]) for j in range(anchors.size)], axis=-1)


INTERVAL_TOPS = {"m/s": float(WIND_GRID_MS[-1]), "km/h": MAX_GATE_KMH}


def _check_intervals(
    name: str, values: object, count: int, labels: tuple[str, str], unit: str
) -> None:
    """``values``: None, or a tuple of ``count`` entries, each None or ``(lo, hi)`` with
    ``0 <= lo < hi <= top`` (the fades' winds, the speed gates' speeds); else a ValueError that
    names the parameter and its range."""
    if values is None:
        return
    lo_name, hi_name = labels
    if not isinstance(values, tuple) or len(values) != count:
        raise ValueError(
            f"schedule {name} must be a tuple of one ({lo_name}, {hi_name}) or None per expert "
            f"({count}), got {values!r}"
        )
    top = INTERVAL_TOPS[unit]
    for pair in values:
        if pair is None:
            continue
        if (
            not isinstance(pair, tuple)
            or len(pair) != 2
            or not all(_real(v) for v in pair)
            or not 0.0 <= float(pair[0]) < float(pair[1]) <= top
        ):
            raise ValueError(
                f"schedule {name} must each be None or ({lo_name}, {hi_name}) with "
                f"0 <= {lo_name} < {hi_name} <= {top:g} {unit}, got {pair!r}"
            )


def _real(value: object) -> bool:
    return (
        isinstance(value, numbers.Real)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


class WindSchedule:
    """The estimated mean crosswind and the experts' weights, per member.

    Args:
        config: the task configuration of the observations (``observation="estimate"``).
        spec: anchors and time constant (of a route schedule: those of the experts of
            ``config``'s route, :meth:`ScheduleSpec.experts_for`).
    """

    def __init__(self, config: TaskConfig, spec: ScheduleSpec) -> None:
        if config.observation != "estimate":
            raise ValueError(
                f"observation must be 'estimate' for a wind schedule (it reads the estimated "
                f"wind moment on the cabin), got {config.observation!r}"
            )
        if spec.routes is not None:  # a route schedule: the anchors of this route's experts
            spec = spec.for_route(config.on_bridge)
        self.spec = spec
        self.layout = ObservationLayout.from_config(config)
        sim = config.simulation
        self.aero = VehicleAerodynamics(sim.vehicle_aero, sim.wind.air_density_kg_m3)
        self.alpha = 1.0 - math.exp(-config.control_dt / float(spec.tau_s))
        self.anchors = np.asarray(spec.anchors_ms, dtype=float)
        self.moment: FloatArray | None = None  # low-passed |rolling moment| (N m), per member
        self.speed_kmh: FloatArray | None = None  # the last measured running speed, per member
        self.wind_ms: FloatArray | None = None  # the last estimate (m/s), per member
        self._table: FloatArray | None = None  # _moment_table's, for the speeds below
        self._table_speed: FloatArray | None = None

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Forget the filtered moment (of the masked members): it restarts from the next
        estimate."""
        if mask is None or self.moment is None:
            self.moment = None
            return
        self.moment[np.asarray(mask, dtype=bool)] = np.nan

    def update(self, obs: FloatArray) -> FloatArray:
        """Filter the moment of a batch of observations (B, size); the wind (m/s) (B,)."""
        start, _, scale = self.layout.slices["est_wind"]
        moment = np.abs(obs[:, start + ROLL] * scale)
        if self.moment is None or self.moment.shape != moment.shape:
            self.moment = np.full(moment.shape, np.nan)
        fresh = np.isnan(self.moment)
        self.moment = np.where(fresh, moment, self.moment + self.alpha * (moment - self.moment))
        s0, _, s_scale = self.layout.slices["speed"]
        self.speed_kmh = obs[:, s0] * s_scale
        speed_ms = np.maximum(self.speed_kmh, 1.0) / 3.6
        self.wind_ms = self.winds_for(self.moment, speed_ms)
        return self.wind_ms

    def winds_for(self, moment_nm: FloatArray, speed_ms: FloatArray) -> FloatArray:
        """The mean crosswinds (m/s) whose quasi-steady rolling moments at ``speed_ms`` have
        the magnitudes ``moment_nm`` (Eq. 8-9), per member (B,), clipped to the grid: linear
        interpolation in each member's table of the moment over the wind grid (increasing)."""
        table = self._moment_table(speed_ms)
        m = np.clip(moment_nm, table[:, 0], table[:, -1])
        k = np.clip((table < m[:, None]).sum(axis=1), 1, WIND_GRID_MS.size - 1)
        rows = np.arange(m.size)
        lo, hi = table[rows, k - 1], table[rows, k]
        frac = np.where(hi > lo, (m - lo) / np.where(hi > lo, hi - lo, 1.0), 0.0)
        return WIND_GRID_MS[k - 1] + frac * (WIND_GRID_MS[k] - WIND_GRID_MS[k - 1])

    def _moment_table(self, speed_ms: FloatArray) -> FloatArray:
        """|rolling moment| (N m) over WIND_GRID_MS at each member's speed (B, grid), kept
        while the speeds do not change (a crossing's speed is constant: the table is made once
        per crossing, not on every step)."""
        speeds = np.asarray(speed_ms, dtype=float)
        cached = self._table_speed
        if cached is None or cached.shape != speeds.shape or not np.array_equal(cached, speeds):
            forces = self.aero.forces(WIND_GRID_MS[None, :], speeds[:, None])
            self._table = np.abs(forces[..., ROLL])
            self._table_speed = speeds.copy()
        assert self._table is not None
        return self._table

    def wind_for(self, moment_nm: float, speed_ms: float) -> float:
        """:meth:`winds_for` of one moment and speed."""
        return float(self.winds_for(np.array([moment_nm]), np.array([speed_ms]))[0])

    def weights(self, wind_ms: FloatArray, speed_kmh: FloatArray | None = None) -> FloatArray:
        """(B, K) blend weights of the K experts for winds (B,): hat functions on the
        anchors, each row summing to 1. With speeds (B,, km/h) and speed gates
        (:attr:`ScheduleSpec.speed_gates_kmh`), ``w g + (sum_k w_k (1 - g_k)) w_free``: each
        gated expert keeps the part ``g`` of its share that its gate leaves open, and what
        the gated experts give up goes to the ungated ones, ``w_free`` their hat functions on
        their own anchors (without gates, or without speeds, the hat functions alone)."""
        w = _hats(wind_ms, self.anchors)
        gates = self.spec.speed_gates_kmh
        if speed_kmh is None or gates is None or all(g is None for g in gates):
            return w
        speed = np.asarray(speed_kmh, dtype=float)
        open_ = np.ones_like(w)
        for j, gate in enumerate(gates):
            if gate is not None:
                lo, hi = float(gate[0]), float(gate[1])
                open_[:, j] = np.clip((hi - speed) / (hi - lo), 0.0, 1.0)
        free = np.array([g is None for g in gates])
        w_free = np.zeros_like(w)
        w_free[:, free] = _hats(wind_ms, self.anchors[free])
        lost = (w * (1.0 - open_)).sum(axis=1, keepdims=True)
        return w * open_ + lost * w_free

    def gains(self, wind_ms: FloatArray) -> FloatArray:
        """(B, K) factors on the K experts' actions for winds (B,): 1 below an expert's fade,
        0 above it, linear between (:attr:`ScheduleSpec.fades_ms`)."""
        wind_ms = np.asarray(wind_ms, dtype=float)
        out = np.ones((wind_ms.size, self.anchors.size))
        for j, fade in enumerate(self.spec.fades_ms or ()):
            if fade is not None:
                lo, hi = float(fade[0]), float(fade[1])
                out[:, j] = np.clip((hi - wind_ms) / (hi - lo), 0.0, 1.0)
        return out


class ScheduledController:
    """Experts blended by the estimated mean crosswind (module docstring).

    Args:
        experts: one controller per anchor of ``schedule``, in the anchors' order.
        schedule: the :class:`WindSchedule` of the task configuration.
        name: label.
    """

    def __init__(
        self, experts: Sequence[Controller], schedule: WindSchedule, name: str = "scheduled"
    ) -> None:
        if len(experts) != schedule.anchors.size:
            raise ValueError(
                f"experts must be one per schedule anchor ({schedule.anchors.size}), "
                f"got {len(experts)}"
            )
        self.experts = list(experts)
        self.schedule = schedule
        self.name = name
        self.last_weights: FloatArray | None = None
        # The part of the blend its experts still hold after their fades (B,), per member:
        # a shield guards that part only (maglev_env.control.shield, ``authority``).
        self.active_share: FloatArray | None = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        batch, single = as_batch(np.asarray(obs, dtype=np.float64), self.schedule.layout)
        wind = self.schedule.update(batch)
        # A faded expert hands its share to the passive suspension (zero action), not to the
        # other experts: beyond its envelope no expert of the blend is trusted more for it.
        shares = self.schedule.weights(wind, self.schedule.speed_kmh)
        gains = self.schedule.gains(wind)
        weights = shares * gains
        self.last_weights = weights
        # 1 - sum_k w_k (1 - f_k): exactly 1 where no expert is faded.
        self.active_share = 1.0 - (shares * (1.0 - gains)).sum(axis=1)
        actions = [np.asarray(e.act(obs), dtype=np.float64) for e in self.experts]
        stacked = np.stack([a.reshape(batch.shape[0], -1) for a in actions], axis=1)
        out = np.einsum("bk,bka->ba", weights, stacked)
        out = np.clip(out, -1.0, 1.0).astype(np.float32)
        return out[0] if single else out

    def reset(self, mask: np.ndarray | None = None) -> None:
        for expert in self.experts:
            expert.reset(mask)
        self.schedule.reset(mask)
