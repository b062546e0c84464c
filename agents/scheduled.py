"""A wind-scheduled controller: one expert per wind regime, trained side by side, blended on board.

    python train.py --schedule agents/schedules/wind.yml --seed 0 --out runs/scheduled_seed0

A *plan* (YAML) names the hyperparameter file and environment of the experts, the changes that
make each one (``set``: train.py's ``--set`` keys, e.g. the training winds and the evaluation
crossings; a plan-level ``set`` is every expert's, before the expert's own), the wind each is
for (``anchor_ms``), optionally the environment options the schedule runs with but its experts
do not train with (``run_with``: how a crossing starts, ``estimator_settle_s``; recorded in
``schedule.yml`` and given to every controller of its benchmark), and, optionally, the winds
over which its
action fades to zero above its envelope (``fade_ms: [start, end]``, m/s:
:attr:`~maglev_env.control.schedule.ScheduleSpec.fades_ms`; the fade does not enter training).
An expert with ``candidates: K`` trains K runs with different seeds and keeps the one that
rides best on validation crossings of its training distribution (:mod:`agents.candidates`;
``validation_crossings`` in the plan, default 12). An expert may name its own ``algo``,
``config`` (hyperparameter file) and ``total_timesteps`` (the main job's bridge expert is an ARS
residual among PPO experts). Every expert is an ordinary train.py run,
in ``OUT/experts/NAME``; they train in parallel worker processes (``jobs``, one thread each), so
two experts on two cores take about the time of one. ``OUT/schedule.yml`` then records the
schedule, the experts' folders and the plan; the benchmark (``NAME=OUT``) and
``benchmark_run`` read it and run the experts blended by the estimated mean crosswind
(:mod:`maglev_env.control.schedule`), behind the experts' shield when they were trained behind
one.

``--overwrite`` replaces a scheduled folder as train.py replaces a run folder: the experts and
``schedule.yml`` are written to a hidden folder beside it, checked (the record reads, every
expert's config reads and its model zip is whole) and swapped in at the end, so a run that
fails leaves the previous one in place. The folder's lock (agents.runfolder) is held
throughout; each expert holds its own.
"""

from __future__ import annotations

import copy
import multiprocessing
import sys
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import yaml

from maglev_env.control.schedule import ROUTES, ScheduleSpec
from maglev_env.control.shield import ShieldSpec
from maglev_env.envs import ENV_DEFAULTS, env_defaults
from maglev_env.fileio import (
    OutputFolderError,
    atomic_write_text,
    check_output_folder,
    make_temp_folder,
    replace_folder,
    write_marker,
)

from .benchmark.specs import BenchmarkError, parse_scenarios
from .candidates import DEFAULT_VALIDATION_CROSSINGS, candidate_seed, choose, validate
from .runfolder import (
    CONTROLLER_ENV_KEYS,
    EXPERTS_DIR,
    SCHEDULE_FILE,
    SCHEDULE_FORMAT,
    RunFolderError,
    check_creatable,
    check_run,
    check_run_with,
    hold,
    lock_scope,
    owner_info,
    read_schedule,
    read_yaml,
    report_leftovers,
)
from .training.config import REPO_ROOT, resolve
from .training.trainer import check_model, train

__all__ = [
    "EXPERTS_DIR",
    "EXPERT_KEYS",
    "PLAN_KEYS",
    "SCHEDULED_KIND",
    "SCHEDULE_FILE",
    "SCHEDULE_FORMAT",
    "Expert",
    "Plan",
    "ScheduleWorkerError",
    "check_plan",
    "default_out",
    "expert_args",
    "load_plan",
    "read_schedule",
    "train_scheduled",
]

