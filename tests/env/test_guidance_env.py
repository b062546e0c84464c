"""The environments with the guidance magnet pairs (``suspension="ems"``,
``simulation=SimulationConfig(ems=EMSSuspensionParams(guidance_magnets=True))``): the checkers,
the guidance actions as differential-current modulations, the guidance coil-current channels
and the lateral band at a guidance magnet's contact."""

from __future__ import annotations

import warnings
from dataclasses import replace

import gymnasium
import numpy as np
import pytest

import maglev_env  # noqa: F401  (registers the environments)
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.physics.guidance import UTM01_GUIDANCE, linearise_guidance
from maglev_env.physics.levitation import EMSSuspensionParams
from maglev_env.physics.simulate import SimulationConfig

GUIDED = SimulationConfig(ems=EMSSuspensionParams(guidance_magnets=True))
KWARGS = {"suspension": "ems", "control": "heave+guidance", "simulation": GUIDED}


def test_gymnasium_checker_with_the_guidance_pairs() -> None:
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make("MaglevBridge-v1", **KWARGS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


def test_sb3_checker_with_the_guidance_pairs() -> None:
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(MaglevBridgeEnv(**KWARGS), warn=True)


@pytest.mark.parametrize("control", ["heave", "heave+guidance"])
def test_guidance_currents_are_observed(control: str) -> None:
    env = MaglevBridgeEnv(suspension="ems", control=control, simulation=GUIDED, wind_speed=15.0)
    obs, _ = env.reset(seed=2)
    start, stop, scale = env.observation_layout["guidance_current"]
    assert stop - start == 12 and stop == obs.size  # after the vertical coil currents
    assert env.observation_layout["coil_current"][1] == start
    magnets = env.task.engine.magnets
    assert magnets is not None
    np.testing.assert_allclose(obs[start:stop] * scale, magnets.guidance_current[0], rtol=1e-6)
    limit = UTM01_GUIDANCE.magnet.current_limit_a
    assert env.observation_space.high[start] == pytest.approx(limit / scale)
    # Holding the side force at reset: the left and right coils of a pair differ.
    assert np.abs(obs[start : start + 6] - obs[start + 6 : stop]).max() * scale > 1.0
    for _ in range(20):
        obs, *_ = env.step(np.full(env.action_space.shape, 0.3))
    np.testing.assert_allclose(obs[start:stop] * scale, magnets.guidance_current[0], rtol=1e-6)


def test_guidance_action_modulates_the_differential_current() -> None:
    # An action of +1 on a guidance pair asks for delta = force_limit_n / K_i, whose force at
    # the centre is exactly K_i delta = force_limit_n (the pair is linear in delta there); it
    # pulls the bogie to +y (the lateral deviation y_rail - y_bogie falls), -1 the other way.
    # No force is added to the lateral elements.
    env = MaglevBridgeEnv(**KWARGS, on_bridge=False, wind_speed=0.0)
    task = env.task
    k_i = linearise_guidance(UTM01_GUIDANCE).current_gain_n_a
    deviation = {}
    for sign in (1.0, -1.0, 0.0):
        env.reset(seed=0)
        action = np.zeros(12)
        action[6] = sign
        assert not task.control_forces(action[None]).any()
        modulation = task.current_modulation(action[None])
        assert modulation is not None and modulation.shape == (1, 12)
        assert k_i * modulation[0, 6] == pytest.approx(sign * task.force_limit_n, rel=1e-12)
        assert not modulation[0, 7:].any() and not modulation[0, :6].any()
        for _ in range(5):
            env.step(action)
        gap, _ = task.engine.gap_signals(task.engine.inputs(np.array([0]), task.engine.t))
        deviation[sign] = gap[0, 6]
    assert deviation[1.0] < deviation[0.0] < deviation[-1.0]


def test_lateral_band_ends_at_a_guidance_magnets_contact() -> None:
    # abs(d) = g0 = 10 mm, inside the 20 mm lateral sensor range that bands the paper's element.
    guided = MaglevBridgeEnv(**KWARGS).task
    linear = MaglevBridgeEnv(suspension="ems", control="heave+guidance").task
    g0 = UTM01_GUIDANCE.magnet.nominal_gap_m
    np.testing.assert_allclose(guided._inv_limits[6:], 1.0 / g0)
    np.testing.assert_allclose(linear._inv_limits[6:], 1.0 / linear.config.lateral_gap_limit_m)
    assert linear.config.lateral_gap_limit_m > g0
    assert guided.config.lateral_band_m == g0
    assert linear.config.lateral_band_m == linear.config.lateral_gap_limit_m
    # The shield bands the lateral deviations as the task does.
    from maglev_env.control.shield import Shield

    shield = Shield(replace(guided.config, observation="estimate"))
    np.testing.assert_allclose(shield.inv_limits[6:], 1.0 / g0)
