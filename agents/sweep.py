"""Hyperparameter sweeps and multi-seed training on Ray Tune, scored on the held-out benchmark.

    python -m agents.sweep agents/sweeps/reward_weights.yml          # all cores of this machine
    python -m agents.sweep --quick                                   # 2 configs x 2 seeds, ~2 min
    python -m agents.sweep SWEEP.yml --address auto --storage /shared/tune --out /shared/sweep

Each trial is one ``train.py`` run (a subprocess, one CPU, one thread) in its own run folder,
then :func:`agents.benchmark.benchmark` of that run against the passive suspension on the
sweep's scenarios and held-out seeds. The trials of one configuration differ only in the
training seed; the results are one table per configuration with, per scenario, the mean over
the seeds and its 95 % bootstrap interval (:func:`agents.benchmark.seed_interval`) of the
Wk-weighted r.m.s. cabin acceleration, of its reduction against passive, the band exits and
the training wall time, and a plot of the reductions. Every configuration is recorded.

The sweep file (YAML)::

    name: reward_weights          # optional; default: the file name
    algo: ppo                     # ppo, sac or td3
    env_id: MaglevGround-v1       # an id train.py accepts
    config: agents/hyperparams/ppo.yml   # optional: train.py's --config (default ALGO.yml)
    overrides:                    # optional: merged into the hyperparameter entry of env_id
      n_envs: 8
      env_kwargs: {w_effort: 0.001}
    grid:                         # optional: every combination is a configuration
      env_kwargs.w_gap: [0.01, 0.1]      # dotted keys reach into nested mappings
      learning_rate: [1.0e-4, 3.0e-4]
    search:                       # instead of grid: Optuna (TPE) over a space
      num_samples: 16             #   configurations tried
      seed: 0                     #   optional: the sampler's seed
      max_concurrent: 4           #   optional
      space:
        learning_rate: {loguniform: [1.0e-5, 1.0e-3]}
        env_kwargs.w_gap: {choice: [0.01, 0.1, 0.5]}
        n_epochs: {int: [5, 20]}  #   integers, both ends included
        gamma: {uniform: [0.95, 0.999]}
    seeds: [0, 1, 2]              # training seeds (or a count N: 0..N-1), below 100000
    total_timesteps: 200000       # optional: else the hyperparameter file's
    benchmark:                    # optional: the benchmark's defaults otherwise
      scenarios: default          #   or "ground:100:20,bridge:60:0" or a list
      episodes: 2
      seed: 1000000               #   first held-out seed
      env_kwargs: {}              #   TaskConfig fields for every controller's crossing

Without grid and search the sweep trains the one configuration (overrides) on every seed. With
``search``, Optuna proposes each configuration (metric: the mean Wk reduction over the
scenarios and seeds, maximised) and one trial trains all of its seeds in turn. Every
configuration is checked with train.py's own checks before anything runs; a bad sweep file
stops with one line naming the key (exit status 2). A trial runs train.py on the hyperparameter
file with ``--set`` for each value its configuration changes (the overrides, the swept values,
``total_timesteps``); its ``config.yml`` records them under ``set``, and a trial whose recorded
hyperparameters differ from the plan (a file changed since) fails.

Output folder (``--out``, default runs/sweeps/NAME): ``sweep.json`` (the resolved plan),
``trials/CONFIG/seedS/`` (the train.py run folder ``run/``, its log ``train.log``, the
benchmark in ``benchmark/`` and ``result.json`` once the trial is done),
``results.md`` / ``results.csv`` / ``results.json`` and ``reduction.png``; Tune's experiment
state goes to ``--storage`` (default OUT/tune).

Ctrl-C stops the sweep (the tables of the finished trials are written, exit status 130); the
same command started again resumes it (``Tuner.restore``): finished trials are not rerun, the
interrupted ones start again. A finished trial's ``result.json`` is also reused by any later
attempt of the same trial. On a cluster (``--address``), the code is shipped to the workers
(Ray's ``working_dir``), and ``--out`` and ``--storage`` must be paths every node can write
(a shared file system; ``--storage`` may also be a URI such as s3://bucket/path); a ``config``
outside the repository must be readable on every node.
"""

from __future__ import annotations

import argparse
import copy
import csv
import hashlib
import io
import itertools
import json
import logging
import math
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml

from . import dotted
from .benchmark import plain

REPO_ROOT = Path(__file__).resolve().parents[1]
SWEEP_KIND = "sweep"  # the marker kind of a sweep output folder (maglev_env.fileio)
TOP_KEYS = (
    "name",
    "algo",
    "env_id",
    "config",
    "overrides",
    "grid",
    "search",
    "seeds",
    "total_timesteps",
    "benchmark",
)
BENCHMARK_KEYS = ("scenarios", "episodes", "seed", "env_kwargs")
SEARCH_KEYS = ("num_samples", "space", "seed", "max_concurrent")
DISTRIBUTIONS = ("uniform", "loguniform", "int", "choice")
MAX_TRAINING_SEED = 100_000  # training seeds stay below the benchmark's held-out ones
METRIC = "wk_reduction_mean"
TRAINED = "trained"  # the benchmark's name of the trial's controller
THREAD_ENV = {
    "OMP_NUM_THREADS": "1",
    "NUMBA_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
}
# Not shipped to a cluster: outputs and environments.
WORKING_DIR_EXCLUDES = [".git", "runs", "benchmark_out", ".venv", "**/__pycache__", "*.egg-info"]
PROG = "python -m agents.sweep"


