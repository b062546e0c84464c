"""Benchmark of suspension controllers on held-out crossings: comfort, gap safety and effort.

    python -m agents.benchmark --controllers passive,skyhook,lqr,ppo=runs/ppo_maglevbridge_seed0
    python -m agents.benchmark --controllers passive,sac=runs/sac/best_model.zip \\
        --scenarios bridge:100:20,ground:80:0 --episodes 3 --json

Controllers (``--controllers``, comma separated):

- ``passive``: zero modulation (the passive EMS of the paper); always run, as the reference of
  the reductions, even when not listed;
- ``skyhook``: ``agents.skyhook.SkyhookController`` on the sensors observation;
- ``lqr``: ``agents.lqr.LQGController`` (observer on the sensors observation);
- ``lqr-full``: ``agents.lqr.LQRController`` on ``observation="full"`` (full state);
- ``NAME=PATH``: a Stable-Baselines3 model. PATH is a run folder of ``train.py`` (its
  best_model.zip, else final_model.zip, else interrupted_model.zip, with vecnormalize.pkl) or a
  model .zip (vecnormalize.pkl and config.yml are taken from its folder when there). The
  control and observation options of the run's ``env_kwargs`` in config.yml (control,
  observation, sensor_noise_std, history, force_limit_fraction, control_dt) make its
  environment; everything else about the crossing is the benchmark's. Several training seeds
  of one configuration: ``NAME=PATH1+PATH2+...`` or a glob (``NAME=runs/ppo_seed*``); each
  model runs as ``NAME/sK`` (K its training seed) and the row ``NAME`` holds the mean over
  them, with a 95 % bootstrap interval over the seeds of the Wk-RMS and of its reduction
  (``rliable``'s percentile bootstrap, 5000 resamples).

Skyhook and LQR are imported when first used; a controller that cannot be imported or built
(or whose model does not fit the environment) is reported as unavailable and the others run.

Scenarios (``--scenarios``, ``case:km/h:m/s[:load]``, a value may be a range ``lo-hi`` drawn per
episode from its seed). The default set runs four conditions on the suspension bridge and on
rigid ground alike, so the bridge's share of the motion shows, spanning 60-140 km/h and
0-30 m/s of mean wind:

- ``100:20``: the headline (``bridge:100:20`` is the paper's bridge case and the training
  evaluation scenario);
- ``60:0``: slow and calm (roughness and the bridge's own response only);
- ``140:10``: fast in moderate wind;
- ``100:30``: the strongest wind the wind model allows (the passive EMS leaves the gap band
  within the first control steps: a gap-holding test more than a comfort one).

The first scenario listed is the headline one (time histories). Every controller runs every
scenario on the same seeds S, S + 1, ... (default S = 1_000_000: training uses seeds below
100_000, its evaluation seed + 10_000, so these crossings are held out): the same roughness
profile, wind field, speed, wind speed and payload. Each controller gets its own environment
(its observation and control options) built with the same scenario values, so the seeded
generator, which draws any scenario range before the fields, gives every one the same
crossing. Each episode is ``reset(seed=..., options={...})`` and runs to the end of the route:
the environments are made with ``terminate_on_band_exit=False``, so a gap leaving its safe band
is recorded, not a reason to stop, and every controller is measured on the same whole crossing
(reductions against passive always compare identical stretches). ``run_past_band_exit=False``
restores the training rule (the episode ends at the exit; its metrics cover the part run).

Metrics, per episode, from per-control-step records (fs = 1 / control_dt, 100 Hz by default):

- cabin accelerations: the mean acceleration over each control step of the cabin centre of
  gravity, (v_end - v_start) / control_dt, which is the signal the reward's comfort filters see
  (exact, and anti-aliased against the physics rate); ``cabin_vertical_awk`` (ISO 2631-1 Wk)
  and ``cabin_lateral_awd`` (Wd) weighted r.m.s., ``sperling_vertical``, ``sperling_lateral``
  (0.5 .. min(30 Hz, fs/2)), unweighted peaks ``cabin_vertical_peak``, ``cabin_lateral_peak``
  (m/s^2) via :func:`maglev_env.metrics.ride_summary` (null for runs under 8 control steps);
- ``gap_deviation_max_mm``: largest |gap - nominal| of any magnet; ``gap_min_mm``: the smallest
  vertical magnet gap (nominal 10 mm; 0 or below is magnet contact in the linearised model);
  ``band_exit``: whether a gap left its safe band, ``band_exit_share_pct`` the share of the
  crossing's control steps with a gap outside it, ``contact_events`` the number of times a
  magnet gap closed to 0 or below; ``gap_terminated`` and its time when the episode was ended
  by a band exit (``run_past_band_exit=False`` only); ``shield_share_pct``: for a controller
  behind the safety layer (:mod:`maglev_env.control.shield`), the mean share of the guard in
  the applied action over the crossing (null without a shield);
- ``control_force_rms`` and ``control_force_peak`` (N): clipped action x force limit, r.m.s. over
  time and actuators, and the largest |force|;
- ``actuator_power_abs`` and ``actuator_power_positive`` (W): with F_j held over a control step
  and ds_j the change of primary element j's length over the step (magnet motion minus guideway
  motion under it, the mode shapes taken at the mid-step position), P_j = F_j ds_j / control_dt
  is the mean mechanical power of actuator j over the step (its exact work for a rigid
  guideway). ``abs`` is the time mean of sum_j |P_j| (what actuators with no energy recovery
  handle), ``positive`` the time mean of sum_j max(P_j, 0) (the energy put into the vehicle and
  guideway);
- ``episode_return``: the environment's reward summed over the episode.

Aggregated rows (one per controller and scenario) hold the mean over episodes, except the
extremes (``*_peak``, ``gap_deviation_max_mm``, ``gap_min_mm``: worst episode), the counts
``band_exits`` and ``gap_terminations`` (crossings) and ``contact_events`` (sum);
``vertical_awk_reduction_pct`` and ``lateral_awd_reduction_pct`` are 100 (1 - controller /
passive) of those means (positive: quieter than passive); ``passive_gap_terminations`` says
when the reference itself is (partly) a part run.

Outputs in ``--out`` (default benchmark_out/; a non-empty folder needs ``--overwrite``, which
replaces the files named here and leaves others): results.md, results.csv, results.json,
awk_bars.png, psd_vertical.png, timeseries_headline.png. ``--json`` prints the rows to stdout.
"""

