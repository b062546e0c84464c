"""Array type aliases of the package, for annotations (one definition, imported everywhere)."""

from __future__ import annotations

from typing import Any, TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["BoolArray", "ComplexArray", "FloatArray", "IndexArray"]

FloatArray: TypeAlias = NDArray[np.float64]
"""A float64 array of any shape: states, records, spectra."""

BoolArray: TypeAlias = NDArray[np.bool_]
"""Flags per member: terminated, truncated, active."""

IndexArray: TypeAlias = NDArray[np.integer[Any]]
"""Indices of members or elements."""

ComplexArray: TypeAlias = NDArray[np.inexact[Any]]
"""Eigenvalues (real where all of them are, as numpy returns them)."""
