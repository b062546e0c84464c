"""Modal model of the guideway bridge (Kwon et al. 2008, Eq. 1-2).

The deck displacements are sums of mass-normalised modes (Eq. 1),
``[y_g, z_g, theta_g](x, t) = sum_i [phi_y_i(x), phi_z_i(x), phi_t_i(x)] q_i(t)``, with
T = 1/2 sum q_i'^2, V = 1/2 sum w_i^2 q_i^2, D = 1/2 sum 2 zeta_i w_i q_i'^2 (Eq. 2).
"Mass-normalised" means int (m phi_z^2 + m phi_y^2 + I_m phi_t^2) dx = 1, so shapes are in
m/sqrt(kg) (rad/sqrt(kg m^2) for torsion) and q_i in sqrt(kg) m.

The deck runs from x = 0 to x = length_m; off the deck (approach and exit on rigid ground) every
shape is zero. Shapes are held on a uniform grid and evaluated by linear interpolation.

Bridge files (:meth:`ModalBridge.from_file`) carry the modal data of any bridge, for example
exported from finite element software:

JSON::

    {"name": "my bridge",
     "x_m": [0.0, 1.0, ...],                 # sample positions along the deck (m)
     "mass_normalised": true,                # or false with the two entries below
     "mass_per_length_kg_m": 5000.0,         # used to normalise when mass_normalised is false
     "torsional_inertia_kg_m2_per_m": 7.0e4,
     "modes": [{"name": "V1", "frequency_hz": 0.25, "damping_ratio": 0.01,
                "vertical": [...], "lateral": [...], "torsional": [...]}]}

CSV (long format, one row per mode and sample; components that are absent are zero; lines
starting with ``#`` may hold ``key=value`` entries with the same keys as the JSON)::

    # mass_normalised=false
    # mass_per_length_kg_m=2303
    mode,frequency_hz,damping_ratio,x_m,vertical,lateral,torsional
    V1,4.78,0.0,0.0,0.0,0.0,0.0
    ...

Positions are measured from the first sample, which becomes x = 0. Files are UTF-8 text (a
byte-order mark, as spreadsheet programs write, is accepted); values are numbers (``true`` is
not one); a mode needs a finite frequency of at least ``MIN_FREQUENCY_HZ`` and at least one
non-zero shape component; two modes with the same frequency and shape are refused (a duplicate
would count the mode twice), and the deck must be at least ``MIN_DECK_LENGTH_M`` long.

Modal mass check. Shapes in a file marked mass-normalised (the default) must have unit modal
mass; a file of unit-amplitude shapes (a common FE export) would otherwise pass for a bridge
thousands of times lighter than it is, and give plausible-looking nonsense. Each mode's

    M_i = int (m (phi_z^2 + phi_y^2) + I_m phi_t^2) dx

is checked against 1:

- with ``mass_per_length_kg_m`` in the file (m, and I_m if given), M_i must lie within
  ``MODAL_MASS_TOLERANCE`` = [0.5, 2]. The file's m is a mean over the deck; the factor leaves
  room for a deck mass that varies along the span (a mode concentrated on a part of the deck
  twice as heavy as the mean has M_i = 2), while shapes in another unit or normalisation are
  off by orders of magnitude (unit-amplitude shapes of a 25 m beam of 2.3 t/m: M_i = 2.9e4).
  A mode with a torsional component and no I_m in the file is checked against the upper bound
  only, m int (phi_z^2 + phi_y^2) dx <= 2, since its torsional share is unknown;
- without it, each mode implies the uniform deck mass m_i = 1 / int (phi_z^2 + phi_y^2) dx
  (the deck mass for a mode without torsion, an upper bound of it otherwise), and torsional
  components the inertia I_i = 1 / int phi_t^2 dx. They must lie in ``DECK_MASS_RANGE_KG_M``
  = [10, 1e6] kg/m and ``DECK_INERTIA_RANGE_KG_M2_M`` = [0.1, 1e9] kg m^2/m (the upper ends
  only for modes of one family), which contain every real deck by a wide margin:
  unit-amplitude shapes imply about 2 / L kg/m, below 10 kg/m for any deck longer than 0.2 m.

Shapes that fail either check are in another normalisation: give ``mass_normalised: false``
with the deck mass, and the loader normalises them.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..arrays import FloatArray
from .params import PaperBridgeParams

GRID_POINTS = 2001
"""Samples of the uniform grid on which shapes are held (linear interpolation between them)."""

COMPONENTS = ("vertical", "lateral", "torsional")

MIN_FREQUENCY_HZ = 0.01
"""Lowest mode frequency accepted (Hz): a 100 s period. The slowest modes of the longest
suspension bridges are near 0.05 Hz; far lower values are unit errors, and the static deflection
under the vehicle, which grows as 1 / f^2, would be meaningless."""

MIN_DECK_LENGTH_M = 1.0
"""Shortest deck a bridge file may describe (m); positions are in metres."""

MODAL_MASS_TOLERANCE = (0.5, 2.0)
"""Range of the modal mass of a mass-normalised mode against the file's deck mass (module
docstring)."""

DECK_MASS_RANGE_KG_M = (10.0, 1.0e6)
"""Deck mass per metre (kg/m) that mass-normalised shapes may imply without a deck mass in the
file (module docstring)."""

DECK_INERTIA_RANGE_KG_M2_M = (0.1, 1.0e9)
"""Torsional inertia per metre (kg m^2/m) that mass-normalised torsional shapes may imply
without one in the file (module docstring)."""

_DENSE_PROJECTION_ELEMENTS = 1 << 22
"""Largest shapes x nodes product (32 MB of float64) projected with dense hat functions."""

_DUPLICATE_RTOL = 1e-9
"""Relative tolerance on frequency and shape under which two modes count as one."""


class BridgeFileError(ValueError):
    """A bridge file that cannot be read as modal data."""


@dataclass(frozen=True)
class ModalBridge:
    """Mass-normalised modes of a guideway bridge.

    Attributes:
        name: a label.
        length_m: deck length (m); the deck spans x in [0, length_m].
        vertical: phi_z (n_modes x n_grid), m/sqrt(kg), on a uniform grid over [0, length_m].
        lateral: phi_y (n_modes x n_grid), m/sqrt(kg), positive to +y.
        torsional: phi_t (n_modes x n_grid), rad/sqrt(kg m^2), positive about +x.
        frequencies_hz: natural frequencies f_i (Hz).
        damping_ratios: structural damping ratios zeta_i (-).
        mode_names: one label per mode.
        main_span_m: (start, end) of the span whose midspan and quarter point are reported (m);
            None for the whole deck.
    """

    name: str
    length_m: float
    vertical: FloatArray
    lateral: FloatArray
    torsional: FloatArray
    frequencies_hz: FloatArray
    damping_ratios: FloatArray
    mode_names: tuple[str, ...]
    main_span_m: tuple[float, float] | None = None
    _shape_table: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0):
            raise ValueError(f"length_m must be a finite number > 0 m, got {self.length_m!r}")
        n = len(self.mode_names)
        for comp in COMPONENTS:
            arr = np.asarray(getattr(self, comp), dtype=float)
            if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] < 2:
                raise ValueError(
                    f"{comp} shapes must be (n_modes={n}) x (n_grid >= 2), got {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"{comp} shapes must be finite")
            object.__setattr__(self, comp, arr)
        f = np.asarray(self.frequencies_hz, dtype=float).reshape(-1)
        z = np.asarray(self.damping_ratios, dtype=float).reshape(-1)
        if f.size != n or not np.all(np.isfinite(f)) or np.any(f < MIN_FREQUENCY_HZ):
            raise ValueError(
                f"frequencies_hz must be {n} finite numbers >= {MIN_FREQUENCY_HZ:g} Hz, got {f}"
            )
        if z.size != n or not np.all(np.isfinite(z)) or np.any((z < 0) | (z >= 1)):
            raise ValueError(f"damping_ratios must be {n} numbers in [0, 1), got {z}")
        if self.main_span_m is not None:
            start, end = (float(v) for v in self.main_span_m)
            if not 0.0 <= start < end <= self.length_m:
                raise ValueError(
                    f"main_span_m must satisfy 0 <= start < end <= length_m, got "
                    f"{self.main_span_m!r}"
                )
        object.__setattr__(self, "frequencies_hz", f)
        object.__setattr__(self, "damping_ratios", z)
        # (n_grid, 3, n_modes): one gather gives all components of all modes at a point.
        table = np.stack([self.vertical, self.lateral, self.torsional], axis=0).transpose(2, 0, 1)
        object.__setattr__(self, "_shape_table", np.ascontiguousarray(table))

    @property
    def n_modes(self) -> int:
        return len(self.mode_names)

    @property
    def grid_m(self) -> FloatArray:
        return np.linspace(0.0, self.length_m, self.vertical.shape[1])

    @property
    def midspan_m(self) -> float:
        """Midspan of the reported span (m)."""
        start, end = self.main_span_m or (0.0, self.length_m)
        return 0.5 * (start + end)

    @property
    def quarter_point_m(self) -> float:
        """First quarter point of the reported span (m)."""
        start, end = self.main_span_m or (0.0, self.length_m)
        return start + 0.25 * (end - start)

    @property
    def omega(self) -> FloatArray:
        """Natural circular frequencies w_i (rad/s)."""
        return 2.0 * np.pi * self.frequencies_hz

    def shapes_at(self, x: float | FloatArray) -> FloatArray:
        """Mode shapes at positions ``x`` (m): array of shape x.shape + (3, n_modes).

        Component axis: 0 vertical, 1 lateral, 2 torsional. Zero off the deck.
        """
        x = np.asarray(x, dtype=float)
        n_grid = self._shape_table.shape[0]
        s = x * ((n_grid - 1) / self.length_m)
        on = (s >= 0.0) & (s <= n_grid - 1)
        s = np.clip(s, 0.0, n_grid - 1)
        i0 = np.minimum(s.astype(np.intp), n_grid - 2)
        w = (s - i0)[..., None, None]
        out = self._shape_table[i0] * (1.0 - w) + self._shape_table[i0 + 1] * w
        return out * on[..., None, None]

    def modal_integrals(self) -> FloatArray:
        """int phi_c_i^2 dx over the deck, (3, n_modes): the G coefficients of Eq. 5."""
        x = self.grid_m
        return np.stack(
            [np.trapezoid(getattr(self, c) ** 2, x, axis=1) for c in COMPONENTS], axis=0
        )

    def nodal_projection(self, nodes_m: FloatArray) -> FloatArray:
        """Matrix P (3, n_modes, n_nodes) with P[c, i, k] = int_deck phi_c_i(x) N_k(x) dx.

        N_k are the hat functions of linear interpolation between wind nodes, so a load per
        metre f(x) = sum_k f_k N_k(x) has modal force sum_k P[c, i, k] f_k (Eq. 7), integrated
        by the trapezoidal rule on the shape grid (exact for nodes on grid points, otherwise to
        about 1e-6 relative for the 25 m wind nodes on the paper's bridge).
        """
        x = self.grid_m
        nodes = np.asarray(nodes_m, dtype=float).reshape(-1)
        k = nodes.size
        shapes = np.stack([getattr(self, c) for c in COMPONENTS], axis=0)  # (3, n, grid)
        if shapes.size * k <= _DENSE_PROJECTION_ELEMENTS:
            # Every hat sampled on the whole grid: the reference arithmetic, kept where it is
            # cheap so that ordinary decks give the same results to the last bit.
            eye = np.eye(k)
            # np.interp holds the end values beyond the nodes.
            hats = np.stack([np.interp(x, nodes, eye[i]) for i in range(k)], axis=0)
            return np.trapezoid(shapes[:, :, None, :] * hats[None, None, :, :], x, axis=-1)
        from scipy.sparse import csr_matrix  # imported on use: slow to import

        # A long deck has hundreds of thousands of nodes, and grid x nodes hats would take
        # terabytes; but each grid point lies in one node interval, so only two hats are
        # non-zero there: a sparse (grid, nodes) matrix. Beyond the end nodes the end hat is
        # 1, as above. Same integral, to round-off.
        if k == 1:
            rows, cols, vals = np.arange(x.size), np.zeros(x.size, dtype=np.intp), np.ones(x.size)
        else:
            j = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, k - 2)
            frac = np.clip((x - nodes[j]) / (nodes[j + 1] - nodes[j]), 0.0, 1.0)
            rows = np.concatenate([np.arange(x.size)] * 2)
            cols = np.concatenate([j, j + 1])
            vals = np.concatenate([1.0 - frac, frac])
        sparse_hats = csr_matrix((vals, (rows, cols)), shape=(x.size, k))
        # Trapezoidal weights of the grid: int f dx = sum_g w_g f(x_g).
        dx = np.diff(x)
        weights = np.zeros(x.size)
        weights[:-1] += 0.5 * dx
        weights[1:] += 0.5 * dx
        weighted = (shapes * weights).reshape(-1, x.size)
        return np.asarray(sparse_hats.T @ weighted.T).T.reshape(3, self.n_modes, k)

    def select(self, indices: list[int] | FloatArray) -> ModalBridge:
        """A bridge with a subset of the modes, in the given order."""
        idx = np.asarray(indices, dtype=int)
        if idx.size and (idx.min() < 0 or idx.max() >= self.n_modes):
            raise ValueError(f"mode indices must be in [0, {self.n_modes - 1}], got {idx}")
        return ModalBridge(
            name=self.name,
            length_m=self.length_m,
            vertical=self.vertical[idx],
            lateral=self.lateral[idx],
            torsional=self.torsional[idx],
            frequencies_hz=self.frequencies_hz[idx],
            damping_ratios=self.damping_ratios[idx],
            mode_names=tuple(self.mode_names[i] for i in idx),
            main_span_m=self.main_span_m,
        )

    @classmethod
    def from_samples(
        cls,
        name: str,
        x_m: FloatArray,
        modes: list[dict],
        mass_per_length_kg_m: float | None = None,
        torsional_inertia_kg_m2_per_m: float | None = None,
        n_grid: int = GRID_POINTS,
        mass_normalised: bool | None = None,
    ) -> ModalBridge:
        """Build from shapes sampled at ``x_m`` (strictly increasing, at least 2 points).

        Each mode is a dict with ``name``, ``frequency_hz``, ``damping_ratio`` and any of
        ``vertical``, ``lateral``, ``torsional`` (sample values). Shapes are resampled to a
        uniform grid by cubic splines (exact at the samples). ``mass_normalised`` False
        normalises them to unit modal mass with ``mass_per_length_kg_m`` (and
        ``torsional_inertia_kg_m2_per_m`` for torsion); True takes them as mass-normalised and
        checks their modal mass (module docstring), against ``mass_per_length_kg_m`` when
        given. None: False when ``mass_per_length_kg_m`` is given, else True.
        """
        # Huge sample values overflow in the splines and integrals: every result is checked
        # for finiteness below, and refused with a message, instead of warning on the way.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return cls._from_checked_samples(
                name,
                x_m,
                modes,
                mass_per_length_kg_m,
                torsional_inertia_kg_m2_per_m,
                n_grid,
                mass_normalised,
            )

    @classmethod
    def _from_checked_samples(
        cls,
        name: str,
        x_m: FloatArray,
        modes: list[dict],
        mass_per_length_kg_m: float | None,
        torsional_inertia_kg_m2_per_m: float | None,
        n_grid: int,
        mass_normalised: bool | None,
    ) -> ModalBridge:
        x, length = _checked_positions(x_m)
        if not modes:
            raise BridgeFileError("modes must hold at least one mode")
        if mass_normalised is None:
            mass_normalised = mass_per_length_kg_m is None
        grid = np.linspace(0.0, length, n_grid)
        shapes = {c: np.zeros((len(modes), n_grid)) for c in COMPONENTS}
        names, freqs, damps = [], [], []
        for i, mode in enumerate(modes):
            label, freq, damp = _checked_mode(mode, i, x, grid, shapes)
            names.append(label)
            freqs.append(freq)
            damps.append(damp)
        m = None if mass_per_length_kg_m is None else float(mass_per_length_kg_m)
        if m is not None and not (math.isfinite(m) and m > 0):
            raise BridgeFileError(f"mass_per_length_kg_m must be > 0 kg/m, got {m}")
        i_m = (
            None if torsional_inertia_kg_m2_per_m is None else float(torsional_inertia_kg_m2_per_m)
        )
        if i_m is not None and not (math.isfinite(i_m) and i_m > 0):
            raise BridgeFileError(f"torsional_inertia_kg_m2_per_m must be > 0 kg m^2/m, got {i_m}")
        _normalise_shapes(names, shapes, grid, m, i_m, mass_normalised)
        _check_duplicates(names, np.asarray(freqs), shapes)
        return cls(
            name=name,
            length_m=length,
            vertical=shapes["vertical"],
            lateral=shapes["lateral"],
            torsional=shapes["torsional"],
            frequencies_hz=np.asarray(freqs),
            damping_ratios=np.asarray(damps),
            mode_names=tuple(names),
        )

    @classmethod
    def from_file(cls, path: str | Path) -> ModalBridge:
        """Load modal data from a ``.json`` or ``.csv`` file (format in the module docstring)."""
        path = Path(path)
        if not path.is_file():
            raise BridgeFileError(f"bridge file {str(path)!r} does not exist")
        suffix = path.suffix.lower()
        try:
            if suffix == ".json":
                return _from_json(path)
            if suffix == ".csv":
                return _from_csv(path)
        except BridgeFileError as exc:
            raise BridgeFileError(f"bridge file {str(path)!r}: {exc}") from None
        raise BridgeFileError(f"bridge file {str(path)!r}: extension must be .json or .csv")


def _number(value: object, what: str) -> float:
    """A number from a file: JSON numbers or numeric text; not ``true`` (which float() reads
    as 1) nor null."""
    if isinstance(value, str):
        try:
            return float(value.strip())
        except ValueError:
            raise BridgeFileError(f"{what} must be a number, got {value!r}") from None
    if isinstance(value, (bool, np.bool_)) or not isinstance(
        value, (int, float, np.integer, np.floating)
    ):
        raise BridgeFileError(f"{what} must be a number, got {value!r}")
    return float(value)


def _vector(values: object, what: str) -> FloatArray:
    """A flat list (or 1-D array) of numbers, as floats."""
    if isinstance(values, np.ndarray):
        if values.ndim != 1 or not (
            np.issubdtype(values.dtype, np.floating) or np.issubdtype(values.dtype, np.integer)
        ):
            raise BridgeFileError(f"{what} must be a list of numbers")
        return values.astype(float)
    if not isinstance(values, (list, tuple)) or not all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in values
    ):
        raise BridgeFileError(f"{what} must be a list of numbers")
    return np.asarray(values, dtype=float)


def _check_modal_mass(
    names: list[str],
    translation: FloatArray,
    torsion: FloatArray,
    m: float | None,
    i_m: float | None,
) -> None:
    """BridgeFileError unless mass-normalised shapes have a plausible modal mass (module
    docstring); ``translation`` and ``torsion`` are int phi_z^2 + phi_y^2 dx and int phi_t^2 dx
    per mode."""
    hint = (
        "if the shapes are not mass-normalised (e.g. unit amplitude), give mass_normalised: "
        "false with mass_per_length_kg_m (and torsional_inertia_kg_m2_per_m for torsion)"
    )
    lo, hi = MODAL_MASS_TOLERANCE
    for label, t, r in zip(names, translation, torsion, strict=True):
        if m is not None:
            if r > 0 and i_m is None:
                modal, known = m * t, "at least"  # the torsional share is unknown
            else:
                modal, known = m * t + (i_m or 0.0) * r, "is"
            if modal > hi or (known == "is" and modal < lo):
                raise BridgeFileError(
                    f"mode {label!r}: modal mass int m phi^2 + I phi_t^2 dx {known} {modal:.3g} "
                    f"with mass_per_length_kg_m = {m:g}, a factor {max(modal, 1 / modal):.3g} "
                    f"from the 1 of mass-normalised shapes (allowed {lo:g} to {hi:g}); {hint}"
                )
            continue
        for value, kind, (low, high), unit, alone in (
            (t, "deck mass", DECK_MASS_RANGE_KG_M, "kg/m", r == 0),
            (r, "torsional inertia", DECK_INERTIA_RANGE_KG_M2_M, "kg m^2/m", t == 0),
        ):
            if value == 0:
                continue
            implied = 1.0 / value
            if implied < low or (alone and implied > high):
                factor = low / implied if implied < low else implied / high
                raise BridgeFileError(
                    f"mode {label!r}: mass-normalised shapes imply a {kind} of {implied:.3g} "
                    f"{unit}, a factor {factor:.3g} outside the {low:g} to {high:g} {unit} of "
                    f"real decks; {hint}"
                )


def _check_duplicates(names: list[str], freqs: FloatArray, shapes: dict[str, FloatArray]) -> None:
    """BridgeFileError if two modes have the same frequency and shape (up to sign)."""
    stacked = np.concatenate([shapes[c] for c in COMPONENTS], axis=1)
    scale = np.abs(stacked).max(axis=1)
    for i in range(len(names)):
        close = np.flatnonzero(np.abs(freqs[i + 1 :] - freqs[i]) <= _DUPLICATE_RTOL * freqs[i])
        for j in close + i + 1:
            tol = _DUPLICATE_RTOL * max(scale[i], scale[j])
            for sign in (1.0, -1.0):
                if np.all(np.abs(stacked[i] - sign * stacked[j]) <= tol):
                    raise BridgeFileError(
                        f"modes {names[i]!r} and {names[j]!r} have the same frequency "
                        f"({freqs[i]:g} Hz) and shape: a duplicate would count the mode twice"
                    )


def _checked_positions(x_m: FloatArray) -> tuple[FloatArray, float]:
    """The sample positions from 0 and the deck length; BridgeFileError when they are not
    increasing, finite, or span less than MIN_DECK_LENGTH_M."""
    x = _vector(x_m, "x_m")
    if x.size < 2 or not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
        raise BridgeFileError("x_m must be at least 2 finite, strictly increasing positions")
    x = x - x[0]
    length = float(x[-1])
    if not math.isfinite(length):
        raise BridgeFileError("x_m spans more than a float holds")
    if length < MIN_DECK_LENGTH_M:
        raise BridgeFileError(
            f"x_m spans {length:g} m; a deck must be at least {MIN_DECK_LENGTH_M:g} m long "
            f"(positions are in metres)"
        )
    return x, length


def _checked_mode(
    mode: dict, i: int, x: FloatArray, grid: FloatArray, shapes: dict[str, FloatArray]
) -> tuple[str, float, float]:
    """(label, frequency, damping ratio) of mode ``i``, its shapes resampled on ``grid`` into
    row i of ``shapes`` (a cubic spline from 4 samples on, else linear)."""
    from scipy.interpolate import CubicSpline  # imported on use: slow to import

    label = str(mode.get("name", f"mode {i + 1}"))
    for key in ("frequency_hz", "damping_ratio"):
        if key not in mode:
            raise BridgeFileError(f"mode {label!r}: missing {key}")
    freq = _number(mode["frequency_hz"], f"mode {label!r}: frequency_hz")
    damp = _number(mode["damping_ratio"], f"mode {label!r}: damping_ratio")
    if not math.isfinite(freq):
        raise BridgeFileError(
            f"mode {label!r}: frequency_hz must be a finite number > 0 Hz, got {freq} (not finite)"
        )
    if freq <= 0:
        raise BridgeFileError(f"mode {label!r}: frequency_hz must be > 0 Hz, got {freq}")
    if freq < MIN_FREQUENCY_HZ:
        raise BridgeFileError(
            f"mode {label!r}: frequency_hz must be >= {MIN_FREQUENCY_HZ:g} Hz (a 100 s "
            f"period), got {freq:g}"
        )
    if not (math.isfinite(damp) and 0 <= damp < 1):
        raise BridgeFileError(f"mode {label!r}: damping_ratio must be in [0, 1), got {damp}")
    present = [c for c in COMPONENTS if c in mode and mode[c] is not None]
    if not present:
        raise BridgeFileError(f"mode {label!r}: needs at least one of {COMPONENTS}")
    for c in present:
        values = _vector(mode[c], f"mode {label!r}: {c}")
        if values.size != x.size:
            raise BridgeFileError(
                f"mode {label!r}: {c} has {values.size} samples, x_m has {x.size}"
            )
        if not np.all(np.isfinite(values)):
            raise BridgeFileError(f"mode {label!r}: {c} must be finite")
        try:
            shapes[c][i] = (
                CubicSpline(x, values)(grid) if x.size >= 4 else np.interp(grid, x, values)
            )
        except ValueError as exc:  # the spline's slopes overflow
            raise BridgeFileError(f"mode {label!r}: {c} cannot be interpolated ({exc})") from None
        if not np.all(np.isfinite(shapes[c][i])):
            raise BridgeFileError(f"mode {label!r}: {c} values are too large")
    if not any(np.any(shapes[c][i] != 0.0) for c in COMPONENTS):
        raise BridgeFileError(f"mode {label!r}: every shape component is zero")
    return label, freq, damp


def _normalise_shapes(
    names: list[str],
    shapes: dict[str, FloatArray],
    grid: FloatArray,
    m: float | None,
    i_m: float | None,
    mass_normalised: bool,
) -> None:
    """Check (mass-normalised shapes) or make (from m and i_m) unit modal masses, in place."""
    translation = np.trapezoid(shapes["vertical"] ** 2 + shapes["lateral"] ** 2, grid, axis=1)
    torsion = np.trapezoid(shapes["torsional"] ** 2, grid, axis=1)
    for label, t, r in zip(names, translation, torsion, strict=True):
        if not (math.isfinite(t + r) and t + r > 0):
            raise BridgeFileError(
                f"mode {label!r}: shape values too {'large' if t + r else 'small'} for their "
                f"squares to be integrated in floating point"
            )
    if mass_normalised:
        _check_modal_mass(names, translation, torsion, m, i_m)
        return
    if m is None:
        raise BridgeFileError("mass_normalised is false but mass_per_length_kg_m is missing")
    if np.any(torsion > 0) and i_m is None:
        raise BridgeFileError(
            "torsional_inertia_kg_m2_per_m must be > 0 kg m^2/m to normalise torsional shapes"
        )
    modal_mass = m * translation + (i_m or 0.0) * torsion
    for label, value in zip(names, modal_mass, strict=True):
        if not (math.isfinite(value) and value > 0):
            raise BridgeFileError(
                f"mode {label!r}: modal mass {value:g} with mass_per_length_kg_m = "
                f"{m:g} cannot be normalised (the shape values are out of range)"
            )
    for c in COMPONENTS:
        shapes[c] /= np.sqrt(modal_mass)[:, None]


def _read_text(path: Path) -> str:
    """The file as UTF-8 text; a byte-order mark (spreadsheet programs write one) is dropped."""
    try:
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise BridgeFileError(
            f"not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at offset {exc.start}); "
            f"save it as UTF-8"
        ) from None
    except OSError as exc:
        raise BridgeFileError(f"cannot be read ({exc.strerror or exc})") from None


def _normalisation(meta: dict) -> tuple[bool, float | None, float | None]:
    """(mass_normalised, mass_per_length_kg_m, torsional_inertia_kg_m2_per_m) of a file."""
    normalised = meta.get("mass_normalised", True)
    if isinstance(normalised, str):
        word = normalised.strip().lower()
        if word not in ("1", "true", "yes", "0", "false", "no"):
            raise BridgeFileError(f"mass_normalised must be true or false, got {normalised!r}")
        normalised = word in ("1", "true", "yes")
    elif not isinstance(normalised, bool):
        raise BridgeFileError(f"mass_normalised must be true or false, got {normalised!r}")
    m = meta.get("mass_per_length_kg_m")
    i_m = meta.get("torsional_inertia_kg_m2_per_m")
    if not normalised and m is None:
        raise BridgeFileError("mass_normalised is false but mass_per_length_kg_m is missing")
    return (
        normalised,
        None if m is None else _number(m, "mass_per_length_kg_m"),
        None if i_m is None else _number(i_m, "torsional_inertia_kg_m2_per_m"),
    )


def _from_json(path: Path) -> ModalBridge:
    try:
        data = json.loads(_read_text(path))
    except json.JSONDecodeError as exc:
        raise BridgeFileError(f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise BridgeFileError("top level must be an object")
    for key in ("x_m", "modes"):
        if key not in data:
            raise BridgeFileError(f"missing {key}")
    if not isinstance(data["modes"], list) or not all(isinstance(m, dict) for m in data["modes"]):
        raise BridgeFileError("modes must be a list of objects")
    normalised, m, i_m = _normalisation(data)
    return ModalBridge.from_samples(
        str(data.get("name", path.stem)),
        data["x_m"],
        data["modes"],
        m,
        i_m,
        mass_normalised=normalised,
    )


def _from_csv(path: Path) -> ModalBridge:
    meta: dict[str, str] = {}
    rows: list[str] = []
    line_numbers: list[int] = []  # file line of each kept row, for error messages
    for number, line in enumerate(_read_text(path).splitlines(), start=1):
        stripped = line.strip()
        if stripped.startswith("#"):
            body = stripped.lstrip("#").strip()
            if "=" in body:
                key, value = body.split("=", 1)
                meta[key.strip()] = value.strip()
        elif stripped:
            rows.append(line)
            line_numbers.append(number)
    if not rows:
        raise BridgeFileError("no header row")
    reader = csv.DictReader(rows)
    header = [h.strip() for h in (reader.fieldnames or [])]
    for key in ("mode", "frequency_hz", "damping_ratio", "x_m"):
        if key not in header:
            raise BridgeFileError(f"missing column {key!r} (header: {','.join(header)})")
    components = [c for c in COMPONENTS if c in header]
    if not components:
        raise BridgeFileError(f"needs at least one of the columns {COMPONENTS}")
    if len(rows) < 2:
        raise BridgeFileError("no data rows after the header")
    per_mode: dict[str, dict] = {}
    for lineno, raw in zip(line_numbers[1:], reader, strict=False):
        row = {k.strip(): (v or "").strip() for k, v in raw.items() if k is not None}
        try:
            values = {
                k: float(row[k]) for k in ("frequency_hz", "damping_ratio", "x_m", *components)
            }
        except (KeyError, ValueError):
            raise BridgeFileError(f"line {lineno}: every value must be a number") from None
        bad = [k for k, v in values.items() if not math.isfinite(v)]
        if bad:
            raise BridgeFileError(f"line {lineno}: {bad[0]} is not finite ({row[bad[0]]!r})")
        mode = per_mode.setdefault(
            row["mode"],
            {
                "name": row["mode"],
                "frequency_hz": values["frequency_hz"],
                "damping_ratio": values["damping_ratio"],
                "x": [],
                **{c: [] for c in components},
            },
        )
        if (mode["frequency_hz"], mode["damping_ratio"]) != (
            values["frequency_hz"],
            values["damping_ratio"],
        ):
            raise BridgeFileError(
                f"line {lineno}: mode {row['mode']!r} has more than one frequency or damping ratio"
            )
        mode["x"].append(values["x_m"])
        for c in components:
            mode[c].append(values[c])
    x_ref = None
    for mode in per_mode.values():
        x = np.asarray(mode.pop("x"))
        order = np.argsort(x)
        for c in components:
            mode[c] = np.asarray(mode[c])[order]
        x = x[order]
        if x_ref is None:
            x_ref = x
        elif x.shape != x_ref.shape or not np.allclose(x, x_ref):
            raise BridgeFileError(
                f"mode {mode['name']!r} is sampled at other positions than the first mode"
            )
    normalised, m, i_m = _normalisation(meta)
    assert x_ref is not None  # at least one data row
    return ModalBridge.from_samples(
        meta.get("name", path.stem),
        x_ref,
        list(per_mode.values()),
        m,
        i_m,
        mass_normalised=normalised,
    )


def paper_bridge(params: PaperBridgeParams | None = None) -> ModalBridge:
    """The 128 + 404 + 128 m suspension bridge of the paper (section 4.1, Table 1).

    Shapes and frequencies as documented in :class:`~maglev_env.physics.params.PaperBridgeParams`.
    Mode order: per family (vertical, transverse, torsional), k = 1, 2, ...; with the default two
    modes per family: V1 sym 0.254 Hz, V2 anti 0.205 Hz, L1 sym 0.223 Hz, L2 anti 0.560 Hz,
    T1 sym 1.008 Hz, T2 anti 1.843 Hz.
    """
    p = params or PaperBridgeParams()
    x = np.linspace(0.0, p.length_m, GRID_POINTS)
    s_main = x - p.side_span_m
    main = (s_main >= 0) & (s_main <= p.main_span_m)
    left = x < p.side_span_m
    right = x > p.side_span_m + p.main_span_m
    side_left = np.where(left, np.sin(np.pi * x / p.side_span_m), 0.0)
    s_right = x - (p.side_span_m + p.main_span_m)
    side_right = np.where(right, np.sin(np.pi * s_right / p.side_span_m), 0.0)

    families = (
        ("vertical", "V", p.vertical_hz, p.mass_per_length_kg_m, True),
        ("lateral", "L", p.transverse_hz, p.mass_per_length_kg_m, False),
        ("torsional", "T", p.torsional_hz, p.torsional_inertia_kg_m2_per_m, True),
    )
    shapes = {c: [] for c in COMPONENTS}
    freqs, names = [], []
    for comp, tag, table_hz, inertia, side_spans_move in families:
        for k in range(1, p.modes_per_family + 1):
            shape = np.where(main, np.sin(k * np.pi * s_main / p.main_span_m), 0.0)
            if k == 1 and side_spans_move:
                shape = shape - p.side_span_participation * (side_left + side_right)
            shape = shape / math.sqrt(inertia * np.trapezoid(shape**2, x))
            for c in COMPONENTS:
                shapes[c].append(shape if c == comp else np.zeros_like(x))
            freqs.append(table_hz[k - 1] if k <= 2 else table_hz[1] * k / 2.0)
            kind = "symmetric" if k % 2 else "anti-symmetric"
            names.append(f"{tag}{k} {comp} {kind}")
    return ModalBridge(
        name="Kwon et al. (2008) 128 + 404 + 128 m suspension bridge",
        length_m=p.length_m,
        vertical=np.asarray(shapes["vertical"]),
        lateral=np.asarray(shapes["lateral"]),
        torsional=np.asarray(shapes["torsional"]),
        frequencies_hz=np.asarray(freqs),
        damping_ratios=np.full(len(freqs), p.damping_ratio),
        mode_names=tuple(names),
        main_span_m=(p.side_span_m, p.side_span_m + p.main_span_m),
    )
