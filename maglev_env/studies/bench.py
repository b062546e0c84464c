"""Performance figures of the environments: ``python -m maglev_env bench [--json] [--quick]``.

Everything runs on the default scenario (``MaglevBridge-v0``: 100 km/h, 20 m/s mean wind,
0.01 s control step, 0.002 s physics step). The passive figures use zero actions: the passive
suspension, whose gaps leave their band in about half of these crossings, so the episodes end at
their natural places. What training sees is measured too: random actions of amplitude 0.3 and 1
(uniform on [-a, a], a fresh draw each step), under which crossings end earlier and members
reset more often.

Method:

- Throughputs and step costs are the best of ``repeats`` timed blocks (``time.perf_counter``)
  after warm-up steps. As with ``timeit``, the best block is the one least disturbed by other
  processes on the machine; slower blocks measure the neighbours, not the code. Random actions
  are drawn before each block, outside the timing.
- Single environments reset when an episode ends, inside the timed block (Pendulum-v1 every 200
  steps, the maglev task where its crossing ends). The single environment and Pendulum-v1 are
  timed in alternating blocks (twice ``repeats`` each), so that drifts of the machine's speed hit
  both alike; Pendulum-v1 gets random actions of the same amplitude (relative to its torque
  range) as the maglev environment in each pairing.
- The native vector environment autoresets by itself. Each of its figures first runs
  ``vector_warmup_steps`` vector steps untimed, long enough for the members' episodes to fall
  out of step, so that the timed blocks see resets at their steady rate;
  ``vector_episodes_per_1k`` counts the episodes that ended per 1000 env steps of the best block.
  ``vector_vs_pendulum`` divides by the best Pendulum-v1 figure of the run (the fastest spell of
  the machine, so the ratios are not flattered).
- ``ems_vector_steps_per_s``: the same zero-action vector figures with the EMS magnets
  (``suspension="ems"``), ``ems_vs_linear`` each over the linear suspension's of this run (a
  ratio within one run, which other jobs on the machine disturb less than a rate).
- ``realtime_factor``: simulated time over the wall time of one whole ``simulate()`` call, field
  generation and static solve included (best of ``crossings`` runs).
- ``reset_s``: mean ``env.reset()`` time of the single environment over ``resets`` new seeds
  (best of ``reset_blocks`` means): one member reset, wind field, roughness and static solve
  included. ``vector_reset_s``: ``reset(seed=...)`` of a 64-member vector environment over 64
  (best of ``reset_blocks``).
- ``memory_mb``: tracemalloc peak (numpy buffers included; 1 MB = 10^6 bytes) while making,
  resetting and stepping 5 times an environment, minus what was allocated before, per member:
  the single environment, and a native vector environment of 64 members divided by 64. Caches
  shared by all environments are filled beforehand, so they do not count. The peak is mostly
  scratch space of construction and reset (one member at a time), hence far lower per member in
  the vector environment; ``held_per_env_*`` is what stays allocated after those steps.
- ``base_us_per_step``: microseconds per ``act`` of each base controller of the residual
  experts (``BASE_NAMES``) on a batch of ``BASE_BATCH`` members' observations of the bridge
  expert's task (the on-board estimate with the deck observer, 60-140 km/h, 0-14 m/s; recorded
  beforehand under the passive suspension, so that the timing is the controller's alone), best
  of ``repeats`` passes over them after a reset; ``lqg-scheduled/each`` is the scheduled LQG with
  its twelve designs stepped one after the other (``fused=False``), ``scheduled_fused_speedup``
  that over the fused bank's.
- ``ppo_fps``: stable-baselines3 PPO with fixed settings (``PPO_SETTINGS``: 8 single
  environments in SB3's DummyVecEnv, 512 steps per rollout and environment, one torch thread)
  learns one rollout as warm-up, then ``ppo_rollouts`` more are timed: timesteps / wall time, as
  SB3 reports ``fps``. ``ppo_env_fraction`` is the share of that wall time spent in the
  environments' ``step_wait`` (physics and autoresets). Both are null without
  stable-baselines3; torch is imported only there.
- ``ppo_side_by_side``: the same measurement in a fresh process alone, then in two processes
  at once, each inheriting this process's environment as it is (as two trainings a user starts
  on a 2-core machine): both processes' fps and their sum over the fps alone. Null with
  ``--quick`` or without stable-baselines3.
- ``training_fps``: the README main job's training, ``train.py`` on its expert configuration
  (``TRAINING_CONFIG``, periodic evaluation off) for ``training_steps`` steps with one thread,
  in a fresh process alone and then in two at once, with this process's environment as it is:
  SB3's ``fps`` of each (``training.json``; the first rollout and update included). Null with
  ``--quick``, without stable-baselines3 or outside a checkout that has ``train.py``.

``add_parser`` and ``run`` plug the command into :mod:`maglev_env.cli`.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import importlib.util
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ..physics import _kernel
from ..physics.params import PaperBridgeParams
from ..physics.simulate import Scenario, SimulationConfig, simulate

ENV_ID = "MaglevBridge-v0"
VECTOR_SIZES = (1, 16, 64, 256)
RANDOM_VECTOR_SIZES = (16, 64, 256)
AMPLITUDES = (0.3, 1.0)
"""Amplitudes of the random actions (uniform on [-a, a], a fresh draw every step)."""
MODES_PER_FAMILY = (2, 4, 8, 16)
"""Three mode families (vertical, transverse, torsional): 6, 12, 24 and 48 bridge modes."""
MEMORY_VECTOR_SIZE = 64
RESET_VECTOR_SIZE = 64
CROSSING = Scenario(case="bridge-wind", speed_kmh=100.0, wind_speed=20.0, seed=0)
PPO_SETTINGS: dict[str, Any] = {
    "n_envs": 8,
    "n_steps": 512,
    "batch_size": 512,
    "n_epochs": 10,
    "learning_rate": 1.0e-4,
    "policy_kwargs": {"net_arch": {"pi": [128, 128], "vf": [128, 128]}},
}
"""PPO of the throughput figures: fixed here, so that figures of different versions compare."""
TRAINING_CONFIG = ("agents/hyperparams/ppo_expert_fast.yml", "MaglevGround-v1")
"""The main job's expert configuration (hyperparameter file, environment) of ``training_fps``."""
BASE_NAMES = ("skyhook", "lqg-scheduled", "lqg-scheduled/each")
BASE_BATCH = 64
BASE_TASK: dict[str, Any] = {
    "on_bridge": True,
    "observation": "estimate",
    "deck_observer": True,
    "speed_kmh": (60.0, 140.0),
    "wind_speed": (0.0, 14.0),
}
"""The bridge expert's task (agents/hyperparams/ars.yml) of ``base_us_per_step``."""

