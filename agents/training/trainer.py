"""Training of Stable-Baselines3 agents on the maglev environments (the logic behind train.py).

A run folder holds everything needed to reuse and to reproduce the run:

- ``config.yml``: the resolved configuration (command line, algorithm, environment id and
  arguments, hyperparameters, seed, thread counts, package versions);
- ``tb/``: tensorboard logs; ``monitor.csv``: every training episode in SB3's Monitor format
  (VecMonitor's file: ``stable_baselines3.common.monitor.load_results(RUN)`` reads it, so do
  SB3's and the zoo's plotting tools);
- ``checkpoints/``: periodic model checkpoints (``ALGO_N_steps.zip``), each with the
  normaliser of that moment (``ALGO_vecnormalize_N_steps.npz`` and ``.pkl``), saved first so
  that a checkpoint on disk always has its own;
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
and the rest of ``total_timesteps`` on the entry's own. A stage's ``env_id`` changes the route
(``MaglevGround-v1`` first, then the run's ``MaglevBridge-v1``: the rigid guideway before the
deck). The vehicles, the normaliser's
statistics and the step count carry over from one stage to the next; evaluation is the same
throughout.

Every argument is checked before anything is written. Every file is written atomically (a
temporary file renamed over the old one), so an interrupted run never leaves a truncated one;
``monitor.csv`` alone is appended to, a flushed line as each episode ends (SB3's writer), so a
run that is killed keeps its finished episodes. A
new run folder is written in place; an existing one replaced with ``overwrite`` is only
replaced at the end: the new run is written to a hidden folder beside it, checked (its
config.yml reads, its model zip is whole, its normaliser loads) and swapped in, so a run that
fails leaves the previous one intact. The run folder is locked (agents.runfolder) from the
checks to the end: another train.py, publish or benchmark that would write it is refused.
SIGINT (Ctrl-C) and SIGTERM stop the training at the next step, save the model so far and
raise :class:`TrainingInterrupted`; further signals are ignored until everything is saved.

Seeds: the training vehicles are seeded ``seed + i``; evaluation uses ``seed + 10_000`` (its
crossings drawn in turn from that one generator, then run side by side as the members of one
vector environment); the benchmark (agents.benchmark) uses seeds from 1_000_000, never used
here.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any, cast

import gymnasium
import numpy as np
import torch
import yaml
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback
from stable_baselines3.common.monitor import LoadMonitorResultsError, ResultsWriter, load_results
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.results_plotter import X_TIMESTEPS, ts2xy
from stable_baselines3.common.vec_env import (
    DummyVecEnv,
    VecEnv,
    VecEnvWrapper,
    VecMonitor,
    VecNormalize,
    sync_envs_normalization,
)

from maglev_env.envs import env_defaults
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

from ..controllers import NORMALISER_FILE, ObsNormaliser
from ..runfolder import RunFolderError, check_run, hold, owner_info, report_leftovers
from .balance import VecWindBalance
from .config import (
    REPO_ROOT,
    TrainArgs,
    _algo_class,
    _one_line,
    _plain,
    _ranges,
    resolve,
)
from .paired import VecPairedReward
from .sb3_vec_env import MaglevSB3VecEnv

__all__ = [
    "EVAL_SEED_OFFSET",
    "RUN_KIND",
    "TrainingInterrupted",
    "_Signals",
    "_pipeline_kwargs",
    "check_model",
    "check_out",
    "default_out",
    "evaluate_members",
    "learning_curve",
    "make_eval_env",
    "make_vec_env",
    "save_model",
    "save_normaliser",
    "set_threads",
    "set_xla_threads",
    "train",
]

EVAL_SEED_OFFSET = 10_000
RUN_KIND = "run"  # the kind of marker of a train.py run folder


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
    balance_wind_bin_ms: float | None = None,
    crossings_in_turn: bool = False,
    twin_baseline: bool = False,
):
    """MaglevSB3VecEnv -> VecMonitor -> VecPairedReward (if ``twin_baseline``) ->
    VecWindBalance (if ``balance_wind_bin_ms`` and ``training``) -> VecNormalize (if
    ``normalize``).

    ``base``: the agent learns a residual on this controller (maglev_env.control.residual);
    ``shield``: the safety layer (maglev_env.control.shield) between the agent and the vehicle;
    ``balance_wind_bin_ms``: the training reward weighs every wind-speed bin alike
    (agents.training.balance); ``twin_baseline``: in training, less the reward of a twin that
    rides the same crossing with the base alone (agents.training.paired). Not ``training``:
    every reset seeds the members again (the same
    crossings each time), member i with ``seed + i``, or with ``crossings_in_turn`` the
    members in turn from one generator seeded ``seed``: the crossings one environment seeded
    ``seed`` runs one after the other, all at once (MaglevSB3VecEnv's ``reseed_stream``).
    """
    on_bridge, registered = env_defaults(env_id)
    venv: VecEnv = MaglevSB3VecEnv(
        num_envs=n_envs,
        on_bridge=on_bridge,
        base=base,
        residual_scale=residual_scale,
        shield=shield,
        reseed=None if training else seed,
        reseed_stream=crossings_in_turn and not training,
        twin=twin_baseline and training,
        **_ranges({**registered, **env_kwargs}),
    )
    venv.seed(seed)
    venv = VecMonitor(venv)
    if twin_baseline:
        venv = VecPairedReward(venv, active=training)
    if balance_wind_bin_ms is not None:
        venv = VecWindBalance(venv, balance_wind_bin_ms, active=training)
    if normalize:
        venv = VecNormalize(venv, training=training, **normalize)
    return venv


def set_threads(n: int) -> dict[str, int | None]:
    """Use ``n`` threads in torch and in the compiled physics step; returns the counts in effect.

    torch's inter-op count can be set once per process only, before any parallel work: a later
    call keeps the count in effect. The physics' count (:func:`maglev_env.set_num_threads`) is
    bounded by ``NUMBA_NUM_THREADS``; None when numba is not installed. With ``n`` = 1 numba's
    thread pool is never started.
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"threads must be an integer >= 1, got {n!r}")
    torch.set_num_threads(n)
    with contextlib.suppress(RuntimeError):
        torch.set_num_interop_threads(n)
    counts: dict[str, int | None] = {
        "torch": torch.get_num_threads(),
        "torch_interop": torch.get_num_interop_threads(),
        "numba": None,
    }
    from maglev_env.physics import _kernel  # on use: the compiled kernel imports numba

    if _kernel.AVAILABLE:
        counts["numba"] = _kernel.set_num_threads(n)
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


