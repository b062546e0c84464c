"""Compiled physics steps (numba) for :class:`~maglev_env.physics.engine.CrossingEngine` and
:class:`~maglev_env.task.SuspensionTask`.

The same arithmetic as the numpy path (``CrossingEngine.inputs``, ``CrossingEngine.force`` and
``CoupledSystem.step``: Eq. 10 by Newmark average acceleration with the Schur / Woodbury solve),
written as loops over members and substeps so that a whole control step of a batch is one call
without Python overhead per operation. numba is optional (the ``fast`` extra); without it the
engine uses the numpy path, which the tests compare this one against.

Two forms of the physics step: :func:`_advance_range`, a scalar loop per member, and
:func:`_advance_soa`, the same arithmetic in the same order with the members of a block as the
innermost loop of every operation (a structure of arrays the compiler vectorises across
members). Batches of SOA_MIN_MEMBERS or more take the second where it applies (fewer bridge
modes than primary elements); the results are the same to the bit, which the tests check.

Arguments: every entry point takes a few leading ones (counts, the task's actions), then
``*pk``, the packed arguments of one of the layouts declared below (PHYSICS, RECORDED, TASK;
the machinery in ``_layout``). The steps are written in stages named after their numpy
counterparts (``_stages``: the scalar step, ``_stages_soa``: the structure of arrays), which
both advances here call in the order of the numpy step, on the views :func:`physics_views`
hands out.
"""

from __future__ import annotations

import os
from collections import namedtuple

import numpy as np

from ..rewards import REWARD_NAMES, REWARD_WEIGHTS, TERM, WEIGHT
from . import _stages as st
from . import _stages_soa as soa
from ._jit import AVAILABLE, njit, numba, prange
from ._layout import (  # noqa: F401 - the layout's names, read through this module too
    ARG,
    B1,
    CONSTS,
    F8,
    I8,
    INTS,
    MEMBERS,
    OUT,
    SCRATCH,
    Field,
    Layout,
    Packed,
    unpack,
)
from .levitation import MAGNET_ROWS

# -- threads --------------------------------------------------------------------------------------
#
# The compiled step runs on one thread unless asked for more (set_num_threads, or the
# MAGLEV_ENV_THREADS environment variable read at import). Until then no parallel function is
# called or loaded, so numba never starts its thread pool: with its OpenMP layer the pool's
# idle threads spin, and two trainings side by side on two cores ran 9 to 17 times slower
# (docs/performance.md, "Threads").

THREADS_VARIABLE = "MAGLEV_ENV_THREADS"


def _checked_threads(n: object, name: str) -> int:
    if isinstance(n, str):
        try:
            n = int(n.strip())
        except ValueError:
            raise ValueError(f"{name} must be an integer >= 1, got {n!r}") from None
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {n!r}")
    return int(n)


_threads = _checked_threads(os.environ.get(THREADS_VARIABLE, "1"), THREADS_VARIABLE)


def set_num_threads(n: int) -> int:
    """Step batches of PARALLEL_MIN_BATCH members or more on ``n`` threads (1: serial, the
    default); returns the count in effect, which numba's pool size (``NUMBA_NUM_THREADS``, all
    cores by default) bounds, and which is 1 without numba. The results are the same to the
    bit whatever the count. Only a count above 1 starts numba's thread pool."""
    global _threads
    n = _checked_threads(n, "threads")
    if n > 1 and AVAILABLE:
        n = min(n, int(getattr(numba.config, "NUMBA_NUM_THREADS", 1)))  # the pool size
        numba.set_num_threads(n)  # numba's count is per calling thread: set where it runs
    _threads = n if AVAILABLE else 1
    return _threads


def get_num_threads() -> int:
    """Threads the compiled step uses for a large batch (see :func:`set_num_threads`)."""
    return _threads if AVAILABLE else 1


# Batches at least this large run on the threads asked for (control_step_parallel). Smaller ones
# stay serial: their parallel regions are short (8 members: ~60 us), and on a busy machine (two
# trainings on two cores) a region waits for a descheduled thread, which made such steps an
# order of magnitude slower.
PARALLEL_MIN_BATCH = 64


