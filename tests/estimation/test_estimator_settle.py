"""How the on-board Kalman filters start a crossing (TaskConfig.estimator_settle_s)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from maglev_env.control.lqr import LQGController
from maglev_env.control.schedule import ScheduleSpec, WindSchedule
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.estimation import design_kalman
from maglev_env.task import TaskConfig


@pytest.mark.parametrize("steps", [1, 2, 7, 1000])
def test_the_settle_maps_are_the_filter_run_on_a_repeated_frame(steps: int) -> None:
    kf = design_kalman(TaskConfig(observation="sensors"))
    rng = np.random.default_rng(steps)
    y = rng.normal(size=(2, kf.c.shape[0]))
    prev = rng.uniform(-1.0, 1.0, size=(2, kf.b.shape[1]))
    g_y, g_p = kf.settle_maps(steps)
    x = np.zeros((2, kf.a.shape[0]))
    for _ in range(steps):  # x+ = x- + L (y - C x- - D a), x- = A x + B a
        prior = x @ kf.a.T + prev @ kf.b.T
        x = prior + (y - prior @ kf.c.T - prev @ kf.d.T) @ kf.gain.T
    settled = y @ g_y.T + prev @ g_p.T
    scale = np.abs(x).max(axis=1, keepdims=True)
    np.testing.assert_allclose(settled, x, rtol=1e-8, atol=1e-10 * scale.max())
    if steps == 1:  # one update from zero: the zero prior's first update
        np.testing.assert_allclose(g_y, kf.gain, rtol=1e-12)


def test_settle_maps_need_a_whole_number_of_updates() -> None:
    kf = design_kalman(TaskConfig(observation="sensors"))
    with pytest.raises(ValueError, match="steps must be an integer >= 1"):
        kf.settle_maps(0)


def _winds(settle_s: float, case: str, kmh: float, wind: float, steps: int) -> np.ndarray:
    """The schedule's wind estimate (m/s) over the first control steps, passive vehicle."""
    env = MaglevBridgeEnv(
        on_bridge=case == "bridge", observation="estimate", estimator_settle_s=settle_s
    )
    sched = WindSchedule(env.task.config, ScheduleSpec((0.0, 5.0), 1.0))
    obs, _ = env.reset(seed=1_000_000, options={"speed_kmh": kmh, "wind_speed": wind})
    out = []
    for _ in range(steps):
        out.append(sched.update(obs[None].astype(float))[0])
        obs, *_ = env.step(np.zeros(env.action_space.shape, np.float32))
    return np.array(out)


@pytest.mark.parametrize(
    ("case", "kmh", "wind"),
    [("ground", 140.0, 25.0), ("ground", 60.0, 15.0), ("bridge", 100.0, 8.0)],
)
def test_a_settled_start_knows_the_wind_from_the_first_frame(
    case: str, kmh: float, wind: float
) -> None:
    settled = _winds(10.0, case, kmh, wind, 100)
    zero = _winds(0.0, case, kmh, wind, 100)
    # The first second within 10 % of the mean wind; from zero the estimate starts below a
    # tenth of it and is still below half of it after half a second.
    assert np.all(np.abs(settled - wind) < 0.1 * wind), settled[[0, 50, 99]]
    assert zero[0] < 0.1 * wind and zero[50] < 0.5 * wind


def test_a_settled_start_in_calm_air_estimates_no_wind() -> None:
    assert np.all(_winds(10.0, "ground", 100.0, 0.0, 200) < 0.5)


def test_the_default_is_the_zero_start_and_a_bad_time_names_itself() -> None:
    assert TaskConfig().estimator_settle_s == 0.0 and TaskConfig().estimator_settle_steps == 1
    assert TaskConfig(estimator_settle_s=10.0).estimator_settle_steps == 1000
    for bad in (-1.0, 601.0, float("nan"), "10"):
        with pytest.raises(ValueError, match=r"estimator_settle_s must be a number in \[0, 600\]"):
            TaskConfig(estimator_settle_s=bad)


def test_lqg_keeps_its_own_filters_zero_start() -> None:
    # Its filter's first update is the zero prior's, x = L y, whatever the observation's start.
    config = TaskConfig(observation="sensors", speed_kmh=100.0, wind_speed=20.0)
    settled = LQGController(replace(config, estimator_settle_s=10.0))
    env = MaglevBridgeEnv(on_bridge=False, speed_kmh=100.0, wind_speed=20.0)
    obs, _ = env.reset(seed=1_000_000)
    settled.act(obs)
    frame = obs[None].astype(np.float64)  # as the controller reads it
    y = np.hstack([settled.layout.get(frame, k) for k in settled._meas])
    np.testing.assert_allclose(settled.states.ensure(1)["x"], y @ settled.kf.gain.T, rtol=1e-12)
