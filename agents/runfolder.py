"""Run folders: their files read through one validating reader, the lock that lets one process
write a folder at a time, and the leftovers of interrupted replacements.

    python -m agents.runfolder clean runs/            # remove stale leftovers under runs/
    python -m agents.runfolder clean runs/ --dry-run  # only list them, with the live locks

**Reading.** Every file of a run folder or plan that the tools read back is read here:
:func:`read_yaml` and :func:`read_mapping` (one-line errors naming the file, and the line and
column of a YAML syntax error), :func:`read_config` (a train.py ``config.yml``, every key the
benchmark and publish use checked), :func:`read_schedule` (a scheduled run's
``schedule.yml``), :func:`find_model` (a model zip with its run's config and normaliser, also for
a checkpoint in ``RUN/checkpoints/``) and :func:`check_run` (a complete run folder: the config
reads, the model zip is whole, the normaliser loads). Errors are :class:`RunFolderError`, a
ValueError with a one-line message.

**The lock.** A process that writes a run folder (train.py, ``train.py --schedule``,
agents.tools.publish, a sweep, the benchmark) holds its lock, the file ``.NAME.lock`` beside the
folder ``NAME``: an exclusive ``flock`` that the system releases when the process ends, however
it ends, and the owner's pid, host, tool and start time as JSON. A lock file whose lock is not
held is stale (its process is gone) and is taken over. Another process asking for a held lock
gets :class:`RunFolderLocked`, a one-line error naming the owner. Without ``flock`` (a file
system that lacks it) the pid decides: the lock is held while that process runs on this host.
A process may take a lock it already holds (re-entrant); :func:`lock_scope` keeps the locks
taken inside it until it ends (train.py holds its run folder through the benchmark after
training).

**Leftovers.** A replaced folder is written beside its destination as ``.NAME.partial-XXXX``
and swapped in at the end (maglev_env.fileio); the previous version is moved to
``.NAME.old-XXXX`` for the instant of the swap. A process killed in between leaves them, as it
leaves ``.NAME.lock`` and the hidden temporary files of atomic writes. :func:`leftovers` finds
those no live process owns; ``clean`` removes them, except that an ``.old`` folder whose
destination is missing (a swap cut short) is renamed back to it.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import socket
import sys
import time
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from maglev_env.control.residual import check_residual
from maglev_env.control.schedule import ScheduleSpec
from maglev_env.control.shield import ShieldSpec
from maglev_env.envs import ENV_IDS, env_defaults
from maglev_env.envs.maglev_bridge import task_config
from maglev_env.fileio import MARKER, read_marker
from maglev_env.task import TaskConfig

from .controllers import MODEL_CLASSES, NORMALISER_FILE, ObsNormaliser

__all__ = [
    "CONFIG_FILE",
    "CONTROLLER_ENV_KEYS",
    "EXPERTS_DIR",
    "LOCK_SUFFIX",
    "MODEL_FILES",
    "SCHEDULE_FILE",
    "SCHEDULE_FORMAT",
    "Leftover",
    "ModelFiles",
    "Owner",
    "RunConfig",
    "RunFolderError",
    "RunFolderLocked",
    "check_creatable",
    "check_run",
    "clean",
    "find_model",
    "hold",
    "leftovers",
    "lock_owner",
    "lock_path",
    "lock_scope",
    "main",
    "owner_info",
    "read_config",
    "read_json",
    "read_mapping",
    "read_schedule",
    "read_yaml",
]

CONFIG_FILE = "config.yml"
MODEL_FILES = ("best_model.zip", "final_model.zip", "interrupted_model.zip")
NORMALISER_FILES = ("vecnormalize.npz", "vecnormalize.pkl")  # the plain arrays first
CHECKPOINTS_DIR = "checkpoints"
SCHEDULE_FILE = "schedule.yml"
SCHEDULE_FORMAT = 1
EXPERTS_DIR = "experts"
# The environment arguments a run's controller is trained with, and is benchmarked and blended
# in a schedule with, whatever the scenario (read from its config.yml's env_kwargs).
CONTROLLER_ENV_KEYS = (
    "control",
    "observation",
    "sensor_noise_std",
    "history",
    "force_limit_fraction",
    "control_dt",
    "estimator_deck",
    "deck_observer",
    "estimator_settle_s",
)
LOCK_SUFFIX = ".lock"
PROG = "python -m agents.runfolder"
# The names maglev_env.fileio gives the folders of a replacement and the temporary files of
# atomic writes (and of its writability probe).
_LEFTOVER_DIR = re.compile(r"^\.(?P<name>.+)\.(?P<kind>partial|old)-[0-9a-f]{8}$")
_TEMP_FILE = re.compile(r"^\..+\.[0-9a-f]{8}\.(tmp|probe)(\.[^.]+)?$|^\.evaluations\.partial\.npz$")
_LOCK_FILE = re.compile(r"^\.(?P<name>.+)\.lock$")
_CHECKPOINT = re.compile(r"^(?P<prefix>.+)_(?P<steps>[0-9]+)_steps\.zip$")


class RunFolderError(ValueError):
    """A run-folder or plan file that cannot be used as it is (a one-line message)."""


class RunFolderLocked(RunFolderError):
    """A folder that another live process is writing."""


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


# -- files ------------------------------------------------------------------------------------


def read_yaml(path: str | os.PathLike[str], what: str = "file") -> Any:
    """The YAML document in ``path`` (None for an empty file); RunFolderError naming the file
    (and for a syntax error its line and column) when it is missing, unreadable, not UTF-8 or
    not YAML."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RunFolderError(f"{what} {path} does not exist") from None
    except IsADirectoryError:
        raise RunFolderError(f"{what} {path} is a folder, not a file") from None
    except UnicodeDecodeError:
        raise RunFolderError(f"{what} {path} is not UTF-8 text") from None
    except OSError as exc:
        raise RunFolderError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = _one_line(exc.problem or exc)
        raise RunFolderError(f"{what} {path} is not valid YAML: {problem}{where}") from None
    except yaml.YAMLError as exc:
        raise RunFolderError(f"{what} {path} is not valid YAML: {_one_line(exc)}") from None