def chunks_for(batch: int) -> int:
    """How many chunks a batch is stepped in: 1 (serial) below PARALLEL_MIN_BATCH members or
    with one thread, else one per thread. numba hands each thread an equal share of the
    chunks (no balancing), and larger chunks run wider blocks of the structure-of-arrays step:
    at 256 members on two threads, 2 / 4 / 8 chunks took 2.21 / 2.41 / 2.65 us per member and
    control step, at 64 members 2.66 / 3.74 / 5.19 (one thread: 4.2 and 4.0)."""
    if batch < PARALLEL_MIN_BATCH or _threads < 2:
        return 1
    return min(batch, _threads)


PHYSICS = Layout(
    "physics",
    (
        # Constants of the engine (CrossingEngine.kernel_constants).
        Field("use_rate", INTS, (), I8),  # 1: the EMS damps the irregularity rate too
        Field("use_conv", INTS, (), I8),  # 1: and the convective rail rate (coupled module)
        Field("ems_sub", INTS, (), I8),  # coil sub-steps per physics step (suspension="ems")
        Field("rails", INTS, ("nc",), I8),  # rail under each magnet: 0 left, 1 right
        # Where Phi is not zero by construction (engine.kernel_constants): the primary elements
        # each mode moves, ascending, and how many; the modes that move each element.
        Field("mode_rows", INTS, ("n", "npr"), I8),
        Field("mode_nrows", INTS, ("n",), I8),
        Field("row_modes", INTS, ("npr", "n"), I8),
        Field("row_nmodes", INTS, ("npr",), I8),
        # E's non-zero entries, by rows of E and of E^T (coupled.nonzero_lists: count, columns).
        Field("e_nz", INTS, ("npr", "nv1"), I8),
        Field("et_nz", INTS, ("nv", "npr1"), I8),
        Field("coef", CONSTS, (8,)),  # Newmark a0 .. a7
        Field("dt", CONSTS),
        Field("x_start", CONSTS),  # vehicle-centre position at t = 0 (m)
        Field("contact_x", CONSTS, ("nc",)),
        Field("table", CONSTS, ("n_grid", "nc", 2, "n")),  # contact shapes on the bridge grid
        Field("grid_scale", CONSTS),  # table rows per metre
        Field("slope_table", CONSTS, ("n_grid", "nc", 2, "n")),  # dPhi/dx (use_conv), 1/m
        Field("wind_dt", CONSTS),
        Field("yaw_deg", CONSTS, ("ny",)),
        Field("yaw_coeff", CONSTS, ("ny", 4)),
        Field("half_rho", CONSTS),
        Field("aero_map", CONSTS, ("nv", 4)),
        Field("e_map", CONSTS, ("npr", "nv")),  # E of Eq. 10
        # The magnets (suspension="ems"; engine.kernel_constants): k, R, K_c, u_max, i_max, g0
        # and the force's gap floor (st.EMS_CONSTANTS).
        Field("ems", CONSTS, (len(st.EMS_CONSTANTS),)),
        # The same for the guidance magnets (EMSSuspensionParams.guidance_magnets: the columns
        # of ``magnets`` after the vertical ones, levitation.MAGNET_ROWS).
        Field("ems_guidance", CONSTS, (len(st.EMS_CONSTANTS),)),
        # Per-member constants of the CoupledSystem (Schur / Woodbury factors).
        Field("kp", MEMBERS, ("npr", "b"), source="system.soa.kp"),
        Field("cp", MEMBERS, ("npr", "b"), source="system.soa.cp"),
        Field("cr", MEMBERS, ("npr", "b"), source="system.soa.cr"),
        Field("static_load", MEMBERS, ("npr", "b"), source="system.soa.static_load"),
        Field("lam", MEMBERS, ("n", "b"), source="system.soa.lam"),
        Field("damp_g", MEMBERS, ("n", "b"), source="system.soa.damp_g"),
        Field("mass_v", MEMBERS, ("nv", "nv", "b"), source="system.soa.mass_v"),
        Field("damp_v", MEMBERS, ("nv", "nv", "b"), source="system.soa.damp_v"),
        Field("a_vv_inv", MEMBERS, ("nv", "nv", "b"), source="system.soa.a_vv_inv"),
        Field("p", MEMBERS, ("npr", "nv", "b"), source="system.soa.p"),
        Field("pt", MEMBERS, ("nv", "npr", "b"), source="system.soa.pt"),
        Field("wm", MEMBERS, ("npr", "npr", "b"), source="system.soa.wm"),
        # Held control forces (N) in; the inputs at the final time and the gap signals out.
        Field("control", SCRATCH, ("b", "npr")),
        Field("modulation", SCRATCH, ("b", "nm")),  # held current-reference modulations (A)
        Field("out_phi", SCRATCH, ("b", "npr", "n")),
        Field("out_irr", SCRATCH, ("b", "npr")),
        Field("out_rate", SCRATCH, ("b", "npr")),
        Field("out_wind", SCRATCH, ("b",)),
        Field("out_gap", SCRATCH, ("b", "npr")),
        Field("out_gap_rate", SCRATCH, ("b", "npr")),
        # The engine's fields and state, read at each call.
        Field("rough_x0", ARG, source="rough_x0"),
        Field("rough_dx", ARG, source="rough_dx"),
        Field("rough_vals", ARG, ("b", "n_rails", "nx"), source="rough_values"),
        Field("rough_slopes", ARG, ("b", "n_rails", "nx"), source="rough_slopes"),
        Field("wind_u", ARG, ("b", "nt"), source="wind_u"),
        Field("bridge_force", ARG, ("b", "nt", "n"), source="bridge_force"),
        Field("t", ARG, ("b",), source="t"),
        Field("steps", ARG, ("b",), I8, source="steps"),
        Field("speed", ARG, ("b",), source="speed"),
        Field("wind_speed", ARG, ("b",), source="wind_speed"),
        Field("u", ARG, ("b", "nd"), source="state.u"),
        Field("v", ARG, ("b", "nd"), source="state.v"),
        Field("a", ARG, ("b", "nd"), source="state.a"),
        # Where the per-member matrices can be non-zero (CoupledSystem.member_nonzero; it grows
        # when a member gets new values, hence read at each call).
        Field("member_nz", ARG, ("n_nz", "nz_w", "nz_w1"), I8, source="system.member_nonzero"),
        # The magnets' gains and states (levitation.MAGNET_ROWS, B, nm), updated in place; nm
        # is 0 with the paper's linear elements.
        Field("magnets", ARG, (len(MAGNET_ROWS), "b", "nm"), source="kernel_magnets.table"),
    ),
)
N_PHYSICS = PHYSICS.length  # pk[:N_PHYSICS] is the PHYSICS part of an extension's pk