KEYS = (
    "single_steps_per_s",
    "pendulum_steps_per_s",
    "single_vs_pendulum",
    "single_random_steps_per_s",
    "single_random_pendulum_steps_per_s",
    "single_random_vs_pendulum",
    "vector_steps_per_s",
    "vector_random_steps_per_s",
    "vector_vs_pendulum",
    "vector_episodes_per_1k",
    "ems_vector_steps_per_s",
    "ems_vs_linear",
    "realtime_factor",
    "reset_s",
    "vector_reset_s",
    "mode_scaling",
    "memory_mb",
    "base_us_per_step",
    "scheduled_fused_speedup",
    "ppo_fps",
    "ppo_env_fraction",
    "ppo_side_by_side",
    "training_fps",
    "machine",
    "quick",
    "wall_s",
)
"""Top-level keys of ``--json``. Figures by amplitude are keyed "0", "0.3" and "1", by
``num_envs`` "1", "16", "64" and "256"."""


@dataclass(frozen=True)
class Budget:
    """How much work each measurement does.

    Attributes:
        repeats: timed blocks per throughput figure (the best one is kept).
        warmup_steps: untimed steps before the first block of a single environment.
        single_steps: steps per block of a single environment (maglev and mode scaling).
        pendulum_steps: steps per block of Pendulum-v1 (cheap, so many more).
        vector_env_steps: environment steps per block of a vector environment, spread over
            ``num_envs`` members, but at least ``min_vector_steps`` and at most
            ``max_vector_steps`` vector steps.
        min_vector_steps, max_vector_steps: see ``vector_env_steps``.
        vector_warmup_steps: untimed vector steps before the first block (module docstring).
        resets: resets averaged per block of ``reset_s``.
        reset_blocks: timed blocks of ``reset_s`` (short blocks, many of them: the best is then
            one that no other process interrupted).
        crossings: passive crossings timed (best kept).
        ppo_rollouts: PPO rollouts timed after the warm-up rollout.
        side_by_side: whether to time two PPO processes at once against one alone.
        training_steps: steps of each main-job training of ``training_fps`` (0: skipped).
    """

    repeats: int
    warmup_steps: int
    single_steps: int
    pendulum_steps: int
    vector_env_steps: int
    min_vector_steps: int
    max_vector_steps: int
    vector_warmup_steps: int
    resets: int
    reset_blocks: int
    crossings: int
    ppo_rollouts: int
    side_by_side: bool
    training_steps: int

    @classmethod
    def full(cls) -> Budget:
        return cls(
            repeats=5,
            warmup_steps=50,
            single_steps=3000,
            pendulum_steps=20_000,
            vector_env_steps=60_000,
            min_vector_steps=40,
            max_vector_steps=4000,
            vector_warmup_steps=1500,
            resets=2,
            reset_blocks=25,
            crossings=3,
            ppo_rollouts=2,
            side_by_side=True,
            training_steps=262_144,
        )

    @classmethod
    def quick(cls) -> Budget:
        return cls(
            repeats=3,
            warmup_steps=10,
            single_steps=300,
            pendulum_steps=5000,
            vector_env_steps=2000,
            min_vector_steps=10,
            max_vector_steps=400,
            vector_warmup_steps=20,
            resets=2,
            reset_blocks=5,
            crossings=1,
            ppo_rollouts=1,
            side_by_side=False,
            training_steps=0,
        )


