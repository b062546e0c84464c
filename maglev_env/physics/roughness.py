"""Random vertical guideway irregularity (Kwon et al. 2008, Eq. 11).

Kwon et al. (2008), Eq. 11, simulate the vertical rail irregularity by wave superposition

    r(x) = sum_k sqrt(2 S(W_k) dW) cos(W_k x - phi_k),    phi_k ~ U(0, 2 pi) independent,

with S the one-sided power spectral density (PSD, m^2/(rad/m)) of the spatial frequency W (rad/m).
The paper takes S from Tsunashima and Abe (1998), whose formula is not reproduced there; it reports
simulated peak irregularities of about 10 mm over a route of roughly 860 m. The default here is the
FRA vertical-profile PSD (:class:`FRAGuidewayPSD`) of track class 6 over wavelengths 0.5-100 m,
which gives a median peak |r| of 10.6 mm over 860 m (200 seeds; 10-90 % range 9.4-12.5 mm) and an
r.m.s. of 3.5 mm, without retuning the tabulated constants. Any callable S(W) can be plugged in.

Synthesis. The frequencies lie on the uniform grid W_k = k dW, dW = 2 pi / P, of a period P that
is at least the route length (so the profile does not repeat along it) and at least four times the
longest wavelength (so the low end of the band holds several components even on a short route).
Each component carries the PSD integrated over its frequency bin [W_k - dW/2, W_k + dW/2], clipped
to the band (Simpson's rule), in place of Eq. 11's S(W_k) dW: the two agree to first order in dW,
and the bin integral keeps the total variance equal to the band integral of S, which matters for
the steep long-wavelength end that dominates the variance. On the sampling grid x_j = x0 + j dx,
with P = N dx, the sum is a real inverse DFT,

    r_j = Re sum_k c_k exp(2 pi i k j / N),    c_k = a_k exp(-i phi_k),

evaluated by one inverse real FFT; the slope dr/dx uses c_k i W_k, the exact derivative of the
same wave sum. Elevation and slope between grid points are linearly interpolated: for a single
cosine of wavelength L the interpolation error is at most (pi dx / L)^2 / 2 of its amplitude (the
dx^2 r''/8 bound of linear interpolation), 1.2 % for the shortest default wavelength of 0.5 m with
the default dx = 0.025 m, and much less for the profile as a whole, whose amplitude sits at long
wavelengths (measured on a default profile: elevation error at most 0.7 um, r.m.s. 6e-5 of the
profile's; slope error r.m.s. 0.15 % of the slope's).

Rails. By default the left and right rails share one profile, as in Kwon et al. (2008), where
the irregularity excites the vehicle in heave and pitch only. With ``rails_share_profile=False``
each rail gets its own independent phases (same PSD), which also excites roll.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import fft, integrate

from ..arrays import FloatArray

IntArray = NDArray[np.intp]

# The FFT period spans at least this many of the longest wavelengths.
_MIN_PERIODS_OF_LONGEST_WAVE = 4.0
# Queries this far (in grid steps) outside the profile are accepted, to absorb rounding in x.
_RANGE_TOLERANCE_STEPS = 1e-9


class GuidewayPSD(Protocol):
    """One-sided PSD of the guideway elevation, S(W) in m^2/(rad/m), W in rad/m (W > 0)."""

    def __call__(self, omega: FloatArray) -> FloatArray: ...


def _require_positive_finite(name: str, value: float) -> None:
    if not (np.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _as_positive_frequencies(omega: ArrayLike) -> FloatArray:
    w = np.asarray(omega, dtype=np.float64)
    if not np.all(w > 0.0):
        raise ValueError("omega must be > 0 rad/m everywhere (the PSD is singular at W = 0)")
    return w


@dataclass(frozen=True)
class FRAGuidewayPSD:
    """FRA vertical track-profile PSD (Fries and Coffey 1990; Yang, Yau and Wu 2004):

        S(W) = k A W_c^2 / (W^2 (W^2 + W_c^2))    [m^2/(rad/m)],

    falling as W^-2 at long and W^-4 at short wavelengths, with the corner W_c.

    Attributes:
        amplitude_m2_rad_m: roughness amplitude A (m^2 rad/m), > 0. Default 3.39e-6, the FRA
            class 6 value 0.0339 cm^2 rad/m, the smoothest class of the standard.
        cutoff_rad_m: corner frequency W_c (rad/m), > 0; 0.8245 in the FRA standard.
        k: scale factor (-), > 0; 0.25 in the formulation of Yang, Yau and Wu (2004).
    """

    amplitude_m2_rad_m: float = 3.39e-6
    cutoff_rad_m: float = 0.8245
    k: float = 0.25

    def __post_init__(self) -> None:
        _require_positive_finite("amplitude_m2_rad_m", self.amplitude_m2_rad_m)
        _require_positive_finite("cutoff_rad_m", self.cutoff_rad_m)
        _require_positive_finite("k", self.k)

    def __call__(self, omega: FloatArray) -> FloatArray:
        w2 = _as_positive_frequencies(omega) ** 2
        wc2 = self.cutoff_rad_m**2
        return self.k * self.amplitude_m2_rad_m * wc2 / (w2 * (w2 + wc2))


@dataclass(frozen=True)
class PowerLawPSD:
    """Power-law PSD S(W) = C W^-n (the form of ISO 8608:2016 for road profiles; n = 2 is the
    classic guideway-roughness model).

    Attributes:
        coefficient: C in m^2 (rad/m)^(n-1), so that S is in m^2/(rad/m); > 0.
        exponent: n (-), finite, in [0, 6].
    """

    coefficient: float
    exponent: float = 2.0

    def __post_init__(self) -> None:
        _require_positive_finite("coefficient", self.coefficient)
        if not (np.isfinite(self.exponent) and 0.0 <= self.exponent <= 6.0):
            raise ValueError(f"exponent must be in [0, 6], got {self.exponent!r}")

    def __call__(self, omega: FloatArray) -> FloatArray:
        return self.coefficient * _as_positive_frequencies(omega) ** (-self.exponent)


@dataclass(frozen=True)
class RoughnessParams:
    """Parameters of the random guideway profile.

    Attributes:
        psd: one-sided PSD S(W), m^2/(rad/m) of W in rad/m; any callable mapping a float array
            to a non-negative array of the same shape.
        wavelength_min_m: shortest simulated wavelength (m), > 0.
        wavelength_max_m: longest simulated wavelength (m), > wavelength_min_m. With the default
            PSD the variance grows as 1/W_min, so this sets the amplitude as much as A does.
        dx_m: sampling step of the precomputed profile (m), in (0, wavelength_min_m / 4]; the
            upper bound keeps the band below half the Nyquist frequency and limits the linear
            interpolation error of the shortest wave to (pi / 4)^2 / 2 = 31 % of its amplitude
            (the default 0.025 m gives 1.2 %).
        rails_share_profile: one profile for both rails (True, as in Kwon et al. 2008) or an
            independent one per rail.
        amplitude_scale: factor on the elevation (the variance scales with its square), >= 0;
            0 disables roughness.
        max_field_points: most samples per rail of the synthesis (its FFT length: the route
            length, or four longest wavelengths, over dx_m), checked before anything is
            allocated; the profile and its slope take 16 bytes per sample per rail, the FFT
            work about as much again. The default 10,000,000 covers 250 km at the default
            dx_m; raise it for longer routes or a finer step.
    """

    psd: GuidewayPSD = field(default_factory=FRAGuidewayPSD)
    wavelength_min_m: float = 0.5
    wavelength_max_m: float = 100.0
    dx_m: float = 0.025
    rails_share_profile: bool = True
    amplitude_scale: float = 1.0
    max_field_points: int = 10_000_000

    def __post_init__(self) -> None:
        if not callable(self.psd):
            raise ValueError(f"psd must be a callable S(omega), got {self.psd!r}")
        _require_positive_finite("wavelength_min_m", self.wavelength_min_m)
        if not (
            np.isfinite(self.wavelength_max_m) and self.wavelength_max_m > self.wavelength_min_m
        ):
            raise ValueError(
                f"wavelength_max_m must be finite and > wavelength_min_m = "
                f"{self.wavelength_min_m!r} m, got {self.wavelength_max_m!r}"
            )
        if not (np.isfinite(self.dx_m) and 0.0 < self.dx_m <= self.wavelength_min_m / 4.0):
            raise ValueError(
                f"dx_m must be in (0, wavelength_min_m / 4 = {self.wavelength_min_m / 4.0!r}] m, "
                f"got {self.dx_m!r}"
            )
        if not isinstance(self.rails_share_profile, (bool, np.bool_)):
            raise ValueError(
                f"rails_share_profile must be a bool, got {self.rails_share_profile!r}"
            )
        if not (np.isfinite(self.amplitude_scale) and self.amplitude_scale >= 0.0):
            raise ValueError(
                f"amplitude_scale must be a finite number >= 0, got {self.amplitude_scale!r}"
            )
        points = self.max_field_points
        if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
            raise ValueError(f"max_field_points must be an integer >= 2, got {points!r}")
        # A bad PSD fails here rather than deep inside the synthesis.
        probe = np.geomspace(self.omega_min, self.omega_max, 16)
        values = np.asarray(self.psd(probe), dtype=np.float64)
        if values.shape != probe.shape or not np.all(np.isfinite(values) & (values >= 0.0)):
            raise ValueError(
                "psd must return finite values >= 0 of the input's shape over the band "
                f"[{self.omega_min:.4g}, {self.omega_max:.4g}] rad/m"
            )

    @property
    def omega_min(self) -> float:
        """Lower band edge 2 pi / wavelength_max_m (rad/m)."""
        return 2.0 * np.pi / self.wavelength_max_m

    @property
    def omega_max(self) -> float:
        """Upper band edge 2 pi / wavelength_min_m (rad/m)."""
        return 2.0 * np.pi / self.wavelength_min_m

    @property
    def n_rails(self) -> int:
        """Number of distinct rail profiles: 1 if shared, else 2."""
        return 1 if self.rails_share_profile else 2


def psd_band_variance(params: RoughnessParams) -> float:
    """Target variance of the profile (m^2): amplitude_scale^2 times the integral of S over
    [omega_min, omega_max], the variance of Eq. 11's wave sum (sum of a_k^2 / 2, Parseval).

    Integrated in ln W (adaptive quadrature), where the power-law PSDs are smooth.
    """
    psd = params.psd

    def integrand(u: float) -> float:
        w = np.exp(u)
        return float(np.asarray(psd(np.array([w])))[0]) * w

    value, _ = integrate.quad(
        integrand,
        np.log(params.omega_min),
        np.log(params.omega_max),
        epsabs=0.0,
        epsrel=1e-10,
        limit=200,
    )
    return params.amplitude_scale**2 * value


@dataclass(frozen=True, eq=False)
class RoughnessProfile:
    """Guideway elevation sampled on the uniform grid x_j = x0 + j dx, j = 0 .. nx - 1.

    Attributes:
        x0: first grid point (m).
        dx: grid step (m), > 0.
        values: elevation r (m, positive up), shape (n_rails, nx); n_rails is 1 for a profile
            shared by both rails, else 2 (row 0 = left rail, row 1 = right rail).
        slopes: dr/dx (-), same shape: the exact derivative of the wave sum at the grid points.

    Rail arguments are 0 (left) or 1 (right); with one shared row both map to it. Queries must lie
    in [x0, x_end]. The arrays are stored read-only.
    """

    x0: float
    dx: float
    values: FloatArray
    slopes: FloatArray
    _stride: int = field(init=False, repr=False)
    _flat_values: FloatArray = field(init=False, repr=False)
    _flat_slopes: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if not np.isfinite(self.x0):
            raise ValueError(f"x0 must be finite, got {self.x0!r}")
        _require_positive_finite("dx", self.dx)
        values = np.array(self.values, dtype=np.float64)
        slopes = np.array(self.slopes, dtype=np.float64)
        if values.ndim != 2 or values.shape[0] not in (1, 2) or values.shape[1] < 2:
            raise ValueError(f"values must have shape (1 or 2, nx >= 2), got {values.shape}")
        if slopes.shape != values.shape:
            raise ValueError(
                f"slopes must have the shape of values {values.shape}, got {slopes.shape}"
            )
        for array in (values, slopes):
            array.setflags(write=False)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "slopes", slopes)
        # Flat tables with a per-rail stride let the fast path gather with one index array;
        # a zero stride sends both rails to the shared row.
        object.__setattr__(self, "_stride", 0 if values.shape[0] == 1 else values.shape[1])
        object.__setattr__(self, "_flat_values", values.reshape(-1))
        object.__setattr__(self, "_flat_slopes", slopes.reshape(-1))

    @property
    def n_rails(self) -> int:
        """Number of stored rail profiles (1 when shared)."""
        return int(self.values.shape[0])

    @property
    def shared(self) -> bool:
        """True when both rails use the same profile."""
        return self.n_rails == 1

    @property
    def nx(self) -> int:
        """Number of grid points."""
        return int(self.values.shape[1])

    @property
    def x_end(self) -> float:
        """Last grid point (m)."""
        return self.x0 + (self.nx - 1) * self.dx

    @property
    def x(self) -> FloatArray:
        """Grid coordinates (m), shape (nx,)."""
        return self.x0 + self.dx * np.arange(self.nx)

    def elevation(self, x: ArrayLike, rail: ArrayLike = 0) -> FloatArray:
        """Elevation r (m) at x (m) on rail (0 left, 1 right), broadcast; linear interpolation."""
        return self._interpolate(self._flat_values, x, rail)

    def slope(self, x: ArrayLike, rail: ArrayLike = 0) -> FloatArray:
        """Slope dr/dx (-) at x (m) on rail (0 left, 1 right), broadcast; linear interpolation."""
        return self._interpolate(self._flat_slopes, x, rail)

    def elevation_many(self, x: FloatArray, rails: IntArray) -> FloatArray:
        """Elevation (m) at points x (k,) on rails (k,), for per-step calls with few points.

        Checks the x range but not the rail indices (which must be 0 or 1) to stay cheap.
        """
        j, t = self._locate(x, rails)
        v = self._flat_values
        lo = v[j]
        return lo + t * (v[j + 1] - lo)

    def slope_many(self, x: FloatArray, rails: IntArray) -> FloatArray:
        """Slope dr/dx (-) at points x (k,) on rails (k,); as :meth:`elevation_many`."""
        j, t = self._locate(x, rails)
        s = self._flat_slopes
        lo = s[j]
        return lo + t * (s[j + 1] - lo)

    def elevation_slope_many(self, x: FloatArray, rails: IntArray) -> tuple[FloatArray, FloatArray]:
        """Elevation (m) and slope (-) at points x (k,) on rails (k,), sharing one index lookup."""
        j, t = self._locate(x, rails)
        v, s = self._flat_values, self._flat_slopes
        v_lo, s_lo = v[j], s[j]
        return v_lo + t * (v[j + 1] - v_lo), s_lo + t * (s[j + 1] - s_lo)

    def _locate(self, x: FloatArray, rails: IntArray) -> tuple[IntArray, FloatArray]:
        """Flat table index of the left neighbour and the interpolation weight in [0, 1]."""
        u = (np.asarray(x, dtype=np.float64) - self.x0) / self.dx
        n_last = self.nx - 1
        if u.size and (
            u.min() < -_RANGE_TOLERANCE_STEPS or u.max() > n_last + _RANGE_TOLERANCE_STEPS
        ):
            raise ValueError(
                f"x must lie in the profile range [{self.x0!r}, {self.x_end!r}] m, "
                f"got values in [{self.x0 + u.min() * self.dx!r}, {self.x0 + u.max() * self.dx!r}]"
            )
        # Truncation is the floor for u >= 0; the last interval also serves the end point.
        i = np.minimum(u.astype(np.intp), n_last - 1)
        np.maximum(i, 0, out=i)
        return i + np.asarray(rails, dtype=np.intp) * self._stride, u - i

    def _interpolate(self, table: FloatArray, x: ArrayLike, rail: ArrayLike) -> FloatArray:
        x_arr = np.asarray(x, dtype=np.float64)
        rail_arr = np.asarray(rail)
        if not np.issubdtype(rail_arr.dtype, np.integer) or not np.all(
            (rail_arr == 0) | (rail_arr == 1)
        ):
            raise ValueError(f"rail must be 0 (left) or 1 (right), got {rail!r}")
        x_b, rail_b = np.broadcast_arrays(x_arr, rail_arr)
        j, t = self._locate(x_b.reshape(-1), rail_b.reshape(-1))
        lo = table[j]
        return (lo + t * (table[j + 1] - lo)).reshape(x_b.shape)


def _bin_variances(
    psd: Callable[[FloatArray], FloatArray], omega_min: float, omega_max: float, d_omega: float
) -> tuple[IntArray, FloatArray]:
    """Wave numbers k of the bins [W_k - dW/2, W_k + dW/2] that overlap the band and the integral
    of S over each bin clipped to the band (Simpson's rule)."""
    k_lo = int(np.floor(omega_min / d_omega + 0.5))
    k_hi = int(np.ceil(omega_max / d_omega - 0.5))
    k = np.arange(k_lo, k_hi + 1, dtype=np.intp)
    lo = np.maximum((k - 0.5) * d_omega, omega_min)
    hi = np.minimum((k + 0.5) * d_omega, omega_max)
    s = np.asarray(psd(np.concatenate([lo, 0.5 * (lo + hi), hi])), dtype=np.float64)
    s_lo, s_mid, s_hi = np.split(s, 3)
    return k, (hi - lo) / 6.0 * (s_lo + 4.0 * s_mid + s_hi)


def _grid_sizes(params: RoughnessParams, x_start: float, x_end: float) -> tuple[int, int]:
    """Samples of the profile over [x_start, x_end] and of the synthesis (at least four longest
    wavelengths)."""
    dx = params.dx_m
    # The small offset keeps an exact multiple of dx from adding a grid point through rounding.
    nx = int(np.ceil((x_end - x_start) / dx - _RANGE_TOLERANCE_STEPS)) + 1
    n_min_period = int(np.ceil(_MIN_PERIODS_OF_LONGEST_WAVE * params.wavelength_max_m / dx))
    return nx, max(nx, n_min_period)


def check_profile_size(params: RoughnessParams, x_start: float, x_end: float) -> None:
    """ValueError if the profile :func:`generate_profile` would draw over [x_start, x_end]
    exceeds ``params.max_field_points`` samples per rail."""
    _, n_points = _grid_sizes(params, x_start, x_end)
    if n_points > params.max_field_points:
        raise ValueError(
            f"a roughness profile over {x_end - x_start:.6g} m (longest wavelength "
            f"{params.wavelength_max_m:g} m) at dx_m = {params.dx_m:g} m needs {n_points:,} "
            f"samples per rail, more than max_field_points = {params.max_field_points:,} "
            f"(RoughnessParams.max_field_points; raise it, or shorten the route)"
        )


def generate_profile(
    params: RoughnessParams, x_start: float, x_end: float, rng: np.random.Generator
) -> RoughnessProfile:
    """Random guideway profile over [x_start, x_end] (Kwon et al. 2008, Eq. 11).

    The grid starts at x_start with step params.dx_m and ends at the first grid point at or past
    x_end. The phases are referred to x_start, so the same seed over a shifted route of the same
    length gives the same shape shifted, not the same elevation at the same x.

    Phases come only from ``rng``: one row of uniform draws on [0, 2 pi) per stored rail,
    drawn whatever amplitude_scale is, so the profile is exactly proportional to amplitude_scale
    for a given seed (0 gives zeros), and rail 0 of an independent-rail profile equals the shared
    profile of the same seed.
    """
    values, slopes = generate_profile_arrays(params, x_start, x_end, rng)
    return RoughnessProfile(x0=float(x_start), dx=params.dx_m, values=values, slopes=slopes)


def generate_profile_arrays(
    params: RoughnessParams, x_start: float, x_end: float, rng: np.random.Generator
) -> tuple[FloatArray, FloatArray]:
    """The elevations and slopes of :func:`generate_profile`, (n_rails, nx) each, as arrays
    (views of one buffer, writable): what a caller that copies them into tables of its own
    needs, without the read-only copies of :class:`RoughnessProfile`."""
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not (np.isfinite(x_start) and np.isfinite(x_end) and x_end > x_start):
        raise ValueError(
            f"x_end must be finite and > x_start = {x_start!r} m, got x_end = {x_end!r}"
        )
    nx, n_points = _grid_sizes(params, x_start, x_end)
    check_profile_size(params, x_start, x_end)
    n_fft = fft.next_fast_len(n_points, real=True)
    k, amplitude, derivative = _synthesis_factors(params, n_fft)
    phases = rng.uniform(0.0, 2.0 * np.pi, size=(params.n_rails, k.size))
    # The wave numbers are consecutive (_bin_variances): the bins are a slice, written in place.
    band = slice(int(k[0]), int(k[-1]) + 1) if k.size else slice(0, 0)
    # Only the bins up to the band's top are stored: the FFT zero-pads the rest (the same
    # transform bit for bit), and a 10 times smaller spectrum keeps the caches for the rest.
    spectrum = _spectrum_buffer(2 * params.n_rails, min(max(band.stop, 1), n_fft // 2 + 1), band)
    coeffs = spectrum[: params.n_rails, band]
    # c_k = a_k exp(-i phi_k) (module docstring); cos and sin are cheaper than a complex exp.
    np.cos(phases, out=coeffs.real)
    np.sin(phases, out=coeffs.imag)
    np.negative(coeffs.imag, out=coeffs.imag)
    coeffs *= amplitude
    np.multiply(coeffs, derivative, out=spectrum[params.n_rails :, band])
    signals = fft.irfft(spectrum, n=n_fft, axis=-1)[:, :nx]
    return signals[: params.n_rails], signals[params.n_rails :]


_BUFFERS_KEPT = 4
_buffers = threading.local()


def _spectrum_buffer(rows: int, n_bins: int, band: slice) -> NDArray[np.complex128]:
    """A (rows, n_bins) complex buffer, zero outside ``band``, kept per thread for the next
    profile of the same grid: only the band is written (every time), so the zeros stay, and
    a fresh 0.5 MB array for each reset cost more in page faults (inside the FFT that reads it)
    than its bins cost to fill."""
    kept: dict[tuple[int, int, int, int], NDArray[np.complex128]] | None
    kept = getattr(_buffers, "kept", None)
    if kept is None:
        kept = _buffers.kept = {}
    key = (rows, n_bins, band.start, band.stop)
    buffer = kept.get(key)
    if buffer is None:
        if len(kept) >= _BUFFERS_KEPT:
            kept.pop(next(iter(kept)))
        buffer = kept[key] = np.zeros((rows, n_bins), dtype=np.complex128)
    return buffer


def _synthesis_factors(
    params: RoughnessParams, n_fft: int
) -> tuple[IntArray, FloatArray, NDArray[np.complex128]]:
    """Wave numbers k, amplitudes and derivative factors i W_k of an FFT of length n_fft: the
    seed-independent part of the synthesis, cached where the PSD is hashable (by the params,
    so a PSD object changed in place after a first use would not be seen)."""
    try:
        return _cached_factors(params, n_fft)
    except TypeError:  # an unhashable PSD callable
        return _factors(params, n_fft)


def _factors(
    params: RoughnessParams, n_fft: int
) -> tuple[IntArray, FloatArray, NDArray[np.complex128]]:
    d_omega = 2.0 * np.pi / (n_fft * params.dx_m)
    k, variances = _bin_variances(params.psd, params.omega_min, params.omega_max, d_omega)
    # Eq. 11 amplitudes a_k = sqrt(2 S dW) with S dW the bin integral; irfft returns
    # (2 / N) Re sum c_k exp(2 pi i k j / N) for 0 < k < N / 2, hence the factor N / 2. The
    # slope's coefficients are c_k i W_k, the exact derivative of the same wave sum.
    amplitude = (params.amplitude_scale * n_fft / 2.0) * np.sqrt(2.0 * variances)
    derivative = 1j * k * d_omega
    for array in (k, amplitude, derivative):
        array.setflags(write=False)
    return k, amplitude, derivative


_cached_factors = lru_cache(maxsize=16)(_factors)