def save_normaliser(venv: Any, folder: Path, stem: str = "vecnormalize") -> None:
    """STEM.pkl (the VecNormalize pickle) and STEM.npz (plain arrays), by default
    vecnormalize.pkl and vecnormalize.npz."""
    with atomic_path(folder / f"{stem}.pkl") as tmp:
        venv.save(str(tmp))
    npz = folder / NORMALISER_FILE if stem == "vecnormalize" else folder / f"{stem}.npz"
    ObsNormaliser.from_vec_normalize(venv).save(npz)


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
    """EvalCallback that runs the evaluation crossings as the members of ``eval_env``
    (:func:`make_eval_env`, :func:`evaluate_members`), writes its files atomically and stops
    evaluating on a signal. The results are SB3's: ``evaluations.npz`` (timesteps, results,
    ep_lengths; the episodes in the order of the crossings), the logger's ``eval/`` records,
    and the new-best and after-evaluation callbacks."""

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
        if self.eval_freq <= 0 or self.n_calls % self.eval_freq != 0:
            return True
        if self.model.get_vec_normalize_env() is not None:
            sync_envs_normalization(self.training_env, self.eval_env)
        returns, lengths = evaluate_members(
            self.model, self.eval_env, self.deterministic, self._check_signal
        )
        self.evaluations_timesteps.append(self.num_timesteps)
        self.evaluations_results.append(returns)
        self.evaluations_length.append(lengths)
        np.savez(
            str(self.log_path),
            timesteps=self.evaluations_timesteps,
            results=self.evaluations_results,
            ep_lengths=self.evaluations_length,
        )
        mean_reward, std_reward = np.mean(returns), np.std(returns)
        mean_length, std_length = np.mean(lengths), np.std(lengths)
        self.last_mean_reward = float(mean_reward)
        if self.verbose >= 1:
            print(
                f"Eval num_timesteps={self.num_timesteps}, "
                f"episode_reward={mean_reward:.2f} +/- {std_reward:.2f}"
            )
            print(f"Episode length: {mean_length:.2f} +/- {std_length:.2f}")
        self.logger.record("eval/mean_reward", float(mean_reward))
        self.logger.record("eval/mean_ep_length", mean_length)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        continue_training = True
        if mean_reward > self.best_mean_reward:
            if self.verbose >= 1:
                print("New best mean reward!")
            self.best_mean_reward = float(mean_reward)
            if self.callback_on_new_best is not None:
                continue_training = self.callback_on_new_best.on_step()
        if self.callback is not None:
            continue_training = continue_training and self._on_event()
        return continue_training

    def _check_signal(self) -> None:
        # Called at every evaluation step: an evaluation (a minute on the bridge) is abandoned.
        if self.signals.received is not None:
            raise TrainingInterrupted(self.signals.received)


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
    """CheckpointCallback with atomic saves, the normaliser saved with each checkpoint (first,
    so that every checkpoint on disk has its own: PREFIX_vecnormalize_N_steps.npz and .pkl,
    SB3's names)."""

    def __init__(self, save_freq: int, folder: Path, prefix: str) -> None:
        super().__init__()
        self.save_freq, self.folder, self.prefix = save_freq, folder, prefix

    def _init_callback(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            steps = self.num_timesteps
            vecnormalize = self.model.get_vec_normalize_env()
            if vecnormalize is not None:
                stem = f"{self.prefix}_vecnormalize_{steps}_steps"
                save_normaliser(vecnormalize, self.folder, stem=stem)
            save_model(self.model, self.folder / f"{self.prefix}_{steps}_steps.zip")
        return True


def train(args: TrainArgs) -> Path:
    """Train, save everything in the run folder (see the module docstring), return the folder.

    Raises ValueError, FileNotFoundError, FileExistsError or OutputFolderError (a ValueError)
    before anything is written, RunFolderLocked (a ValueError) when another process writes
    ``out``; :class:`TrainingInterrupted` after SIGINT or SIGTERM, once the model so far is
    saved. The run folder's lock (agents.runfolder) is held throughout.
    """
    cfg = resolve(args)
    out = Path(args.out) if args.out is not None else default_out(args.algo, args.env_id, args.seed)
    check_out(out, args.overwrite)
    with hold(out, "train.py"):
        report_leftovers(out, "train.py")
        return _train(args, cfg, out)


def _train(args: TrainArgs, cfg: dict[str, Any], out: Path) -> Path:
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
            balance_wind_bin_ms=cfg.get("balance_wind_bin_ms"),
            twin_baseline=cfg.get("twin_baseline", False),
        )
        eval_env = None
        try:
            eval_env = make_eval_env(cfg)
            model = _make_model(cfg, venv, args.verbose)
            _run(cfg, args, model, venv, eval_env, out, signals)
        finally:
            venv.close()
            if eval_env is not None:
                eval_env.close()
    if signals.received is not None:
        raise TrainingInterrupted(signals.received, out)
    return out


