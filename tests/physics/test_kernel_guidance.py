"""The compiled step with the guidance magnet pairs (``EMSSuspensionParams(guidance_magnets=
True)``) against the numpy path: the magnet stage bit for bit on the same inputs (the guidance
magnets' columns with their own constants), whole steps to the round-off of the Newmark step's
sums, a recorded crossing, and the compiled forms against each other bit for bit: serial and
parallel chunks, and the structure-of-arrays step against the scalar loop."""

from __future__ import annotations

import numpy as np
import pytest

from maglev_env.physics import _kernel
from maglev_env.physics import _stages as st
from maglev_env.physics.engine import CrossingEngine, kernel_available
from maglev_env.physics.levitation import MAGNET_ROWS, EMSSuspensionParams
from maglev_env.physics.simulate import Crossing, Scenario, SimulationConfig

needs_numba = pytest.mark.skipif(not kernel_available(), reason="numba is not installed")

GUIDED = SimulationConfig(suspension="ems", ems=EMSSuspensionParams(guidance_magnets=True))
SCENARIOS = [(100.0, 20.0, 0.0), (60.0, 10.0, 1.0), (140.0, 15.0, 0.5)]


def _engines(cfg: SimulationConfig, on_bridge: bool, batch: int = 3) -> list[CrossingEngine]:
    engines = [CrossingEngine(cfg, on_bridge, batch_size=batch) for _ in range(2)]
    for engine in engines:
        for i in range(batch):
            v, u, load = SCENARIOS[i % 3]
            engine.reset_member(i, v + 2.0 * i, u, load, np.random.default_rng(40 + i))
    return engines


def _scaled(x: np.ndarray, y: np.ndarray, tol: float, name: str) -> None:
    np.testing.assert_allclose(x, y, rtol=0, atol=tol * np.abs(y).max(), err_msg=name)


@needs_numba
@pytest.mark.parametrize(
    ("on_bridge", "wind", "include_rate"), [(True, 15.0, False), (False, 25.0, True)]
)
def test_guidance_stage_equals_numpy_magnets_to_the_bit(
    on_bridge: bool, wind: float, include_rate: bool
) -> None:
    # As test_kernel_ems.py for the vertical magnets: on the numpy path, at each physics step
    # the signals MagnetBank.advance receives (every column: the vertical magnets, then the
    # left and the right guidance magnets in their own gaps' coordinates) are handed to the
    # compiled stage's arithmetic with each column's constants, on a copy of the table, which
    # must stay equal to the numpy bank's to the bit.
    cfg = SimulationConfig(
        suspension="ems",
        include_irregularity_rate=include_rate,
        ems=EMSSuspensionParams(guidance_magnets=True),
    )
    engine = CrossingEngine(cfg, on_bridge, batch_size=2)
    for i, (v, load) in enumerate([(140.0, 0.0), (100.0, 1.0)]):
        engine.reset_member(i, v, wind, load, np.random.default_rng(7 + i))
    bank = engine.magnets
    assert bank is not None and bank.table.shape[2] == 18
    table = bank.table.copy()
    rows = {name: k for k, name in enumerate(MAGNET_ROWS)}
    vertical, guidance = engine._ems_constants(), engine._guidance_constants()
    assert guidance[0] != vertical[0] and guidance[2] != vertical[2]  # k and K_c differ
    n_coil = cfg.ems.coil_substeps
    h = engine.dt / n_coil
    numpy_advance = bank.advance
    steps = [0]
    seen: list[np.ndarray] = []

    def both(
        gap: np.ndarray,
        rate: np.ndarray,
        rough: np.ndarray,
        acc: np.ndarray,
        mod: np.ndarray | None,
    ) -> None:
        numpy_advance(gap, rate, rough, acc, mod)
        t = {name: table[k] for name, k in rows.items()}
        mod = np.zeros_like(gap) if mod is None else mod
        ctrl = rate if include_rate else rate - rough
        for b in range(engine.batch):
            for j in range(bank.columns):
                constants = vertical if j < bank.n_magnets else guidance
                k_f, g0, floor = constants[0], constants[5], constants[6]
                cur, q = st.coil_substeps(
                    *(t[name][b, j] for name in ("current", "integral", "signal_gap")),
                    gap[b, j],
                    t["signal_rate"][b, j],
                    ctrl[b, j],
                    t["signal_acc"][b, j],
                    acc[b, j],
                    t["signal_gap_rate"][b, j],
                    rate[b, j],
                    t["i0"][b, j] + mod[b, j],
                    *(t[name][b, j] for name in ("gap_gain", "rate_gain", "int_gain")),
                    t["acc_gain"][b, j],
                    h,
                    n_coil,
                    *constants,
                )
                t["current"][b, j], t["integral"][b, j] = cur, q
                t["remainder"][b, j] = st.magnet_remainder(
                    cur,
                    gap[b, j],
                    rate[b, j],
                    rough[b, j],
                    *(t[name][b, j] for name in ("kv", "cv", "cr", "load")),
                    k_f,
                    g0,
                    floor,
                )
        for name, signal in zip(MAGNET_ROWS[-4:], (gap, ctrl, acc, rate), strict=True):
            t[name][...] = signal
        np.testing.assert_array_equal(table, bank.table, err_msg=f"step {steps[0]}")
        steps[0] += 1
        seen.append(bank.guidance_current.copy())

    bank.advance = both  # type: ignore[method-assign]
    rng = np.random.default_rng(2)
    for _ in range(60):
        modulation = rng.uniform(-3.0, 3.0, (2, 6))
        control = np.zeros((2, 12))
        control[:, 6:] = rng.uniform(-3e3, 3e3, (2, 6))  # lateral forces exercise the pairs
        engine.step_many(control, 5, use_kernel=False, current_modulation=modulation)
    assert steps[0] == 300
    currents = np.array(seen)
    assert np.ptp(currents) > 5.0  # amperes: the guidance coils were exercised


