"""A simply supported beam whose mass-normalised modes are known exactly, and its bridge
files (JSON and CSV): shared by the closed-form tests of the bridge and those of its loader."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import cast

import numpy as np

from maglev_env.physics.bridge import ModalBridge

FloatArray = np.ndarray

# Biggs (1964) / Yang and Yau (1997) beam: L = 25 m, E = 2.87e9 Pa, I = 2.90 m^4, 2303 kg/m.
SPAN_M = 25.0
EI_N_M2 = 2.87e9 * 2.90
MU_KG_M = 2303.0
GRAVITY_M_S2 = 9.81


def beam_frequencies_hz(n_modes: int) -> FloatArray:
    """f_j = (j pi / L)^2 sqrt(EI / mu) / (2 pi)."""
    j = np.arange(1, n_modes + 1)
    return (j * np.pi / SPAN_M) ** 2 * math.sqrt(EI_N_M2 / MU_KG_M) / (2.0 * np.pi)


def beam_shapes(x: FloatArray, n_modes: int) -> FloatArray:
    """Mass-normalised modes sqrt(2 / (mu L)) sin(j pi x / L), (n_modes, x.size)."""
    j = np.arange(1, n_modes + 1)[:, None]
    return math.sqrt(2.0 / (MU_KG_M * SPAN_M)) * np.sin(j * np.pi * np.asarray(x) / SPAN_M)


def raw_scale(j: int) -> float:
    # Arbitrary, different per mode and of alternating sign: a loader that skipped, shared or
    # sign-flipped the normalisation would not recover the exact modes.
    return (-1.0) ** j * (0.5 + j) / math.sqrt(2.0 / (MU_KG_M * SPAN_M))


def beam_modes(
    x_local: FloatArray, n_modes: int, normalised: bool, damped: bool = False
) -> list[dict[str, object]]:
    """Mode records of the beam sampled at x_local (m from the left support).

    Undamped, or with damping ratio 0.01 j for mode j (distinct values for the loader tests).
    """
    shapes = beam_shapes(x_local, n_modes)
    freqs = beam_frequencies_hz(n_modes)
    return [
        {
            "name": f"V{j}",
            "frequency_hz": float(freqs[j - 1]),
            "damping_ratio": 0.01 * j if damped else 0.0,
            "vertical": (shapes[j - 1] * (1.0 if normalised else raw_scale(j))).tolist(),
        }
        for j in range(1, n_modes + 1)
    ]


def beam_file_data(
    n_modes: int, normalised: bool, n_samples: int = 101, damped: bool = False
) -> dict[str, object]:
    x = np.linspace(0.0, SPAN_M, n_samples)
    data: dict[str, object] = {
        "name": "simply supported beam",
        "x_m": x.tolist(),
        "modes": beam_modes(x, n_modes, normalised, damped),
    }
    if not normalised:
        data["mass_normalised"] = False
        data["mass_per_length_kg_m"] = MU_KG_M
    return data


def write_json(path: Path, data: object) -> Path:
    path.write_text(json.dumps(data))
    return path


def csv_text(
    n_modes: int, normalised: bool, n_samples: int = 101, damped: bool = False, x0_m: float = 100.0
) -> str:
    """Long-format CSV of the beam, positions starting at x0_m and listed backwards per mode."""
    x_local = np.linspace(0.0, SPAN_M, n_samples)
    lines = [] if normalised else ["# mass_normalised=false", f"# mass_per_length_kg_m={MU_KG_M!r}"]
    lines.append("mode,frequency_hz,damping_ratio,x_m,vertical")
    for mode in beam_modes(x_local, n_modes, normalised, damped):
        shape = cast(list[float], mode["vertical"])
        for x, z in reversed(list(zip((x0_m + x_local).tolist(), shape, strict=True))):
            lines.append(
                f"{mode['name']},{mode['frequency_hz']!r},{mode['damping_ratio']!r},{x!r},{z!r}"
            )
    return "\n".join(lines) + "\n"


def load_beam(
    path: Path, fmt: str, n_modes: int, normalised: bool, n_samples: int, damped: bool = False
) -> ModalBridge:
    if fmt == "json":
        write_json(path / "beam.json", beam_file_data(n_modes, normalised, n_samples, damped))
        return ModalBridge.from_file(path / "beam.json")
    (path / "beam.csv").write_text(csv_text(n_modes, normalised, n_samples, damped))
    return ModalBridge.from_file(path / "beam.csv")
