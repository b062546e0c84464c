"""The study grid and its runs: :class:`ReproductionGrid`, the bridge under wind alone and
:func:`run_studies`, which fills a :class:`StudyData`, and the aggregates over seeds that the
figures and the findings of :mod:`maglev_env.studies.reproduce` read from it.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ..physics.aero import aerodynamic_damping_ratios, bridge_modal_wind_forces
from ..physics.bridge import ModalBridge, paper_bridge
from ..physics.metrics import one_sided_psd
from ..physics.newmark import NewmarkCoefficients, NewmarkIntegrator
from ..physics.simulate import MAX_SPEED_KMH, Crossing, CrossingResult, Scenario, SimulationConfig
from ..physics.vehicle import HEAVE
from ..physics.wind import node_positions, simulate_wind_field

FULL_SPEEDS_KMH = (40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0)
"""Vehicle speeds of the full grid (km/h): the paper's range, roughly 40-150 km/h."""

# Band limits of the PSD findings (Hz): the paper's "lower than 1 Hz" and "near 5 Hz". A hump is
# a local maximum in HUMP_BAND_HZ at least HUMP_PROMINENCE times the lowest PSD between
# HUMP_VALLEY_FROM_HZ and it (the PSD otherwise falls with frequency above the cabin modes).
LOW_BAND_HZ = 1.0
HUMP_BAND_HZ = (3.0, 8.0)
HUMP_VALLEY_FROM_HZ = 2.0
HUMP_PROMINENCE = 2.0


# ------------------------------------------------------------------------------------------------
# Grid
# ------------------------------------------------------------------------------------------------


def _sorted_unique(name: str, values: Iterable[float]) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if not out:
        raise ValueError(f"{name} must hold at least one value")
    if any(not math.isfinite(v) for v in out) or list(out) != sorted(set(out)):
        raise ValueError(f"{name} must be finite, strictly increasing values, got {out}")
    return out