@needs_numba
@pytest.mark.parametrize("on_bridge", [True, False])
@pytest.mark.parametrize("include_rate", [False, True])
def test_kernel_with_guidance_equals_numpy_path(on_bridge: bool, include_rate: bool) -> None:
    cfg = SimulationConfig(
        suspension="ems",
        include_irregularity_rate=include_rate,
        ems=EMSSuspensionParams(guidance_magnets=True),
    )
    ref, fast = _engines(cfg, on_bridge)
    assert fast.use_kernel and fast.guidance
    rng = np.random.default_rng(0)
    for _ in range(300):  # 3 s: the 100 km/h member reaches the deck from x = -100 m
        control = rng.uniform(-3e3, 3e3, (3, 12))
        control[:, :6] = 0.0  # the heave acts through the current references
        modulation = rng.uniform(-2.0, 2.0, (3, 6))
        inp_ref = ref.step_many(control, 5, use_kernel=False, current_modulation=modulation)
        inp_fast = fast.step_many(control, 5, use_kernel=True, current_modulation=modulation)
    # Round-off of the Newmark step's sums in another order, as on the linear path.
    _scaled(fast.state.u, ref.state.u, 1e-10, "u")
    _scaled(fast.state.v, ref.state.v, 1e-9, "v")
    _scaled(fast.state.a, ref.state.a, 1e-7, "a")
    assert ref.magnets is not None and fast.magnets is not None
    np.testing.assert_allclose(fast.magnets.current, ref.magnets.current, rtol=1e-10)
    np.testing.assert_allclose(
        fast.magnets.guidance_current, ref.magnets.guidance_current, rtol=1e-9
    )
    _scaled(fast.magnets.lateral_remainder, ref.magnets.lateral_remainder, 1e-8, "lateral")
    _scaled(fast.magnets.remainder, ref.magnets.remainder, 1e-8, "remainder")
    for key in ("gap", "gap_rate"):
        _scaled(inp_fast[key], inp_ref[key], 1e-9, key)
    assert np.ptp(ref.magnets.guidance_current) > 5.0