# A passive crossing recorded step by step (CrossingEngine.run_recorded).
RECORDED = PHYSICS.extend(
    "recorded",
    (
        Field("rec_u", OUT, ("n_rec", "nd")),
        Field("rec_v", OUT, ("n_rec", "nd")),
        Field("rec_a", OUT, ("n_rec", "nd")),
        Field("rec_gap", OUT, ("n_rec", "npr")),
        Field("rec_irr", OUT, ("n_rec", "npr")),
        Field("rec_wind", OUT, ("n_rec",)),
        Field("rec_current", OUT, ("n_rec", "nm")),
    ),
)

# A whole SuspensionTask.step (SuspensionTask._packed_constants); sources on the task.
TASK = PHYSICS.extend(
    "task",
    (
        Field("axes", INTS, (2,), I8),  # cabin HEAVE and SWAY DOFs
        Field("plan", INTS, ("n_obs",), I8),  # observation channel -> source column
        Field("force_limit", CONSTS),  # N per unit action
        Field("control_dt", CONSTS),
        Field("wk_sos", CONSTS, ("ns_wk", 6)),
        Field("wd_sos", CONSTS, ("ns_wd", 6)),
        Field("inv_limits", CONSTS, ("n_gap",)),  # 1 / safe band of each gap checked
        Field("weights", CONSTS, (len(REWARD_WEIGHTS),)),  # by name: rewards.WEIGHT
        Field("geometry", CONSTS, (4,)),  # x_start, x_end, bridge length, on_bridge
        Field("bridge_scale", CONSTS, ("n",)),
        Field("low", CONSTS, ("n_obs",)),
        Field("high", CONSTS, ("n_obs",)),
        Field("scale", CONSTS, ("n_obs",)),
        Field("v_start", SCRATCH, ("b", "nv")),  # vehicle velocities before the step
        Field("speed_kmh", ARG, ("b",), source="engine.speed_kmh"),
        Field("wk_state", ARG, ("ns_wk", 2, "b"), source="wk.state"),
        Field("wd_state", ARG, ("ns_wd", 2, "b"), source="wd.state"),
        Field("control_steps", ARG, ("b",), I8, source="control_steps"),
        Field("max_control_steps", ARG, ("b",), I8, source="max_control_steps"),
        Field("history", ARG, ("b", "n_hist", "n_obs"), source="history"),
        Field("gap_max", ARG, ("b",), source="last_gap_max"),
        Field("action_out", OUT, ("b", "na")),  # the clipped actions
        Field("obs", OUT, ("b", "n_flat")),  # the history, flattened
        Field("terms", OUT, ("b", len(REWARD_NAMES))),  # by name: rewards.TERM
        Field("terminated", OUT, ("b",), B1),
        Field("truncated", OUT, ("b",), B1),
    ),
    owner="engine.",
)