@dataclass(frozen=True)
class ReproductionGrid:
    """What :func:`reproduce` runs.

    Every crossing study uses the product ``speeds_kmh`` x ``wind_speeds`` x seeds 0..seeds-1 on
    the rigid ground and on the bridge (wind 0 is the no-wind case); the figures pick from it.

    Attributes:
        speeds_kmh: vehicle speeds (km/h), increasing, in (0, 200].
        wind_speeds: mean wind speeds of the crossings (m/s), increasing, starting at 0; the
            largest is the "strong wind" of Fig. 12.
        seeds: number of roughness / wind samples (seeds 0 .. seeds - 1), >= 1.
        history_speeds_kmh: speeds whose histories Fig. 7 draws and whose curves Fig. 13(b, c)
            draw; a subset of speeds_kmh.
        focus_speed_kmh: speed of Figs. 12 and 14 (paper: 100 km/h); one of speeds_kmh.
        wind_alone_speeds: mean wind speeds of the bridge under wind alone (Fig. 10), increasing,
            >= 0.
        wind_alone_history_speeds: those drawn in Fig. 9; a subset of wind_alone_speeds.
        wind_alone_duration_s: length of each wind-alone record (s), > 0.
        config: the crossing parameters (time step, route, components).
        name: a label for the report ("full", "quick", ...).
    """

    speeds_kmh: tuple[float, ...] = FULL_SPEEDS_KMH
    wind_speeds: tuple[float, ...] = (0.0, 10.0, 20.0, 30.0)
    seeds: int = 10
    history_speeds_kmh: tuple[float, ...] = (60.0, 100.0, 140.0)
    focus_speed_kmh: float = 100.0
    wind_alone_speeds: tuple[float, ...] = (0.0, 5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
    wind_alone_history_speeds: tuple[float, ...] = (10.0, 20.0, 30.0)
    wind_alone_duration_s: float = 600.0
    config: SimulationConfig = field(default_factory=SimulationConfig)
    name: str = "full"

    def __post_init__(self) -> None:
        speeds = _sorted_unique("speeds_kmh", self.speeds_kmh)
        if speeds[0] <= 0.0 or speeds[-1] > MAX_SPEED_KMH:
            raise ValueError(f"speeds_kmh must lie in (0, {MAX_SPEED_KMH:g}] km/h, got {speeds}")
        max_wind = self.config.wind.max_mean_speed_m_s
        winds = _sorted_unique("wind_speeds", self.wind_speeds)
        if winds[0] != 0.0 or winds[-1] > max_wind:
            raise ValueError(
                f"wind_speeds must start at 0 and stay <= {max_wind:g} m/s, got {winds}"
            )
        alone = _sorted_unique("wind_alone_speeds", self.wind_alone_speeds)
        if alone[0] < 0.0 or alone[-1] > max_wind:
            raise ValueError(f"wind_alone_speeds must lie in [0, {max_wind:g}] m/s, got {alone}")
        history = _sorted_unique("history_speeds_kmh", self.history_speeds_kmh)
        if not set(history) <= set(speeds):
            raise ValueError(f"history_speeds_kmh {history} must be among speeds_kmh {speeds}")
        alone_history = _sorted_unique("wind_alone_history_speeds", self.wind_alone_history_speeds)
        if not set(alone_history) <= set(alone):
            raise ValueError(
                f"wind_alone_history_speeds {alone_history} must be among wind_alone_speeds"
            )
        if float(self.focus_speed_kmh) not in speeds:
            raise ValueError(f"focus_speed_kmh {self.focus_speed_kmh} must be among speeds_kmh")
        if isinstance(self.seeds, bool) or not isinstance(self.seeds, int) or self.seeds < 1:
            raise ValueError(f"seeds must be an integer >= 1, got {self.seeds!r}")
        duration = self.wind_alone_duration_s
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"wind_alone_duration_s must be > 0 s, got {duration!r}")
        for name, value in (
            ("speeds_kmh", speeds),
            ("wind_speeds", winds),
            ("wind_alone_speeds", alone),
            ("history_speeds_kmh", history),
            ("wind_alone_history_speeds", alone_history),
            ("focus_speed_kmh", float(self.focus_speed_kmh)),
        ):
            object.__setattr__(self, name, value)

    @classmethod
    def full(cls, seeds: int = 10) -> ReproductionGrid:
        """The paper's grid: 40-150 km/h every 10 km/h, winds 0/10/20/30 m/s, 600 s wind alone."""
        return cls(seeds=seeds)

    @classmethod
    def quick(cls, seeds: int = 1) -> ReproductionGrid:
        """A reduced grid (5 speeds, 1 seed, 300 s wind-alone records) for a first look."""
        return cls(
            speeds_kmh=(60.0, 80.0, 100.0, 120.0, 140.0),
            seeds=seeds,
            wind_alone_speeds=(0.0, 10.0, 20.0, 30.0),
            wind_alone_duration_s=300.0,
            name="quick",
        )

    @property
    def strong_wind(self) -> float:
        """The largest crossing wind speed (m/s), Fig. 12(b, d)."""
        return self.wind_speeds[-1]

    def n_crossings(self) -> int:
        return 2 * len(self.speeds_kmh) * len(self.wind_speeds) * self.seeds

    def n_wind_alone(self) -> int:
        return len(self.wind_alone_speeds) * self.seeds


# ------------------------------------------------------------------------------------------------
# Bridge under wind alone
# ------------------------------------------------------------------------------------------------