SCHEDULED_KIND = "scheduled"  # the marker kind of a scheduled run folder
PLAN_KEYS = (
    "env_id",
    "config",
    "algo",
    "schedule",
    "experts",
    "total_timesteps",
    "scenarios",
    "validation_crossings",
    "set",
    "run_with",
)
EXPERT_KEYS = (
    "name",
    "anchor_ms",
    "set",
    "route",
    "fade_ms",
    "speed_gate_kmh",
    "candidates",
    "algo",
    "config",
    "total_timesteps",
)
MAX_CANDIDATES = 16


class ScheduleWorkerError(RuntimeError):
    """A worker process that trained an expert died (killed by the system or a signal)."""


@dataclass(frozen=True)
class Expert:
    """One expert of a plan: its name (folder), anchor wind (m/s), train.py overrides and, in a
    route schedule, its route ("ground" or "bridge": it trains on that route's environment and
    acts only there; None: the plan's environment, both routes), its fade (the estimated
    winds (start, end) over which its action falls to zero; None: it acts at every wind), its
    speed gate (the measured speeds (open_below, shut_above) over which its share of the blend
    goes to the ungated experts of its route; None: every speed; neither enters training), its
    number of candidates (training seeds, :mod:`agents.candidates`), and its own algorithm,
    hyperparameter file and steps (None: the plan's; an expert with its own algorithm and no
    file of its own takes that algorithm's default file, agents/hyperparams/ALGO.yml)."""

    name: str
    anchor_ms: float
    overrides: dict[str, Any] = field(default_factory=dict)
    route: str | None = None
    fade_ms: tuple[float, float] | None = None
    candidates: int = 1
    speed_gate_kmh: tuple[float, float] | None = None
    algo: str | None = None
    config: Path | None = None
    total_timesteps: int | None = None

    def folder(self, j: int = 0) -> str:
        """The folder (under ``experts/``) of candidate ``j``: the name for a lone candidate."""
        return self.name if self.candidates == 1 else f"{self.name}_c{j}"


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
    validation_crossings: int = DEFAULT_VALIDATION_CROSSINGS
    overrides: dict[str, Any] = field(default_factory=dict)  # every expert's, before its own
    run_with: dict[str, Any] = field(default_factory=dict)  # runfolder.check_run_with