@needs_numba
def test_recorded_crossing_with_guidance_equals_numpy_crossing() -> None:
    results = []
    for use_kernel in (False, True):
        crossing = Crossing(Scenario("ground-wind", 100.0, 20.0, seed=3), GUIDED)
        crossing.engine.use_kernel = use_kernel
        results.append(crossing.run())
    ref, fast = results
    for key in ("q_vehicle", "gap", "v_vehicle"):
        _scaled(getattr(fast, key), getattr(ref, key), 1e-9, key)
    assert ref.coil_current is not None and fast.coil_current is not None
    assert fast.coil_current.shape == ref.coil_current.shape == (ref.t.size, 6)
    np.testing.assert_allclose(fast.coil_current, ref.coil_current, rtol=1e-9)
    assert fast.summary()["cabin_lateral_awd"] == pytest.approx(
        ref.summary()["cabin_lateral_awd"], rel=1e-9
    )


def _step_packed(engine: CrossingEngine, step, control, modulation, *lead) -> np.ndarray:
    packed = engine._kernel_packed()
    scratch = np.empty(packed.scratch_size)
    packed.view(scratch, "control")[...] = control
    mod = packed.view(scratch, "modulation")
    mod[...] = 0.0
    mod[:, :6] = modulation
    step(*lead, 5, *packed.arguments(engine, scratch))
    return scratch


@needs_numba
@pytest.mark.parametrize("batch", [9, _kernel.SOA_MIN_MEMBERS + 3])
def test_compiled_forms_with_guidance_agree_to_the_bit(batch: int) -> None:
    # Serial against parallel chunks (9 members); past SOA_MIN_MEMBERS the dispatch
    # (control_step, the structure-of-arrays step) against the scalar loop
    # (control_step_scalar).
    engines = _engines(GUIDED, True, batch)
    rng = np.random.default_rng(1)
    for _ in range(60):
        control = rng.uniform(-3e3, 3e3, (batch, 12))
        modulation = rng.uniform(-2.0, 2.0, (batch, 6))
        if batch < _kernel.SOA_MIN_MEMBERS:
            ref = _step_packed(engines[0], _kernel.control_step, control, modulation)
            out = _step_packed(engines[1], _kernel.control_step_parallel, control, modulation, 4)
        else:
            ref = _step_packed(engines[0], _kernel.control_step_scalar, control, modulation)
            out = _step_packed(engines[1], _kernel.control_step, control, modulation)
        np.testing.assert_array_equal(out, ref)
    for name in ("u", "v", "a"):
        np.testing.assert_array_equal(
            getattr(engines[1].state, name), getattr(engines[0].state, name)
        )
    assert engines[0].magnets is not None and engines[1].magnets is not None
    np.testing.assert_array_equal(engines[1].magnets.table, engines[0].magnets.table)
    assert np.ptp(engines[0].magnets.guidance_current) > 1.0


