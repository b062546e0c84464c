"""Skyhook / groundhook controller: moved to :mod:`maglev_env.control.skyhook`, installed with
the package (a residual policy on it runs wherever the environment does); re-exported here."""

from __future__ import annotations

from maglev_env.control.skyhook import (
    DEFAULT_FADE_BAND,
    DEFAULT_GAINS,
    DEFAULT_LATERAL,
    N_BOGIES,
    FloatArray,
    GapEnvelope,
    MemberStates,
    ObservationLayout,
    SkyhookController,
    as_batch,
    check_observation,
)

__all__ = [
    "DEFAULT_FADE_BAND",
    "DEFAULT_GAINS",
    "DEFAULT_LATERAL",
    "N_BOGIES",
    "FloatArray",
    "GapEnvelope",
    "MemberStates",
    "ObservationLayout",
    "SkyhookController",
    "as_batch",
    "check_observation",
]
