"""Training of Stable-Baselines3 agents on the maglev environments (the logic behind train.py).

A run folder holds everything needed to reuse and to reproduce the run:

- ``config.yml``: the resolved configuration (command line, algorithm, environment id and
  arguments, hyperparameters, seed, thread counts, package versions);
- ``tb/``: tensorboard logs; ``monitor.csv``: every training episode in SB3's Monitor format
  (VecMonitor's file: ``stable_baselines3.common.monitor.load_results(RUN)`` reads it, so do
  SB3's and the zoo's plotting tools);
- ``checkpoints/``: periodic model checkpoints;
- ``best_model.zip``: the best model by periodic evaluation on held-out seeds (the same
  crossings at every evaluation), and
  ``evaluations.npz``: the evaluation history;
- ``final_model.zip`` (or ``interrupted_model.zip`` after SIGINT / SIGTERM), and the
  observation normaliser to use with any of the models: ``vecnormalize.npz`` (plain arrays,
  what agents.controllers reads) and ``vecnormalize.pkl`` (the VecNormalize pickle, for
  Stable-Baselines3);
- ``learning_curve.png``: training episode returns and evaluation returns against steps;
- ``.maglev_run``: the marker (maglev_env.fileio) that lets ``--overwrite`` replace the folder.

A curriculum: the entry's ``stages``, a list of ``{timesteps: N, env_kwargs: {...}}``, trains the
first N steps on the environment arguments of each stage in turn (set over the entry's
``env_kwargs``; for example calm crossings first, so that the ride is learnt before the gusts),
and the rest of ``total_timesteps`` on the entry's own. The vehicles, the normaliser's
statistics and the step count carry over from one stage to the next; evaluation is the same
throughout.

Every argument is checked before anything is written. Every file is written atomically (a
temporary file renamed over the old one), so an interrupted run never leaves a truncated one;
``monitor.csv`` alone is appended to, a flushed line as each episode ends (SB3's writer), so a
run that is killed keeps its finished episodes. A
new run folder is written in place; an existing one replaced with ``overwrite`` is only
replaced at the end: the new run is written to a hidden folder beside it and swapped in, so a
run that fails leaves the previous one intact. SIGINT (Ctrl-C) and SIGTERM stop the training
at the next step, save the model so far and raise :class:`TrainingInterrupted`; further signals
are ignored until everything is saved.

Seeds: the training vehicles are seeded ``seed + i``; evaluation uses ``seed + 10_000``; the
benchmark (agents.benchmark) uses seeds from 1_000_000, never used here.
"""

from __future__ import annotations

import contextlib
import copy
import inspect
import json
import math
import os
import platform
import re
import shutil
import signal
import sys
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import yaml
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from maglev_env.control.shield import ShieldSpec
from maglev_env.envs import ENV_IDS, env_defaults
from maglev_env.envs.maglev_bridge import _config
from maglev_env.fileio import (
    OutputFolderError,
    atomic_path,
    atomic_write_text,
    check_output_folder,
    check_writable,
    make_temp_folder,
    replace_folder,
    write_marker,
)

from .controllers import NORMALISER_FILE, ObsNormaliser
from .dotted import set_dotted
from .residual import check_residual
from .sb3_vec_env import MaglevSB3VecEnv

# sbx_sac: SAC of sbx-rl (Stable-Baselines3 on JAX); tqc: TQC of sb3-contrib (the algos extra).
ALGOS = ("ppo", "sac", "td3", "tqc", "sbx_sac")
_EXTRA_ALGOS = {"tqc": ("sb3_contrib", "TQC"), "sbx_sac": ("sbx", "SAC")}
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
REPO_ROOT = HYPERPARAMS_DIR.parents[1]
EVAL_SEED_OFFSET = 10_000
RUN_KIND = "run"  # the kind of marker of a train.py run folder

# Keys of a hyperparameter entry that configure the run rather than the algorithm.
RUN_KEYS = (
    "n_envs",
    "total_timesteps",
    "normalize",
    "env_kwargs",
    "eval_env_kwargs",
    "eval_freq",
    "n_eval_episodes",
    "checkpoint_freq",
    "action_noise",
    "base",
    "residual_scale",
    "shield",
    "stages",
)
# The rl-baselines3-zoo's names of run keys: an entry may use either (not both), and is read
# with the names on the right.
ZOO_KEYS = {"n_timesteps": "total_timesteps"}
ZOO_NOISE_KEYS = {"noise_type": "type", "noise_std": "sigma"}
# The top-level key of a hyperparameter file whose entries (keyed by environment id) hold what
# only train.py reads: the zoo passes every key of an entry that it does not know to the
# algorithm, and reads no top-level key but the environment ids.
TRAIN_ONLY = "train.py"
# VecNormalize's arguments by kind (the rest are checked by VecNormalize itself).
_NORMALIZE_FLAGS = ("norm_obs", "norm_reward")
_NORMALIZE_POSITIVE = ("clip_obs", "clip_reward", "gamma", "epsilon")
# Arguments of the algorithm classes that train() sets itself.
_SET_BY_TRAIN = ("self", "env", "seed", "device", "tensorboard_log", "verbose", "_init_setup_model")


