"""Episodes of the benchmark (:mod:`agents.benchmark`).

One crossing's per-control-step records (:class:`Trace`, :func:`run_episode`) and its
metrics, the aggregation over episodes and over training seeds (bootstrap intervals,
:func:`group_rows`), and one controller's episodes on one scenario with their rows.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from maglev_env.arrays import FloatArray
from maglev_env.control import Controller
from maglev_env.control.shield import Shield
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.physics.metrics import ride_summary
from maglev_env.physics.vehicle import HEAVE, SWAY

from .specs import (
    BOOTSTRAP_REPS,
    LOWEST_KEYS,
    METRIC_KEYS,
    MIN_RIDE_SAMPLES,
    REDUCTION_KEYS,
    SCENARIO_KEYS,
    SUM_KEYS,
    WORST_KEYS,
    ControllerSpec,
    ControllerUnavailable,
    Scenario,
)

# -- episodes -----------------------------------------------------------------------------------


@dataclass
class Trace:
    """Per-control-step records of one episode."""

    t: FloatArray  # time at the end of each step (s)
    acc: FloatArray  # mean vehicle accelerations over the step (steps, 11), DOF order of vehicle
    gap_max: FloatArray  # largest |gap deviation| (m)
    force: FloatArray  # actuator forces (steps, n_actions) (N)
    power: FloatArray  # mean actuator power over the step (steps, n_actions) (W)
    reward: FloatArray
    fs: float
    terminated: bool
    gap_limit_m: float
    band_exit: FloatArray | None = None  # a gap outside its band at the end of the step
    gap_min: FloatArray | None = None  # smallest vertical magnet gap (m)
    shield_share: FloatArray | None = None  # the shield's guard share beta (shielded only)


def run_episode(
    env: MaglevBridgeEnv, controller: Controller, seed: int, options: Mapping[str, float]
) -> tuple[Trace, dict[str, float]]:
    """One episode to its end; returns the records and the reset info (scenario values)."""
    task = env.task
    engine = task.engine
    sysm = engine.system
    n = sysm.n_bridge
    na = task.n_actions
    e_act = sysm.E[:na]  # the primary elements the actions drive
    dt = task.config.control_dt
    obs, info = env.reset(seed=seed, options=dict(options))
    controller.reset()
    shape = env.action_space.shape
    assert shape is not None

    def shapes() -> FloatArray:
        return sysm.contact_shapes(engine.position())[0, :na] if n else np.zeros((na, 0))

    u_prev = engine.state.u[0].copy()
    phi_prev = shapes()
    member = np.array([0])
    nominal = task.nominal_gap
    keys = ("t", "acc", "gap", "force", "power", "reward", "exit", "gap_min", "shield")
    rows: dict[str, list[Any]] = {k: [] for k in keys}
    shield = getattr(controller, "shield", None)
    shield = shield if isinstance(shield, Shield) else None
    terminated = False
    while True:
        action = np.asarray(controller.act(obs), dtype=np.float64)
        if shield is not None:
            rows["shield"].append(float(shield.beta[0]))
        if action.size != int(np.prod(shape)):
            raise ControllerUnavailable(
                f"returned an action of shape {action.shape}, the environment needs {shape}"
            )
        action = np.clip(action.reshape(shape), -1.0, 1.0)
        v_start = engine.state.v[0, n:].copy()
        obs, reward, terminated, truncated, info = env.step(action)
        u = engine.state.u[0]
        phi = shapes()
        ds = (u[n:] - u_prev[n:]) @ e_act.T
        if n:
            ds -= 0.5 * (phi + phi_prev) @ (u[:n] - u_prev[:n])
        force = action * task.force_limit_n
        rows["t"].append(float(engine.t[0]))
        rows["acc"].append((engine.state.v[0, n:] - v_start) / dt)
        rows["gap"].append(info["gap_deviation_max"])
        rows["force"].append(force)
        rows["power"].append(force * ds / dt)
        rows["reward"].append(reward)
        rows["exit"].append(bool(info.get("band_exit", terminated)))
        gap, _ = engine.gap_signals(engine.inputs(member, engine.t[member]), member)
        rows["gap_min"].append(nominal + float(gap[0, : task.nc].min()))
        u_prev, phi_prev = u.copy(), phi
        if terminated or truncated:
            break
    trace = Trace(
        t=np.asarray(rows["t"]),
        acc=np.asarray(rows["acc"]),
        gap_max=np.asarray(rows["gap"]),
        force=np.asarray(rows["force"]),
        power=np.asarray(rows["power"]),
        reward=np.asarray(rows["reward"]),
        fs=1.0 / dt,
        terminated=bool(terminated),
        gap_limit_m=task.config.gap_limit_m,
        band_exit=np.asarray(rows["exit"], dtype=bool),
        gap_min=np.asarray(rows["gap_min"]),
        shield_share=np.asarray(rows["shield"]) if shield is not None else None,
    )
    scen = {k: float(getattr(engine, k)[0]) for k in SCENARIO_KEYS}
    return trace, scen


def episode_metrics(trace: Trace) -> dict[str, Any]:
    """The per-episode metrics of the module docstring from a :class:`Trace`."""
    steps = trace.t.size
    nan = float("nan")
    ride: dict[str, Any] = {
        "cabin_vertical_awk": nan,
        "cabin_lateral_awd": nan,
        "sperling_vertical": nan,
        "sperling_lateral": nan,
    }
    if steps >= MIN_RIDE_SAMPLES:
        band = (0.5, min(30.0, 0.5 * trace.fs))
        ride = ride_summary(
            trace.fs, trace.acc[:, HEAVE], trace.acc[:, SWAY], sperling_band_hz=band
        )
    return {
        "cabin_vertical_awk": float(ride["cabin_vertical_awk"]),
        "cabin_lateral_awd": float(ride["cabin_lateral_awd"]),
        "sperling_vertical": float(ride["sperling_vertical"]),
        "sperling_lateral": float(ride["sperling_lateral"]),
        "cabin_vertical_peak": float(np.max(np.abs(trace.acc[:, HEAVE]))),
        "cabin_lateral_peak": float(np.max(np.abs(trace.acc[:, SWAY]))),
        "gap_deviation_max_mm": 1e3 * float(np.max(trace.gap_max)),
        "control_force_rms": float(np.sqrt(np.mean(trace.force**2))),
        "control_force_peak": float(np.max(np.abs(trace.force))),
        "actuator_power_abs": float(np.mean(np.abs(trace.power).sum(axis=1))),
        "actuator_power_positive": float(np.mean(np.maximum(trace.power, 0.0).sum(axis=1))),
        "episode_return": float(np.sum(trace.reward)),
        "duration_s": steps / trace.fs,
        "steps": steps,
        "gap_terminated": trace.terminated,
        "terminated_at_s": float(trace.t[-1]) if trace.terminated else None,
        **_safety(trace),
        "shield_share_pct": (
            nan if trace.shield_share is None else 100.0 * float(trace.shield_share.mean())
        ),
    }


def _safety(trace: Trace) -> dict[str, Any]:
    """Band exits, share of the crossing outside the band, contacts and the smallest gap."""
    exits = trace.band_exit if trace.band_exit is not None else np.zeros(trace.t.size, bool)
    if trace.gap_min is None:
        return {
            "band_exit": bool(exits.any()),
            "band_exit_share_pct": 100.0 * float(exits.mean()),
            "gap_min_mm": float("nan"),
            "contact_events": 0,
        }
    closed = trace.gap_min <= 0.0
    onsets = int(closed[0]) + int(np.count_nonzero(closed[1:] & ~closed[:-1]))
    return {
        "band_exit": bool(exits.any()),
        "band_exit_share_pct": 100.0 * float(exits.mean()),
        "gap_min_mm": 1e3 * float(trace.gap_min.min()),
        "contact_events": onsets,
    }


def _reduction(value: float, reference: float) -> float:
    if value == reference:
        return 0.0  # also a calm axis (0 against 0): no change
    if not (math.isfinite(value) and math.isfinite(reference)) or reference <= 0.0:
        return float("nan")
    return 100.0 * (1.0 - value / reference)


def _combine(rows: Sequence[Mapping[str, Any]], key: str) -> float | int:
    """One metric over episodes (or seeds): the worst for extremes, the sum for counts, else the
    mean; non-finite values (a metric a short run could not give) are left out."""
    values = np.array([r[key] for r in rows], dtype=float)
    finite = values[np.isfinite(values)]
    if finite.size == 0:
        return float("nan")
    if key in WORST_KEYS:
        return float(finite.max())
    if key in LOWEST_KEYS:
        return float(finite.min())
    if key in SUM_KEYS:
        return int(finite.sum())
    return float(finite.mean())


def _aggregate(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {key: _combine(episodes, key) for key in (*SCENARIO_KEYS, *METRIC_KEYS)}
    out["gap_terminations"] = int(sum(ep["gap_terminated"] for ep in episodes))
    out["band_exits"] = int(sum(ep["band_exit"] for ep in episodes))
    return out


def seed_interval(values: Sequence[float], seed: int = 0) -> tuple[float, float, float]:
    """Mean over training seeds and its 95 % percentile-bootstrap interval (rliable's
    ``get_interval_estimates``: resampling the seeds with replacement, BOOTSTRAP_REPS times)."""
    x = np.asarray(values, dtype=float)
    if x.size < 2 or not np.all(np.isfinite(x)):
        return float(np.mean(x)), float("nan"), float("nan")
    from rliable import library as rly  # on use: it imports arch and pandas (seconds)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)  # arch's RandomState deprecation
        point, interval = rly.get_interval_estimates(
            {"x": x[:, None]},
            lambda m: np.array([np.mean(m)]),
            reps=BOOTSTRAP_REPS,
            random_state=np.random.RandomState(seed),
        )
    return float(point["x"][0]), float(interval["x"][0, 0]), float(interval["x"][1, 0])


def group_rows(rows: Sequence[dict[str, Any]], specs: Sequence[ControllerSpec]) -> list[dict]:
    """One row per (grouped controller, scenario): the mean over its training seeds of their
    rows (counts summed, extremes the worst), with 95 % bootstrap intervals over the seeds of
    the Wk-RMS and its reduction against passive."""
    groups: dict[str, list[str]] = {}
    for spec in specs:
        if spec.group is not None:
            groups.setdefault(spec.group, []).append(spec.name)
    out: list[dict[str, Any]] = []
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    for group, names in groups.items():
        for sc in scenarios:
            members = [r for r in rows if r["scenario"] == sc and r["controller"] in names]
            if not members:
                continue
            row: dict[str, Any] = {
                "controller": group,
                "scenario": sc,
                "case": members[0]["case"],
                "episodes": members[0]["episodes"],
                "seeds": members[0]["seeds"],
                "training_seeds": len(members),
            }
            for key in (*SCENARIO_KEYS, *METRIC_KEYS, *REDUCTION_KEYS):
                row[key] = _combine(members, key)
            for key in ("gap_terminations", "band_exits", "passive_gap_terminations"):
                row[key] = int(sum(m.get(key, 0) for m in members))
            if row["passive_gap_terminations"]:
                row["passive_gap_terminations"] = members[0]["passive_gap_terminations"]
            row["episodes"] = sum(m["episodes"] for m in members)
            for key in ("cabin_vertical_awk", "vertical_awk_reduction_pct"):
                _, lo, hi = seed_interval([m[key] for m in members])
                row[f"{key}_ci95"] = [lo, hi]
            out.append(row)
    return out


# -- one controller on one scenario -------------------------------------------------------------


def _env_kwargs(
    base: Mapping[str, Any], spec: ControllerSpec, scenario: Scenario
) -> dict[str, Any]:
    kwargs = {**base, **spec.env_kwargs, **scenario.env_kwargs()}
    if "estimator_settle_s" in base:  # how every crossing starts: the same for every controller
        kwargs["estimator_settle_s"] = base["estimator_settle_s"]
    return {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}


_Episode = tuple[int, Trace, dict[str, float]]
"""One episode's seed, records and reset info (:func:`run_episode`)."""


