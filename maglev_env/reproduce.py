"""Regenerate the studies of Kwon et al. (2008), section 4 (Figs. 7-14), with this simulator.

:func:`reproduce` runs the grid of a :class:`ReproductionGrid` (vehicle speeds x mean wind speeds
x seeds, on the rigid ground and on the bridge, plus the bridge under wind alone), draws the
figures as PNG files and writes ``report.md``, which sets each finding of the paper next to the
numbers obtained here with a verdict. ``python -m maglev_env reproduce`` is the command line.

The bridge under wind alone (Figs. 9-10) has no vehicle, so it is not a crossing:
:func:`wind_alone_response` integrates the diagonal modal equations (Eq. 2)

    q_i'' + 2 (zeta_i + zeta_aero_i) w_i q_i' + w_i^2 q_i = F_i(t)

under the static plus buffeting modal forces F_i (Eq. 6-7) of one simulated wind field (Eq. 12)
on the nodes a crossing uses, with the aerodynamic damping zeta_aero_i of Eq. 5, by Newmark's
average-acceleration rule (:class:`~maglev_env.newmark.NewmarkIntegrator`), starting at rest in
the static mean-wind deflection q_i = F_i,static / w_i^2. The dynamic displacement is the
displacement minus that static deflection, as in a crossing's summary.

Definitions used throughout (paper, section 4.2-4.4, unless stated):

- DMF = max |dynamic displacement| / max |static displacement under the vehicle weight| at the same
  point (:meth:`~maglev_env.simulate.CrossingResult.summary`); with wind the static mean-wind
  deflection is removed from the dynamic displacement first.
- Peak and RMS cabin vertical acceleration are taken at the cabin centre while the vehicle centre
  is over the deck, 0 <= x <= L, in every case (on the ground too), so that the 2 x 100 m of rigid
  approach and exit, the same in all cases, do not dilute the difference between ground and bridge.
- PSDs are one-sided Welch estimates (:func:`~maglev_env.metrics.one_sided_psd`) of the same
  section.

matplotlib is optional (extra ``plots``); it is imported only when figures are drawn.
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from . import __version__
from .aero import aerodynamic_damping_ratios, bridge_modal_wind_forces
from .arrays import FloatArray
from .bridge import ModalBridge, paper_bridge
from .metrics import PsdLimitResult, one_sided_psd, psd_limit_check
from .newmark import NewmarkCoefficients, NewmarkIntegrator
from .simulate import MAX_SPEED_KMH, Crossing, CrossingResult, Scenario, SimulationConfig
from .vehicle import HEAVE, utm01_modes
from .wind import node_positions, simulate_wind_field

__all__ = [
    "FULL_SPEEDS_KMH",
    "ReproductionGrid",
    "StudyData",
    "WindAloneResponse",
    "check_output_dir",
    "integrate_modal",
    "load_limit_curve",
    "reproduce",
    "run_studies",
    "wind_alone_response",
    "write_outputs",
]

FULL_SPEEDS_KMH = (40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0, 130.0, 140.0, 150.0)
"""Vehicle speeds of the full grid (km/h): the paper's range, roughly 40-150 km/h."""

PLOTS_HINT = "pip install 'maglev_env[plots]'"

# Band limits of the PSD findings (Hz): the paper's "lower than 1 Hz" and "near 5 Hz". A hump is
# a local maximum in HUMP_BAND_HZ at least HUMP_PROMINENCE times the lowest PSD between
# HUMP_VALLEY_FROM_HZ and it (the PSD otherwise falls with frequency above the cabin modes).
LOW_BAND_HZ = 1.0
HUMP_BAND_HZ = (3.0, 8.0)
HUMP_VALLEY_FROM_HZ = 2.0
HUMP_PROMINENCE = 2.0
PSD_PLOT_HZ = (0.1, 30.0)
FIG9_WINDOW_S = 120.0
# DMF level taken as the onset of the hump (10 % above the paper's plateau of about 1.1).
DMF_ONSET = 1.2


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
    mass) with :class:`~maglev_env.newmark.NewmarkIntegrator` (average acceleration) on the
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
            try:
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


# ------------------------------------------------------------------------------------------------
# Limit curve and output folder
# ------------------------------------------------------------------------------------------------


def load_limit_curve(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Read a PSD limit curve: CSV with two columns frequency_hz, psd ((m/s^2)^2/Hz).

    Blank lines and lines starting with ``#`` are skipped; a first row that is not numeric is
    taken as a header. Raises ValueError with a one-line message on a bad file.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"limit curve {str(p)!r} does not exist")
    rows: list[tuple[float, float]] = []
    lines = [(n, s.strip()) for n, s in enumerate(p.read_text().splitlines(), start=1)]
    lines = [(n, s) for n, s in lines if s and not s.startswith("#")]
    for i, (number, line) in enumerate(lines):
        cells = [c.strip() for c in line.split(",")]
        try:
            if len(cells) != 2:
                raise ValueError
            rows.append((float(cells[0]), float(cells[1])))
        except ValueError:
            if i == 0:
                continue  # header row
            raise ValueError(
                f"limit curve {str(p)!r}, line {number}: expected two numbers frequency_hz,psd"
            ) from None
    f = np.array([r[0] for r in rows])
    s = np.array([r[1] for r in rows])
    if f.size < 2:
        raise ValueError(f"limit curve {str(p)!r}: needs at least two rows frequency_hz,psd")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(s))):
        raise ValueError(f"limit curve {str(p)!r}: values must be finite")
    if f[0] <= 0.0 or np.any(np.diff(f) <= 0.0):
        raise ValueError(f"limit curve {str(p)!r}: frequencies must be > 0 and increasing")
    if np.any(s <= 0.0):
        raise ValueError(f"limit curve {str(p)!r}: PSD values must be > 0")
    return f, s


def check_output_dir(path: str | Path, overwrite: bool) -> Path:
    """The output folder, refused if it is a file or a non-empty folder (unless ``overwrite``)."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"{out} is not empty; pass --overwrite to write into it")
    return out


# ------------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------------


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"reproduce draws figures with matplotlib: {PLOTS_HINT}") from exc


def _figure(nrows: int, ncols: int, size: tuple[float, float], **kwargs: Any) -> tuple[Any, Any]:
    """A figure on the Agg canvas, without pyplot's global state."""
    _require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    return fig, axes


def _save(fig: Any, out: Path, name: str) -> str:
    fig.savefig(out / name, dpi=110)
    return name


def _scenario_line(data: StudyData) -> str:
    g = data.grid
    seeds = "seed 0" if g.seeds == 1 else f"mean of seeds 0-{g.seeds - 1}, bars min-max"
    return f"UTM-01 (empty), paper bridge 128+404+128 m; {seeds}"


