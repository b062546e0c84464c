"""Scenarios and controller specs of the benchmark (:mod:`agents.benchmark`).

The constants and errors every part of the benchmark shares, :class:`Scenario` and
``--scenarios``, :class:`ControllerSpec`, the built-in controllers, saved Stable-Baselines3
models (with their residual base and shield) and ``--controllers``.
"""

from __future__ import annotations

import glob
import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from maglev_env.control.residual import Controller, ResidualController, make_base
from maglev_env.control.schedule import ScheduledController, ScheduleSpec, WindSchedule
from maglev_env.control.shield import Shield, ShieldedController, ShieldSpec
from maglev_env.task import TaskConfig

from ..controllers import ChannelSelect, PassiveController, SB3Controller, channels_of
from ..runfolder import (
    CONTROLLER_ENV_KEYS,
    SCHEDULE_FILE,
    RunFolderError,
    find_model,
    read_mapping,
    read_schedule,
)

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
REDUCTION_KEYS = ("vertical_awk_reduction_pct", "lateral_awd_reduction_pct")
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
        _lazy_class("maglev_env.control.skyhook", "SkyhookController"),
        {"observation": "sensors"},
        "maglev_env.control.skyhook.SkyhookController, sensors",
    ),
    "lqr": lambda: ControllerSpec(
        "lqr",
        _lazy_class("maglev_env.control.lqr", "LQGController"),
        {"observation": "sensors"},
        "maglev_env.control.lqr.LQGController (LQR with an observer), sensors",
    ),
    "lqr-full": lambda: ControllerSpec(
        "lqr-full",
        _lazy_class("maglev_env.control.lqr", "LQRController"),
        {"observation": "full"},
        "maglev_env.control.lqr.LQRController, full state",
    ),
    "lqg-scheduled": lambda: ControllerSpec(
        "lqg-scheduled",
        _lazy_class("maglev_env.control.lqg_schedule", "ScheduledLQG"),
        {"observation": "estimate"},
        "maglev_env.control.lqg_schedule.ScheduledLQG (LQG designs by speed and estimated "
        "crosswind), estimate",
    ),
    "lqg-deck": lambda: ControllerSpec(
        "lqg-deck",
        _lazy_class("maglev_env.control.deck_lqg", "DeckSignalLQG"),
        {"observation": "estimate", "deck_observer": True},
        "maglev_env.control.deck_lqg.DeckSignalLQG (LQG measuring the deck observer's "
        "signal), estimate with the deck observer",
    ),
}


def _load_yaml(path: Path) -> dict[str, Any]:
    """A run-folder file that must hold a mapping (agents.runfolder's reader)."""
    try:
        return read_mapping(path)
    except RunFolderError as exc:
        raise BenchmarkError(str(exc)) from None


def resolve_model(path: str | Path) -> tuple[Path, Path | None, Path | None]:
    """(model .zip, observation normaliser or None, config.yml or None) of a run folder or
    model file (:func:`agents.runfolder.find_model`: a checkpoint in ``RUN/checkpoints/`` takes
    RUN's config.yml and the normaliser saved with it). The normaliser is the plain-array
    ``vecnormalize.npz`` when there is one (what :class:`~agents.controllers.SB3Controller`
    reads, never a pickle), else SB3's ``vecnormalize.pkl``."""
    try:
        files = find_model(path)
    except RunFolderError as exc:
        raise BenchmarkError(str(exc)) from None
    return files.model, files.normaliser, files.config_path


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
    """A saved SB3 model as a controller, in the environment its run was trained with: its
    run's config.yml (read and checked by agents.runfolder) gives the observation and control
    options, the residual base and the shield; a config that needs a normaliser that is not
    there is an error."""
    try:
        files = find_model(path)
    except RunFolderError as exc:
        raise BenchmarkError(str(exc)) from None
    model, vecnorm, cfg = files.model, files.normaliser, files.config
    env_kwargs: dict[str, Any] = {}
    algo = base = shield = None
    scale = 1.0
    if cfg is not None:
        run_kwargs = cfg.env_kwargs
        env_kwargs = {k: run_kwargs[k] for k in CONTROLLER_ENV_KEYS if k in run_kwargs}
        algo, base, scale, shield = cfg.algo, cfg.base, cfg.residual_scale, cfg.shield
    desc = f"{model}" + (f" + {vecnorm.name}" if vecnorm else " (no VecNormalize)")
    if files.checkpoint:
        desc += f", a checkpoint of {files.run}"
    if cfg is None:
        desc += " (no config.yml: run as a plain policy, without a base or shield)"
    if base is not None:
        desc += f", residual x{scale:g} on {base}"
    if shield is not None:
        desc += f", trained with the {shield.guard} shield (band {shield.band})"
    factory = _SB3Factory(name, model, vecnorm, algo, base, scale, shield)
    factory.load()  # now: a model that cannot be loaded is an error, not a missing row
    return ControllerSpec(name, factory, env_kwargs, desc)


