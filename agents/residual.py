"""Residual policies on a classical base controller: moved to :mod:`maglev_env.control.residual`,
installed with the package (the environments take ``base=`` and ``residual_scale=``);
re-exported here."""

from __future__ import annotations

from maglev_env.control.residual import (
    BASES,
    ResidualController,
    check_residual,
    combine,
    make_base,
)

__all__ = ["BASES", "ResidualController", "check_residual", "combine", "make_base"]
