"""The layout of the compiled kernels' arguments: :class:`Field`, :class:`Layout`,
:class:`Packed` and :func:`unpack` (the layouts themselves are declared in ``_kernel``).

Every entry point takes a few leading arguments, then ``*pk``, the packed arguments of one
layout. ``Layout.pack`` builds them on the Python side by name, and inside the kernels
``unpack(pk, "name")`` reads one by name: its place, offset, shape and dtype come from the same
declaration, and a name, number of dimensions or dtype that does not match it fails to compile.
numba's dispatch costs some 50-70 ns per argument (type check and unboxing), so what stays
fixed between calls travels in flat buffers:

- slot 0, ``ints`` (int64): the offsets table (a row per buffer field: start, then its shape),
  then the integer constants;
- slot 1, ``consts`` (float64): the constants, packed once;
- slot 2, ``scratch`` (float64): the kernel's own inputs and outputs between its stages;
- slot 3, ``members`` (float64): the per-member constants of the CoupledSystem, its
  ``member_buffer``, located by the views it hands out (``system.soa.kp`` ...: each quantity
  stored with the member axis last, (..., B));
- then one argument per array that changes between calls (fields, state, outputs).

The compiled code holds the slots and rows as constants: this file and the layouts' are among
the kernel sources whose change recompiles every cached kernel (``_jit.KERNEL_SOURCES``).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._jit import AVAILABLE

if AVAILABLE:  # pragma: no cover - depends on the installation
    from numba import from_dtype, types
    from numba.core.errors import TypingError
    from numba.extending import overload


INTS, CONSTS, SCRATCH, MEMBERS, ARG, OUT = "ints", "consts", "scratch", "members", "arg", "out"
BUFFER_SLOTS = {INTS: 0, CONSTS: 1, SCRATCH: 2, MEMBERS: 3}
MAX_NDIM = 4
ROW = 1 + MAX_NDIM  # a row of the offsets table: start, then the shape padded with zeros
F8, I8, B1 = np.float64, np.int64, np.bool_


@dataclass(frozen=True)
class Field:
    """One argument of the kernels.

    ``group``: INTS / CONSTS (packed once from the values given to :meth:`Layout.pack`),
    SCRATCH (the kernel's own, in the scratch buffer), MEMBERS (a view into the CoupledSystem's
    ``member_buffer``, found at ``source``), ARG (its own argument, read from ``source`` on the
    owner at each call) or OUT (its own argument, made fresh for each call). ``shape``: numbers
    and named dimensions, bound when packing: b members, n bridge modes, nv vehicle DOFs,
    nd = n + nv, nc magnets, npr = 2 nc primary elements; the others as the fields say.
    """

    name: str
    group: str
    shape: tuple[int | str, ...] = ()
    dtype: type = F8
    source: str = ""


# name -> (slot in pk, row of the offsets table or -1, number of dimensions, dtype), over all
# layouts (a name means one thing everywhere); and the names each layout's length allows.
_REGISTRY: dict[str, tuple[int, int, int, type]] = {}
_NAMES_BY_LENGTH: dict[int, frozenset[str]] = {}


class Layout:
    """The arguments of a family of kernels, in order: the four buffers, then the ARG fields,
    then the OUT fields. :meth:`extend` appends fields, so the kernels written for a layout
    read the same slots and rows in its extensions (``pk[:base.length]`` is the base's ``pk``)."""

    def __init__(
        self, name: str, fields: tuple[Field, ...], members_source: str = "system.member_buffer"
    ) -> None:
        if not all(part.isidentifier() for part in members_source.split(".")):
            raise ValueError(f"{name}: {members_source!r} is not an attribute path")
        self.name = name
        self.fields = fields
        self.members_source = members_source
        self.buffered = tuple(f for f in fields if f.group in BUFFER_SLOTS)
        self.args = tuple(f for f in fields if f.group == ARG)
        self.outs = tuple(f for f in fields if f.group == OUT)
        self.sources = tuple(f.source for f in self.args)
        groups = [f.group for f in fields if f.group in (ARG, OUT)]
        if groups != sorted(groups):  # ARG before OUT: packing appends the outputs
            raise ValueError(f"{name}: OUT fields must follow the ARG fields")
        slots = {f.name: len(BUFFER_SLOTS) + i for i, f in enumerate(self.args + self.outs)}
        for row, f in enumerate(self.buffered):
            self._register(f, BUFFER_SLOTS[f.group], row)
        for f in self.args + self.outs:
            self._register(f, slots[f.name], -1)
        self.length = len(BUFFER_SLOTS) + len(slots)
        if self.length in _NAMES_BY_LENGTH:
            raise ValueError(f"{name}: another layout has {self.length} arguments")
        _NAMES_BY_LENGTH[self.length] = frozenset(f.name for f in fields)

    @staticmethod
    def _register(f: Field, slot: int, row: int) -> None:
        if f.group in (ARG, MEMBERS) and not f.source:
            raise ValueError(f"{f.name}: {f.group} fields need a source")
        if f.source and not all(part.isidentifier() for part in f.source.split(".")):
            raise ValueError(f"{f.name}: source {f.source!r} is not an attribute path")
        if len(f.shape) > MAX_NDIM:
            raise ValueError(f"{f.name}: at most {MAX_NDIM} dimensions")
        entry = (slot, row, len(f.shape), f.dtype)
        if _REGISTRY.setdefault(f.name, entry) != entry:
            raise ValueError(f"{f.name} is declared twice, in different places")

    def extend(self, name: str, fields: tuple[Field, ...], owner: str = "") -> Layout:
        """This layout plus ``fields``; the sources of its fields are read at ``owner``
        (an attribute path, for example ``"engine."``) on the new layout's owner."""
        base = tuple(
            Field(f.name, f.group, f.shape, f.dtype, owner + f.source if f.source else "")
            for f in self.fields
        )
        order = (*base, *fields)
        # Buffer fields first in the order of their rows, then ARG, then OUT fields.
        ranked = sorted(
            enumerate(order), key=lambda item: (item[1].group in (ARG, OUT), item[1].group == OUT)
        )
        return Layout(name, tuple(f for _, f in ranked), owner + self.members_source)

    def pack(
        self, owner: object, values: Mapping[str, Any], dims: Mapping[str, int] | None = None
    ) -> Packed:
        """Pack the INTS and CONSTS ``values`` (by name), locate the MEMBERS fields on
        ``owner`` and check every field's shape against the dimensions they bind."""
        bound: dict[str, int] = dict(dims or {})
        unknown = set(values) - {f.name for f in self.fields if f.group in (INTS, CONSTS)}
        missing = {f.name for f in self.fields if f.group in (INTS, CONSTS)} - set(values)
        if unknown or missing:
            raise ValueError(f"{self.name}: unknown {sorted(unknown)}, missing {sorted(missing)}")
        members, *live = operator.attrgetter(self.members_source, *self.sources)(owner)
        if members.dtype != F8 or not members.flags.c_contiguous or members.ndim != 1:
            raise ValueError(f"{self.members_source} must be a contiguous float64 vector")
        parts: dict[str, list[np.ndarray]] = {INTS: [], CONSTS: []}
        sizes = {INTS: len(self.buffered) * ROW, CONSTS: 0, SCRATCH: 0}
        table = np.zeros((len(self.buffered), ROW), dtype=I8)
        for row, f in enumerate(self.buffered):
            if f.group == SCRATCH:
                continue
            if f.group == MEMBERS:
                value = operator.attrgetter(f.source)(owner)
                start = _offset_in(value, members, f)
            else:
                value = np.asarray(values[f.name], dtype=f.dtype)
                start = sizes[f.group]
                sizes[f.group] += value.size
                parts[f.group].append(value.ravel())
            table[row, 0] = start
            table[row, 1 : 1 + value.ndim] = _bind(f, np.shape(value), bound)
        for f, value in zip(self.args, live, strict=True):
            _check_arg(f, value, bound)
        for row, f in enumerate(self.buffered):
            if f.group == SCRATCH:
                shape = _resolve(f, bound)
                table[row, 0] = sizes[SCRATCH]
                table[row, 1 : 1 + len(shape)] = shape
                sizes[SCRATCH] += math.prod(shape)
        outs = tuple(_resolve(f, bound) for f in self.outs)
        ints = np.concatenate([table.ravel(), *parts[INTS]]).astype(I8)
        consts = np.concatenate([np.zeros(0), *parts[CONSTS]]).astype(F8)
        return Packed(self, ints, consts, sizes[SCRATCH], outs)


def _bind(f: Field, shape: tuple[int, ...], bound: dict[str, int]) -> tuple[int, ...]:
    """Check ``shape`` against ``f.shape``, binding the named dimensions not yet bound."""
    if len(shape) != len(f.shape):
        raise ValueError(f"{f.name}: {len(f.shape)} dimensions declared, got shape {shape}")
    for want, got in zip(f.shape, shape, strict=True):
        size = bound.setdefault(want, got) if isinstance(want, str) else want
        if size != got:
            raise ValueError(f"{f.name}: shape {shape} does not match {f.shape} ({want}={size})")
    return shape


def _resolve(f: Field, bound: Mapping[str, int]) -> tuple[int, ...]:
    try:
        return tuple(bound[d] if isinstance(d, str) else d for d in f.shape)
    except KeyError as exc:
        raise ValueError(f"{f.name}: dimension {exc} is not bound by any field") from None


def _offset_in(value: np.ndarray, buffer: np.ndarray, f: Field) -> int:
    """Offset of the view ``value`` in ``buffer`` (elements)."""
    if value.size == 0:  # no bridge modes: nothing to read
        return 0
    start = value.__array_interface__["data"][0] - buffer.__array_interface__["data"][0]
    if (
        not np.shares_memory(value, buffer)
        or value.dtype != F8
        or not value.flags.c_contiguous
        or start % value.itemsize
        or start + value.nbytes > buffer.nbytes
    ):
        raise ValueError(f"{f.source} must be a contiguous float64 view into the member buffer")
    return start // value.itemsize


def _check_arg(f: Field, value: Any, bound: dict[str, int]) -> None:
    if not f.shape:
        if not isinstance(value, (float, np.floating)):
            raise ValueError(f"{f.source} must be a float, got {type(value).__name__}")
        return
    if not isinstance(value, np.ndarray) or value.dtype != f.dtype:
        raise ValueError(f"{f.source} must be a {np.dtype(f.dtype)} array")
    _bind(f, value.shape, bound)


class Packed:
    """A layout packed for one owner: the INTS and CONSTS buffers, the scratch size and the
    shapes of the OUT fields.

    ``arguments(owner, scratch)`` gives ``pk`` without the OUT fields (the buffers, then the
    ARG fields read on ``owner``), ``outputs()`` fresh OUT arrays by name, in the layout's
    order. Both are generated from the layout as plain Python (attribute loads, np.empty): an
    attrgetter over the same dotted paths took 1.3 us a call against 0.4 us, on a single
    environment step of some 20 us.
    """

    def __init__(
        self,
        layout: Layout,
        ints: np.ndarray,
        consts: np.ndarray,
        scratch_size: int,
        outs: tuple[tuple[int, ...], ...],
    ) -> None:
        self.layout = layout
        self.ints = ints
        self.consts = consts
        self.scratch_size = scratch_size
        self.outs = outs
        self._scratch: dict[str, tuple[int, int, tuple[int, ...]]] = {}  # start, stop, shape
        table = ints[: len(layout.buffered) * ROW].reshape(-1, ROW).tolist()
        for f, (start, *dims) in zip(layout.buffered, table, strict=True):
            if f.group == SCRATCH:
                shape = tuple(dims[: len(f.shape)])
                self._scratch[f.name] = (start, start + math.prod(shape), shape)
        self._generate()

    def _generate(self) -> None:
        layout = self.layout
        reads = ", ".join(f"o.{s}" for s in (layout.members_source, *layout.sources))
        self.arguments: Callable[[object, np.ndarray], tuple] = eval(
            f"lambda o, scratch: (ints, consts, scratch, {reads})",
            {"ints": self.ints, "consts": self.consts},
        )
        made = ", ".join(
            f"{f.name!r}: empty({shape!r}, {np.dtype(f.dtype).name})"
            for f, shape in zip(layout.outs, self.outs, strict=True)
        )
        dtypes = {np.dtype(t).name: t for t in (F8, I8, B1)}
        self.outputs: Callable[[], dict[str, np.ndarray]] = eval(
            f"lambda: {{{made}}}", {"empty": np.empty, **dtypes}
        )

    def __getstate__(self) -> dict[str, Any]:  # the generated functions do not pickle
        return {k: v for k, v in self.__dict__.items() if k not in ("arguments", "outputs")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._generate()

    def view(self, scratch: np.ndarray, name: str) -> np.ndarray:
        """A SCRATCH field of ``scratch`` (what the kernel reads or wrote there): ``unpack``
        with the offsets read once."""
        start, stop, shape = self._scratch[name]
        return scratch[start:stop].reshape(shape)


def unpack(pk: tuple, name: str) -> Any:
    """Field ``name`` of the packed arguments ``pk``: a view of its buffer in its shape (a
    number for a scalar), or its own argument. Compiled for each literal ``name`` (below)."""
    slot, row, ndim, _ = _REGISTRY[name]
    if row < 0:
        return pk[slot]
    start, *shape = (int(x) for x in pk[0][row * ROW : row * ROW + 1 + ndim])
    buffer = pk[slot]
    if ndim == 0:
        return buffer[start]
    return buffer[start : start + math.prod(shape)].reshape(shape)


if AVAILABLE:  # pragma: no cover - runs at compile time

    @overload(unpack, prefer_literal=True)
    def _unpack_compiled(pk, name):
        """``unpack`` in compiled code: slot, row and rank are constants of the declaration."""
        if not isinstance(name, types.StringLiteral):
            raise TypingError("unpack(pk, name) needs a literal field name")
        key = name.literal_value
        if key not in _NAMES_BY_LENGTH.get(len(pk), ()):
            raise TypingError(f"{key!r} is not a field of a layout with {len(pk)} arguments")
        slot, row, ndim, dtype = _REGISTRY[key]
        arg = pk.types[slot]
        if row < 0:
            rank, kind = (arg.ndim, arg.dtype) if isinstance(arg, types.Array) else (0, arg)
            if rank != ndim or kind != from_dtype(np.dtype(dtype)):
                raise TypingError(f"{key}: declared {ndim}-d {np.dtype(dtype)}, got {arg}")

            def impl_arg(pk, name):
                return pk[slot]

            return impl_arg
        o = row * ROW
        if ndim == 0:

            def impl0(pk, name):
                return pk[slot][pk[0][o]]

            return impl0
        if ndim == 1:

            def impl1(pk, name):
                s = pk[0][o]
                return pk[slot][s : s + pk[0][o + 1]]

            return impl1
        if ndim == 2:

            def impl2(pk, name):
                t = pk[0]
                s, d0, d1 = t[o], t[o + 1], t[o + 2]
                return pk[slot][s : s + d0 * d1].reshape((d0, d1))

            return impl2
        if ndim == 3:

            def impl3(pk, name):
                t = pk[0]
                s, d0, d1, d2 = t[o], t[o + 1], t[o + 2], t[o + 3]
                return pk[slot][s : s + d0 * d1 * d2].reshape((d0, d1, d2))

            return impl3

        def impl4(pk, name):
            t = pk[0]
            s, d0, d1, d2, d3 = t[o], t[o + 1], t[o + 2], t[o + 3], t[o + 4]
            return pk[slot][s : s + d0 * d1 * d2 * d3].reshape((d0, d1, d2, d3))

        return impl4
