"""The stages of the compiled structure-of-arrays step, each against its numpy counterpart on
the same inputs (the whole steps are compared in test_kernel.py), and the cache that holds
their compiled code."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from maglev_env.physics import _jit, _kernel
from maglev_env.physics import _stages_soa as soa
from maglev_env.physics.engine import CrossingEngine, kernel_available
from maglev_env.physics.simulate import SimulationConfig

needs_numba = pytest.mark.skipif(not kernel_available(), reason="numba is not installed")
PHYSICS_DIR = Path(_kernel.__file__).parent


def _block(on_bridge: bool, convective: bool, b: int = 6):
    """An engine of ``b`` members at other speeds, winds and places on the route, its PHYSICS
    views and one block of its members gathered, at the clock of the next substep."""
    cfg = SimulationConfig(include_irregularity_rate=True, include_convective_rate=convective)
    engine = CrossingEngine(cfg, on_bridge, batch_size=b)
    for i in range(b):
        engine.reset_member(i, 60.0 + 16.0 * i, 4.0 * i, i / b, np.random.default_rng(i))
    engine.t = engine.t + np.linspace(0.0, 9.0, b)  # some on the deck, some before it
    packed = engine._kernel_packed()
    scratch = np.zeros(packed.scratch_size)
    vw = _kernel.physics_views(packed.arguments(engine, scratch))
    sw = soa.soa_work(vw, b)
    soa.gather_block(vw, sw, 0, b)
    sw.tn[:] = engine.t + engine.dt
    sw.xl[:] = engine.x_start + engine.speed * sw.tn
    return engine, vw, sw


@needs_numba
@pytest.mark.parametrize("convective", [False, True])
def test_contact_shapes_stage_equals_coupled_system(convective: bool) -> None:
    engine, vw, sw = _block(True, convective)
    soa.contact_shapes(vw, sw)
    sysm = engine.system
    phi = np.moveaxis(sw.phi, -1, 0)
    np.testing.assert_array_equal(phi, sysm.contact_shapes(sw.xl))
    np.testing.assert_array_equal(np.moveaxis(sw.phi_t, -1, 0), phi.transpose(0, 2, 1))
    if convective:
        rate = engine.speed[:, None, None] * sysm.contact_slopes(sw.xl)
        np.testing.assert_array_equal(np.moveaxis(sw.phr, -1, 0), rate)
    assert np.abs(phi).max() > 0 and (np.abs(phi).max(axis=(1, 2)) == 0).any()  # on and off


@needs_numba
@pytest.mark.parametrize("on_bridge", [True, False])
def test_roughness_and_wind_stages_equal_engine_inputs(on_bridge: bool) -> None:
    engine, vw, sw = _block(on_bridge, False)
    soa.roughness(vw, sw)
    soa.wind_loads(vw, sw)
    inp = engine.inputs(np.arange(engine.batch), sw.tn.copy())
    np.testing.assert_array_equal(sw.irr.T, inp["irregularity"])
    np.testing.assert_array_equal(sw.rate.T, inp["irregularity_rate"])
    np.testing.assert_array_equal(sw.uw, inp["wind_u"])
    cabin = engine.aero.forces(engine.wind_speed + inp["wind_u"], engine.speed)
    np.testing.assert_allclose(sw.fa.T, cabin, rtol=1e-13, atol=0)
    n = engine.system.n_bridge
    if on_bridge:
        np.testing.assert_array_equal(sw.f[:n].T, inp["f_bridge"])
    assert np.abs(sw.irr).max() > 0 and np.abs(sw.fa).max() > 0


@needs_numba
@pytest.mark.parametrize("on_bridge", [True, False])
def test_external_force_stage_equals_coupled_system(on_bridge: bool) -> None:
    engine, vw, sw = _block(on_bridge, False)
    control = np.random.default_rng(0).uniform(-5e3, 5e3, sw.ctl.shape)
    sw.ctl[...] = control
    for stage in (soa.contact_shapes, soa.roughness, soa.wind_loads, soa.external_force):
        stage(vw, sw)
    inp = engine.inputs(np.arange(engine.batch), sw.tn.copy())
    want = engine.force(inp, np.arange(engine.batch), control.T)
    got = sw.f.T
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max())


@needs_numba
@pytest.mark.parametrize("on_bridge", [True, False])
def test_newmark_and_gap_stages_equal_coupled_system(on_bridge: bool) -> None:
    engine, vw, sw = _block(on_bridge, False)
    for stage in (soa.contact_shapes, soa.roughness, soa.wind_loads, soa.external_force):
        stage(vw, sw)
    force, phi = sw.f.T.copy(), np.moveaxis(sw.phi, -1, 0).copy()
    soa.newmark_step(vw, sw)
    soa.gap_signals(vw, sw, 0, engine.batch, 1)  # the block back into the engine's state
    # The numpy step on the same inputs, from the same state (a second engine as the first).
    ref = _block(on_bridge, False)[0]
    ref.system.step(ref.state, phi, force)
    assert not np.array_equal(ref.state.u, _block(on_bridge, False)[0].state.u)  # it moved
    np.testing.assert_allclose(
        engine.state.u, ref.state.u, rtol=0, atol=1e-10 * np.abs(ref.state.u).max()
    )
    np.testing.assert_allclose(
        engine.state.a, ref.state.a, rtol=0, atol=1e-7 * np.abs(ref.state.a).max()
    )
    inp = {"phi": phi, "irregularity": sw.irr.T, "irregularity_rate": sw.rate.T}
    gap, gap_rate = engine.gap_signals(inp)
    np.testing.assert_allclose(vw.out_gap, gap, rtol=0, atol=1e-10 * np.abs(gap).max())
    np.testing.assert_allclose(
        vw.out_gap_rate, gap_rate, rtol=0, atol=1e-9 * np.abs(gap_rate).max()
    )
    np.testing.assert_array_equal(engine.t, sw.tn)


def test_the_cache_stamps_every_file_of_compiled_code() -> None:
    # A cached kernel holds the code of the functions it calls and the constants it read: every
    # module with compiled functions must be among the files whose change recompiles them all.
    compiled = set()
    for path in PHYSICS_DIR.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "njit":
                compiled.add(path.resolve())
    assert compiled and compiled <= set(_jit.KERNEL_SOURCES)
    assert all(path.exists() for path in _jit.KERNEL_SOURCES)
    if kernel_available():
        assert _jit.LOCATORS_INSTALLED
        for kernel in (_kernel.control_step, soa.newmark_step, _kernel.span_recursion):
            locator = kernel._cache._impl.locator
            assert getattr(type(locator), "kernel_sources", False), kernel
            assert locator.get_source_stamp() == _jit.sources_stamp()