@dataclass
class TrainArgs:
    """Arguments of train.py (see ``python train.py --help``)."""

    algo: str = "ppo"
    env_id: str = "MaglevBridge-v1"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    total_timesteps: int | None = None
    n_envs: int | None = None
    seed: int = 0
    config: Path | None = None
    out: Path | None = None
    overwrite: bool = False
    progress_bar: bool = True
    verbose: int = 0
    threads: int = 1
    # ``--set``: dotted key -> value, applied in order over the hyperparameter entry.
    overrides: dict[str, Any] = field(default_factory=dict)


class TrainingInterrupted(Exception):
    """Training stopped by a signal; the model so far is saved in ``out`` (None: nothing was)."""

    def __init__(self, signum: int, out: Path | None = None) -> None:
        self.signum = signum
        self.out = out
        name = signal.Signals(signum).name
        where = f"the model so far is in {out}" if out is not None else "nothing was saved"
        super().__init__(f"training interrupted by {name}; {where}")

    @property
    def exit_code(self) -> int:
        """The shell convention for a process stopped by a signal: 128 + the signal number."""
        return 128 + self.signum


def _algo_class(algo: str) -> Any:
    if algo in _EXTRA_ALGOS:
        import importlib

        module, name = _EXTRA_ALGOS[algo]
        try:
            return getattr(importlib.import_module(module), name)
        except ImportError as exc:
            raise ValueError(
                f"algo {algo} needs {module} ({exc}): pip install -e '.[train,algos]'"
            ) from None
    from stable_baselines3 import PPO, SAC, TD3

    return {"ppo": PPO, "sac": SAC, "td3": TD3}[algo]


def _one_line(text: str) -> str:
    return " ".join(text.split())


def load_hyperparams(algo: str, env_id: str, path: Path | None = None) -> dict[str, Any]:
    """The hyperparameter entry of ``env_id`` in ``path`` (default agents/hyperparams/ALGO.yml).

    Raises FileNotFoundError, or ValueError with a one-line message for a file that is not
    YAML, not a mapping, or whose entry is missing or not a mapping.
    """
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file {path} does not exist")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"hyperparameter file {path} is not UTF-8 text") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ValueError(
            f"hyperparameter file {path} is not valid YAML: {exc.problem or exc}{where}"
        ) from None
    except yaml.YAMLError as exc:
        raise ValueError(
            f"hyperparameter file {path} is not valid YAML: {_one_line(str(exc))}"
        ) from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ValueError(
            f"hyperparameter file {path} must map environment ids to entries, "
            f"got a {type(data).__name__}"
        )
    if env_id not in data:
        raise ValueError(f"{path} has no entry for {env_id!r} (entries: {sorted(map(str, data))})")
    entry = data[env_id]
    if not isinstance(entry, dict):
        raise ValueError(
            f"{path}: the entry {env_id!r} must be a mapping of hyperparameters, got {entry!r}"
        )
    entry = dict(entry)
    own = data.get(TRAIN_ONLY) or {}
    if not isinstance(own, dict) or not isinstance(own.get(env_id) or {}, dict):
        raise ValueError(
            f"{path}: {TRAIN_ONLY} must map environment ids to mappings of run keys, got {own!r}"
        )
    own = dict(own.get(env_id) or {})
    both = sorted(set(map(str, own)) & set(map(str, entry)))
    if both:
        raise ValueError(f"{path}: {both} set both in {env_id} and in {TRAIN_ONLY}.{env_id}")
    return zoo_names_to_train({**entry, **own}, f"{path} ({env_id})")


def zoo_names_to_train(entry: dict[str, Any], source: str) -> dict[str, Any]:
    """``entry`` with the zoo's names (n_timesteps, noise_type, noise_std) as train.py's."""
    entry = dict(entry)
    for zoo, own in ZOO_KEYS.items():
        if zoo in entry:
            if own in entry:
                raise ValueError(f"{source}: give {zoo} (the zoo's name) or {own}, not both")
            entry[own] = entry.pop(zoo)
    noise = {own: entry.pop(zoo) for zoo, own in ZOO_NOISE_KEYS.items() if zoo in entry}
    if noise:
        if entry.get("action_noise") is not None:
            raise ValueError(
                f"{source}: give noise_type and noise_std (the zoo's names) or action_noise, "
                "not both"
            )
        entry["action_noise"] = noise
    return entry


class _ValueLoader(yaml.SafeLoader):
    """YAML with 1e-4 read as a number (YAML 1.1 wants a dot: 1.0e-4), for ``--set`` values."""


class _ValueDumper(yaml.SafeDumper):
    """Quotes the strings that _ValueLoader would read as numbers."""


