"""Train an SB3 agent on a maglev environment and benchmark it against the passive suspension.

    python train.py                      # PPO on MaglevBridge-v0 (about 12 min on 2 cores)
    python train.py --algo sac --env-id MaglevGround-v0 --total-timesteps 200000 --seed 1
    python train.py --env-kwargs '{"wind_speed": [0, 30]}' --out runs/windy

The logic is in agents/training.py; hyperparameters in agents/hyperparams/ALGO.yml.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from agents.training import ALGOS, ENV_IDS, TrainArgs, train


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--algo", choices=ALGOS, default="ppo", help="algorithm (default ppo)")
    p.add_argument("--env-id", choices=ENV_IDS, default="MaglevBridge-v0")
    p.add_argument(
        "--env-kwargs",
        default="{}",
        help="JSON object of environment arguments, e.g. '{\"wind_speed\": [0, 30]}'",
    )
    p.add_argument(
        "--total-timesteps",
        type=int,
        default=None,
        help="environment steps (default from the hyperparameter file)",
    )
    p.add_argument("--n-envs", type=int, default=None, help="vehicles stepped together")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        help="hyperparameter YAML keyed by env id (default agents/hyperparams/ALGO.yml)",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="run folder (default runs/ALGO_ENV_seedS)"
    )
    p.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    p.add_argument(
        "--no-benchmark",
        action="store_true",
        help="skip the benchmark against passive after training",
    )
    p.add_argument("--benchmark-episodes", type=int, default=3)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", type=int, default=0)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        env_kwargs = json.loads(args.env_kwargs)
        if not isinstance(env_kwargs, dict):
            raise ValueError
    except ValueError:
        print(
            f"train.py: error: --env-kwargs must be a JSON object, got {args.env_kwargs!r}",
            file=sys.stderr,
        )
        return 2
    if args.total_timesteps is not None and args.total_timesteps < 1:
        print("train.py: error: --total-timesteps must be >= 1", file=sys.stderr)
        return 2
    if args.n_envs is not None and args.n_envs < 1:
        print("train.py: error: --n-envs must be >= 1", file=sys.stderr)
        return 2
    targs = TrainArgs(
        algo=args.algo,
        env_id=args.env_id,
        env_kwargs=env_kwargs,
        total_timesteps=args.total_timesteps,
        n_envs=args.n_envs,
        seed=args.seed,
        config=args.config,
        out=args.out,
        overwrite=args.overwrite,
        progress_bar=not args.no_progress,
        verbose=args.verbose,
    )
    try:
        out = train(targs)
    except (ValueError, FileExistsError, FileNotFoundError) as exc:
        print(f"train.py: error: {exc}", file=sys.stderr)
        return 2
    print(f"run folder: {out}")
    if not args.no_benchmark:
        from agents.benchmark import benchmark_run

        print(benchmark_run(out, episodes=args.benchmark_episodes))
    return 0


if __name__ == "__main__":
    sys.exit(main())
