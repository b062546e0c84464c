"""The compiled step's substeps in C against numba's, on the state of a vector env.

Builds ``step.c`` (beside this file) with the system's C compiler, steps a copy of a
``MaglevBridge-v0`` vector env's members with it and with ``_kernel.control_step`` (numba's
structure-of-arrays step), checks that the two agree to the bit, and prints the wall time per
member and substep of each on one thread (best of ``--rounds`` calls, alternated in one
process), then the share of each part of the C step (a second build with ``-DPROFILE``,
x86-64). The scenario is the environment's default (neither the irregularity rate nor the
convective rate in the EMS), which is all that the check covers.

    OMP_NUM_THREADS=1 NUMBA_NUM_THREADS=1 python benchmarks/compiled_step/compare.py

A measurement for docs/performance.md, not part of the package (see step.c for its limits).
"""

from __future__ import annotations

import argparse
import ctypes
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import maglev_env  # noqa: F401  (registers the environments)
from maglev_env.physics import _kernel

HERE = Path(__file__).resolve().parent
# The fields of step.c's Args, in its order (ctypes lays the structure out from these lists).
INTS = [
    "n_sub",
    "B",
    "n",
    "nv",
    "npr",
    "nc",
    "n_grid",
    "n_rails",
    "nx",
    "nt",
    "ny",
    "use_rate",
    "use_conv",
    "nz_w",
    "nz_w1",
]
DOUBLES = ["dt", "x_start", "grid_scale", "rough_x0", "rough_dx", "wind_dt", "half_rho"]
CONST_ARRAYS = [
    "contact_x",
    "table",
    "slope",
    "rough_vals",
    "rough_slopes",
    "wind_u",
    "bridge_force",
    "yaw_deg",
    "yaw_coeff",
    "aero_map",
    "e_map",
    "kp",
    "cp",
    "cr",
    "static_load",
    "lam",
    "damp_g",
    "mass_v",
    "damp_v",
    "a_vv_inv",
    "p",
    "pt",
    "wm",
    "speed",
    "wind_speed",
    "control",
]
STATE = [
    "t",
    "u",
    "v",
    "a",
    "out_phi",
    "out_irr",
    "out_rate",
    "out_wind",
    "out_gap",
    "out_gap_rate",
]
INT_ARRAYS = [
    "steps",
    "rails",
    "mode_rows",
    "mode_nrows",
    "row_modes",
    "row_nmodes",
    "e_nz",
    "et_nz",
    "member_nz",
]
FIELD = {"slope": "slope_table"}  # C name -> kernel field name where they differ
MUTATED = ("steps", *STATE)
PARTS = (
    "contact shapes",
    "inputs per lane (roughness, wind, yaw, deck forces)",
    "loads on the elements, F",
    "y, z, C G y, vehicle right-hand side",
    "bridge right-hand side",
    "Wm Psi, Phi^T Wm Psi",
    "n x n solve of the bridge block",
    "Phi x, vehicle back-substitution",
    "state update",
)
MX = 32  # step.c's largest dimension
X86_64 = platform.machine() in ("x86_64", "AMD64")


class Args(ctypes.Structure):
    _fields_ = (
        [(name, ctypes.c_int64) for name in INTS]
        + [("coef", ctypes.c_double * 8)]
        + [(name, ctypes.c_double) for name in DOUBLES]
        + [(name, ctypes.POINTER(ctypes.c_double)) for name in CONST_ARRAYS + STATE]
        + [(name, ctypes.POINTER(ctypes.c_int64)) for name in INT_ARRAYS]
    )


def build(cc: str, lanes: int, out: Path, profile: bool) -> ctypes.CDLL:
    flags = ["-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno"]
    flags += ["-shared", "-fPIC", f"-DLANES={lanes}"]
    if X86_64:  # full-width AVX-512 where the processor has it (gcc prefers 256 bits)
        flags.append("-mprefer-vector-width=512")
    if profile:
        flags.append("-DPROFILE")
    subprocess.run([cc, *flags, str(HERE / "step.c"), "-o", str(out), "-lm"], check=True)
    lib = ctypes.CDLL(str(out))
    lib.advance.argtypes = [ctypes.POINTER(Args)]
    return lib