def _log_axis(ax: Any) -> None:
    """Log y axis labelled 1-2-5 in plain numbers (the default 10^k labels read poorly here)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _errorbar(ax: Any, x: FloatArray, curve: tuple[FloatArray, ...], **kwargs: Any) -> None:
    mean, lo, hi = curve
    ax.errorbar(x, mean, yerr=[mean - lo, hi - mean], capsize=3, marker="o", ms=4, **kwargs)


def _fig7(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 1, (8.0, 6.5), sharex=True)
    for ax, key, label in ((axes[0, 0], "midspan", "midspan"), (axes[1, 0], "quarter", "quarter")):
        for speed in g.history_speeds_kmh:
            h = data.histories[("bridge", 0.0, speed)]
            ax.plot(h["x"], 1e3 * h[key], lw=1.0, label=f"{speed:g} km/h")
        if data.static_line is not None:
            x, mid, quarter = data.static_line
            ax.plot(x, 1e3 * (mid if key == "midspan" else quarter), "k--", lw=1.0, label="static")
        ax.set_ylabel(f"{label} vertical displacement (mm, up)")
        ax.set_title(f"({'a' if key == 'midspan' else 'b'}) main-span {label} point")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
    length = g.config.bridge.length_m
    axes[1, 0].set_xlabel(f"vehicle-centre position x (m); deck from 0 to {length:g} m")
    fig.suptitle(
        "Fig. 7 - bridge displacement under the vehicle, no wind (case bridge), seed 0\n"
        + _scenario_line(data).split(";")[0],
        fontsize=10,
    )
    return _save(fig, out, "fig07_bridge_displacement_histories.png")


def _fig8(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(1, 1, (7.0, 4.5))
    ax = axes[0, 0]
    v = np.asarray(g.speeds_kmh)
    _errorbar(ax, v, _curve(data, "bridge", 0.0, "dmf_midspan"), label="midspan (1/2 point)")
    _errorbar(ax, v, _curve(data, "bridge", 0.0, "dmf_quarter"), label="quarter point (1/4)")
    ax.axhline(1.1, color="grey", ls=":", lw=1.0, label="paper: about 1.1 below 100 km/h")
    ax.set_xlabel("vehicle speed (km/h)")
    ax.set_ylabel("DMF = max dynamic / max static displacement (-)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        "Fig. 8 - DMF of the main span, no wind (case bridge)\n" + _scenario_line(data), fontsize=10
    )
    return _save(fig, out, "fig08_dmf_vs_speed.png")


def _fig9(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 1, (8.0, 6.5), sharex=True)
    # A whole 600 s record is too dense to read; the maxima (Fig. 10) use the whole record.
    shown = min(FIG9_WINDOW_S, g.wind_alone_duration_s)
    for ax, key, tag in ((axes[0, 0], "midspan", "a"), (axes[1, 0], "quarter", "b")):
        for wind in sorted(g.wind_alone_history_speeds, reverse=True):
            r = data.wind_alone_histories[wind]
            keep = r.t <= shown
            ax.plot(r.t[keep], 1e3 * getattr(r, key)[keep], lw=0.8, label=f"U = {wind:g} m/s")
        ax.set_ylabel(f"{key} dynamic vertical disp. (mm)")
        ax.set_title(f"({tag}) main-span {key} point")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=3)
    axes[1, 0].set_xlabel("time (s)")
    fig.suptitle(
        "Fig. 9 - bridge under wind alone (no vehicle), static mean-wind deflection removed, "
        f"seed 0\nbuffeting (Eq. 6-7) + aerodynamic damping (Eq. 5), paper bridge; first "
        f"{shown:g} s of {g.wind_alone_duration_s:g} s records",
        fontsize=10,
    )
    return _save(fig, out, "fig09_wind_alone_histories.png")


def _fig10(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(1, 1, (7.0, 4.5))
    ax = axes[0, 0]
    u = np.asarray(g.wind_alone_speeds)
    fine = np.linspace(0.0, u.max(), 100)
    for key, label in (("max_midspan", "midspan"), ("max_quarter", "quarter point")):
        curve = _alone(data, key)
        scaled = tuple(1e3 * c for c in curve)
        _errorbar(ax, u, scaled, label=label)
        p = _power_exponent(u, scaled[0])
        ok = u > 0
        if math.isfinite(p):
            c = float(np.exp(np.mean(np.log(scaled[0][ok]) - p * np.log(u[ok]))))
            ax.plot(fine, c * fine**p, ls="--", lw=1.0, label=f"{label}: fit c U^{p:.2f}")
    ax.set_xlabel("mean wind speed U at deck height (m/s)")
    ax.set_ylabel("max |dynamic vertical displacement| (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        f"Fig. 10 - maximum bridge displacement, wind alone, {g.wind_alone_duration_s:g} s "
        f"records\n{_scenario_line(data)}",
        fontsize=10,
    )
    return _save(fig, out, "fig10_wind_alone_max.png")


def _fig11(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(1, 2, (11.0, 4.5), sharey=True)
    v = np.asarray(g.speeds_kmh)
    for ax, key, tag in (
        (axes[0, 0], "dmf_midspan", "(a) midspan"),
        (axes[0, 1], "dmf_quarter", "(b) quarter point"),
    ):
        # Shift each wind's markers a little so that the min-max bars do not hide each other.
        step = 0.1 * float(np.min(np.diff(v))) if v.size > 1 else 0.0
        for i, wind in enumerate(g.wind_speeds):
            shift = step * (i - 0.5 * (len(g.wind_speeds) - 1))
            _errorbar(ax, v + shift, _curve(data, "bridge", wind, key), label=f"U = {wind:g} m/s")
        ax.set_xlabel("vehicle speed (km/h)")
        ax.set_title(tag)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0, 0].set_ylabel("DMF = max dynamic / max static (vehicle) displacement (-)")
    fig.suptitle(
        "Fig. 11 - DMF with vehicle and wind (cases bridge / bridge-wind)\n" + _scenario_line(data),
        fontsize=10,
    )
    return _save(fig, out, "fig11_dmf_vs_speed_wind.png")


def _fig12(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 2, (11.0, 6.5), sharex=True)
    panels = (
        ("ground", 0.0),
        ("ground", g.strong_wind),
        ("bridge", 0.0),
        ("bridge", g.strong_wind),
    )
    for k, (surface, wind) in enumerate(panels):
        ax = axes[k // 2, k % 2]
        h = data.histories[(surface, wind, g.focus_speed_kmh)]
        t, az, on = h["t"], h["az"], h["on"]
        ax.plot(t, az, lw=0.5)
        ax.axvspan(t[on][0], t[on][-1], color="orange", alpha=0.08, label="over the deck span")
        sec = az[on]
        ax.set_title(
            f"({'abcd'[k]}) {surface}, U = {wind:g} m/s: peak {np.max(np.abs(sec)):.3f}, "
            f"RMS {np.sqrt(np.mean(sec**2)):.3f} m/s^2",
            fontsize=9,
        )
        ax.set_ylabel("cabin vertical acc. (m/s^2)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    for row in axes:  # share the scale within ground and within bridge, as the comparison needs
        lim = max(abs(y) for ax in row for y in ax.get_ylim())
        for ax in row:
            ax.set_ylim(-lim, lim)
    fig.suptitle(
        f"Fig. 12 - cabin-centre vertical acceleration at {g.focus_speed_kmh:g} km/h, seed 0 "
        "(peak / RMS over the deck span)",
        fontsize=10,
    )
    return _save(fig, out, "fig12_cabin_acc_histories.png")


def _fig13(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 2, (11.0, 8.0))
    v = np.asarray(g.speeds_kmh)
    u = np.asarray(g.wind_speeds)
    ax = axes[0, 0]
    for surface in ("ground", "bridge"):
        _errorbar(ax, v, _curve(data, surface, 0.0, "rms"), label=surface)
    ax.set_xlabel("vehicle speed (km/h)")
    ax.set_title("(a) no wind: ground and bridge", fontsize=9)
    for ax, surface, tag in (
        (axes[0, 1], "ground", "(b) ground"),
        (axes[1, 0], "bridge", "(c) bridge"),
    ):
        for speed in g.history_speeds_kmh:
            rows = [_values(data, surface, w, speed, "rms") for w in g.wind_speeds]
            curve = tuple(np.array([f(r) for r in rows]) for f in (np.mean, np.min, np.max))
            _errorbar(ax, u, curve, label=f"{speed:g} km/h")
        ax.set_xlabel("mean wind speed U (m/s)")
        ax.set_title(f"{tag} in gusty wind", fontsize=9)
    ax = axes[1, 1]
    colors = [f"C{i}" for i in range(len(g.wind_speeds))]
    for wind, color in zip(g.wind_speeds, colors, strict=True):
        for surface, style in (("ground", "--"), ("bridge", "-")):
            mean = _curve(data, surface, wind, "rms")[0]
            ax.plot(
                v, mean, style, color=color, marker="o", ms=3, label=f"{surface}, U = {wind:g} m/s"
            )
    _log_axis(ax)
    ax.set_xlabel("vehicle speed (km/h)")
    ax.set_title("(d) all cases (means; dashed ground, solid bridge)", fontsize=9)
    for ax in axes.flat:
        ax.set_ylabel("RMS cabin vertical acc. (m/s^2)")
        ax.grid(alpha=0.3, which="both")
    for ax in (axes[0, 0], axes[0, 1], axes[1, 0]):
        ax.legend(fontsize=7, ncol=2)
    # Eight curves: the legend goes below the panel, where it hides none of them.
    axes[1, 1].legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.suptitle(
        "Fig. 13 - RMS cabin-centre vertical acceleration over the deck span\n"
        + _scenario_line(data),
        fontsize=10,
    )
    return _save(fig, out, "fig13_cabin_rms.png")


def _fig14(data: StudyData, out: Path, limit: tuple[FloatArray, FloatArray] | None) -> str:
    g = data.grid
    n = len(g.wind_speeds)
    fig, axes = _figure(2, n, (3.0 * n + 1.0, 6.5), sharex=True, sharey=True)
    k, top = 0, 0.0
    for row, surface in enumerate(("ground", "bridge")):
        for col, wind in enumerate(g.wind_speeds):
            ax = axes[row, col]
            f, pxx = data.psd[(surface, wind)]
            keep = (f > 0) & (f <= PSD_PLOT_HZ[1])
            mean = pxx.mean(axis=0)
            top = max(top, float(pxx[:, keep].max()))
            ax.loglog(f[keep], mean[keep], lw=1.0, label="PSD")
            if pxx.shape[0] > 1:
                ax.fill_between(
                    f[keep], pxx.min(axis=0)[keep], pxx.max(axis=0)[keep], alpha=0.3, lw=0
                )
            f_hump, prominence = _hump(f, mean)
            if prominence >= HUMP_PROMINENCE:
                j = int(np.argmin(np.abs(f - f_hump)))
                ax.plot(f[j], 3.0 * mean[j], "rv", ms=5, label=f"hump {f_hump:.2f} Hz")
            if limit is not None:
                ax.loglog(limit[0], limit[1], "k--", lw=1.0, label="limit curve")
            ax.axvline(LOW_BAND_HZ, color="grey", ls=":", lw=1.0)
            ax.set_xlim(*PSD_PLOT_HZ)
            ax.set_title(f"({'abcdefghijkl'[k]}) {surface}, U = {wind:g} m/s", fontsize=9)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7, loc="lower left")
            k += 1
    # Seven decades below the largest value: the roll-off above 20 Hz would squash the rest.
    axes[0, 0].set_ylim(top * 1e-7, top * 5.0)
    for ax in axes[1]:
        ax.set_xlabel("frequency (Hz)")
    for ax in axes[:, 0]:
        ax.set_ylabel("PSD of cabin vertical acc.\n((m/s^2)^2/Hz)")
    fig.suptitle(
        f"Fig. 14 - PSD of the cabin-centre vertical acceleration at {g.focus_speed_kmh:g} km/h, "
        "Welch, over the deck span (dotted: 1 Hz)\n"
        + _scenario_line(data).replace("bars min-max", "band min-max"),
        fontsize=10,
    )
    return _save(fig, out, "fig14_cabin_psd.png")


# ------------------------------------------------------------------------------------------------
# Findings
# ------------------------------------------------------------------------------------------------


@dataclass
class Finding:
    """One finding of the paper (physics reference, section 5) and what this run gives."""

    title: str
    paper: str
    ours: list[str]
    verdict: str
    explanation: str = ""


def _grade(value: float, agree: tuple[float, float], partly: tuple[float, float]) -> str:
    if not math.isfinite(value):
        return "not assessed (grid too small)"
    if agree[0] <= value <= agree[1]:
        return "agrees"
    if partly[0] <= value <= partly[1]:
        return "partly"
    return "does not agree"


def _speed_list(speeds: Iterable[float], values: Iterable[str]) -> str:
    return ", ".join(f"{v:g} km/h: {s}" for v, s in zip(speeds, values, strict=True))


def _slope(x: FloatArray, y: FloatArray) -> float:
    return float(np.polyfit(x, y, 1)[0]) if x.size >= 2 else math.nan


def _findings(
    data: StudyData, limit: tuple[FloatArray, FloatArray] | None
) -> tuple[list[Finding], dict[tuple[str, float], PsdLimitResult]]:
    """The paper's findings in its order (sections 1-5), and the PSD limit checks."""
    out = _bridge_calm_findings(data) + _wind_findings(data)
    ground, rms_ground = _ground_findings(data)
    out += ground + _bridge_findings(data, rms_ground)
    psd, checks = _psd_findings(data, limit)
    return out + psd, checks


