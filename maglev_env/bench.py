"""Performance figures of the environments: ``python -m maglev_env bench [--json] [--quick]``.

Everything runs on the default scenario (``MaglevBridge-v0``: 100 km/h, 20 m/s mean wind,
0.01 s control step, 0.002 s physics step) with zero actions: the passive suspension, whose
gaps leave their band in about half of these crossings (seed 0 after 870 of 3096 steps), so the
episodes end at their natural places.

Method:

- Throughputs and step costs are the best of ``repeats`` timed blocks (``time.perf_counter``)
  after warm-up steps. As with ``timeit``, the best block is the one least disturbed by other
  processes on the machine; slower blocks measure the neighbours, not the code.
- Single environments reset when an episode ends, inside the timed block (Pendulum-v1 every 200
  steps, the maglev task where its crossing ends); the native vector environment autoresets by
  itself. The single environment and Pendulum-v1 are timed in alternating blocks (twice
  ``repeats`` each), so that drifts of the machine's speed hit both alike.
- ``realtime_factor``: simulated time over the wall time of one whole ``simulate()`` call, field
  generation and static solve included (best of ``crossings`` runs).
- ``reset_s``: mean ``env.reset()`` time over ``resets`` new seeds (best of ``repeats`` means).
- ``memory_mb``: tracemalloc peak (numpy buffers included; 1 MB = 10^6 bytes) while making,
  resetting and stepping 5 times an environment, minus what was allocated before, per member:
  the single environment, and a native vector environment of 64 members divided by 64. Caches
  shared by all environments are filled beforehand, so they do not count. The peak is mostly
  scratch space of construction and reset (one member at a time), hence far lower per member in
  the vector environment; ``held_per_env_*`` is what stays allocated after those steps.
- ``ppo_fps``: PPO with the train.py defaults (``agents.training.resolve(TrainArgs())``) learns one
  rollout (n_steps x n_envs) as warm-up, then ``ppo_rollouts`` more are timed: timesteps / wall
  time, as SB3 reports ``fps``. ``ppo_env_fraction`` is the share of that wall time spent in
  ``MaglevSB3VecEnv.step_wait`` (physics and autoresets). Both are null without
  stable-baselines3 or where the repository's ``agents`` package is not importable (run from
  the repository root); torch is imported only there.

``add_parser`` and ``run`` plug the command into :mod:`maglev_env.cli`.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import os
import platform
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from .params import PaperBridgeParams
from .simulate import Scenario, SimulationConfig, simulate

ENV_ID = "MaglevBridge-v0"
VECTOR_SIZES = (1, 16, 64, 256)
MODES_PER_FAMILY = (2, 4, 8, 16)
"""Three mode families (vertical, transverse, torsional): 6, 12, 24 and 48 bridge modes."""
MEMORY_VECTOR_SIZE = 64
CROSSING = Scenario(case="bridge-wind", speed_kmh=100.0, wind_speed=20.0, seed=0)

KEYS = (
    "single_steps_per_s",
    "pendulum_steps_per_s",
    "single_vs_pendulum",
    "vector_steps_per_s",
    "realtime_factor",
    "reset_s",
    "mode_scaling",
    "memory_mb",
    "ppo_fps",
    "ppo_env_fraction",
    "machine",
    "quick",
    "wall_s",
)
"""Top-level keys of ``--json``."""


@dataclass(frozen=True)
class Budget:
    """How much work each measurement does.

    Attributes:
        repeats: timed blocks per throughput figure (the best one is kept).
        warmup_steps: untimed steps before the first block.
        single_steps: steps per block of a single environment (maglev and mode scaling).
        pendulum_steps: steps per block of Pendulum-v1 (cheap, so many more).
        vector_env_steps: environment steps per block of a vector environment, spread over
            ``num_envs`` members, but at least ``min_vector_steps`` vector steps.
        min_vector_steps: see ``vector_env_steps``.
        resets: resets averaged per block of ``reset_s``.
        crossings: passive crossings timed (best kept).
        ppo_rollouts: PPO rollouts timed after the warm-up rollout.
    """

    repeats: int
    warmup_steps: int
    single_steps: int
    pendulum_steps: int
    vector_env_steps: int
    min_vector_steps: int
    resets: int
    crossings: int
    ppo_rollouts: int

    @classmethod
    def full(cls) -> Budget:
        return cls(
            repeats=5,
            warmup_steps=50,
            single_steps=2000,
            pendulum_steps=20_000,
            vector_env_steps=4000,
            min_vector_steps=40,
            resets=10,
            crossings=3,
            ppo_rollouts=2,
        )

    @classmethod
    def quick(cls) -> Budget:
        return cls(
            repeats=3,
            warmup_steps=10,
            single_steps=300,
            pendulum_steps=5000,
            vector_env_steps=500,
            min_vector_steps=10,
            resets=3,
            crossings=1,
            ppo_rollouts=1,
        )


def _progress(message: str) -> None:
    # stderr, so that --json output on stdout stays parseable.
    print(f"bench: {message}", file=sys.stderr, flush=True)


def _zeros(space: gym.Space) -> np.ndarray:
    """The zero action of a Box space (no control: the passive suspension)."""
    return np.zeros(space.shape or (), dtype=np.float32)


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
    action = _zeros(env.action_space)
    env.reset(seed=0)

    def block(n: int) -> int:
        for _ in range(n):
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return n

    block(budget.warmup_steps)
    return _best_rate(lambda: block(steps), budget.repeats)


def _paired_rates(env: gym.Env, pendulum: gym.Env, budget: Budget) -> tuple[float, float]:
    """Steps per second of ``env`` and of ``pendulum``, timed in alternating blocks.

    The machine's speed drifts (a virtual CPU shares its core with others), so the two best
    blocks are taken from interleaved rounds rather than from two separate series: both then
    see the same fast and slow spells, and their ratio is what it would be on a steady machine.
    """
    rates: tuple[list[float], list[float]] = ([], [])
    steps = (budget.single_steps, budget.pendulum_steps)
    for e in (env, pendulum):
        e.reset(seed=0)
        _steps(e, budget.warmup_steps)
    for _ in range(2 * budget.repeats):
        for k, e in enumerate((env, pendulum)):
            gc.collect()
            start = time.perf_counter()
            _steps(e, steps[k])
            rates[k].append(steps[k] / (time.perf_counter() - start))
    return max(rates[0]), max(rates[1])


def _steps(env: gym.Env, n: int) -> None:
    """``n`` zero-action steps, resetting where an episode ends."""
    action = _zeros(env.action_space)
    for _ in range(n):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()


def _vector_rate(num_envs: int, budget: Budget) -> float:
    """Environment steps per second (num_envs x vector steps / s) of the native vector env."""
    env = gym.make_vec(ENV_ID, num_envs=num_envs)
    try:
        env.reset(seed=0)
        actions = _zeros(env.action_space)
        steps = max(budget.min_vector_steps, budget.vector_env_steps // num_envs)

        def block(n: int) -> int:
            for _ in range(n):
                env.step(actions)
            return n * num_envs

        block(max(2, budget.warmup_steps // 5))
        return _best_rate(lambda: block(steps), budget.repeats)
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
    env = gym.make(ENV_ID)
    try:
        env.reset(seed=0)
        seeds = iter(range(1, 1 + budget.repeats * budget.resets))

        def block() -> int:
            for _ in range(budget.resets):
                env.reset(seed=next(seeds))
            return budget.resets

        return 1.0 / _best_rate(block, budget.repeats)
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
    try:
        import torch
        from stable_baselines3 import PPO

        from agents.training import TrainArgs, make_vec_env, resolve
    except ImportError:
        return None, None

    cfg = resolve(TrainArgs())
    hp = dict(cfg["hyperparams"])
    policy = hp.pop("policy", "MlpPolicy")
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # as agents.training.train does
    venv = make_vec_env(
        cfg["env_id"], cfg["env_kwargs"], cfg["n_envs"], cfg["seed"], cfg["normalize"]
    )
    try:
        inner = venv.unwrapped
        step_wait = inner.step_wait
        in_env = [0.0]

        def timed_step_wait() -> Any:
            start = time.perf_counter()
            try:
                return step_wait()
            finally:
                in_env[0] += time.perf_counter() - start

        inner.step_wait = timed_step_wait  # type: ignore[method-assign]
        model = PPO(policy, venv, seed=cfg["seed"], device="cpu", verbose=0, **hp)
        rollout = int(hp.get("n_steps", 2048)) * cfg["n_envs"]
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


def _version(package: str) -> str | None:
    try:
        return importlib.metadata.version(package)
    except importlib.metadata.PackageNotFoundError:
        return None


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
        "gymnasium": gym.__version__,
        "platform": platform.platform(),
    }


def run_bench(budget: Budget, quick: bool = False) -> dict[str, Any]:
    """All figures (the ``--json`` keys, see ``KEYS``)."""
    start = time.perf_counter()
    machine = _machine()  # load before the bench adds its own
    _progress("single environment and Pendulum-v1")
    env = gym.make(ENV_ID)
    pendulum_env = gym.make("Pendulum-v1")
    try:
        single, pendulum = _paired_rates(env, pendulum_env, budget)
    finally:
        env.close()
        pendulum_env.close()
    vector: dict[str, float] = {}
    for n in VECTOR_SIZES:
        _progress(f"vector environment, num_envs={n}")
        vector[str(n)] = _vector_rate(n, budget)
    _progress("passive crossing")
    realtime = _realtime_factor(budget)
    _progress("reset")
    reset = _reset_seconds(budget)
    _progress("bridge modes")
    modes = _mode_scaling(budget)
    _progress("memory")
    memory = _memory_mb()
    _progress("PPO")
    ppo_fps, ppo_env = _ppo(budget)
    return {
        "single_steps_per_s": single,
        "pendulum_steps_per_s": pendulum,
        "single_vs_pendulum": single / pendulum,
        "vector_steps_per_s": vector,
        "realtime_factor": realtime,
        "reset_s": reset,
        "mode_scaling": modes,
        "memory_mb": memory,
        "ppo_fps": ppo_fps,
        "ppo_env_fraction": ppo_env,
        "machine": machine,
        "quick": quick,
        "wall_s": time.perf_counter() - start,
    }


def format_table(data: dict[str, Any]) -> str:
    """The figures as a readable table."""

    def row(label: str, value: str) -> str:
        return f"  {label:<38s} {value}"

    m = data["machine"]
    lines = [
        f"maglev_env bench{' (quick)' if data['quick'] else ''}: {ENV_ID}, default scenario",
        f"  machine: {m['cpus_usable']} usable CPUs of {m['cpu_count']}, load {m['load_average']}, "
        f"Python {m['python']}, numpy {m['numpy']}",
        row("single env (gymnasium.make)", f"{data['single_steps_per_s']:,.0f} steps/s"),
        row("Pendulum-v1", f"{data['pendulum_steps_per_s']:,.0f} steps/s"),
        row("single env / Pendulum-v1", f"{data['single_vs_pendulum']:.4f}"),
    ]
    for n, rate in data["vector_steps_per_s"].items():
        lines.append(row(f"vector env, num_envs={n}", f"{rate:,.0f} env steps/s"))
    lines += [
        row("passive crossing (simulate)", f"{data['realtime_factor']:.1f} x realtime"),
        row("reset", f"{data['reset_s'] * 1e3:.1f} ms"),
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
    if data["ppo_fps"] is None:
        lines.append(row("PPO training", "skipped (stable-baselines3 or agents not importable)"))
    else:
        lines += [
            row("PPO training", f"{data['ppo_fps']:,.0f} steps/s"),
            row(
                "PPO time in the environment",
                f"{100 * data['ppo_env_fraction']:.1f} % (target < 20 %)",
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
