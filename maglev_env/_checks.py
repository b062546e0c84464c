"""Argument checks shared by the metrics modules, with the errors their functions raise."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from .arrays import FloatArray


def finite_scalar(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return v


def positive_scalar(name: str, value: object) -> float:
    v = finite_scalar(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def finite_array(name: str, value: ArrayLike, min_ndim: int = 1) -> FloatArray:
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of finite real numbers") from None
    if x.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} dimension(s), got {x.ndim}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must contain only finite values (no NaN or inf)")
    return x


def signal_1d(name: str, value: ArrayLike, min_samples: int = 1) -> FloatArray:
    x = finite_array(name, value)
    if x.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {x.shape}")
    if x.size < min_samples:
        raise ValueError(f"{name} must have at least {min_samples} samples, got {x.size}")
    return x