for _cls in (_ValueLoader, _ValueDumper):
    _cls.add_implicit_resolver(
        "tag:yaml.org,2002:float",
        re.compile(r"^[-+]?(?:[0-9][0-9_]*\.?[0-9_]*|\.[0-9_]+)[eE][-+]?[0-9]+$"),
        list("-+0123456789."),
    )


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["key=value", ...]`` (train.py's ``--set``) as {dotted key: value}; values are YAML.

    A key given twice keeps its last value, applied where the last one stands.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise ValueError(
                f"--set takes KEY=VALUE with a key such as learning_rate or "
                f"policy_kwargs.net_arch, got {item!r}"
            )
        try:
            value = yaml.load(text, Loader=_ValueLoader)  # a SafeLoader: no objects
        except yaml.YAMLError as exc:
            raise ValueError(
                f"--set {key}: the value {text!r} is not YAML: {_one_line(str(exc))}"
            ) from None
        out.pop(key, None)
        out[key] = value
    return out


def format_override(key: str, value: Any) -> str:
    """The ``--set`` argument that :func:`parse_overrides` reads back as ``{key: value}``."""
    text = yaml.dump(
        _plain(value), Dumper=_ValueDumper, default_flow_style=True, width=1_000_000
    ).strip()
    return f"{key}={text.removesuffix('...').strip()}"  # a scalar's end-of-document marker


def apply_overrides(entry: dict[str, Any], overrides: dict[str, Any], algo: str) -> dict[str, Any]:
    """The hyperparameter ``entry`` with the ``--set`` values in it (dotted keys reach into
    nested mappings, creating missing ones); an unknown top-level key is refused."""
    allowed = _allowed_hyperparams(algo) | set(RUN_KEYS) | set(ZOO_KEYS) | set(ZOO_NOISE_KEYS)
    entry = copy.deepcopy(entry)
    for key, value in overrides.items():
        parts = key.split(".")
        if parts[0] in ZOO_NOISE_KEYS:
            parts = ["action_noise", ZOO_NOISE_KEYS[parts[0]], *parts[1:]]
        parts[0] = ZOO_KEYS.get(parts[0], parts[0])
        if parts[0] not in allowed:
            raise ValueError(
                f"--set {key}: unknown {algo.upper()} hyperparameter(s) [{parts[0]!r}]; "
                f"allowed: {sorted(_allowed_hyperparams(algo))}, and the run keys "
                f"{list(RUN_KEYS)}"
            )
        try:
            set_dotted(entry, parts, value)
        except ValueError as exc:
            raise ValueError(f"--set {key}: {exc}") from None
    return entry


def _positive_int(value: Any, name: str, source: str) -> int:
    # YAML reads 3.0e6 as a float: whole numbers are accepted as such.
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{source}: {name} must be an integer >= 1, got {value!r}")
    if isinstance(value, float) and not (math.isfinite(value) and value.is_integer()):
        raise ValueError(f"{source}: {name} must be an integer >= 1, got {value!r}")
    if value < 1:
        raise ValueError(f"{source}: {name} must be an integer >= 1, got {value!r}")
    return int(value)


def _mapping(value: Any, name: str, source: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{source}: {name} must be a mapping, got {value!r}")
    return dict(value)


def _allowed_hyperparams(algo: str) -> set[str]:
    allowed = set(inspect.signature(_algo_class(algo).__init__).parameters) - set(_SET_BY_TRAIN)
    allowed.discard("action_noise")  # built from the run key action_noise
    return allowed


def check_hyperparams(algo: str, hyperparams: dict[str, Any], source: str) -> None:
    """Refuse keys that the algorithm's constructor does not take (typos, another algorithm's)."""
    allowed = _allowed_hyperparams(algo)
    unknown = sorted(set(map(str, hyperparams)) - allowed)
    if unknown:
        raise ValueError(
            f"{source}: unknown {algo.upper()} hyperparameter(s) {unknown}; allowed: "
            f"{sorted(allowed)}, and the run keys {list(RUN_KEYS)}"
        )


def _check_normalize(value: Any, source: str) -> dict[str, Any] | None:
    if value is None or value is False:
        return None
    if not isinstance(value, dict):
        raise ValueError(
            f"{source}: normalize must be a mapping of VecNormalize arguments, or null, "
            f"got {value!r}"
        )
    from stable_baselines3.common.vec_env import VecNormalize

    allowed = set(inspect.signature(VecNormalize.__init__).parameters) - {"self", "venv"}
    allowed.discard("training")
    unknown = sorted(set(map(str, value)) - allowed)
    if unknown:
        raise ValueError(
            f"{source}: unknown normalize argument(s) {unknown}; allowed: {sorted(allowed)}"
        )
    for key, item in value.items():
        # VecNormalize takes them as they come: a string fails inside the first update.
        if key in _NORMALIZE_FLAGS and not isinstance(item, bool):
            raise ValueError(f"{source}: normalize.{key} must be true or false, got {item!r}")
        if key in _NORMALIZE_POSITIVE and not (
            isinstance(item, (int, float)) and not isinstance(item, bool) and 0 < item < math.inf
        ):
            raise ValueError(
                f"{source}: normalize.{key} must be a number in (0, inf), got {item!r}"
            )
    if "gamma" in value and not 0 < value["gamma"] <= 1:
        raise ValueError(f"{source}: normalize.gamma must be in (0, 1], got {value['gamma']!r}")
    return dict(value) or None


def _check_action_noise(value: Any, algo: str, source: str) -> dict[str, Any] | None:
    if value is None or value is False:
        return None
    if algo == "ppo":
        raise ValueError(
            f"{source}: action_noise applies to the off-policy algorithms "
            f"{[a for a in ALGOS if a != 'ppo']}, not ppo"
        )
    if not isinstance(value, dict) or set(value) - {"type", "sigma"}:
        raise ValueError(
            f"{source}: action_noise must be a mapping {{type: normal, sigma: S}}, got {value!r}"
        )
    if value.get("type", "normal") != "normal":
        raise ValueError(f"{source}: action_noise type must be 'normal', got {value['type']!r}")
    sigma = value.get("sigma", 0.1)
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not 0 <= sigma < 10:
        raise ValueError(f"{source}: action_noise sigma must be a number in [0, 10), got {sigma!r}")
    return dict(value)


def _check_env_kwargs(kwargs: dict[str, Any], env_id: str, name: str) -> None:
    """Build the task configuration the environment would build, to report a bad argument now."""
    reserved = {"on_bridge", "num_envs", "base", "residual_scale", "shield", "reseed", "bridge"}
    clash = sorted(reserved & set(kwargs))
    if clash:
        raise ValueError(f"{name}: {clash} cannot be set as environment arguments")
    try:
        _config(_ranges(kwargs), env_defaults(env_id)[0])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: {_one_line(str(exc))}") from None


def make_vec_env(
    env_id: str,
    env_kwargs: dict[str, Any],
    n_envs: int,
    seed: int,
    normalize: dict[str, Any] | None,
    training: bool = True,
    base: str | None = None,
    residual_scale: float = 1.0,
    shield: Any = None,
):
    """MaglevSB3VecEnv -> VecMonitor -> VecNormalize (if ``normalize``).

    ``base``: the agent learns a residual on this controller (agents.residual); ``shield``:
    the safety layer (maglev_env.control.shield) between the agent and the vehicle.
    """
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

    on_bridge, registered = env_defaults(env_id)
    venv: VecEnv = MaglevSB3VecEnv(
        num_envs=n_envs,
        on_bridge=on_bridge,
        base=base,
        residual_scale=residual_scale,
        shield=shield,
        reseed=None if training else seed,
        **_ranges({**registered, **env_kwargs}),
    )
    venv.seed(seed)
    venv = VecMonitor(venv)
    if normalize:
        venv = VecNormalize(venv, training=training, **normalize)
    return venv


def _ranges(kwargs: dict[str, Any]) -> dict[str, Any]:
    # YAML and JSON give lists; the environment takes (low, high) tuples.
    return {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}


def resolve(args: TrainArgs) -> dict[str, Any]:
    """The full configuration of a run (what config.yml records), every part of it checked.

    Raises ValueError (one line, naming the parameter) or FileNotFoundError; writes nothing.
    """
    if args.env_id not in ENV_IDS:
        raise ValueError(f"env_id must be one of {ENV_IDS}, got {args.env_id!r}")
    if not isinstance(args.env_kwargs, dict):
        raise ValueError(f"env_kwargs must be a mapping, got {args.env_kwargs!r}")
    for name in ("n_envs", "total_timesteps"):
        value = getattr(args, name)
        if value is not None:
            _positive_int(value, name, "arguments")
    _positive_int(args.threads, "threads", "arguments")
    hp_path = Path(args.config or HYPERPARAMS_DIR / f"{args.algo}.yml")
    hp = load_hyperparams(args.algo, args.env_id, args.config)
    source = f"{hp_path} ({args.env_id})"
    if not isinstance(args.overrides, dict):
        raise ValueError(f"overrides must be a mapping, got {args.overrides!r}")
    if args.overrides:
        hp = apply_overrides(hp, args.overrides, args.algo)
        source += " with --set"
    run = {k: hp.pop(k) for k in RUN_KEYS if k in hp}
    check_hyperparams(args.algo, hp, source)
    # The arguments the id's registration passes (v0: its reward weights), then the file's,
    # then the command line's: config.yml records what the environment was made with.
    registered = env_defaults(args.env_id)[1]
    env_kwargs = {
        **registered,
        **_mapping(run.get("env_kwargs"), "env_kwargs", source),
        **args.env_kwargs,
    }
    eval_kwargs = {**env_kwargs, **_mapping(run.get("eval_env_kwargs"), "eval_env_kwargs", source)}
    for key in ("speed_kmh", "wind_speed", "load"):
        if key in args.env_kwargs:  # a scenario the user fixed applies to evaluation too
            eval_kwargs[key] = args.env_kwargs[key]
    _check_env_kwargs(env_kwargs, args.env_id, "env_kwargs")
    _check_env_kwargs(eval_kwargs, args.env_id, "eval_env_kwargs")
    n_envs = args.n_envs or _positive_int(run.get("n_envs", 4), "n_envs", source)
    total = args.total_timesteps or _positive_int(
        run.get("total_timesteps", 100_000), "total_timesteps", source
    )
    stages = _check_stages(run.get("stages"), env_kwargs, total, args.env_id, source)
    eval_freq = _positive_int(run.get("eval_freq", 50_000), "eval_freq", source)
    base = run.get("base")
    scale = run.get("residual_scale", 1.0)
    if isinstance(scale, bool) or not isinstance(scale, (int, float)):
        raise ValueError(f"{source}: residual_scale must be a number, got {scale!r}")
    residual_scale = float(scale)
    try:
        check_residual(base, residual_scale)
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
    try:
        shield = ShieldSpec.parse(run.get("shield"))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{source}: shield: {_one_line(str(exc))}") from None
    return {
        "algo": args.algo,
        "env_id": args.env_id,
        "seed": args.seed,
        "n_envs": n_envs,
        "total_timesteps": total,
        "env_kwargs": env_kwargs,
        "eval_env_kwargs": eval_kwargs,
        "stages": stages,
        "normalize": _check_normalize(run.get("normalize"), source),
        "eval_freq": eval_freq,
        "n_eval_episodes": _positive_int(run.get("n_eval_episodes", 2), "n_eval_episodes", source),
        "checkpoint_freq": _positive_int(
            run.get("checkpoint_freq", eval_freq), "checkpoint_freq", source
        ),
        "action_noise": _check_action_noise(run.get("action_noise"), args.algo, source),
        "base": base,
        "residual_scale": residual_scale,
        "shield": None if shield is None else shield.to_dict(),
        "hyperparams": hp,
        "hyperparams_file": _shown(hp_path),
        "set": _plain(args.overrides),
        "threads": args.threads,
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "versions": _versions(args.algo),
    }


def _check_stages(
    value: Any, env_kwargs: dict[str, Any], total: int, env_id: str, source: str
) -> list[dict[str, Any]]:
    """The curriculum stages, each with its full environment arguments (config.yml)."""
    if value is None:
        return []
    if not isinstance(value, list) or not value:
        raise ValueError(f"{source}: stages must be a non-empty list, got {value!r}")
    stages = []
    for i, stage in enumerate(value):
        name = f"stages[{i}]"
        stage = _mapping(stage, name, source)
        unknown = set(stage) - {"timesteps", "env_kwargs"}
        if unknown:
            raise ValueError(
                f"{source}: {name} takes timesteps and env_kwargs, got {sorted(unknown)}"
            )
        steps = _positive_int(stage.get("timesteps"), f"{name}.timesteps", source)
        kwargs = {**env_kwargs, **_mapping(stage.get("env_kwargs"), f"{name}.env_kwargs", source)}
        _check_env_kwargs(kwargs, env_id, f"{name}.env_kwargs")
        stages.append({"timesteps": steps, "env_kwargs": kwargs})
    staged = sum(st["timesteps"] for st in stages)
    if staged >= total:
        raise ValueError(
            f"{source}: the stages take {staged} steps, which leaves none of total_timesteps "
            f"({total}) for the last stage; total_timesteps must be > {staged}"
        )
    return stages


def _shown(path: Path) -> str:
    """``path`` relative to the repository when inside it (what another checkout would use)."""
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def _versions(algo: str = "ppo") -> dict[str, str]:
    import importlib

    import gymnasium
    import stable_baselines3
    import torch

    import maglev_env

    versions = {
        "python": platform.python_version(),
        "maglev_env": str(maglev_env.__version__),
        "stable_baselines3": str(stable_baselines3.__version__),
        "torch": str(torch.__version__),
        "gymnasium": str(gymnasium.__version__),
        "numpy": str(np.__version__),
    }
    extra = {"tqc": ["sb3_contrib"], "sbx_sac": ["sbx", "jax", "flax", "optax"]}
    for name in extra.get(algo, []):
        versions[name] = str(getattr(importlib.import_module(name), "__version__", "unknown"))
    return versions


def set_threads(n: int) -> dict[str, int | None]:
    """Use ``n`` threads in torch and numba; returns the counts in effect.

    torch's inter-op count can be set once per process only, before any parallel work: a later
    call keeps the count in effect. numba's count is bounded by ``NUMBA_NUM_THREADS`` (the
    pool size fixed at import); None when numba is not installed.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"threads must be an integer >= 1, got {n!r}")
    import torch

    torch.set_num_threads(n)
    with contextlib.suppress(RuntimeError):
        torch.set_num_interop_threads(n)
    counts: dict[str, int | None] = {
        "torch": torch.get_num_threads(),
        "torch_interop": torch.get_num_interop_threads(),
        "numba": None,
    }
    try:
        import numba
    except ImportError:
        return counts
    pool = int(getattr(numba.config, "NUMBA_NUM_THREADS", 1))
    numba.set_num_threads(min(n, pool))
    counts["numba"] = int(numba.get_num_threads())
    return counts


_JAX_ALGOS = ("sbx_sac",)


def set_xla_threads(n: int) -> int | None:
    """One thread (``n`` = 1) for XLA, the compiler under JAX: it reads ``XLA_FLAGS`` when
    its first computation starts, so this holds only before that. Flags that already set the
    count are kept (None: the count is theirs)."""
    flags = os.environ.get("XLA_FLAGS", "")
    if "intra_op_parallelism_threads" in flags or "xla_cpu_multi_thread_eigen" in flags:
        return None
    one = n == 1
    os.environ["XLA_FLAGS"] = (
        f"{flags} --xla_cpu_multi_thread_eigen={str(not one).lower()} "
        f"intra_op_parallelism_threads={n}"
    ).strip()
    return n


def default_out(algo: str, env_id: str, seed: int) -> Path:
    return Path("runs") / f"{algo}_{env_id.split('-')[0].lower()}_seed{seed}"


def check_out(out: Path, overwrite: bool) -> bool:
    """Check the run folder ``out`` before anything is written; True if it will be replaced.

    Refused: a file; the current folder or a parent of it; the repository or a parent of it;
    a non-empty folder without ``overwrite``; with ``overwrite``, a folder that is not a run
    folder (no run marker) or that holds other run folders; a location that is not writable.
    """
    replaces = check_output_folder(out, RUN_KIND, overwrite, "--out", protected=(REPO_ROOT,))
    # Where files will be created: beside a folder that is replaced, in an empty one, or in
    # the nearest existing parent of a new one.
    target = out.absolute().parent if replaces else out.absolute()
    while not target.exists():
        target = target.parent
    try:
        check_writable(target)
    except OSError as exc:
        raise OutputFolderError(f"--out {out}: {exc}") from None
    return replaces


def save_model(model: Any, path: Path) -> Path:
    """``model.save`` to ``path`` (.zip) through a temporary file: never a truncated zip."""
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_name(path.name + ".zip")
    with atomic_path(path) as tmp:
        # The tensorboard folder may be a temporary one (see train); nothing needs it later.
        model.save(tmp, exclude=["tensorboard_log"])
    return path


def save_normaliser(venv: Any, folder: Path) -> None:
    """vecnormalize.pkl (the VecNormalize pickle) and vecnormalize.npz (plain arrays)."""
    with atomic_path(folder / "vecnormalize.pkl") as tmp:
        venv.save(str(tmp))
    ObsNormaliser.from_vec_normalize(venv).save(folder / NORMALISER_FILE)


class _Signals:
    """SIGINT and SIGTERM while training: stop and save instead of dying mid-write.

    Before :meth:`defer` a signal raises :class:`TrainingInterrupted` at once (nothing to
    save yet); after it, the first signal is recorded for the training loop to stop at its
    next step, and every later one is ignored, so a second Ctrl-C cannot cut a save short. A
    signal ignored when the process started (a background job) stays ignored, as Python does
    for SIGINT. Handlers can only be set in the main thread; elsewhere nothing changes.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.received: int | None = None
        self.deferred = False
        self._previous: dict[int, Any] = {}

    def __enter__(self) -> _Signals:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                previous = signal.getsignal(sig)
                if previous is signal.SIG_IGN:
                    continue
                self._previous[sig] = signal.SIG_DFL if previous is None else previous
                signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)

    def defer(self) -> None:
        self.deferred = True

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        # No printing here: a handler that writes to a stream the interrupted code is writing
        # to raises "reentrant call".
        if self.received is not None:
            return
        self.received = signum
        if not self.deferred:
            self.deferred = True
            raise TrainingInterrupted(signum)


class _Stop(BaseCallback):
    """Ends model.learn at the step after a signal; says when training starts."""

    def __init__(self, signals: _Signals, message: str) -> None:
        super().__init__()
        self.signals, self.message = signals, message

    def _on_training_start(self) -> None:
        if self.message:  # once: a curriculum's later stages start training again
            print(self.message, file=sys.stderr, flush=True)
            self.message = ""

    def _on_step(self) -> bool:
        return self.signals.received is None


class _Eval(EvalCallback):
    """EvalCallback that writes its files atomically and stops evaluating on a signal."""

    def __init__(
        self,
        eval_env: Any,
        signals: _Signals,
        folder: Path,
        n_eval_episodes: int,
        eval_freq: int,
        verbose: int,
    ) -> None:
        super().__init__(
            eval_env,
            callback_on_new_best=_SaveBest(folder / "best_model.zip"),
            callback_after_eval=_KeepEvaluations(folder / ".evaluations.partial.npz", folder),
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            log_path=str(folder),
            best_model_save_path=None,
            deterministic=True,
            verbose=verbose,
        )
        self.signals = signals
        # np.savez writes here; _KeepEvaluations renames it to evaluations.npz once complete.
        self.log_path = str(folder / ".evaluations.partial")

    def _on_step(self) -> bool:
        if self.signals.received is not None:
            return False
        return super()._on_step()

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        # Called at every evaluation step: an evaluation (minutes on the bridge) is abandoned.
        if self.signals.received is not None:
            raise TrainingInterrupted(self.signals.received)
        super()._log_success_callback(locals_, globals_)


class _SaveBest(BaseCallback):
    def __init__(self, path: Path) -> None:
        super().__init__()
        self.path = path

    def _on_step(self) -> bool:
        save_model(self.model, self.path)
        return True


class _KeepEvaluations(BaseCallback):
    def __init__(self, partial: Path, folder: Path) -> None:
        super().__init__()
        self.partial, self.folder = partial, folder

    def _on_step(self) -> bool:
        if self.partial.is_file():
            os.replace(self.partial, self.folder / "evaluations.npz")
        return True


class _Checkpoint(BaseCallback):
    """CheckpointCallback with atomic saves."""

    def __init__(self, save_freq: int, folder: Path, prefix: str) -> None:
        super().__init__()
        self.save_freq, self.folder, self.prefix = save_freq, folder, prefix

    def _init_callback(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            save_model(self.model, self.folder / f"{self.prefix}_{self.num_timesteps}_steps.zip")
        return True


def train(args: TrainArgs) -> Path:
    """Train, save everything in the run folder (see the module docstring), return the folder.

    Raises ValueError, FileNotFoundError, FileExistsError or OutputFolderError (a ValueError)
    before anything is written; :class:`TrainingInterrupted` after SIGINT or SIGTERM, once the
    model so far is saved.
    """
    cfg = resolve(args)
    out = Path(args.out) if args.out is not None else default_out(args.algo, args.env_id, args.seed)
    check_out(out, args.overwrite)
    cfg["thread_counts"] = set_threads(args.threads)
    if args.algo in _JAX_ALGOS:
        cfg["thread_counts"]["xla"] = set_xla_threads(args.threads)

    with _Signals() as signals:
        residual = _pipeline_kwargs(cfg)
        venv = make_vec_env(
            cfg["env_id"],
            cfg["env_kwargs"],
            cfg["n_envs"],
            cfg["seed"],
            cfg["normalize"],
            **residual,
        )
        eval_env = None
        try:
            eval_env = make_vec_env(
                cfg["env_id"],
                cfg["eval_env_kwargs"],
                1,
                cfg["seed"] + EVAL_SEED_OFFSET,
                cfg["normalize"],
                training=False,
                **residual,
            )
            if cfg["normalize"]:
                eval_env.norm_reward = False
            model = _make_model(cfg, venv, args.verbose)
            _run(cfg, args, model, venv, eval_env, out, signals)
        finally:
            venv.close()
            if eval_env is not None:
                eval_env.close()
    if signals.received is not None:
        raise TrainingInterrupted(signals.received, out)
    return out


def _make_model(cfg: dict[str, Any], venv: Any, verbose: int) -> Any:
    from stable_baselines3.common.noise import NormalActionNoise

    hp = dict(cfg["hyperparams"])
    policy = hp.pop("policy", "MlpPolicy")
    if cfg["action_noise"]:
        sigma = float(cfg["action_noise"].get("sigma", 0.1))
        n = venv.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), sigma * np.ones(n))
    try:
        return _algo_class(cfg["algo"])(
            policy, venv, seed=cfg["seed"], device="cpu", verbose=verbose, **hp
        )
    except (TypeError, ValueError, KeyError, AssertionError) as exc:
        where = " with --set" if cfg["set"] else ""
        raise ValueError(
            f"{cfg['hyperparams_file']} ({cfg['env_id']}){where}: the {cfg['algo'].upper()} "
            f"hyperparameters are not accepted: {_one_line(str(exc))}"
        ) from None


