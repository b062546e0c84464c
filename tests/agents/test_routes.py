"""Route schedules: experts for the rigid guideway and for the bridge, and the channels each
expert was trained on."""

from __future__ import annotations

import copy
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from agents.controllers import ChannelSelect, channels_of
from agents.routes import combine, parse_picks
from agents.routes import main as routes_main
from agents.scheduled import SCHEDULE_FILE, read_schedule
from maglev_env.control.schedule import ScheduleSpec, WindSchedule
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.task import TaskConfig

ROOT = Path(__file__).resolve().parents[2]
ROUTES = ("ground", "ground", "bridge", "bridge", "bridge")


def test_a_route_schedule_blends_the_experts_of_each_route() -> None:
    spec = ScheduleSpec((0.0, 5.0, 0.0, 2.0, 9.0), 1.0, ROUTES)
    assert spec.experts_for(False) == [0, 1] and spec.experts_for(True) == [2, 3, 4]
    assert spec.for_route(True) == ScheduleSpec((0.0, 2.0, 9.0), 1.0, ("bridge",) * 3)
    assert ScheduleSpec.parse(spec.as_dict()) == spec
    # One expert on a route acts alone there, at every wind.
    alone = ScheduleSpec((0.0, 5.0, 3.0), 1.0, ("ground", "ground", "bridge"))
    bridge_cfg = TaskConfig(observation="estimate", on_bridge=True)
    winds = np.array([0.0, 3.0, 20.0])
    np.testing.assert_array_equal(WindSchedule(bridge_cfg, alone).weights(winds), np.ones((3, 1)))
    # A schedule without an expert for a route cannot ride it.
    bridge_only = ScheduleSpec((0.0, 5.0), 1.0, ("bridge", "bridge"))
    with pytest.raises(ValueError, match="no expert for the ground route"):
        WindSchedule(TaskConfig(observation="estimate", on_bridge=False), bridge_only)
    # An expert for both routes counts on each.
    both = ScheduleSpec((0.0, 5.0, 9.0), 1.0, ("ground", "bridge", None))
    assert both.experts_for(False) == [0, 2] and both.experts_for(True) == [1, 2]
    # The wind estimate's anchors are those of the configuration's route.
    for on_bridge, anchors in ((False, [0.0, 5.0]), (True, [0.0, 2.0, 9.0])):
        cfg = TaskConfig(observation="estimate", on_bridge=on_bridge)
        assert WindSchedule(cfg, spec).anchors.tolist() == anchors