def read_mapping(path: str | os.PathLike[str], what: str = "file") -> dict[str, Any]:
    """:func:`read_yaml` of a file that must hold a non-empty mapping."""
    data = read_yaml(path, what)
    if data is None:
        raise RunFolderError(f"{what} {path} is empty")
    if not isinstance(data, dict):
        raise RunFolderError(
            f"{what} {path} must be a mapping of keys, got a {type(data).__name__}"
        )
    return {str(k): v for k, v in data.items()}


def read_json(path: str | os.PathLike[str], what: str = "file") -> dict[str, Any]:
    """A JSON file that must hold an object; RunFolderError naming the file otherwise."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunFolderError(f"{what} {path} does not exist") from None
    except UnicodeDecodeError:
        raise RunFolderError(f"{what} {path} is not UTF-8 text") from None
    except ValueError as exc:
        raise RunFolderError(f"{what} {path} is not valid JSON: {_one_line(exc)}") from None
    except OSError as exc:
        raise RunFolderError(f"{what} {path} cannot be read: {exc.strerror or exc}") from None
    if not isinstance(data, dict):
        raise RunFolderError(f"{what} {path} must hold a JSON object, got {type(data).__name__}")
    return data


def check_creatable(path: str | os.PathLike[str], option: str = "--out") -> Path:
    """Check that the folder ``path`` is or can be made, and written in: it is a folder (or
    missing) and its nearest existing parent is a writable folder. RunFolderError otherwise;
    creates nothing."""
    # Looked up in maglev_env.fileio at each call: the tests replace it there.
    from maglev_env.fileio import check_writable

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"{option} {path} is a file, not a folder")
    target = path.absolute()
    while not target.exists() and not target.is_symlink():
        target = target.parent
    if not target.is_dir():
        raise RunFolderError(f"{option} {path}: {target} is a file, not a folder")
    try:
        check_writable(target)
    except OSError as exc:
        raise RunFolderError(f"{option} {path}: {exc}") from None
    return path


# -- config.yml -------------------------------------------------------------------------------


@dataclass(frozen=True)
class RunConfig:
    """The keys of a train.py ``config.yml`` that the benchmark and publish use, checked."""

    path: Path
    data: dict[str, Any]
    algo: str
    env_id: str | None = None
    seed: int | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    eval_env_kwargs: dict[str, Any] = field(default_factory=dict)
    base: str | None = None
    residual_scale: float = 1.0
    shield: Any = None  # maglev_env.control.shield.ShieldSpec or None
    normalised: bool = False  # the observations went through a VecNormalize

    def needs(self) -> list[str]:
        """What the model needs besides itself, in words."""
        out = []
        if self.base is not None:
            out.append(f"the {self.base} base")
        if self.normalised:
            out.append("its normaliser")
        return out


def _kwargs(data: Mapping[str, Any], key: str, path: Path, env_id: str | None) -> dict[str, Any]:
    value = data.get(key)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise RunFolderError(f"{path}: {key} must be a mapping, got {value!r}")
    kwargs = {str(k): v for k, v in value.items()}
    on_bridge = env_defaults(env_id)[0] if env_id is not None else True
    ranges = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
    try:
        task_config(ranges, on_bridge)
    except (TypeError, ValueError) as exc:
        raise RunFolderError(f"{path}: {key}: {_one_line(exc)}") from None
    return kwargs


def read_config(path: str | os.PathLike[str]) -> RunConfig:
    """Read and check a run's ``config.yml`` (RunFolderError naming the file and the key).

    ``algo`` is required; ``env_id``, ``seed``, ``env_kwargs``, ``eval_env_kwargs``, ``base``,
    ``residual_scale``, ``shield`` and ``normalize`` are checked when present (the environment
    arguments as the environment itself checks them).
    """
    path = Path(path)
    data = read_mapping(path, "run configuration")
    if "algo" not in data:
        raise RunFolderError(f"{path} has no algo: not the config.yml of a train.py run")
    algo = data["algo"]
    if algo not in MODEL_CLASSES:
        raise RunFolderError(f"{path}: algo must be one of {sorted(MODEL_CLASSES)}, got {algo!r}")
    env_id = data.get("env_id")
    if env_id is not None and env_id not in ENV_IDS:
        raise RunFolderError(f"{path}: env_id must be one of {list(ENV_IDS)}, got {env_id!r}")
    seed = data.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise RunFolderError(f"{path}: seed must be an integer >= 0, got {seed!r}")
    env_kwargs = _kwargs(data, "env_kwargs", path, env_id)
    eval_kwargs = _kwargs(data, "eval_env_kwargs", path, env_id)
    base = data.get("base")
    scale = data.get("residual_scale", 1.0)
    try:
        check_residual(base, scale)
    except ValueError as exc:
        raise RunFolderError(f"{path}: {_one_line(exc)}") from None
    try:
        shield = ShieldSpec.parse(data.get("shield"))
    except (TypeError, ValueError) as exc:
        raise RunFolderError(f"{path}: shield: {_one_line(exc)}") from None
    normalize = data.get("normalize")
    if normalize is not None and normalize is not False and not isinstance(normalize, dict):
        raise RunFolderError(
            f"{path}: normalize must be a mapping of VecNormalize arguments or null, "
            f"got {normalize!r}"
        )
    norm_obs = normalize.get("norm_obs", True) if isinstance(normalize, dict) else False
    if not isinstance(norm_obs, bool):
        raise RunFolderError(f"{path}: normalize.norm_obs must be true or false, got {norm_obs!r}")
    for key in ("hyperparams",):
        if data.get(key) is not None and not isinstance(data[key], dict):
            raise RunFolderError(f"{path}: {key} must be a mapping, got {data[key]!r}")
    return RunConfig(
        path=path,
        data=data,
        algo=str(algo),
        env_id=env_id,
        seed=seed,
        env_kwargs=env_kwargs,
        eval_env_kwargs=eval_kwargs,
        base=base,
        residual_scale=float(scale),
        shield=shield,
        normalised=norm_obs,
    )


# -- models -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelFiles:
    """A model zip and what it runs with: its normaliser and its run's config (None: none)."""

    model: Path
    normaliser: Path | None
    config: RunConfig | None
    run: Path | None  # the run folder the config is from
    checkpoint: bool = False

    @property
    def config_path(self) -> Path | None:
        return None if self.config is None else self.config.path