def make_eval_env(cfg: dict[str, Any]) -> Any:
    """The periodic evaluation's environment of a resolved configuration (:func:`resolve`):
    one member per evaluation crossing (``n_eval_episodes``), all stepped at once, member i
    on the crossing that one environment seeded ``seed + EVAL_SEED_OFFSET`` runs (i + 1)-th;
    its normaliser frozen, the rewards unnormalised."""
    eval_env = make_vec_env(
        cfg["env_id"],
        cfg["eval_env_kwargs"],
        cfg["n_eval_episodes"],
        cfg["seed"] + EVAL_SEED_OFFSET,
        cfg["normalize"],
        training=False,
        **_pipeline_kwargs(cfg),
        balance_wind_bin_ms=cfg.get("balance_wind_bin_ms"),
        crossings_in_turn=True,
        twin_baseline=cfg.get("twin_baseline", False),
    )
    if cfg["normalize"]:
        eval_env.norm_reward = False
    return eval_env


def evaluate_members(
    model: Any,
    env: Any,
    deterministic: bool = True,
    on_step: Callable[[], None] | None = None,
) -> tuple[list[float], list[int]]:
    """One episode of each member of ``env`` (a VecEnv with a VecMonitor), all stepped at
    once from a reset: the episodes' returns and lengths as the VecMonitor records them, in
    the members' order. What SB3's ``evaluate_policy`` gives for one episode per member,
    except that it lists the episodes in the order they end. ``on_step`` is called before
    every step (it may raise to abandon the evaluation)."""
    n = env.num_envs
    returns: list[float | None] = [None] * n
    lengths = [0] * n
    obs = env.reset()
    states = None
    starts = np.ones(n, dtype=bool)
    while any(r is None for r in returns):
        if on_step is not None:
            on_step()
        actions, states = model.predict(
            obs, state=states, episode_start=starts, deterministic=deterministic
        )
        obs, _, starts, infos = env.step(actions)
        for i in np.flatnonzero(starts).tolist():
            if returns[i] is None:
                returns[i], lengths[i] = infos[i]["episode"]["r"], infos[i]["episode"]["l"]
    return cast(list[float], returns), lengths


