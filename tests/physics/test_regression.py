"""Recorded results that a refactoring must reproduce to 1e-8.

The tolerance is that of the floating-point environment, not of the physics: OpenBLAS picks
its kernels by processor, and with them the order of the sums in the static solve and the modal
products. One record reproduced to 1e-12 on one processor and to 6e-10 relative on another
(AMD EPYC, Haswell kernels), the same numpy and scipy; a change of an equation moves these
figures by far more than 1e-8.

``tests/data/regression_v0.json`` holds, for the compiled step and for the numpy path:

- ``simulate``: the summary of ``maglev-env simulate --json`` (without the wall time) for the
  four cases at the command line's defaults (100 km/h, 20 m/s wind where there is wind, seed 0)
  and every 1000th row of the main time histories;
- ``envs``: 200 steps of ``gymnasium.make("MaglevBridge-v0")`` and ``"MaglevGround-v0"`` (default
  kwargs) from ``reset(seed=0)``, and 300 of the first at 200 km/h, under seeded random actions:
  rewards, the reward terms and the largest gap deviation of ``info``, the steps that end an
  episode (terminated / truncated), the sum of each observation and every 25th observation.

Regenerate it (only when a change of the results is intended) with
``python tests/physics/test_regression.py``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

RECORD = Path(__file__).parent / "data" / "regression_v0.json"
RTOL = 1e-8
"""Relative tolerance of the comparison (module docstring)."""
CASES = ("ground", "ground-wind", "bridge", "bridge-wind")
# name: (env id, reset options, steps). At 100 km/h the first 200 control steps stay on the
# approach; the 200 km/h run reaches the bridge after some 180.
ROLLOUTS: dict[str, tuple[str, dict[str, float] | None, int]] = {
    "MaglevBridge-v0": ("MaglevBridge-v0", None, 200),
    "MaglevGround-v0": ("MaglevGround-v0", None, 200),
    "MaglevBridge-v0 200 km/h": ("MaglevBridge-v0", {"speed_kmh": 200.0}, 300),
}
INFO_KEYS = (
    "reward_comfort",
    "reward_gap",
    "reward_effort",
    "reward_termination",
    "gap_deviation_max",
)
HISTORIES = ("q_vehicle", "a_vehicle", "gap", "q_bridge", "wind_u_vehicle")
HISTORY_EVERY = 1000
OBS_EVERY = 25
PATHS = ("compiled", "numpy")


def _simulate(case: str, compiled: bool) -> dict[str, Any]:
    from maglev_env.physics.simulate import Crossing, Scenario

    crossing = Crossing(Scenario(case=case, speed_kmh=100.0, wind_speed=20.0, seed=0))
    crossing.engine.use_kernel = compiled
    result = crossing.run()
    out: dict[str, Any] = {"summary": result.summary()}
    for key in HISTORIES:
        out[key] = getattr(result, key)[::HISTORY_EVERY].tolist()
    return out


def _env_rollout(name: str, compiled: bool) -> dict[str, Any]:
    import gymnasium

    import maglev_env  # noqa: F401  (registers the environments)

    env_id, options, steps = ROLLOUTS[name]
    env = gymnasium.make(env_id)
    task = env.unwrapped.task  # type: ignore[attr-defined]
    task.use_kernel = compiled
    task.engine.use_kernel = compiled
    obs, _ = env.reset(seed=0, options=options)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, (steps, *env.action_space.shape)).astype(np.float32)
    rows: dict[str, list] = {key: [] for key in ("reward", *INFO_KEYS, "obs_sum")}
    flags: dict[str, list[int]] = {"terminated_at": [], "truncated_at": []}
    frames = [obs.tolist()]
    for k, action in enumerate(actions):
        obs, reward, terminated, truncated, info = env.step(action)
        rows["reward"].append(float(reward))
        for key in INFO_KEYS:
            rows[key].append(info[key])
        rows["obs_sum"].append(float(np.sum(obs, dtype=np.float64)))
        if terminated:
            flags["terminated_at"].append(k)
        if truncated:
            flags["truncated_at"].append(k)
        if (k + 1) % OBS_EVERY == 0:
            frames.append(obs.tolist())
        if terminated or truncated:
            env.reset(options=options)
    env.close()
    return {**rows, **flags, "obs": frames}


def record() -> dict[str, Any]:
    """The regression record of the code as it is (both paths; numba must be installed)."""
    return {
        path: {
            "simulate": {case: _simulate(case, path == "compiled") for case in CASES},
            "envs": {name: _env_rollout(name, path == "compiled") for name in ROLLOUTS},
        }
        for path in PATHS
    }


def _dumps(value: Any, indent: str = "") -> str:
    """JSON with one key a line and each list on one line (a readable diff, a small file)."""
    if not isinstance(value, dict):
        return json.dumps(value, separators=(",", ":"))
    inner = indent + " "
    rows = [f"{inner}{json.dumps(k)}: {_dumps(v, inner)}" for k, v in value.items()]
    return "{\n" + ",\n".join(rows) + "\n" + indent + "}"


def _compare(actual: Any, expected: Any, where: str) -> None:
    if isinstance(expected, dict):
        assert set(actual) == set(expected), where
        for key in expected:
            _compare(actual[key], expected[key], f"{where}.{key}")
    elif isinstance(expected, list) and (not expected or isinstance(expected[0], int)):
        assert actual == expected, where
    elif isinstance(expected, list):
        want = np.asarray(expected, dtype=float)
        got = np.asarray(actual, dtype=float)
        assert got.shape == want.shape, where
        # Relative to each element, and to the largest of the series where it crosses zero.
        scale = float(np.max(np.abs(want))) if want.size else 0.0
        np.testing.assert_allclose(got, want, rtol=RTOL, atol=RTOL * scale, err_msg=where)
    elif isinstance(expected, float) and not isinstance(actual, bool):
        assert math.isclose(actual, expected, rel_tol=RTOL, abs_tol=0.0), (
            f"{where}: {actual!r} != {expected!r}"
        )
    else:
        assert actual == expected, where


@pytest.fixture(scope="module")
def expected() -> dict[str, Any]:
    return json.loads(RECORD.read_text())


def _path_available(path: str) -> bool:
    from maglev_env.physics.engine import kernel_available

    return path == "numpy" or kernel_available()


@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("case", CASES)
def test_simulate_matches_record(expected: dict[str, Any], path: str, case: str) -> None:
    if not _path_available(path):
        pytest.skip("numba is not installed")
    _compare(_simulate(case, path == "compiled"), expected[path]["simulate"][case], case)


# Newer ids may be registered beside the v0 ones; gymnasium then warns that v0 is out of date.
@pytest.mark.filterwarnings("ignore:.*out of date:DeprecationWarning")
@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("name", ROLLOUTS)
def test_env_rollout_matches_record(expected: dict[str, Any], path: str, name: str) -> None:
    if not _path_available(path):
        pytest.skip("numba is not installed")
    _compare(_env_rollout(name, path == "compiled"), expected[path]["envs"][name], name)


if __name__ == "__main__":
    from maglev_env.physics.engine import kernel_available

    if not kernel_available():
        sys.exit("recording needs numba (the compiled path is recorded too)")
    RECORD.parent.mkdir(exist_ok=True)
    RECORD.write_text(_dumps(record()) + "\n")
    print(f"wrote {RECORD}")