def _checkpoint_normalisers(model: Path) -> list[Path]:
    """Where the normaliser saved with a checkpoint lies (SB3's names:
    PREFIX_vecnormalize_N_steps.npz, else .pkl); none for a zip not named as a checkpoint."""
    match = _CHECKPOINT.match(model.name)
    if match is None:
        return []
    stem = f"{match['prefix']}_vecnormalize_{match['steps']}_steps"
    return [model.parent / (stem + suffix) for suffix in (".npz", ".pkl")]


def find_model(path: str | os.PathLike[str]) -> ModelFiles:
    """The model of a run folder (its best, else final, else interrupted model) or a model zip,
    with the config and normaliser of its run.

    A zip in ``RUN/checkpoints/`` is a checkpoint of RUN: RUN's config.yml and the normaliser
    saved with the checkpoint. Any other zip takes the config.yml and normaliser beside it. A
    config that says the observations were normalised, with no normaliser found, is an error:
    the model would run on raw observations. Paths are taken as they are (no patterns).
    """
    p = Path(path)
    if p.is_dir():
        model = next((p / f for f in MODEL_FILES if (p / f).is_file()), None)
        if model is None:
            raise RunFolderError(f"run folder {p} holds none of {', '.join(MODEL_FILES)}")
    elif p.is_file():
        if p.suffix != ".zip":
            raise RunFolderError(f"model file {p} is not a .zip saved by Stable-Baselines3")
        model = p
    else:
        raise RunFolderError(f"model path {p} does not exist")
    folder = model.parent
    checkpoint = False
    run: Path | None = folder if (folder / CONFIG_FILE).exists() else None
    if run is None and folder.name == CHECKPOINTS_DIR and (folder.parent / CONFIG_FILE).exists():
        run, checkpoint = folder.parent, True
    candidates = (
        _checkpoint_normalisers(model) if checkpoint else [folder / f for f in NORMALISER_FILES]
    )
    normaliser = next((f for f in candidates if f.is_file()), None)
    config = read_config(run / CONFIG_FILE) if run is not None else None
    if config is not None and config.normalised and normaliser is None:
        if checkpoint:
            raise RunFolderError(
                f"{config.path} says the observations were normalised (normalize: norm_obs "
                f"true) but no normaliser was saved with the checkpoint {model} (no "
                f"{' or '.join(c.name for c in candidates) or 'vecnormalize file'} beside it): "
                "the model would run on raw observations"
            )
        raise RunFolderError(
            f"{config.path} says the observations were normalised (normalize: norm_obs true) "
            f"but {folder} has neither vecnormalize.npz nor vecnormalize.pkl: the model would "
            "run on raw observations"
        )
    return ModelFiles(model, normaliser, config, run, checkpoint)