def _make_model(cfg: dict[str, Any], venv: Any, verbose: int) -> Any:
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


class _SpacesEnv(gymnasium.Env):
    """A stand-in environment with a run's spaces: enough to build the algorithm on."""

    def __init__(self, observation_space: Any, action_space: Any) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[Any, dict]:
        return self.observation_space.sample(), {}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        return self.observation_space.sample(), 0.0, False, False, {}


def check_model(cfg: dict[str, Any]) -> None:
    """Build the algorithm of a resolved configuration (:func:`resolve`) as train() builds it,
    on stand-in environments with the run's spaces, and drop it: ValueError (one line) for the
    hyperparameters the algorithm refuses, before anything trains. Not for the JAX algorithms,
    whose first computation fixes the process's threads."""
    if cfg["algo"] in _JAX_ALGOS:
        return
    probe = make_vec_env(
        cfg["env_id"], cfg["env_kwargs"], 1, cfg["seed"], None, **_pipeline_kwargs(cfg)
    )
    spaces = (probe.observation_space, probe.action_space)
    probe.close()
    venv = DummyVecEnv([lambda: _SpacesEnv(*spaces)] * cfg["n_envs"])
    try:
        model = _make_model(cfg, venv, 0)
        del model
    finally:
        venv.close()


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
    replaces = check_out(out, args.overwrite)  # again: setting up took a while
    created = not out.exists()
    if replaces:
        folder = make_temp_folder(out, RUN_KIND, tool="train.py", owner=owner_info("train.py"))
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
            check_run(folder)  # the new run reads back whole before it replaces the old one
        except (OutputFolderError, FileExistsError, RunFolderError) as exc:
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
    plan: list[dict[str, Any]] = [
        *cfg["stages"],
        {"timesteps": cfg["total_timesteps"], "env_kwargs": None},
    ]
    current, done = venv, 0
    try:
        for i, stage in enumerate(plan):
            last = stage["env_kwargs"] is None
            if i > 0 or not last:
                new = (
                    venv
                    if last
                    else _stage_env(cfg, stage["env_kwargs"], stage.get("env_id", cfg["env_id"]))
                )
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


def _stage_env(cfg: dict[str, Any], env_kwargs: dict[str, Any], env_id: str) -> Any:
    residual = _pipeline_kwargs(cfg)
    return make_vec_env(
        env_id,
        env_kwargs,
        cfg["n_envs"],
        cfg["seed"],
        cfg["normalize"],
        **residual,
        balance_wind_bin_ms=cfg.get("balance_wind_bin_ms"),
        twin_baseline=cfg.get("twin_baseline", False),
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
    while not isinstance(venv, VecMonitor):
        if not isinstance(venv, VecEnvWrapper):
            raise TypeError(f"no VecMonitor in {venv!r}")
        venv = venv.venv
    return venv


def learning_curve(out: Path) -> Path | None:
    """Plot training and evaluation returns of a run folder to learning_curve.png."""
    try:
        import matplotlib  # optional: without it no figure

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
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
