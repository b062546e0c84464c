"""Scheduled runs (agents.scheduled): plans, schedule records in run folders, train.py's
scheduled training and the benchmark of its result."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
import yaml

from agents.scheduled import SCHEDULE_FILE, load_plan, read_schedule
from tests.plans import wind_plan

ROOT = Path(__file__).resolve().parents[2]


def test_the_main_job_plan_loads() -> None:
    plan = load_plan(ROOT / "agents/schedules/wind.yml")
    assert [e.name for e in plan.experts] == ["calm", "windy"]
    assert plan.schedule.anchors_ms == (2.0, 5.0)
    assert plan.env_id == "MaglevGround-v1"


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"experts": [{"name": "calm", "anchor_ms": 2.0}]}, "at least two"),
        (
            {"experts": [{"name": "a", "anchor_ms": 5.0}, {"name": "b", "anchor_ms": 2.0}]},
            "increase strictly",
        ),
        (
            {"experts": [{"name": "a", "anchor_ms": 0.0}, {"name": "a", "anchor_ms": 2.0}]},
            "names must differ",
        ),
        (
            {"experts": [{"name": "../a", "anchor_ms": 0.0}, {"name": "b", "anchor_ms": 2.0}]},
            "must be an identifier",
        ),
        ({"seeds": [0, 1]}, "unknown key"),
        ({"total_timesteps": 0}, "total_timesteps must be an integer >= 1"),
        ({"set": ["env_kwargs.wind_speed"]}, "set must be a mapping"),
        ({"run_with": {"wind_speed": 3.0}}, r"run_with: unknown key\(s\) \['wind_speed'\]"),
        (
            {"run_with": {"estimator_settle_s": 601}},
            r"estimator_settle_s must be a number in \[0, 600\]",
        ),
        ({"run_with": 10.0}, "run_with must be a mapping"),
    ],
)
def test_bad_plans_name_the_key(tmp_path: Path, changes: dict[str, Any], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        load_plan(wind_plan(tmp_path, **changes))


def test_a_plans_set_is_every_experts_before_its_own(tmp_path: Path) -> None:
    from agents.scheduled import expert_args
    from agents.training.config import TrainArgs

    common = {"env_kwargs.estimator_settle_s": 10.0, "env_kwargs.w_gap": 0.02}
    plan = load_plan(wind_plan(tmp_path, set=common))
    windy = plan.experts[1]
    plan = replace(
        plan,
        experts=(
            plan.experts[0],
            replace(windy, overrides={**windy.overrides, "env_kwargs.w_gap": 0.05}),
        ),
    )
    base = TrainArgs(overrides={"env_kwargs.w_gap": 0.03, "n_epochs": 3})  # the command line's
    calm, windy_args = (expert_args(plan, e, base, tmp_path) for e in plan.experts)
    for args in (calm, windy_args):
        assert args.overrides["env_kwargs.estimator_settle_s"] == 10.0
        assert args.overrides["n_epochs"] == 3
    assert calm.overrides["env_kwargs.w_gap"] == 0.02  # the plan's over the command line's
    assert windy_args.overrides["env_kwargs.w_gap"] == 0.05  # the expert's over the plan's


def test_an_expert_may_train_with_its_own_algorithm_file_and_steps(tmp_path: Path) -> None:
    from agents.scheduled import expert_args
    from agents.training.config import TrainArgs, resolve

    data = yaml.safe_load(wind_plan(tmp_path).read_text())
    data["total_timesteps"] = 5000
    data["experts"][1].update(algo="ars", total_timesteps=7000)
    path = tmp_path / "own.yml"
    path.write_text(yaml.safe_dump(data))
    plan = load_plan(path)
    calm, windy = (expert_args(plan, e, TrainArgs(), tmp_path) for e in plan.experts)
    assert (calm.algo, calm.config, calm.total_timesteps) == ("ppo", plan.config, 5000)
    # Its own algorithm and no file of its own: that algorithm's default file, not the plan's.
    assert (windy.algo, windy.config, windy.total_timesteps) == ("ars", None, 7000)
    assert resolve(windy)["hyperparams"]["n_delta"] == 32
    # The command line's --total-timesteps comes before both.
    assert (
        expert_args(plan, plan.experts[1], TrainArgs(total_timesteps=300), tmp_path).total_timesteps
        == 300
    )
    for item, match in (
        ({"algo": 3}, r"experts\[1\].algo must be a string"),
        ({"config": ["a.yml"]}, r"experts\[1\].config must be a path"),
        ({"total_timesteps": 0}, r"experts\[1\].total_timesteps must be an integer >= 1"),
    ):
        bad = yaml.safe_load(wind_plan(tmp_path).read_text())
        bad["experts"][1].update(item)
        path.write_text(yaml.safe_dump(bad))
        with pytest.raises(ValueError, match=match):
            load_plan(path)


@pytest.mark.parametrize(
    ("plan_file", "sky_speeds"),
    [("wind4_route.yml", [60.0, 100.0]), ("wind4_route_ars.yml", [60.0, 140.0])],
)
def test_the_ars_route_plans_train_their_bridge_experts_by_ars(
    tmp_path: Path, plan_file: str, sky_speeds: list[float]
) -> None:
    # The main job (route14) and route13: both bridge experts by ARS, the skyhook residual
    # of the main job at the speeds its gate lets it act (60-100 km/h).
    pytest.importorskip("sb3_contrib")
    from agents.scheduled import check_plan
    from agents.training.config import TrainArgs, resolve

    plan = load_plan(ROOT / "agents/schedules" / plan_file)
    args = {a.out.name: a for a in check_plan(plan, TrainArgs(seed=0), tmp_path)}
    for name, base in (("bridge", "lqg-scheduled"), ("sky", "skyhook")):
        cfg = resolve(args[name])
        assert (cfg["algo"], cfg["env_id"], cfg["base"]) == ("ars", "MaglevBridge-v1", base)
        assert cfg["total_timesteps"] == 9_600_000 and cfg["shield"] is None
        assert cfg["env_kwargs"]["deck_observer"] is True
    sky = resolve(args["sky"])
    assert sky["env_kwargs"]["speed_kmh"] == sky["eval_env_kwargs"]["speed_kmh"] == sky_speeds
    assert resolve(args["bridge"])["env_kwargs"]["speed_kmh"] == [60.0, 140.0]
    # The ground experts are those of the PPO route plan (route10).
    ppo = load_plan(ROOT / "agents/schedules/wind4_route_ppo.yml")
    ground = [e for e in plan.experts if e.route == "ground"]
    assert ground == [e for e in ppo.experts if e.route == "ground"]


def test_the_workers_take_the_longest_trainings_first(tmp_path: Path) -> None:
    # The main job's two 9.6M-step bridge trainings go first, then the 3M-step ones in plan order.
    from agents.scheduled import _all_args, _longest_first
    from agents.training.config import TrainArgs

    plan = load_plan(ROOT / "agents/schedules/wind4_route.yml")
    args = _all_args(plan, TrainArgs(seed=0), tmp_path)
    ordered = [a.out.name for a in _longest_first(args)]
    assert ordered[:2] == ["bridge", "sky"]
    assert ordered[2:] == [a.out.name for a in args if a.out.name not in ("bridge", "sky")]
    assert sorted(ordered) == sorted(a.out.name for a in args)


def test_a_plans_run_with_goes_into_the_record_and_to_every_controller(tmp_path: Path) -> None:
    from agents.benchmark import parse_controllers

    plan = load_plan(wind_plan(tmp_path, run_with={"estimator_settle_s": 10.0}))
    assert plan.run_with == {"estimator_settle_s": 10.0}
    assert load_plan(wind_plan(tmp_path)).run_with == {}
    # A record with it: the schedule's spec carries it, so its benchmark's crossings start so.
    policy = ROOT / "agents" / "pretrained" / "ppo_wind4_route_seed0"
    run = tmp_path / "run"
    shutil.copytree(policy, run, symlinks=True)
    record = yaml.safe_load((run / SCHEDULE_FILE).read_text())
    record["run_with"] = {"estimator_settle_s": 10.0}
    (run / SCHEDULE_FILE).write_text(yaml.safe_dump(record, sort_keys=False))
    pytest.importorskip("stable_baselines3")
    (spec,) = parse_controllers(f"s={run}")
    assert spec.env_kwargs["estimator_settle_s"] == 10.0


def _record(folder: Path, experts: list[dict[str, Any]]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    record = {"format": 1, "schedule": {"tau_s": 1.0}, "experts": experts}
    (folder / SCHEDULE_FILE).write_text(yaml.safe_dump(record))


def test_a_schedule_record_keeps_its_experts_inside_its_folder(tmp_path: Path) -> None:
    good = [
        {"name": "calm", "anchor_ms": 2.0, "path": "experts/calm"},
        {"name": "windy", "anchor_ms": 5.0, "path": "experts/windy"},
    ]
    _record(tmp_path / "ok", good)
    spec, runs, _ = read_schedule(tmp_path / "ok")
    assert spec.anchors_ms == (2.0, 5.0)
    assert runs == [
        ("calm", tmp_path / "ok/experts/calm"),
        ("windy", tmp_path / "ok/experts/windy"),
    ]
    for bad_path in ("../elsewhere", "/tmp/elsewhere"):
        bad = [good[0], {**good[1], "path": bad_path}]
        _record(tmp_path / "bad", bad)
        with pytest.raises(ValueError, match="must lie inside"):
            read_schedule(tmp_path / "bad")
    with pytest.raises(ValueError, match=r"has no schedule\.yml"):
        read_schedule(tmp_path / "none")


def test_train_py_refuses_what_the_plan_sets(capsys: pytest.CaptureFixture[str]) -> None:
    from train import main as train_main

    plan = str(ROOT / "agents/schedules/wind.yml")
    for extra, match in (
        (["--env-id", "MaglevBridge-v1"], "--env-id is set by the plan"),
        (["--algo", "sac"], "--algo is set by the plan"),
        (["--jobs", "0"], "--jobs must be >= 1"),
    ):
        assert train_main(["--schedule", plan, *extra]) == 2
        assert match in capsys.readouterr().err


def test_a_scheduled_run_trains_its_experts_and_runs_as_its_calm_expert_in_calm_air(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("stable_baselines3")
    from agents.benchmark import benchmark, make_scenario, parse_controllers
    from agents.training import trainer
    from maglev_env.fileio import read_marker
    from maglev_env.physics.params import PaperBridgeParams
    from maglev_env.physics.simulate import SimulationConfig
    from train import main as train_main

    monkeypatch.setattr(trainer, "set_threads", lambda n: {})  # leave this process's threads
    out = tmp_path / "scheduled"
    plan = wind_plan(tmp_path)
    argv = ["--schedule", str(plan), "--total-timesteps", "300", "--n-envs", "2"]
    argv += ["--no-benchmark", "--no-progress", "--jobs", "1", "--seed", "4", "--out", str(out)]
    assert train_main(argv) == 0, capsys.readouterr().err
    marker = read_marker(out)
    assert marker is not None and marker["kind"] == "scheduled"
    record = yaml.safe_load((out / SCHEDULE_FILE).read_text())
    assert record["seed"] == 4 and record["command_line"]["total_timesteps"] == 300
    for name, wind in (("calm", 0.0), ("windy", [0.0, 25.0])):
        cfg = yaml.safe_load((out / "experts" / name / "config.yml").read_text())
        assert cfg["env_kwargs"]["wind_speed"] == wind
        assert cfg["env_kwargs"]["observation"] == "estimate"
        assert cfg["shield"]["guard"] == "lqg" and cfg["seed"] == 4
    # A second run into the same folder is refused; with --overwrite a bad value is refused
    # before anything of the folder is touched.
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert train_main(argv) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert train_main([*argv, "--overwrite", "--set", "n_epochs=abc"]) == 2
    assert "n_epochs must be an integer" in capsys.readouterr().err
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before

    # In calm air the blend is the calm expert alone (behind the same shield): one crossing.
    short = SimulationConfig(
        approach_m=10.0, exit_m=10.0, bridge=PaperBridgeParams(side_span_m=10.0, main_span_m=20.0)
    )
    specs = parse_controllers(f"sched={out},calm={out / 'experts' / 'calm'}")
    assert "blended by the estimated mean crosswind" in specs[0].description
    result = benchmark(
        specs,
        [make_scenario("ground", 150.0, 0.0), make_scenario("ground", 150.0, 20.0)],
        episodes=1,
        env_kwargs={"simulation": short},
    )
    rows = {(r["controller"], r["scenario"]): r for r in result.rows}
    calm, windy = ("ground:150:0", "ground:150:20")
    for key in ("cabin_vertical_awk", "control_force_rms"):
        assert rows["sched", calm][key] == rows["calm", calm][key]
    assert rows["sched", calm]["control_force_rms"] > 0.0
    # In wind the windy expert takes over.
    assert rows["sched", windy]["control_force_rms"] != rows["calm", windy]["control_force_rms"]