def _check_zip(path: Path) -> None:
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()
            names = set(zf.namelist())
    except (OSError, zipfile.BadZipFile, EOFError) as exc:
        raise RunFolderError(f"model {path} is not a whole zip: {_one_line(exc)}") from None
    if bad is not None:
        raise RunFolderError(f"model {path} is damaged (its member {bad} fails its checksum)")
    if "data" not in names:
        raise RunFolderError(f"model {path} is not a Stable-Baselines3 model (no data member)")


def check_run(folder: str | os.PathLike[str]) -> ModelFiles:
    """Check a train.py run folder before it is used or swapped in: config.yml reads and
    checks, the model zip is whole, and the normaliser (when the config needs one) loads."""
    folder = Path(folder)
    if not (folder / CONFIG_FILE).is_file():
        raise RunFolderError(f"{folder} is not a train.py run folder (no {CONFIG_FILE})")
    files = find_model(folder)
    _check_zip(files.model)
    if files.normaliser is not None and files.normaliser.name == NORMALISER_FILE:
        try:
            ObsNormaliser.load(files.normaliser)
        except ValueError as exc:
            raise RunFolderError(_one_line(exc)) from None
    return files


# -- schedule.yml -----------------------------------------------------------------------------


def read_schedule(folder: str | os.PathLike[str]) -> tuple[Any, list[tuple[str, Path]], dict]:
    """(schedule, [(expert name, run folder)] in anchor order, the record) of a scheduled run
    folder; RunFolderError naming the file and key for a missing or malformed ``schedule.yml``."""
    folder = Path(folder)
    path = folder / SCHEDULE_FILE
    if not path.is_file():
        raise RunFolderError(f"{folder} has no {SCHEDULE_FILE}")
    data = read_mapping(path, "schedule record")
    if data.get("format") != SCHEDULE_FORMAT:
        raise RunFolderError(
            f"{path}: not a schedule record of format {SCHEDULE_FORMAT} (format: "
            f"{data.get('format')!r})"
        )
    experts = data.get("experts")
    if not isinstance(experts, list) or len(experts) < 2:
        raise RunFolderError(f"{path}: experts must list at least two run folders")
    runs = []
    for k, item in enumerate(experts):
        if not isinstance(item, Mapping) or "path" not in item or "name" not in item:
            raise RunFolderError(f"{path}: experts[{k}] needs a name and a path")
        if not isinstance(item["name"], str) or not isinstance(item["path"], str):
            raise RunFolderError(f"{path}: experts[{k}]: name and path must be strings")
        rel = Path(item["path"])
        if rel.is_absolute() or ".." in rel.parts:
            raise RunFolderError(f"{path}: expert path {rel} must lie inside {folder}")
        runs.append((item["name"], folder / rel))
    seed = data.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise RunFolderError(f"{path}: seed must be an integer, got {seed!r}")
    scenarios = data.get("scenarios")
    if scenarios is not None and not isinstance(scenarios, str):
        raise RunFolderError(f"{path}: scenarios must be a string, got {scenarios!r}")
    schedule = data.get("schedule") or {}
    if not isinstance(schedule, Mapping):
        raise RunFolderError(f"{path}: schedule must be a mapping, got {schedule!r}")
    schedule = dict(schedule)
    schedule["anchors_ms"] = [item.get("anchor_ms") for item in experts]
    if any("route" in item for item in experts):  # a route schedule (ScheduleSpec.routes)
        schedule["routes"] = [item.get("route") for item in experts]
    if any(item.get("fade_ms") is not None for item in experts):  # ScheduleSpec.fades_ms
        schedule["fades_ms"] = [item.get("fade_ms") for item in experts]
    if any(item.get("speed_gate_kmh") is not None for item in experts):  # speed_gates_kmh
        schedule["speed_gates_kmh"] = [item.get("speed_gate_kmh") for item in experts]
    try:
        spec = ScheduleSpec.parse(schedule)
    except (TypeError, ValueError) as exc:
        raise RunFolderError(f"{path}: {_one_line(exc)}") from None
    try:
        check_run_with(data.get("run_with"))
    except ValueError as exc:
        raise RunFolderError(f"{path}: {_one_line(exc)}") from None
    return spec, runs, data