@pytest.mark.parametrize(
    ("routes", "match"),
    [
        (("ground", "ground", "rail", "bridge", "bridge"), r"one of \['ground', 'bridge'\]"),
        (("ground", "ground", "bridge"), "one route per expert"),
        (("bridge", "ground", "bridge", "ground", "ground"), r"ground route must increase"),
        (
            ("ground", "bridge", "ground", "bridge", "bridge"),
            r"increase strictly, got \[0\.0, 0\.0\]",
        ),
    ],
)
def test_bad_routes_name_the_parameter(routes: tuple[Any, ...], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ScheduleSpec((0.0, 5.0, 0.0, 2.0, 9.0), 1.0, routes)


def test_an_expert_gets_the_channels_it_was_trained_on() -> None:
    # The same crossing with and without the deck observer: the picked channels of the larger
    # observation are the smaller one, step for step.
    from maglev_env.physics.simulate import SimulationConfig

    kwargs: dict[str, Any] = {
        "observation": "estimate",
        "speed_kmh": 120.0,
        "simulation": SimulationConfig(approach_m=10.0),  # on the deck from the first second
    }
    deck = MaglevBridgeEnv(deck_observer=True, **kwargs)
    plain = MaglevBridgeEnv(**kwargs)
    cols = channels_of(deck.task.config, plain.task.config)
    assert cols.size == plain.observation_space.shape[0] < deck.observation_space.shape[0]
    seen: list[np.ndarray] = []

    class Record:
        name = "record"

        def act(self, obs: np.ndarray) -> np.ndarray:
            seen.append(obs)
            return np.full(6, 0.3, dtype=np.float32)

        def reset(self, mask: np.ndarray | None = None) -> None:
            return None

    select = ChannelSelect(Record(), cols)
    obs_d, _ = deck.reset(seed=3)
    obs_p, _ = plain.reset(seed=3)
    for _ in range(200):
        action = select.act(obs_d)
        np.testing.assert_array_equal(seen[-1], obs_p)
        obs_d, *_ = deck.step(action)
        obs_p, *_ = plain.step(action)
    assert np.abs(obs_d[cols.size :]).max() > 0.0  # the deck channels were there, and moving
    with pytest.raises(ValueError, match="lacks the channel group"):
        channels_of(plain.task.config, deck.task.config)


def _plan(tmp_path: Path, name: str, env_id: str, deck: bool) -> Path:
    data = yaml.safe_load((ROOT / "agents/schedules/wind.yml").read_text())
    data["config"] = str(ROOT / data["config"])
    data["env_id"] = env_id
    if deck:
        for expert in data["experts"]:
            expert.setdefault("set", {})["env_kwargs.deck_observer"] = True
            expert["set"].pop("eval_env_kwargs", None)
        data["experts"][-1]["fade_ms"] = [18, 24]
    path = tmp_path / f"{name}.yml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_route_schedule_rides_each_route_as_the_run_trained_for_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.benchmark import benchmark, make_scenario, parse_controllers
    from agents.training import trainer as training
    from maglev_env.physics.params import PaperBridgeParams
    from maglev_env.physics.simulate import SimulationConfig
    from train import main as train_main

    monkeypatch.setattr(training, "set_threads", lambda n: {})  # leave this process's threads
    runs = {}
    for route, env_id, deck in (
        ("ground", "MaglevGround-v1", False),
        ("bridge", "MaglevBridge-v1", True),
    ):
        runs[route] = tmp_path / route
        argv = ["--schedule", str(_plan(tmp_path, route, env_id, deck)), "--seed", "2"]
        argv += ["--total-timesteps", "200", "--n-envs", "2", "--no-benchmark", "--no-progress"]
        assert train_main([*argv, "--jobs", "1", "--out", str(runs[route])]) == 0
    out = combine(runs["ground"], runs["bridge"], tmp_path / "route")
    spec, experts, record = read_schedule(out)
    assert spec.routes == ("ground", "ground", "bridge", "bridge")
    assert spec.fades_ms == (None, None, None, (18.0, 24.0))  # each expert keeps its fade
    assert [name for name, _ in experts] == [
        "ground_calm",
        "ground_windy",
        "bridge_calm",
        "bridge_windy",
    ]
    assert record["routes_from"] == {"ground": str(runs["ground"]), "bridge": str(runs["bridge"])}

    # One train.py run as a route's one expert, acting alone there.
    windy = runs["bridge"] / "experts" / "windy"
    single = combine(runs["ground"], windy, tmp_path / "single", {"bridge": [("windy", None)]})
    assert read_schedule(single)[0].routes == ("ground", "ground", "bridge")

    short = SimulationConfig(
        approach_m=10.0, exit_m=10.0, bridge=PaperBridgeParams(side_span_m=10.0, main_span_m=20.0)
    )
    specs = parse_controllers(
        f"route={out},ground={runs['ground']},bridge={runs['bridge']},single={single},windy={windy}"
    )
    assert "(ground)" in specs[0].description and "(bridge)" in specs[0].description
    assert specs[0].env_kwargs["deck_observer"] is True
    scenarios = [make_scenario("ground", 150.0, 8.0), make_scenario("bridge", 150.0, 8.0)]
    result = benchmark(specs, scenarios, episodes=1, env_kwargs={"simulation": short})
    rows = {(r["controller"], r["scenario"]): r for r in result.rows}
    for name, route, scenario in (
        ("route", "ground", "ground:150:8"),
        ("route", "bridge", "bridge:150:8"),
        ("single", "ground", "ground:150:8"),
        ("single", "windy", "bridge:150:8"),
    ):
        for key in ("cabin_vertical_awk", "control_force_rms"):
            assert rows[name, scenario][key] == rows[route, scenario][key]
    assert (
        rows["route", "ground:150:8"]["cabin_vertical_awk"]
        != rows["bridge", "ground:150:8"]["cabin_vertical_awk"]
    )

    # A choice of experts and anchors per route.
    picked = combine(
        runs["ground"],
        runs["bridge"],
        tmp_path / "picked",
        {"bridge": parse_picks("calm@0,windy@3", "--bridge-experts")},
    )
    spec = read_schedule(picked)[0]
    assert spec.anchors_ms == (2.0, 5.0, 0.0, 3.0)
    for picks, match in (
        ("windy@3,calm@0", "on the bridge route must increase strictly"),
        ("calm,gusty", "has no expert 'gusty'"),
    ):
        with pytest.raises(ValueError, match=match):
            combine(
                runs["ground"],
                runs["bridge"],
                tmp_path / "bad",
                {"bridge": parse_picks(picks, "--bridge-experts")},
            )
    assert not (tmp_path / "bad").exists()
    for text, match in (("calm@x", "not a wind speed"), ("calm,calm", "named twice")):
        with pytest.raises(ValueError, match=match):
            parse_picks(text, "--bridge-experts")

    # A second combine into the same folder, or of a route schedule, is one line.
    assert routes_main([str(runs["ground"]), str(runs["bridge"]), "--out", str(out)]) == 2
    assert "exists" in capsys.readouterr().err
    assert routes_main([str(out), str(runs["bridge"]), "--out", str(tmp_path / "r2")]) == 2
    assert "is a route schedule already" in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()
    assert yaml.safe_load((out / SCHEDULE_FILE).read_text())["experts"][0]["route"] == "ground"


def test_a_route_plan_trains_each_expert_on_its_route(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.scheduled import load_plan, route_env_id
    from agents.training import trainer as training
    from train import main as train_main

    assert route_env_id("MaglevGround-v1", "bridge") == "MaglevBridge-v1"
    assert route_env_id("MaglevBridge-v0", "ground") == "MaglevGround-v0"
    assert route_env_id("MaglevBridge-v1", None) == "MaglevBridge-v1"
    main_plan = load_plan(ROOT / "agents/schedules/wind4_route.yml")
    assert main_plan.schedule.routes == ("ground",) * 4 + ("bridge",) * 2

    data = yaml.safe_load((ROOT / "agents/schedules/wind.yml").read_text())
    data["config"] = str(ROOT / data["config"])
    bridge = [
        {**e, "name": f"bridge_{e['name']}", "route": "bridge"}
        for e in copy.deepcopy(data["experts"])
    ]
    for e in bridge:
        e["set"]["env_kwargs.deck_observer"] = True
        e["set"].pop("eval_env_kwargs")
        e["fade_ms"] = [18, 24]  # recorded with the expert; it does not enter training
    bridge[1]["speed_gate_kmh"] = [80, 100]  # so is a speed gate
    data["experts"] = [{**e, "route": "ground"} for e in data["experts"]] + bridge
    plan = tmp_path / "plan.yml"
    plan.write_text(yaml.safe_dump(data))
    monkeypatch.setattr(training, "set_threads", lambda n: {})
    out = tmp_path / "run"
    argv = ["--schedule", str(plan), "--total-timesteps", "100", "--n-envs", "2", "--seed", "1"]
    argv += ["--no-benchmark", "--no-progress", "--jobs", "1", "--out", str(out)]
    assert train_main(argv) == 0, capsys.readouterr().err
    spec, runs, record = read_schedule(out)
    assert spec.routes == ("ground", "ground", "bridge", "bridge")
    assert spec.fades_ms == (None, None, (18.0, 24.0), (18.0, 24.0))
    assert spec.speed_gates_kmh == (None, None, None, (80.0, 100.0))
    assert record["experts"][3]["speed_gate_kmh"] == [80.0, 100.0]
    fades = [e.get("fade_ms") for e in record["experts"]]
    assert fades == [None, None, [18.0, 24.0], [18.0, 24.0]]
    for name, run in runs:
        cfg = yaml.safe_load((run / "config.yml").read_text())
        assert cfg["env_id"] == (
            "MaglevBridge-v1" if name.startswith("bridge") else "MaglevGround-v1"
        )
        assert cfg["env_kwargs"].get("deck_observer", False) == name.startswith("bridge")

    data["experts"][0]["route"] = "rail"
    plan.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"experts\[0\]\.route must be one of"):
        load_plan(plan)
    data["experts"][0]["route"] = "ground"
    data["experts"][3]["speed_gate_kmh"] = "slow"
    plan.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match=r"experts\[3\]\.speed_gate_kmh must be"):
        load_plan(plan)
    data["experts"][2]["speed_gate_kmh"] = data["experts"][3]["speed_gate_kmh"] = [80, 100]
    plan.write_text(yaml.safe_dump(data))
    with pytest.raises(ValueError, match="every expert on the bridge route is gated"):
        load_plan(plan)