def _bridge_calm_findings(data: StudyData) -> list[Finding]:
    """1. Bridge, no wind: the midspan response and the DMF against speed (Figs. 7-8)."""
    return [_midspan_growth_finding(data), *_dmf_findings(data)]


def _midspan_growth_finding(data: StudyData) -> Finding:
    """1a. The maximum midspan displacement against speed (Fig. 7)."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    disp = _curve(data, "bridge", 0.0, "disp_midspan_max")[0]
    rising = int(np.count_nonzero(np.diff(disp) > 0))
    growth = float(disp[-1] / disp[0]) if v.size >= 2 else math.nan
    half = v.size // 2
    # Upper half of the speeds against the lower half: robust to the phase-dependent wiggles.
    halves = float(disp[half:].mean() / disp[:half].mean()) if v.size >= 2 else math.nan
    verdict = _grade(halves, (1.05, math.inf), (1.0, math.inf))
    return Finding(
        "1a. Bridge, no wind: midspan response grows with speed (Fig. 7)",
        "the response of the bridge at mid-span increases gradually with a higher vehicle velocity",
        [
            "max midspan vertical displacement (mm): "
            + _speed_list(
                v,
                [_fmt_spread(_values(data, "bridge", 0.0, s, "disp_midspan_max"), 1e3) for s in v],
            ),
            f"ratio {v[-1]:g} / {v[0]:g} km/h = {_fmt(growth)}; mean over the upper half of "
            f"the speeds / lower half = {_fmt(halves)}; it rises at {rising} of "
            f"{v.size - 1} speed steps",
        ],
        verdict,
        "Verdict rule: agrees if the upper half of the speeds gives a mean maximum at least "
        "5 % above the lower half (partly: above it). The wiggles come from the phase of the "
        "deck's free vibration when the vehicle leaves the main span.",
    )


def _dmf_findings(data: StudyData) -> list[Finding]:
    """1b-1d. The DMF at midspan and at the quarter point against speed (Fig. 8)."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    out: list[Finding] = []
    dmf_mid = _curve(data, "bridge", 0.0, "dmf_midspan")[0]
    dmf_q = _curve(data, "bridge", 0.0, "dmf_quarter")[0]
    low = v <= 100.0
    low_mean = float(dmf_mid[low].mean()) if low.any() else math.nan
    low_max = float(dmf_mid[low].max()) if low.any() else math.nan
    out.append(
        Finding(
            "1b. Bridge, no wind: DMF about 1.1 below 100 km/h (Fig. 8)",
            "the DMF at mid-span remains at around 1.1 for a vehicle speed below 100 km/h",
            [
                "DMF midspan: "
                + _speed_list(
                    v, [_fmt_spread(_values(data, "bridge", 0.0, s, "dmf_midspan")) for s in v]
                ),
                "DMF quarter point: "
                + _speed_list(
                    v, [_fmt_spread(_values(data, "bridge", 0.0, s, "dmf_quarter")) for s in v]
                ),
                f"mean midspan DMF at <= 100 km/h: {_fmt(low_mean)} (largest {_fmt(low_max)})",
            ],
            _grade(low_max, (1.0, 1.2), (1.0, 1.3)),
            "Verdict rule: agrees if every midspan DMF at <= 100 km/h is within 1.0-1.2.",
        )
    )

    hi = v >= 120.0
    slope_low = _slope(v[low], dmf_mid[low]) * 10.0
    slope_high = _slope(v[hi], dmf_mid[hi]) * 10.0
    ratio = slope_high / slope_low if slope_low > 0 else math.nan
    rise = float(dmf_mid[-1] - dmf_mid[hi][0]) if np.count_nonzero(hi) >= 2 else math.nan
    alpha = _speed_parameters(g, f0)
    if not (math.isfinite(ratio) and math.isfinite(rise)):
        verdict = "not assessed (grid too small)"
    elif ratio >= 3.0 and rise >= 0.2:
        verdict = "agrees"
    else:
        verdict = "partly" if ratio >= 1.5 and rise >= 0.1 else "does not agree"
    out.append(
        Finding(
            "1c. Bridge, no wind: DMF rises sharply above 120 km/h (Fig. 8)",
            "[the DMF] increases dramatically for a vehicle speed higher than 120 km/h",
            [
                f"slope of the midspan DMF: {_fmt(slope_low)} per 10 km/h at <= 100 km/h, "
                f"{_fmt(slope_high)} per 10 km/h at >= 120 km/h (ratio {_fmt(ratio)})",
                f"midspan DMF at the top speed {v[-1]:g} km/h: {_fmt(float(dmf_mid[-1]))}, "
                f"a rise of {_fmt(rise)} from 120 km/h",
                f"moving-load speed parameters at {f0:g} km/h: {alpha}",
            ],
            verdict,
            "Verdict rule: agrees if the slope above 120 km/h is at least 3 times the slope below "
            "100 km/h and the DMF rises by at least 0.2 above 120 km/h (partly: 1.5 times and "
            "0.1). A single vehicle crossing a 404 m span at these "
            "speeds has a small speed parameter alpha = k c / (2 f_k L) (Fryba 1972; physics "
            "reference, section 4), for which moving-load theory predicts a smooth growth of "
            "the DMF (1.17 at alpha 0.15, 1.41 at 0.3) and no threshold near 120 km/h; the "
            "paper itself reports no resonance. A sharp rise would need a bridge mode whose "
            "speed parameter passes a resonance within 120-150 km/h, which the Table 1 "
            "frequencies with the assumed half-sine shapes (README) do not give.",
        )
    )

    onset_mid = _onset(v, dmf_mid)
    onset_q = _onset(v, dmf_q)
    if math.isnan(onset_q):
        verdict = (
            "not assessed (no hump within the grid)"
            if math.isnan(onset_mid)
            else ("does not agree")
        )
    elif math.isnan(onset_mid) or onset_q < onset_mid:
        verdict = "agrees"
    else:
        verdict = "partly" if onset_q == onset_mid else "does not agree"
    out.append(
        Finding(
            "1d. Bridge, no wind: the hump appears first at the quarter point (Fig. 8)",
            "the hump of the DMF first appears at the quarter point at a relatively lower "
            "vehicle velocity than that at the half point because of the anti-symmetry of the "
            "first vertical mode",
            [
                f"lowest speed with DMF >= {DMF_ONSET}: quarter point "
                f"{_fmt(onset_q)} km/h, midspan {_fmt(onset_mid)} km/h ('n/a': not reached)",
                f"DMF quarter / midspan at {f0:g} km/h: "
                f"{_fmt(float(dmf_q[v == f0][0]))} / {_fmt(float(dmf_mid[v == f0][0]))}",
            ],
            verdict,
            "The quarter point is dominated by the anti-symmetric mode V2 (0.205 Hz, two "
            "half-waves on the main span), whose speed parameter is about 2 x 0.254 / 0.205 = "
            "2.5 times that of the symmetric V1 governing the midspan, so its dynamic "
            "amplification starts at a lower speed, as the paper explains.",
        )
    )
    return out


