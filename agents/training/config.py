"""The run configuration of train.py: the hyperparameter files and their entries, the
``--set`` overrides, the checks of every run key and environment argument, and
:func:`resolve`, which gives the full configuration that a run's config.yml records.
"""

from __future__ import annotations

import collections.abc
import copy
import importlib
import inspect
import math
import platform
import re
import sys
import types
import typing
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import yaml

import maglev_env
from maglev_env.control.residual import check_residual
from maglev_env.control.shield import ShieldSpec
from maglev_env.envs import ENV_IDS, env_defaults
from maglev_env.envs.maglev_bridge import task_config

from ..runfolder import read_yaml
from .balance import check_balance
from .dotted import set_dotted
from .paired import check_twin

# sbx_sac: SAC of sbx-rl (Stable-Baselines3 on JAX); tqc: TQC of sb3-contrib (the algos extra);
# ars: sb3-contrib's ARS, each direction's candidates on one crossing (agents.training.paired_ars).
ALGOS = ("ppo", "sac", "td3", "tqc", "sbx_sac", "ars")
_EXTRA_ALGOS = {
    "tqc": ("sb3_contrib", "TQC"),
    "sbx_sac": ("sbx", "SAC"),
    "ars": ("agents.training.paired_ars", "PairedARS"),
}
HYPERPARAMS_DIR = Path(__file__).parents[1] / "hyperparams"
REPO_ROOT = HYPERPARAMS_DIR.parents[1]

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
    "balance_wind_bin_ms",
    "twin_baseline",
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


def _algo_class(algo: str) -> Any:
    if algo in _EXTRA_ALGOS:
        module, name = _EXTRA_ALGOS[algo]
        try:
            return getattr(importlib.import_module(module), name)
        except ImportError as exc:
            raise ValueError(
                f"algo {algo} needs {module} ({exc}): pip install -e '.[train,algos]'"
            ) from None
    # On use: Stable-Baselines3 imports torch (seconds); the checks of a configuration need
    # neither.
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
    data = read_yaml(path, "hyperparameter file")  # one-line ValueError for a bad file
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


# Ranges of the algorithms' numeric hyperparameters (their types come from the constructors'
# annotations): (low, high, low included, high included); None: unbounded on that side.
_HYPERPARAM_RANGES: dict[str, tuple[float | None, float | None, bool, bool]] = {
    "learning_rate": (0.0, None, False, False),
    "n_steps": (1, None, True, False),
    "batch_size": (1, None, True, False),
    "n_epochs": (1, None, True, False),
    "gamma": (0.0, 1.0, False, True),
    "gae_lambda": (0.0, 1.0, True, True),
    "clip_range": (0.0, None, False, False),
    "clip_range_vf": (0.0, None, False, False),
    "ent_coef": (0.0, None, True, False),
    "vf_coef": (0.0, None, True, False),
    "max_grad_norm": (0.0, None, False, False),
    "sde_sample_freq": (-1, None, True, False),
    "target_kl": (0.0, None, False, False),
    "stats_window_size": (1, None, True, False),
    "buffer_size": (1, None, True, False),
    "learning_starts": (0, None, True, False),
    "tau": (0.0, 1.0, False, True),
    "train_freq": (1, None, True, False),
    "gradient_steps": (-1, None, True, False),
    "target_update_interval": (1, None, True, False),
    "policy_delay": (1, None, True, False),
    "target_policy_noise": (0.0, None, True, False),
    "target_noise_clip": (0.0, None, True, False),
    "top_quantiles_to_drop_per_net": (0, None, True, False),
}


def _fits(value: Any, hint: Any) -> bool | None:
    """Whether a YAML value fits a constructor annotation: True, False, or None (cannot tell)."""
    if hint is inspect.Parameter.empty or hint is Any or isinstance(hint, str):
        return None
    origin = typing.get_origin(hint)
    if origin is typing.Union or (hasattr(types, "UnionType") and origin is types.UnionType):
        verdicts = [_fits(value, arm) for arm in typing.get_args(hint)]
        if True in verdicts:
            return True
        return False if all(v is False for v in verdicts) else None
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return _whole(value)
    if hint is float:
        return _real(value)
    if hint is str:
        return isinstance(value, str)
    if hint is dict or origin is dict:
        return isinstance(value, dict)
    if hint in (list, tuple) or origin in (list, tuple):
        if not isinstance(value, (list, tuple)):
            return False
        args = typing.get_args(hint)
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                return False
            verdicts = [_fits(v, a) for v, a in zip(value, args, strict=True)]
            return False if False in verdicts else (True if all(verdicts) else None)
        return True
    if origin is type or hint is type or origin is collections.abc.Callable:
        return False  # YAML holds no classes or functions
    if isinstance(hint, type):
        return isinstance(value, hint)
    return None


def _whole(value: Any) -> bool:
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return isinstance(value, float) and math.isfinite(value) and value.is_integer()


