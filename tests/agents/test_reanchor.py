"""agents.reanchor: a scheduled run takes a plan's anchors, its experts untouched."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path
from typing import Any

import yaml

from agents.reanchor import main
from agents.runfolder import read_schedule
from agents.scheduled import SCHEDULE_FILE

ROOT = Path(__file__).resolve().parents[2]


def _run(folder: Path, anchors: list[float]) -> None:
    names = ["calm", "light", "moderate", "strong"]
    experts = [
        {"name": n, "anchor_ms": a, "path": f"experts/{n}"}
        for n, a in zip(names, anchors, strict=True)
    ]
    folder.mkdir(parents=True)
    record = {"format": 1, "seed": 0, "schedule": {"anchors_ms": anchors, "tau_s": 1.0}}
    record["experts"] = experts
    (folder / SCHEDULE_FILE).write_text(yaml.safe_dump(record, sort_keys=False))


def _call(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def test_a_run_takes_the_plans_anchors_and_keeps_its_old_ones(tmp_path: Path) -> None:
    run = tmp_path / "run"
    _run(run, [1.0, 3.5, 9.0, 18.0])
    code, out, _ = _call(str(run), str(ROOT / "agents/schedules/wind4.yml"))
    assert code == 0 and "[1.0, 3.5, 9.0, 18.0] ->" in out
    spec, experts, record = read_schedule(run)
    plan = yaml.safe_load((ROOT / "agents/schedules/wind4.yml").read_text())
    assert spec.anchors_ms == tuple(float(e["anchor_ms"]) for e in plan["experts"])
    assert record["schedule"]["anchors_ms"] == list(spec.anchors_ms)
    assert record["reanchored_from"][0]["anchors_ms"] == [1.0, 3.5, 9.0, 18.0]
    assert [name for name, _ in experts] == ["calm", "light", "moderate", "strong"]
    assert record["seed"] == 0  # the rest of the record is kept


def test_experts_that_do_not_match_the_plan_are_refused(tmp_path: Path) -> None:
    run = tmp_path / "run"
    _run(run, [1.0, 3.5, 9.0, 18.0])
    before = (run / SCHEDULE_FILE).read_text()
    code, _, err = _call(str(run), str(ROOT / "agents/schedules/wind.yml"))
    assert code == 2 and "do not match the plan's ['calm', 'windy']" in err
    assert len(err.strip().splitlines()) == 1
    assert (run / SCHEDULE_FILE).read_text() == before


def test_anchors_that_would_not_increase_in_the_runs_order_are_refused(tmp_path: Path) -> None:
    run = tmp_path / "run"
    _run(run, [1.0, 3.5, 9.0, 18.0])
    plan: dict[str, Any] = yaml.safe_load((ROOT / "agents/schedules/wind4.yml").read_text())
    plan["config"] = str(ROOT / plan["config"])
    # The same experts, anchors given so that the run's order (calm, light, ...) decreases.
    for expert, anchor in zip(plan["experts"], [20.0, 10.0, 5.0, 1.0], strict=True):
        expert["anchor_ms"] = anchor
    plan["experts"] = plan["experts"][::-1]
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(plan))
    before = (run / SCHEDULE_FILE).read_text()
    code, _, err = _call(str(run), str(path))
    assert code == 2 and "anchors" in err
    assert (run / SCHEDULE_FILE).read_text() == before


def test_a_missing_run_or_plan_is_one_line(tmp_path: Path) -> None:
    code, _, err = _call(str(tmp_path / "none"), str(ROOT / "agents/schedules/wind4.yml"))
    assert code == 2 and "has no schedule.yml" in err
    run = tmp_path / "run"
    _run(run, [1.0, 3.5, 9.0, 18.0])
    code, _, err = _call(str(run), str(tmp_path / "no_plan.yml"))
    assert code == 2 and "no_plan.yml" in err and len(err.strip().splitlines()) == 1


def test_a_run_takes_the_plans_fades_and_speed_gates_and_keeps_its_old_ones(
    tmp_path: Path,
) -> None:
    run = tmp_path / "run"
    _run(run, [0.0, 1.5, 5.0, 18.0])
    plan: dict[str, Any] = yaml.safe_load((ROOT / "agents/schedules/wind4.yml").read_text())
    plan["config"] = str(ROOT / plan["config"])
    plan["experts"][0]["fade_ms"] = [8.0, 14.0]
    plan["experts"][3]["speed_gate_kmh"] = [80.0, 100.0]
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(plan))
    assert _call(str(run), str(path))[0] == 0
    spec, _, record = read_schedule(run)
    assert spec.fades_ms == ((8.0, 14.0), None, None, None)
    assert spec.speed_gates_kmh == (None, None, None, (80.0, 100.0))
    assert record["experts"][3]["speed_gate_kmh"] == [80.0, 100.0]
    del plan["experts"][3]["speed_gate_kmh"]  # a plan without the gate takes it away
    path.write_text(yaml.safe_dump(plan))
    assert _call(str(run), str(path))[0] == 0
    spec, _, record = read_schedule(run)
    assert spec.speed_gates_kmh is None and "speed_gate_kmh" not in record["experts"][3]
    assert record["reanchored_from"][-1]["speed_gates_kmh"] == [None, None, None, [80.0, 100.0]]


def test_a_run_takes_the_plans_run_with(tmp_path: Path) -> None:
    run = tmp_path / "run"
    _run(run, [1.0, 3.5, 9.0, 18.0])
    plan = yaml.safe_load((ROOT / "agents/schedules/wind4.yml").read_text())
    plan["config"] = str(ROOT / plan["config"])
    plan["run_with"] = {"estimator_settle_s": 10.0}
    path = tmp_path / "plan.yml"
    path.write_text(yaml.safe_dump(plan))
    assert _call(str(run), str(path))[0] == 0
    _, _, record = read_schedule(run)
    assert record["run_with"] == {"estimator_settle_s": 10.0}
    assert record["reanchored_from"][0]["run_with"] is None  # it had none
    # A record's run_with is checked as a plan's is.
    record["run_with"] = {"estimator_settle_s": -1.0}
    (run / SCHEDULE_FILE).write_text(yaml.safe_dump(record, sort_keys=False))
    code, _, err = _call(str(run), str(path))
    assert code == 2 and "estimator_settle_s must be a number in [0, 600]" in err