def test_a_residual_bridge_expert_rides_on_its_base_without_the_grounds_shield(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # The ground's experts behind the LQG shield, the bridge's one expert a residual on the
    # scheduled LQG without a shield: each route rides as its own run does alone.
    pytest.importorskip("stable_baselines3")
    from agents.benchmark import benchmark, make_scenario, parse_controllers
    from agents.training import trainer as training
    from maglev_env.physics.params import PaperBridgeParams
    from maglev_env.physics.simulate import SimulationConfig
    from train import main as train_main

    monkeypatch.setattr(training, "set_threads", lambda n: {})
    ground, bridge = tmp_path / "ground", tmp_path / "bridge"
    argv = ["--total-timesteps", "128", "--n-envs", "2", "--seed", "3", "--no-benchmark"]
    argv += ["--no-progress"]
    plan = _plan(tmp_path, "ground", "MaglevGround-v1", False)
    assert train_main(["--schedule", str(plan), *argv, "--jobs", "1", "--out", str(ground)]) == 0
    residual = [
        "--env-id",
        "MaglevBridge-v1",
        "--config",
        str(ROOT / "agents/hyperparams/ppo_expert_fast.yml"),
    ]
    residual += [
        "--set",
        "base=lqg-scheduled",
        "--set",
        "residual_scale=0.3",
        "--set",
        "shield=null",
    ]
    residual += ["--set", "env_kwargs.deck_observer=true", "--set", "eval_freq=100000"]
    assert train_main([*residual, *argv, "--out", str(bridge)]) == 0, capsys.readouterr().err
    out = combine(ground, bridge, tmp_path / "route")
    short = SimulationConfig(
        approach_m=10.0, exit_m=10.0, bridge=PaperBridgeParams(side_span_m=10.0, main_span_m=20.0)
    )
    specs = parse_controllers(f"route={out},ground={ground},bridge={bridge}")
    assert "lqg shield (band (0.6, 0.9)) on the ground" in specs[0].description
    scenarios = [make_scenario("ground", 120.0, 4.0), make_scenario("bridge", 120.0, 4.0)]
    result = benchmark(specs, scenarios, episodes=1, env_kwargs={"simulation": short})
    rows = {(r["controller"], r["scenario"]): r for r in result.rows}
    for route, scenario in (("ground", "ground:120:4"), ("bridge", "bridge:120:4")):
        for key in ("cabin_vertical_awk", "control_force_rms"):
            assert rows["route", scenario][key] == rows[route, scenario][key]


def test_one_expert_of_a_schedule_rides_alone_with_its_fade(tmp_path: Path) -> None:
    # FOLDER#EXPERT: the expert on its route with its fade; a missing name names itself.
    pytest.importorskip("stable_baselines3")
    from agents.benchmark import BenchmarkError, parse_controllers
    from agents.benchmark.specs import model_spec

    policy = ROOT / "agents" / "pretrained" / "ppo_wind4_route_seed0"
    run = tmp_path / "run"
    shutil.copytree(policy, run, symlinks=True)
    record = yaml.safe_load((run / SCHEDULE_FILE).read_text())
    record["experts"][0]["fade_ms"] = [8.0, 14.0]
    (run / SCHEDULE_FILE).write_text(yaml.safe_dump(record, sort_keys=False))
    spec = model_spec("calm", f"{run}#calm")
    assert "calm at 0 m/s (ground)" in spec.description and "light" not in spec.description
    (member,) = parse_controllers(f"calm={run}#calm")
    assert member.description == spec.description
    with pytest.raises(BenchmarkError, match="has no expert 'gusty'"):
        model_spec("x", f"{run}#gusty")
    with pytest.raises(BenchmarkError, match="#EXPERT needs a scheduled run folder"):
        model_spec("x", f"{run / 'experts' / 'calm'}#calm")
    # Faded over 0.5-1 m/s, the calm expert leaves the magnets to the passive suspension (and
    # the shield) once the estimate passes 1 m/s: on a windy crossing it exerts a fraction of
    # the force it exerts unfaded.
    from agents.benchmark import benchmark, make_scenario
    from maglev_env.physics.simulate import SimulationConfig

    record["experts"][0]["fade_ms"] = [0.5, 1.0]
    (run / SCHEDULE_FILE).write_text(yaml.safe_dump(record, sort_keys=False))
    specs = parse_controllers(f"faded={run}#calm,unfaded={policy}#calm")
    short = SimulationConfig(approach_m=150.0, exit_m=10.0)
    result = benchmark(
        specs, [make_scenario("ground", 100.0, 10.0)], episodes=1, env_kwargs={"simulation": short}
    )
    force = {r["controller"]: r["control_force_rms"] for r in result.rows}
    assert force["faded"] < 0.5 * force["unfaded"], force
