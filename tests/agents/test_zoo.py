"""The hyperparameter files in rl-baselines3-zoo's format: the zoo reads them and trains."""

from __future__ import annotations

import argparse
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

pytest.importorskip("rl_zoo3")

import maglev_env  # noqa: F401  (registers the environments the zoo makes)
from agents.training import HYPERPARAMS_DIR, TrainArgs, resolve
from maglev_env.envs import ENV_IDS

ROOT = Path(__file__).resolve().parents[2]


def _zoo_algos() -> list[str]:
    from rl_zoo3.utils import ALGOS

    return sorted(a for a in ALGOS if (HYPERPARAMS_DIR / f"{a}.yml").is_file())


@pytest.mark.parametrize("algo", _zoo_algos())
def test_the_zoo_passes_the_algorithm_only_its_own_arguments(algo: str, tmp_path: Path) -> None:
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.utils import ALGOS

    allowed = set(inspect.signature(ALGOS[algo].__init__).parameters)
    path = HYPERPARAMS_DIR / f"{algo}.yml"
    env_ids = [e for e in yaml.safe_load(path.read_text()) if e in ENV_IDS]
    assert env_ids
    for env_id in env_ids:
        manager = ExperimentManager(
            argparse.Namespace(),
            algo,
            env_id,
            str(tmp_path),
            config=str(HYPERPARAMS_DIR / f"{algo}.yml"),
        )
        hyperparams, _ = manager.read_hyperparameters()
        hyperparams, *_ = manager._preprocess_hyperparams(hyperparams)
        # The zoo turns noise_type and noise_std into action_noise later, with the env.
        passed = set(hyperparams) - {"noise_type", "noise_std"}
        assert passed <= allowed, (env_id, sorted(passed - allowed))
        # What the zoo trains on is what train.py does (train.py's own keys aside).
        cfg = resolve(TrainArgs(algo=algo, env_id=env_id))
        assert manager.n_timesteps == cfg["total_timesteps"], env_id
        assert manager.n_envs == cfg["n_envs"], env_id
        zoo_env = {k: tuple(v) if isinstance(v, list) else v for k, v in manager.env_kwargs.items()}
        ours = {k: tuple(v) if isinstance(v, list) else v for k, v in cfg["env_kwargs"].items()}
        assert zoo_env.items() <= ours.items(), env_id
        assert manager.normalize_kwargs == cfg["normalize"], env_id


@pytest.mark.slow
def test_the_zoo_trains_ppo_from_the_file(tmp_path: Path) -> None:
    # The README's command, with a few hundred steps (one PPO rollout of 8 x 512 steps).
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        "MaglevBridge-v1",
        "--gym-packages",
        "maglev_env",
        "--conf-file",
        "agents/hyperparams/ppo.yml",
        "-n",
        "300",
        "-f",
        str(tmp_path),
        "--seed",
        "0",
    ]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
    done = subprocess.run(
        cmd, cwd=ROOT, capture_output=True, text=True, timeout=600, env=env, check=False
    )
    assert done.returncode == 0, done.stderr[-3000:]
    (run,) = (tmp_path / "ppo").iterdir()
    assert (run / "MaglevBridge-v1.zip").is_file()
    assert (run / "MaglevBridge-v1" / "vecnormalize.pkl").is_file()
    from stable_baselines3.common.monitor import load_results

    # One file per vehicle; no crossing ends within one rollout of 512 steps.
    assert len(list(run.glob("*.monitor.csv"))) == 8
    assert {"r", "l", "t"} <= set(load_results(str(run)).columns)
