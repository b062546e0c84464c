"""Arguments, actions and limits: numbers are numbers, one speed range, bounded sizes.

- environment and simulate arguments: numbers (numpy scalars included) and (low, high) pairs,
  never strings or booleans;
- actions: real and finite; finite actions of any size are clipped to [-1, 1];
- the speed range [1, 200] km/h, checked in one place for every path;
- crossings, wind fields and roughness profiles too large to allocate are refused up front with
  the parameter and the bound that raises them;
- a rejected reset leaves the vector environment as it was.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from maglev_env.cli import main as cli_main
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.envs.maglev_bridge import MaglevBridgeVectorEnv
from maglev_env.physics.engine import validate_member
from maglev_env.physics.params import MAX_SPEED_KMH, MIN_SPEED_KMH
from maglev_env.physics.roughness import RoughnessParams, generate_profile
from maglev_env.physics.simulate import Crossing, Scenario, SimulationConfig, simulate
from maglev_env.physics.wind import WindParams, node_positions, simulate_wind_field
from maglev_env.task import TaskConfig
from tests.routes import SHORT

SPEED_RANGE = r"\[1, 200\] km/h"


# --- numbers ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "value",
    [
        "55",
        "12",
        b"12",
        True,
        np.bool_(True),
        (60.0,),
        (60.0, 70.0, 80.0),
        ((60, 70), (80, 90)),
        ("60", "140"),
        (True, 140.0),
        None,
        {"low": 60},
        np.array(80.0),
    ],
    ids=repr,
)
def test_speed_is_a_number_or_a_pair_of_numbers(value: Any) -> None:
    # "55" used to become 5 km/h and "12" the range (1, 2): strings were iterated.
    with pytest.raises(ValueError, match=r"speed_kmh must be a number or a \(low, high\) pair"):
        TaskConfig(speed_kmh=value)


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        (80, (80.0, 80.0)),
        (np.float32(80.5), (80.5, 80.5)),
        (np.int64(90), (90.0, 90.0)),
        ((np.float32(60.0), np.int64(140)), (60.0, 140.0)),
        ([60, 140], (60.0, 140.0)),
        (np.array([60.0, 140.0]), (60.0, 140.0)),
    ],
    ids=repr,
)
def test_numpy_scalars_and_pairs_are_accepted(value: Any, expected: tuple[float, float]) -> None:
    config = TaskConfig(speed_kmh=value, wind_speed=(np.int64(0), np.float32(5.0)))
    assert config.speed_kmh == expected and config.wind_speed == (0.0, 5.0)
    assert all(type(v) is float for v in config.speed_kmh)


def test_numeric_fields_take_numpy_scalars_and_refuse_strings_and_booleans() -> None:
    config = TaskConfig(
        force_limit_fraction=np.float32(0.25),
        sensor_noise_std=np.float64(0.1),
        history=np.int64(3),
        physics_dt=np.float64(0.0025),
        control_dt=np.float64(0.01),
        w_gap=np.int64(0),
        estimator_speed_kmh=np.float32(80.0),
    )
    assert config.force_limit_fraction == pytest.approx(0.25) and config.history == 3
    assert type(config.history) is int and type(config.force_limit_fraction) is float
    assert type(config.physics_dt) is float
    for name, value in [
        ("force_limit_fraction", "0.3"),
        ("w_comfort", True),
        ("history", True),
        ("history", 2.0),
        ("physics_dt", "0.002"),
        ("estimator_speed_kmh", "100"),
        ("estimator_speed_kmh", 0.5),
    ]:
        with pytest.raises(ValueError, match=name):
            TaskConfig(**{name: value})
    with pytest.raises(ValueError, match="simulation must be a SimulationConfig"):
        TaskConfig(simulation="short")  # type: ignore[arg-type]


def test_environment_arguments_refuse_strings() -> None:
    with pytest.raises(ValueError, match="speed_kmh"):
        MaglevBridgeEnv(speed_kmh="55", simulation=SHORT)
    with pytest.raises(ValueError, match="wind_speed"):
        MaglevBridgeVectorEnv(num_envs=2, wind_speed="12", simulation=SHORT)


def test_scenario_takes_numbers_only() -> None:
    sc = Scenario(speed_kmh=np.float32(80.0), wind_speed=np.int64(5), seed=np.int64(3))
    assert (sc.speed_kmh, sc.wind_speed, sc.seed) == (80.0, 5.0, 3)
    assert type(sc.seed) is int and type(sc.speed_kmh) is float
    for kwargs in ({"speed_kmh": "55"}, {"wind_speed": "5"}, {"seed": True}, {"seed": 1.0}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            Scenario(**kwargs)  # type: ignore[arg-type]


def test_simulation_config_numbers() -> None:
    assert SimulationConfig(dt_s=np.float32(0.001), max_steps=np.int64(10)).max_steps == 10
    for kwargs in ({"dt_s": "0.001"}, {"max_steps": 0}, {"max_steps": 1.5}, {"max_steps": True}):
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            SimulationConfig(**kwargs)  # type: ignore[arg-type]


# --- actions ---------------------------------------------------------------------------------


def _env(**kwargs: Any) -> MaglevBridgeEnv:
    env = MaglevBridgeEnv(simulation=SHORT, speed_kmh=200.0, **kwargs)
    env.reset(seed=3)
    return env


@pytest.mark.parametrize(
    "action",
    [
        np.full(6, 0.1 + 0.2j),
        np.full(6, 0.5 + 0j),
        ["0.5"] * 6,
        np.ones(6, dtype=bool),
        np.array([0.1] * 6, dtype=object),
    ],
    ids=["complex", "complex, zero imaginary part", "strings", "booleans", "objects"],
)
def test_non_real_actions_are_refused(action: Any) -> None:
    # A complex action used to be cast to its real part without a word.
    with pytest.raises(ValueError, match="action must hold real numbers"):
        _env().step(action)
    vec = MaglevBridgeVectorEnv(num_envs=2, simulation=SHORT, speed_kmh=200.0)
    vec.reset(seed=3)
    with pytest.raises(ValueError, match="action must hold real numbers"):
        vec.step(np.stack([np.asarray(action)] * 2))


@pytest.mark.parametrize("big", [2.0, 1e10, 1e155, 1e200, np.finfo(float).max])
def test_finite_actions_of_any_size_are_clipped(big: float) -> None:
    # 1e200 used to be called "not finite": its square overflows.
    action = np.array([big, -big, big, -big, big, -big])
    clipped = np.clip(action, -1.0, 1.0)
    got, want = _env().step(action), _env().step(clipped)
    np.testing.assert_array_equal(got[0], want[0])
    assert got[1] == want[1] and np.isfinite(got[1])
    vec = MaglevBridgeVectorEnv(num_envs=2, simulation=SHORT, speed_kmh=200.0)
    vec.reset(seed=[3, 3])  # two identical members
    obs = vec.step(np.stack([action, clipped]))[0]
    np.testing.assert_array_equal(obs[0], obs[1])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_actions_are_refused(bad: float) -> None:
    action = np.zeros(6)
    action[2] = bad
    with pytest.raises(ValueError, match="action must be finite"):
        _env().step(action)
    with pytest.raises(ValueError, match="action must be finite"):
        _env().step(np.array([np.inf, -np.inf, 0, 0, 0, 0]))


# --- one speed range -------------------------------------------------------------------------


@pytest.mark.parametrize("speed", [0.5, 0.999, 1e-300, 0.0, -5.0, 200.5, np.nan])
def test_one_speed_range_everywhere(speed: float, tmp_path: Path) -> None:
    assert (MIN_SPEED_KMH, MAX_SPEED_KMH) == (1.0, 200.0)
    with pytest.raises(ValueError, match=SPEED_RANGE):
        TaskConfig(speed_kmh=speed)
    with pytest.raises(ValueError, match=SPEED_RANGE):
        Scenario(speed_kmh=speed)
    with pytest.raises(ValueError, match=SPEED_RANGE):
        validate_member(speed, 0.0, 0.0, 30.0)
    env = MaglevBridgeEnv(simulation=SHORT)
    # reset(options={"speed_kmh": 0.5}) used to be accepted.
    with pytest.raises(ValueError, match=r"reset option speed_kmh .*" + SPEED_RANGE):
        env.reset(seed=0, options={"speed_kmh": speed})


@pytest.mark.parametrize("speed", ["0.5", "0.001", "1e-300"])
def test_simulate_command_refuses_speeds_below_the_range(
    speed: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli_main(["simulate", "--case", "ground", "--speed-kmh", speed]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "--speed-kmh must be a number in [1, 200] km/h" in err


def test_the_ends_of_the_speed_range_are_accepted() -> None:
    assert TaskConfig(speed_kmh=(1.0, 200.0)).speed_kmh == (1.0, 200.0)
    env = MaglevBridgeEnv(simulation=SHORT)
    _, info = env.reset(seed=0, options={"speed_kmh": np.float32(1.0)})
    assert info["speed_kmh"] == 1.0


@pytest.mark.parametrize(
    ("options", "problem"),
    [
        ({"speed_kmh": "55"}, r"reset option speed_kmh must be a number"),
        ({"wind_speed": "5"}, r"reset option wind_speed must be a number in \[0, 30\] m/s"),
        ({"wind_speed": 31.0}, r"reset option wind_speed must be a number in \[0, 30\] m/s"),
        ({"load": True}, r"reset option load must be a number in \[0, 1\]"),
        ({"load": np.nan}, r"reset option load"),
        ({"gust": 1.0}, r"unknown reset option\(s\) \['gust'\]"),
        ([("speed_kmh", 80.0)], r"options must be a dict or None"),
    ],
)
def test_bad_reset_options_leave_the_generator_alone(options: Any, problem: str) -> None:
    env = MaglevBridgeEnv(simulation=SHORT, speed_kmh=(60.0, 200.0))
    env.reset(seed=4)
    before = env.np_random.bit_generator.state
    with pytest.raises(ValueError, match=problem):
        env.reset(options=options)
    assert env.np_random.bit_generator.state == before


# --- limits ----------------------------------------------------------------------------------


def test_simulate_refuses_a_crossing_of_too_many_steps(capsys: pytest.CaptureFixture[str]) -> None:
    # dt = 1e-6 s over the default route: 31 million steps, some 40 GB of records.
    assert cli_main(["simulate", "--case", "ground", "--dt", "1e-6"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert re.search(r"takes 30,960,00\d physics steps, more than max_steps = 2,000,000", err)
    assert "SimulationConfig.max_steps" in err and "--max-steps" in err
    with pytest.raises(ValueError, match=r"max_steps = 1,000 \(SimulationConfig\.max_steps"):
        Crossing(Scenario(case="ground", speed_kmh=100.0), replace(SHORT, max_steps=1000))


def test_max_steps_raises_the_bound(capsys: pytest.CaptureFixture[str]) -> None:
    # SHORT at 200 km/h: 60 m in 1.08 s, 540 steps of 2 ms.
    with pytest.raises(ValueError, match="540 physics steps, more than max_steps = 539"):
        simulate(Scenario(case="ground", speed_kmh=200.0), replace(SHORT, max_steps=539))
    result = simulate(Scenario(case="ground", speed_kmh=200.0), replace(SHORT, max_steps=540))
    assert result.t.size == 541
    args = ["simulate", "--case", "ground", "--speed-kmh", "200", "--json"]
    # The command's route: 100 + 660 + 100 m, 7740 steps at 200 km/h.
    assert cli_main([*args, "--max-steps", "7739"]) == 2
    assert "7,740 physics steps, more than max_steps = 7,739" in capsys.readouterr().err
    assert cli_main([*args, "--max-steps", "7740"]) == 0
    assert json.loads(capsys.readouterr().out)["duration_s"] == pytest.approx(15.48)
    assert cli_main([*args, "--max-steps", "0"]) == 2
    assert "--max-steps must be an integer >= 1, got 0" in capsys.readouterr().err


def test_a_ten_thousand_kilometre_deck_is_refused_before_anything_is_allocated(
    tmp_path: Path,
) -> None:
    # A 1e7 m deck: a wind node every 25 m; the nodal projection alone used to ask for 1.2 TB.
    length, mass = 1e7, 5000.0
    x = np.linspace(0.0, length, 21)
    mode = {
        "name": "V1",
        "frequency_hz": 0.2,
        "damping_ratio": 0.01,
        "vertical": (np.sqrt(2.0 / (mass * length)) * np.sin(np.pi * x / length)).tolist(),
    }
    path = tmp_path / "long.json"
    path.write_text(json.dumps({"x_m": x.tolist(), "modes": [mode]}))
    from maglev_env.physics.bridge import ModalBridge

    bridge = ModalBridge.from_file(path)
    with pytest.raises(ValueError, match=r"physics steps, more than max_steps"):
        simulate(Scenario(case="bridge", speed_kmh=100.0), SHORT, bridge)
    env = MaglevBridgeEnv(simulation=SHORT, bridge=bridge)
    with pytest.raises(ValueError, match=r"SimulationConfig\.max_steps"):
        env.reset(seed=0)
    # With the step bound raised, the wind field bound refuses it next.
    config = replace(SHORT, max_steps=10**12)
    with pytest.raises(ValueError, match=r"WindParams\.max_field_points"):
        MaglevBridgeEnv(simulation=config, bridge=bridge).reset(seed=0)


def test_wind_field_size_is_bounded() -> None:
    nodes = node_positions(0.0, 250.0, 25.0)  # 11 nodes
    rng = np.random.default_rng(0)
    small = WindParams(max_field_points=11 * 41)  # 1 s at 40 samples per second: 41 samples
    assert simulate_wind_field(small, 10.0, nodes, 1.0, rng).u.shape == (41, 11)
    state = rng.bit_generator.state
    with pytest.raises(ValueError, match=r"81 x 11 = 891 points, more than max_field_points = 451"):
        simulate_wind_field(small, 10.0, nodes, 2.0, rng)
    assert rng.bit_generator.state == state  # refused before any draw
    with pytest.raises(ValueError, match="max_field_points must be an integer >= 2"):
        WindParams(max_field_points=1.0e6)  # type: ignore[arg-type]


def test_roughness_profile_size_is_bounded() -> None:
    params = RoughnessParams(max_field_points=16_001)  # 4 x 100 m / 0.025 m + 1
    rng = np.random.default_rng(0)
    assert generate_profile(params, 0.0, 400.0, rng).nx == 16_001
    with pytest.raises(ValueError, match=r"RoughnessParams\.max_field_points"):
        generate_profile(params, 0.0, 400.025, rng)
    # A finer step over the same route: refused as well, naming the step.
    with pytest.raises(ValueError, match=r"at dx_m = 0\.001 m needs 400,001 samples"):
        generate_profile(replace(params, dx_m=0.001), 0.0, 400.0, rng)
    with pytest.raises(ValueError, match="max_field_points must be an integer >= 2"):
        RoughnessParams(max_field_points=True)  # type: ignore[arg-type]


def test_reset_checks_the_slowest_speed_of_the_range() -> None:
    # 60 m at 100 km/h: 1080 steps; at 200 km/h 540. Any seed, any draw: refused at the first
    # reset, so that no later reset can fail on it.
    config = replace(SHORT, max_steps=1000)
    env = MaglevBridgeEnv(simulation=config, speed_kmh=(100.0, 200.0))
    for seed in range(3):
        with pytest.raises(ValueError, match="1,080 physics steps, more than max_steps = 1,000"):
            env.reset(seed=seed)
    env.reset(seed=0, options={"speed_kmh": 200.0})  # the option replaces the range


# --- a rejected reset leaves the vector environment as it was -------------------------------


def _vector_state(vec: MaglevBridgeVectorEnv) -> list[Any]:
    e = vec.task.engine
    return [
        e.state.u.copy(),
        e.t.copy(),
        e.speed_kmh.copy(),
        vec._obs.copy(),
        [r.bit_generator.state for r in vec.rngs],
        vec._options,
    ]


@pytest.mark.parametrize(
    ("kwargs", "problem"),
    [
        ({"options": {"speed_kmh": 0.5}}, SPEED_RANGE),
        ({"options": {"wind_speed": "high"}}, "wind_speed"),
        ({"options": {"speed": 100.0}}, "unknown reset option"),
        ({"seed": [0, -1]}, "seeds must be None or integers >= 0"),
        ({"seed": True}, "seed must be None, an int or a list"),
        ({"seed": [0, 1, 2]}, "a list of 2 seeds"),
    ],
)
def test_rejected_vector_reset_keeps_the_environment(kwargs: dict, problem: str) -> None:
    vec = MaglevBridgeVectorEnv(num_envs=2, simulation=SHORT, speed_kmh=200.0)
    vec.reset(seed=7, options={"wind_speed": 5.0})
    for _ in range(3):
        vec.step(np.zeros((2, 6)))
    before = _vector_state(vec)
    with pytest.raises(ValueError, match=problem):
        vec.reset(**kwargs)
    after = _vector_state(vec)
    for a, b in zip(before, after, strict=True):
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b
    # 60 m at 200 km/h is 108 control steps: the members end and autoreset with the kept
    # options (an autoreset used to raise on the rejected ones).
    ends = 0
    for _ in range(115):
        _, reward, terminated, truncated, info = vec.step(np.zeros((2, 6)))
        ends += int(np.sum(terminated | truncated))
        assert np.all(np.isfinite(reward))
    assert ends >= 2
    np.testing.assert_array_equal(info["wind_speed"], 5.0)


def test_vector_reset_takes_numpy_seeds_and_copies_the_options() -> None:
    vec = MaglevBridgeVectorEnv(num_envs=2, simulation=SHORT, speed_kmh=(100.0, 200.0))
    options: dict[str, Any] = {"speed_kmh": 150.0}
    obs, _ = vec.reset(seed=np.int64(5), options=options)
    single = MaglevBridgeEnv(simulation=SHORT, speed_kmh=(100.0, 200.0))
    np.testing.assert_array_equal(obs[1], single.reset(seed=6, options=options)[0])
    options["speed_kmh"] = 0.5  # changed after the reset: autoresets keep 150 km/h
    for _ in range(100):
        *_, info = vec.step(np.zeros((2, 6)))
    np.testing.assert_array_equal(info["speed_kmh"], 150.0)


# --- a wind of almost nothing is calm ----------------------------------------------------------


@pytest.mark.parametrize("wind", [1e-7, 1e-18, 1e-300, 5e-324])
def test_a_vanishing_wind_is_calm(wind: float) -> None:
    # The spectra and the flat-plate derivatives divide by the mean speed: such winds used to
    # end in overflow warnings and NaN damping.
    env = MaglevBridgeEnv(simulation=SHORT, speed_kmh=200.0, wind_speed=wind)
    obs, info = env.reset(seed=0)
    assert info["wind_speed"] == 0.0 and np.all(np.isfinite(obs))
    assert np.isfinite(env.step(np.zeros(6))[1])
    assert (
        MaglevBridgeEnv(simulation=SHORT).reset(seed=0, options={"wind_speed": wind})[1][
            "wind_speed"
        ]
        == 0.0
    )
    assert Scenario(wind_speed=wind).wind_speed == 0.0
    field = simulate_wind_field(
        WindParams(), wind, node_positions(0.0, 100.0, 25.0), 2.0, np.random.default_rng(0)
    )
    assert not field.u.any() and not field.w.any()
    assert Scenario(wind_speed=1e-6).wind_speed == 1e-6  # from CALM_WIND_M_S on, as given
