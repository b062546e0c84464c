"""A wind-scheduled controller: one expert per wind regime, trained side by side, blended on board.

    python train.py --schedule agents/schedules/wind.yml --seed 0 --out runs/scheduled_seed0

A *plan* (YAML) names the hyperparameter file and environment of the experts, the changes that
make each one (``set``: train.py's ``--set`` keys, e.g. the training winds and the evaluation
crossings) and the wind each is for (``anchor_ms``). Every expert is an ordinary train.py run,
in ``OUT/experts/NAME``; they train in parallel worker processes (``jobs``, one thread each), so
two experts on two cores take about the time of one. ``OUT/schedule.yml`` then records the
schedule, the experts' folders and the plan; the benchmark (``NAME=OUT``) and
``benchmark_run`` read it and run the experts blended by the estimated mean crosswind
(:mod:`maglev_env.control.schedule`), behind the experts' shield when they were trained behind
one.
"""

from __future__ import annotations

import copy
import multiprocessing
import time
from collections.abc import Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from maglev_env.control.schedule import ScheduleSpec
from maglev_env.control.shield import ShieldSpec
from maglev_env.fileio import atomic_write_text, write_marker

from ._benchmark_specs import CONTROLLER_ENV_KEYS

SCHEDULE_FILE = "schedule.yml"
SCHEDULE_FORMAT = 1
SCHEDULED_KIND = "scheduled"  # the marker kind of a scheduled run folder
EXPERTS_DIR = "experts"
PLAN_KEYS = ("env_id", "config", "algo", "schedule", "experts", "total_timesteps", "scenarios")
EXPERT_KEYS = ("name", "anchor_ms", "set")


@dataclass(frozen=True)
class Expert:
    """One expert of a plan: its name (folder), anchor wind (m/s) and train.py overrides."""

    name: str
    anchor_ms: float
    overrides: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    """A checked plan (module docstring)."""

    path: Path
    env_id: str
    config: Path | None
    algo: str
    schedule: ScheduleSpec
    experts: tuple[Expert, ...]
    total_timesteps: int | None = None
    scenarios: str | None = None  # the benchmark after training (default: every expert's eval)
    text: str = ""