RUN_WITH_KEYS = ("estimator_settle_s",)
"""The environment options a schedule may run with apart from those its experts trained with
(a plan's ``run_with``, the record's): options of how a crossing starts, not of what the
observation holds."""


def check_run_with(value: Any) -> dict[str, Any]:
    """A plan's or record's ``run_with`` (None: none) as a checked mapping; ValueError naming
    the key and the allowed ones or the TaskConfig range."""
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ValueError(f"run_with must be a mapping of {list(RUN_WITH_KEYS)}, got {value!r}")
    unknown = sorted(set(value) - set(RUN_WITH_KEYS))
    if unknown:
        raise ValueError(f"run_with: unknown key(s) {unknown} (allowed: {list(RUN_WITH_KEYS)})")
    try:
        TaskConfig(**value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"run_with: {exc}") from None
    return dict(value)


# -- the lock ---------------------------------------------------------------------------------


def _absolute(folder: str | os.PathLike[str]) -> Path:
    folder = Path(os.path.abspath(folder))
    with contextlib.suppress(OSError):
        folder = folder.parent.resolve() / folder.name
    return folder


def lock_path(folder: str | os.PathLike[str]) -> Path:
    """The lock file of ``folder``: ``.NAME.lock`` beside it."""
    folder = _absolute(folder)
    return folder.parent / f".{folder.name}{LOCK_SUFFIX}"