def pack(field, n_sub: int, arrays: dict[str, np.ndarray]) -> tuple[Args, list[np.ndarray]]:
    """The C arguments: sizes and numbers from the kernel's fields, the state from ``arrays``."""
    u = arrays["u"]
    nv = field("mass_v").shape[0]
    member_nz = field("member_nz")
    sizes = dict(
        n_sub=n_sub,
        B=u.shape[0],
        n=u.shape[1] - nv,
        nv=nv,
        npr=field("kp").shape[0],
        nc=field("kp").shape[0] // 2,
        n_grid=field("table").shape[0],
        n_rails=field("rough_vals").shape[1],
        nx=field("rough_vals").shape[2],
        nt=field("wind_u").shape[1],
        ny=field("yaw_deg").shape[0],
        use_rate=int(field("use_rate")),
        use_conv=int(field("use_conv")),
        nz_w=member_nz.shape[1],
        nz_w1=member_nz.shape[2],
    )
    if max(u.shape[1], sizes["npr"]) > MX or not sizes["n"] < sizes["npr"]:
        raise SystemExit(f"step.c steps at most {MX} DOFs with fewer modes than elements")
    args = Args(**sizes)
    args.coef[:] = [float(c) for c in field("coef")]
    for name in DOUBLES:
        setattr(args, name, float(field(name)))
    n, npr, nv = sizes["n"], sizes["npr"], nv
    rows = {  # the index tables' shapes that step.c's strides assume
        "mode_rows": (n, npr),
        "row_modes": (npr, n),
        "e_nz": (npr, nv + 1),
        "et_nz": (nv, npr + 1),
    }
    kept = []
    for name in CONST_ARRAYS + STATE + INT_ARRAYS:
        value = arrays[name] if name in arrays else field(FIELD.get(name, name))
        value = np.ascontiguousarray(value)
        if name in rows and value.shape != rows[name]:
            raise SystemExit(f"{name}: shape {value.shape}, step.c expects {rows[name]}")
        integer = name in INT_ARRAYS
        if value.dtype != (np.int64 if integer else np.float64):
            raise SystemExit(f"{name}: dtype {value.dtype}, step.c reads int64 or float64")
        kept.append(value)  # the pointers below are into these
        kind = ctypes.c_int64 if integer else ctypes.c_double
        setattr(args, name, value.ctypes.data_as(ctypes.POINTER(kind)))
    if member_nz.shape[1] < max(nv, npr):
        raise SystemExit(f"member_nz: {member_nz.shape[1]} rows, fewer than nv or npr")
    return args, kept


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=256)
    parser.add_argument("--warmup", type=int, default=1500, help="vector steps before timing")
    parser.add_argument("--rounds", type=int, default=30)
    parser.add_argument("--lanes", type=int, default=64, choices=(8, 16, 32, 64, 128))
    parser.add_argument("--cc", default=os.environ.get("CC", "cc"))
    opts = parser.parse_args()
    if not _kernel.AVAILABLE:
        raise SystemExit("numba is not installed: pip install -e '.[fast]'")
    if opts.members < _kernel.SOA_MIN_MEMBERS or opts.members % opts.lanes:
        raise SystemExit(
            f"--members must be a multiple of --lanes ({opts.lanes}) and at least "
            f"{_kernel.SOA_MIN_MEMBERS} (fewer take numba's scalar loop)"
        )
    env = gym.make_vec("MaglevBridge-v0", num_envs=opts.members)
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape or (), np.float32)
    for _ in range(opts.warmup):
        env.step(zero)
    task = env.unwrapped.task  # type: ignore[attr-defined]
    packed, scratch, _ = task._kernel_static
    physics = packed.arguments(task, scratch)[: _kernel.N_PHYSICS]

    def field(name: str):
        return _kernel.unpack(physics, name)

    start = {name: np.array(field(name), copy=True) for name in MUTATED}

    def restore() -> None:
        for name in MUTATED:
            field(name)[...] = start[name]

    n_sub = task.n_sub
    restore()
    _kernel.control_step(n_sub, *physics)
    reference = {name: np.array(field(name), copy=True) for name in MUTATED}
    mine = {name: np.array(start[name], copy=True) for name in MUTATED}
    with tempfile.TemporaryDirectory() as tmp:
        lib = build(opts.cc, opts.lanes, Path(tmp) / "step.so", profile=False)
        args, _kept = pack(field, n_sub, mine)
        lib.advance(ctypes.byref(args))
        # Bit for bit, not by value: -0.0 and 0.0 differ here.
        differ = [k for k in MUTATED if mine[k].tobytes() != reference[k].tobytes()]
        on_bridge = float(np.mean(np.any(reference["out_phi"] != 0.0, axis=(1, 2))))
        print(f"{opts.members} members, {n_sub} substeps, {on_bridge:.0%} on the bridge")
        print("C and numba equal to the bit:", "yes" if not differ else f"NO ({differ})")
        numba_s, c_s = [], []
        for _ in range(opts.rounds):
            restore()
            t0 = time.perf_counter()
            _kernel.control_step(n_sub, *physics)
            numba_s.append(time.perf_counter() - t0)
            for name in MUTATED:
                mine[name][...] = start[name]
            t0 = time.perf_counter()
            lib.advance(ctypes.byref(args))
            c_s.append(time.perf_counter() - t0)
        scale = 1e6 / (opts.members * n_sub)
        nb, c = min(numba_s) * scale, min(c_s) * scale
        print(f"us per member and substep: numba {nb:.3f}, C ({opts.lanes} lanes) {c:.3f}")
        print(f"C is {nb / c:.2f} x numba")
        if X86_64:
            prof = build(opts.cc, opts.lanes, Path(tmp) / "step_profile.so", profile=True)
            ticks = (ctypes.c_ulonglong * 16).in_dll(prof, "T")
            for _ in range(opts.rounds):
                for name in MUTATED:
                    mine[name][...] = start[name]
                prof.advance(ctypes.byref(args))
            total = sum(ticks)
            print("share of the C step (time-stamp counter):")
            for i, part in enumerate(PARTS):
                print(f"  {ticks[i] / total:6.1%}  {part}")
    restore()
    env.close()
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