def _wind_findings(data: StudyData) -> list[Finding]:
    """2. The bridge under wind alone (Figs. 9-10) and with the vehicle (Fig. 11)."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    u_max = g.strong_wind
    out: list[Finding] = []
    ua = np.asarray(g.wind_alone_speeds)
    max_mid = _alone(data, "max_midspan")[0]
    max_q = _alone(data, "max_quarter")[0]
    p_mid = _power_exponent(ua, max_mid)
    p_q = _power_exponent(ua, max_q)
    r2 = _parabola_r2(ua, max_mid)
    damping = ", ".join(
        f"{u:g} m/s: " + "/".join(f"{100 * z:.1f}" for z in data.added_damping[u][:2])
        for u in g.wind_alone_speeds
    )
    worst = min(p_mid, p_q) if math.isfinite(p_mid) and math.isfinite(p_q) else math.nan
    best = max(p_mid, p_q) if math.isfinite(p_mid) and math.isfinite(p_q) else math.nan
    verdict = _grade(worst, (1.6, 2.4), (1.2, 2.8))
    if verdict == "agrees" and _grade(best, (1.6, 2.4), (1.2, 2.8)) != "agrees":
        verdict = "partly"
    out.append(
        Finding(
            "2a. Wind alone: maximum displacement grows parabolically with the mean wind "
            "(Figs. 9-10)",
            "the maximum dynamic displacements increase parabolically with higher mean wind "
            "velocities",
            [
                f"max |dynamic vertical displacement| over {g.wind_alone_duration_s:g} s (mm), "
                "midspan: "
                + ", ".join(
                    f"{u:g} m/s: "
                    + _fmt_spread(
                        np.array([r["max_midspan"] for r in data.wind_alone if r["wind"] == u]),
                        1e3,
                    )
                    for u in ua
                ),
                "quarter point: "
                + ", ".join(
                    f"{u:g} m/s: "
                    + _fmt_spread(
                        np.array([r["max_quarter"] for r in data.wind_alone if r["wind"] == u]),
                        1e3,
                    )
                    for u in ua
                ),
                f"power-law fit max = c U^p (log-log least squares, U > 0): p = {_fmt(p_mid)} "
                f"(midspan), {_fmt(p_q)} (quarter); R^2 of max = a U^2 at midspan: {_fmt(r2)}",
                f"aerodynamic damping (Eq. 5) of V1/V2 in % of critical: {damping}",
            ],
            verdict,
            "Verdict rule: agrees if both exponents lie in 1.6-2.4 (partly: 1.2-2.8). The "
            "buffeting lift grows as U w ~ U^2 (Eq. 6, w ~ u* ~ U), so a quasi-static response "
            "would give p = 2; the aerodynamic damping, which grows with U, lowers the resonant "
            "part, and the Kaimal / Lumley-Panofsky spectra shift energy towards the bridge "
            "frequencies as U grows, which raises it.",
        )
    )

    ratios = np.array(
        [
            np.mean(
                _ratio_over_seeds(
                    data, ("bridge", u_max, s), ("bridge", 0.0, s), "disp_midspan_max"
                )
            )
            for s in v
        ]
    )
    spread0 = _cv(_curve(data, "bridge", 0.0, "dmf_midspan")[0])
    spread_w = _cv(_curve(data, "bridge", u_max, "dmf_midspan")[0])
    alone_std = [r["std_midspan"] for r in data.wind_alone if r["wind"] == u_max]
    alone_max = [r["max_midspan"] for r in data.wind_alone if r["wind"] == u_max]
    vehicle_max = _values(data, "bridge", 0.0, f0, "disp_midspan_max")
    both_max = _values(data, "bridge", u_max, f0, "disp_midspan_max")
    governs = float(ratios.mean()) if u_max > 0 else math.nan
    out.append(
        Finding(
            "2b. Vehicle with strong wind: the wind governs the bridge response (Fig. 11)",
            "the dynamic displacements of the bridge caused by the vehicle are insignificant "
            "compared with those induced by turbulent wind forces ... when the vehicle and "
            "strong winds are applied simultaneously, the wind effects essentially govern the "
            "response of the bridge",
            [
                f"max midspan displacement with vehicle + {u_max:g} m/s wind over vehicle alone: "
                + _speed_list(v, [_fmt(float(r)) for r in ratios])
                + f" (mean {_fmt(governs)})",
                f"at {f0:g} km/h: vehicle alone {_fmt_spread(vehicle_max, 1e3)} mm, vehicle + "
                f"{u_max:g} m/s wind {_fmt_spread(both_max, 1e3)} mm; wind alone at {u_max:g} "
                f"m/s: standard deviation {_fmt_spread(np.array(alone_std), 1e3)} mm, max over "
                f"{g.wind_alone_duration_s:g} s {_fmt_spread(np.array(alone_max), 1e3)} mm",
                f"coefficient of variation of the midspan DMF across speeds: {_fmt(spread0)} "
                f"without wind, {_fmt(spread_w)} at {u_max:g} m/s",
            ],
            _grade(governs, (2.0, math.inf), (1.2, math.inf)),
            "Verdict rule: agrees if the strong wind at least doubles the vehicle-alone maximum "
            "(partly: +20 %). At the strong wind the DMF falls slowly with speed because a "
            "faster crossing samples the stationary buffeting for a shorter time; the spread "
            "across speeds otherwise reflects the random wind samples.",
        )
    )
    return out


def _ground_findings(data: StudyData) -> tuple[list[Finding], FloatArray]:
    """3. The cabin acceleration on the ground (Figs. 12-13), and the no-wind RMS per speed."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    u_max = g.strong_wind
    out: list[Finding] = []
    rms_g = _curve(data, "ground", 0.0, "rms")[0]
    p_g = _power_exponent(v, rms_g)
    speed_ratio = float(rms_g[-1] / rms_g[0]) if v.size >= 2 else math.nan
    out.append(
        Finding(
            "3a. Ground: speed has little effect on the vertical acceleration (Fig. 13(a))",
            "the velocity of the vehicle has no particular effect on the vertical acceleration "
            "of the vehicle running on the ground in the absence of wind",
            [
                "RMS cabin vertical acceleration on the ground, no wind (m/s^2): "
                + _speed_list(v, [_fmt_spread(_values(data, "ground", 0.0, s, "rms")) for s in v]),
                f"ratio {v[-1]:g} / {v[0]:g} km/h = {_fmt(speed_ratio)}; power-law exponent "
                f"RMS ~ V^p: p = {_fmt(p_g)}",
            ],
            _grade(speed_ratio, (0.77, 1.3), (0.5, 2.0)),
            "Verdict rule: agrees if the RMS changes by less than 30 % over the speed range "
            "(partly: a factor 2). With a fixed spatial roughness PSD S(W) (Eq. 11), the "
            "acceleration PSD of the rail profile seen by a magnet at frequency f is "
            "(2 pi f)^4 S(2 pi f / V) 2 pi / V (the usual space-to-time transformation), which "
            "for S ~ W^-n grows like V^(n-1) at every f. The FRA-type PSD used here (README) "
            "falls like W^-2 at wavelengths above 7.6 m and like W^-4 below, so the input grows "
            "like V^1 to V^3 and the RMS with it. The paper's flat ground curve points to a "
            "roughness input that does not scale with speed in this way; its Tsunashima-Abe "
            "PSD is not in the text, so the difference cannot be pinned down further.",
        )
    )

    if u_max > 0:
        peak_ratio = _ratio_over_seeds(data, ("ground", u_max, f0), ("ground", 0.0, f0), "peak")
        rms_ratio = _ratio_over_seeds(data, ("ground", u_max, f0), ("ground", 0.0, f0), "rms")
        peak_all = np.array(
            [
                np.mean(_ratio_over_seeds(data, ("ground", u_max, s), ("ground", 0.0, s), "peak"))
                for s in v
            ]
        )
        rms_all = np.array(
            [
                np.mean(_ratio_over_seeds(data, ("ground", u_max, s), ("ground", 0.0, s), "rms"))
                for s in v
            ]
        )
    else:
        peak_ratio = rms_ratio = peak_all = rms_all = np.array([math.nan])
    out.append(
        Finding(
            f"3b. Ground: {u_max:g} m/s wind only about doubles the peak acceleration (Fig. 12)",
            "the maximum acceleration under a wind velocity of 30 m/s is only twice that of the "
            "maximum acceleration without wind when the vehicle runs on the ground",
            [
                f"peak |a_z| with / without {u_max:g} m/s wind at {f0:g} km/h: "
                f"{_fmt_spread(peak_ratio)}",
                "same ratio at each speed: " + _speed_list(v, [_fmt(float(r)) for r in peak_all]),
            ],
            _grade(float(np.mean(peak_ratio)), (1.5, 2.5), (1.2, 3.0)),
            "Verdict rule: agrees if the ratio is 1.5-2.5 (partly: 1.2-3.0). The cabin "
            "aerodynamics (side area, height, coefficient curves) are assumptions (README); "
            "the gust lift and rolling moment scale with them.",
        )
    )
    yaw = math.degrees(math.atan2(u_max, f0 / 3.6))
    rms_w = [
        f"{w:g} m/s: " + _fmt_spread(_values(data, "ground", w, f0, "rms")) for w in g.wind_speeds
    ]
    out.append(
        Finding(
            f"3c. Ground: {u_max:g} m/s wind barely changes the RMS acceleration (Fig. 13(b))",
            "the rms of the vehicle does not increase sensitively, even under a high wind speed",
            [
                f"RMS on the ground at {f0:g} km/h (m/s^2): " + ", ".join(rms_w),
                f"RMS with / without {u_max:g} m/s wind at {f0:g} km/h: {_fmt_spread(rms_ratio)}",
                "same ratio at each speed: " + _speed_list(v, [_fmt(float(r)) for r in rms_all]),
            ],
            _grade(float(np.mean(rms_ratio)), (0.0, 1.2), (0.0, 1.5)),
            "Verdict rule: agrees if the RMS grows by less than 20 % (partly: 50 %). The wind "
            "adds a part that hardly depends on the speed (gust lift and rolling moment on the "
            f"cabin, Eq. 8-9; the relative wind meets the cabin at {yaw:.0f} deg at "
            f"{f0:g} km/h), while the roughness part grows with the speed (finding 3a), so the "
            "ratio falls with speed; over a ground response as flat as the paper's it would not. "
            "Its size follows the assumed cabin area, height and coefficient curves (README).",
        )
    )
    return out, rms_g