# -- the physics step ---------------------------------------------------------------------------

# The PHYSICS fields by name, as the stages read them (``vw.kp``): one namedtuple of views.
PhysicsViews = namedtuple("PhysicsViews", [f.name for f in PHYSICS.fields])  # type: ignore[misc]


@njit(cache=True, inline="always")
def physics_views(pk):  # pragma: no cover - compiled
    """Every PHYSICS field of ``pk`` as a view (a number for a scalar), in the layout's order
    (``tests/physics/test_stages.py`` checks each against ``unpack`` by name)."""
    return PhysicsViews(
        unpack(pk, "use_rate"),
        unpack(pk, "use_conv"),
        unpack(pk, "ems_sub"),
        unpack(pk, "rails"),
        unpack(pk, "mode_rows"),
        unpack(pk, "mode_nrows"),
        unpack(pk, "row_modes"),
        unpack(pk, "row_nmodes"),
        unpack(pk, "e_nz"),
        unpack(pk, "et_nz"),
        unpack(pk, "coef"),
        unpack(pk, "dt"),
        unpack(pk, "x_start"),
        unpack(pk, "contact_x"),
        unpack(pk, "table"),
        unpack(pk, "grid_scale"),
        unpack(pk, "slope_table"),
        unpack(pk, "wind_dt"),
        unpack(pk, "yaw_deg"),
        unpack(pk, "yaw_coeff"),
        unpack(pk, "half_rho"),
        unpack(pk, "aero_map"),
        unpack(pk, "e_map"),
        unpack(pk, "ems"),
        unpack(pk, "ems_guidance"),
        unpack(pk, "kp"),
        unpack(pk, "cp"),
        unpack(pk, "cr"),
        unpack(pk, "static_load"),
        unpack(pk, "lam"),
        unpack(pk, "damp_g"),
        unpack(pk, "mass_v"),
        unpack(pk, "damp_v"),
        unpack(pk, "a_vv_inv"),
        unpack(pk, "p"),
        unpack(pk, "pt"),
        unpack(pk, "wm"),
        unpack(pk, "control"),
        unpack(pk, "modulation"),
        unpack(pk, "out_phi"),
        unpack(pk, "out_irr"),
        unpack(pk, "out_rate"),
        unpack(pk, "out_wind"),
        unpack(pk, "out_gap"),
        unpack(pk, "out_gap_rate"),
        unpack(pk, "rough_x0"),
        unpack(pk, "rough_dx"),
        unpack(pk, "rough_vals"),
        unpack(pk, "rough_slopes"),
        unpack(pk, "wind_u"),
        unpack(pk, "bridge_force"),
        unpack(pk, "t"),
        unpack(pk, "steps"),
        unpack(pk, "speed"),
        unpack(pk, "wind_speed"),
        unpack(pk, "u"),
        unpack(pk, "v"),
        unpack(pk, "a"),
        unpack(pk, "member_nz"),
        unpack(pk, "magnets"),
    )


@njit(cache=True)
def _advance_range(b_lo, b_hi, n_sub, pk):  # pragma: no cover - compiled
    """Advance members ``b_lo .. b_hi - 1`` ``n_sub`` physics steps under the held ``control``,
    one member at a time (``_stages.advance_range``).

    ``pk``: PHYSICS arguments. State ``u, v, a``, clocks ``t`` and counters ``steps`` are
    updated in place; ``out_*`` receive the inputs at the final time (contact shapes,
    irregularity, its rate, wind at the vehicle) and the gap deviation and gap rate per primary
    element (guideway + irregularity minus magnet, as ``CrossingEngine.gap_signals``).
    """
    st.advance_range(b_lo, b_hi, n_sub, physics_views(pk))


