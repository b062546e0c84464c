"""An expert's speed gate: above a measured speed its share goes to the ungated experts."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from maglev_env.config import TaskConfig
from maglev_env.control.schedule import ScheduledController, ScheduleSpec, WindSchedule
from tests.controllers import Constant, obs_at_wind


@pytest.mark.parametrize(
    ("gates", "match"),
    [
        (((80.0, 100.0),), "one .* per expert \\(2\\)"),
        ((None, (100.0, 80.0)), r"0 <= open_below < shut_above <= 600"),
        ((None, (80.0, 80.0)), r"0 <= open_below < shut_above <= 600"),
        ((None, (-1.0, 80.0)), r"0 <= open_below < shut_above <= 600"),
        ((None, (80.0, float("inf"))), "speed_gates_kmh"),
        ((None, (80.0,)), r"\(open_below, shut_above\)"),
        (((80.0, 100.0), (80.0, 100.0)), "every expert is gated"),
        ([None, None], "speed_gates_kmh must be a tuple"),
    ],
)
def test_bad_gates_name_the_parameter_and_range(gates: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ScheduleSpec((0.0, 5.0), 1.0, None, None, gates)


def test_a_route_needs_an_ungated_expert_and_gates_survive_the_plain_form() -> None:
    routes = ("ground", "bridge", "bridge")
    with pytest.raises(ValueError, match="every expert on the bridge route is gated"):
        ScheduleSpec((0.0, 0.0, 16.0), 1.0, routes, None, (None, (80, 100), (80, 100)))
    spec = ScheduleSpec((0.0, 0.0, 16.0), 1.0, routes, None, (None, None, (80, 100)))
    assert ScheduleSpec.parse(spec.as_dict()) == ScheduleSpec(
        (0.0, 0.0, 16.0), 1.0, routes, None, (None, None, (80.0, 100.0))
    )
    assert spec.for_route(True).speed_gates_kmh == (None, (80, 100))
    assert spec.for_route(False).speed_gates_kmh == (None,)
    with pytest.raises(ValueError, match="speed_gates_kmh must be a list"):
        ScheduleSpec.parse({"anchors_ms": [0.0, 5.0], "speed_gates_kmh": "80-100"})


def test_the_gated_share_goes_to_the_ungated_experts_by_the_wind() -> None:
    # Experts at 0, 10 (gated over 80-100 km/h) and 20 m/s. At 15 m/s the hats are 0 / 0.5 /
    # 0.5; the ungated pair alone blends 0.25 / 0.75 there. Below 80 km/h the hats alone; at
    # 90 km/h half of the gated expert's 0.5 goes to the pair; above 100 km/h all of it.
    spec = ScheduleSpec((0.0, 10.0, 20.0), 1.0, None, None, (None, (80.0, 100.0), None))
    sched = WindSchedule(TaskConfig(observation="estimate"), spec)
    winds = np.full(4, 15.0)
    speeds = np.array([60.0, 80.0, 90.0, 120.0])
    w = sched.weights(winds, speeds)
    np.testing.assert_allclose(
        w,
        [
            [0.0, 0.5, 0.5],
            [0.0, 0.5, 0.5],
            [0.25 * 0.25, 0.25, 0.5 + 0.25 * 0.75],
            [0.5 * 0.25, 0.0, 0.5 + 0.5 * 0.75],
        ],
        atol=1e-12,
    )
    np.testing.assert_allclose(w.sum(axis=1), 1.0, atol=1e-12)
    # Without speeds, or without gates, the hat functions to the bit.
    bare = WindSchedule(TaskConfig(observation="estimate"), ScheduleSpec((0.0, 10.0, 20.0)))
    np.testing.assert_array_equal(sched.weights(winds), bare.weights(winds, speeds))


def test_the_controller_reads_the_measured_speed_for_the_gate() -> None:
    # A route's two bridge experts: +0.8 ungated at 0 m/s, -0.6 at 16 m/s gated over 80-100
    # km/h. In 20 m/s the gated expert acts alone at 60 km/h and not at all at 120 km/h.
    cfg = TaskConfig(observation="estimate", on_bridge=True)
    spec = ScheduleSpec((0.0, 16.0), 1.0, ("bridge", "bridge"), None, (None, (80.0, 100.0)))
    for speed, expected in ((60.0, -0.6), (90.0, 0.5 * 0.8 - 0.5 * 0.6), (120.0, 0.8)):
        sched = WindSchedule(cfg, spec)
        ctrl = ScheduledController([Constant(0.8), Constant(-0.6)], sched)
        np.testing.assert_allclose(ctrl.act(obs_at_wind(sched, 20.0, speed)), expected, atol=2e-3)