def _bridge_findings(data: StudyData, rms_g: FloatArray) -> list[Finding]:
    """4. The cabin acceleration on the bridge (Fig. 13); ``rms_g``: the ground's, no wind."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    u_max = g.strong_wind
    out: list[Finding] = []
    rms_b = _curve(data, "bridge", 0.0, "rms")[0]
    p_b = _power_exponent(v, rms_b)
    fit = np.polyfit(v, rms_b, 1) if v.size >= 2 else np.array([math.nan, math.nan])
    bridge_over_ground = rms_b / rms_g
    out.append(
        Finding(
            "4a. Bridge, no wind: acceleration grows almost proportionally to speed (Fig. 13(a))",
            "the acceleration of the vehicle increases almost proportionally to its velocity, "
            "which confirms the existence of a strong interaction between the vehicle and the "
            "guideway bridge",
            [
                "RMS on the bridge, no wind (m/s^2): "
                + _speed_list(v, [_fmt_spread(_values(data, "bridge", 0.0, s, "rms")) for s in v]),
                f"linear fit RMS = a + b V: b = {_fmt(100 * float(fit[0]))} m/s^2 per 100 km/h, "
                f"a = {_fmt(float(fit[1]))} m/s^2; power-law exponent p = {_fmt(p_b)} "
                f"(1 = proportional)",
                "bridge / ground RMS: "
                + _speed_list(v, [_fmt(float(r)) for r in bridge_over_ground]),
            ],
            _grade(p_b, (0.75, 1.3), (0.5, 1.8)),
            "Verdict rule: agrees if the exponent is 0.75-1.3 (partly: 0.5-1.8). Most of the "
            "growth here is the roughness input itself (finding 3a: the ground RMS grows with "
            "speed too); the bridge / ground ratio isolates the interaction and stays small "
            "without wind. The deck's vertical modes (0.21-0.25 Hz) lie far below the cabin "
            "heave (0.95 Hz), so the cabin follows the deflected deck almost quasi-statically; "
            "the bridge adds energy below 0.5 Hz (finding 5a) but little to the RMS, which the "
            "roughness-driven band around 1 Hz dominates.",
        )
    )

    if u_max > 0:
        spread_speed0 = float(rms_b[-1] / rms_b[0]) if v.size >= 2 else math.nan
        rms_bw = _curve(data, "bridge", u_max, "rms")[0]
        spread_speedw = float(rms_bw[-1] / rms_bw[0]) if v.size >= 2 else math.nan
        gain = _ratio_over_seeds(data, ("bridge", u_max, f0), ("bridge", 0.0, f0), "rms")
        gain_v = float(np.mean(gain))
        ok_gain = gain_v >= 2.0
        ok_spread = (not math.isfinite(spread_speed0)) or spread_speedw < spread_speed0
        verdict = (
            "agrees"
            if ok_gain and ok_spread
            else ("partly" if ok_gain or ok_spread else "does not agree")
        )
    else:
        spread_speed0 = spread_speedw = math.nan
        gain = np.array([math.nan])
        verdict = "not assessed (no wind in the grid)"
    rms_bw_list = [
        f"{w:g} m/s: " + _fmt_spread(_values(data, "bridge", w, f0, "rms")) for w in g.wind_speeds
    ]
    out.append(
        Finding(
            "4b. Bridge with wind: the wind speed governs at high wind speeds (Fig. 13(c, d))",
            "even if the velocity of the vehicle constituted the major parameter influencing "
            "the acceleration of the vehicle under low wind speeds, the wind speed becomes the "
            "governing factor for higher wind speeds",
            [
                f"RMS on the bridge at {f0:g} km/h (m/s^2): " + ", ".join(rms_bw_list),
                f"RMS with / without {u_max:g} m/s wind at {f0:g} km/h: {_fmt_spread(gain)}",
                f"RMS ratio {v[-1]:g} / {v[0]:g} km/h: {_fmt(spread_speed0)} without wind, "
                f"{_fmt(spread_speedw)} at {u_max:g} m/s",
            ],
            verdict,
            "Verdict rule: agrees if the strong wind at least doubles the RMS and the "
            "speed dependence is weaker at the strong wind than without wind.",
        )
    )
    return out


def _psd_findings(
    data: StudyData, limit: tuple[FloatArray, FloatArray] | None
) -> tuple[list[Finding], dict[tuple[str, float], PsdLimitResult]]:
    """5. The cabin acceleration PSD (Fig. 14), and its limit checks."""
    limit_finding, checks = _psd_limit_finding(data, limit)
    return [*_psd_band_findings(data), limit_finding], checks


def _psd_band_findings(data: StudyData) -> list[Finding]:
    """5a-5b. The energy below 1 Hz and the hump near 5 Hz."""
    g = data.grid
    f0 = g.focus_speed_kmh
    out: list[Finding] = []
    low_rows = []
    hump_rows = []
    energy: dict[tuple[str, float], float] = {}
    fraction: dict[tuple[str, float], float] = {}
    very_low: dict[tuple[str, float], float] = {}
    humps: dict[tuple[str, float], tuple[float, float]] = {}
    for surface in ("ground", "bridge"):
        for w in g.wind_speeds:
            f, pxx = data.psd[(surface, w)]
            total = _band_energy(f, pxx, 0.0, math.inf)
            energy[(surface, w)] = _band_energy(f, pxx, 0.0, LOW_BAND_HZ)
            very_low[(surface, w)] = _band_energy(f, pxx, 0.0, 0.5 * LOW_BAND_HZ)
            fraction[(surface, w)] = energy[(surface, w)] / total if total > 0 else math.nan
            humps[(surface, w)] = _hump(f, pxx.mean(axis=0))
        low_rows.append(
            f"{surface}: "
            + ", ".join(
                f"{w:g} m/s: {_fmt(100 * fraction[(surface, w)], 2)} % "
                f"({_fmt(energy[(surface, w)], 2)} (m/s^2)^2)"
                for w in g.wind_speeds
            )
        )
        hump_rows.append(
            f"{surface}: "
            + ", ".join(f"{w:g} m/s: " + _hump_text(*humps[(surface, w)]) for w in g.wind_speeds)
        )
    low_gain = energy[("bridge", 0.0)] / energy[("ground", 0.0)]
    very_low_gain = (
        very_low[("bridge", 0.0)] / very_low[("ground", 0.0)]
        if very_low[("ground", 0.0)] > 0
        else math.inf
    )
    out.append(
        Finding(
            "5a. PSD: the bridge puts energy below 1 Hz (Fig. 14)",
            "the vibrations at a frequency lower than 1 Hz are mainly induced by the bridge",
            [
                f"share of the cabin vertical acceleration variance below {LOW_BAND_HZ:g} Hz at "
                f"{f0:g} km/h (and the mean square below {LOW_BAND_HZ:g} Hz): " + low_rows[0],
                low_rows[1],
                f"mean square bridge / ground without wind: {_fmt(low_gain)} below "
                f"{LOW_BAND_HZ:g} Hz, {_fmt(very_low_gain)} below {0.5 * LOW_BAND_HZ:g} Hz",
            ],
            _grade(low_gain, (2.0, math.inf), (1.2, math.inf)),
            "Verdict rule: agrees if the bridge at least doubles the energy below 1 Hz without "
            "wind (partly: +20 %). The cabin heave mode (0.95 Hz) sits at the band edge, so "
            "part of the ground energy below 1 Hz is the cabin's own resonance on the roughness; "
            "the bridge's vertical modes (0.21-0.25 Hz) show below 0.5 Hz.",
        )
    )
    ref = humps[("ground", 0.0)][0]
    levels = np.array([math.nan])
    level_rows = []
    if math.isfinite(ref):
        f, _ = data.psd[("ground", 0.0)]
        j = int(np.argmin(np.abs(f - ref)))
        base = float(data.psd[("ground", 0.0)][1].mean(axis=0)[j])
        levels = np.array(
            [
                float(data.psd[(s_, w)][1].mean(axis=0)[j]) / base
                for s_ in ("ground", "bridge")
                for w in g.wind_speeds
            ]
        )
        level_rows.append(
            f"PSD at {ref:.2f} Hz relative to the ground without wind: "
            + ", ".join(
                f"{s_} {w:g} m/s: {_fmt(float(r))}"
                for (s_, w), r in zip(
                    [(s_, w) for s_ in ("ground", "bridge") for w in g.wind_speeds],
                    levels,
                    strict=True,
                )
            )
        )
    calm = [humps[(s_, 0.0)] for s_ in ("ground", "bridge")]
    present = all(p >= HUMP_PROMINENCE for _, p in calm)
    same_level = bool(np.all((levels >= 0.7) & (levels <= 1.4)))
    near_five = all(4.0 <= fh <= 6.5 for fh, _ in calm)
    if present and same_level:
        verdict = "agrees" if near_five else "partly"
    else:
        verdict = "partly" if present else "does not agree"
    a_row = float(np.max(np.abs(g.config.vehicle.bogie_x_m)))
    c = f0 / 3.6
    out.append(
        Finding(
            "5b. PSD: a hump near 5 Hz from the guideway roughness (Fig. 14)",
            "the local humps of PSD near 5 Hz can thus be attributed to the guideway roughness, "
            "without dependence on the bridge vibrations or turbulent components of the wind",
            [
                f"largest PSD in {HUMP_BAND_HZ[0]:g}-{HUMP_BAND_HZ[1]:g} Hz at {f0:g} km/h "
                "(and its height over the lowest PSD between 2 Hz and it): " + hump_rows[0],
                hump_rows[1],
                *level_rows,
                f"zeros of the bogie-row filter (1 + 2 cos(2 pi f a / V)) / 3, a = {a_row:g} m, "
                f"at {f0:g} km/h: {c / (3 * a_row):.2f} Hz and {2 * c / (3 * a_row):.2f} Hz",
            ],
            verdict,
            f"Verdict rule: agrees if both no-wind cases show a hump (height >= "
            f"{HUMP_PROMINENCE:g}) at 4-6.5 Hz whose level is within 0.7-1.4 times the ground "
            "no-wind level in all eight cases; partly if the hump is there and independent of "
            "bridge and wind but elsewhere in 3-8 Hz. In this model the band is shaped by the "
            "roughness seen through the bogies: the cabin heave sums the three bogie rows at "
            f"a = +-{a_row:g} m and 0, whose filter has zeros at V / (3 a) and 2 V / (3 a) "
            "(above), and the bogie heave on the EMS primary suspension (5.8 Hz, `maglev-env "
            "modes`) lifts the band around it, so the humps sit on either side of the second "
            "zero and move with the speed.",
        )
    )
    return out


def _psd_limit_finding(
    data: StudyData, limit: tuple[FloatArray, FloatArray] | None
) -> tuple[Finding, dict[tuple[str, float], PsdLimitResult]]:
    """5c. The seed-mean PSD against a limit curve, where one is given."""
    title = "5c. PSD: the passive vehicle on the bridge fails the UTACV criterion (Fig. 14)"
    paper = (
        "the simulated accelerations of the maglev fail to satisfy the UTACV criterion "
        "because of the strong vibration at low frequency range caused by the bridge "
        "oscillations"
    )
    checks: dict[tuple[str, float], PsdLimitResult] = {}
    if limit is None:
        not_checked = (
            "not checked: no UTACV curve is shipped (its break points are not in the "
            "paper's extracted text); pass one with `--limit-curve FILE.csv` "
            "(frequency_hz,psd in (m/s^2)^2/Hz)"
        )
        return Finding(title, paper, [not_checked], "not assessed (no limit curve given)"), checks
    g = data.grid
    rows = []
    for surface in ("ground", "bridge"):
        for w in g.wind_speeds:
            f, pxx = data.psd[(surface, w)]
            res = psd_limit_check(f, pxx.mean(axis=0), *limit)
            checks[(surface, w)] = res
            rows.append(
                f"{surface} {w:g} m/s: {'passes' if res.passed else 'fails'}, worst ratio "
                f"{_fmt(res.worst_ratio)} at {_fmt(res.worst_frequency_hz)} Hz"
                + (
                    ""
                    if res.passed
                    else "; exceeds in "
                    + ", ".join(f"{a:.2g}-{b:.2g} Hz" for a, b in res.exceeding_bands_hz)
                )
            )
    bridge_checks = [checks[("bridge", w)] for w in g.wind_speeds]
    fails_low = [(not r.passed) and r.worst_frequency_hz < LOW_BAND_HZ for r in bridge_checks]
    if all(fails_low):
        verdict = "agrees"
    elif any(not r.passed for r in bridge_checks):
        verdict = "partly"
    else:
        verdict = "does not agree"
    finding = Finding(
        title,
        paper,
        ["limit check of the seed-mean PSD (`psd_limit_check`): " + rows[0], *rows[1:]],
        verdict,
        "Verdict rule: agrees if every bridge case fails with its worst exceedance below "
        "1 Hz (partly: fails elsewhere). The curve is the one passed with "
        "--limit-curve, not necessarily the paper's.",
    )
    return finding, checks


def _observations(data: StudyData) -> list[str]:
    """Checks of the model's validity and of sensitivities that the findings depend on."""
    g = data.grid
    cfg = g.config
    nominal = cfg.vehicle.nominal_gap_m
    gaps = []
    for surface in ("ground", "bridge"):
        for w in g.wind_speeds:
            gmin = min(
                float(r["gap_min"]) for r in data.runs if r["surface"] == surface and r["wind"] == w
            )
            gaps.append(f"{surface} {w:g} m/s: {1e3 * gmin:.1f} mm")
    closed = [r for r in data.runs if float(r["gap_min"]) <= 0.0]
    where = sorted({(str(r["surface"]), float(r["wind"])) for r in closed})
    out = [
        f"EMS gap (nominal {1e3 * nominal:g} mm): smallest gap over all speeds and seeds: "
        + ", ".join(gaps)
        + f". Crossings with a gap <= 0 (magnet on the rail, outside the linearised EMS model): "
        f"{len(closed)} of {len(data.runs)}"
        + ("" if not where else " (" + ", ".join(f"{s_} {w:g} m/s" for s_, w in where) + ")")
        + ". The passive EMS spring also carries the mean wind load, which a gap controller with "
        "integral action would take off.",
    ]
    bridge = paper_bridge(cfg.bridge)
    heave = [m.frequency_hz for m in utm01_modes(cfg.vehicle) if m.name == "cabin heave"]
    torsion = [
        f
        for n, f in zip(bridge.mode_names, bridge.frequencies_hz, strict=True)
        if n.startswith("T1")
    ]
    if heave and torsion:
        f_t = float(torsion[0])
        f, _ = data.psd[("bridge", 0.0)]
        j = int(np.argmin(np.abs(f - f_t)))
        ratios = [
            f"{w:g} m/s: "
            + _fmt(
                float(
                    data.psd[("bridge", w)][1].mean(axis=0)[j]
                    / data.psd[("ground", w)][1].mean(axis=0)[j]
                )
            )
            for w in g.wind_speeds
        ]
        out.append(
            f"The first torsional bridge mode ({f_t:.3f} Hz) lies "
            f"{100 * (f_t / heave[0] - 1):.0f} % above the cabin heave mode ({heave[0]:.3f} Hz), "
            f"and the rails sit {cfg.deck.track_eccentricity_m:g} +- 1 m off the girder axis, so "
            "deck torsion moves them vertically. Cabin PSD at "
            f"{f[j]:.2f} Hz at {g.focus_speed_kmh:g} km/h, bridge / ground: "
            + ", ".join(ratios)
            + ". Where this ratio is large the wind-driven torsion shakes the cabin near its own "
            "resonance, a result that depends on the assumed torsional inertia and moment slope "
            "of the deck (README).",
        )
    rows = [
        f"{s_} {w:g} m/s: {_fmt(float(np.mean(_values(data, s_, w, g.focus_speed_kmh, 'awk'))))}"
        for s_ in ("ground", "bridge")
        for w in g.wind_speeds
    ]
    out.append(
        f"ISO 2631-1 Wk-weighted RMS of the cabin vertical acceleration over the whole run at "
        f"{g.focus_speed_kmh:g} km/h (m/s^2): " + ", ".join(rows) + "; Wk weights the "
        "bridge-induced band below 1 Hz down (|Wk| = 0.48 at 1 Hz and falls below), so the "
        "weighted figures differ less than the RMS.",
    )
    return out