from __future__ import annotations

import argparse
import csv
import importlib
import io
import json
import math
import sys
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from maglev_env.arrays import FloatArray
from maglev_env.control.shield import Shield, ShieldedController, ShieldSpec
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.metrics import default_nperseg, one_sided_psd, ride_summary
from maglev_env.task import TaskConfig
from maglev_env.vehicle import HEAVE, SWAY

from .controllers import Controller, PassiveController, SB3Controller
from .residual import ResidualController, check_residual, make_base

DEFAULT_SEED = 1_000_000
DEFAULT_SCENARIOS = (
    "bridge:100:20,bridge:60:0,bridge:140:10,bridge:100:30,"
    "ground:100:20,ground:60:0,ground:140:10,ground:100:30"
)
DEFAULT_OUT = Path("benchmark_out")
CASES = ("bridge", "ground")
SCENARIO_KEYS = ("speed_kmh", "wind_speed", "load")
# Options of a trained run that describe the controller's sensing and actuation; the rest of the
# crossing (route, gap limit, simulator) stays the benchmark's so all controllers see the same.
CONTROLLER_ENV_KEYS = (
    "control",
    "observation",
    "sensor_noise_std",
    "history",
    "force_limit_fraction",
    "control_dt",
)
MODEL_FILES = ("best_model.zip", "final_model.zip", "interrupted_model.zip")
OUTPUT_FILES = (
    "results.md",
    "results.csv",
    "results.json",
    "awk_bars.png",
    "psd_vertical.png",
    "timeseries_headline.png",
)
METRIC_KEYS = (
    "cabin_vertical_awk",
    "cabin_lateral_awd",
    "sperling_vertical",
    "sperling_lateral",
    "cabin_vertical_peak",
    "cabin_lateral_peak",
    "gap_deviation_max_mm",
    "control_force_rms",
    "control_force_peak",
    "actuator_power_abs",
    "actuator_power_positive",
    "episode_return",
    "duration_s",
    "gap_min_mm",
    "band_exit_share_pct",
    "contact_events",
    "shield_share_pct",
)
# Extremes aggregate as the worst episode, everything else as the mean.
WORST_KEYS = (
    "cabin_vertical_peak",
    "cabin_lateral_peak",
    "gap_deviation_max_mm",
    "control_force_peak",
)
LOWEST_KEYS = ("gap_min_mm",)  # the worst episode is the lowest
SUM_KEYS = ("contact_events",)
BOOTSTRAP_REPS = 5000
MIN_RIDE_SAMPLES = 8  # the PSD behind Sperling's index needs at least 8 samples

Range = tuple[float, float]


class BenchmarkError(ValueError):
    """A bad controller, scenario or argument (the command line exits with status 2)."""


class ControllerUnavailable(RuntimeError):
    """A controller that cannot be imported, built or run on a scenario's environment."""


# -- scenarios ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class Scenario:
    """One crossing condition: case, speed (km/h), mean wind (m/s), payload, each fixed or a range.

    Ranges are drawn per episode from the episode's seed, identically for every controller.
    """

    case: str
    speed_kmh: Range
    wind_speed: Range
    load: Range = (0.0, 0.0)

    @property
    def on_bridge(self) -> bool:
        return self.case == "bridge"

    @property
    def name(self) -> str:
        parts = [self.case, _fmt_range(self.speed_kmh), _fmt_range(self.wind_speed)]
        if self.load != (0.0, 0.0):
            parts.append(_fmt_range(self.load))
        return ":".join(parts)

    def env_kwargs(self) -> dict[str, Any]:
        """The environment arguments that fix (or bound) the scenario."""
        return {k: getattr(self, k) for k in SCENARIO_KEYS}

    def reset_options(self) -> dict[str, float]:
        """Reset options for the fixed values (ranges are left to the seeded draw)."""
        return {k: getattr(self, k)[0] for k in SCENARIO_KEYS if _is_fixed(getattr(self, k))}


def _is_fixed(r: Range) -> bool:
    return r[0] == r[1]


def _fmt_range(r: Range) -> str:
    return f"{r[0]:g}" if _is_fixed(r) else f"{r[0]:g}-{r[1]:g}"


def _as_range(value: Any) -> Range:
    if isinstance(value, (list, tuple)):
        lo, hi = value
        return (float(lo), float(hi))
    return (float(value), float(value))


def make_scenario(case: str, speed_kmh: Any, wind_speed: Any, load: Any = 0.0) -> Scenario:
    """A validated :class:`Scenario` (values are numbers or (low, high) pairs)."""
    if case not in CASES:
        raise BenchmarkError(f"scenario case must be one of {CASES}, got {case!r}")
    try:
        sc = Scenario(case, _as_range(speed_kmh), _as_range(wind_speed), _as_range(load))
        TaskConfig(on_bridge=sc.on_bridge, **sc.env_kwargs())
    except (TypeError, ValueError) as exc:
        raise BenchmarkError(f"bad scenario {case}:{speed_kmh}:{wind_speed}: {exc}") from None
    return sc


def parse_scenarios(text: str) -> list[Scenario]:
    """Scenarios from ``case:km/h:m/s[:load],...``, e.g. ``bridge:100:20,ground:60-140:0``."""
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise BenchmarkError("--scenarios is empty")
    out: list[Scenario] = []
    for item in items:
        parts = item.split(":")
        if len(parts) not in (3, 4):
            raise BenchmarkError(
                f"bad scenario {item!r}: expected case:km/h:m/s[:load], e.g. bridge:100:20"
            )
        try:
            values = [_parse_value(p) for p in parts[1:]]
        except ValueError:
            raise BenchmarkError(
                f"bad scenario {item!r}: values must be numbers or ranges lo-hi"
            ) from None
        sc = make_scenario(parts[0], *values)
        if sc in out:
            raise BenchmarkError(f"scenario {sc.name} is listed twice")
        out.append(sc)
    return out