def _process_start(pid: int) -> int | None:
    """The start time of process ``pid`` in clock ticks since boot (Linux), or None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
        return int(text.rsplit(")", 1)[1].split()[19])
    except (OSError, ValueError, IndexError):
        return None


@dataclass(frozen=True)
class Owner:
    """Who holds (or held) a lock or made a partial folder."""

    pid: int
    host: str
    tool: str = "a process"
    started: str = ""
    pid_start: int | None = None

    @classmethod
    def parse(cls, data: Any) -> Owner | None:
        if not isinstance(data, Mapping) or isinstance(data.get("pid"), bool):
            return None
        pid = data.get("pid")
        if not isinstance(pid, int) or pid < 1:
            return None
        start = data.get("pid_start")
        return cls(
            pid=pid,
            host=str(data.get("host", "")),
            tool=str(data.get("tool") or "a process"),
            started=str(data.get("started", "")),
            pid_start=start if isinstance(start, int) and not isinstance(start, bool) else None,
        )

    def alive(self) -> bool | None:
        """Whether the process runs (None: on another host, it cannot be told from here)."""
        if self.host and self.host != socket.gethostname():
            return None
        try:
            os.kill(self.pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            pass  # another user's process
        except OSError:
            return None
        if self.pid_start is not None:
            now = _process_start(self.pid)
            if now is not None and now != self.pid_start:
                return False  # the pid was reused by another process
        return True

    def __str__(self) -> str:
        here = not self.host or self.host == socket.gethostname()
        where = "" if here else f" on {self.host}"
        since = f", since {self.started}" if self.started else ""
        return f"{self.tool} (pid {self.pid}{where}{since})"


def owner_info(tool: str) -> dict[str, Any]:
    """This process as an :class:`Owner` record (a lock file's content, a partial's marker)."""
    return {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "tool": tool,
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "pid_start": _process_start(os.getpid()),
    }


@dataclass
class _Held:
    path: Path
    fd: int | None
    count: int = 0
    kept: bool = False


_HELD: dict[Path, _Held] = {}
_SCOPES: list[set[Path]] = []


def _read_owner_file(path: Path) -> Owner | None:
    try:
        return Owner.parse(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError):
        return None


def _flock(fd: int) -> bool | None:
    """Take the exclusive lock of ``fd`` without waiting: True, False (held elsewhere) or None
    (no flock on this platform or file system)."""
    try:
        import fcntl  # POSIX only; without it the pid decides
    except ImportError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    except OSError:
        return None
    return True


def _locked_error(folder: Path, option: str, owner: Owner | None, lock: Path) -> RunFolderLocked:
    who = str(owner) if owner is not None else "another process"
    return RunFolderLocked(
        f"{option} {folder} is being written by {who}; wait until it has finished, or stop it "
        f"(lock file {lock})"
    )


def _acquire(folder: Path, tool: str, option: str) -> _Held:
    path = lock_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    content = (json.dumps(owner_info(tool)) + "\n").encode()
    for _ in range(20):
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise RunFolderError(
                f"{option} {folder}: cannot create its lock file {path}: {exc.strerror or exc}"
            ) from None
        got = _flock(fd)
        if got is False:
            os.close(fd)
            raise _locked_error(folder, option, _read_owner_file(path), path)
        if got is None:  # no flock: the pid in the file decides
            owner = _read_owner_file(path)
            if owner is not None and owner.alive() is not False and owner.pid != os.getpid():
                os.close(fd)
                raise _locked_error(folder, option, owner, path)
        try:
            same = os.stat(path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # removed by its last owner between our open and lock: try again
            os.close(fd)
            continue
        stale = _read_owner_file(path)
        if stale is not None and stale.pid != os.getpid():
            _note(f"took over the stale lock {path} of {stale}, which no longer runs")
        os.ftruncate(fd, 0)
        os.write(fd, content)
        os.fsync(fd)
        return _Held(path, fd)
    raise RunFolderLocked(f"{option} {folder}: its lock file {path} keeps changing; try again")


def _release(held: _Held) -> None:
    with contextlib.suppress(OSError):
        held.path.unlink()
    if held.fd is not None:
        with contextlib.suppress(OSError):
            os.close(held.fd)
        held.fd = None


@contextlib.contextmanager
def hold(folder: str | os.PathLike[str], tool: str, option: str = "--out") -> Iterator[Path]:
    """Hold the lock of ``folder`` (see the module docstring) while the block runs; yields the
    lock file. Raises :class:`RunFolderLocked` when another live process holds it. Creates the
    folder's parent when it is missing (not the folder)."""
    key = _absolute(folder)
    held = _HELD.get(key)
    if held is None:
        held = _HELD[key] = _acquire(key, tool, option)
    held.count += 1
    try:
        yield held.path
    finally:
        held.count -= 1
        if held.count == 0:
            if not _SCOPES:
                _release(_HELD.pop(key))
            elif not any(key in scope for scope in _SCOPES):
                _SCOPES[-1].add(key)  # kept by the innermost scope (an outer one keeps its own)