def _hump_text(f_hump: float, prominence: float) -> str:
    if not math.isfinite(f_hump):
        return "n/a"
    if prominence == 0.0:
        return f"none (maximum on the band edge, {f_hump:.2f} Hz)"
    return f"{f_hump:.2f} Hz (x{prominence:.2g})"


def _speed_parameters(grid: ReproductionGrid, speed_kmh: float) -> str:
    """alpha_k = k c / (2 f_k L) of the vertical main-span modes (Fryba 1972)."""
    p = grid.config.bridge
    c = speed_kmh / 3.6
    parts = []
    for k, f in enumerate(p.vertical_hz, start=1):
        parts.append(f"V{k} ({f:g} Hz) alpha = {k * c / (2.0 * f * p.main_span_m):.3f}")
    return ", ".join(parts)


def _onset(v: FloatArray, dmf: FloatArray) -> float:
    above = np.flatnonzero(dmf >= DMF_ONSET)
    return float(v[above[0]]) if above.size else math.nan


def _cv(values: FloatArray) -> float:
    return float(np.std(values) / np.mean(values)) if values.size >= 2 else math.nan


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _grid_lines(g: ReproductionGrid) -> list[str]:
    cfg = g.config
    return [
        f"- grid `{g.name}`: vehicle speeds {', '.join(f'{s:g}' for s in g.speeds_kmh)} km/h; "
        f"mean wind speeds {', '.join(f'{w:g}' for w in g.wind_speeds)} m/s; ground and bridge; "
        f"{g.n_crossings()} crossings",
        f"- seeds 0-{g.seeds - 1} (roughness and wind samples; the same seed gives the same "
        "roughness in every case)",
        f"- wind alone: {', '.join(f'{w:g}' for w in g.wind_alone_speeds)} m/s, "
        f"{g.wind_alone_duration_s:g} s per record, from rest in the static mean-wind "
        "deflection (nothing discarded)",
        f"- time histories (Figs. 7, 9, 12) show seed 0; Figs. 12 and 14 at "
        f"{g.focus_speed_kmh:g} km/h, strong wind {g.strong_wind:g} m/s",
        f"- route: {cfg.approach_m:g} m rigid approach, bridge, {cfg.exit_m:g} m rigid exit; "
        f"time step {cfg.dt_s:g} s; vehicle empty (Table 2)",
        "- cabin peak / RMS / PSD over the deck span (vehicle centre at 0 <= x <= 660 m) in every "
        "case; DMF as in the crossing summary (max dynamic over max static vehicle deflection)",
    ]