def integrate_modal(
    omega: FloatArray,
    zeta: FloatArray,
    force_t: FloatArray,
    force: FloatArray,
    dt_s: float,
    n_steps: int,
    q0: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Integrate uncoupled mass-normalised modes under tabulated modal forces.

    Solves q_i'' + 2 zeta_i w_i q_i' + w_i^2 q_i = F_i(t) (Kwon et al. 2008, Eq. 2 with unit modal
    mass) with :class:`~maglev_env.physics.newmark.NewmarkIntegrator` (average acceleration) on the
    diagonal system, from q(0) = q0 at rest. F is linear between the samples ``force_t``.

    Args:
        omega: circular frequencies w_i (rad/s), shape (n,), > 0.
        zeta: total damping ratios (-), shape (n,), >= 0.
        force_t: sample times of the forces (s), increasing, shape (m,).
        force: modal forces F_i at those times, shape (m, n).
        dt_s: time step (s), > 0.
        n_steps: number of steps, >= 1.
        q0: initial modal displacements (default zero).

    Returns:
        (t, q): times (n_steps + 1,) and modal displacements (n_steps + 1, n).
    """
    w = np.asarray(omega, dtype=float).reshape(-1)
    z = np.asarray(zeta, dtype=float).reshape(-1)
    f_t = np.asarray(force_t, dtype=float).reshape(-1)
    f = np.asarray(force, dtype=float).reshape(f_t.size, w.size)
    if z.size != w.size or np.any(w <= 0.0) or np.any(z < 0.0):
        raise ValueError("omega must be > 0 and zeta >= 0, of the same length")
    if not (isinstance(n_steps, int) and n_steps >= 1):
        raise ValueError(f"n_steps must be an integer >= 1, got {n_steps!r}")
    n = w.size
    integrator = NewmarkIntegrator(
        np.eye(n), np.diag(2.0 * z * w), np.diag(w**2), NewmarkCoefficients(dt_s)
    )
    t = dt_s * np.arange(n_steps + 1, dtype=np.float64)
    table = np.stack([np.interp(t, f_t, f[:, i]) for i in range(n)], axis=1)
    q = np.empty((n_steps + 1, n))
    u = np.zeros(n) if q0 is None else np.asarray(q0, dtype=float).reshape(n).copy()
    v = np.zeros(n)
    a = integrator.initial_acceleration(u, v, table[0])
    q[0] = u
    for k in range(1, n_steps + 1):
        u, v, a = integrator.step(u, v, a, table[k], t[k])
        q[k] = u
    return t, q


@dataclass(frozen=True)
class WindAloneResponse:
    """Bridge response to wind alone (no vehicle).

    Attributes:
        wind_speed: mean wind speed at deck height (m/s).
        seed: seed of the wind field.
        t: times (s).
        midspan, quarter: dynamic vertical displacement of the girder centre line at the main-span
            midspan and first quarter point (m, up), static mean-wind deflection removed.
        q: modal displacements (n_t, n_modes), static deflection included.
        static_q: static mean-wind modal deflection (n_modes,).
        added_damping: aerodynamic damping ratio of each mode (Eq. 5).
    """

    wind_speed: float
    seed: int
    t: FloatArray
    midspan: FloatArray
    quarter: FloatArray
    q: FloatArray
    static_q: FloatArray
    added_damping: FloatArray


def wind_alone_response(
    wind_speed: float,
    duration_s: float,
    seed: int = 0,
    config: SimulationConfig | None = None,
    bridge: ModalBridge | None = None,
    dt_s: float | None = None,
) -> WindAloneResponse:
    """The bridge under wind alone: modal equations (Eq. 2) under Eq. 6-7 forces, Eq. 5 damping.

    The wind field is simulated (Eq. 12) on the nodes a crossing of ``config``'s route uses, from
    the second child stream of ``seed`` (the stream a crossing draws its wind from).

    Args:
        wind_speed: mean wind speed at deck height (m/s), in [0, config.wind.max_mean_speed_m_s].
        duration_s: record length (s), > 0.
        seed: wind seed, integer >= 0.
        config: route, deck, wind and bridge parameters (default :class:`SimulationConfig`).
        bridge: modal data (default: the paper's bridge from ``config.bridge``).
        dt_s: time step (default: the wind field's sample interval, capped so that the highest
            mode gets ``config.min_steps_per_period`` steps per period).
    """
    cfg = config or SimulationConfig()
    br = bridge or paper_bridge(cfg.bridge)
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise ValueError(f"duration_s must be > 0 s, got {duration_s!r}")
    if not (isinstance(seed, int) and seed >= 0):
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    limit = 1.0 / (cfg.min_steps_per_period * float(np.max(br.frequencies_hz)))
    dt = min(cfg.wind.time_step_s, limit) if dt_s is None else float(dt_s)
    if not (math.isfinite(dt) and 0.0 < dt <= limit):
        raise ValueError(f"dt_s must be in (0, {limit:.4g}] s for the bridge modes, got {dt_s!r}")
    # Same nodes as a crossing (engine.CrossingEngine): one spacing beyond each end of the route.
    spacing = cfg.wind.node_spacing_m
    nodes = node_positions(-cfg.approach_m - spacing, br.length_m + cfg.exit_m + spacing, spacing)
    _, wind_rng = np.random.default_rng(seed).spawn(2)
    wind = simulate_wind_field(cfg.wind, wind_speed, nodes, duration_s, wind_rng)
    rho = cfg.wind.air_density_kg_m3
    forces = bridge_modal_wind_forces(br, cfg.deck, wind_speed, nodes, wind.u, wind.w, rho)
    zeros = np.zeros((1, nodes.size))
    static_force = bridge_modal_wind_forces(br, cfg.deck, wind_speed, nodes, zeros, zeros, rho)[0]
    static_q = static_force / br.omega**2  # static modal deflection F_i / w_i^2 (Eq. 2)
    added = aerodynamic_damping_ratios(br, cfg.deck, wind_speed, rho)
    n_steps = max(1, math.floor(duration_s / dt + 1e-9))
    t, q = integrate_modal(
        br.omega, br.damping_ratios + added, wind.t, forces, dt, n_steps, static_q
    )
    shapes = br.shapes_at(np.array([br.midspan_m, br.quarter_point_m]))[:, 0, :]
    disp = (q - static_q) @ shapes.T
    return WindAloneResponse(
        wind_speed=float(wind_speed),
        seed=seed,
        t=t,
        midspan=disp[:, 0],
        quarter=disp[:, 1],
        q=q,
        static_q=static_q,
        added_damping=added,
    )


# ------------------------------------------------------------------------------------------------
# Running the studies
# ------------------------------------------------------------------------------------------------


class _Progress:
    """tqdm when available, otherwise a counter on stderr; silent when disabled."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done, self.enabled = total, 0, enabled
        self._bar: Any = None
        if enabled:
            try:  # tqdm: optional, a bar where it is installed
                from tqdm import tqdm
            except ImportError:
                self._bar = None
            else:
                self._bar = tqdm(total=total, desc="reproduce", unit="run", file=sys.stderr)

    def update(self, label: str) -> None:
        self.done += 1
        if not self.enabled:
            return
        if self._bar is not None:
            self._bar.set_postfix_str(label, refresh=False)
            self._bar.update(1)
        else:
            print(f"\rreproduce: {self.done}/{self.total} {label:<40s}", end="", file=sys.stderr)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self.enabled:
            print(file=sys.stderr)


@dataclass
class StudyData:
    """Everything the figures and the report need (SI units).

    Attributes:
        grid: the grid that was run.
        runs: one dict per crossing: surface ("ground" / "bridge"), wind, speed, seed and the
            metrics (see :func:`_crossing_metrics`).
        histories: seed-0 time histories keyed by (surface, wind, speed) for the figures.
        psd: per (surface, wind) at the focus speed, (f, stacked PSDs over seeds).
        wind_alone: one dict per wind-alone record (wind, seed, maxima and standard deviations).
        wind_alone_histories: seed-0 wind-alone responses keyed by wind speed.
        static_line: (x, midspan, quarter) static deflection under the vehicle weight against the
            vehicle position (m).
        added_damping: aerodynamic damping ratios per wind-alone speed (mode order of the bridge).
        wall_time_s: wall time of the runs (s).
    """

    grid: ReproductionGrid
    runs: list[dict[str, float | str | int]] = field(default_factory=list)
    histories: dict[tuple[str, float, float], dict[str, FloatArray]] = field(default_factory=dict)
    psd: dict[tuple[str, float], tuple[FloatArray, FloatArray]] = field(default_factory=dict)
    wind_alone: list[dict[str, float]] = field(default_factory=list)
    wind_alone_histories: dict[float, WindAloneResponse] = field(default_factory=dict)
    static_line: tuple[FloatArray, FloatArray, FloatArray] | None = None
    added_damping: dict[float, FloatArray] = field(default_factory=dict)
    wall_time_s: float = 0.0


def _static_line(crossing: Crossing, x: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Static deflection at midspan and quarter point with the vehicle weight at positions x.

    q_i = F_i / w_i^2 (Eq. 2) with F = -Phi_v^T W, the weight carried by the magnets as a moving
    load (README, Eq. B.1), as in the DMF's denominator.
    """
    bridge = crossing.bridge
    assert bridge is not None
    shapes = bridge.shapes_at(np.array([bridge.midspan_m, bridge.quarter_point_m]))[:, 0, :]
    phi = crossing.system.contact_shapes(x)
    load = crossing.system.static_load[0]
    q = -np.einsum("kpi,p->ki", phi, load) / bridge.omega**2
    static = q @ shapes.T
    return static[:, 0], static[:, 1]


def _number(value: object) -> float:
    """A summary entry as a float (nan for None: e.g. DMF in the ground cases)."""
    return float(value) if isinstance(value, int | float) else math.nan


def _crossing_metrics(result: CrossingResult) -> dict[str, float]:
    az = result.a_vehicle[:, HEAVE]
    on = result.on_bridge.astype(bool)
    section = az[on] if on.any() else az
    summary = result.summary()
    return {
        "rms": float(np.sqrt(np.mean(section**2))),
        "peak": float(np.max(np.abs(section))),
        "rms_record": _number(summary["cabin_vertical_acc_rms"]),
        "awk": _number(summary["cabin_vertical_awk"]),
        "gap_min": _number(summary["gap_min"]),
        "dmf_midspan": _number(summary["dmf_midspan"]),
        "dmf_quarter": _number(summary["dmf_quarter"]),
        "disp_midspan_max": _number(summary["bridge_midspan_disp_max"]),
        "disp_quarter_max": _number(summary["bridge_quarter_disp_max"]),
    }


def run_studies(grid: ReproductionGrid, progress: bool = True) -> StudyData:
    """Run every crossing and wind-alone record of ``grid``; no files are written."""
    data = StudyData(grid=grid)
    bar = _Progress(grid.n_crossings() + grid.n_wind_alone(), progress)
    start = time.perf_counter()
    cfg = grid.config
    psd_rows: dict[tuple[str, float], list[tuple[FloatArray, FloatArray]]] = {}
    try:
        for seed in range(grid.seeds):
            for surface in ("ground", "bridge"):
                for wind in grid.wind_speeds:
                    case = surface + ("-wind" if wind > 0.0 else "")
                    for speed in grid.speeds_kmh:
                        scenario = Scenario(case=case, speed_kmh=speed, wind_speed=wind, seed=seed)
                        crossing = Crossing(scenario, cfg)
                        result = crossing.run()
                        row: dict[str, float | str | int] = {
                            "surface": surface,
                            "wind": wind,
                            "speed": speed,
                            "seed": seed,
                        }
                        row.update(_crossing_metrics(result))
                        data.runs.append(row)
                        _keep(data, grid, crossing, result, surface, wind, speed, seed)
                        if speed == grid.focus_speed_kmh:
                            on = result.on_bridge.astype(bool)
                            az = result.a_vehicle[on, HEAVE]
                            psd_rows.setdefault((surface, wind), []).append(
                                one_sided_psd(az, 1.0 / cfg.dt_s)
                            )
                        bar.update(f"{case} {speed:g} km/h {wind:g} m/s seed {seed}")
            for wind in grid.wind_alone_speeds:
                response = wind_alone_response(wind, grid.wind_alone_duration_s, seed, cfg)
                data.wind_alone.append(
                    {
                        "wind": wind,
                        "seed": seed,
                        "max_midspan": float(np.max(np.abs(response.midspan))),
                        "max_quarter": float(np.max(np.abs(response.quarter))),
                        "std_midspan": float(np.std(response.midspan)),
                        "std_quarter": float(np.std(response.quarter)),
                    }
                )
                data.added_damping[wind] = response.added_damping
                if seed == 0 and wind in grid.wind_alone_history_speeds:
                    data.wind_alone_histories[wind] = response
                bar.update(f"wind alone {wind:g} m/s seed {seed}")
    finally:
        bar.close()
    for key, rows in psd_rows.items():
        data.psd[key] = (rows[0][0], np.stack([p for _, p in rows]))
    data.wall_time_s = time.perf_counter() - start
    return data


def _keep(
    data: StudyData,
    grid: ReproductionGrid,
    crossing: Crossing,
    result: CrossingResult,
    surface: str,
    wind: float,
    speed: float,
    seed: int,
) -> None:
    """Store the seed-0 histories that Figs. 7 and 12 draw."""
    if seed != 0:
        return
    fig7 = surface == "bridge" and wind == 0.0 and speed in grid.history_speeds_kmh
    fig12 = speed == grid.focus_speed_kmh and wind in (0.0, grid.strong_wind)
    if not (fig7 or fig12):
        return
    data.histories[(surface, wind, speed)] = {
        "t": result.t,
        "x": result.x_vehicle,
        "az": result.a_vehicle[:, HEAVE],
        "midspan": result.bridge_midspan_disp,
        "quarter": result.bridge_quarter_disp,
        "on": result.on_bridge.astype(bool),
    }
    if fig7 and data.static_line is None:
        length = crossing.bridge_length
        x = np.linspace(-grid.config.approach_m, length + grid.config.exit_m, 1501)
        mid, quarter = _static_line(crossing, x)
        data.static_line = (x, mid, quarter)


# ------------------------------------------------------------------------------------------------
# Aggregates
# ------------------------------------------------------------------------------------------------


def _values(data: StudyData, surface: str, wind: float, speed: float, key: str) -> FloatArray:
    return np.array(
        [
            float(r[key])
            for r in data.runs
            if r["surface"] == surface and r["wind"] == wind and r["speed"] == speed
        ]
    )


def _curve(data: StudyData, surface: str, wind: float, key: str) -> tuple[FloatArray, ...]:
    """Mean, min and max over seeds of ``key`` against speed."""
    rows = [_values(data, surface, wind, v, key) for v in data.grid.speeds_kmh]
    return (
        np.array([r.mean() for r in rows]),
        np.array([r.min() for r in rows]),
        np.array([r.max() for r in rows]),
    )


def _alone(data: StudyData, key: str) -> tuple[FloatArray, ...]:
    rows = [
        np.array([r[key] for r in data.wind_alone if r["wind"] == u])
        for u in data.grid.wind_alone_speeds
    ]
    return (
        np.array([r.mean() for r in rows]),
        np.array([r.min() for r in rows]),
        np.array([r.max() for r in rows]),
    )


def _ratio_over_seeds(
    data: StudyData, num: tuple[str, float, float], den: tuple[str, float, float], key: str
) -> FloatArray:
    """Per-seed ratio of ``key`` between two (surface, wind, speed) cases (same seeds)."""
    return _values(data, *num, key) / _values(data, *den, key)


def _power_exponent(x: FloatArray, y: FloatArray) -> float:
    """Exponent p of a least-squares fit y = c x^p in log-log (nan with < 2 usable points)."""
    ok = (x > 0) & (y > 0)
    if np.count_nonzero(ok) < 2:
        return math.nan
    return float(np.polyfit(np.log(x[ok]), np.log(y[ok]), 1)[0])


def _parabola_r2(x: FloatArray, y: FloatArray) -> float:
    """R^2 of the one-parameter fit y = a x^2 (least squares through the origin)."""
    if x.size < 2:
        return math.nan
    a = float(np.sum(y * x**2) / np.sum(x**4)) if np.any(x > 0) else 0.0
    total = float(np.sum((y - y.mean()) ** 2))
    return math.nan if total == 0.0 else 1.0 - float(np.sum((y - a * x**2) ** 2)) / total


def _band_energy(f: FloatArray, pxx: FloatArray, lo: float, hi: float) -> float:
    """Mean square in lo <= f < hi (Parseval sum of a Welch PSD times its bin width)."""
    df = float(f[1] - f[0])
    band = (f >= lo) & (f < hi)
    return float(np.sum(pxx[..., band], axis=-1).mean() * df) if band.any() else 0.0


def _hump(f: FloatArray, pxx_mean: FloatArray) -> tuple[float, float]:
    """Frequency (Hz) and prominence (-) of the largest PSD value in HUMP_BAND_HZ.

    The PSD is smoothed over 3 bins; the prominence is its value there over the lowest value
    between HUMP_VALLEY_FROM_HZ and it (0 when the maximum sits on the band edge, no hump).
    """
    lo, hi = HUMP_BAND_HZ
    smooth = np.convolve(pxx_mean, np.ones(3) / 3.0, mode="same")
    idx = np.flatnonzero((f >= lo) & (f <= hi))
    if idx.size < 3:
        return math.nan, math.nan
    k = int(idx[np.argmax(smooth[idx])])
    if k in (idx[0], idx[-1]):
        return float(f[k]), 0.0
    valley = smooth[(f >= HUMP_VALLEY_FROM_HZ) & (f <= f[k])].min()
    return float(f[k]), float(smooth[k] / valley) if valley > 0 else math.inf


def _fmt(x: float, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def _fmt_spread(values: FloatArray, scale: float = 1.0, digits: int = 3) -> str:
    """'mean' or 'mean [min, max]' over seeds."""
    v = np.asarray(values, dtype=float) * scale
    if v.size == 0 or not np.all(np.isfinite(v)):
        return "n/a"
    if v.size == 1:
        return _fmt(float(v[0]), digits)
    return f"{_fmt(float(v.mean()), digits)} [{_fmt(float(v.min()), digits)}, " + (
        f"{_fmt(float(v.max()), digits)}]"
    )