@contextlib.contextmanager
def lock_scope() -> Iterator[None]:
    """Keep the locks taken inside the block until the block ends (then release them): a lock
    that an outer scope already keeps stays with it."""
    _SCOPES.append(set())
    try:
        yield
    finally:
        for key in _SCOPES.pop():
            held = _HELD.get(key)
            if held is not None and held.count == 0:
                _release(_HELD.pop(key))


def lock_owner(folder: str | os.PathLike[str]) -> Owner | None:
    """The owner of the lock of ``folder`` when a live process holds it (this one included),
    else None; takes nothing."""
    key = _absolute(folder)
    if key in _HELD:
        return Owner.parse(owner_info("this process"))
    path = lock_path(key)
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return None
    try:
        got = _flock(fd)
        if got is None:
            owner = _read_owner_file(path)
            return owner if owner is not None and owner.alive() is not False else None
        if got is False:
            return _read_owner_file(path) or Owner(pid=0, host="", tool="another process")
        return None
    finally:
        os.close(fd)  # closing releases a lock taken just now


# -- leftovers --------------------------------------------------------------------------------


@dataclass(frozen=True)
class Leftover:
    """A stale leftover of an interrupted write: what it is and what ``clean`` does to it."""

    path: Path
    what: str
    action: str  # "remove" or "restore" (an .old folder renamed back to its missing destination)
    dest: Path | None = None

    def __str__(self) -> str:
        if self.action == "restore":
            return f"{self.path}: {self.what}; clean renames it back to {self.dest}"
        return f"{self.path}: {self.what}"


def _partial_owner(folder: Path) -> Owner | None:
    marker = read_marker(folder)
    return Owner.parse(marker.get("owner")) if marker is not None else None


def _is_leftover_dir(folder: Path) -> bool:
    """A folder that a tool made (its marker) or an empty one (killed before the marker)."""
    try:
        return (folder / MARKER).is_file() or not any(folder.iterdir())
    except OSError:
        return False


def _leftovers_in(parent: Path, names: set[str] | None) -> list[Leftover]:
    """The stale leftovers directly in ``parent`` (of the folders named ``names``, or all)."""
    found = []
    try:
        entries = sorted(parent.iterdir())
    except OSError:
        return []
    for entry in entries:
        match = _LEFTOVER_DIR.match(entry.name)
        if match and entry.is_dir() and not entry.is_symlink():
            name = match["name"]
            dest = parent / name
            if (names is not None and name not in names) or not _is_leftover_dir(entry):
                continue
            if match["kind"] == "partial":
                owner = _partial_owner(entry)
                # Without an owner (a partial of an older version) it is in use while its
                # destination is locked.
                live = owner.alive() is not False if owner is not None else _locked_by_other(dest)
                if not live:
                    what = f"unfinished replacement of {dest} (its process is gone)"
                    found.append(Leftover(entry, what, "remove"))
            elif not _locked_by_other(dest):
                if dest.exists():
                    found.append(Leftover(entry, f"previous version of {dest}, replaced", "remove"))
                else:
                    what = f"previous version of {dest}, whose replacement was cut short"
                    found.append(Leftover(entry, what, "restore", dest))
            continue
        match = _LOCK_FILE.match(entry.name)
        if match and entry.is_file() and not entry.is_symlink():
            name = match["name"]
            if names is not None and name not in names:
                continue
            if lock_owner(parent / name) is None:
                found.append(Leftover(entry, f"stale lock of {parent / name}", "remove"))
    return found


def _locked_by_other(folder: Path) -> bool:
    return _absolute(folder) not in _HELD and lock_owner(folder) is not None


def _inside_live(folder: Path) -> bool:
    """Whether another live process writes ``folder`` or a folder above it."""
    folder = _absolute(folder)
    return any(_locked_by_other(f) for f in (folder, *folder.parents) if f.name)


