"""The wind schedule (maglev_env.control.schedule): its crosswind estimate and the blend of
experts."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from maglev_env.control import make_base
from maglev_env.control.schedule import (
    DEFAULT_SCHEDULE_TAU_S,
    ScheduledController,
    ScheduleSpec,
    WindSchedule,
)
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.physics.aero import VehicleAerodynamics
from maglev_env.task import TaskConfig
from tests.controllers import Constant


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ({"anchors_ms": (2.0,)}, "at least two"),
        ({"anchors_ms": (5.0, 2.0)}, "increase strictly"),
        ({"anchors_ms": (2.0, 2.0)}, "increase strictly"),
        ({"anchors_ms": (-1.0, 2.0)}, r"anchors_ms must be wind speeds in \[0, 60\]"),
        ({"anchors_ms": (0.0, float("nan"))}, "anchors_ms"),
        ({"anchors_ms": (0.0, 5.0), "tau_s": 0.0}, r"tau_s must be in \(0, 60\]"),
        ({"anchors_ms": (0.0, 5.0), "tau_s": True}, "tau_s"),
    ],
)
def test_bad_schedules_name_the_parameter(value: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ScheduleSpec(**value)


def test_schedule_spec_parses_its_plain_form_and_rejects_unknown_keys() -> None:
    spec = ScheduleSpec((2.0, 5.0), 1.5)
    assert ScheduleSpec.parse(spec.as_dict()) == spec
    assert ScheduleSpec.parse({"anchors_ms": [0, 10]}).tau_s == DEFAULT_SCHEDULE_TAU_S
    with pytest.raises(ValueError, match="unknown key"):
        ScheduleSpec.parse({"anchors_ms": [0, 10], "tau": 1.0})
    with pytest.raises(ValueError, match="needs anchors_ms"):
        ScheduleSpec.parse({"tau_s": 1.0})


def test_the_schedule_needs_the_estimate_observation() -> None:
    with pytest.raises(ValueError, match="observation must be 'estimate'"):
        WindSchedule(TaskConfig(observation="sensors"), ScheduleSpec((2.0, 5.0)))


@pytest.mark.parametrize("speed_kmh", [60.0, 140.0])
@pytest.mark.parametrize("wind", [1.0, 10.0, 25.0])
def test_the_moment_map_inverts_eq_8_9(speed_kmh: float, wind: float) -> None:
    cfg = TaskConfig(observation="estimate")
    sched = WindSchedule(cfg, ScheduleSpec((2.0, 5.0)))
    sim = cfg.simulation
    aero = VehicleAerodynamics(sim.vehicle_aero, sim.wind.air_density_kg_m3)
    moment = float(aero.forces(np.array(wind), speed_kmh / 3.6)[2])
    # Interpolation on a 0.25 m/s grid of a smooth map: well within 0.05 m/s.
    assert sched.wind_for(abs(moment), speed_kmh / 3.6) == pytest.approx(wind, abs=0.05)
    assert sched.wind_for(-abs(moment), speed_kmh / 3.6) == 0.0  # below the calm moment


def test_weights_are_hat_functions_on_the_anchors() -> None:
    sched = WindSchedule(TaskConfig(observation="estimate"), ScheduleSpec((2.0, 5.0, 15.0)))
    w = sched.weights(np.array([0.0, 2.0, 3.5, 5.0, 10.0, 15.0, 30.0]))
    expected = [
        [1, 0, 0],
        [1, 0, 0],
        [0.5, 0.5, 0],
        [0, 1, 0],
        [0, 0.5, 0.5],
        [0, 0, 1],
        [0, 0, 1],
    ]
    np.testing.assert_allclose(w, expected, atol=1e-12)


def _crossing_winds(wind_speed: float, tau_s: float = 1.0) -> np.ndarray:
    """The schedule's wind estimate along a whole ground crossing at 100 km/h driven by LQG."""
    env = MaglevBridgeEnv(
        on_bridge=False, speed_kmh=100.0, wind_speed=wind_speed, observation="estimate"
    )
    sched = WindSchedule(env.task.config, ScheduleSpec((2.0, 5.0), tau_s))
    guard = make_base("lqg", env.task.config)
    obs, _ = env.reset(seed=1_000_000)
    guard.reset()
    out = []
    while True:
        out.append(sched.update(obs[None].astype(np.float64))[0])
        obs, _, terminated, truncated, _ = env.step(guard.act(obs))
        if terminated or truncated:
            return np.asarray(out)