def _parse_value(text: str) -> float | Range:
    if "-" in text.strip()[1:]:
        lo, hi = text.split("-", 1)
        return (float(lo), float(hi))
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(text)
    return value


# -- controllers --------------------------------------------------------------------------------


@dataclass
class ControllerSpec:
    """How to build a controller for a scenario.

    Attributes:
        name: label in the results.
        make: builds the controller from the environment's TaskConfig.
        env_kwargs: the controller's environment options (observation, control, ...).
        description: what it is, for results.md.
        group: for one training seed of several (``NAME=PATH1+PATH2``), the NAME whose row
            holds the mean over the seeds.
    """

    name: str
    make: Callable[[TaskConfig], Controller]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    group: str | None = None


def _lazy_class(module: str, cls: str) -> Callable[[TaskConfig], Controller]:
    def make(config: TaskConfig) -> Controller:
        try:
            factory = getattr(importlib.import_module(module), cls)
        except (ImportError, AttributeError) as exc:
            raise ControllerUnavailable(
                f"cannot import {module}.{cls} ({type(exc).__name__}: {exc})"
            ) from exc
        return factory(config)

    return make


def passive_spec() -> ControllerSpec:
    return ControllerSpec(
        "passive", lambda cfg: PassiveController(cfg.n_actions), {}, "zero modulation (passive EMS)"
    )


BUILTIN: dict[str, Callable[[], ControllerSpec]] = {
    "passive": passive_spec,
    "skyhook": lambda: ControllerSpec(
        "skyhook",
        _lazy_class("agents.skyhook", "SkyhookController"),
        {"observation": "sensors"},
        "agents.skyhook.SkyhookController, sensors",
    ),
    "lqr": lambda: ControllerSpec(
        "lqr",
        _lazy_class("agents.lqr", "LQGController"),
        {"observation": "sensors"},
        "agents.lqr.LQGController (LQR with an observer), sensors",
    ),
    "lqr-full": lambda: ControllerSpec(
        "lqr-full",
        _lazy_class("agents.lqr", "LQRController"),
        {"observation": "full"},
        "agents.lqr.LQRController, full state",
    ),
}


def _load_yaml(path: Path) -> dict[str, Any]:
    import yaml

    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict):
        raise BenchmarkError(f"{path} is not a mapping")
    return data


def resolve_model(path: str | Path) -> tuple[Path, Path | None, Path | None]:
    """(model .zip, observation normaliser or None, config.yml or None) of a run folder or
    model file. The normaliser is the plain-array ``vecnormalize.npz`` when the folder has one
    (what :class:`~agents.controllers.SB3Controller` reads, never a pickle), else SB3's
    ``vecnormalize.pkl``."""
    from .controllers import NORMALISER_FILE

    p = Path(path)
    if p.is_dir():
        model = next((p / f for f in MODEL_FILES if (p / f).is_file()), None)
        if model is None:
            raise BenchmarkError(f"run folder {p} holds none of {', '.join(MODEL_FILES)}")
    elif p.is_file():
        if p.suffix != ".zip":
            raise BenchmarkError(f"model file {p} is not a .zip saved by Stable-Baselines3")
        model = p
    else:
        raise BenchmarkError(f"model path {p} does not exist")
    folder = model.parent
    vecnorm = next(
        (f for f in (folder / NORMALISER_FILE, folder / "vecnormalize.pkl") if f.is_file()), None
    )
    config = folder / "config.yml"
    return model, vecnorm, config if config.is_file() else None


class _SB3Factory:
    """Loads the model on first use; the network does not depend on the scenario."""

    def __init__(
        self,
        name: str,
        model: Path,
        vecnorm: Path | None,
        algo: str | None,
        base: str | None = None,
        residual_scale: float = 1.0,
        shield: ShieldSpec | None = None,
    ) -> None:
        self.name, self.model, self.vecnorm, self.algo = name, model, vecnorm, algo
        self.base, self.residual_scale, self.shield = base, residual_scale, shield
        self.controller: SB3Controller | None = None

    def load(self) -> SB3Controller:
        """The model and its normaliser; BenchmarkError if they cannot be loaded (a benchmark
        that silently dropped the model would report the baselines alone)."""
        if self.controller is None:
            try:
                self.controller = SB3Controller(self.model, self.vecnorm, self.algo, name=self.name)
            except ImportError as exc:
                raise BenchmarkError(
                    f"controller {self.name!r} needs Stable-Baselines3 "
                    f"(pip install 'maglev_env[train]'): {exc}"
                ) from None
            except Exception as exc:  # whatever a corrupt or foreign zip raises
                what = f"{self.model}" + (f" with {self.vecnorm.name}" if self.vecnorm else "")
                raise BenchmarkError(
                    f"controller {self.name!r}: cannot load {what}: "
                    f"{type(exc).__name__}: {' '.join(str(exc).split())}"
                ) from None
        return self.controller

    def __call__(self, config: TaskConfig) -> Controller:
        self.load()
        assert self.controller is not None
        ctrl: Controller = self.controller
        if self.base is not None:
            # The base is built for the scenario (its gains depend on the force limit and layout).
            base = make_base(self.base, config)
            ctrl = ResidualController(self.controller, base, self.residual_scale, name=self.name)
        if self.shield is not None:
            ctrl = ShieldedController(ctrl, Shield(config, self.shield), name=self.name)
        return ctrl


