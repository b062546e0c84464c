"""The bench command: its JSON keys and that every figure is a positive finite number.

Only the shape of the output is checked, never a speed: the figures depend on the machine.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.util
import io
import json
import math
import sys
from typing import Any

import pytest

from maglev_env.studies import bench

HAS_SB3 = importlib.util.find_spec("stable_baselines3") is not None


def _positive(value: Any) -> bool:
    return (
        isinstance(value, (int, float))
        and not isinstance(value, bool)
        and math.isfinite(value)
        and value > 0
    )


# The command's own --quick budget, cut further: every figure is still made (the output's shape
# is what these tests check), in a few seconds instead of the minute --quick takes.
TINY = dataclasses.replace(
    bench.Budget.quick(),
    repeats=1,
    warmup_steps=5,
    single_steps=100,
    pendulum_steps=1000,
    vector_env_steps=400,
    min_vector_steps=5,
    max_vector_steps=40,
    vector_warmup_steps=5,
    resets=1,
    reset_blocks=2,
)


@pytest.fixture(scope="module")
def quick_run() -> tuple[int, str]:
    # One run of the command line's --quick path on the TINY budget, shared by the tests that
    # read its output.
    out = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(out):
        mp.setattr(bench.Budget, "quick", classmethod(lambda cls: TINY))
        code = bench.main(["--quick", "--json"])
    return code, out.getvalue()


def test_quick_json_keys_and_figures(quick_run: tuple[int, str]) -> None:
    code, out = quick_run
    assert code == 0
    data = json.loads(out)
    assert set(bench.KEYS) <= set(data)
    assert data["quick"] is True
    for key in (
        "single_steps_per_s",
        "pendulum_steps_per_s",
        "single_vs_pendulum",
        "realtime_factor",
        "reset_s",
        "wall_s",
    ):
        assert _positive(data[key]), key
    assert set(data["vector_steps_per_s"]) == {"1", "16", "64", "256"}
    assert all(_positive(v) for v in data["vector_steps_per_s"].values())
    ems = data["ems_vector_steps_per_s"]
    assert set(ems) == {"1", "16", "64", "256"} and all(_positive(v) for v in ems.values())
    assert data["ems_vs_linear"] == pytest.approx(
        {n: r / data["vector_steps_per_s"][n] for n, r in ems.items()}
    )
    amplitudes = {"0.3", "1"}
    for key in ("single_random_steps_per_s", "single_random_pendulum_steps_per_s"):
        assert set(data[key]) == amplitudes and all(_positive(v) for v in data[key].values())
    ratios = data["single_random_vs_pendulum"]
    for a in amplitudes:
        rate, pendulum = (
            data["single_random_steps_per_s"][a],
            data["single_random_pendulum_steps_per_s"][a],
        )
        assert ratios[a] == pytest.approx(rate / pendulum)
    assert set(data["vector_random_steps_per_s"]) == amplitudes
    for rates in data["vector_random_steps_per_s"].values():
        assert set(rates) == {"16", "64", "256"} and all(_positive(v) for v in rates.values())
    assert (
        set(data["vector_vs_pendulum"]) == set(data["vector_episodes_per_1k"]) == {"0", *amplitudes}
    )
    best_pendulum = max(
        data["pendulum_steps_per_s"], *data["single_random_pendulum_steps_per_s"].values()
    )
    for a, rates in [("0", data["vector_steps_per_s"]), *data["vector_random_steps_per_s"].items()]:
        assert data["vector_vs_pendulum"][a] == pytest.approx(
            {n: r / best_pendulum for n, r in rates.items()}
        )
        episodes = data["vector_episodes_per_1k"][a]
        assert set(episodes) == set(rates) and all(v >= 0.0 for v in episodes.values())
    assert _positive(data["vector_reset_s"])
    assert data["ppo_side_by_side"] is None  # not with --quick
    assert set(data["mode_scaling"]) == {"6", "12", "24", "48"}
    for entry in data["mode_scaling"].values():
        assert _positive(entry["us_per_step"]) and _positive(entry["ratio"])
    assert data["mode_scaling"]["6"]["ratio"] == pytest.approx(1.0)
    assert {"per_env_single", "per_env_vector64"} <= set(data["memory_mb"])
    assert all(_positive(v) for v in data["memory_mb"].values())
    bases = data["base_us_per_step"]
    assert set(bases) == set(bench.BASE_NAMES) and all(_positive(v) for v in bases.values())
    assert data["scheduled_fused_speedup"] == pytest.approx(
        bases["lqg-scheduled/each"] / bases["lqg-scheduled"]
    )
    if HAS_SB3:
        assert _positive(data["ppo_fps"])
        assert 0.0 < data["ppo_env_fraction"] < 1.0
    else:
        assert data["ppo_fps"] is None and data["ppo_env_fraction"] is None
    machine = data["machine"]
    assert machine["cpu_count"] >= 1
    assert {"python", "numpy"} <= set(machine)
    threads = machine["numba_threads"]
    assert threads is None or (isinstance(threads, int) and threads >= 1)


def test_table_shows_every_figure(quick_run: tuple[int, str]) -> None:
    data = json.loads(quick_run[1])
    table = bench.format_table(data)
    assert "Pendulum-v1" in table and "num_envs=256" in table and "48 bridge modes" in table
    assert "num_envs=256, random actions 1 " in table and "single env, random actions 0.3" in table
    assert "reset, vector of 64, per member" in table
    assert "num_envs=256, EMS magnets" in table
    assert "base lqg-scheduled/each, 64 members" in table and "fused bank speed-up" in table
    assert "PPO" in table
    data.update(ppo_fps=None, ppo_env_fraction=None)
    assert "skipped" in bench.format_table(data)


def test_ppo_is_skipped_without_sb3(monkeypatch: pytest.MonkeyPatch) -> None:
    # A None entry in sys.modules makes the import fail as if the package were absent.
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    assert bench._ppo(bench.Budget.quick()) == (None, None)
    monkeypatch.setattr(bench.importlib.util, "find_spec", lambda name: None)
    assert bench._ppo_side_by_side(bench.Budget.full()) is None


def test_side_by_side_table_row(quick_run: tuple[int, str]) -> None:
    data = json.loads(quick_run[1])
    data["ppo_side_by_side"] = {
        "alone_fps": 1000.0,
        "pair_fps": [900.0, 800.0],
        "pair_vs_alone": 1.7,
    }
    assert "900 + 800 steps/s against 1,000 alone (1.70 x)" in bench.format_table(data)


def test_random_actions_span_the_amplitude() -> None:
    import gymnasium as gym
    import numpy as np

    rng = np.random.default_rng(0)
    box = gym.spaces.Box(-2.0, 2.0, (3,), dtype=np.float32)
    actions = bench._actions(box, 0.3, 2000, rng)
    assert actions.shape == (2000, 3) and actions.dtype == np.float32
    # Uniform on [-0.6, 0.6]: reaches near both ends, never beyond, a fresh draw each step.
    assert 0.59 < actions.max() <= 0.6 and -0.6 <= actions.min() < -0.59
    assert np.unique(actions[:, 0]).size == 2000
    assert not bench._actions(box, 0.0, 5, rng).any()


def test_subcommand_wiring() -> None:
    parser = argparse.ArgumentParser(prog="maglev-env")
    sub = parser.add_subparsers(dest="command", required=True)
    bench.add_parser(sub)
    args = parser.parse_args(["bench", "--quick", "--json"])
    assert (args.command, args.quick, args.json) == ("bench", True, True)
    assert parser.parse_args(["bench"]).quick is False