def _in_tool_folder(folder: Path) -> bool:
    """Whether ``folder`` is or lies inside a folder that a tool marked (maglev_env.fileio)."""
    folder = _absolute(folder)
    return any((f / MARKER).is_file() for f in (folder, *folder.parents))


def _temp_files(folder: Path) -> list[Leftover]:
    """Temporary files of atomic writes cut short, in a tool's folder no live process writes
    (a user's folder is never touched)."""
    if not _in_tool_folder(folder):
        return []
    found = []
    try:
        entries = sorted(folder.iterdir())
    except OSError:
        return []
    for entry in entries:
        if entry.is_file() and not entry.is_symlink() and _TEMP_FILE.match(entry.name):
            found.append(Leftover(entry, "temporary file of a write cut short", "remove"))
    return found


def leftovers(path: str | os.PathLike[str]) -> list[Leftover]:
    """The stale leftovers of ``path`` (beside it, as ``.NAME.partial-*``, ``.NAME.old-*``,
    ``.NAME.lock``) and of every folder under it, and the temporary files inside them; nothing
    inside a folder that a live process writes."""
    path = Path(path)
    found = _leftovers_in(path.parent, {path.name}) if path.name else []
    if path.is_dir() and not _inside_live(path):
        for dirpath, dirnames, _ in os.walk(path):
            here = Path(dirpath)
            found += _leftovers_in(here, None) + _temp_files(here)
            # Not into the leftovers themselves, nor into what a live process writes.
            dirnames[:] = [
                d
                for d in dirnames
                if not _LEFTOVER_DIR.match(d)
                and d not in (".git", ".venv")
                and not _locked_by_other(here / d)
            ]
    return found


def clean(path: str | os.PathLike[str], dry_run: bool = False) -> list[Leftover]:
    """Remove (or, for an ``.old`` folder whose destination is gone, restore) the stale
    leftovers of ``path``; returns them. ``dry_run``: only find them."""
    found = leftovers(path)
    if dry_run:
        return found
    for item in found:
        if item.action == "restore":
            assert item.dest is not None
            if not item.dest.exists():
                os.rename(item.path, item.dest)
        elif item.path.is_dir():
            shutil.rmtree(item.path)
        else:
            item.path.unlink(missing_ok=True)
    return found


def report_leftovers(path: str | os.PathLike[str], prog: str) -> None:
    """One line on stderr when ``path`` has stale leftovers beside it, with the command that
    removes them."""
    path = Path(path)
    found = _leftovers_in(path.parent, {path.name}) if path.name else []
    if found:
        names = ", ".join(item.path.name for item in found)
        print(
            f"{prog}: note: {path} has leftovers of an interrupted run beside it ({names}); "
            f"{PROG} clean {path} removes them",
            file=sys.stderr,
        )


def _note(text: str) -> None:
    print(f"note: {text}", file=sys.stderr)


# -- command line -----------------------------------------------------------------------------


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog=PROG,
        description="Run folders: list or remove the stale leftovers of interrupted runs "
        "(.NAME.partial-*, .NAME.old-*, .NAME.lock, temporary files).",
    )
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser(
        "clean",
        help="remove the leftovers of PATH and of every folder under it that no live "
        "process owns; an .old folder whose destination is missing is renamed back to it",
    )
    c.add_argument("paths", nargs="+", type=Path, metavar="PATH")
    c.add_argument("--dry-run", action="store_true", help="list them and the live locks only")
    args = p.parse_args(argv)
    code = 0
    for path in args.paths:
        if not path.exists():
            print(f"{PROG}: error: {path} does not exist", file=sys.stderr)
            code = 2
            continue
        owner = lock_owner(path)
        if owner is not None:
            print(f"{path}: being written by {owner}")
        try:
            found = clean(path, dry_run=args.dry_run)
        except OSError as exc:
            print(f"{PROG}: error: {path}: {exc}", file=sys.stderr)
            code = 1
            continue
        verb = "stale" if args.dry_run else "cleaned"
        for item in found:
            print(f"{verb}: {item}")
        if not found:
            print(f"{path}: no stale leftovers")
    return code


if __name__ == "__main__":
    sys.exit(main())