def sb3_spec(name: str, path: str | Path) -> ControllerSpec:
    """A saved SB3 model as a controller, in the environment its run was trained with."""
    model, vecnorm, config = resolve_model(path)
    env_kwargs: dict[str, Any] = {}
    algo = None
    base = None
    scale = 1.0
    shield = None
    if config is not None:
        cfg = _load_yaml(config)
        run_kwargs = cfg.get("env_kwargs") or {}
        env_kwargs = {k: run_kwargs[k] for k in CONTROLLER_ENV_KEYS if k in run_kwargs}
        algo = cfg.get("algo")
        base = cfg.get("base")
        scale = float(cfg.get("residual_scale", 1.0))
        try:
            check_residual(base, scale)
            shield = ShieldSpec.parse(cfg.get("shield"))
        except (TypeError, ValueError) as exc:
            raise BenchmarkError(f"{config}: {exc}") from None
        normalize = cfg.get("normalize")
        # VecNormalize normalises observations unless told norm_obs: false.
        if isinstance(normalize, dict) and normalize.get("norm_obs", True) and vecnorm is None:
            raise BenchmarkError(
                f"{config} says the observations were normalised (normalize: norm_obs true) "
                f"but {model.parent} has neither vecnormalize.npz nor vecnormalize.pkl: the "
                f"model would run on raw observations"
            )
    desc = f"{model}" + (f" + {vecnorm.name}" if vecnorm else " (no VecNormalize)")
    if base is not None:
        desc += f", residual x{scale:g} on {base}"
    if shield is not None:
        desc += f", trained with the {shield.guard} shield (band {shield.band})"
    factory = _SB3Factory(name, model, vecnorm, algo, base, scale, shield)
    factory.load()  # now: a model that cannot be loaded is an error, not a missing row
    return ControllerSpec(name, factory, env_kwargs, desc)


def _model_paths(text: str) -> list[str]:
    """``PATH``, ``PATH1+PATH2+...`` or a glob pattern: the model paths, sorted for a glob."""
    import glob

    paths: list[str] = []
    for part in (p.strip() for p in text.split("+")):
        if not part:
            raise BenchmarkError(f"empty model path in {text!r}")
        if any(c in part for c in "*?["):
            found = sorted(glob.glob(part))
            if not found:
                raise BenchmarkError(f"no model path matches {part!r}")
            paths.extend(found)
        else:
            paths.append(part)
    return paths


def seed_specs(name: str, paths: Sequence[str | Path]) -> list[ControllerSpec]:
    """One spec per training seed of a configuration, named ``NAME/sK`` (K: the run's seed in
    its config.yml, else its position), grouped under ``name``."""
    specs = []
    for k, path in enumerate(paths):
        _, _, config = resolve_model(path)
        seed = _load_yaml(config).get("seed", k) if config is not None else k
        member = sb3_spec(f"{name}/s{seed}", path)
        member.group = name
        specs.append(member)
    env = {repr(sorted(s.env_kwargs.items())) for s in specs}
    if len(env) > 1:
        raise BenchmarkError(f"the runs of {name!r} differ in their environment options")
    return specs


SHIELD_SUFFIX = "+shield"


def shielded_spec(spec: ControllerSpec, shield: ShieldSpec | None = None) -> ControllerSpec:
    """``spec`` behind the safety layer (:mod:`maglev_env.control.shield`, default hand-over),
    named ``NAME+shield``; the shield reads the sensors, so the controller's observation must
    have them."""
    shield = shield or ShieldSpec()

    def make(config: TaskConfig) -> Controller:
        inner = spec.make(config)
        if isinstance(inner, ShieldedController):
            raise ControllerUnavailable("it already runs behind a shield")
        try:
            guard = Shield(config, shield)
        except ValueError as exc:
            raise ControllerUnavailable(f"the shield cannot run: {exc}") from None
        return ShieldedController(inner, guard, name=spec.name + SHIELD_SUFFIX)

    out = ControllerSpec(
        spec.name + SHIELD_SUFFIX,
        make,
        dict(spec.env_kwargs),
        f"{spec.description}, behind the {shield.guard} shield (band {shield.band})",
    )
    if spec.group is not None:
        out.group = spec.group + SHIELD_SUFFIX
    return out


def parse_controllers(text: str) -> list[ControllerSpec]:
    """Controller specs from ``passive,skyhook,lqr,lqr-full,NAME=PATH,...``; a name ending in
    ``+shield`` (``skyhook+shield``, ``ppo+shield=PATH``) runs that controller behind the
    safety layer of :mod:`maglev_env.control.shield`."""
    items = [s.strip() for s in text.split(",") if s.strip()]
    if not items:
        raise BenchmarkError("--controllers is empty")
    specs: list[ControllerSpec] = []
    for item in items:
        head = item.split("=", 1)[0].strip()
        if head.endswith(SHIELD_SUFFIX) and head != SHIELD_SUFFIX:
            rest = item[len(head) :]
            for spec in parse_controllers(head[: -len(SHIELD_SUFFIX)] + rest):
                member = shielded_spec(spec)
                if any(s.name == member.name for s in specs):
                    raise BenchmarkError(f"controller {member.name!r} is listed twice")
                specs.append(member)
            continue
        if "=" in item:
            name, path = (s.strip() for s in item.split("=", 1))
            if not name or not path:
                raise BenchmarkError(f"bad controller {item!r}: expected NAME=PATH")
            if name in BUILTIN:
                raise BenchmarkError(f"controller name {name!r} is reserved for the built-in one")
            paths = _model_paths(path)
            if len(paths) > 1:
                for member in seed_specs(name, paths):
                    if any(s.name == member.name for s in specs):
                        raise BenchmarkError(f"controller {member.name!r} is listed twice")
                    specs.append(member)
                continue
            spec = sb3_spec(name, paths[0])
        elif item in BUILTIN:
            spec = BUILTIN[item]()
        else:
            raise BenchmarkError(
                f"unknown controller {item!r}: use {', '.join(BUILTIN)} or NAME=PATH (SB3 model)"
            )
        if any(s.name == spec.name for s in specs):
            raise BenchmarkError(f"controller {spec.name!r} is listed twice")
        specs.append(spec)
    return specs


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
    import warnings

    x = np.asarray(values, dtype=float)
    if x.size < 2 or not np.all(np.isfinite(x)):
        return float(np.mean(x)), float("nan"), float("nan")
    from rliable import library as rly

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


# -- the benchmark ------------------------------------------------------------------------------


