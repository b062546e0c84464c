"""ARS with paired crossings (agents.training.paired_ars): each direction's two candidates ride the
same crossing, the batched candidate actions are the library policy's, and train.py runs it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch as th

pytest.importorskip("sb3_contrib")

from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

from agents.benchmark.specs import sb3_spec
from agents.training.paired_ars import CROSSING_SEED_LOW, PairedARS
from agents.training.sb3_vec_env import MaglevSB3VecEnv
from maglev_env.envs.maglev_bridge import MaglevBridgeEnv

ROOT = Path(__file__).resolve().parents[2]
ENV = dict(speed_kmh=(60.0, 140.0), wind_speed=(0.0, 10.0), observation="estimate")


def _venv(n: int, steps: int = 40, **kwargs: object) -> VecNormalize:
    inner = MaglevSB3VecEnv(num_envs=n, on_bridge=False, max_episode_steps=steps, **ENV, **kwargs)
    return VecNormalize(VecMonitor(inner), norm_reward=False)


def _model(n_delta: int = 2, **kwargs: object) -> PairedARS:
    return PairedARS("LinearPolicy", _venv(2 * n_delta), n_delta=n_delta, seed=5, **kwargs)


def _candidates(model: PairedARS, weights: th.Tensor) -> tuple[np.ndarray, list[float]]:
    _, callback = model._setup_learn(10_000, CallbackList([]))
    centred = model.evaluate_candidates(weights, callback, None).numpy()
    return centred, [info["r"] for info in model.ep_info_buffer]


def test_members_given_one_seed_ride_one_crossing() -> None:
    venv = MaglevSB3VecEnv(num_envs=4, on_bridge=False, **ENV)
    venv.seed_members([7, 9, 7, 9])
    obs = venv.reset()
    info = venv.reset_infos
    np.testing.assert_array_equal(obs[0], obs[2])
    assert info[0] == info[2] and info[1] == info[3] and info[0] != info[1]
    for bad in ([7, 9, 7], [7, 9, 7, -1], [7, 9, 7, True], [7, 9, 7, 1.5]):
        with pytest.raises(ValueError, match="seeds must be 4 integers >= 0"):
            venv.seed_members(bad)  # type: ignore[arg-type]


def test_a_pair_rides_one_crossing_and_pairs_differ() -> None:
    model = _model()
    n = model.n_params
    w = th.zeros((4, n))
    w[1] = w[3] = 0.05  # direction 1's two candidates alike: its pair must return alike
    w[0], w[2] = 0.05, -0.05
    centred, raw = _candidates(model, w)
    assert raw[1] == raw[3]  # the same crossing and the same policy
    assert raw[0] != raw[2]
    assert raw[1] != pytest.approx(raw[0], abs=1e-9)  # the pairs ride different crossings
    np.testing.assert_allclose(centred[:2], -centred[2:], rtol=0, atol=1e-5)
    assert centred[1] == 0.0 and centred[3] == 0.0
    assert centred[0] == pytest.approx(0.5 * (raw[0] - raw[2]), rel=1e-5)


def test_crossings_are_drawn_from_the_seed_away_from_the_benchmarks() -> None:
    a, b = _model(), _model()
    draw = a._crossings.integers(CROSSING_SEED_LOW, 2**31 - 1, 100)
    np.testing.assert_array_equal(draw, b._crossings.integers(CROSSING_SEED_LOW, 2**31 - 1, 100))
    assert draw.min() >= 10_000_000


@pytest.mark.parametrize("with_bias", [False, True])
def test_the_batched_candidate_actions_are_the_policys_own(with_bias: bool) -> None:
    model = _model(policy_kwargs={"with_bias": with_bias})
    rng = np.random.default_rng(0)
    weights = rng.normal(0.0, 0.3, (4, model.n_params))
    obs = rng.normal(0.0, 1.0, (4, model.observation_space.shape[0])).astype(np.float32)
    batched = model._candidate_actions(*model._linear_maps(weights, obs.shape[1]), obs)
    for i in range(4):
        model.policy.load_from_vector(weights[i].astype(np.float32))
        own, _ = model.policy.predict(obs[i], deterministic=True)
        np.testing.assert_allclose(batched[i], own, rtol=1e-5, atol=1e-5)
    assert np.abs(batched).max() <= 1.0


def test_learning_moves_the_weights_and_counts_the_steps() -> None:
    model = _model(learning_rate=0.05, delta_std=0.05)
    model.learn(total_timesteps=320)
    assert model.num_timesteps == 320  # 2 generations of 4 members x 40 steps
    assert model._n_updates == 2
    assert float(model.weights.abs().sum()) > 0.0


def test_bad_settings_name_themselves() -> None:
    with pytest.raises(ValueError, match=r"n_envs must be 2 \* n_delta = 4, got n_envs 6"):
        PairedARS("LinearPolicy", _venv(6), n_delta=2)
    with pytest.raises(ValueError, match="policy must be 'LinearPolicy' for algo ars"):
        PairedARS("MlpPolicy", _venv(4), n_delta=2)


def test_train_py_runs_ars_and_the_benchmark_loads_it(tmp_path: Path) -> None:
    out = tmp_path / "ars"
    env_kwargs = '{"observation": "estimate", "speed_kmh": 140.0, "wind_speed": 5.0}'
    cmd = [
        sys.executable, "train.py", "--algo", "ars", "--env-id", "MaglevGround-v1",
        "--env-kwargs", env_kwargs, "--set", "n_envs=4", "--set", "n_delta=2",
        "--set", "n_top=2", "--set", "eval_freq=100000000",
        "--total-timesteps", "100", "--seed", "2", "--no-benchmark", "--no-progress",
        "--out", str(out),
    ]  # fmt: skip
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    spec = sb3_spec("ars", out)
    assert "residual x0.3 on lqg-scheduled" in spec.description
    env = MaglevBridgeEnv(on_bridge=False, **spec.env_kwargs, speed_kmh=140.0, wind_speed=5.0)
    ctrl = spec.make(env.task.config)
    obs, _ = env.reset(seed=1_000_000)
    action = ctrl.act(obs)
    assert action.shape == (6,) and np.all(np.abs(action) <= 1.0)