def load_plan(path: str | Path) -> Plan:
    """Read and check a plan; ValueError (naming the key) or FileNotFoundError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"schedule plan {path} does not exist")
    text = path.read_text()
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"schedule plan {path} is not YAML: {exc}") from None
    if not isinstance(data, Mapping):
        raise ValueError(f"schedule plan {path} must be a mapping")
    unknown = set(data) - set(PLAN_KEYS)
    if unknown:
        raise ValueError(f"schedule plan {path}: unknown key(s) {sorted(unknown)}")
    for key in ("env_id", "experts"):
        if key not in data:
            raise ValueError(f"schedule plan {path}: missing key {key!r}")
    experts_raw = data["experts"]
    if not isinstance(experts_raw, list) or len(experts_raw) < 2:
        raise ValueError(f"schedule plan {path}: experts must be a list of at least two")
    experts = []
    for k, item in enumerate(experts_raw):
        if not isinstance(item, Mapping) or "name" not in item or "anchor_ms" not in item:
            raise ValueError(
                f"schedule plan {path}: experts[{k}] must be a mapping with name and anchor_ms"
            )
        bad = set(item) - set(EXPERT_KEYS)
        if bad:
            raise ValueError(f"schedule plan {path}: experts[{k}] has unknown key(s) {sorted(bad)}")
        name = item["name"]
        if not isinstance(name, str) or not name.isidentifier():
            raise ValueError(
                f"schedule plan {path}: experts[{k}].name must be an identifier (a folder "
                f"name), got {name!r}"
            )
        overrides = item.get("set") or {}
        if not isinstance(overrides, Mapping):
            raise ValueError(f"schedule plan {path}: experts[{k}].set must be a mapping")
        experts.append(Expert(name, item["anchor_ms"], dict(overrides)))
    if len({e.name for e in experts}) != len(experts):
        raise ValueError(f"schedule plan {path}: expert names must differ")
    raw_schedule = dict(data.get("schedule") or {})
    raw_schedule["anchors_ms"] = [e.anchor_ms for e in experts]
    try:
        schedule = ScheduleSpec.parse(raw_schedule)
    except ValueError as exc:
        raise ValueError(f"schedule plan {path}: {exc}") from None
    steps = data.get("total_timesteps")
    if steps is not None and (not isinstance(steps, int) or isinstance(steps, bool) or steps < 1):
        raise ValueError(f"schedule plan {path}: total_timesteps must be an integer >= 1")
    config = data.get("config")
    scenarios = data.get("scenarios")
    if scenarios is not None and not isinstance(scenarios, str):
        raise ValueError(f"schedule plan {path}: scenarios must be a string")
    return Plan(
        path=path,
        env_id=str(data["env_id"]),
        config=Path(config) if config is not None else None,
        algo=str(data.get("algo", "ppo")),
        schedule=schedule,
        experts=tuple(experts),
        total_timesteps=steps,
        scenarios=scenarios,
        text=text,
    )


def expert_args(plan: Plan, expert: Expert, base: Any, out: Path) -> Any:
    """The TrainArgs of one expert: ``base`` (the command line's) with the plan's environment,
    hyperparameter file and the expert's overrides after the command line's ``--set``."""
    overrides = {**base.overrides, **expert.overrides}
    steps = base.total_timesteps if base.total_timesteps is not None else plan.total_timesteps
    return replace(
        base,
        algo=plan.algo,
        env_id=plan.env_id,
        config=plan.config,
        total_timesteps=steps,
        out=out / EXPERTS_DIR / expert.name,
        overwrite=False,
        progress_bar=False,
        overrides=overrides,
    )


def _shared(cfgs: list[dict[str, Any]], names: list[str]) -> None:
    """Experts must share their sensing and actuation (the benchmark's controller options: one
    observation, one actuator layout) and run behind one shield (or none)."""
    first = cfgs[0]
    for name, cfg in zip(names[1:], cfgs[1:], strict=True):
        for key in CONTROLLER_ENV_KEYS:
            a, b = first["env_kwargs"].get(key), cfg["env_kwargs"].get(key)
            if a != b:
                raise ValueError(
                    f"experts {names[0]!r} and {name!r} differ in env_kwargs.{key} ({a!r} and "
                    f"{b!r}): the experts of a schedule must share their observation"
                )
        if ShieldSpec.parse(first.get("shield")) != ShieldSpec.parse(cfg.get("shield")):
            raise ValueError(
                f"experts {names[0]!r} and {name!r} differ in their shield: a schedule runs "
                f"behind one shield or none"
            )
        if first.get("base") is not None or cfg.get("base") is not None:
            raise ValueError("the experts of a schedule must not be residual policies (base)")


def check_plan(plan: Plan, base: Any, out: Path) -> list[Any]:
    """Every expert's TrainArgs, each resolved (checked) as train.py would; writes nothing."""
    from .training import resolve

    args = [expert_args(plan, e, base, out) for e in plan.experts]
    cfgs = []
    for expert, a in zip(plan.experts, args, strict=True):
        try:
            cfgs.append(resolve(a))
        except (ValueError, FileNotFoundError) as exc:
            raise ValueError(f"expert {expert.name!r}: {exc}") from None
    _shared(cfgs, [e.name for e in plan.experts])
    if cfgs[0]["env_kwargs"].get("observation") != "estimate":
        raise ValueError(
            "the experts of a schedule must use observation='estimate' (the schedule reads "
            "the estimated wind moment)"
        )
    return args


def default_out(plan: Plan, seed: int) -> Path:
    return Path("runs") / f"scheduled_{plan.path.stem}_seed{seed}"


def _train_one(args: Any) -> str:
    from .training import train

    return str(train(args))


def train_scheduled(plan_path: str | Path, base: Any, jobs: int = 2) -> Path:
    """Train the experts of the plan in ``base.out`` (train.py's arguments: seed, threads,
    ``--set``, ``--total-timesteps``), ``jobs`` at a time, and write ``schedule.yml``.

    The folder must be new or empty (a scheduled folder holds run folders, which
    ``--overwrite`` does not replace). Returns the folder.
    """
    from .training import check_out

    plan = load_plan(plan_path)
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    out = Path(base.out) if base.out is not None else default_out(plan, base.seed)
    if base.overwrite:
        raise ValueError(
            "--overwrite does not apply to a scheduled run (its folder holds one run folder "
            "per expert): remove the folder yourself or choose another --out"
        )
    check_out(out, False)  # train.py's checks of a new run folder: protected, writable
    args = check_plan(plan, base, out)
    out.mkdir(parents=True, exist_ok=True)
    write_marker(out, SCHEDULED_KIND, tool="train.py --schedule")
    start = time.perf_counter()
    print(
        f"training {len(args)} experts ({', '.join(e.name for e in plan.experts)}) in {out}, "
        f"{min(jobs, len(args))} at a time",
        flush=True,
    )
    if jobs == 1:
        for a in args:
            _train_one(a)
    else:
        # Fresh interpreters: the workers set their own thread counts (train.py --threads).
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=min(jobs, len(args)), mp_context=ctx) as pool:
            for done in pool.map(_train_one, args):
                print(f"expert done: {done}", flush=True)
    record = {
        "format": SCHEDULE_FORMAT,
        "env_id": plan.env_id,
        "seed": base.seed,
        "schedule": plan.schedule.as_dict(),
        "experts": [
            {"name": e.name, "anchor_ms": float(e.anchor_ms), "path": f"{EXPERTS_DIR}/{e.name}"}
            for e in plan.experts
        ],
        "scenarios": plan.scenarios,
        # What the command line set over the plan, for every expert.
        "command_line": {
            "overrides": copy.deepcopy(base.overrides),
            "env_kwargs": copy.deepcopy(base.env_kwargs),
            "total_timesteps": base.total_timesteps,
            "n_envs": base.n_envs,
            "threads": base.threads,
            "jobs": jobs,
        },
        "wall_time_s": time.perf_counter() - start,
        "plan_file": str(plan.path),
        "plan": yaml.safe_load(plan.text),
    }
    atomic_write_text(out / SCHEDULE_FILE, yaml.safe_dump(record, sort_keys=False))
    return out