# Where the structure-of-arrays step's index lists and block sizes are declared (read here and
# by the tests through this module).
NZ_MASS_DAMP, NZ_A_VV_INV, NZ_P, NZ_PT, NZ_WM = (
    st.NZ_MASS_DAMP,
    st.NZ_A_VV_INV,
    st.NZ_P,
    st.NZ_PT,
    st.NZ_WM,
)
SOA_MIN_MEMBERS, SOA_BLOCK = soa.SOA_MIN_MEMBERS, soa.SOA_BLOCK


@njit(cache=True)
def _soa_applies(n, npr, n_sub):  # pragma: no cover - compiled
    """Whether :func:`_advance_soa` steps this system: fewer bridge modes than primary
    elements (the n x n solve; the Woodbury branch stays scalar) and at least one substep."""
    return n < npr and n_sub > 0


@njit(cache=True, error_model="numpy")
def _advance_soa(b_lo, b_hi, n_sub, pk):  # pragma: no cover - compiled
    """:func:`_advance_range` as a structure of arrays (``_stages_soa``): the same stages on
    blocks of at most SOA_BLOCK members, the members the innermost loop of every operation
    (the same results to the bit). Not for the Woodbury branch (``_soa_applies``).

    ``pk``: PHYSICS arguments; each block's state is gathered into its (nd, W) working arrays
    before its substeps and written back after them.
    """
    if b_hi <= b_lo:
        return
    vw = physics_views(pk)
    # Lanes per block: the members split evenly into blocks of at most SOA_BLOCK. A run-time
    # value on purpose: with a constant one LLVM unrolls the lane loops fully and leaves them
    # scalar (numba runs no SLP vectoriser); with a run-time one it vectorises them.
    n_blocks = (b_hi - b_lo + SOA_BLOCK - 1) // SOA_BLOCK
    W = (b_hi - b_lo + n_blocks - 1) // n_blocks
    sw = soa.soa_work(vw, W)
    tn, xl, sp = sw.tn, sw.xl, sw.sp
    for b0 in range(b_lo, b_hi, W):
        nl = min(W, b_hi - b0)
        soa.gather_block(vw, sw, b0, nl)
        for _ in range(n_sub):
            for lane in range(W):
                tn[lane] = tn[lane] + vw.dt
                xl[lane] = vw.x_start + sp[lane] * tn[lane]
            soa.contact_shapes(vw, sw)
            soa.roughness(vw, sw)
            soa.wind_loads(vw, sw)
            soa.external_force(vw, sw)
            soa.newmark_step(vw, sw)
            soa.magnet_coils(vw, sw)
        soa.gap_signals(vw, sw, b0, nl, n_sub)


@njit(cache=True)
def _advance(b_lo, b_hi, n_sub, pk):  # pragma: no cover - compiled
    """Members ``b_lo .. b_hi - 1``: :func:`_advance_soa` where it applies and the range has
    SOA_MIN_MEMBERS or more, else :func:`_advance_range` (the same results)."""
    n = unpack(pk, "u").shape[1] - unpack(pk, "mass_v").shape[0]
    soa_ok = _soa_applies(n, unpack(pk, "kp").shape[0], n_sub)
    if b_hi - b_lo >= SOA_MIN_MEMBERS and soa_ok:
        _advance_soa(b_lo, b_hi, n_sub, pk)
    else:
        _advance_range(b_lo, b_hi, n_sub, pk)