def test_the_vehicle_estimates_the_mean_crosswind_from_its_sensors() -> None:
    # After the first 3 s the filtered estimate follows the slow part of the turbulent wind at
    # the vehicle: its crossing mean is the mean wind to 5 %, and it stays within 30 % of it
    # (the gusts' slow part moves the wind by some 10-20 %); in calm air it is zero.
    dt = TaskConfig().control_dt
    windy = _crossing_winds(20.0)[int(3.0 / dt) :]
    assert abs(windy.mean() - 20.0) < 1.0, windy.mean()
    assert np.all(np.abs(windy - 20.0) < 6.0), (windy.min(), windy.max())
    calm = _crossing_winds(0.0)
    assert np.all(calm < 0.5), calm.max()


def test_scheduled_controller_hands_over_with_the_wind_and_resets() -> None:
    env = MaglevBridgeEnv(on_bridge=False, speed_kmh=100.0, wind_speed=20.0, observation="estimate")
    calm, windy = Constant(0.5), Constant(-0.5)
    ctrl = ScheduledController(
        [calm, windy], WindSchedule(env.task.config, ScheduleSpec((2.0, 5.0)))
    )
    obs, _ = env.reset(seed=1_000_000)
    ctrl.reset()
    first = ctrl.act(obs)
    assert first.shape == (6,)
    np.testing.assert_allclose(first, 0.5)  # no wind estimated yet: the calm expert
    for _ in range(300):  # 6 s in 20 m/s
        obs, *_ = env.step(ctrl.act(obs))
    np.testing.assert_allclose(ctrl.act(obs), -0.5)
    # A batch of one member mixes as the single observation does.
    assert ctrl.act(obs[None]).shape == (1, 6)
    ctrl.reset()
    assert calm.resets == windy.resets == 2
    np.testing.assert_allclose(ctrl.act(obs), ctrl.act(obs))  # the filter restarts
    with pytest.raises(ValueError, match="one per schedule anchor"):
        ScheduledController([calm], WindSchedule(env.task.config, ScheduleSpec((2.0, 5.0))))


def test_reset_of_one_member_restarts_only_its_estimate() -> None:
    cfg = TaskConfig(observation="estimate")
    sched = WindSchedule(cfg, ScheduleSpec((2.0, 5.0), 1.0))
    start, _, scale = sched.layout.slices["est_wind"]
    s0, _, s_scale = sched.layout.slices["speed"]
    obs = np.zeros((2, sched.layout.size))
    obs[:, s0] = 100.0 / s_scale
    obs[:, start + 2] = 3.0e4 / scale
    sched.update(obs)
    obs[:, start + 2] = 0.0
    sched.update(obs)
    sched.reset(np.array([True, False]))
    obs[:, start + 2] = 1.0e4 / scale
    sched.update(obs)
    assert sched.moment is not None
    assert sched.moment[0] == pytest.approx(1.0e4)  # restarted from the new estimate
    alpha = sched.alpha
    expected = 3.0e4 * (1 - alpha) ** 1 * 1.0  # after the step to 0
    expected = expected + alpha * (1.0e4 - expected)
    assert sched.moment[1] == pytest.approx(expected)


def test_the_batched_inversion_is_numpy_interp_per_member() -> None:
    sched = WindSchedule(TaskConfig(observation="estimate"), ScheduleSpec((2.0, 5.0)))
    rng = np.random.default_rng(0)
    speeds = rng.uniform(5.0, 60.0, 50)
    moments = rng.uniform(-1e3, 2e5, 50)
    got = sched.winds_for(moments, speeds)
    for m, v, w in zip(moments, speeds, got, strict=True):
        table = np.abs(sched.aero.forces(np.linspace(0.0, 60.0, 241), v)[:, 2])
        assert w == pytest.approx(float(np.interp(m, table, np.linspace(0.0, 60.0, 241))))


def test_the_kept_moment_table_follows_new_speeds() -> None:
    # The table is made once per set of speeds: after a member's speed changes (a new
    # crossing), the inversion is that of a schedule that never saw the old speeds.
    spec = ScheduleSpec((2.0, 5.0))
    kept = WindSchedule(TaskConfig(observation="estimate"), spec)
    moments = np.array([5e3, 4e4, 1.2e5])
    first, second = np.array([20.0, 30.0, 35.0]), np.array([20.0, 17.0, 35.0])
    kept.winds_for(moments, first)
    again = kept.winds_for(moments, second)
    fresh = WindSchedule(TaskConfig(observation="estimate"), spec).winds_for(moments, second)
    np.testing.assert_array_equal(again, fresh)
    assert again[1] != kept.winds_for(moments, first)[1]