@dataclass
class BenchmarkResult:
    """Rows (controller x scenario means), per-episode rows and what could not be run."""

    rows: list[dict[str, Any]]
    episodes: list[dict[str, Any]]
    unavailable: list[dict[str, str]]
    scenarios: list[Scenario]
    seeds: list[int]
    controllers: list[dict[str, Any]]
    command: str
    runtime_s: float
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    out: Path | None = None
    traces: dict[tuple[str, str], list[Trace]] = field(default_factory=dict, repr=False)

    def markdown_table(self) -> str:
        return markdown_table(self.rows)

    def to_json(self) -> dict[str, Any]:
        return plain(
            {
                "command": self.command,
                "seeds": self.seeds,
                "scenarios": [s.name for s in self.scenarios],
                "headline_scenario": self.scenarios[0].name,
                "controllers": self.controllers,
                "env_kwargs": self.env_kwargs,
                "runtime_s": self.runtime_s,
                "rows": self.rows,
                "episodes": self.episodes,
                "unavailable": self.unavailable,
            }
        )


def _env_kwargs(
    base: Mapping[str, Any], spec: ControllerSpec, scenario: Scenario
) -> dict[str, Any]:
    kwargs = {**base, **spec.env_kwargs, **scenario.env_kwargs()}
    return {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}


def prepare_out(out: Path, overwrite: bool) -> None:
    """Create ``out``; refuse a non-empty folder unless ``overwrite`` (files are replaced)."""
    if out.exists() and not out.is_dir():
        raise BenchmarkError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise BenchmarkError(f"output folder {out} is not empty; pass --overwrite to replace")
    out.mkdir(parents=True, exist_ok=True)


_Episode = tuple[int, Trace, dict[str, float]]
"""One episode's seed, records and reset info (:func:`run_episode`)."""


@dataclass
class _Collected:
    """What the runs of every scenario add up to."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    episodes: list[dict[str, Any]] = field(default_factory=list)
    unavailable: list[dict[str, str]] = field(default_factory=list)
    traces: dict[tuple[str, str], list[Trace]] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)  # import failures hold for every scenario


def benchmark(
    controllers: Sequence[ControllerSpec],
    scenarios: Sequence[Scenario],
    episodes: int = 2,
    seed: int = DEFAULT_SEED,
    out: str | Path | None = None,
    overwrite: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
    figures: bool = True,
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    run_past_band_exit: bool = True,
) -> BenchmarkResult:
    """Run every controller on every scenario for ``episodes`` seeded episodes.

    Args:
        controllers: specs (:func:`parse_controllers`, or custom ones); passive is added first
            when missing, as the reference of the reductions.
        scenarios: the first one is the headline (time-history figure).
        episodes: episodes per controller and scenario, seeds ``seed``, ``seed + 1``, ...
        seed: first seed (default 1_000_000, held out from training).
        out: folder for results.md/.csv/.json and the figures; None writes nothing.
        overwrite: allow a non-empty ``out``.
        env_kwargs: TaskConfig fields for every controller's environment (e.g. ``simulation``
            for another route); the scenario and the controllers' own options take precedence.
        figures: draw the figures (with ``out``).
        command: the command line recorded in results.md.
        log: progress messages (e.g. ``print`` to stderr).
        run_past_band_exit: run every crossing to its end (``terminate_on_band_exit=False``:
            band exits are recorded), so that all controllers cover the same track; False
            ends an episode at its band exit, as in training.
    """
    base = _base_env_kwargs(episodes, scenarios, env_kwargs, run_past_band_exit)
    specs = list(controllers)
    if not any(s.name == "passive" for s in specs):
        specs.insert(0, passive_spec())
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        prepare_out(out_path, overwrite)
    say = log or (lambda _msg: None)
    seeds = [seed + k for k in range(episodes)]
    start = time.perf_counter()
    collected = _Collected()
    for sc in scenarios:
        _run_scenario(sc, specs, base, seeds, collected, say)
    rows = collected.rows + group_rows(collected.rows, specs)
    result = BenchmarkResult(
        rows=rows,
        episodes=collected.episodes,
        unavailable=collected.unavailable,
        scenarios=list(scenarios),
        seeds=seeds,
        controllers=[
            {"name": s.name, "description": s.description, "env_kwargs": s.env_kwargs}
            for s in specs
        ],
        command=command or "agents.benchmark.benchmark(...)",
        runtime_s=time.perf_counter() - start,
        env_kwargs=base,
        out=out_path,
        traces=collected.traces,
    )
    if out_path is not None:
        write_outputs(result, out_path, figures)
    return result


def _base_env_kwargs(
    episodes: int,
    scenarios: Sequence[Scenario],
    env_kwargs: Mapping[str, Any] | None,
    run_past_band_exit: bool,
) -> dict[str, Any]:
    """The checked arguments of :func:`benchmark`: the options every environment gets."""
    if not (isinstance(episodes, int) and episodes >= 1):
        raise BenchmarkError(f"episodes must be an integer >= 1, got {episodes!r}")
    if not scenarios:
        raise BenchmarkError("no scenario given")
    base = dict(env_kwargs or {})
    bad = set(base) & {*SCENARIO_KEYS, "on_bridge"}
    if bad:
        raise BenchmarkError(f"env_kwargs must not set {sorted(bad)}: scenarios set them")
    base.setdefault("terminate_on_band_exit", not run_past_band_exit)
    return base


def _run_scenario(
    sc: Scenario,
    specs: Sequence[ControllerSpec],
    base: Mapping[str, Any],
    seeds: Sequence[int],
    collected: _Collected,
    say: Callable[[str], None],
) -> None:
    """Every controller on one scenario; passive runs first, as the reductions' reference."""
    passive_row: dict[str, Any] | None = None
    passive_eps: dict[int, dict[str, Any]] = {}
    for spec in specs:
        if spec.name in collected.failed:
            collected.unavailable.append(
                {"controller": spec.name, "scenario": sc.name, "error": collected.failed[spec.name]}
            )
            continue
        t0 = time.perf_counter()
        try:
            eps = _run_episodes(spec, sc, base, seeds)
        except ControllerUnavailable as exc:
            msg = str(exc)
            if isinstance(exc.__cause__, (ImportError, AttributeError)):
                collected.failed[spec.name] = msg
            collected.unavailable.append(
                {"controller": spec.name, "scenario": sc.name, "error": msg}
            )
            say(f"{spec.name} unavailable on {sc.name}: {msg}")
            continue
        except Exception as exc:  # a controller's own failure must not lose the others
            if spec.name == "passive":
                raise
            msg = f"{type(exc).__name__}: {exc}"
            collected.unavailable.append(
                {"controller": spec.name, "scenario": sc.name, "error": msg}
            )
            say(f"{spec.name} failed on {sc.name}: {msg}")
            continue
        collected.traces[(spec.name, sc.name)] = [tr for _, tr, _ in eps]
        mine = _episode_rows(spec, sc, eps, passive_eps)
        collected.episodes.extend(mine)
        row = _controller_row(spec, sc, seeds, mine, passive_row)
        if spec.name == "passive":
            passive_row = row
        collected.rows.append(row)
        say(
            f"{spec.name:>10s} {sc.name:<16s} {len(seeds)} ep, "
            f"Wk {row['cabin_vertical_awk']:.4f} m/s^2, "
            f"{row['gap_terminations']} gap term., {time.perf_counter() - t0:.1f} s"
        )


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