@njit(cache=True, parallel=True)
def _advance_parallel(n_chunks, n_sub, pk):  # pragma: no cover - compiled
    """:func:`_advance` of all members in ``n_chunks`` chunks on numba's threads.

    Members are independent, so each chunk is the serial step on its own scratch space; the
    result is the same to the bit.
    """
    n_b = unpack(pk, "u").shape[0]
    for c in prange(n_chunks):
        _advance(c * n_b // n_chunks, (c + 1) * n_b // n_chunks, n_sub, pk)


@njit(cache=True)
def control_step(n_sub, *pk):  # pragma: no cover - compiled
    """Advance every member ``n_sub`` physics steps under the held ``control`` (PHYSICS)."""
    _advance(0, unpack(pk, "u").shape[0], n_sub, pk)


@njit(cache=True)
def control_step_scalar(n_sub, *pk):  # pragma: no cover - compiled
    """:func:`control_step` by the scalar loop per member (:func:`_advance_range`) whatever
    the batch: the reference of the structure-of-arrays step (tests, bench)."""
    _advance_range(0, unpack(pk, "u").shape[0], n_sub, pk)


@njit(cache=True)
def control_step_parallel(n_chunks, n_sub, *pk):  # pragma: no cover - compiled
    """:func:`control_step` with the members in ``n_chunks`` chunks on numba's threads."""
    _advance_parallel(n_chunks, n_sub, pk)


@njit(cache=True)
def run_recorded(n_steps, *pk):  # pragma: no cover - compiled
    """``n_steps`` single physics steps of a one-member batch, recording each new state.

    ``pk``: RECORDED arguments. Rows 0 .. n_steps - 1 of ``rec_*`` receive the state, gap
    deviations, irregularity and wind at the vehicle after steps 1 .. n_steps (a passive
    crossing's time histories).
    """
    physics = pk[:N_PHYSICS]
    u, v, a = unpack(pk, "u"), unpack(pk, "v"), unpack(pk, "a")
    out_gap, out_irr = unpack(pk, "out_gap"), unpack(pk, "out_irr")
    out_wind = unpack(pk, "out_wind")
    rec_u, rec_v, rec_a = unpack(pk, "rec_u"), unpack(pk, "rec_v"), unpack(pk, "rec_a")
    rec_gap, rec_irr = unpack(pk, "rec_gap"), unpack(pk, "rec_irr")
    rec_wind = unpack(pk, "rec_wind")
    rec_current, magnets = unpack(pk, "rec_current"), unpack(pk, "magnets")
    for k in range(n_steps):
        _advance_range(0, 1, 1, physics)
        rec_u[k] = u[0]
        rec_v[k] = v[0]
        rec_a[k] = a[0]
        rec_gap[k] = out_gap[0]
        rec_irr[k] = out_irr[0]
        rec_wind[k] = out_wind[0]
        for j in range(magnets.shape[2]):
            rec_current[k, j] = magnets[st.MAG_CURRENT, 0, j]


# -- the control task ---------------------------------------------------------------------------


@njit(cache=True)
def _sos_one(sos, state, b, x):  # pragma: no cover - compiled
    """Member ``b``'s next output of second-order sections (DF2T, as OnlineWeighting.step)."""
    w = x
    for s in range(sos.shape[0]):
        y = sos[s, 0] * w + state[s, 0, b]
        state[s, 0, b] = sos[s, 1] * w - sos[s, 4] * y + state[s, 1, b]
        state[s, 1, b] = sos[s, 2] * w - sos[s, 5] * y
        w = y
    return w


@njit(cache=True)
def sos_step(sos, state, x, out):  # pragma: no cover - compiled
    """One sample of a batch through second-order sections (state (n_sections, 2, batch))."""
    for b in range(x.shape[0]):
        out[b] = _sos_one(sos, state, b, x[b])


@njit(cache=True)
def _task_post(pk, b_lo, b_hi):  # pragma: no cover - compiled
    """Everything SuspensionTask.step does after the physics, for members ``b_lo .. b_hi - 1``
    of a batch (TASK arguments).

    The same arithmetic as the numpy path of SuspensionTask.step / _frames (without sensor
    noise): mean cabin accelerations over the control step, the Wk / Wd online filters, the
    reward terms and the termination flags, then the observation frame gathered through
    ``plan`` from the concatenated sources, clipped to the sensor ranges and scaled, pushed
    into the history. Updates ``control_steps``, the filter states and ``history``.
    """
    u, v, v_start, a = unpack(pk, "u"), unpack(pk, "v"), unpack(pk, "v_start"), unpack(pk, "a")
    control_dt, axes, nc = (
        unpack(pk, "control_dt"),
        unpack(pk, "axes"),
        unpack(pk, "rails").shape[0],
    )
    wk_sos, wk_state = unpack(pk, "wk_sos"), unpack(pk, "wk_state")
    wd_sos, wd_state = unpack(pk, "wd_sos"), unpack(pk, "wd_state")
    gap, gap_rate = unpack(pk, "out_gap"), unpack(pk, "out_gap_rate")
    inv_limits, action = unpack(pk, "inv_limits"), unpack(pk, "action_out")
    weights, geometry = unpack(pk, "weights"), unpack(pk, "geometry")
    control_steps, max_control_steps = unpack(pk, "control_steps"), unpack(pk, "max_control_steps")
    speed, speed_kmh, t = unpack(pk, "speed"), unpack(pk, "speed_kmh"), unpack(pk, "t")
    bridge_scale, plan = unpack(pk, "bridge_scale"), unpack(pk, "plan")
    low, high, scale = unpack(pk, "low"), unpack(pk, "high"), unpack(pk, "scale")
    history, obs, terms = unpack(pk, "history"), unpack(pk, "obs"), unpack(pk, "terms")
    terminated, truncated = unpack(pk, "terminated"), unpack(pk, "truncated")
    gap_max = unpack(pk, "gap_max")
    n = u.shape[1] - v_start.shape[1]
    heave, sway = axes[0], axes[1]
    ref2 = weights[WEIGHT.comfort_ref_m_s2] ** 2
    x_start, x_end, length, on_bridge = geometry
    n_hist, n_obs = history.shape[1], history.shape[2]
    nv = v_start.shape[1]
    npr = gap.shape[1]
    n_gap = inv_limits.shape[0]
    na = action.shape[1]
    magnets = unpack(pk, "magnets")
    nm = magnets.shape[2]
    n_src = 2 * npr + 4 * nv + 2 * n + 3 + na + nm
    src = np.empty(n_src)
    acc = np.empty(nv)
    for b in range(b_lo, b_hi):
        for k in range(nv):
            acc[k] = (v[b, n + k] - v_start[b, k]) / control_dt
        control_steps[b] += 1
        # ISO 2631-1 filters (sos_step on one member).
        a_wz = _sos_one(wk_sos, wk_state, b, acc[heave])
        a_wy = _sos_one(wd_sos, wd_state, b, acc[sway])
        big = 0.0
        ratio2 = 0.0
        gmax = 0.0
        for j in range(n_gap):
            r = gap[b, j] * inv_limits[j]
            ratio2 += r * r
            big = max(big, abs(r))
            if j < nc:
                gmax = max(gmax, abs(gap[b, j]))
        gap_max[b] = gmax
        term = big > 1.0
        terminated[b] = term
        truncated[b] = (control_steps[b] >= max_control_steps[b]) and not term
        effort = 0.0
        for j in range(na):
            effort += action[b, j] * action[b, j]
        remaining = max(max_control_steps[b] - control_steps[b], 0)
        # The reward terms (SuspensionTask.step), each in its column.
        terms[b, TERM.comfort] = (
            -weights[WEIGHT.w_comfort]
            * (a_wz * a_wz + weights[WEIGHT.w_comfort_lateral] * a_wy * a_wy)
            / ref2
        )
        terms[b, TERM.gap] = -(weights[WEIGHT.w_gap] / n_gap) * ratio2
        terms[b, TERM.effort] = -(weights[WEIGHT.w_effort] / na) * effort
        terms[b, TERM.termination] = (
            -weights[WEIGHT.termination_cost] * remaining * (1.0 if term else 0.0)
        )
        # Sources in the order of SuspensionTask._source_plan.
        k = 0
        for j in range(npr):
            src[k] = gap[b, j]
            k += 1
        for j in range(npr):
            src[k] = gap_rate[b, j]
            k += 1
        for j in range(nv):
            src[k] = u[b, n + j]
            k += 1
        for j in range(nv):
            src[k] = v[b, n + j]
            k += 1
        for j in range(nv):
            src[k] = a[b, n + j]
            k += 1
        for j in range(nv):
            src[k] = acc[j]
            k += 1
        for j in range(n):
            src[k] = u[b, j] * bridge_scale[j]
            k += 1
        for j in range(n):
            src[k] = v[b, j] * bridge_scale[j]
            k += 1
        x = x_start + speed[b] * t[b]
        src[k] = speed_kmh[b]
        src[k + 1] = 1.0 if (x >= 0.0 and x <= length and on_bridge > 0.5) else 0.0
        src[k + 2] = min(max((x - x_start) / (x_end - x_start), 0.0), 1.0)
        k += 3
        for j in range(na):
            src[k] = action[b, j]
            k += 1
        for j in range(nm):
            src[k] = magnets[st.MAG_CURRENT, b, j]
            k += 1
        for h in range(n_hist - 1):
            for j in range(n_obs):
                history[b, h, j] = history[b, h + 1, j]
        for j in range(n_obs):
            value = min(max(src[plan[j]], low[j]), high[j])
            history[b, n_hist - 1, j] = value / scale[j]
        for h in range(n_hist):
            for j in range(n_obs):
                obs[b, h * n_obs + j] = history[b, h, j]


@njit(cache=True, parallel=True)
def _task_parallel(n_chunks, n_sub, pk):  # pragma: no cover - compiled
    """The substeps and :func:`_task_post` of all members in ``n_chunks`` chunks on numba's
    threads (members are independent: the same result to the bit as the serial call)."""
    physics = pk[:N_PHYSICS]
    n_b = unpack(pk, "u").shape[0]
    for c in prange(n_chunks):
        lo, hi = c * n_b // n_chunks, (c + 1) * n_b // n_chunks
        _advance(lo, hi, n_sub, physics)
        _task_post(pk, lo, hi)


@njit(cache=True)
def _task_actions(action_in, pk):  # pragma: no cover - compiled
    """The start of a task step: the clipped actions ``action_in`` into ``action_out``, as
    forces on the primary elements into ``control`` (with the magnets, the heave actions as
    current-reference modulations into ``modulation`` instead, SuspensionTask.control_forces
    and current_modulation); the vehicle velocities before the step."""
    control, action_out = unpack(pk, "control"), unpack(pk, "action_out")
    modulation, magnets = unpack(pk, "modulation"), unpack(pk, "magnets")
    nm = magnets.shape[2]
    force_limit, v_start, v = unpack(pk, "force_limit"), unpack(pk, "v_start"), unpack(pk, "v")
    b, npr = control.shape
    nc = npr // 2
    ng = (nm - nc) // 2 if nm > nc else 0  # guidance pairs (levitation.MAGNET_ROWS)
    nv = v_start.shape[1]
    n = v.shape[1] - nv
    # Clipped actions to forces on the primary elements; the velocities before the step.
    na = action_in.shape[1]
    for i in range(b):
        for j in range(npr):
            control[i, j] = 0.0
        for j in range(nm):
            modulation[i, j] = 0.0
        for j in range(na):
            x = min(max(action_in[i, j], -1.0), 1.0)
            action_out[i, j] = x
            control[i, j] = x * force_limit
            if j < nm and j < nc:
                control[i, j] = 0.0
                modulation[i, j] = x * (force_limit * magnets[st.MAG_PER_NEWTON, i, j])
            elif ng > 0 and j >= nc:
                # The pair's differential current: on its left coil (column j), minus it on
                # its right one (SuspensionTask.current_modulation, CrossingEngine.step).
                control[i, j] = 0.0
                delta = x * (force_limit * magnets[st.MAG_PER_NEWTON, i, j])
                modulation[i, j] = delta
                modulation[i, j + ng] = -delta
        for j in range(nv):
            v_start[i, j] = v[i, n + j]


@njit(cache=True)
def task_step_packed(n_sub, action_in, *pk):  # pragma: no cover - compiled
    """A whole SuspensionTask.step in one call (TASK arguments): clip the actions
    ``action_in``, scale them to forces on the primary elements, the substeps of
    :func:`control_step`, then :func:`_task_post`. ``action_out`` receives the clipped
    actions. Serial: nothing in its call graph starts numba's threads.
    """
    _task_actions(action_in, pk)
    _advance(0, unpack(pk, "u").shape[0], n_sub, pk[:N_PHYSICS])
    _task_post(pk, 0, unpack(pk, "u").shape[0])


@njit(cache=True)
def task_step_threads(n_sub, n_chunks, action_in, *pk):  # pragma: no cover - compiled
    """:func:`task_step_packed` with the members in ``n_chunks`` chunks on numba's threads
    (bit-identical; see set_num_threads and PARALLEL_MIN_BATCH)."""
    _task_actions(action_in, pk)
    _task_parallel(n_chunks, n_sub, pk)


# -- the wind field's synthesis -------------------------------------------------------------------


@njit(cache=True)
def span_recursion(lines, rho):  # pragma: no cover - compiled
    """X_j += rho_j X_{j-1} along the first axis, in place: ``lines`` (N_nodes, c, 2 N)
    float32, the real view of complex lines (re, im interleaved), ``rho`` (N_nodes - 1, c, N)
    float32. The same float32 products and sums as numpy's complex64 loop, one node at a time
    (a real rho times a complex line is rho re, rho im), without its 2 (N_nodes - 1) calls."""
    n_nodes, n_comp, n_lines = lines.shape[0], rho.shape[1], rho.shape[2]
    for j in range(1, n_nodes):
        for c in range(n_comp):
            for m in range(n_lines):
                r = rho[j - 1, c, m]
                lines[j, c, 2 * m] += r * lines[j - 1, c, 2 * m]
                lines[j, c, 2 * m + 1] += r * lines[j - 1, c, 2 * m + 1]
