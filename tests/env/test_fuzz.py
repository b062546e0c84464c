"""Random bridge files, environment arguments, reset options and actions.

Whatever comes in, the outcome is one of two: a ValueError with a message (BridgeFileError is
one), or a valid run: observations finite and inside the observation space, finite rewards.
Any other exception, a NaN or an observation outside the space is a failure. Routes are short
(10 m of ground either side of a 40 m bridge, or of the file's bridge) to keep the default run
under a minute.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import event as _hypothesis_event
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from maglev_env.envs import MaglevBridgeEnv, MaglevGroundEnv
from maglev_env.envs.maglev_bridge import MaglevBridgeVectorEnv
from maglev_env.physics.bridge import (
    DECK_MASS_RANGE_KG_M,
    MODAL_MASS_TOLERANCE,
    BridgeFileError,
    ModalBridge,
)
from maglev_env.physics.simulate import Scenario, simulate
from tests.routes import SHORT

FUZZ = settings(
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,  # the same examples every run: a failure here is reproducible
)

# Values a careless caller passes where a number belongs.
WEIRD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.booleans(),
    st.text(alphabet="0123456789.e-", max_size=4),
    st.none(),
    st.sampled_from([np.float32(0.3), np.int64(5), np.float64(1e200), np.bool_(True), 1 + 2j]),
    st.lists(st.floats(-300, 300), max_size=3),
    st.tuples(st.floats(-10, 300), st.floats(-10, 300)),
)

# What a file can hold in place of a number.
FILE_WEIRD = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.booleans(),
    st.text(alphabet="0123456789.e-", max_size=4),
    st.none(),
    st.lists(st.floats(-300, 300), max_size=2),
)


def event(name: str) -> None:
    """Count an outcome in the statistics (``--hypothesis-show-statistics``)."""
    if currently_in_test_context():
        _hypothesis_event(name)


def _maybe(
    valid: st.SearchStrategy[Any], weird: st.SearchStrategy[Any] = WEIRD
) -> st.SearchStrategy[Any]:
    """Mostly plausible values, sometimes anything."""
    return st.one_of(valid, valid, valid, weird)


def _check_run(obs: np.ndarray, space: Any, rewards: Any = 0.0) -> None:
    assert obs.dtype == np.float32 and obs.shape == space.shape
    assert np.all(np.isfinite(obs)), "non-finite observation"
    assert space.contains(obs), "observation outside the observation space"
    assert np.all(np.isfinite(rewards)), "non-finite reward"


def _step_until_done(env: MaglevBridgeEnv, actions: list[Any]) -> None:
    for action in actions:
        try:
            obs, reward, terminated, truncated, info = env.step(action)
        except ValueError as exc:
            assert str(exc)  # a clear refusal of a bad action; the env stays usable
            event("action refused")
            continue
        event("valid step")
        _check_run(obs, env.observation_space, reward)
        assert all(math.isfinite(v) for v in info.values() if isinstance(v, float))
        if terminated or truncated:
            return


# --- bridge files ------------------------------------------------------------------------------


CORRUPTIONS = (
    "x not increasing",
    "x not a number",
    "micrometre deck",
    "frequency not a number",
    "frequency 1e-9 Hz",
    "frequency above the time step",
    "damping 1",
    "shape value not a number",
    "shape one sample short",
    "unit-amplitude shapes",
    "zero shape",
    "duplicate mode",
    "flag not a boolean",
    "mass not a number",
    "mass far off",
    "no modes",
    "one sample",
)


@st.composite
def bridge_data(draw: st.DrawFn) -> dict[str, Any]:
    """A valid bridge file (mass-normalised shapes, or raw ones with the deck mass), broken in
    at most one way (half the examples)."""
    bad = draw(st.one_of(st.none(), st.sampled_from(CORRUPTIONS)))
    length = draw(st.sampled_from([25.0, 60.0, 120.0, 400.0]))
    length = 1e-6 if bad == "micrometre deck" else length
    n = 1 if bad == "one sample" else draw(st.sampled_from([3, 5, 11, 21]))
    # Mode k has k + 1 half-waves: at most (n - 1) / 2 of them are seen by n samples.
    x0 = draw(st.sampled_from([0.0, 100.0]))
    x = np.linspace(0.0, length, n) + x0
    mass = draw(st.sampled_from([300.0, 2303.0, 5000.0, 40000.0]))
    inertia = mass * 13.0**2 / 12.0
    normalised = draw(st.booleans())
    # Raw shapes (normalised by the loader) in arbitrary units; otherwise mass-normalised.
    scale = draw(st.floats(0.01, 100.0)) if not normalised else 1.0
    if bad == "unit-amplitude shapes":
        normalised, scale = True, 1.0 / math.sqrt(2.0 / (mass * length))
    modes = []
    n_modes = 0 if bad == "no modes" else draw(st.integers(1, max(1, min(4, (n - 1) // 2))))
    for k in range(n_modes):
        components = draw(
            st.lists(
                st.sampled_from(["vertical", "lateral", "torsional"]),
                min_size=1,
                max_size=3,
                unique=True,
            )
        )
        mode: dict[str, Any] = {
            "name": f"M{k}",
            "frequency_hz": draw(st.sampled_from([0.2, 0.5, 1.0, 4.78, 12.0])),
            "damping_ratio": draw(st.sampled_from([0.0, 0.01, 0.05])),
        }
        share = 1.0 / math.sqrt(len(components))  # unit modal mass over the components
        for c in components:
            per_m = inertia if c == "torsional" else mass
            amplitude = scale * share * math.sqrt(2.0 / (per_m * length))
            mode[c] = (amplitude * np.sin((k + 1) * np.pi * (x - x0) / length)).tolist()
        modes.append(mode)
    x_list: list[Any] = x.tolist()
    data: dict[str, Any] = {"name": "fuzz", "x_m": x_list, "modes": modes}
    if not normalised:
        data.update(
            mass_normalised=False,
            mass_per_length_kg_m=mass,
            torsional_inertia_kg_m2_per_m=inertia,
        )
    elif draw(st.booleans()):
        data.update(mass_per_length_kg_m=mass, torsional_inertia_kg_m2_per_m=inertia)
    first = modes[0] if modes else {}
    comp = next((c for c in ("vertical", "lateral", "torsional") if c in first), None)
    if bad == "x not increasing" and n > 3:
        x_list[1], x_list[2] = x_list[2], x_list[1]
    elif bad == "x not a number":
        x_list[-1] = draw(FILE_WEIRD)
    elif bad == "frequency not a number" and modes:
        first["frequency_hz"] = draw(FILE_WEIRD)
    elif bad == "frequency 1e-9 Hz" and modes:
        first["frequency_hz"] = 1e-9
    elif bad == "frequency above the time step" and modes:
        first["frequency_hz"] = 400.0
    elif bad == "damping 1" and modes:
        first["damping_ratio"] = draw(st.sampled_from([1.0, -0.01, True]))
    elif bad == "shape value not a number" and comp:
        first[comp][draw(st.integers(0, n - 1))] = draw(FILE_WEIRD)
    elif bad == "shape one sample short" and comp:
        first[comp].pop()
    elif bad == "zero shape" and comp:
        for c in ("vertical", "lateral", "torsional"):
            if c in first:
                first[c] = [0.0] * n
    elif bad == "duplicate mode" and modes:
        modes.append(dict(first, name="copy"))
    elif bad == "flag not a boolean":
        data["mass_normalised"] = draw(st.sampled_from(["maybe", 0, 1, None, "yes"]))
    elif bad == "mass not a number":
        data["mass_per_length_kg_m"] = draw(FILE_WEIRD)
    elif bad == "mass far off":
        data.update(mass_per_length_kg_m=mass * 50.0, mass_normalised=True)
    return data


def _check_plausible(bridge: ModalBridge, data: dict[str, Any]) -> None:
    """What a loaded bridge promises (module docstring of maglev_env.physics.bridge): finite
    shapes of unit modal mass against the file's deck mass, or implying a real deck's mass
    without it, and no mode twice."""
    for comp in (bridge.vertical, bridge.lateral, bridge.torsional):
        assert np.all(np.isfinite(comp))
    x = bridge.grid_m
    translation = np.trapezoid(bridge.vertical**2 + bridge.lateral**2, x, axis=1)
    torsion = np.trapezoid(bridge.torsional**2, x, axis=1)
    m, i_m = data.get("mass_per_length_kg_m"), data.get("torsional_inertia_kg_m2_per_m")
    lo, hi = MODAL_MASS_TOLERANCE
    for t, r in zip(translation, torsion, strict=True):
        if m is not None:
            modal = m * t + (i_m or 0.0) * r
            assert modal <= hi and (modal >= lo or (r > 0 and i_m is None)), modal
        elif r == 0:
            assert DECK_MASS_RANGE_KG_M[0] <= 1.0 / t <= DECK_MASS_RANGE_KG_M[1]
    shapes = np.concatenate([bridge.vertical, bridge.lateral, bridge.torsional], axis=1)
    for i in range(bridge.n_modes):
        for j in range(i + 1, bridge.n_modes):
            same_f = bridge.frequencies_hz[i] == bridge.frequencies_hz[j]
            assert not (same_f and np.allclose(np.abs(shapes[i]), np.abs(shapes[j]))), "twice"


def _csv_text(data: dict[str, Any]) -> str:
    components = sorted(
        {c for m in data["modes"] for c in ("vertical", "lateral", "torsional") if c in m}
    )
    lines = [f"# {k}={v}" for k, v in data.items() if k not in ("x_m", "modes")]
    lines.append(",".join(["mode", "frequency_hz", "damping_ratio", "x_m", *components]))
    for mode in data["modes"]:
        for i, x in enumerate(data["x_m"]):
            row = [mode["name"], mode["frequency_hz"], mode["damping_ratio"], x]
            for c in components:
                values = mode.get(c, [0.0] * len(data["x_m"]))  # an absent component is zero
                row.append(values[i] if i < len(values) else "")
            lines.append(",".join(str(v) for v in row))
    return "\n".join(lines) + "\n"


@settings(FUZZ, max_examples=60)
@given(
    data=bridge_data(),
    fmt=st.sampled_from(["json", "csv"]),
    encoding=st.sampled_from(["utf-8"] * 6 + ["utf-8-sig", "latin-1"]),
    actions=st.lists(
        st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6), min_size=1, max_size=12
    ),
)
def test_random_bridge_files(
    tmp_path: Path, data: dict[str, Any], fmt: str, encoding: str, actions: list[list[float]]
) -> None:
    if encoding == "latin-1":
        data = dict(data, name="Pont de l'\u00cele")  # not UTF-8 once encoded
    text = json.dumps(data) if fmt == "json" else _csv_text(data)
    path = tmp_path / f"bridge.{fmt}"
    path.write_bytes(text.encode(encoding))
    try:
        bridge = ModalBridge.from_file(path)
    except BridgeFileError as exc:
        message = str(exc)
        assert str(path) in message and "\n" not in message
        event("bridge file refused")
        return
    event("bridge file loaded")
    _check_plausible(bridge, data)
    try:
        env = MaglevBridgeEnv(bridge=bridge, simulation=SHORT, speed_kmh=200.0)
    except ValueError as exc:  # e.g. a mode too fast for the default time step
        assert str(exc)
        return
    obs, _ = env.reset(seed=0)
    _check_run(obs, env.observation_space)
    _step_until_done(env, [np.asarray(a) for a in actions])


# --- environment arguments, reset options and actions ----------------------------------------

ENV_ARGUMENTS = {
    "speed_kmh": st.one_of(
        st.floats(1.0, 200.0),
        st.tuples(st.floats(1.0, 200.0), st.floats(1.0, 200.0)).map(sorted).map(tuple),
    ),
    "wind_speed": st.floats(0.0, 30.0),
    "load": st.floats(0.0, 1.0),
    "control": st.sampled_from(["heave", "heave+guidance"]),
    "force_limit_fraction": st.floats(0.05, 1.0),
    "observation": st.sampled_from(["sensors", "full", "estimate"]),
    "sensor_noise_std": st.floats(0.0, 1.0),
    "history": st.integers(1, 3),
    "physics_dt": st.sampled_from([0.001, 0.002, 0.0025]),
    "control_dt": st.sampled_from([0.005, 0.01, 0.02]),
    "gap_limit_m": st.floats(0.001, 0.01),
    "lateral_gap_limit_m": st.floats(0.001, 0.02),
    "w_gap": st.floats(0.0, 2.0),
    "termination_cost": st.floats(0.0, 10.0),
    "terminate_on_band_exit": st.booleans(),
    "estimator_speed_kmh": st.floats(1.0, 200.0),
    "estimator_wind_speed": st.floats(0.0, 30.0),
    "estimator_deck": st.booleans(),
}


@st.composite
def env_arguments(draw: st.DrawFn) -> dict[str, Any]:
    """Valid arguments, with one of them replaced by anything in half the examples."""
    kwargs = draw(st.fixed_dictionaries({}, optional=ENV_ARGUMENTS))
    if draw(st.booleans()):
        key = draw(st.sampled_from([*ENV_ARGUMENTS, "speed", "bridge_file"]))
        kwargs[key] = draw(WEIRD)
    return kwargs


VALID_OPTIONS = st.fixed_dictionaries(
    {},
    optional={
        "speed_kmh": st.floats(1.0, 200.0),
        "wind_speed": st.floats(0.0, 30.0),
        "load": st.floats(0.0, 1.0),
    },
)
OPTIONS = st.one_of(
    st.none(),
    VALID_OPTIONS,
    VALID_OPTIONS,
    st.fixed_dictionaries(
        {},
        optional={
            "speed_kmh": _maybe(st.floats(0.5, 250.0)),
            "wind_speed": _maybe(st.floats(-1.0, 35.0)),
            "load": _maybe(st.floats(-0.1, 1.1)),
            "gust": st.just(3.0),
        },
    ),
    st.sampled_from([[("speed_kmh", 100.0)], "fast"]),
)


def action_strategy(n: int) -> st.SearchStrategy[Any]:
    values = st.floats(allow_nan=True, allow_infinity=True)
    return st.one_of(
        st.lists(st.floats(-1.5, 1.5), min_size=n, max_size=n).map(np.asarray),
        st.lists(st.floats(-1.5, 1.5), min_size=n, max_size=n).map(np.asarray),
        st.lists(values, min_size=n, max_size=n).map(np.asarray),
        st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=13).map(np.asarray),  # shapes
        st.sampled_from(
            [np.full(n, 1e200), np.full(n, 0.5 + 0.5j), ["0.1"] * n, np.zeros(n, dtype=bool)]
        ),
    )


@settings(FUZZ, max_examples=80)
@given(
    kwargs=env_arguments(),
    ground=st.booleans(),
    options=OPTIONS,
    seed=st.integers(0, 2**31),
    data=st.data(),
)
def test_random_environment_arguments_options_and_actions(
    kwargs: dict[str, Any], ground: bool, options: Any, seed: int, data: st.DataObject
) -> None:
    make = MaglevGroundEnv if ground else MaglevBridgeEnv
    try:
        env = make(simulation=SHORT, **kwargs)
    except ValueError as exc:
        assert str(exc)
        event("arguments refused")
        return
    event("environment made")
    try:
        obs, info = env.reset(seed=seed, options=options)
    except ValueError as exc:
        assert str(exc)
        obs, info = env.reset(seed=seed)  # a refused reset leaves a usable environment
    _check_run(obs, env.observation_space)
    assert 1.0 <= info["speed_kmh"] <= 200.0
    n = env.action_space.shape[0]
    actions = data.draw(st.lists(action_strategy(n), min_size=1, max_size=25))
    _step_until_done(env, actions)


@settings(FUZZ, max_examples=15)
@given(
    num_envs=st.integers(1, 3),
    first=OPTIONS,
    second=OPTIONS,
    seed=st.one_of(st.none(), st.integers(0, 1000), st.just(-1), st.just([0, 1, 2])),
)
def test_random_vector_resets_never_break_the_autoreset(
    num_envs: int, first: Any, second: Any, seed: Any
) -> None:
    vec = MaglevBridgeVectorEnv(num_envs=num_envs, simulation=SHORT, speed_kmh=(150.0, 200.0))
    try:
        vec.reset(seed=3, options=first)
    except ValueError as exc:
        assert str(exc)
        vec.reset(seed=3)
    try:
        vec.reset(seed=seed, options=second)
    except ValueError as exc:
        assert str(exc)
    # Past the end of the 60 m route (at most 144 control steps at 150 km/h): every member
    # autoresets with the options kept.
    for _ in range(150):
        obs, reward, *_ = vec.step(np.zeros((num_envs, 6)))
        _check_run(obs, vec.observation_space, reward)


@settings(FUZZ, max_examples=25)
@given(
    case=st.sampled_from(["ground", "ground-wind", "bridge", "bridge-wind", "moon"]),
    speed=_maybe(st.floats(0.5, 250.0)),
    wind=_maybe(st.floats(-1.0, 35.0)),
    seed=_maybe(st.integers(0, 2**31)),
)
def test_random_simulate_scenarios(case: str, speed: Any, wind: Any, seed: Any) -> None:
    try:
        scenario = Scenario(case=case, speed_kmh=speed, wind_speed=wind, seed=seed)
    except ValueError as exc:
        assert str(exc)
        return
    assume(scenario.speed_kmh >= 60.0)  # slower crossings are valid, only long to run here
    try:
        result = simulate(scenario, SHORT)
    except ValueError as exc:  # a wind speed above the model's range
        assert "wind" in str(exc)
        return
    for value in result.arrays().values():
        assert np.all(np.isfinite(value))
    summary = result.summary()
    assert all(math.isfinite(v) for v in summary.values() if isinstance(v, float))


def test_fuzz_examples_include_valid_runs() -> None:
    # Guards the strategies above: their plausible values do run.
    env = MaglevBridgeEnv(simulation=SHORT, speed_kmh=(150.0, 200.0), history=2)
    obs, _ = env.reset(seed=1, options={"wind_speed": np.float32(10.0)})
    _check_run(obs, env.observation_space)
    _step_until_done(env, [np.full(6, 1e200), np.full(6, 0.5 + 0.5j), np.zeros(6)])
    with pytest.raises(BridgeFileError):
        ModalBridge.from_file(Path(__file__))
