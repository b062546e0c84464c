"""The main job's learned controllers are never louder than passive anywhere in their envelope.

A coarse grid over the envelope the main job is made for (60-140 km/h, 0-25 m/s, ground and
bridge), one held-out crossing each: the published main-job policy's blend and each of its
experts alone as the schedule runs it (on its route, with its fade above its training winds,
behind its shield), must have a Wk-RMS no higher than the passive vehicle's, each as the main
job runs it (its schedule's ``run_with``: the estimate's filter settled on the first frame, for
passive too). Slow (some 5 minutes):
``pytest -m slow tests/agents/test_robustness.py``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from agents.benchmark import benchmark, draw_grid, make_scenario, parse_controllers
from agents.runfolder import read_schedule

ROOT = Path(__file__).resolve().parents[2]
MAIN_JOB_POLICY = ROOT / "agents" / "pretrained" / "ppo_wind4_route_seed0"
SPEEDS_KMH = (60.0, 100.0, 140.0)
WINDS_MS = (0.0, 3.0, 8.0, 15.0, 25.0)
CASES = ("ground", "bridge")


def _coarse_grid(case: str | None = None) -> list:
    return [
        make_scenario(c, v, u)
        for c in CASES
        if case in (None, c)
        for v in SPEEDS_KMH
        for u in WINDS_MS
    ]


def _learned_specs(case: str) -> str:
    """The blend and each expert that acts on ``case``'s route (a route schedule's experts
    ride only their own route)."""
    spec, runs, _ = read_schedule(MAIN_JOB_POLICY)
    own = spec.experts_for(case == "bridge")
    # Each expert alone as the schedule runs it: on its route, with its fade and its shield.
    alone = (f"{runs[i][0]}={MAIN_JOB_POLICY}#{runs[i][0]}" for i in own)
    return ",".join([f"blend={MAIN_JOB_POLICY}", *alone])


def test_the_coarse_grid_spans_the_envelope() -> None:
    grid = _coarse_grid()
    assert len(grid) == 30 and len(set(grid)) == 30
    assert {sc.case for sc in grid} == set(CASES)
    assert sum(len(_coarse_grid(case)) for case in CASES) == 30
    assert draw_grid(1, 0)[0].speed_kmh[0] >= SPEEDS_KMH[0]  # the same envelope as --grid


def test_the_published_main_job_runs_as_its_plan_says() -> None:
    # Its crossings start with the estimate settled (run_with), as the plan's: the envelope
    # test below rides it so.
    from agents.scheduled import load_plan

    _, _, record = read_schedule(MAIN_JOB_POLICY)
    plan = load_plan(ROOT / "agents" / "schedules" / "wind4_route.yml")
    assert record["run_with"] == plan.run_with == {"estimator_settle_s": 10.0}


@pytest.mark.slow
def test_no_learned_controller_of_the_main_job_is_louder_than_passive(tmp_path: Path) -> None:
    louder = []
    for case in CASES:
        specs = parse_controllers("passive," + _learned_specs(case))
        result = benchmark(specs, _coarse_grid(case), episodes=1, out=None, figures=False)
        assert not result.unavailable, result.unavailable
        wk = {(r["scenario"], r["controller"]): r["cabin_vertical_awk"] for r in result.rows}
        louder += sorted(
            (sc, name, value, wk[(sc, "passive")])
            for (sc, name), value in wk.items()
            if name != "passive" and value > wk[(sc, "passive")]
        )
    assert not louder, louder
