"""The scheduled LQG (maglev_env.control.lqg_schedule): its weights and designs."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from maglev_env.control.lqg_schedule import REGIME_DESIGNS, RegimeDesign, ScheduledLQG
from maglev_env.control.lqr import LQGController
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.task import SuspensionTask, TaskConfig

ESTIMATE = TaskConfig(observation="estimate", on_bridge=False, speed_kmh=80.0, wind_speed=4.0)


def _rollout(controller, steps: int = 60, seed: int = 3) -> np.ndarray:
    env = MaglevBridgeEnv(observation="estimate", on_bridge=False, speed_kmh=80.0, wind_speed=4.0)
    obs, _ = env.reset(seed=seed)
    controller.reset()
    actions = []
    for _ in range(steps):
        a = controller.act(obs)
        actions.append(a)
        obs, *_ = env.step(a)
    return np.array(actions)


def test_one_design_is_the_lqg_made_for_that_speed_and_wind() -> None:
    # One regime and one speed anchor: the blend's weight is 1 and the action that LQG's.
    regime = RegimeDesign("only", 2.0, 11.0, {})
    sched = ScheduledLQG(ESTIMATE, regimes=(regime,), speed_anchors_kmh=(70.0,))
    sensors = replace(
        ESTIMATE, observation="sensors", speed_kmh=(70.0, 70.0), wind_speed=(11.0, 11.0)
    )
    lqg = LQGController(sensors)
    frame = sched.frame

    class Sensors:
        name = "lqg on the sensor channels"

        def act(self, obs: np.ndarray) -> np.ndarray:
            return lqg.act(np.asarray(obs)[..., :frame])

        def reset(self, mask: np.ndarray | None = None) -> None:
            lqg.reset(mask)

    np.testing.assert_array_equal(_rollout(sched), _rollout(Sensors()))
    # A filter made for another speed acts otherwise (the speed anchors matter).
    other = ScheduledLQG(ESTIMATE, regimes=(regime,), speed_anchors_kmh=(140.0,))
    assert not np.array_equal(_rollout(other), _rollout(sched))


def test_speed_weights_are_hat_functions_on_the_anchors() -> None:
    sched = ScheduledLQG(ESTIMATE)
    w = sched.speed_weights(np.array([40.0, 60.0, 80.0, 100.0, 130.0, 160.0]))
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    np.testing.assert_allclose(w[:, 0], [1.0, 1.0, 0.5, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(w[:, 2], [0.0, 0.0, 0.0, 0.0, 0.75, 1.0])
    assert len(sched.designs) == 3 and all(len(row) == len(REGIME_DESIGNS) for row in sched.designs)


def test_the_wind_estimate_picks_the_regime() -> None:
    # Two regimes whose designs differ only in their filters' wind: in calm air the calm one
    # acts alone, so the blend equals a schedule of the calm regime alone.
    calm, windy = RegimeDesign("calm", 1.0, 0.0, {}), RegimeDesign("windy", 15.0, 25.0, {})
    config = replace(ESTIMATE, wind_speed=0.0)

    def run(regimes):
        env = MaglevBridgeEnv(
            observation="estimate", on_bridge=False, speed_kmh=80.0, wind_speed=0.0
        )
        sched = ScheduledLQG(config, regimes=regimes, speed_anchors_kmh=(80.0,))
        obs, _ = env.reset(seed=1)
        out, winds = [], []
        for _ in range(80):
            a = sched.act(obs)
            out.append(a)
            winds.append(float(sched.last_wind_ms[0]))
            obs, *_ = env.step(a)
        return np.array(out), np.array(winds)

    both, winds = run((calm, windy))
    alone, _ = run((calm,))
    assert winds.max() < calm.anchor_ms  # the estimate stays below the calm anchor
    np.testing.assert_array_equal(both, alone)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"speed_anchors_kmh": (100.0, 60.0)}, "speed_anchors_kmh must be increasing"),
        ({"speed_anchors_kmh": ()}, "speed_anchors_kmh must be increasing"),
        ({"regimes": ()}, "regimes must name at least one"),
    ],
)
def test_bad_arguments_name_themselves(kwargs, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ScheduledLQG(ESTIMATE, **kwargs)


def test_it_needs_the_estimate_observation() -> None:
    with pytest.raises(ValueError, match="observation must be 'estimate'"):
        ScheduledLQG(replace(ESTIMATE, observation="sensors"))


def _batch_observations(config: TaskConfig, steps: int) -> list[np.ndarray]:
    """A batch of 8 members' observations under the passive suspension (zero actions)."""
    task = SuspensionTask(config, 8)
    rngs = [np.random.default_rng(11 + i) for i in range(8)]
    obs = [np.stack([task.reset_member(i, rngs[i], None) for i in range(8)])]
    active = np.ones(8, dtype=bool)
    for _ in range(steps):
        obs.append(task.step(np.zeros((8, task.n_actions)), rngs, active)[0])
    return obs


@pytest.mark.parametrize(
    "kwargs",
    [
        {"on_bridge": True, "deck_observer": True, "speed_kmh": (60.0, 140.0)},
        {"on_bridge": False, "speed_kmh": (70.0, 130.0)},
    ],
)
def test_the_fused_bank_acts_as_each_design_in_turn(kwargs) -> None:
    # The same observations (and member resets) into the stacked bank and into the twelve
    # LQGController objects one after the other: the same actions up to rounding. The
    # members' speeds and winds differ, so every speed anchor and regime takes part.
    config = TaskConfig(observation="estimate", wind_speed=(2.0, 20.0), **kwargs)
    fused, each = ScheduledLQG(config), ScheduledLQG(config, fused=False)
    assert fused.bank is not None and each.bank is None
    worst, moving = 0.0, 0.0
    for k, obs in enumerate(_batch_observations(config, 150)):
        if k == 90:  # a reset of some members mid-way, as the vector environments do
            mask = np.arange(8) % 3 == 0
            fused.reset(mask)
            each.reset(mask)
        a, b = fused.act(obs), each.act(obs)
        worst = max(worst, float(np.abs(a - b).max()))
        moving = max(moving, float(np.abs(b).max()))
    assert moving > 0.05  # the controllers act (the comparison is not of zeros)
    assert worst <= 1e-6