def scheduled_spec(name: str, folder: str | Path, only: str | None = None) -> ControllerSpec:
    """A scheduled run folder (``schedule.yml``, :mod:`agents.scheduled`): its experts blended
    by the estimated mean crosswind, behind the shield they were trained with; with ``only``
    (``FOLDER#EXPERT`` on the command line) that one expert alone as the schedule runs it: on
    its route, with its fade and its shield (not its speed gate: alone, it has no expert to
    hand its share to, so it acts at every speed)."""
    try:
        schedule, runs, record = read_schedule(folder)
    except (RunFolderError, OSError) as exc:
        raise BenchmarkError(str(exc)) from None
    if only is not None:
        names = [n for n, _ in runs]
        if only not in names:
            raise BenchmarkError(f"{folder} has no expert {only!r} (it has {names})")
        k = names.index(only)
        schedule = ScheduleSpec(
            (schedule.anchors_ms[k],),
            schedule.tau_s,
            (None if schedule.routes is None else schedule.routes[k],),
            None if schedule.fades_ms is None else (schedule.fades_ms[k],),
        )
        runs = [runs[k]]
    experts = [sb3_spec(f"{name}/{expert}", run) for expert, run in runs]
    # Experts may differ in the deck observer's channels only: the environment gives them,
    # and an expert trained without them gets its own channels (ChannelSelect).
    deck = any(e.env_kwargs.get("deck_observer", False) for e in experts)
    envs = {
        repr(sorted((k, v) for k, v in e.env_kwargs.items() if k != "deck_observer"))
        for e in experts
    }
    if len(envs) > 1:
        raise BenchmarkError(f"the experts of {folder} differ in their environment options")
    env_kwargs = {**experts[0].env_kwargs, **({"deck_observer": True} if deck else {})}
    # How its crossings start, where the plan says (checked by read_schedule).
    env_kwargs.update(record.get("run_with") or {})
    factories = [e.make for e in experts if isinstance(e.make, _SB3Factory)]
    if len(factories) != len(experts):
        raise BenchmarkError(f"the experts of {folder} must be SB3 models")
    # The experts that act on one route run behind one shield (or none): it filters their
    # blended action. A route schedule's two routes may differ (a residual expert on the
    # bridge without one, say).
    shields = {}
    for on_bridge in (False, True):
        own = {
            repr(factories[i].shield): factories[i].shield for i in schedule.experts_for(on_bridge)
        }
        if len(own) > 1:
            route = "bridge" if on_bridge else "ground"
            raise BenchmarkError(
                f"the experts of {folder} on the {route} route differ in their shield"
            )
        shields[on_bridge] = next(iter(own.values()), None)
    # The experts act unshielded, each on its own base if it is a residual policy.
    bare = [
        _SB3Factory(f.name, f.model, f.vecnorm, f.algo, f.base, f.residual_scale) for f in factories
    ]
    for b, f in zip(bare, factories, strict=True):
        b.controller = f.controller  # loaded once, by sb3_spec

    own_deck = [bool(e.env_kwargs.get("deck_observer", False)) for e in experts]

    def make(config: TaskConfig) -> Controller:
        try:
            wind = WindSchedule(config, schedule)
        except ValueError as exc:
            raise ControllerUnavailable(f"the schedule cannot run: {exc}") from None
        members: list[Controller] = []
        for i in schedule.experts_for(config.on_bridge):
            if config.deck_observer and not own_deck[i]:
                # Built for the observation it was trained on (a residual's base too).
                own = replace(config, deck_observer=False)
                members.append(ChannelSelect(bare[i](own), channels_of(config, own)))
            else:
                members.append(bare[i](config))
        ctrl: Controller = ScheduledController(members, wind, name=name)
        shield = shields[config.on_bridge]
        if shield is not None:
            ctrl = ShieldedController(ctrl, Shield(config, shield), name=name)
        return ctrl

    routes = schedule.routes or (None,) * len(runs)
    anchors = ", ".join(
        f"{e} at {a:g} m/s" + (f" ({r})" if r else "")
        for (e, _), a, r in zip(runs, schedule.anchors_ms, routes, strict=True)
    )
    desc = f"{folder}: experts {anchors}, blended by the estimated mean crosswind"
    for on_bridge, shield in shields.items():
        if shield is not None:
            where = (
                "" if schedule.routes is None else f" on the {'bridge' if on_bridge else 'ground'}"
            )
            desc += f", trained with the {shield.guard} shield (band {shield.band}){where}"
            if schedule.routes is None:
                break
    return ControllerSpec(name, make, env_kwargs, desc)