@needs_numba
@pytest.mark.parametrize(
    ("on_bridge", "kwargs"),
    [
        (True, {}),
        (True, {"include_irregularity_rate": True, "include_convective_rate": True}),
        (False, {"include_irregularity_rate": True}),
    ],
    ids=["bridge", "bridge-rates", "ground"],
)
def test_structure_of_arrays_step_with_guidance_equals_scalar_step_to_the_bit(
    on_bridge: bool, kwargs: dict
) -> None:
    # As test_kernel_ems.py for the vertical magnets: more than one block of SOA_BLOCK lanes,
    # the last one short; members at other speeds, winds (to 25 m/s) and payloads, random
    # current modulations and lateral forces. The magnets' table (the guidance columns
    # included), state, outputs and gap signals to the bit.
    b = _kernel.SOA_BLOCK + 5
    assert b > _kernel.SOA_BLOCK and b % _kernel.SOA_BLOCK
    cfg = SimulationConfig(
        suspension="ems", ems=EMSSuspensionParams(guidance_magnets=True), **kwargs
    )
    engines = [CrossingEngine(cfg, on_bridge, batch_size=b) for _ in range(2)]
    for engine in engines:
        for i in range(b):
            v, u, load = 60.0 + 2.0 * (i % 37), 0.7 * (i % 37), (i % 5) / 4
            engine.reset_member(i, v, u, load, np.random.default_rng(100 + i))
    rng = np.random.default_rng(2)
    for _ in range(200):  # 2 s
        control = rng.uniform(-3e3, 3e3, (b, 12))
        control[:, :6] = 0.0
        modulation = rng.uniform(-3.0, 3.0, (b, 6))
        ref = _step_packed(engines[0], _kernel.control_step_scalar, control, modulation)
        out = _step_packed(engines[1], _kernel.control_step, control, modulation)
        np.testing.assert_array_equal(out, ref)  # outputs and gap signals
    scalar, soa = engines
    for name in ("u", "v", "a"):
        np.testing.assert_array_equal(getattr(soa.state, name), getattr(scalar.state, name))
    np.testing.assert_array_equal(soa.t, scalar.t)
    assert scalar.magnets is not None and soa.magnets is not None
    np.testing.assert_array_equal(soa.magnets.table, scalar.magnets.table)
    assert np.ptp(scalar.magnets.guidance_current) > 5.0


@needs_numba
@pytest.mark.parametrize(
    "kwargs",
    [
        {"on_bridge": True, "control": "heave+guidance", "wind_speed": 15.0},
        {"on_bridge": False, "control": "heave+guidance", "observation": "full", "history": 2},
        {"on_bridge": False, "wind_speed": 20.0, "terminate_on_band_exit": False},
    ],
)
def test_compiled_task_step_with_guidance_equals_numpy_task_step(kwargs: dict) -> None:
    # The guidance actions as the pairs' differential currents, the guidance coil currents in
    # the observation and the lateral band at the guidance magnets' contact, on both paths.
    from maglev_env.task import SuspensionTask, TaskConfig

    config = TaskConfig(suspension="ems", simulation=GUIDED, **kwargs)
    ref, fast = (SuspensionTask(config, batch_size=2) for _ in range(2))
    ref.use_kernel = False
    assert fast.engine.use_kernel and fast.engine.guidance
    rngs = [[np.random.default_rng(s) for s in (3, 4)] for _ in range(2)]
    for task, gens in zip((ref, fast), rngs, strict=True):
        for i in range(2):
            task.reset_member(i, gens[i], {"speed_kmh": 140.0 - 40.0 * i})
    rng = np.random.default_rng(9)
    for _ in range(200):
        action = rng.uniform(-1.2, 1.2, (2, config.n_actions))
        out_ref = ref.step(action, rngs[0], np.ones(2, bool))
        out_fast = fast.step(action, rngs[1], np.ones(2, bool))
        np.testing.assert_allclose(out_fast[0], out_ref[0], rtol=1e-9, atol=1e-10)
        for key in out_ref[1]:
            np.testing.assert_allclose(out_fast[1][key], out_ref[1][key], rtol=1e-9, atol=1e-13)
        np.testing.assert_array_equal(out_fast[2], out_ref[2])
        np.testing.assert_array_equal(out_fast[3], out_ref[3])
        if out_ref[2].any():
            break
    start, stop, scale = ref.observation_layout["guidance_current"]
    assert ref.engine.magnets is not None
    np.testing.assert_allclose(
        out_fast[0][:, -ref.observation_size :][:, start:stop] * scale,
        ref.engine.magnets.guidance_current,
        rtol=1e-6,
    )
    assert np.ptp(ref.engine.magnets.guidance_current) > 1.0