def _progress(message: str) -> None:
    # stderr, so that --json output on stdout stays parseable.
    print(f"bench: {message}", file=sys.stderr, flush=True)


def _zeros(space: gym.Space) -> np.ndarray:
    """The zero action of a Box space (no control: the passive suspension)."""
    return np.zeros(space.shape or (), dtype=np.float32)


def _actions(space: gym.Space, amplitude: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` actions uniform on amplitude times the Box's range (zeros for amplitude 0)."""
    assert isinstance(space, gym.spaces.Box)
    shape = (n, *space.shape)
    if amplitude == 0.0:
        return np.zeros(shape, dtype=np.float32)
    u = rng.uniform(-1.0, 1.0, shape)
    mid, half = (space.high + space.low) / 2.0, (space.high - space.low) / 2.0
    return (mid + amplitude * half * u).astype(np.float32)


def _best_rate(block: Callable[[], int], repeats: int) -> float:
    """Highest items per second over ``repeats`` calls of ``block`` (which returns its count)."""
    best = 0.0
    for _ in range(repeats):
        gc.collect()  # a collection triggered by earlier garbage would land in one block
        start = time.perf_counter()
        count = block()
        best = max(best, count / (time.perf_counter() - start))
    return best


def _single_env_rate(env: gym.Env, budget: Budget, steps: int) -> float:
    """Agent steps per second of a single environment with zero actions."""
    env.reset(seed=0)
    rng = np.random.default_rng(0)  # unused: zero actions draw nothing
    _steps(env, _actions(env.action_space, 0.0, budget.warmup_steps, rng))
    actions = _actions(env.action_space, 0.0, steps, rng)
    return _best_rate(lambda: _steps(env, actions), budget.repeats)


def _paired_rates(
    env: gym.Env, pendulum: gym.Env, budget: Budget, amplitude: float = 0.0
) -> tuple[float, float]:
    """Steps per second of ``env`` and of ``pendulum``, timed in alternating blocks, with
    random actions of ``amplitude`` (0: zero actions).

    The machine's speed drifts (a virtual CPU shares its core with others), so the two best
    blocks are taken from interleaved rounds rather than from two separate series: both then
    see the same fast and slow spells, and their ratio is what it would be on a steady machine.
    """
    rng = np.random.default_rng(1)
    rates: tuple[list[float], list[float]] = ([], [])
    steps = (budget.single_steps, budget.pendulum_steps)
    for e in (env, pendulum):
        e.reset(seed=0)
        _steps(e, _actions(e.action_space, amplitude, budget.warmup_steps, rng))
    for _ in range(2 * budget.repeats):
        for k, e in enumerate((env, pendulum)):
            actions = _actions(e.action_space, amplitude, steps[k], rng)
            gc.collect()
            start = time.perf_counter()
            _steps(e, actions)
            rates[k].append(steps[k] / (time.perf_counter() - start))
    return max(rates[0]), max(rates[1])


def _steps(env: gym.Env, actions: np.ndarray) -> int:
    """One step per row of ``actions``, resetting where an episode ends; returns the count."""
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return len(actions)


def _vector_rate(
    num_envs: int, budget: Budget, amplitude: float = 0.0, suspension: str = "linear"
) -> tuple[float, float]:
    """(environment steps per second, episodes ended per 1000 environment steps) of the
    native vector env with random actions of ``amplitude``, autoresets included."""
    env = gym.make_vec(ENV_ID, num_envs=num_envs, suspension=suspension)
    rng = np.random.default_rng(2)
    try:
        env.reset(seed=0)
        steps = max(budget.min_vector_steps, budget.vector_env_steps // num_envs)
        steps = min(steps, budget.max_vector_steps)

        def block(actions: np.ndarray) -> int:
            ended = 0
            for action in actions:
                _, _, terminated, truncated, _ = env.step(action)
                ended += int(np.count_nonzero(terminated | truncated))
            return ended

        block(_actions(env.action_space, amplitude, budget.vector_warmup_steps, rng))
        best, episodes = 0.0, 0.0
        for _ in range(budget.repeats):
            actions = _actions(env.action_space, amplitude, steps, rng)
            gc.collect()
            start = time.perf_counter()
            ended = block(actions)
            rate = steps * num_envs / (time.perf_counter() - start)
            if rate > best:
                best, episodes = rate, 1000.0 * ended / (steps * num_envs)
        return best, episodes
    finally:
        env.close()


def _realtime_factor(budget: Budget) -> float:
    best = 0.0
    for _ in range(budget.crossings):
        gc.collect()
        start = time.perf_counter()
        result = simulate(CROSSING)
        best = max(best, float(result.t[-1]) / (time.perf_counter() - start))
    return best


def _reset_seconds(budget: Budget) -> float:
    """Mean ``reset(seed=...)`` time of the single environment (best of ``repeats`` means)."""
    env = gym.make(ENV_ID)
    try:
        env.reset(seed=0)
        seeds = iter(range(1, 1 + budget.reset_blocks * budget.resets))

        def block() -> int:
            for _ in range(budget.resets):
                env.reset(seed=next(seeds))
            return budget.resets

        return 1.0 / _best_rate(block, budget.reset_blocks)
    finally:
        env.close()


def _vector_reset_seconds(budget: Budget) -> float:
    """``reset(seed=...)`` of a RESET_VECTOR_SIZE-member vector environment, per member."""
    env = gym.make_vec(ENV_ID, num_envs=RESET_VECTOR_SIZE)
    try:
        env.reset(seed=0)
        seeds = iter(range(1, 1 + budget.reset_blocks))

        def block() -> int:
            env.reset(seed=RESET_VECTOR_SIZE * next(seeds))
            return RESET_VECTOR_SIZE

        return 1.0 / _best_rate(block, budget.reset_blocks)
    finally:
        env.close()


def _mode_scaling(budget: Budget) -> dict[str, dict[str, float]]:
    """Microseconds per single-environment step against the number of bridge modes."""
    costs: dict[str, float] = {}
    for k in MODES_PER_FAMILY:
        config = SimulationConfig(bridge=PaperBridgeParams(modes_per_family=k))
        env = gym.make(ENV_ID, simulation=config)
        try:
            n_modes = env.unwrapped.task.engine.system.n_bridge  # type: ignore[attr-defined]
            costs[str(n_modes)] = 1e6 / _single_env_rate(env, budget, budget.single_steps)
        finally:
            env.close()
    base = costs[next(iter(costs))]
    return {n: {"us_per_step": us, "ratio": us / base} for n, us in costs.items()}


def _base_costs(budget: Budget) -> dict[str, float]:
    """Microseconds per ``act`` of each base of BASE_NAMES on BASE_BATCH members (docstring)."""
    from ..config import TaskConfig
    from ..control import make_base
    from ..control.lqg_schedule import ScheduledLQG
    from ..task import SuspensionTask

    config = TaskConfig(**BASE_TASK)
    task = SuspensionTask(config, BASE_BATCH)
    rngs = [np.random.default_rng(i) for i in range(BASE_BATCH)]
    first = [task.reset_member(i, rngs[i], None) for i in range(BASE_BATCH)]
    frames = [np.stack(first).astype(np.float32)]
    zero, active = np.zeros((BASE_BATCH, task.n_actions)), np.ones(BASE_BATCH, dtype=bool)
    for _ in range(budget.single_steps - 1):
        frames.append(task.step(zero, rngs, active)[0].astype(np.float32))
    costs: dict[str, float] = {}
    for name in BASE_NAMES:
        base = (
            ScheduledLQG(config, fused=False) if name.endswith("/each") else make_base(name, config)
        )

        def block(base: Any = base) -> int:
            base.reset()
            for obs in frames:
                base.act(obs)
            return len(frames)

        block()  # warm-up: the first batch allocates the controllers' states
        costs[name] = 1e6 / _best_rate(block, budget.repeats)
    return costs


def _traced_bytes(build: Callable[[], Any]) -> tuple[float, float]:
    """(peak, still held at the end) tracemalloc bytes of ``build()``, above the start."""
    gc.collect()
    tracemalloc.start()
    try:
        before = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        kept = build()
        held, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    del kept
    return float(peak - before), float(held - before)


def _memory_mb() -> dict[str, float]:
    def single() -> gym.Env:
        env = gym.make(ENV_ID)
        env.reset(seed=0)
        action = _zeros(env.action_space)
        for _ in range(5):
            env.step(action)
        return env

    def vector() -> Any:
        env = gym.make_vec(ENV_ID, num_envs=MEMORY_VECTOR_SIZE)
        env.reset(seed=0)
        actions = _zeros(env.action_space)
        for _ in range(5):
            env.step(actions)
        return env

    single().close()  # fills module-level caches, which every environment shares
    peak_1, held_1 = _traced_bytes(single)
    peak_n, held_n = (x / MEMORY_VECTOR_SIZE for x in _traced_bytes(vector))
    return {
        "per_env_single": peak_1 / 1e6,
        "per_env_vector64": peak_n / 1e6,
        "held_per_env_single": held_1 / 1e6,
        "held_per_env_vector64": held_n / 1e6,
    }


def _ppo(budget: Budget) -> tuple[float | None, float | None]:
    """(PPO timesteps per second, fraction of that time in the environment), or Nones."""
    try:  # the train extra, optional: the PPO figures are null without it
        import torch
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError:
        return None, None

    settings = dict(PPO_SETTINGS)
    n_envs = settings.pop("n_envs")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # one thread per training, as on a 2-core machine
    venv = DummyVecEnv([lambda: gym.make(ENV_ID) for _ in range(n_envs)])
    try:
        step_wait = venv.step_wait
        in_env = [0.0]

        def timed_step_wait() -> Any:
            start = time.perf_counter()
            try:
                return step_wait()
            finally:
                in_env[0] += time.perf_counter() - start

        venv.step_wait = timed_step_wait  # type: ignore[method-assign]
        model = PPO("MlpPolicy", venv, seed=0, device="cpu", verbose=0, **settings)
        rollout = int(settings["n_steps"]) * n_envs
        model.learn(rollout)  # warm-up: first reset, first rollout and update
        in_env[0] = 0.0
        done = model.num_timesteps
        gc.collect()
        start = time.perf_counter()
        model.learn(budget.ppo_rollouts * rollout, reset_num_timesteps=False)
        wall = time.perf_counter() - start
        return (model.num_timesteps - done) / wall, in_env[0] / wall
    finally:
        venv.close()
        torch.set_num_threads(threads)


def _ppo_child(rollouts: int) -> None:
    """Entry point of a side-by-side process: prints ``[fps, env_fraction]`` as JSON."""
    budget = Budget.quick()
    budget = Budget(**{**budget.__dict__, "ppo_rollouts": rollouts})
    print(json.dumps(list(_ppo(budget))))


def _ppo_processes(count: int, rollouts: int) -> list[float] | None:
    """PPO fps of ``count`` processes started together, in this process's environment."""
    code = f"from maglev_env.studies.bench import _ppo_child; _ppo_child({rollouts})"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL
        )
        for _ in range(count)
    ]
    fps = []
    for proc in procs:
        out, _ = proc.communicate()
        if proc.returncode != 0:
            return None
        value = json.loads(out.decode().strip().splitlines()[-1])[0]
        if value is None:
            return None
        fps.append(float(value))
    return fps


def _ppo_side_by_side(budget: Budget) -> dict[str, Any] | None:
    """Two PPO trainings at once against one alone (module docstring), or None."""
    if not budget.side_by_side or importlib.util.find_spec("stable_baselines3") is None:
        return None
    # More rollouts than ppo_fps: the two processes' imports and warm-ups must not overlap
    # with the other's timed part by much.
    rollouts = 2 * budget.ppo_rollouts
    alone = _ppo_processes(1, rollouts)
    pair = _ppo_processes(2, rollouts)
    if alone is None or pair is None:
        return None
    return {"alone_fps": alone[0], "pair_fps": pair, "pair_vs_alone": sum(pair) / alone[0]}


def _checkout() -> Path | None:
    """The repository root holding train.py and the main job's configuration, or None."""
    root = Path(__file__).resolve().parents[2]
    needed = (root / "train.py", root / TRAINING_CONFIG[0])
    return root if all(p.is_file() for p in needed) else None


def _trainings(root: Path, count: int, steps: int) -> list[float] | None:
    """SB3's fps of ``count`` main-job trainings started together, or None if one fails."""
    with tempfile.TemporaryDirectory(prefix="maglev-bench-") as tmp:
        procs = []
        for k in range(count):
            command = [
                sys.executable,
                str(root / "train.py"),
                f"--config={TRAINING_CONFIG[0]}",
                f"--env-id={TRAINING_CONFIG[1]}",
                f"--total-timesteps={steps}",
                "--set=eval_freq=1000000000",
                f"--seed={k}",
                "--threads=1",
                f"--out={Path(tmp) / str(k)}",
                "--no-benchmark",
                "--no-progress",
            ]
            procs.append(
                subprocess.Popen(
                    command, cwd=root, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
                )
            )
        codes = [proc.wait() for proc in procs]
        if any(codes):
            return None
        return [
            float(json.loads((Path(tmp) / str(k) / "training.json").read_text())["fps"])
            for k in range(count)
        ]


def _training_fps(budget: Budget) -> dict[str, Any] | None:
    """The main job's training alone and two side by side (module docstring), or None."""
    root = _checkout()
    if (
        budget.training_steps <= 0
        or root is None
        or importlib.util.find_spec("stable_baselines3") is None
    ):
        return None
    alone = _trainings(root, 1, budget.training_steps)
    pair = _trainings(root, 2, budget.training_steps)
    if alone is None or pair is None:
        return None
    return {
        "config": list(TRAINING_CONFIG),
        "steps": budget.training_steps,
        "alone_fps": alone[0],
        "pair_fps": pair,
        "pair_vs_alone": sum(pair) / alone[0],
    }


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


def _numba_threads() -> int | None:
    """Threads of the compiled step (:func:`maglev_env.set_num_threads`), None without numba."""
    return _kernel.get_num_threads() if _kernel.AVAILABLE else None


def _machine() -> dict[str, Any]:
    affinity = getattr(os, "sched_getaffinity", None)
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    return {
        "cpu_count": os.cpu_count(),
        "cpus_usable": len(affinity(0)) if affinity is not None else os.cpu_count(),
        "load_average": [round(x, 2) for x in load] if load is not None else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": _version("numba"),
        "numba_threads": _numba_threads(),
        "gymnasium": gym.__version__,
        "platform": platform.platform(),
    }


def _amplitude_key(amplitude: float) -> str:
    return f"{amplitude:g}"


def run_bench(budget: Budget, quick: bool = False) -> dict[str, Any]:
    """All figures (the ``--json`` keys, see ``KEYS``)."""
    start = time.perf_counter()
    machine = _machine()  # load before the bench adds its own
    env = gym.make(ENV_ID)
    pendulum_env = gym.make("Pendulum-v1")
    single_random: dict[str, float] = {}
    pendulum_random: dict[str, float] = {}
    try:
        _progress("single environment and Pendulum-v1")
        single, pendulum = _paired_rates(env, pendulum_env, budget)
        for amplitude in AMPLITUDES:
            _progress(f"single environment and Pendulum-v1, random actions of {amplitude:g}")
            key = _amplitude_key(amplitude)
            single_random[key], pendulum_random[key] = _paired_rates(
                env, pendulum_env, budget, amplitude
            )
    finally:
        env.close()
        pendulum_env.close()
    pendulum_best = max(pendulum, *pendulum_random.values())
    vector: dict[str, float] = {}
    vector_random: dict[str, dict[str, float]] = {}
    episodes: dict[str, dict[str, float]] = {"0": {}}
    for n in VECTOR_SIZES:
        _progress(f"vector environment, num_envs={n}")
        vector[str(n)], episodes["0"][str(n)] = _vector_rate(n, budget)
    for amplitude in AMPLITUDES:
        key = _amplitude_key(amplitude)
        vector_random[key], episodes[key] = {}, {}
        for n in RANDOM_VECTOR_SIZES:
            _progress(f"vector environment, num_envs={n}, random actions of {amplitude:g}")
            vector_random[key][str(n)], episodes[key][str(n)] = _vector_rate(n, budget, amplitude)
    ems: dict[str, float] = {}
    for n in VECTOR_SIZES:
        _progress(f"vector environment, num_envs={n}, EMS magnets")
        ems[str(n)] = _vector_rate(n, budget, suspension="ems")[0]
    ratios = {"0": {n: rate / pendulum_best for n, rate in vector.items()}}
    for key, rates in vector_random.items():
        ratios[key] = {n: rate / pendulum_best for n, rate in rates.items()}
    _progress("passive crossing")
    realtime = _realtime_factor(budget)
    _progress("reset")
    reset = _reset_seconds(budget)
    vector_reset = _vector_reset_seconds(budget)
    _progress("bridge modes")
    modes = _mode_scaling(budget)
    _progress("memory")
    memory = _memory_mb()
    _progress("base controllers of the residual experts")
    bases = _base_costs(budget)
    _progress("PPO")
    ppo_fps, ppo_env = _ppo(budget)
    if budget.side_by_side:
        _progress("PPO, two processes side by side")
    side_by_side = _ppo_side_by_side(budget)
    if budget.training_steps > 0:
        _progress("the main job's training, alone and two side by side")
    training = _training_fps(budget)
    return {
        "single_steps_per_s": single,
        "pendulum_steps_per_s": pendulum,
        "single_vs_pendulum": single / pendulum,
        "single_random_steps_per_s": single_random,
        "single_random_pendulum_steps_per_s": pendulum_random,
        "single_random_vs_pendulum": {
            key: rate / pendulum_random[key] for key, rate in single_random.items()
        },
        "vector_steps_per_s": vector,
        "vector_random_steps_per_s": vector_random,
        "vector_vs_pendulum": ratios,
        "vector_episodes_per_1k": episodes,
        "ems_vector_steps_per_s": ems,
        "ems_vs_linear": {n: rate / vector[n] for n, rate in ems.items()},
        "realtime_factor": realtime,
        "reset_s": reset,
        "vector_reset_s": vector_reset,
        "mode_scaling": modes,
        "memory_mb": memory,
        "base_us_per_step": bases,
        "scheduled_fused_speedup": bases["lqg-scheduled/each"] / bases["lqg-scheduled"],
        "ppo_fps": ppo_fps,
        "ppo_env_fraction": ppo_env,
        "ppo_side_by_side": side_by_side,
        "training_fps": training,
        "machine": machine,
        "quick": quick,
        "wall_s": time.perf_counter() - start,
    }


def format_table(data: dict[str, Any]) -> str:
    """The figures as a readable table."""

    def row(label: str, value: str) -> str:
        return f"  {label:<46s} {value}"

    m = data["machine"]
    lines = [
        f"maglev_env bench{' (quick)' if data['quick'] else ''}: {ENV_ID}, default scenario",
        f"  machine: {m['cpus_usable']} usable CPUs of {m['cpu_count']}, load {m['load_average']}, "
        f"Python {m['python']}, numpy {m['numpy']}, numba threads {m.get('numba_threads')}",
        row("single env (gymnasium.make)", f"{data['single_steps_per_s']:,.0f} steps/s"),
        row("Pendulum-v1", f"{data['pendulum_steps_per_s']:,.0f} steps/s"),
        row("single env / Pendulum-v1", f"{data['single_vs_pendulum']:.4f}"),
    ]
    for key, rate in data["single_random_steps_per_s"].items():
        pend = data["single_random_pendulum_steps_per_s"][key]
        ratio = data["single_random_vs_pendulum"][key]
        lines.append(
            row(
                f"single env, random actions {key}",
                f"{rate:,.0f} steps/s (Pendulum-v1 {pend:,.0f}: {ratio:.3f} x)",
            )
        )
    ratios, episodes = data["vector_vs_pendulum"], data["vector_episodes_per_1k"]
    series = [("0", data["vector_steps_per_s"]), *data["vector_random_steps_per_s"].items()]
    for key, rates in series:
        label = "zero actions" if key == "0" else f"random actions {key}"
        for n, rate in rates.items():
            lines.append(
                row(
                    f"vector env, num_envs={n}, {label}",
                    f"{rate:,.0f} env steps/s ({ratios[key][n]:.2f} x Pendulum-v1, "
                    f"{episodes[key][n]:.2f} episodes per 1k steps)",
                )
            )
    for n, rate in data["ems_vector_steps_per_s"].items():
        lines.append(
            row(
                f"vector env, num_envs={n}, EMS magnets",
                f"{rate:,.0f} env steps/s ({data['ems_vs_linear'][n]:.3f} x linear)",
            )
        )
    lines += [
        row("passive crossing (simulate)", f"{data['realtime_factor']:.1f} x realtime"),
        row("reset, single env", f"{data['reset_s'] * 1e3:.2f} ms"),
        row(
            f"reset, vector of {RESET_VECTOR_SIZE}, per member",
            f"{data['vector_reset_s'] * 1e3:.2f} ms",
        ),
    ]
    for n, cost in data["mode_scaling"].items():
        lines.append(
            row(f"step, {n} bridge modes", f"{cost['us_per_step']:,.0f} us ({cost['ratio']:.2f} x)")
        )
    mem = data["memory_mb"]
    lines += [
        row("peak memory per env, single", f"{mem['per_env_single']:.2f} MB"),
        row(
            f"peak memory per env, vector of {MEMORY_VECTOR_SIZE}",
            f"{mem['per_env_vector64']:.2f} MB",
        ),
        row("  held after 5 steps, single", f"{mem['held_per_env_single']:.2f} MB"),
        row(
            f"  held after 5 steps, vector of {MEMORY_VECTOR_SIZE}",
            f"{mem['held_per_env_vector64']:.2f} MB",
        ),
    ]
    for name, cost in data["base_us_per_step"].items():
        lines.append(row(f"base {name}, {BASE_BATCH} members", f"{cost:,.0f} us per step"))
    lines.append(
        row("scheduled LQG, fused bank speed-up", f"{data['scheduled_fused_speedup']:.2f} x")
    )
    if data["ppo_fps"] is None:
        lines.append(row("PPO training", "skipped (stable-baselines3 not installed)"))
    else:
        lines += [
            row("PPO training", f"{data['ppo_fps']:,.0f} steps/s"),
            row(
                "PPO time in the environment",
                f"{100 * data['ppo_env_fraction']:.1f} %",
            ),
        ]
    pair = data["ppo_side_by_side"]
    if pair is None:
        lines.append(row("PPO, two side by side", "skipped (--quick or no stable-baselines3)"))
    else:
        lines.append(
            row(
                "PPO, two side by side",
                f"{pair['pair_fps'][0]:,.0f} + {pair['pair_fps'][1]:,.0f} steps/s against "
                f"{pair['alone_fps']:,.0f} alone ({pair['pair_vs_alone']:.2f} x)",
            )
        )
    training = data["training_fps"]
    if training is None:
        lines.append(
            row("main job training", "skipped (--quick, no stable-baselines3 or train.py)")
        )
    else:
        lines += [
            row("main job training, alone", f"{training['alone_fps']:,.0f} env steps/s"),
            row(
                "main job training, two side by side",
                f"{training['pair_fps'][0]:,.0f} + {training['pair_fps'][1]:,.0f} env steps/s "
                f"({training['pair_vs_alone']:.2f} x alone)",
            ),
        ]
    lines.append(row("bench wall time", f"{data['wall_s']:.0f} s"))
    return "\n".join(lines)


def _configure(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="fewer repetitions, shorter runs and a smaller PPO run (under a minute)",
    )
    return parser


DESCRIPTION = (
    f"Throughput, step and reset cost, memory and PPO training speed of {ENV_ID} on the default "
    "scenario (best of a few timed repetitions after warm-up). The full run takes a few minutes."
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the ``bench`` subcommand to ``subparsers`` (from ``add_subparsers``)."""
    parser = subparsers.add_parser("bench", help="performance figures", description=DESCRIPTION)
    return _configure(parser)


def run(args: argparse.Namespace) -> int:
    """Run the bench for parsed arguments (``--json``, ``--quick``); returns the exit status."""
    budget = Budget.quick() if args.quick else Budget.full()
    data = run_bench(budget, quick=args.quick)
    print(json.dumps(data, indent=2) if args.json else format_table(data))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = _configure(argparse.ArgumentParser(prog="maglev-env bench", description=DESCRIPTION))
    return run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