# -- outputs ------------------------------------------------------------------------------------


TABLE_COLUMNS = (
    ("scenario", "scenario", "{}"),
    ("controller", "controller", "{}"),
    ("ep.", "episodes", "{}"),
    ("Wk vert. (m/s²)", "cabin_vertical_awk", "{:.4f}"),
    ("red. %", "vertical_awk_reduction_pct", "{:+.1f}"),
    ("Wd lat. (m/s²)", "cabin_lateral_awd", "{:.4f}"),
    ("red. %", "lateral_awd_reduction_pct", "{:+.1f}"),
    ("Sperling V", "sperling_vertical", "{:.2f}"),
    ("Sperling L", "sperling_lateral", "{:.2f}"),
    ("peak V (m/s²)", "cabin_vertical_peak", "{:.3f}"),
    ("peak L (m/s²)", "cabin_lateral_peak", "{:.3f}"),
    ("gap max (mm)", "gap_deviation_max_mm", "{:.2f}"),
    ("min gap (mm)", "gap_min_mm", "{:.2f}"),
    ("band exits", "band_exits", "{}"),
    ("% outside", "band_exit_share_pct", "{:.2f}"),
    ("contacts", "contact_events", "{}"),
    ("shield %", "shield_share_pct", "{:.1f}"),
    ("F rms (kN)", "control_force_rms", "{:.2f}"),
    ("F peak (kN)", "control_force_peak", "{:.2f}"),
    ("P abs (kW)", "actuator_power_abs", "{:.2f}"),
)
KILO_KEYS = ("control_force_rms", "control_force_peak", "actuator_power_abs")
REDUCTION_KEYS = ("vertical_awk_reduction_pct", "lateral_awd_reduction_pct")
CI_KEYS = {"cabin_vertical_awk": "{:.4f}", "vertical_awk_reduction_pct": "{:+.1f}"}


def _cell(row: Mapping[str, Any], key: str, fmt: str) -> str:
    value = row[key]
    if key == "controller" and row["gap_terminations"]:
        return f"{value} †"
    if key == "controller" and row.get("training_seeds"):
        return f"{value} ({row['training_seeds']} seeds)"
    if key in ("gap_terminations", "band_exits"):
        return f"{value}/{row['episodes']}"
    interval = row.get(f"{key}_ci95")
    if interval is not None and all(math.isfinite(v) for v in interval):
        f = CI_KEYS[key]
        return f"{f.format(value)} [{f.format(interval[0])}, {f.format(interval[1])}]"
    if isinstance(value, float):
        if not math.isfinite(value):
            return "-"
        if key in KILO_KEYS:
            value /= 1e3
    text = fmt.format(value)
    partial_reference = row.get("passive_gap_terminations") and row["controller"] != "passive"
    if key in REDUCTION_KEYS and partial_reference:
        return f"{text} ‡"
    return text


def markdown_table(rows: Iterable[Mapping[str, Any]]) -> str:
    """The results table (one line per controller and scenario)."""
    head = [c[0] for c in TABLE_COLUMNS]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(_cell(row, k, f) for _, k, f in TABLE_COLUMNS) + " |")
    return "\n".join(lines)


def _markdown(result: BenchmarkResult) -> str:
    sc = ", ".join(s.name for s in result.scenarios)
    seeds = ", ".join(str(s) for s in result.seeds)
    parts = [
        "# Controller benchmark",
        "",
        f"Command: `{result.command}`",
        "",
        f"Scenarios (case:km/h:m/s): {sc}; headline {result.scenarios[0].name}.",
        "",
        f"Seeds: {seeds} (held out: training uses seeds below 100000). Every controller runs "
        "the same crossings (roughness, wind field) for each seed.",
        "",
        "Controllers:",
        "",
        *[
            f"- {c['name']}: {c['description']}"
            + (f" ({c['env_kwargs']})" if c["env_kwargs"] else "")
            for c in result.controllers
        ],
        "",
        result.markdown_table(),
        "",
        "Wk / Wd: ISO 2631-1 weighted r.m.s. of the cabin centre acceleration (mean over each "
        "control step, sampled at 1 / control_dt); red. %: reduction against passive (positive "
        "is quieter). Means over episodes; peaks, gap max and min gap: worst episode. Band "
        "exits: crossings in which a gap left its safe band (recorded; the crossing runs on); "
        "% outside: share of the control steps with a gap outside it; contacts: times a magnet "
        "gap closed to 0. F: actuator force, "
        "P abs: mean of the summed |force x primary element velocity| over the actuators. "
        "A controller with several training seeds: its row is the mean over the seeds "
        "[95 % bootstrap interval over the seeds]. "
        "† at least one episode ended by a gap leaving its safe band; its metrics cover the "
        "part run. ‡ against a passive reference with such a part run.",
        "",
        f"Runtime {result.runtime_s:.0f} s.",
    ]
    if result.unavailable:
        parts += ["", "Unavailable:", ""]
        parts += [
            f"- {u['controller']} on {u['scenario']}: {u['error']}" for u in result.unavailable
        ]
    return "\n".join(parts) + "\n"