def read_schedule(folder: str | Path) -> tuple[ScheduleSpec, list[tuple[str, Path]], dict]:
    """(schedule, [(expert name, run folder)] in anchor order, the record) of a scheduled run
    folder; ValueError for a missing or malformed ``schedule.yml``."""
    folder = Path(folder)
    path = folder / SCHEDULE_FILE
    if not path.is_file():
        raise ValueError(f"{folder} has no {SCHEDULE_FILE}")
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, Mapping) or data.get("format") != SCHEDULE_FORMAT:
        raise ValueError(f"{path}: not a schedule record of format {SCHEDULE_FORMAT}")
    experts = data.get("experts")
    if not isinstance(experts, list) or len(experts) < 2:
        raise ValueError(f"{path}: experts must list at least two run folders")
    runs = []
    for item in experts:
        if not isinstance(item, Mapping) or "path" not in item or "name" not in item:
            raise ValueError(f"{path}: each expert needs a name and a path")
        rel = Path(str(item["path"]))
        if rel.is_absolute() or ".." in rel.parts:
            raise ValueError(f"{path}: expert path {rel} must lie inside {folder}")
        runs.append((str(item["name"]), folder / rel))
    schedule = dict(data.get("schedule") or {})
    schedule["anchors_ms"] = [item.get("anchor_ms") for item in experts]
    try:
        spec = ScheduleSpec.parse(schedule)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    return spec, runs, dict(data)
