"""Array type aliases of the package, for annotations (one definition, imported everywhere)."""

from __future__ import annotations

from typing import TypeAlias

import numpy as np
from numpy.typing import NDArray

__all__ = ["FloatArray"]

FloatArray: TypeAlias = NDArray[np.float64]
"""A float64 array of any shape: states, records, spectra."""