def write_outputs(
    data: StudyData,
    out_dir: str | Path,
    limit_curve: tuple[FloatArray, FloatArray] | None = None,
    limit_curve_name: str | None = None,
    command_line: str | None = None,
) -> Path:
    """Draw the figures, write ``report.md`` and the result tables into ``out_dir``."""
    _require_matplotlib()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "7": _fig7(data, out),
        "8": _fig8(data, out),
        "9": _fig9(data, out),
        "10": _fig10(data, out),
        "11": _fig11(data, out),
        "12": _fig12(data, out),
        "13": _fig13(data, out),
        "14": _fig14(data, out, limit_curve),
    }
    _write_csv(out / "crossings.csv", data.runs)
    _write_csv(out / "wind_alone.csv", data.wind_alone)
    findings, _ = _findings(data, limit_curve)

    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    command = command_line or "(called from Python: maglev_env.reproduce.reproduce)"
    lines = [
        "# Reproduction of Kwon et al. (2008), section 4 (Figs. 7-14)",
        "",
        f"Command: `{command}`",
        "",
        f"- date: {stamp}; maglev_env {__version__}; run time {data.wall_time_s / 60:.1f} min",
        *_grid_lines(data.grid),
    ]
    if limit_curve is not None:
        lines.append(
            f"- PSD limit curve: {limit_curve_name or 'given'} ({limit_curve[0].size} break points)"
        )
    lines += [
        "",
        "The paper is Kwon, Lee, Moon, Kim, *Dynamic interaction analysis of urban transit maglev "
        "vehicle and guideway suspension bridge subjected to gusty wind*, Engineering Structures "
        "30 (2008) 3445-3456. Its findings are qualitative (its figures carry the numbers, which "
        "the extracted text does not); each is quoted below next to the numbers of this run and "
        "a verdict. Numbers are means over the seeds with [min, max] where there are several. "
        "The bridge mode shapes, deck and cabin aerodynamics, roughness PSD and wind-site "
        "parameters are assumptions of this project where the paper is silent (README, *What "
        "the paper leaves open*); disagreements are discussed against them.",
        "",
        "## Verdicts",
        "",
        "| finding | verdict |",
        "|---|---|",
    ]
    lines += [f"| {f.title} | {f.verdict} |" for f in findings]
    lines += ["", "## Findings", ""]
    for f in findings:
        lines += [f"### {f.title}", "", f'Paper: "{f.paper}".', "", "This run:", ""]
        lines += [f"- {item}" for item in f.ours]
        lines += ["", f"Verdict: **{f.verdict}**.", ""]
        if f.explanation:
            lines += [f.explanation, ""]
    lines += ["## Other observations (not findings of the paper)", ""]
    lines += [f"- {item}" for item in _observations(data)]
    lines += ["", "## Figures", ""]
    captions = {
        "7": "Fig. 7 - bridge displacement histories under the vehicle, no wind",
        "8": "Fig. 8 - DMF against vehicle speed, no wind",
        "9": "Fig. 9 - bridge displacement histories under wind alone",
        "10": "Fig. 10 - maximum bridge displacement against mean wind speed, wind alone",
        "11": "Fig. 11 - DMF against vehicle speed for several mean wind speeds",
        "12": "Fig. 12 - cabin vertical acceleration histories",
        "13": "Fig. 13 - RMS cabin vertical acceleration against speed and wind",
        "14": "Fig. 14 - PSD of the cabin vertical acceleration",
    }
    for key, name in figures.items():
        lines += [f"![{captions[key]}]({name})", "", f"*{captions[key]}.*", ""]
    lines += [
        "## Data",
        "",
        "- `crossings.csv`: one row per crossing (surface, wind m/s, speed km/h, seed, `rms` and "
        "`peak` m/s^2 over the deck span, `rms_record` over the whole run, `awk` ISO 2631 "
        "weighted RMS, `gap_min` m, DMFs and maximum displacements m)",
        "- `wind_alone.csv`: one row per wind-alone record (maxima and standard deviations of "
        "the dynamic vertical displacement, m)",
        "",
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report


def reproduce(
    grid: ReproductionGrid,
    out_dir: str | Path,
    *,
    limit_curve: str | Path | None = None,
    command_line: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> Path:
    """Run ``grid`` and write the figures, tables and ``report.md`` into ``out_dir``.

    Refuses a non-empty ``out_dir`` unless ``overwrite`` (files of the same names are then
    replaced, others left alone). Checks matplotlib and the limit curve before the runs.
    Returns the path of the report.
    """
    out = check_output_dir(out_dir, overwrite)
    _require_matplotlib()
    curve = None if limit_curve is None else load_limit_curve(limit_curve)
    data = run_studies(grid, progress=progress)
    name = None if limit_curve is None else Path(limit_curve).name
    return write_outputs(data, out, curve, name, command_line)
