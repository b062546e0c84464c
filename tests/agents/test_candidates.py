"""Candidates of an expert: seeds, validation crossings and the one kept (agents.candidates)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from agents.candidates import (
    CANDIDATE_SEED_STRIDE,
    VALIDATION_EPISODE_SEED,
    candidate_seed,
    choose,
    validation_scenarios,
)
from agents.runfolder import read_schedule
from agents.scheduled import load_plan

ROOT = Path(__file__).resolve().parents[2]


def _plan(tmp_path: Path, **changes: Any) -> Path:
    data = yaml.safe_load((ROOT / "agents/schedules/wind.yml").read_text())
    data["config"] = str(ROOT / data["config"])
    data["experts"][1].update(changes)
    data["validation_crossings"] = 2
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_candidate_seeds_and_validation_draws() -> None:
    assert candidate_seed(3, 0) == 3 and candidate_seed(3, 2) == 3 + 2 * CANDIDATE_SEED_STRIDE
    assert VALIDATION_EPISODE_SEED >= 2_000_000  # not a benchmark crossing (1,000,000 on)
    cfg = {
        "env_id": "MaglevBridge-v1",
        "env_kwargs": {"speed_kmh": [60, 140], "wind_speed": [0, 14]},
    }
    scenarios = validation_scenarios(cfg, 12)
    assert scenarios == validation_scenarios(cfg, 12)  # a fixed draw
    assert len(scenarios) == 12 and all(sc.case == "bridge" for sc in scenarios)
    for sc in scenarios:
        assert 60 <= sc.speed_kmh[0] == sc.speed_kmh[1] <= 140
        assert 0 <= sc.wind_speed[0] <= 14 and (2 * sc.wind_speed[0]).is_integer()
    fixed = validation_scenarios(
        {"env_id": "MaglevGround-v1", "env_kwargs": {"wind_speed": 3.0}}, 5
    )
    assert [(sc.case, sc.speed_kmh[0], sc.wind_speed[0]) for sc in fixed] == [
        ("ground", 100.0, 3.0)
    ]
    assert choose([{"return": -5.0}, {"return": -2.0}, {"return": -2.0}]) == 1


@pytest.mark.parametrize("bad", [0, 17, 2.0, True, "3"])
def test_a_bad_number_of_candidates_names_the_expert(tmp_path: Path, bad: object) -> None:
    with pytest.raises(
        ValueError, match=r"experts\[1\]\.candidates must be an integer in \[1, 16\]"
    ):
        load_plan(_plan(tmp_path, candidates=bad))


def test_an_expert_keeps_the_candidate_that_validates_best(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.training import trainer as training
    from train import main as train_main

    monkeypatch.setattr(training, "set_threads", lambda n: {})
    out = tmp_path / "run"
    argv = ["--schedule", str(_plan(tmp_path, candidates=2)), "--total-timesteps", "100"]
    argv += ["--n-envs", "2", "--seed", "4", "--no-benchmark", "--no-progress", "--jobs", "1"]
    assert train_main([*argv, "--out", str(out)]) == 0, capsys.readouterr().err
    printed = capsys.readouterr().out
    assert "windy x2 candidates" in printed and "<- kept" in printed
    _, runs, record = read_schedule(out)
    calm, windy = record["experts"]
    assert calm["path"] == "experts/calm" and "candidates" not in calm
    seeds = [c["seed"] for c in windy["candidates"]]
    assert seeds == [4, 4 + CANDIDATE_SEED_STRIDE]
    returns = [c["return"] for c in windy["candidates"]]
    kept = windy["candidates"][returns.index(max(returns))]["path"]
    assert windy["path"] == kept and dict(runs)["windy"] == out / kept
    for c in windy["candidates"]:
        cfg = yaml.safe_load((out / c["path"] / "config.yml").read_text())
        assert cfg["seed"] == c["seed"]
    assert windy["validation_crossings"] == 2
    # Each candidate validated on its own (as the workers do, side by side) has the figures of
    # the candidates validated together.
    from agents.candidates import validate

    joint = validate([out / c["path"] for c in windy["candidates"]], 2)
    keys = ("return", "wk_reduction_pct", "band_exits")
    assert [{k: c[k] for k in keys} for c in windy["candidates"]] == joint