class SweepError(ValueError):
    """A bad sweep file or option (the command line exits with status 2)."""


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file (see the module docstring)."""

    name: str
    algo: str
    env_id: str
    config: Path | None
    overrides: dict[str, Any]
    grid: dict[str, list[Any]]
    search: dict[str, Any] | None
    seeds: list[int]
    total_timesteps: int | None
    scenarios: str
    episodes: int
    benchmark_seed: int
    benchmark_env_kwargs: dict[str, Any] = field(default_factory=dict)
    source: str = "sweep file"


# -- the sweep file ----------------------------------------------------------------------------


def _int(value: Any, key: str, source: str, low: int, high: int | None = None) -> int:
    # YAML reads 2e5 as a float: whole numbers are accepted as such.
    ok = not isinstance(value, bool) and isinstance(value, (int, float))
    if ok and isinstance(value, float):
        ok = math.isfinite(value) and value.is_integer()
    if not ok or value < low or (high is not None and value >= high):
        bound = f">= {low}" if high is None else f"in [{low}, {high})"
        raise SweepError(f"{source}: {key} must be an integer {bound}, got {value!r}")
    return int(value)


def _mapping(value: Any, key: str, source: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SweepError(f"{source}: {key} must be a mapping, got {value!r}")
    return {str(k): v for k, v in value.items()}


def _unknown(data: Mapping[str, Any], allowed: Sequence[str], where: str, source: str) -> None:
    bad = sorted(set(data) - set(allowed))
    if bad:
        raise SweepError(
            f"{source}: unknown key(s) {bad} in {where}; allowed: {', '.join(allowed)}"
        )


def _dotted(key: Any, where: str, source: str) -> str:
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise SweepError(
            f"{source}: {where} key {key!r} must be a name or a dotted path such as "
            "env_kwargs.w_gap"
        )
    return key


def _number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def _check_distribution(key: str, spec: Any, source: str) -> dict[str, Any]:
    where = f"search.space.{key}"
    if not isinstance(spec, dict) or len(spec) != 1:
        raise SweepError(
            f"{source}: {where} must be one of {{{': ..., '.join(DISTRIBUTIONS)}: ...}}, "
            f"got {spec!r}"
        )
    kind, args = next(iter(spec.items()))
    if kind not in DISTRIBUTIONS:
        raise SweepError(
            f"{source}: {where}: unknown distribution {kind!r}; allowed: {', '.join(DISTRIBUTIONS)}"
        )
    if kind == "choice":
        if not isinstance(args, list) or not args:
            raise SweepError(f"{source}: {where}: choice takes a non-empty list, got {args!r}")
        return {kind: list(args)}
    if not (isinstance(args, list) and len(args) == 2 and all(map(_number, args))):
        raise SweepError(f"{source}: {where}: {kind} takes [low, high], got {args!r}")
    lo, hi = args
    if kind == "int" and not all(float(v).is_integer() for v in args):
        raise SweepError(f"{source}: {where}: int takes two integers, got {args!r}")
    if not lo < hi:
        raise SweepError(f"{source}: {where}: {kind} needs low < high, got {args!r}")
    if kind == "loguniform" and lo <= 0:
        raise SweepError(f"{source}: {where}: loguniform needs low > 0, got {args!r}")
    return {kind: [int(lo), int(hi)] if kind == "int" else [float(lo), float(hi)]}


def _scenarios(value: Any, source: str) -> str:
    from .benchmark import DEFAULT_SCENARIOS, BenchmarkError, parse_scenarios

    if value is None or value == "default":
        return DEFAULT_SCENARIOS
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        value = ",".join(value)
    if not isinstance(value, str):
        raise SweepError(
            f"{source}: benchmark.scenarios must be 'default', a string "
            f"case:km/h:m/s[:load],... or a list of them, got {value!r}"
        )
    try:
        return ",".join(s.name for s in parse_scenarios(value))
    except BenchmarkError as exc:
        raise SweepError(f"{source}: benchmark.scenarios: {exc}") from None


def parse_sweep(data: Any, source: str, name: str = "sweep", base_dir: Path | None = None) -> Sweep:
    """A :class:`Sweep` from the mapping of a sweep file; SweepError names the bad key."""
    from .benchmark import DEFAULT_SEED
    from .training import ALGOS, ENV_IDS

    if not isinstance(data, dict):
        raise SweepError(f"{source} must be a mapping of {', '.join(TOP_KEYS)}, got {data!r}")
    _unknown(data, TOP_KEYS, "the sweep file", source)
    for key in ("algo", "env_id", "seeds"):
        if key not in data:
            raise SweepError(f"{source}: {key} is required")
    algo, env_id = data["algo"], data["env_id"]
    if algo not in ALGOS:
        raise SweepError(f"{source}: algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    if env_id not in ENV_IDS:
        raise SweepError(f"{source}: env_id must be one of {', '.join(ENV_IDS)}, got {env_id!r}")
    sweep_name = data.get("name", name)
    if (
        not isinstance(sweep_name, str)
        or not sweep_name
        or not all(c.isalnum() or c in "-_." for c in sweep_name)
    ):
        raise SweepError(
            f"{source}: name must be letters, digits, '-', '_' or '.', got {sweep_name!r}"
        )
    config = data.get("config")
    config_path = None
    if config is not None:
        if not isinstance(config, str):
            raise SweepError(f"{source}: config must be a path to a hyperparameter YAML file")
        config_path = Path(config)
        # Relative to the current folder as train.py's --config, else to the sweep file.
        if not config_path.is_absolute() and not config_path.is_file() and base_dir is not None:
            config_path = base_dir / config_path
        if not config_path.is_file():
            raise SweepError(f"{source}: config {config} is not a file")
        config_path = config_path.resolve()
    grid_raw = _mapping(data.get("grid"), "grid", source)
    grid: dict[str, list[Any]] = {}
    for key, values in grid_raw.items():
        _dotted(key, "grid", source)
        if not isinstance(values, list) or not values:
            raise SweepError(
                f"{source}: grid.{key} must be a non-empty list of values, got {values!r}"
            )
        grid[key] = list(values)
    search = None
    if data.get("search") is not None:
        if grid:
            raise SweepError(f"{source}: give grid or search, not both")
        raw = _mapping(data["search"], "search", source)
        _unknown(raw, SEARCH_KEYS, "search", source)
        if "space" not in raw or "num_samples" not in raw:
            raise SweepError(f"{source}: search needs num_samples and space")
        space = _mapping(raw["space"], "search.space", source)
        if not space:
            raise SweepError(f"{source}: search.space is empty")
        search = {
            "num_samples": _int(raw["num_samples"], "search.num_samples", source, 1),
            "seed": _int(raw.get("seed", 0), "search.seed", source, 0),
            "max_concurrent": None
            if raw.get("max_concurrent") is None
            else _int(raw["max_concurrent"], "search.max_concurrent", source, 1),
            "space": {
                _dotted(k, "search.space", source): _check_distribution(k, v, source)
                for k, v in space.items()
            },
        }
    seeds_raw = data["seeds"]
    if isinstance(seeds_raw, list):
        seeds = [_int(s, "seeds", source, 0, MAX_TRAINING_SEED) for s in seeds_raw]
        if not seeds or len(set(seeds)) != len(seeds):
            raise SweepError(
                f"{source}: seeds must be a non-empty list of distinct integers, got {seeds_raw!r}"
            )
    else:
        seeds = list(range(_int(seeds_raw, "seeds (a count)", source, 1, MAX_TRAINING_SEED)))
    total = data.get("total_timesteps")
    bench = _mapping(data.get("benchmark"), "benchmark", source)
    _unknown(bench, BENCHMARK_KEYS, "benchmark", source)
    return Sweep(
        name=sweep_name,
        algo=algo,
        env_id=env_id,
        config=config_path,
        overrides=_mapping(data.get("overrides"), "overrides", source),
        grid=grid,
        search=search,
        seeds=seeds,
        total_timesteps=None if total is None else _int(total, "total_timesteps", source, 1),
        scenarios=_scenarios(bench.get("scenarios"), source),
        episodes=_int(bench.get("episodes", 2), "benchmark.episodes", source, 1),
        benchmark_seed=_int(
            bench.get("seed", DEFAULT_SEED), "benchmark.seed", source, MAX_TRAINING_SEED
        ),
        benchmark_env_kwargs=_mapping(bench.get("env_kwargs"), "benchmark.env_kwargs", source),
        source=source,
    )


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file; SweepError (one line) for anything wrong with it."""
    path = Path(path)
    if not path.is_file():
        raise SweepError(f"sweep file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, yaml.YAMLError) as exc:
        raise SweepError(
            f"sweep file {path} is not valid YAML: {' '.join(str(exc).split())}"
        ) from None
    return parse_sweep(data, f"sweep file {path}", path.stem, path.parent)


def quick_sweep() -> Sweep:
    """2 configurations x 2 seeds of a few thousand steps, one short benchmark crossing."""
    from .training import ENV_IDS

    # The current ground environment where train.py takes it, else its first version.
    env_id = "MaglevGround-v1" if "MaglevGround-v1" in ENV_IDS else "MaglevGround-v0"
    data = {
        "name": "quick",
        "algo": "ppo",
        "env_id": env_id,
        "overrides": {
            "n_envs": 4,
            "n_steps": 256,
            "batch_size": 256,
            "n_epochs": 2,
            # No periodic evaluation: the final model is benchmarked.
            "eval_freq": 1_000_000,
        },
        "grid": {"env_kwargs.w_gap": [0.01, 0.1]},
        "seeds": [0, 1],
        "total_timesteps": 2048,
        # The shortest default crossing (140 km/h on ground), one episode.
        "benchmark": {"scenarios": "ground:140:10", "episodes": 1},
    }
    return parse_sweep(data, "the quick sweep", "quick")


# -- configurations ----------------------------------------------------------------------------


def deep_merge(base: Mapping[str, Any], extra: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``extra`` merged in: nested mappings merge, everything else replaces."""
    out = copy.deepcopy(dict(base))
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def set_dotted(entry: dict[str, Any], key: str, value: Any) -> None:
    """Set ``a.b.c`` in nested mappings, creating the missing ones."""
    try:
        dotted.set_dotted(entry, key.split("."), value)
    except ValueError as exc:
        raise SweepError(f"{key}: {exc}") from None


def get_dotted(data: Mapping[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.3g}"
    if isinstance(value, (list, tuple)):
        return "-".join(_fmt(v) for v in value)
    return str(value)


def params_label(params: Mapping[str, Any]) -> str:
    """``w_gap=0.01, learning_rate=0.0003``: the last part of each key, for tables and plots."""
    if not params:
        return "base"
    return ", ".join(f"{k.split('.')[-1]}={_fmt(v)}" for k, v in params.items())


def config_id(index: int | None, params: Mapping[str, Any]) -> str:
    """A folder-safe id: ``c00_w_gap-0.01`` for the grid, ``o_<hash of the values>`` for a
    search (whose values are long floats; the tables show them)."""
    if index is None:
        return "o_" + hashlib.sha1(_canonical(params).encode()).hexdigest()[:8]
    slug = "_".join(f"{k.split('.')[-1]}-{_fmt(v)}" for k, v in params.items())
    slug = "".join(c if c.isalnum() or c in "-_." else "-" for c in slug)[:60]
    return f"c{index:02d}_{slug}" if slug else f"c{index:02d}"


def grid_configurations(sweep: Sweep) -> list[dict[str, Any]]:
    """Every combination of the grid values (one empty configuration without a grid)."""
    keys = list(sweep.grid)
    return [
        dict(zip(keys, combo, strict=True)) for combo in itertools.product(*sweep.grid.values())
    ]


def base_entry(sweep: Sweep) -> dict[str, Any]:
    """The hyperparameter entry of the sweep's environment with the overrides merged in."""
    from .training import zoo_names_to_train

    entry = file_entry(sweep)
    try:
        overrides = zoo_names_to_train(sweep.overrides, "overrides")
    except ValueError as exc:
        raise SweepError(f"{sweep.source}: {exc}") from None
    entry = deep_merge(entry, overrides)
    if sweep.total_timesteps is not None:
        entry["total_timesteps"] = sweep.total_timesteps
    return entry


def file_entry(sweep: Sweep) -> dict[str, Any]:
    """The entry of the sweep's environment in its hyperparameter file, as train.py reads it."""
    from .training import load_hyperparams

    try:
        return load_hyperparams(sweep.algo, sweep.env_id, sweep.config)
    except (ValueError, FileNotFoundError) as exc:
        raise SweepError(f"{sweep.source}: {exc}") from None


_MISSING = object()


def overrides_for(base: Mapping[str, Any], entry: Mapping[str, Any]) -> dict[str, Any]:
    """The ``--set`` values that turn train.py's entry ``base`` into ``entry``: the leaves that
    differ, by dotted key (a mapping that drops keys of ``base`` is set whole).

    Raises SweepError when ``entry`` lacks a top-level key of ``base`` (``--set`` adds and
    replaces, it cannot remove).
    """
    missing = sorted(map(str, set(base) - set(entry)))
    if missing:
        raise SweepError(
            f"the configuration lacks {missing} of the hyperparameter file's entry: was the "
            f"file changed since the sweep was planned?"
        )
    return _leaf_overrides(base, entry, "")


def _leaf_overrides(base: Mapping[str, Any], entry: Mapping[str, Any], prefix: str) -> dict:
    out: dict[str, Any] = {}
    for key, value in entry.items():
        old = base.get(key, _MISSING)
        if old is not _MISSING and _canonical(plain(old)) == _canonical(plain(value)):
            continue
        dotted = f"{prefix}{key}"
        if (
            isinstance(value, dict)
            and isinstance(old, dict)
            and value
            and set(old) <= set(value)
            and not any("." in str(k) for k in value)
        ):
            out.update(_leaf_overrides(old, value, dotted + "."))
        else:
            out[dotted] = value
    return out


def config_arg(config: Path | None) -> str | None:
    """The sweep's hyperparameter file as the trials name it: relative to the repository when
    inside it (a cluster's workers get their own copy of the repository), else as it is."""
    if config is None:
        return None
    try:
        return str(config.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(config)


def _config_path(plan: Mapping[str, Any]) -> Path | None:
    config = plan.get("config")
    if config is None:
        return None
    path = Path(config)
    return path if path.is_absolute() else REPO_ROOT / path


def entry_for(base: Mapping[str, Any], params: Mapping[str, Any]) -> dict[str, Any]:
    entry = copy.deepcopy(dict(base))
    for key, value in params.items():
        set_dotted(entry, key, value)
    return entry


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, default=str)


def _search_corners(space: Mapping[str, Mapping[str, Any]]) -> list[dict[str, Any]]:
    """The low and the high end of every dimension: what the checks try of a search space."""
    low, high = {}, {}
    for key, spec in space.items():
        ((_kind, args),) = spec.items()
        low[key], high[key] = (args[0], args[-1])
    return [low, high]


def check_entry(sweep: Sweep, base: Mapping[str, Any], entry: Mapping[str, Any], what: str) -> None:
    """train.py's own checks (agents.training.resolve) of one configuration, given as the
    trials give it (``--set`` over the file's entry ``base``); writes nothing."""
    from .training import TrainArgs, resolve

    try:
        overrides = overrides_for(base, entry)
        resolve(
            TrainArgs(
                algo=sweep.algo, env_id=sweep.env_id, config=sweep.config, overrides=overrides
            )
        )
    except (ValueError, FileNotFoundError, SweepError) as exc:
        raise SweepError(f"{sweep.source}: {what}: {' '.join(str(exc).split())}") from None


def check_benchmark_env_kwargs(sweep: Sweep) -> None:
    from maglev_env.task import TaskConfig

    from .benchmark import SCENARIO_KEYS

    kwargs = sweep.benchmark_env_kwargs
    bad = sorted(set(kwargs) & {*SCENARIO_KEYS, "on_bridge"})
    if bad:
        raise SweepError(
            f"{sweep.source}: benchmark.env_kwargs must not set {bad}: the scenarios set them"
        )
    known = sorted(set(TaskConfig.__dataclass_fields__) - {"on_bridge", *SCENARIO_KEYS})
    unknown = sorted(set(kwargs) - set(known))
    if unknown:
        raise SweepError(
            f"{sweep.source}: benchmark.env_kwargs: unknown argument(s) {unknown}; "
            f"allowed: {', '.join(known)}"
        )
    try:
        values: dict[str, Any] = {
            k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()
        }
        TaskConfig(**values)
    except (TypeError, ValueError) as exc:
        raise SweepError(f"{sweep.source}: benchmark.env_kwargs: {exc}") from None


def make_plan(sweep: Sweep) -> dict[str, Any]:
    """Everything a trial needs, every configuration checked (JSON-able; its hash names the
    experiment, so the same sweep started again finds its state)."""
    base = base_entry(sweep)
    in_file = file_entry(sweep)
    check_benchmark_env_kwargs(sweep)
    plan: dict[str, Any] = {
        "name": sweep.name,
        "algo": sweep.algo,
        "env_id": sweep.env_id,
        "seeds": list(sweep.seeds),
        "benchmark": {
            "scenarios": sweep.scenarios,
            "episodes": sweep.episodes,
            "seed": sweep.benchmark_seed,
            "env_kwargs": plain(sweep.benchmark_env_kwargs),
        },
    }
    if sweep.config is not None:  # (absent by default: the plans of older sweeps stay the same)
        plan["config"] = config_arg(sweep.config)
    if sweep.search is None:
        configs: dict[str, dict[str, Any]] = {}
        for i, params in enumerate(grid_configurations(sweep)):
            cid = config_id(i, params)
            entry = entry_for(base, params)
            check_entry(sweep, in_file, entry, f"configuration {cid} ({params_label(params)})")
            configs[cid] = {"params": plain(params), "entry": plain(entry)}
        plan.update(mode="grid", configs=configs)
    else:
        for corner in _search_corners(sweep.search["space"]):
            check_entry(
                sweep, in_file, entry_for(base, corner), f"search.space at {params_label(corner)}"
            )
        plan.update(mode="search", base_entry=plain(base), search=sweep.search)
    return plan


def plan_hash(plan: Mapping[str, Any]) -> str:
    return hashlib.sha1(_canonical(plan).encode()).hexdigest()[:10]


def n_trials(plan: Mapping[str, Any]) -> int:
    if plan["mode"] == "grid":
        return len(plan["configs"]) * len(plan["seeds"])
    return int(plan["search"]["num_samples"])


# -- one trial (runs in a Ray worker) ----------------------------------------------------------


class TrialError(RuntimeError):
    """A training run or its benchmark failed (recorded in the results, the sweep goes on)."""


# Run in the child: SIGTERM when the Ray worker that started train.py dies (a stopped or
# killed trial), so that no training outlives its trial; train.py saves and exits on it.
_LAUNCHER = (
    "import ctypes, os, signal, sys\n"
    "ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)\n"  # PR_SET_PDEATHSIG
    "if os.getppid() != int(sys.argv[1]): sys.exit(143)\n"  # the parent died before prctl
    "os.execv(sys.executable, [sys.executable, *sys.argv[2:]])\n"
)


def _train_command(
    plan: Mapping[str, Any], overrides: Mapping[str, Any], seed: int, run: Path
) -> list[str]:
    from .training import format_override

    config = _config_path(plan)
    args = [
        str(REPO_ROOT / "train.py"),
        "--algo",
        plan["algo"],
        "--env-id",
        plan["env_id"],
        *(["--config", str(config)] if config is not None else []),
        *[f"--set={format_override(k, v)}" for k, v in overrides.items()],
        "--seed",
        str(seed),
        "--out",
        str(run),
        "--no-progress",
        "--threads",
        "1",
        "--no-benchmark",
    ]
    if sys.platform.startswith("linux"):
        return [sys.executable, "-c", _LAUNCHER, str(os.getpid()), *args]
    return [sys.executable, *args]


def _check_run_config(
    run: Path,
    plan: Mapping[str, Any],
    entry: Mapping[str, Any],
    params: Mapping[str, Any],
    seed: int,
) -> dict[str, Any]:
    """The run's config.yml must record what the trial asked for."""
    from .training import RUN_KEYS

    cfg = yaml.safe_load((run / "config.yml").read_text(encoding="utf-8"))
    expected: dict[str, Any] = {
        "algo": plan["algo"],
        "env_id": plan["env_id"],
        "seed": seed,
        "threads": 1,
    }
    if "total_timesteps" in entry:
        expected["total_timesteps"] = entry["total_timesteps"]
    for key, value in params.items():
        top = key.split(".")[0]
        expected[key if top in RUN_KEYS else f"hyperparams.{key}"] = value
    for key, value in expected.items():
        got = get_dotted(cfg, key)
        if plain(got) != plain(value) and not (not got and not value):
            raise TrialError(
                f"{run}/config.yml records {key} = {got!r}, the sweep asked for {value!r}"
            )
    # All of the algorithm's hyperparameters, not only those swept: the hyperparameter file
    # is read again by every trial.
    wanted = {k: v for k, v in entry.items() if k not in RUN_KEYS}
    if _canonical(plain(cfg.get("hyperparams"))) != _canonical(plain(wanted)):
        raise TrialError(
            f"{run}/config.yml records the hyperparameters {cfg.get('hyperparams')!r}, the "
            f"sweep asked for {wanted!r}: was the hyperparameter file changed since the sweep "
            f"was planned?"
        )
    return cfg


def _last_line(path: Path) -> str:
    try:
        lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    except OSError:
        return ""
    return lines[-1].strip() if lines else ""


def train_and_score(
    plan: Mapping[str, Any],
    out: Path,
    cid: str,
    params: Mapping[str, Any],
    entry: Mapping[str, Any],
    seed: int,
) -> dict[str, Any]:
    """Train one seed of one configuration with train.py, benchmark it, record result.json.

    A folder with a result.json of the same trial is a finished trial: its record is returned
    and nothing runs. Anything else in the folder is an interrupted attempt and is removed.
    """
    from maglev_env.fileio import atomic_write_text

    folder = out / "trials" / cid / f"seed{seed}"
    record_path = folder / "result.json"
    key = plain(
        {
            "algo": plan["algo"],
            "env_id": plan["env_id"],
            "entry": entry,
            "seed": seed,
            "benchmark": plan["benchmark"],
        }
    )
    if record_path.is_file():
        try:
            record = json.loads(record_path.read_text(encoding="utf-8"))
        except ValueError:
            record = None
        if isinstance(record, dict) and _canonical(record.get("key")) == _canonical(key):
            record["reused"] = True
            return record
    from .training import load_hyperparams

    try:
        # The differences from the hyperparameter file, read now (the plan's entry is whole).
        overrides = overrides_for(
            load_hyperparams(plan["algo"], plan["env_id"], _config_path(plan)), entry
        )
    except (ValueError, FileNotFoundError, SweepError) as exc:
        raise TrialError(f"hyperparameter file: {exc}") from None
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    run = folder / "run"
    log = folder / "train.log"
    started = time.time()
    env = {**os.environ, **THREAD_ENV}
    with open(log, "w", encoding="utf-8") as fh:
        rc = subprocess.call(
            _train_command(plan, overrides, seed, run),
            cwd=REPO_ROOT,
            stdout=fh,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
        )
    if rc != 0:
        raise TrialError(f"train.py exited with status {rc} ({_last_line(log)}); log: {log}")
    process_s = time.time() - started
    _check_run_config(run, plan, entry, params, seed)
    training = json.loads((run / "training.json").read_text(encoding="utf-8"))
    rows = _score(plan, run, folder / "benchmark")
    record = {
        "key": key,
        "config": cid,
        "params": plain(params),
        "seed": seed,
        "train_wall_s": float(training["wall_time_s"]),
        "timesteps": int(training["timesteps"]),
        "train_process_s": process_s,  # the whole train.py: start-up, training, saving
        "benchmark_s": time.time() - started - process_s,
        "trial_wall_s": time.time() - started,
        "rows": rows,
        "folder": str(folder),
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    atomic_write_text(record_path, json.dumps(record, indent=2) + "\n")
    return record


def _score(plan: Mapping[str, Any], run: Path, out: Path) -> list[dict[str, Any]]:
    """The benchmark rows (passive and the trained model, per scenario) of a run folder."""
    import torch

    from .benchmark import benchmark, parse_scenarios, sb3_spec

    torch.set_num_threads(1)  # one observation at a time: threads only add overhead
    bench = plan["benchmark"]
    result = benchmark(
        [sb3_spec(TRAINED, run)],
        parse_scenarios(bench["scenarios"]),
        episodes=bench["episodes"],
        seed=bench["seed"],
        out=out,
        overwrite=True,
        env_kwargs={
            k: tuple(v) if isinstance(v, list) else v for k, v in bench["env_kwargs"].items()
        },
        figures=False,
        command=f"{PROG} (benchmark of {run})",
    )
    if result.unavailable:
        u = result.unavailable[0]
        raise TrialError(f"benchmark of {run}: {u['controller']} on {u['scenario']}: {u['error']}")
    return plain(result.rows)


def trial_config(
    plan: Mapping[str, Any], config: Mapping[str, Any]
) -> tuple[str, dict, dict, list[int]]:
    """(config id, params, hyperparameter entry, seeds) of a Tune trial's config."""
    if plan["mode"] == "grid":
        cid = str(config["config"])
        spec = plan["configs"][cid]
        return cid, spec["params"], spec["entry"], [int(config["seed"])]
    params = {k: plain(config[k]) for k in plan["search"]["space"]}
    return config_id(None, params), params, entry_for(plan["base_entry"], params), plan["seeds"]


def summarise(records: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """The trial's metric: the mean Wk reduction over its scenarios and seeds."""
    reductions = [
        row["vertical_awk_reduction_pct"]
        for rec in records
        for row in rec["rows"]
        if row["controller"] == TRAINED
    ]
    values = [v for v in reductions if v is not None]
    return {
        METRIC: float(np.mean(values)) if values else float("nan"),
        "train_wall_s": float(np.mean([r["train_wall_s"] for r in records])),
    }


def run_trial(config: dict[str, Any], plan: dict[str, Any]) -> None:
    """The Tune trainable: train and benchmark the trial's seeds, report the records."""
    from ray import tune

    out = Path(plan["out"])
    cid, params, entry, seeds = trial_config(plan, config)
    records = [train_and_score(plan, out, cid, params, entry, s) for s in seeds]
    tune.report({**summarise(records), "config_id": cid, "records": json.dumps(records)})


# -- the driver --------------------------------------------------------------------------------


def _trial_name(trial: Any) -> str:
    cfg = trial.config
    if "config" in cfg and "seed" in cfg:
        return f"{cfg['config']}_s{cfg['seed']}"
    return f"trial_{trial.trial_id}"


def _trial_label(trial: Any) -> str:
    cfg = trial.config
    if "config" in cfg and "seed" in cfg:
        return f"{cfg['config']} seed {cfg['seed']}"
    return f"{trial.trial_id} ({params_label(dict(cfg))})"


def _progress_callback(total: int, every_s: float) -> Any:
    from ray.tune import Callback

    class Progress(Callback):
        """One line per trial started, finished or failed, and a status line now and then."""

        def __init__(self) -> None:
            self.total, self.every_s = total, every_s
            self.start = self.last = time.monotonic()

        def setup(self, *args: Any, **info: Any) -> None:
            self.start = self.last = time.monotonic()  # also after a restore

        def _counts(self, trials: list[Any], now: Any = None, status_now: str = "") -> str:
            # The callbacks run before Tune updates the status of the trial they are about.
            status = [status_now if t is now else t.status for t in trials]
            done = status.count("TERMINATED")
            return (
                f"{done}/{self.total} done, {status.count('RUNNING')} running, "
                f"{status.count('ERROR')} failed, {time.monotonic() - self.start:.0f} s"
            )

        def _say(self, text: str) -> None:
            print(f"[sweep] {text}", flush=True)
            self.last = time.monotonic()

        def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self._say(f"started {_trial_label(trial)} ({self._counts(trials, trial, 'RUNNING')})")

        def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            res = trial.last_result or {}
            red = res.get(METRIC, float("nan"))
            wall = res.get("train_wall_s", float("nan"))
            self._say(
                f"finished {_trial_label(trial)}: Wk reduction {red:+.1f} %, training "
                f"{wall:.0f} s ({self._counts(trials, trial, 'TERMINATED')})"
            )

        def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            self._say(f"FAILED {_trial_label(trial)} ({self._counts(trials, trial, 'ERROR')})")

        def on_step_end(self, iteration: int, trials: list, **info: Any) -> None:
            if time.monotonic() - self.last >= self.every_s:
                self._say(self._counts(trials))

    return Progress()


def _storage_path(storage: str | None, out: Path) -> str:
    if storage is None:
        return str((out / "tune").absolute())
    if "://" in storage:
        return storage
    return str(Path(storage).absolute())


def prepare_out(out: Path, plan: Mapping[str, Any]) -> bool:
    """Create ``out`` or check it holds this sweep; True when it was started before."""
    from maglev_env.fileio import (
        OutputFolderError,
        atomic_write_text,
        check_output_folder,
        read_marker,
        write_marker,
    )

    path = out / "sweep.json"
    if out.is_dir() and any(out.iterdir()):
        marker = read_marker(out)
        if marker is None or marker.get("kind") != SWEEP_KIND or not path.is_file():
            raise SweepError(f"--out {out} exists and is not a sweep folder; name a new folder")
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            raise SweepError(f"--out {out}: {path} is not valid JSON") from None
        if stored.get("hash") != plan_hash(plan):
            raise SweepError(
                f"--out {out} holds another sweep ({stored.get('name')!r}, hash "
                f"{stored.get('hash')}; this one {plan_hash(plan)}): the sweep file changed "
                "since it started; name a new --out"
            )
        return True
    try:
        check_output_folder(out, SWEEP_KIND, overwrite=False, protected=(REPO_ROOT,))
    except (OutputFolderError, FileExistsError) as exc:
        raise SweepError(str(exc)) from None
    out.mkdir(parents=True, exist_ok=True)
    write_marker(out, SWEEP_KIND, tool=PROG)
    atomic_write_text(path, json.dumps({**plan, "hash": plan_hash(plan)}, indent=2) + "\n")
    return False


def _ray_init(address: str | None, cpus: int | None) -> None:
    import ray

    # The project's own switches (e.g. MAGLEV_ENV_NO_NUMBA) reach the trials on every node.
    env_vars = {**THREAD_ENV, **{k: v for k, v in os.environ.items() if k.startswith("MAGLEV_")}}
    runtime_env: dict[str, Any] = {"env_vars": env_vars}
    if address is not None:
        # Ship the code: the nodes of a cluster need not hold a checkout.
        runtime_env.update(working_dir=str(REPO_ROOT), excludes=WORKING_DIR_EXCLUDES)
        ray.init(
            address=address,
            runtime_env=runtime_env,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )
    else:
        ray.init(
            num_cpus=cpus or os.cpu_count() or 1,
            include_dashboard=False,
            runtime_env=runtime_env,
            log_to_driver=False,
            logging_level=logging.WARNING,
        )


def run_sweep(
    plan: dict[str, Any],
    out: Path,
    address: str | None = None,
    storage: str | None = None,
    cpus: int | None = None,
    verbose: int = 0,
    status_every_s: float = 60.0,
    say: Callable[[str], None] = print,
) -> tuple[list[dict[str, Any]], list[dict[str, Any]], int]:
    """Run (or resume) the sweep on Ray Tune; returns (records, failures, unfinished count)."""
    import ray
    from ray import tune

    out = out.absolute()
    plan = {**plan, "out": str(out)}
    # The output folder is part of the name: two folders of one sweep sharing a --storage
    # keep separate experiments.
    name = f"{plan['name']}_{plan_hash(plan)}"
    storage_path = _storage_path(storage, out)
    _ray_init(address, cpus)
    try:
        trainable = tune.with_resources(tune.with_parameters(run_trial, plan=plan), {"cpu": 1})
        exp_path = f"{storage_path.rstrip('/')}/{name}"
        total = n_trials(plan)
        if tune.Tuner.can_restore(exp_path):
            say(f"[sweep] resuming {exp_path}: finished trials are kept, unfinished ones rerun")
            tuner = tune.Tuner.restore(
                exp_path, trainable=trainable, resume_errored=False, restart_errored=True
            )
        else:
            say(f"[sweep] {total} trials, Tune experiment {exp_path}")
            tuner = tune.Tuner(
                trainable,
                param_space=_param_space(plan),
                tune_config=_tune_config(plan),
                run_config=tune.RunConfig(
                    name=name,
                    storage_path=storage_path,
                    verbose=verbose,
                    failure_config=tune.FailureConfig(max_failures=0),
                    callbacks=[_progress_callback(total, status_every_s)],
                ),
            )
        grid = tuner.fit()
    finally:
        ray.shutdown()
    records: list[dict[str, Any]] = []
    failures: list[dict[str, Any]] = []
    unfinished = 0
    for i in range(len(grid)):
        result = grid[i]
        metrics = result.metrics or {}
        if result.error is not None:
            cfg = result.config or {}
            failures.append(
                {
                    "config": cfg.get("config", plain(cfg)),
                    "seed": cfg.get("seed"),
                    "error": _error_line(result.error),
                }
            )
        elif "records" in metrics:
            records.extend(json.loads(metrics["records"]))
        else:
            unfinished += 1
    unfinished += max(0, total - len(grid))  # trials a search had not proposed yet
    return records, failures, unfinished


def _error_line(error: BaseException) -> str:
    text = str(error)
    for cls in ("TrialError", "SweepError"):
        if cls in text:  # the message of our own error, not the whole remote traceback
            return " ".join(text.split(f"{cls}: ")[-1].split())[:500]
    lines = [ln for ln in text.splitlines() if ln.strip()]
    return (lines[-1].strip() if lines else type(error).__name__)[:500]


def _param_space(plan: Mapping[str, Any]) -> dict[str, Any]:
    from ray import tune

    if plan["mode"] == "grid":
        return {
            "config": tune.grid_search(list(plan["configs"])),
            "seed": tune.grid_search(list(plan["seeds"])),
        }
    space: dict[str, Any] = {}
    for key, spec in plan["search"]["space"].items():
        ((kind, args),) = spec.items()
        space[key] = {
            "uniform": lambda a: tune.uniform(*a),
            "loguniform": lambda a: tune.loguniform(*a),
            "int": lambda a: tune.randint(a[0], a[1] + 1),  # randint excludes the upper end
            "choice": lambda a: tune.choice(a),
        }[kind](args)
    return space


def _tune_config(plan: Mapping[str, Any]) -> Any:
    from ray import tune

    if plan["mode"] == "grid":
        return tune.TuneConfig(
            trial_name_creator=_trial_name,
            trial_dirname_creator=_trial_name,
            reuse_actors=True,  # a worker keeps its imports from one trial to the next
        )
    from ray.tune.search.optuna import OptunaSearch

    search = plan["search"]
    return tune.TuneConfig(
        search_alg=OptunaSearch(seed=search["seed"]),
        metric=METRIC,
        mode="max",
        num_samples=search["num_samples"],
        max_concurrent_trials=search["max_concurrent"],
        reuse_actors=True,
        trial_dirname_creator=_trial_name,
    )


# -- results -----------------------------------------------------------------------------------


def _interval(values: Sequence[float]) -> tuple[float, float, float]:
    from .benchmark import seed_interval

    x = [float("nan") if v is None else float(v) for v in values]
    if not x:
        return float("nan"), float("nan"), float("nan")
    return seed_interval(x)


def config_tables(
    plan: Mapping[str, Any],
    records: Sequence[Mapping[str, Any]],
    failures: Sequence[Mapping[str, Any]],
) -> list[dict[str, Any]]:
    """Per configuration: a summary and one row per scenario (means over the seeds with 95 %
    bootstrap intervals, through agents.benchmark.group_rows)."""
    from .benchmark import ControllerSpec, group_rows, passive_spec

    by_config: dict[str, list[Mapping[str, Any]]] = {}
    params: dict[str, Any] = {}
    if plan["mode"] == "grid":
        for cid, spec in plan["configs"].items():
            by_config[cid], params[cid] = [], spec["params"]
    for rec in sorted(records, key=lambda r: (r["config"], r["seed"])):
        by_config.setdefault(rec["config"], []).append(rec)
        params[rec["config"]] = rec["params"]
    scenarios = plan["benchmark"]["scenarios"].split(",")
    out: list[dict[str, Any]] = []
    for cid, recs in by_config.items():
        rows, specs = [], []
        passive: dict[str, Mapping[str, Any]] = {}
        for rec in recs:
            member = f"{cid}/s{rec['seed']}"
            specs.append(ControllerSpec(member, passive_spec().make, group=cid))
            for row in rec["rows"]:
                if row["controller"] == TRAINED:
                    rows.append({**row, "controller": member})
                elif row["controller"] == "passive":
                    passive.setdefault(row["scenario"], row)
        grouped = {r["scenario"]: r for r in group_rows(rows, specs)} if rows else {}
        wall = _interval([r["train_wall_s"] for r in recs])
        table = []
        for sc in scenarios:
            g = grouped.get(sc)
            p = passive.get(sc, {})
            wk_ci = (g or {}).get("cabin_vertical_awk_ci95") or [None, None]
            red_ci = (g or {}).get("vertical_awk_reduction_pct_ci95") or [None, None]
            table.append(
                plain(
                    {
                        "config": cid,
                        "scenario": sc,
                        "seeds": len(recs),
                        "episodes": g["episodes"] if g else 0,
                        "passive_wk": p.get("cabin_vertical_awk"),
                        "wk": g["cabin_vertical_awk"] if g else None,
                        "wk_lo": wk_ci[0],
                        "wk_hi": wk_ci[1],
                        "reduction_pct": g["vertical_awk_reduction_pct"] if g else None,
                        "reduction_lo": red_ci[0],
                        "reduction_hi": red_ci[1],
                        "band_exits": g["band_exits"] if g else None,
                        "passive_band_exits": p.get("band_exits"),
                        "train_wall_s": wall[0],
                        "train_wall_lo": wall[1],
                        "train_wall_hi": wall[2],
                    }
                )
            )
        # Per seed, the mean over the scenarios; then the interval over the seeds.
        per_seed = []
        for rec in recs:
            vals = [
                r["vertical_awk_reduction_pct"]
                for r in rec["rows"]
                if r["controller"] == TRAINED and r["vertical_awk_reduction_pct"] is not None
            ]
            per_seed.append(float(np.mean(vals)) if vals else float("nan"))
        red = _interval(per_seed)
        fails = [f for f in failures if f.get("config") == cid]
        out.append(
            {
                "config": cid,
                "params": params.get(cid, {}),
                "label": params_label(params.get(cid, {})),
                "seeds_finished": [r["seed"] for r in recs],
                "failures": fails,
                "summary": plain(
                    {
                        "reduction_pct": red[0],
                        "reduction_lo": red[1],
                        "reduction_hi": red[2],
                        "band_exits": sum(r["band_exits"] or 0 for r in table),
                        "episodes": sum(r["episodes"] for r in table),
                        "train_wall_s": wall[0],
                        "train_wall_lo": wall[1],
                        "train_wall_hi": wall[2],
                    }
                ),
                "rows": table,
                "runs": [r.get("folder") for r in recs],
            }
        )
    if plan["mode"] == "search":  # best first; the grid keeps its own order
        out.sort(key=lambda t: _sort_key(t["summary"]["reduction_pct"]))
    return out


def _sort_key(reduction: float | None) -> float:
    return math.inf if reduction is None or not math.isfinite(reduction) else -reduction


def _ci(value: Any, lo: Any, hi: Any, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    text = fmt.format(value)
    if lo is None or hi is None:
        return text
    return f"{text} [{fmt.format(lo)}, {fmt.format(hi)}]"


def markdown(
    plan: Mapping[str, Any],
    tables: Sequence[Mapping[str, Any]],
    unfinished: int,
    command: str,
    wall_s: float,
) -> str:
    """results.md: a summary of every configuration, then one table per configuration."""
    bench = plan["benchmark"]
    seeds = ", ".join(map(str, plan["seeds"]))
    first = bench["seed"]
    lines = [
        f"# Sweep {plan['name']}: {plan['algo'].upper()} on {plan['env_id']}",
        "",
        f"Command: `{command}` ({wall_s:.0f} s this time).",
        "",
        f"Training seeds {seeds}; benchmark scenarios {bench['scenarios']}, "
        f"{bench['episodes']} episode(s) each on held-out seeds {first}.."
        f"{first + bench['episodes'] - 1}"
        + (f", crossing settings {bench['env_kwargs']}" if bench["env_kwargs"] else "")
        + ".",
        "",
    ]
    if unfinished:
        lines += [f"**Unfinished: {unfinished} trial(s)**: the same command resumes the sweep.", ""]
    lines += [
        "Mean over the training seeds [95 % bootstrap interval over the seeds]. Wk: ISO 2631-1 "
        "weighted r.m.s. cabin vertical acceleration (m/s²); reduction: against passive on the "
        "same crossings, positive is quieter; band exits: crossings with a gap outside its "
        "safe band, over all seeds and episodes; training: wall time of one train.py run (s).",
        "",
        "| configuration | parameters | seeds | Wk reduction % (mean of scenarios) | band exits "
        "| training (s) | failed |",
        "|---|---|---|---|---|---|---|",
    ]
    best = max(
        (t for t in tables if t["summary"]["reduction_pct"] is not None),
        key=lambda t: t["summary"]["reduction_pct"],
        default=None,
    )
    for t in tables:
        s = t["summary"]
        mark = " (best)" if t is best and len(tables) > 1 else ""
        lines.append(
            f"| {t['config']}{mark} | {t['label']} | {len(t['seeds_finished'])} | "
            f"{_ci(s['reduction_pct'], s['reduction_lo'], s['reduction_hi'], '{:+.1f}')} | "
            f"{s['band_exits']}/{s['episodes']} | "
            f"{_ci(s['train_wall_s'], s['train_wall_lo'], s['train_wall_hi'], '{:.0f}')} | "
            f"{len(t['failures'])} |"
        )
    for t in tables:
        seeds_done = ", ".join(map(str, t["seeds_finished"])) or "none"
        lines += [
            "",
            f"## {t['config']}: {t['label']}",
            "",
            f"Seeds finished: {seeds_done}.",
            "",
            "| scenario | passive Wk | Wk | reduction % | band exits | passive band exits "
            "| training (s) |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in t["rows"]:
            exits = "-" if r["band_exits"] is None else f"{r['band_exits']}/{r['episodes']}"
            p_exits = (
                "-"
                if r["passive_band_exits"] is None
                else (f"{r['passive_band_exits']}/{bench['episodes']}")
            )
            lines.append(
                f"| {r['scenario']} | {_ci(r['passive_wk'], None, None, '{:.4f}')} | "
                f"{_ci(r['wk'], r['wk_lo'], r['wk_hi'], '{:.4f}')} | "
                f"{_ci(r['reduction_pct'], r['reduction_lo'], r['reduction_hi'], '{:+.1f}')} | "
                f"{exits} | {p_exits} | "
                f"{_ci(r['train_wall_s'], r['train_wall_lo'], r['train_wall_hi'], '{:.0f}')} |"
            )
        for f in t["failures"]:
            lines.append(f"\nFailed: seed {f.get('seed')}: {f['error']}")
    return "\n".join(lines) + "\n"


def csv_text(tables: Sequence[Mapping[str, Any]]) -> str:
    """results.csv: one line per configuration and scenario, plus its mean over scenarios."""
    keys = [
        "config",
        "parameters",
        "scenario",
        "seeds",
        "episodes",
        "passive_wk",
        "wk",
        "wk_lo",
        "wk_hi",
        "reduction_pct",
        "reduction_lo",
        "reduction_hi",
        "band_exits",
        "passive_band_exits",
        "train_wall_s",
        "train_wall_lo",
        "train_wall_hi",
    ]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=keys, lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    for t in tables:
        label = json.dumps(t["params"], sort_keys=True)
        for row in t["rows"]:
            writer.writerow({**row, "parameters": label})
        writer.writerow(
            {
                **t["summary"],
                "config": t["config"],
                "parameters": label,
                "scenario": "mean",
                "seeds": len(t["seeds_finished"]),
            }
        )
    return buf.getvalue()


def plot_reductions(tables: Sequence[Mapping[str, Any]], path: Path) -> None:
    """reduction.png: per configuration, the Wk reduction of each scenario and their mean,
    each with its 95 % interval over the seeds."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    from maglev_env.fileio import atomic_path

    scenarios = [r["scenario"] for r in tables[0]["rows"]] if tables else []
    series = [*scenarios, "mean"] if len(scenarios) > 1 else scenarios
    fig = Figure(figsize=(max(6.0, 1.2 * len(tables) + 3.0), 4.5))
    ax = fig.add_subplot()
    width = 0.8 / max(len(series), 1)
    x = np.arange(len(tables))
    for k, name in enumerate(series):
        vals, lo, hi = [], [], []
        for t in tables:
            r = (
                t["summary"]
                if name == "mean"
                else next(row for row in t["rows"] if row["scenario"] == name)
            )
            v = r["reduction_pct"]
            v = float("nan") if v is None else v
            vals.append(v)
            lo.append(v - r["reduction_lo"] if r["reduction_lo"] is not None else 0.0)
            hi.append(r["reduction_hi"] - v if r["reduction_hi"] is not None else 0.0)
        style = {"color": "k", "marker": "s", "ms": 7} if name == "mean" else {"marker": "o"}
        ax.errorbar(
            x + (k - (len(series) - 1) / 2) * width,
            vals,
            yerr=[lo, hi],
            ls="none",
            capsize=3,
            label=name,
            **style,
        )
    ax.axhline(0.0, color="grey", lw=0.8)
    labels = [t["label"].replace(", ", "\n") for t in tables]
    if tables and tables[0]["config"].startswith("c"):
        labels = [f"{t['config'][:3]}\n{label}" for t, label in zip(tables, labels, strict=True)]
    ax.set_xticks(x, labels, fontsize=7)
    ax.set_ylabel("Wk reduction against passive (%)")
    ax.set_title("Mean over training seeds, 95 % bootstrap interval", fontsize=10)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")


def write_results(
    out: Path,
    plan: Mapping[str, Any],
    records: Sequence[Mapping[str, Any]],
    failures: Sequence[Mapping[str, Any]],
    unfinished: int,
    command: str,
    wall_s: float,
) -> str:
    """results.md, results.csv, results.json and reduction.png in ``out``; returns the
    markdown."""
    from maglev_env.fileio import atomic_write_text

    tables = config_tables(plan, records, failures)
    text = markdown(plan, tables, unfinished, command, wall_s)
    atomic_write_text(out / "results.md", text)
    atomic_write_text(out / "results.csv", csv_text(tables))
    data = {
        "command": command,
        "plan": plan,
        "unfinished": unfinished,
        "configurations": tables,
        "failures": list(failures),
        "trials": [{k: v for k, v in r.items() if k != "key"} for r in records],
    }
    atomic_write_text(out / "results.json", json.dumps(plain(data), indent=2) + "\n")
    if tables:
        plot_reductions(tables, out / "reduction.png")
    return text


# -- command line ------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Hyperparameter sweeps and multi-seed training on Ray Tune, each trial a "
        "train.py run scored on the held-out benchmark (see the module docstring of "
        "agents/sweep.py for the sweep file).",
    )
    p.add_argument("sweep_file", nargs="?", type=Path, help="the sweep file (YAML)")
    p.add_argument(
        "--check",
        action="store_true",
        help="check the sweep file and list its configurations; runs nothing",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a tiny built-in sweep (2 configurations x 2 seeds, 2048 steps each)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default runs/sweeps/NAME); the same folder resumes",
    )
    p.add_argument(
        "--address",
        default=None,
        help="an existing Ray cluster (e.g. auto or ray://host:10001); default: a "
        "local Ray on this machine",
    )
    p.add_argument(
        "--storage",
        default=None,
        help="Tune's storage_path, shared by every node on a cluster (default OUT/tune)",
    )
    p.add_argument(
        "--cpus",
        type=int,
        default=None,
        help="CPUs of the local Ray, one trial each (default: all cores)",
    )
    p.add_argument(
        "--verbose",
        type=int,
        choices=(0, 1, 2),
        default=0,
        help="Tune's own status output (default 0: the sweep's progress lines only)",
    )
    p.add_argument(
        "--status-every",
        type=float,
        default=60.0,
        help="seconds between progress status lines (default 60)",
    )
    return p


def describe(plan: Mapping[str, Any]) -> str:
    """What ``--check`` prints: the configurations (or the search space) and the trials."""
    bench = plan["benchmark"]
    lines = [
        f"sweep {plan['name']}: {plan['algo'].upper()} on {plan['env_id']}, seeds "
        f"{', '.join(map(str, plan['seeds']))}, {n_trials(plan)} trial(s)",
        f"benchmark: {bench['scenarios']}, {bench['episodes']} episode(s) from seed "
        f"{bench['seed']}",
    ]
    if plan["mode"] == "grid":
        for cid, spec in plan["configs"].items():
            steps = spec["entry"].get("total_timesteps", "default")
            lines.append(f"  {cid}: {params_label(spec['params'])} ({steps} steps)")
    else:
        search = plan["search"]
        lines.append(
            f"  Optuna: {search['num_samples']} configurations, sampler seed "
            f"{search['seed']}, every seed of each in one trial"
        )
        lines += [f"  {key}: {spec}" for key, spec in search["space"].items()]
    return "\n".join(lines)


def _require_tune(plan: Mapping[str, Any]) -> None:
    try:
        import ray  # noqa: F401
        from ray import tune  # noqa: F401

        if plan["mode"] == "search":
            import optuna  # noqa: F401
    except ImportError as exc:
        raise SweepError(
            f"{exc.name or 'ray'} is not installed: pip install -e '.[train,sweep]'"
        ) from None


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    argv_list = list(sys.argv[1:] if argv is None else argv)
    command = " ".join([PROG, *argv_list])
    start = time.monotonic()
    try:
        if args.quick == (args.sweep_file is not None):
            raise SweepError("give a sweep file or --quick (one of them)")
        if args.cpus is not None and args.cpus < 1:
            raise SweepError(f"--cpus must be >= 1, got {args.cpus}")
        if args.cpus is not None and args.address is not None:
            raise SweepError("--cpus applies to the local Ray; a cluster has its own")
        sweep = quick_sweep() if args.quick else load_sweep(args.sweep_file)
        plan = make_plan(sweep)
        if args.check:
            print(describe(plan))
            return 0
        _require_tune(plan)
        out = args.out if args.out is not None else Path("runs") / "sweeps" / sweep.name
        resumed = prepare_out(out, plan)
    except SweepError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    if resumed:
        print(f"[sweep] {out} was started before: resuming", flush=True)
    records, failures, unfinished = run_sweep(
        plan, out, args.address, args.storage, args.cpus, args.verbose, args.status_every
    )
    text = write_results(
        out.absolute(), plan, records, failures, unfinished, command, time.monotonic() - start
    )
    print(text)
    print(f"files in {out}/ ({time.monotonic() - start:.0f} s)")
    if unfinished:
        print(
            f"{PROG}: {unfinished} trial(s) unfinished; run the same command to resume",
            file=sys.stderr,
        )
        return 130
    if failures:
        print(f"{PROG}: {len(failures)} trial(s) failed (see results.md)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