def _csv(rows: Sequence[Mapping[str, Any]]) -> str:
    # Every row's columns, in the order they first come: a controller trained on several
    # seeds has interval columns the single runs beside it lack (left empty there).
    keys = list(dict.fromkeys(k for row in rows for k in row)) or ["controller", "scenario"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {k: ";".join(map(str, v)) if isinstance(v, list) else v for k, v in row.items()}
        )
    return buf.getvalue()


def plain(obj: Any) -> Any:
    """A JSON/YAML-safe copy: mappings and sequences as dicts and lists, numpy scalars as
    numbers, NaN as null (JSON has none: a missing metric), paths as strings, other
    dataclasses (simulator configurations) as their repr."""
    if isinstance(obj, Mapping):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [plain(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "__dataclass_fields__"):
        return repr(obj)
    return obj


def write_outputs(result: BenchmarkResult, out: Path, figures: bool = True) -> None:
    """results.md, results.csv, results.json and (``figures``) the three figures in ``out``.

    Each file is written under a temporary name and renamed over the old one when complete,
    so an interrupted or failing write leaves the previous file, never a truncated one.
    """
    from maglev_env.fileio import atomic_path, atomic_write_text

    atomic_write_text(out / "results.md", _markdown(result))
    atomic_write_text(out / "results.csv", _csv(result.rows))
    atomic_write_text(out / "results.json", json.dumps(result.to_json(), indent=2) + "\n")
    if figures and result.rows:
        for plot, name in (
            (plot_bars, "awk_bars.png"),
            (plot_psd, "psd_vertical.png"),
            (plot_timeseries, "timeseries_headline.png"),
        ):
            with atomic_path(out / name) as tmp:
                plot(result, tmp)


def _figure(width: float, height: float) -> Any:
    # A bare Figure renders with Agg and leaves pyplot's global backend alone.
    from matplotlib.figure import Figure

    return Figure(figsize=(width, height))


def _names(result: BenchmarkResult) -> list[str]:
    return list(dict.fromkeys(r["controller"] for r in result.rows))


def plot_bars(result: BenchmarkResult, path: Path) -> None:
    """Wk-weighted r.m.s. cabin vertical acceleration per scenario and controller."""
    names = _names(result)
    scen = [s.name for s in result.scenarios]
    by = {(r["controller"], r["scenario"]): r for r in result.rows}
    fig = _figure(max(6.0, 1.3 * len(scen) + 2.0), 4.0)
    ax = fig.add_subplot()
    width = 0.8 / len(names)
    x = np.arange(len(scen))
    for i, name in enumerate(names):
        vals = [by.get((name, s), {}).get("cabin_vertical_awk", np.nan) for s in scen]
        term = [by.get((name, s), {}).get("gap_terminations", 0) > 0 for s in scen]
        bars = ax.bar(x + (i - (len(names) - 1) / 2) * width, vals, width, label=name)
        for bar, t in zip(bars, term, strict=True):
            if t:
                bar.set_hatch("//")
    ax.set_xticks(x, scen, rotation=20, fontsize=8)
    ax.set_ylabel("Wk-weighted r.m.s. vertical (m/s²)")
    ax.set_title("Cabin vertical comfort (hatched: a gap termination)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _mean_psd(traces: list[Trace]) -> tuple[FloatArray, FloatArray] | None:
    # Segments fit the longest episode; episodes shorter than a segment (early gap
    # terminations) are left out rather than coarsening the resolution of all.
    longest = max(tr.t.size for tr in traces)
    if longest < MIN_RIDE_SAMPLES:
        return None
    fs = traces[0].fs
    nperseg = default_nperseg(longest, fs)
    psds = [
        one_sided_psd(tr.acc[:, HEAVE], fs, nperseg=nperseg)
        for tr in traces
        if tr.t.size >= nperseg
    ]
    return psds[0][0], np.mean([p for _, p in psds], axis=0)


def plot_psd(result: BenchmarkResult, path: Path) -> None:
    """Cabin vertical acceleration PSD (mean over episodes), one panel per scenario."""
    scen = [s.name for s in result.scenarios]
    cols = min(len(scen), 4)
    rows = math.ceil(len(scen) / cols)
    fig = _figure(3.6 * cols, 3.0 * rows)
    names = _names(result)
    for k, s in enumerate(scen):
        ax = fig.add_subplot(rows, cols, k + 1)
        for name in names:
            traces = result.traces.get((name, s))
            psd = _mean_psd(traces) if traces else None
            if psd is None:
                continue
            f, p = psd
            keep = f > 0
            ax.loglog(
                f[keep],
                p[keep],
                lw=2.0 if name == "passive" else 0.9,
                label=name,
                color="k" if name == "passive" else None,
            )
        if not ax.lines:
            ax.text(0.5, 0.5, "no run of 8 steps or more", ha="center", transform=ax.transAxes)
        else:
            top = max(float(np.max(line.get_ydata())) for line in ax.lines)
            ax.set_ylim(top * 1e-7, top * 3.0)  # troughs of the PSD would squash the peaks
            ax.set_xlim(0.1, max(float(np.max(line.get_xdata())) for line in ax.lines))
        ax.set_title(s, fontsize=9)
        ax.set_xlabel("frequency (Hz)", fontsize=8)
        if k % cols == 0:
            ax.set_ylabel("PSD ((m/s²)²/Hz)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, which="both", alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def plot_timeseries(result: BenchmarkResult, path: Path) -> None:
    """Headline scenario, first seed: cabin vertical acceleration, largest gap deviation and
    front-left bogie force of every controller."""
    s = result.scenarios[0].name
    fig = _figure(8.0, 7.0)
    axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    for name in _names(result):
        traces = result.traces.get((name, s))
        if not traces:
            continue
        tr = traces[0]
        label = name + (" (gap termination)" if tr.terminated else "")
        # Passive underneath, wider and black, so a controller that barely acts stays visible.
        style = {"color": "k", "lw": 1.4} if name == "passive" else {"lw": 0.7}
        axes[0].plot(tr.t, tr.acc[:, HEAVE], label=label, **style)
        axes[1].plot(tr.t, 1e3 * tr.gap_max, **style)
        axes[2].plot(tr.t, tr.force[:, 0] / 1e3, **style)
    limits = {tr[0].gap_limit_m for (_, sc), tr in result.traces.items() if sc == s and tr}
    for limit in limits:
        axes[1].axhline(1e3 * limit, color="r", ls="--", lw=0.8)
    axes[0].set_ylabel("cabin vertical (m/s²)")
    axes[1].set_ylabel("max |gap dev.| (mm)")
    axes[2].set_ylabel("force bogie 1 (kN)")
    axes[2].set_xlabel("time (s)")
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"{s}, seed {result.seeds[0]}", fontsize=10)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


# -- a trained run ------------------------------------------------------------------------------


def benchmark_run(
    run_dir: str | Path,
    episodes: int = 3,
    seed: int = DEFAULT_SEED,
    out: str | Path | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> str:
    """Benchmark a train.py run's best (else final) model against passive on its evaluation
    scenario; writes the outputs to ``out`` (default RUN/benchmark, replaced) and returns the
    markdown table."""
    run = Path(run_dir)
    config = run / "config.yml"
    if not config.is_file():
        raise BenchmarkError(f"{run} has no config.yml")
    cfg = _load_yaml(config)
    case = "ground" if str(cfg.get("env_id", "")).startswith("MaglevGround") else "bridge"
    ev = dict(cfg.get("eval_env_kwargs") or cfg.get("env_kwargs") or {})
    defaults = TaskConfig()
    scenario = make_scenario(case, *(ev.get(k, getattr(defaults, k)) for k in SCENARIO_KEYS))
    # The run's evaluation crossing settings (gap limit, reward weights, ...) for every
    # controller; the model's sensing and actuation options come with its spec.
    base = {k: v for k, v in ev.items() if k not in (*SCENARIO_KEYS, *CONTROLLER_ENV_KEYS)}
    base.update(env_kwargs or {})
    spec = sb3_spec(str(cfg.get("algo", "model")), run)
    out_path = Path(out) if out is not None else run / "benchmark"
    result = benchmark(
        [passive_spec(), spec],
        [scenario],
        episodes,
        seed,
        out_path,
        overwrite=True,
        env_kwargs=base,
        command=f"agents.benchmark.benchmark_run({str(run)!r}, episodes={episodes}, seed={seed})",
    )
    head = (
        f"Benchmark on {scenario.name}, seeds {seed}..{seed + episodes - 1} (files in {out_path}):"
    )
    notes = [f"unavailable: {u['controller']}: {u['error']}" for u in result.unavailable]
    return "\n\n".join([head, result.markdown_table(), *notes])


# -- command line -------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="python -m agents.benchmark",
        description="Benchmark suspension controllers against the passive EMS on held-out "
        "crossings (see the module docstring of agents/benchmark.py).",
    )
    p.add_argument(
        "--controllers",
        default="passive,skyhook,lqr",
        help="passive,skyhook,lqr,lqr-full,NAME=PATH (run folder or model .zip); "
        "default passive,skyhook,lqr",
    )
    p.add_argument(
        "--scenarios",
        default="default",
        help=f"case:km/h:m/s[:load],... or 'default' ({DEFAULT_SCENARIOS})",
    )
    p.add_argument("--episodes", type=int, default=2, help="episodes per scenario (default 2)")
    p.add_argument(
        "--seed",
        type=int,
        default=DEFAULT_SEED,
        help=f"first seed (default {DEFAULT_SEED}; training uses seeds < 100000)",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--json", action="store_true", help="print the result rows as JSON")
    p.add_argument("--overwrite", action="store_true", help="write into a non-empty --out")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    prog = "python -m agents.benchmark"
    argv_list = list(sys.argv[1:] if argv is None else argv)
    try:
        if args.episodes < 1:
            raise BenchmarkError(f"--episodes must be >= 1, got {args.episodes}")
        if args.seed < 0:
            raise BenchmarkError(f"--seed must be >= 0, got {args.seed}")
        text = DEFAULT_SCENARIOS if args.scenarios == "default" else args.scenarios
        scenarios = parse_scenarios(text)
        specs = parse_controllers(args.controllers)
        prepare_out(args.out, args.overwrite)
    except BenchmarkError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    if any(isinstance(s.make, _SB3Factory) for s in specs):
        import torch

        torch.set_num_threads(1)  # one observation at a time: threads only add overhead
    try:
        result = benchmark(
            specs,
            scenarios,
            args.episodes,
            args.seed,
            args.out,
            overwrite=True,
            figures=not args.no_figures,
            command=" ".join([prog, *argv_list]),
            log=lambda msg: print(msg, file=sys.stderr),
        )
    except BenchmarkError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. the output folder became unwritable or the disk filled up
        print(f"{prog}: error: writing the results: {exc}", file=sys.stderr)
        return 1
    for u in {u["controller"]: u for u in result.unavailable}.values():
        print(f"{prog}: warning: {u['controller']} unavailable: {u['error']}", file=sys.stderr)
    if args.json:
        print(json.dumps(plain(result.rows), indent=2))
    else:
        print(result.markdown_table())
        print(f"\nfiles in {args.out}/ ({result.runtime_s:.0f} s)")
    # A model that ran in no scenario leaves a table of the baselines alone: a failure.
    ran = {row["controller"] for row in result.rows}
    lost = [s.name for s in specs if isinstance(s.make, _SB3Factory) and s.name not in ran]
    if lost:
        print(f"{prog}: error: {', '.join(lost)} ran in no scenario (see above)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