def load_plan(path: str | Path) -> Plan:
    """Read and check a plan; ValueError (naming the key) or FileNotFoundError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"schedule plan {path} does not exist")
    data = read_yaml(path, "schedule plan")
    text = path.read_text(encoding="utf-8")
    if not isinstance(data, Mapping):
        raise ValueError(f"schedule plan {path} must be a mapping, got {data!r}")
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
        route = item.get("route")
        if route is not None and route not in ROUTES:
            raise ValueError(
                f"schedule plan {path}: experts[{k}].route must be one of {list(ROUTES)}, "
                f"got {route!r}"
            )
        where = f"schedule plan {path}: experts[{k}]"
        fade = _pair(item, "fade_ms", "[start, end] (m/s)", where)
        gate = _pair(item, "speed_gate_kmh", "[open_below, shut_above] (km/h)", where)
        k_cand = item.get("candidates", 1)
        if not _whole(k_cand) or not 1 <= k_cand <= MAX_CANDIDATES:
            raise ValueError(
                f"schedule plan {path}: experts[{k}].candidates must be an integer in "
                f"[1, {MAX_CANDIDATES}], got {k_cand!r}"
            )
        own_algo, own_config = item.get("algo"), item.get("config")
        if own_algo is not None and not isinstance(own_algo, str):
            raise ValueError(f"{where}.algo must be a string, got {own_algo!r}")
        if own_config is not None and not isinstance(own_config, str):
            raise ValueError(f"{where}.config must be a path, got {own_config!r}")
        own_steps = item.get("total_timesteps")
        if own_steps is not None and (not _whole(own_steps) or own_steps < 1):
            raise ValueError(f"{where}.total_timesteps must be an integer >= 1, got {own_steps!r}")
        experts.append(
            Expert(
                name,
                item["anchor_ms"],
                dict(overrides),
                route,
                fade,
                k_cand,
                gate,
                own_algo,
                Path(own_config) if own_config is not None else None,
                own_steps,
            )
        )
    if len({e.name for e in experts}) != len(experts):
        raise ValueError(f"schedule plan {path}: expert names must differ")
    try:
        run_with = check_run_with(data.get("run_with"))
    except ValueError as exc:
        raise ValueError(f"schedule plan {path}: {exc}") from None
    common = data.get("set") or {}
    if not isinstance(common, Mapping):
        raise ValueError(f"schedule plan {path}: set must be a mapping, got {common!r}")
    raw_schedule = dict(data.get("schedule") or {})
    raw_schedule["anchors_ms"] = [e.anchor_ms for e in experts]
    if any(e.route is not None for e in experts):
        raw_schedule["routes"] = [e.route for e in experts]
    if any(e.fade_ms is not None for e in experts):
        raw_schedule["fades_ms"] = [e.fade_ms for e in experts]
    if any(e.speed_gate_kmh is not None for e in experts):
        raw_schedule["speed_gates_kmh"] = [e.speed_gate_kmh for e in experts]
    try:
        schedule = ScheduleSpec.parse(raw_schedule)
    except ValueError as exc:
        raise ValueError(f"schedule plan {path}: {exc}") from None
    steps = data.get("total_timesteps")
    if steps is not None and (not _whole(steps) or steps < 1):
        raise ValueError(f"schedule plan {path}: total_timesteps must be an integer >= 1")
    crossings = data.get("validation_crossings", DEFAULT_VALIDATION_CROSSINGS)
    if not _whole(crossings) or not 1 <= crossings <= 100:
        raise ValueError(
            f"schedule plan {path}: validation_crossings must be an integer in [1, 100], "
            f"got {crossings!r}"
        )
    config = data.get("config")
    if config is not None and not isinstance(config, str):
        raise ValueError(f"schedule plan {path}: config must be a path, got {config!r}")
    for key in ("env_id", "algo"):
        if key in data and not isinstance(data[key], str):
            raise ValueError(f"schedule plan {path}: {key} must be a string, got {data[key]!r}")
    scenarios = data.get("scenarios")
    if scenarios is not None:
        if not isinstance(scenarios, str):
            raise ValueError(f"schedule plan {path}: scenarios must be a string, got {scenarios!r}")
        try:  # now, not once the experts have trained
            parse_scenarios(scenarios)
        except BenchmarkError as exc:
            raise ValueError(f"schedule plan {path}: scenarios: {exc}") from None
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
        validation_crossings=crossings,
        overrides=dict(common),
        run_with=run_with,
    )


def _pair(item: Mapping[str, Any], key: str, form: str, where: str) -> tuple[Any, ...] | None:
    """An expert's optional two-value entry (``fade_ms``, ``speed_gate_kmh``) as a tuple; its
    values are checked with the schedule (:class:`ScheduleSpec`)."""
    value = item.get(key)
    if value is not None and not isinstance(value, (list, tuple)):
        raise ValueError(f"{where}.{key} must be {form} or null, got {value!r}")
    return None if value is None else tuple(value)


def _whole(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def expert_args(plan: Plan, expert: Expert, base: Any, out: Path, j: int = 0) -> Any:
    """The TrainArgs of candidate ``j`` of one expert: ``base`` (the command line's) with the
    plan's environment, the expert's (else the plan's) algorithm, hyperparameter file and steps
    (the command line's ``--total-timesteps`` before both), the plan's ``set`` and the expert's
    overrides after the command line's ``--set`` (the expert's last), and the candidate's seed
    (:func:`agents.candidates.candidate_seed`)."""
    overrides = {**base.overrides, **plan.overrides, **expert.overrides}
    steps = base.total_timesteps
    if steps is None:
        steps = (
            expert.total_timesteps if expert.total_timesteps is not None else plan.total_timesteps
        )
    if expert.algo is not None:  # its own algorithm: its own file, else that algorithm's default
        algo, config = expert.algo, expert.config
    else:
        algo, config = plan.algo, expert.config if expert.config is not None else plan.config
    return replace(
        base,
        algo=algo,
        env_id=route_env_id(plan.env_id, expert.route),
        config=config,
        total_timesteps=steps,
        seed=candidate_seed(base.seed, j),
        out=out / EXPERTS_DIR / expert.folder(j),
        overwrite=False,
        progress_bar=False,
        overrides=overrides,
    )


def _all_args(plan: Plan, base: Any, out: Path) -> list[Any]:
    """The TrainArgs of every candidate of every expert, in plan order."""
    return [expert_args(plan, e, base, out, j) for e in plan.experts for j in range(e.candidates)]


def _longest_first(args: list[Any]) -> list[Any]:
    """The trainings in the order the workers take them: the most steps first, bridge
    trainings (the slower environment) first among equal steps, so that the long ones do not
    run alone at the end (longest processing time first; Graham 1969, "Bounds on
    multiprocessing timing anomalies", SIAM J. Appl. Math. 17). Stable: plan order otherwise."""

    def cost(a: Any) -> tuple[int, bool]:
        return int(a.total_timesteps or 0), bool(ENV_DEFAULTS.get(a.env_id, (False,))[0])

    return sorted(args, key=cost, reverse=True)


def route_env_id(env_id: str, route: str | None) -> str:
    """The environment of ``route`` ("ground", "bridge") of the same version as ``env_id``
    (``env_id`` itself for None); ValueError for an unknown id."""
    if route is None:
        return env_id
    _, kwargs = env_defaults(env_id)
    for other, (on_bridge, other_kwargs) in ENV_DEFAULTS.items():
        if on_bridge == (route == "bridge") and other_kwargs == kwargs:
            return other
    raise ValueError(f"no {route} environment of the same version as {env_id}")


def _shared(cfgs: list[dict[str, Any]], names: list[str], plan: Plan) -> None:
    """Experts must share their sensing and actuation (the benchmark's controller options: one
    observation, one actuator layout; the deck observer's channels may differ, an expert without
    them is given its own), and those that act on one route must run behind one shield (or
    none): it filters their blended action. An expert may be a residual policy (``base``): it
    acts on its own base."""
    for on_bridge in (False, True):
        own = plan.schedule.experts_for(on_bridge)
        shields = {repr(ShieldSpec.parse(cfgs[i].get("shield"))) for i in own}
        if len(shields) > 1:
            route = "bridge" if on_bridge else "ground"
            raise ValueError(
                f"experts {[names[i] for i in own]} differ in their shield: the experts of a "
                f"schedule on one route (here the {route}) run behind one shield or none"
            )
    first = cfgs[0]
    for name, cfg in zip(names[1:], cfgs[1:], strict=True):
        for key in CONTROLLER_ENV_KEYS:
            if key == "deck_observer":
                continue
            a, b = first["env_kwargs"].get(key), cfg["env_kwargs"].get(key)
            if a != b:
                raise ValueError(
                    f"experts {names[0]!r} and {name!r} differ in env_kwargs.{key} ({a!r} and "
                    f"{b!r}): the experts of a schedule must share their observation"
                )


def check_plan(plan: Plan, base: Any, out: Path) -> list[Any]:
    """Every expert's TrainArgs, each resolved (checked) as train.py would; writes nothing."""
    args = [expert_args(plan, e, base, out) for e in plan.experts]
    cfgs = []
    for expert, a in zip(plan.experts, args, strict=True):
        try:
            cfgs.append(resolve(a))
            check_model(cfgs[-1])  # the algorithm takes every hyperparameter
        except (ValueError, FileNotFoundError) as exc:
            raise ValueError(f"expert {expert.name!r}: {exc}") from None
    _shared(cfgs, [e.name for e in plan.experts], plan)
    if cfgs[0]["env_kwargs"].get("observation") != "estimate":
        raise ValueError(
            "the experts of a schedule must use observation='estimate' (the schedule reads "
            "the estimated wind moment)"
        )
    return args


def default_out(plan: Plan, seed: int) -> Path:
    return Path("runs") / f"scheduled_{plan.path.stem}_seed{seed}"


def _train_one(args: Any) -> str:
    with lock_scope():  # the expert's lock goes when it is trained, even inside train.py's scope
        return str(train(args))


def check_scheduled_out(out: Path, overwrite: bool) -> bool:
    """train.py's checks of ``out`` for a scheduled run; True when it will be replaced (a
    scheduled folder, with ``overwrite``)."""
    replaces = check_output_folder(
        out, SCHEDULED_KIND, overwrite, "--out", protected=(REPO_ROOT,), nested_kinds=("run",)
    )
    try:  # where files will be made: beside a folder that is replaced, else in it
        check_creatable(out.absolute().parent if replaces else out)
    except RunFolderError as exc:
        raise OutputFolderError(str(exc)) from None
    return replaces


def train_scheduled(plan_path: str | Path, base: Any, jobs: int = 2) -> Path:
    """Train the experts of the plan in ``base.out`` (train.py's arguments: seed, threads,
    ``--set``, ``--total-timesteps``, ``--overwrite``), ``jobs`` at a time, and write
    ``schedule.yml``; returns the folder.

    The folder must be new or empty, or (``base.overwrite``) a scheduled folder, replaced once
    the new run is complete and checked. Every plan value is checked first (each expert's
    configuration resolved and its algorithm built), before anything is written.
    """
    plan = load_plan(plan_path)
    if not isinstance(jobs, int) or jobs < 1:
        raise ValueError(f"jobs must be an integer >= 1, got {jobs!r}")
    out = Path(base.out) if base.out is not None else default_out(plan, base.seed)
    replaces = check_scheduled_out(out, base.overwrite)
    check_plan(plan, base, out)
    with hold(out, "train.py --schedule"):
        report_leftovers(out, "train.py")
        if replaces:
            folder = make_temp_folder(
                out, SCHEDULED_KIND, tool="train.py --schedule", owner=owner_info("train.py")
            )
        else:
            out.mkdir(parents=True, exist_ok=True)
            write_marker(out, SCHEDULED_KIND, tool="train.py --schedule")
            folder = out
        try:
            _train_experts(plan, base, jobs, folder, out)
        except BaseException:
            if replaces:
                print(
                    f"train.py: the unfinished scheduled run is kept in {folder}", file=sys.stderr
                )
            raise
        if replaces:
            try:
                check_scheduled_out(out, True)  # unchanged since the start?
                _check_scheduled(folder)
            except (OutputFolderError, FileExistsError, RunFolderError) as exc:
                raise OutputFolderError(f"{exc}; the new run is kept in {folder}") from None
            replace_folder(folder, out)
    return out


def _validate_one(task: tuple[Path, int]) -> dict[str, float]:
    """One candidate's validation figures: (run folder, crossings). The same as its entry of
    :func:`agents.candidates.validate` over all candidates (the same crossings and seeds for
    every controller), so that the candidates can be validated in parallel."""
    run, crossings = task
    return validate([run], crossings)[0]


def _validation_tasks(plan: Plan, folder: Path) -> list[tuple[Path, int]]:
    """(run folder, crossings) of every candidate of every expert that has candidates."""
    return [
        (folder / EXPERTS_DIR / e.folder(j), plan.validation_crossings)
        for e in plan.experts
        if e.candidates > 1
        for j in range(e.candidates)
    ]


def _choose_candidate(
    expert: Expert, seed: int, crossings: int, figures: Sequence[dict[str, float]]
) -> dict[str, Any]:
    """Keep the best of the candidates of ``expert`` by their validation ``figures``: its
    path, and every candidate's seed, path and figures for the record."""
    paths = [f"{EXPERTS_DIR}/{expert.folder(j)}" for j in range(expert.candidates)]
    best = choose(figures)
    for j, f in enumerate(figures):
        mark = "  <- kept" if j == best else ""
        print(
            f"{expert.name} candidate {j} (seed {candidate_seed(seed, j)}): validation return "
            f"{f['return']:.2f}, Wk {f['wk_reduction_pct']:+.1f} %, band exits "
            f"{f['band_exits']}{mark}",
            flush=True,
        )
    return {
        "path": paths[best],
        "candidates": [
            {"seed": candidate_seed(seed, j), "path": p, **f}
            for j, (p, f) in enumerate(zip(paths, figures, strict=True))
        ],
        "validation_crossings": crossings,
    }


def _check_scheduled(folder: Path) -> None:
    """The record reads and every expert is a whole run folder."""
    _, runs, _ = read_schedule(folder)
    for _, run in runs:
        check_run(run)


def _train_experts(plan: Plan, base: Any, jobs: int, folder: Path, out: Path) -> None:
    """Train every expert into ``folder`` (``out`` itself or the folder that replaces it) and
    write ``folder/schedule.yml``."""
    args = _all_args(plan, base, folder)
    start = time.perf_counter()
    names = ", ".join(
        e.name + (f" x{e.candidates} candidates" if e.candidates > 1 else "") for e in plan.experts
    )
    print(
        f"training {len(plan.experts)} experts ({names}) in {folder}"
        + (f" (replaces {out} when done)" if folder != out else "")
        + f", {min(jobs, len(args))} at a time",
        flush=True,
    )
    tasks = _validation_tasks(plan, folder)
    if jobs == 1:
        for a in args:
            _train_one(a)
        figures = [_validate_one(t) for t in tasks]
    else:
        # Fresh interpreters: the workers set their own thread counts (train.py --threads).
        ctx = multiprocessing.get_context("spawn")
        try:
            with ProcessPoolExecutor(max_workers=min(jobs, len(args)), mp_context=ctx) as pool:
                for done in pool.map(_train_one, _longest_first(args)):
                    print(f"expert done: {done}", flush=True)
                # The candidates' validations in the same workers, side by side.
                figures = list(pool.map(_validate_one, tasks))
        except BrokenProcessPool:
            finished = sorted(p.parent.name for p in (folder / EXPERTS_DIR).glob("*/training.json"))
            raise ScheduleWorkerError(
                f"a worker process training an expert died (killed by the system, e.g. out "
                f"of memory, or by a signal); finished experts: {finished or 'none'}; {folder} "
                f"has no {SCHEDULE_FILE}: rerun with --overwrite"
            ) from None
    items = []
    for e in plan.experts:
        item: dict[str, Any] = {
            "name": e.name,
            "anchor_ms": float(e.anchor_ms),
            **({"route": e.route} if e.route is not None else {}),
            **({"fade_ms": [float(v) for v in e.fade_ms]} if e.fade_ms is not None else {}),
            **(
                {"speed_gate_kmh": [float(v) for v in e.speed_gate_kmh]}
                if e.speed_gate_kmh is not None
                else {}
            ),
            "path": f"{EXPERTS_DIR}/{e.folder()}",
        }
        if e.candidates > 1:
            own, figures = figures[: e.candidates], figures[e.candidates :]
            item.update(_choose_candidate(e, base.seed, plan.validation_crossings, own))
        items.append(item)
    record = {
        "format": SCHEDULE_FORMAT,
        "env_id": plan.env_id,
        "seed": base.seed,
        "schedule": plan.schedule.as_dict(),
        **({"run_with": dict(plan.run_with)} if plan.run_with else {}),
        "experts": items,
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
    atomic_write_text(folder / SCHEDULE_FILE, yaml.safe_dump(record, sort_keys=False))
