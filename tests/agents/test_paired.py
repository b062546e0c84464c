"""The paired training reward: each member's reward less its twin's on the same crossing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.vec_env import VecMonitor

from agents.training.paired import VecPairedReward, check_twin
from agents.training.sb3_vec_env import TWIN_REWARD, MaglevSB3VecEnv
from maglev_env.envs.maglev_bridge import REWARD_TERMS
from tests.routes import SHORT

# Speeds and winds drawn per crossing, so that every autoreset draws a new crossing, which the
# twin must draw alike; about 100 control steps per crossing at 200 km/h on the short route.
ARGS = {"on_bridge": False, "simulation": SHORT, "speed_kmh": (150.0, 200.0),
        "wind_speed": (0.0, 12.0)}  # fmt: skip


def _venv(twin: bool, seed: int = 7, **kwargs: object) -> MaglevSB3VecEnv:
    venv = MaglevSB3VecEnv(num_envs=3, twin=twin, **{**ARGS, **kwargs})  # type: ignore[arg-type]
    venv.seed(seed)
    venv.reset()
    return venv


@pytest.mark.parametrize("base", [None, "lqg"])
def test_with_the_agent_at_rest_the_paired_reward_is_zero(base: str | None) -> None:
    # The agent's action zero: the member is its twin (the base alone, or passive), step for
    # step, through autoresets onto new crossings; their rewards are equal to the bit.
    kwargs = {} if base is None else {"base": base}
    venv = VecPairedReward(VecMonitor(_venv(True, **kwargs)))
    resets = 0
    for _ in range(330):
        _, rewards, dones, infos = venv.step(np.zeros((3, 6), dtype=np.float32))
        assert not np.any(rewards), rewards
        assert all(info[TWIN_REWARD] < 0.0 for info in infos)
        resets += int(dones.sum())
    assert resets >= 6  # two crossings or more per member


def test_the_twin_rides_the_same_crossing_as_a_member_at_rest() -> None:
    # The agent acting: the twin's rewards are those of an independent batch with the same
    # seed and the agent at rest (its crossings the same, its actions the base's alone), and
    # the paired reward is the member's less them.
    rng = np.random.default_rng(0)
    paired = VecPairedReward(VecMonitor(_venv(True)))
    raw = _venv(False)
    rest = _venv(False)
    for _ in range(230):
        action = rng.uniform(-0.3, 0.3, (3, 6)).astype(np.float32)
        _, out, dones, infos = paired.step(action)
        _, r_raw, dones_raw, _ = raw.step(action)
        _, _, dones_rest, rest_infos = rest.step(np.zeros((3, 6), dtype=np.float32))
        # Autoresets in step with the member: the crossings end together.
        np.testing.assert_array_equal(dones, dones_raw)
        np.testing.assert_array_equal(dones, dones_rest)
        twin = np.array([info[TWIN_REWARD] for info in infos])
        expected = np.array(
            [sum(i[k] for k in REWARD_TERMS if k != "reward_termination") for i in rest_infos]
        )
        np.testing.assert_allclose(twin, expected, rtol=1e-12, atol=0.0)
        np.testing.assert_array_equal(out, r_raw - twin.astype(np.float32))  # in float32
    assert np.any(out != 0.0)


def test_an_inactive_wrapper_passes_the_rewards_through_and_a_missing_twin_is_named() -> None:
    raw, inactive = _venv(False), VecPairedReward(VecMonitor(_venv(False)), active=False)
    for _ in range(10):
        action = np.full((3, 6), 0.1, dtype=np.float32)
        np.testing.assert_array_equal(raw.step(action)[1], inactive.step(action)[1])
    no_twin = VecPairedReward(VecMonitor(_venv(False)))
    with pytest.raises(RuntimeError, match="twin=True"):
        no_twin.step(np.zeros((3, 6), dtype=np.float32))


@pytest.mark.parametrize("value", [1, "yes", None, 0.0])
def test_bad_twin_baseline_values_name_the_key(value: object) -> None:
    with pytest.raises(ValueError, match="twin_baseline must be true or false"):
        check_twin(value, "hp.yml")
    assert check_twin(True, "hp.yml") is True


def test_a_run_trains_on_the_paired_reward(tmp_path: Path) -> None:
    from agents.training import TrainArgs, train

    out = train(
        TrainArgs(
            env_id="MaglevGround-v1",
            total_timesteps=256,
            n_envs=2,
            seed=0,
            out=tmp_path / "run",
            progress_bar=False,
            overrides={
                "twin_baseline": True,
                "base": "lqg",
                "eval_freq": 128,
                "n_eval_episodes": 1,
                "n_steps": 64,
                "batch_size": 64,
            },
        )
    )
    import yaml

    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["twin_baseline"] is True and cfg["base"] == "lqg"
    # The monitor records the environment's own rewards, not the paired ones.
    monitor = (out / "monitor.csv").read_text().splitlines()
    assert len(monitor) >= 2