def _run(
    cfg: dict[str, Any],
    args: TrainArgs,
    model: Any,
    venv: Any,
    eval_env: Any,
    out: Path,
    signals: _Signals,
) -> None:
    """Learn in ``out`` (or in a folder beside it that replaces it at the end) and save."""
    from stable_baselines3.common.callbacks import CallbackList

    replaces = check_out(out, args.overwrite)  # again: setting up took a while
    created = not out.exists()
    if replaces:
        folder = make_temp_folder(out, RUN_KIND, tool="train.py")
        where = f"{folder} (replaces {out} when done)"
    else:
        out.mkdir(parents=True, exist_ok=True)
        folder, where = out, str(out)
    learning = False
    try:
        if not replaces:
            write_marker(folder, RUN_KIND, tool="train.py")
        atomic_write_text(folder / "config.yml", yaml.safe_dump(_plain(cfg), sort_keys=False))
        model.tensorboard_log = str(folder / "tb")
        monitor = _MonitorFile(folder / "monitor.csv", cfg["env_id"])
        monitor.attach(venv)
        n_envs = cfg["n_envs"]
        callbacks = CallbackList(
            [
                _Stop(
                    signals,
                    f"training {cfg['algo'].upper()} on {cfg['env_id']} for "
                    f"{cfg['total_timesteps']} steps in {where}; Ctrl-C stops and saves",
                ),
                _Eval(
                    eval_env,
                    n_eval_episodes=cfg["n_eval_episodes"],
                    eval_freq=max(cfg["eval_freq"] // n_envs, 1),
                    verbose=args.verbose,
                    signals=signals,
                    folder=folder,
                ),
                _Checkpoint(
                    max(cfg["checkpoint_freq"] // n_envs, 1), folder / "checkpoints", cfg["algo"]
                ),
            ]
        )
        signals.defer()  # from here a signal stops training and the model is saved
        learning = True
        start = time.perf_counter()
        # TrainingInterrupted comes from inside an evaluation: the model is as after its last
        # update.
        with contextlib.suppress(TrainingInterrupted):
            _learn_stages(cfg, args, model, venv, callbacks, signals, monitor)
        wall = time.perf_counter() - start
        monitor.detach(venv)
        final = "final_model" if signals.received is None else "interrupted_model"
        if signals.received is not None:
            name = signal.Signals(signals.received).name
            print(
                f"\n{name}: saving the model so far to {out / final}.zip",
                file=sys.stderr,
                flush=True,
            )
        save_model(model, folder / f"{final}.zip")
        if cfg["normalize"]:
            save_normaliser(venv, folder)
        summary = {
            "wall_time_s": wall,
            "timesteps": int(model.num_timesteps),
            "fps": model.num_timesteps / wall if wall > 0 else None,
            "final_model": final,
            "interrupted_by": None
            if signals.received is None
            else signal.Signals(signals.received).name,
        }
        atomic_write_text(folder / "training.json", json.dumps(summary, indent=2) + "\n")
        learning_curve(folder)
    except BaseException:
        if not learning:  # nothing of value yet: leave no folder that blocks a rerun
            shutil.rmtree(folder, ignore_errors=True)
            if folder == out and not created:
                out.mkdir(exist_ok=True)
        elif replaces:
            print(f"train: the unfinished run is kept in {folder}", file=sys.stderr)
        raise
    if replaces:
        try:
            check_out(out, args.overwrite)  # unchanged since the start?
        except (OutputFolderError, FileExistsError) as exc:
            raise OutputFolderError(f"{exc}; the new run is kept in {folder}") from None
        replace_folder(folder, out)


def _learn_stages(
    cfg: dict[str, Any],
    args: TrainArgs,
    model: Any,
    venv: Any,
    callbacks: Any,
    signals: _Signals,
    monitor: _MonitorFile | None = None,
) -> None:
    """Learn through the curriculum stages, then on ``venv``, whose normaliser ends with the
    statistics of the last stage learnt; every stage's episodes go to ``monitor``.

    Each stage's vehicles are new (seeded as the run's), its normaliser continues the
    statistics of the one before, and the step count runs on (``reset_num_timesteps=False``).
    """
    plan = [*cfg["stages"], {"timesteps": cfg["total_timesteps"], "env_kwargs": None}]
    current, done = venv, 0
    try:
        for i, stage in enumerate(plan):
            last = stage["env_kwargs"] is None
            if i > 0 or not last:
                new = venv if last else _stage_env(cfg, stage["env_kwargs"])
                if monitor is not None and not last:
                    monitor.attach(new)
                if cfg["normalize"]:
                    new.obs_rms, new.ret_rms = current.obs_rms.copy(), current.ret_rms.copy()
                if current is not venv:
                    current.close()
                current = new
                model.set_env(current)  # the next learn() resets the new vehicles
            steps = cfg["total_timesteps"] - done if last else stage["timesteps"]
            if steps > 0:
                model.learn(
                    steps,
                    callback=callbacks,
                    progress_bar=args.progress_bar,
                    tb_log_name=cfg["algo"],
                    reset_num_timesteps=i == 0,
                )
            done = int(model.num_timesteps)
            if signals.received is not None:
                break
    finally:
        if current is not venv:
            # Interrupted in a stage: its normaliser is the one to save with the model.
            if cfg["normalize"]:
                venv.obs_rms, venv.ret_rms = current.obs_rms.copy(), current.ret_rms.copy()
            current.close()


def _pipeline_kwargs(cfg: dict[str, Any]) -> dict[str, Any]:
    """The base and shield arguments of a run's environments (config.yml's keys)."""
    return {
        "base": cfg["base"],
        "residual_scale": cfg["residual_scale"],
        "shield": cfg.get("shield"),
    }


def _stage_env(cfg: dict[str, Any], env_kwargs: dict[str, Any]) -> Any:
    residual = _pipeline_kwargs(cfg)
    return make_vec_env(
        cfg["env_id"], env_kwargs, cfg["n_envs"], cfg["seed"], cfg["normalize"], **residual
    )


class _MonitorFile:
    """The run's ``monitor.csv``, written by SB3's VecMonitor (its ResultsWriter and format).

    VecMonitor opens its file when it is made, but the training environments are made before
    the run folder exists (the model built on them is one of the checks that come before
    anything is written): the file is given to the VecMonitor once the folder is there. Each
    curriculum stage's VecMonitor appends to it, with the times counted from the first's start.
    """

    def __init__(self, path: Path, env_id: str) -> None:
        self.path, self.env_id = path, env_id
        self.t_start: float | None = None

    def attach(self, venv: Any) -> None:
        from stable_baselines3.common.monitor import ResultsWriter

        monitor = _vec_monitor(venv)
        if self.t_start is None:
            self.t_start = monitor.t_start
            header = {"t_start": self.t_start, "env_id": self.env_id}
            ResultsWriter(str(self.path), header=header).close()
        monitor.t_start = self.t_start
        # Every writer appends (O_APPEND): the rows of one stage never overwrite another's.
        monitor.results_writer = ResultsWriter(str(self.path), override_existing=False)

    def detach(self, venv: Any) -> None:
        """Close the file (before the folder may be renamed into place)."""
        monitor = _vec_monitor(venv)
        if monitor.results_writer is not None:
            monitor.results_writer.close()
            monitor.results_writer = None


def _vec_monitor(venv: Any) -> Any:
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecMonitor

    while not isinstance(venv, VecMonitor):
        if not isinstance(venv, VecEnvWrapper):
            raise TypeError(f"no VecMonitor in {venv!r}")
        venv = venv.venv
    return venv


def learning_curve(out: Path) -> Path | None:
    """Plot training and evaluation returns of a run folder to learning_curve.png."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    from stable_baselines3.common.monitor import LoadMonitorResultsError, load_results
    from stable_baselines3.common.results_plotter import X_TIMESTEPS, ts2xy

    fig, ax = plt.subplots(figsize=(7, 4))
    try:
        episodes = load_results(str(out))
    except LoadMonitorResultsError:
        episodes = None
    # A run stopped before its first episode ended has none.
    if episodes is not None and len(episodes):
        # Against the steps of the finished episodes, as SB3's and the zoo's plots do.
        steps, returns = ts2xy(episodes, X_TIMESTEPS)
        ax.plot(steps, returns, ".", ms=3, alpha=0.5, label="training episodes")
    evals = out / "evaluations.npz"
    if evals.is_file():
        ev = np.load(evals)
        results = ev["results"]
        mean = results.mean(axis=1)
        # The range of the episodes, not a standard deviation: one gap termination among a
        # few evaluation crossings makes a symmetric band meaningless.
        ax.errorbar(
            ev["timesteps"],
            mean,
            yerr=np.stack([mean - results.min(axis=1), results.max(axis=1) - mean]),
            fmt="o-",
            color="tab:red",
            capsize=3,
            label="evaluation (held-out seeds): mean, min-max",
        )
    cfg = yaml.safe_load((out / "config.yml").read_text())
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_yscale("symlog")
    ax.set_title(f"{cfg['algo'].upper()} on {cfg['env_id']}, seed {cfg['seed']}", fontsize=10)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "learning_curve.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return path


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "__dataclass_fields__"):
        return _plain(asdict(obj))
    return obj
