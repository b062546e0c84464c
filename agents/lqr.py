"""Discrete LQR and LQG controllers: moved to :mod:`maglev_env.control.lqr`, installed with the
package (a residual policy on the LQG runs wherever the environment does); re-exported here."""

from __future__ import annotations

from maglev_env.control.lqr import (
    DEFAULT_BAND,
    DEFAULT_RIDE,
    DEFAULT_SCALES,
    DESIGN_WEIGHTS,
    INTEGRAL_TIME_S,
    NOISE_FLOOR,
    RAIL_CORNER_HZ,
    WIND_CORNER_HZ,
    DesignScales,
    Filter,
    FloatArray,
    KalmanFilter,
    LQGController,
    LQRController,
    LQRDesign,
    PhysicalModel,
    _sos_state_space,
    design_kalman,
    design_lqr,
    physical_model,
)

__all__ = [
    "DEFAULT_BAND",
    "DEFAULT_RIDE",
    "DEFAULT_SCALES",
    "DESIGN_WEIGHTS",
    "INTEGRAL_TIME_S",
    "NOISE_FLOOR",
    "RAIL_CORNER_HZ",
    "WIND_CORNER_HZ",
    "DesignScales",
    "Filter",
    "FloatArray",
    "KalmanFilter",
    "LQGController",
    "LQRController",
    "LQRDesign",
    "PhysicalModel",
    "_sos_state_space",
    "design_kalman",
    "design_lqr",
    "physical_model",
]