def _run_episodes(
    spec: ControllerSpec, sc: Scenario, base: Mapping[str, Any], seeds: Sequence[int]
) -> list[_Episode]:
    """One controller's episodes on one scenario, in one environment."""
    env = MaglevBridgeEnv(on_bridge=sc.on_bridge, **_env_kwargs(base, spec, sc))
    ctrl = _build(spec, env)
    eps = []
    for s in seeds:
        trace, values = run_episode(env, ctrl, s, sc.reset_options())
        eps.append((s, trace, values))
    return eps


def _episode_rows(
    spec: ControllerSpec,
    sc: Scenario,
    eps: Sequence[_Episode],
    passive_eps: dict[int, dict[str, Any]],
) -> list[dict[str, Any]]:
    """One row per episode, with its reductions against the passive episode of the same seed.

    The passive controller's rows are recorded in ``passive_eps`` (its own reference).
    """
    mine = []
    for s, trace, values in eps:
        ep = {
            "controller": spec.name,
            "scenario": sc.name,
            "case": sc.case,
            "seed": s,
            **values,
            **episode_metrics(trace),
        }
        if spec.name == "passive":
            passive_eps[s] = ep
        ref = passive_eps.get(s)
        ep["vertical_awk_reduction_pct"] = _reduction(
            ep["cabin_vertical_awk"], ref["cabin_vertical_awk"] if ref else math.nan
        )
        ep["lateral_awd_reduction_pct"] = _reduction(
            ep["cabin_lateral_awd"], ref["cabin_lateral_awd"] if ref else math.nan
        )
        mine.append(ep)
    return mine