def model_spec(name: str, path: str | Path) -> ControllerSpec:
    """A run folder or model file: a scheduled run folder (``FOLDER#EXPERT``: one of its
    experts alone, as the schedule runs it) or one SB3 model."""
    folder, _, expert = str(path).partition("#")
    if Path(folder).is_dir() and (Path(folder) / SCHEDULE_FILE).is_file():
        return scheduled_spec(name, folder, expert or None)
    if expert:
        raise BenchmarkError(f"{path}: #EXPERT needs a scheduled run folder (with {SCHEDULE_FILE})")
    return sb3_spec(name, path)


PATTERN_PREFIX = "glob:"
_PATTERN_CHARS = "*?["


def _model_paths(text: str) -> list[str]:
    """``PATH``, ``PATH1+PATH2+...``, each taken as it is written, or ``glob:PATTERN`` (a
    pattern, asked for: its matches, sorted). A path that does not exist and holds a pattern
    character is refused with the way to ask for the pattern: it never silently matches
    another run."""
    paths: list[str] = []
    for part in (p.strip() for p in text.split("+")):
        if not part or part == PATTERN_PREFIX:
            raise BenchmarkError(f"empty model path in {text!r}")
        if part.startswith(PATTERN_PREFIX):
            pattern = part[len(PATTERN_PREFIX) :]
            found = sorted(glob.glob(pattern))
            if not found:
                raise BenchmarkError(f"no model path matches the pattern {pattern!r}")
            paths.extend(found)
        elif not Path(part).exists() and any(c in part for c in _PATTERN_CHARS):
            raise BenchmarkError(
                f"model path {part!r} does not exist; paths are taken as written: for a "
                f"pattern write {PATTERN_PREFIX}{part}"
            )
        else:
            paths.append(part)
    return paths


def seed_specs(name: str, paths: Sequence[str | Path]) -> list[ControllerSpec]:
    """One spec per training seed of a configuration, named ``NAME/sK`` (K: the run's seed in
    its config.yml, else its position), grouped under ``name``."""
    specs = []
    for k, path in enumerate(paths):
        folder = str(path).partition("#")[0]  # FOLDER#EXPERT: the schedule's seed
        try:
            if (Path(folder) / SCHEDULE_FILE).is_file():
                seed = read_schedule(folder)[2].get("seed")
            else:
                cfg = find_model(path).config
                seed = cfg.seed if cfg is not None else None
        except RunFolderError as exc:
            raise BenchmarkError(str(exc)) from None
        member = model_spec(f"{name}/s{k if seed is None else seed}", path)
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
            spec = model_spec(name, paths[0])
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