def _real(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _kinds(hint: Any) -> list[str]:
    """An annotation in words, its arms that YAML can give only."""
    origin = typing.get_origin(hint)
    if origin is typing.Union or (hasattr(types, "UnionType") and origin is types.UnionType):
        words = [w for arm in typing.get_args(hint) for w in _kinds(arm)]
        return list(dict.fromkeys(words))
    names = {
        type(None): "null",
        bool: "true or false",
        int: "an integer",
        float: "a finite number",
        str: "a string",
        dict: "a mapping",
        list: "a list",
        tuple: "a list",
    }
    try:
        word = names.get(origin or hint)
    except TypeError:  # an unhashable annotation
        word = None
    return [word] if word else []


def _allowed(hint: Any, limits: tuple[float | None, float | None, bool, bool] | None) -> str:
    """What a hyperparameter may be, in words: "an integer >= 1", "a finite number > 0 or
    null"."""
    words = _kinds(hint)
    if limits is not None:
        numeric = next((w for w in words if w in ("an integer", "a finite number")), None)
        if numeric is None:
            words.insert(0, "a number")
            numeric = "a number"
        words[words.index(numeric)] = f"{numeric} {_bounds(*limits)}"
    return " or ".join(words)


def _bounds(low: float | None, high: float | None, low_in: bool, high_in: bool) -> str:
    if high is None:
        return f">= {low}" if low_in else f"> {low}"
    return f"in {'[' if low_in else '('}{low}, {high}{']' if high_in else ')'}"


def check_hyperparam_values(algo: str, hyperparams: dict[str, Any], source: str) -> dict[str, Any]:
    """Check every hyperparameter's value against the type the algorithm's constructor
    declares and the range it may take (what a value of the wrong type would otherwise break
    only once training has started); returns ``hyperparams`` with whole numbers given as floats
    (YAML's 2.048e3) as integers where an integer is declared."""
    params = inspect.signature(_algo_class(algo).__init__).parameters
    out = dict(hyperparams)
    for key, value in hyperparams.items():
        if key not in params:
            continue
        hint = params[key].annotation
        limits = _HYPERPARAM_RANGES.get(key)
        allowed = _allowed(hint, limits)
        if _fits(value, hint) is False:
            raise ValueError(
                f"{source}: {key} must be {allowed or 'of another type'}, got {value!r}"
            )
        if hint is int and isinstance(value, float):
            out[key] = value = int(value)
        number = value[0] if isinstance(value, (list, tuple)) and value else value
        if limits is not None and _real(number):
            low, high, low_in, high_in = limits
            ok = (low is None or number > low or (low_in and number == low)) and (
                high is None or number < high or (high_in and number == high)
            )
            if not ok:
                raise ValueError(f"{source}: {key} must be {allowed}, got {value!r}")
    return out


def _check_normalize(value: Any, source: str) -> dict[str, Any] | None:
    if value is None or value is False:
        return None
    if not isinstance(value, dict):
        raise ValueError(
            f"{source}: normalize must be a mapping of VecNormalize arguments, or null, "
            f"got {value!r}"
        )
    from stable_baselines3.common.vec_env import VecNormalize  # on use, as _algo_class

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
        task_config(_ranges(kwargs), env_defaults(env_id)[0])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: {_one_line(str(exc))}") from None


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
    hp = check_hyperparam_values(args.algo, hp, source)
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
        "balance_wind_bin_ms": check_balance(run.get("balance_wind_bin_ms"), source),
        "twin_baseline": check_twin(run.get("twin_baseline", False), source),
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
    stages: list[dict[str, Any]] = []
    for i, stage in enumerate(value):
        name = f"stages[{i}]"
        stage = _mapping(stage, name, source)
        unknown = set(stage) - {"timesteps", "env_kwargs", "env_id"}
        if unknown:
            raise ValueError(
                f"{source}: {name} takes timesteps, env_kwargs and env_id, got {sorted(unknown)}"
            )
        steps = _positive_int(stage.get("timesteps"), f"{name}.timesteps", source)
        stage_id = stage.get("env_id", env_id)
        if stage_id not in ENV_IDS:
            raise ValueError(f"{source}: {name}.env_id must be one of {ENV_IDS}, got {stage_id!r}")
        if env_defaults(stage_id)[1] != env_defaults(env_id)[1]:
            # Another version's defaults would change the observation the policy is built on.
            raise ValueError(
                f"{source}: {name}.env_id {stage_id} has other defaults than the run's {env_id}; "
                "a stage may change the route (bridge or ground) of the same version only"
            )
        kwargs = {**env_kwargs, **_mapping(stage.get("env_kwargs"), f"{name}.env_kwargs", source)}
        _check_env_kwargs(kwargs, stage_id, f"{name}.env_kwargs")
        stages.append({"timesteps": steps, "env_kwargs": kwargs, "env_id": stage_id})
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
    import stable_baselines3  # on use: the run's packages, torch among them (seconds)
    import torch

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
