"""An expert's fade: above the winds it was made for, its action falls to zero (passive)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from maglev_env.config import TaskConfig
from maglev_env.control.schedule import ScheduledController, ScheduleSpec, WindSchedule
from tests.controllers import Constant, obs_at_wind


@pytest.mark.parametrize(
    ("fades", "match"),
    [
        (((8.0, 12.0),), "one .* per expert \\(2\\)"),
        (((12.0, 8.0), None), r"0 <= start < end <= 60"),
        (((5.0, 5.0), None), r"0 <= start < end <= 60"),
        (((-1.0, 5.0), None), r"0 <= start < end <= 60"),
        (((5.0, 61.0), None), r"0 <= start < end <= 60"),
        (((5.0,), None), r"\(start, end\)"),
        ((None, (5.0, float("nan"))), "fades_ms"),
        ([None, None], "fades_ms must be a tuple"),
    ],
)
def test_bad_fades_name_the_parameter_and_range(fades: Any, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        ScheduleSpec((0.0, 5.0), 1.0, None, fades)


def test_fades_survive_the_plain_form_and_the_route_split() -> None:
    spec = ScheduleSpec(
        (0.0, 5.0, 0.0), 1.0, ("ground", "ground", "bridge"), ((8, 12), None, (19, 23))
    )
    assert ScheduleSpec.parse(spec.as_dict()) == ScheduleSpec(
        (0.0, 5.0, 0.0), 1.0, ("ground", "ground", "bridge"), ((8.0, 12.0), None, (19.0, 23.0))
    )
    assert spec.as_dict()["fades_ms"] == [[8.0, 12.0], None, [19.0, 23.0]]
    assert spec.for_route(True).fades_ms == ((19, 23),)
    assert spec.for_route(False).fades_ms == ((8, 12), None)
    with pytest.raises(ValueError, match="fades_ms must be a list"):
        ScheduleSpec.parse({"anchors_ms": [0.0, 5.0], "fades_ms": "8-12"})


def test_the_gain_is_one_below_zero_above_and_linear_between() -> None:
    sched = WindSchedule(
        TaskConfig(observation="estimate"), ScheduleSpec((0.0, 5.0), 1.0, None, (None, (8.0, 12.0)))
    )
    winds = np.array([0.0, 8.0, 9.0, 10.0, 11.0, 12.0, 30.0])
    gains = sched.gains(winds)
    np.testing.assert_array_equal(gains[:, 0], 1.0)
    np.testing.assert_allclose(gains[:, 1], [1.0, 1.0, 0.75, 0.5, 0.25, 0.0, 0.0])


def test_a_faded_expert_hands_its_share_to_the_passive_suspension() -> None:
    # One expert alone (a route's one expert) at +0.8, fading over 10-20 m/s: at an estimated
    # 15 m/s it acts at half strength, at 25 m/s not at all; the blend of two does not hand the
    # faded share to the other expert.
    cfg = TaskConfig(observation="estimate")
    alone = ScheduleSpec((0.0,), 1.0, ("bridge",), ((10.0, 20.0),))
    for wind, expected in ((0.0, 0.8), (15.0, 0.4), (25.0, 0.0)):
        sched = WindSchedule(cfg, alone)
        ctrl = ScheduledController([Constant(0.8)], sched)
        np.testing.assert_allclose(ctrl.act(obs_at_wind(sched, wind)), expected, atol=1e-3)
    pair = ScheduleSpec((0.0, 30.0), 1.0, None, ((10.0, 20.0), None))
    sched = WindSchedule(cfg, pair)
    ctrl = ScheduledController([Constant(0.8), Constant(-0.6)], sched)
    # At 15 m/s the hat weights are 0.5 / 0.5; the first expert's half is faded by half.
    np.testing.assert_allclose(ctrl.act(obs_at_wind(sched, 15.0)), 0.5 * 0.4 - 0.5 * 0.6, atol=2e-3)


def _near_the_band(sched: WindSchedule, wind: float, config: TaskConfig) -> np.ndarray:
    """``obs_at_wind`` with one gap at the band's edge, where a shield's guard acts alone."""
    obs = obs_at_wind(sched, wind)
    start, _, scale = sched.layout.slices["gap"]
    obs[start + 3] = -config.gap_limit_m / scale
    return obs


def test_a_shield_guards_only_the_share_its_faded_experts_still_hold() -> None:
    from maglev_env.control.shield import Shield, ShieldedController

    cfg = TaskConfig(observation="estimate", on_bridge=False)
    spec = ScheduleSpec((0.0,), 1.0, ("ground",), ((10.0, 20.0),))
    out, shares, betas = {}, {}, {}
    for wind in (0.0, 15.0, 25.0):
        sched = WindSchedule(cfg, spec)
        inner = ScheduledController([Constant(0.8)], sched)
        ctrl = ShieldedController(inner, Shield(cfg))
        out[wind] = ctrl.act(_near_the_band(sched, wind, cfg))
        shares[wind], betas[wind] = float(inner.active_share[0]), float(ctrl.shield.beta[0])
    assert shares == pytest.approx({0.0: 1.0, 15.0: 0.5, 25.0: 0.0}, abs=2e-3)
    assert betas == pytest.approx({0.0: 1.0, 15.0: 0.5, 25.0: 0.0}, abs=2e-3)
    # Wholly faded: the passive vehicle, not the passive vehicle behind the guard.
    np.testing.assert_array_equal(out[25.0], 0.0)
    assert np.abs(out[0.0]).max() > 0.0 and not np.allclose(out[0.0], 0.8)  # the guard's


def test_without_a_fade_the_shield_keeps_its_whole_authority_to_the_bit() -> None:
    from maglev_env.control.shield import Shield, ShieldedController

    cfg = TaskConfig(observation="estimate", on_bridge=False)
    sched = WindSchedule(cfg, ScheduleSpec((0.0, 5.0), 1.0))
    inner = ScheduledController([Constant(0.8), Constant(-0.3)], sched)
    obs = _near_the_band(sched, 2.7, cfg)
    ctrl = ShieldedController(inner, Shield(cfg))
    applied = ctrl.act(obs)
    assert inner.active_share is not None and inner.active_share[0] == 1.0  # exactly
    plain = Shield(cfg)
    np.testing.assert_array_equal(applied, plain.filter(obs, inner.act(obs)))