def _controller_row(
    spec: ControllerSpec,
    sc: Scenario,
    seeds: Sequence[int],
    mine: list[dict[str, Any]],
    passive_row: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The mean row of one controller on one scenario, with its reductions against passive."""
    row = {
        "controller": spec.name,
        "scenario": sc.name,
        "case": sc.case,
        "episodes": len(mine),
        "seeds": seeds,
        **_aggregate(mine),
    }
    ref_row = row if spec.name == "passive" else (passive_row or {})
    row["vertical_awk_reduction_pct"] = _reduction(
        row["cabin_vertical_awk"], ref_row.get("cabin_vertical_awk", math.nan)
    )
    row["lateral_awd_reduction_pct"] = _reduction(
        row["cabin_lateral_awd"], ref_row.get("cabin_lateral_awd", math.nan)
    )
    # A reduction against a passive part run compares unequal records: flag it.
    row["passive_gap_terminations"] = ref_row.get("gap_terminations", 0)
    return row


def _build(spec: ControllerSpec, env: MaglevBridgeEnv) -> Controller:
    try:
        ctrl = spec.make(env.task.config)
    except ControllerUnavailable:
        raise
    except Exception as exc:
        raise ControllerUnavailable(f"cannot be built: {type(exc).__name__}: {exc}") from exc
    model = getattr(ctrl, "model", None)
    space = getattr(model, "observation_space", None)
    expected = env.observation_space.shape
    if space is not None and space.shape != expected:
        raise ControllerUnavailable(
            f"its model takes observations of shape {space.shape}, the environment with "
            f"{spec.env_kwargs or 'default options'} gives {expected}"
        )
    return ctrl
