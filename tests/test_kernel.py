"""The compiled control-step kernel against the numpy path it replaces."""

from __future__ import annotations

import numpy as np
import pytest

from maglev_env.engine import CrossingEngine, kernel_available
from maglev_env.simulate import SimulationConfig

pytestmark = pytest.mark.skipif(not kernel_available(), reason="numba is not installed")


@pytest.mark.parametrize("on_bridge", [True, False])
@pytest.mark.parametrize("include_rate", [False, True])
def test_kernel_equals_numpy_path(on_bridge: bool, include_rate: bool) -> None:
    cfg = SimulationConfig(include_irregularity_rate=include_rate)
    engines = [CrossingEngine(cfg, on_bridge, batch_size=3) for _ in range(2)]
    scenarios = [(100.0, 20.0, 0.0), (60.0, 0.0, 1.0), (140.0, 30.0, 0.5)]
    for engine in engines:
        for i, (v, u, load) in enumerate(scenarios):
            engine.reset_member(i, v, u, load, np.random.default_rng(40 + i))
    rng = np.random.default_rng(0)
    ref, fast = engines
    for _ in range(300):  # 3 s: the 100 km/h member reaches the bridge deck from x = -100 m
        control = rng.uniform(-5e3, 5e3, (3, 12))
        inp_ref = ref.step_many(control, 5, use_kernel=False)
        inp_fast = fast.step_many(control, 5, use_kernel=True)
    # Displacements to round-off of the largest; accelerations carry a0 = 1/(beta dt^2) = 1e6
    # times the displacement round-off (Newmark), so they get a scale-relative bound.
    scale = np.abs(ref.state.u).max()
    np.testing.assert_allclose(fast.state.u, ref.state.u, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(
        fast.state.v, ref.state.v, rtol=0, atol=1e-9 * np.abs(ref.state.v).max()
    )
    np.testing.assert_allclose(
        fast.state.a, ref.state.a, rtol=0, atol=1e-7 * np.abs(ref.state.a).max()
    )
    np.testing.assert_array_equal(fast.t, ref.t)
    np.testing.assert_array_equal(fast.steps, ref.steps)
    for key in ("phi", "irregularity", "irregularity_rate", "wind_u"):
        np.testing.assert_allclose(inp_fast[key], inp_ref[key], rtol=1e-12, atol=1e-15)
    assert np.abs(ref.state.u).max() > 0


@pytest.mark.parametrize("case", ["bridge-wind", "ground-wind"])
def test_recorded_crossing_equals_numpy_crossing(case: str) -> None:
    from maglev_env.simulate import Crossing, Scenario

    results = []
    for use_kernel in (False, True):
        crossing = Crossing(Scenario(case, 140.0, 20.0, seed=5))
        crossing.engine.use_kernel = use_kernel
        results.append(crossing.run())
    ref, fast = results
    # Same arithmetic in another order: round-off, amplified by a0 = 1e6 in the accelerations.
    for key in (
        "q_vehicle",
        "q_bridge",
        "gap",
        "z_guideway",
        "y_guideway",
        "r_vertical",
        "wind_u_vehicle",
        "v_vehicle",
    ):
        x, y = getattr(ref, key), getattr(fast, key)
        if x.size == 0:  # no bridge modes on the ground
            continue
        np.testing.assert_allclose(
            y, x, rtol=0, atol=max(1e-9 * np.abs(x).max(), 1e-15), err_msg=key
        )
    np.testing.assert_allclose(
        fast.a_vehicle, ref.a_vehicle, rtol=0, atol=1e-7 * np.abs(ref.a_vehicle).max()
    )
    dmf_ref, dmf_fast = ref.summary()["dmf_midspan"], fast.summary()["dmf_midspan"]
    if dmf_ref is None:
        assert dmf_fast is None
    else:
        assert dmf_fast == pytest.approx(dmf_ref, rel=1e-9)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"on_bridge": True, "history": 3},
        {"on_bridge": True, "control": "heave+guidance", "observation": "full", "wind_speed": 10.0},
        {"on_bridge": False, "wind_speed": 25.0},
    ],
)
def test_compiled_task_step_equals_numpy_task_step(kwargs: dict) -> None:
    from maglev_env.task import SuspensionTask, TaskConfig

    config = TaskConfig(**kwargs)
    tasks = [SuspensionTask(config, batch_size=2) for _ in range(2)]
    ref, fast = tasks
    ref.use_kernel = False
    rngs = [[np.random.default_rng(s) for s in (3, 4)] for _ in range(2)]
    for task, gens in zip(tasks, rngs, strict=True):
        for i in range(2):
            task.reset_member(i, gens[i], {"speed_kmh": 140.0 - 40.0 * i})
    rng = np.random.default_rng(9)
    for _ in range(400):
        action = rng.uniform(-1.2, 1.2, (2, config.n_actions))
        out_ref = ref.step(action, rngs[0], np.ones(2, bool))
        out_fast = fast.step(action, rngs[1], np.ones(2, bool))
        np.testing.assert_allclose(out_fast[0], out_ref[0], rtol=1e-12, atol=1e-12)
        assert out_fast[1].keys() == out_ref[1].keys()
        for key in out_ref[1]:
            np.testing.assert_allclose(out_fast[1][key], out_ref[1][key], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(out_fast[2], out_ref[2])
        np.testing.assert_array_equal(out_fast[3], out_ref[3])
        np.testing.assert_allclose(fast.last_gap_max, ref.last_gap_max, rtol=1e-12)
        np.testing.assert_array_equal(fast.control_steps, ref.control_steps)
        if out_ref[2].any():
            break
    assert np.abs(out_ref[1]["reward_comfort"]).max() > 0


def test_parallel_kernel_equals_serial_kernel_to_the_bit() -> None:
    from maglev_env import _kernel

    engines = [CrossingEngine(SimulationConfig(), True, batch_size=9) for _ in range(2)]
    for engine in engines:
        for i in range(9):
            engine.reset_member(i, 60.0 + 10.0 * i, 3.0 * i, 0.1 * i, np.random.default_rng(i))
    rng = np.random.default_rng(1)
    for _ in range(50):
        control = rng.uniform(-5e3, 5e3, (9, 12))
        outs = []
        for k, engine in enumerate(engines):
            b, n, npr = 9, engine.system.n_bridge, engine.system.n_primary
            out = [np.empty((b, npr, n))] + [np.empty((b, npr)) for _ in range(2)]
            out += [np.empty(b), np.empty((b, npr)), np.empty((b, npr))]
            args = (5, *engine._kernel_args(control), *out)
            if k == 0:
                _kernel.control_step(*args)
            else:
                _kernel.control_step_parallel(4, *args)
            outs.append(out)
        for x, y in zip(*outs, strict=True):
            np.testing.assert_array_equal(x, y)
    ref, par = engines
    np.testing.assert_array_equal(par.state.u, ref.state.u)
    np.testing.assert_array_equal(par.state.a, ref.state.a)
    assert np.abs(ref.state.u).max() > 0


def test_threaded_task_step_equals_numpy_task_step() -> None:
    from maglev_env import _kernel
    from maglev_env.task import SuspensionTask, TaskConfig

    b = _kernel.PARALLEL_MIN_BATCH
    config = TaskConfig(speed_kmh=(60.0, 140.0), wind_speed=(0.0, 25.0))
    tasks = [SuspensionTask(config, batch_size=b) for _ in range(2)]
    ref, fast = tasks
    ref.use_kernel = False
    rngs = [[np.random.default_rng(s) for s in range(b)] for _ in range(2)]
    for task, gens in zip(tasks, rngs, strict=True):
        for i in range(b):
            task.reset_member(i, gens[i])
    rng = np.random.default_rng(2)
    for _ in range(20):
        action = rng.uniform(-1.0, 1.0, (b, 6))
        out_ref = ref.step(action, rngs[0], np.ones(b, bool))
        out_fast = fast.step(action, rngs[1], np.ones(b, bool))
        np.testing.assert_allclose(out_fast[0], out_ref[0], rtol=1e-12, atol=1e-12)
        for key in out_ref[1]:
            np.testing.assert_allclose(out_fast[1][key], out_ref[1][key], rtol=1e-12, atol=1e-15)
