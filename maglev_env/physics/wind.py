"""Spatially correlated gusty wind along the bridge deck (Kwon et al. 2008).

Two independent fluctuation components are simulated at deck nodes (every 25 m in the paper)
and interpolated between them: the along-wind u (horizontal, across the track, positive in the
mean-wind direction) and the vertical w (positive up). Each is a stationary Gaussian process,
homogeneous along the span, with the cross-spectral matrix (Kwon et al. 2008, Eq. 12)

    S_ij(n) = sqrt(S_i(n) S_j(n)) coh_ij(n),

the Kaimal (Kaimal et al. 1972) spectrum for u and the Lumley-Panofsky (Lumley and Panofsky
1964) spectrum for w, both in the form given by Simiu and Scanlan, *Wind Effects on Structures*,
3rd ed. (1996), and the Davenport coherence coh_ij(n) = exp(-C n |x_i - x_j| / U) used by
Kwon et al. (2008).

The samples are generated with the spectral representation of the cross-spectral matrix
(Shinozuka and Jan 1972, "Digital simulation of random processes and its applications",
J. Sound Vib. 25(1), 111-128, in the notation of Deodatis 1996, "Simulation of ergodic
multivariate stochastic processes", J. Eng. Mech. 122(8), 778-787, with one frequency grid for
all sources). With one-sided spectra G in (m/s)^2/Hz, H H^T = G(n), n_l = l dn and phases phi_ml
independent and uniform on [0, 2 pi):

    f_j(t) = sum_{m=1}^{j} sum_{l=1}^{N} |H_jm(n_l)| sqrt(2 dn) cos(2 pi n_l t + phi_ml),

evaluated with one real FFT per node. The ensemble cross-spectral matrix of the samples is the
target S_ij exactly (sum_m H_im H_jm = S_ij). Deodatis' double-indexed frequencies (one grid per
source, offset by dn / N_nodes) would also make each long sample's cross-spectra equal the
targets, at the price of an FFT N_nodes times longer per node (38 times on the default
route); with a single grid the sample cross-spectra scatter about the targets from seed
to seed, as those of a Gaussian process do, and the statistics over seeds are the same.

The Davenport coherence of nodes on a line is an exponential (Markov) correlation, so its
Cholesky factor is known in closed form (the factor of the first-order autoregressive
correlation matrix): with rho_m = exp(-C n (x_m - x_{m-1}) / U) and rho_1 = 0,

    L_jm(n) = sqrt(1 - rho_m^2) exp(-C n (x_j - x_m) / U),   j >= m.

It is used instead of a numerical factorisation because it is exact for any node spacing, stays
well conditioned for nearly coincident nodes (1 - rho^2 is evaluated with expm1, no jitter
needed), and its product with the phase vector is a first-order recursion along the span,
X_j = rho_j X_{j-1} + sqrt(1 - rho_j^2) E_j (X_j the complex amplitude of node j at n_l, E_j that
of source j), so the Fourier coefficients of all nodes cost O(N_nodes N) operations.
:func:`davenport_cholesky` exposes the factor; the tests check it against ``np.linalg.cholesky``.

Single precision. The phases' sines and cosines, the recursion and the FFT run in float32 (the
samples are returned in float64): a relative error of about 1e-7 of the turbulence, far below
anything the statistics or the loads resolve, at a fraction of the double-precision cost (numpy's
float32 sin and cos are vectorised, 25 times faster here than its float64 ones; the FFT is 1.6
times faster).

:func:`wind_spectrum` stops before the FFT: a linear combination of the nodes' samples (the
bridge's modal loads) is then transformed directly, one FFT per combination.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.fft import irfft, next_fast_len

from ..arrays import FloatArray
from . import _kernel

VON_KARMAN = 0.4

CALM_WIND_M_S = 1e-6
"""Mean wind speeds below this (m/s) are simulated as calm: their turbulence (r.m.s. about a
quarter of the mean) is below 1e-6 m/s, while the spectra and the reduced frequencies of the
aerodynamic derivatives, which divide by the mean speed, overflow as it tends to 0."""

# Largest FFT output (elements) per batch of nodes: bounds memory for long records, while
# batching several nodes per call keeps the FFT vectorised over rows.
_FFT_BATCH_ELEMENTS = 1 << 22


def _require_positive(name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


def _check_site(mean_speed: float, height_m: float, roughness_length_m: float) -> None:
    if not (math.isfinite(mean_speed) and mean_speed >= 0.0):
        raise ValueError(f"mean_speed must be a finite number >= 0 m/s, got {mean_speed!r}")
    _require_positive("roughness_length_m", roughness_length_m)
    if not (math.isfinite(height_m) and height_m > roughness_length_m):
        raise ValueError(
            f"height_m must be finite and > roughness_length_m ({roughness_length_m!r} m), "
            f"got {height_m!r}"
        )


def _frequencies(n_hz: ArrayLike) -> FloatArray:
    n = np.asarray(n_hz, dtype=float)
    if not np.all(np.isfinite(n) & (n >= 0.0)):
        raise ValueError("n_hz must be finite and >= 0 Hz")
    return n


def friction_velocity(mean_speed: float, height_m: float, roughness_length_m: float) -> float:
    """Friction velocity u* (m/s) from the logarithmic law U(z) = u* / kappa ln(z / z0).

    Logarithmic mean-speed profile (Simiu and Scanlan 1996), von Karman's constant kappa = 0.4.
    """
    _check_site(mean_speed, height_m, roughness_length_m)
    return VON_KARMAN * mean_speed / math.log(height_m / roughness_length_m)


def kaimal_u_psd(
    n_hz: ArrayLike, mean_speed: float, height_m: float, roughness_length_m: float
) -> FloatArray:
    """One-sided along-wind PSD S_u(n) in (m/s)^2/Hz at frequencies n_hz (Hz, >= 0).

    Kaimal spectrum in the form of Simiu and Scanlan (1996):
    n S_u / u*^2 = 200 f / (1 + 50 f)^(5/3), f = n z / U. Written as
    S_u = 200 u*^2 (z / U) / (1 + 50 f)^(5/3) so that n = 0 is finite. Zero wind gives zeros.
    """
    n = _frequencies(n_hz)
    if mean_speed == 0.0:
        _check_site(mean_speed, height_m, roughness_length_m)
        return np.zeros_like(n)
    u_star = friction_velocity(mean_speed, height_m, roughness_length_m)
    f = n * height_m / mean_speed
    return np.asarray(200.0 * u_star**2 * (height_m / mean_speed) / (1.0 + 50.0 * f) ** (5.0 / 3.0))


def lumley_panofsky_w_psd(
    n_hz: ArrayLike, mean_speed: float, height_m: float, roughness_length_m: float
) -> FloatArray:
    """One-sided vertical PSD S_w(n) in (m/s)^2/Hz at frequencies n_hz (Hz, >= 0).

    Lumley-Panofsky spectrum in the form of Simiu and Scanlan (1996):
    n S_w / u*^2 = 3.36 f / (1 + 10 f^(5/3)), f = n z / U. Zero wind gives zeros.
    """
    n = _frequencies(n_hz)
    if mean_speed == 0.0:
        _check_site(mean_speed, height_m, roughness_length_m)
        return np.zeros_like(n)
    u_star = friction_velocity(mean_speed, height_m, roughness_length_m)
    f = n * height_m / mean_speed
    return np.asarray(3.36 * u_star**2 * (height_m / mean_speed) / (1.0 + 10.0 * f ** (5.0 / 3.0)))


def davenport_coherence(
    n_hz: ArrayLike, separation_m: ArrayLike, mean_speed: float, decay: float
) -> FloatArray:
    """Davenport root coherence exp(-C n |dx| / U) (Kwon et al. 2008), broadcast over inputs.

    Args:
        n_hz: frequency (Hz), >= 0.
        separation_m: distance between the two points along the span (m); the sign is ignored.
        mean_speed: mean wind speed U (m/s), > 0.
        decay: decay constant C (-), > 0.
    """
    n = _frequencies(n_hz)
    _require_positive("mean_speed", mean_speed)
    _require_positive("decay", decay)
    dx = np.abs(np.asarray(separation_m, dtype=float))
    return np.asarray(np.exp(-decay * n * dx / mean_speed))


def _check_nodes(x_nodes: ArrayLike) -> FloatArray:
    x = np.asarray(x_nodes, dtype=float)
    if x.ndim != 1 or x.size == 0 or not np.isfinite(x).all():
        raise ValueError("x_nodes must be a non-empty 1-D array of finite positions (m)")
    if (x[1:] <= x[:-1]).any():
        raise ValueError("x_nodes must be strictly increasing")
    return x


def davenport_cholesky(
    n_hz: ArrayLike, x_nodes: ArrayLike, mean_speed: float, decay: float
) -> FloatArray:
    """Lower-triangular L(n) with L L^T = Davenport coherence matrix of the nodes.

    Closed form for an exponential correlation on a line (module docstring); returns an array of
    shape n_hz.shape + (N_nodes, N_nodes).
    """
    n = _frequencies(n_hz)
    x = _check_nodes(x_nodes)
    _require_positive("mean_speed", mean_speed)
    _require_positive("decay", decay)
    a = np.broadcast_to((decay * n / mean_speed)[..., None], (*n.shape, x.size))
    lag = x[:, None] - x[None, :]
    lower = np.tril(np.ones_like(lag))
    scale = _innovation_scale(a, x)[..., None, :]
    return scale * np.exp(-a[..., None, :] * np.maximum(lag, 0.0)) * lower


def _innovation_scale(a: FloatArray, x: FloatArray) -> FloatArray:
    """sqrt(1 - rho_m^2) for column m; a = C n / U has shape (..., N_nodes), one n per column.

    rho_1 = 0 (the first node has no predecessor); expm1 keeps 1 - rho^2 accurate when nodes
    nearly coincide.
    """
    scale = np.ones(a.shape)
    scale[..., 1:] = np.sqrt(-np.expm1(-2.0 * a[..., 1:] * np.diff(x)))
    return scale


@dataclass(frozen=True)
class WindParams:
    """Turbulent wind model parameters.

    Attributes:
        height_m: height of the deck / guideway above ground or water (m), where the mean speed
            is given and the spectra are evaluated; finite, > roughness_length_m.
        roughness_length_m: aerodynamic roughness length z0 (m), > 0.
        decay_u: Davenport decay constant C of u along the span (-), > 0 (typically 7-16).
        decay_w: Davenport decay constant C of w along the span (-), > 0.
        node_spacing_m: spacing of the simulation nodes along the deck (m), > 0; Kwon et al.
            (2008) use 25 m.
        f_max_hz: upper frequency of the simulated band (0, f_max] (Hz), > 0.
        time_oversampling: time samples per period of f_max (-), integer >= 3; the sample rate
            stays above the Nyquist rate and linear interpolation in time stays accurate.
        air_density_kg_m3: air density (kg/m^3), > 0.
        max_mean_speed_m_s: largest supported mean wind speed (m/s), > 0; Kwon et al. (2008)
            consider mean speeds up to 30 m/s.
        max_field_points: most time samples x nodes of one field (record length /
            time_step_s times the number of nodes), checked before anything is allocated; u
            and w take 16 bytes per point, the FFT and the tables built on the field several
            times that. The default 20,000,000 covers the default route at 1 km/h (4.7
            million) four times over; raise it for longer or slower crossings.
    """

    height_m: float = 40.0
    roughness_length_m: float = 0.05
    decay_u: float = 10.0
    decay_w: float = 8.0
    node_spacing_m: float = 25.0
    f_max_hz: float = 5.0
    time_oversampling: int = 8
    air_density_kg_m3: float = 1.225
    max_mean_speed_m_s: float = 30.0
    max_field_points: int = 20_000_000

    def __post_init__(self) -> None:
        for name in (
            "roughness_length_m",
            "decay_u",
            "decay_w",
            "node_spacing_m",
            "f_max_hz",
            "air_density_kg_m3",
            "max_mean_speed_m_s",
        ):
            _require_positive(name, getattr(self, name))
        if not (math.isfinite(self.height_m) and self.height_m > self.roughness_length_m):
            raise ValueError(
                f"height_m must be finite and > roughness_length_m ({self.roughness_length_m!r}"
                f" m), got {self.height_m!r}"
            )
        oversampling = self.time_oversampling
        if isinstance(oversampling, bool) or not isinstance(oversampling, int | np.integer):
            raise ValueError(f"time_oversampling must be an integer >= 3, got {oversampling!r}")
        if oversampling < 3:
            raise ValueError(f"time_oversampling must be an integer >= 3, got {oversampling!r}")
        points = self.max_field_points
        if isinstance(points, bool) or not isinstance(points, int | np.integer) or points < 2:
            raise ValueError(f"max_field_points must be an integer >= 2, got {points!r}")

    @property
    def time_step_s(self) -> float:
        """Sample interval of the simulated field (s): one period of f_max / time_oversampling."""
        return 1.0 / (self.f_max_hz * self.time_oversampling)

    def friction_velocity(self, mean_speed: float) -> float:
        """Friction velocity u* (m/s) at the deck height for mean speed U (m/s)."""
        return friction_velocity(mean_speed, self.height_m, self.roughness_length_m)

    def u_psd(self, n_hz: ArrayLike, mean_speed: float) -> FloatArray:
        """Target one-sided along-wind PSD (m/s)^2/Hz, see :func:`kaimal_u_psd`."""
        return kaimal_u_psd(n_hz, mean_speed, self.height_m, self.roughness_length_m)

    def w_psd(self, n_hz: ArrayLike, mean_speed: float) -> FloatArray:
        """Target one-sided vertical PSD (m/s)^2/Hz, see :func:`lumley_panofsky_w_psd`."""
        return lumley_panofsky_w_psd(n_hz, mean_speed, self.height_m, self.roughness_length_m)


@dataclass(frozen=True)
class WindField:
    """Wind fluctuations sampled at deck nodes on a uniform time grid.

    Attributes:
        x: node positions along the deck (m), strictly increasing.
        t: sample times (s), uniform, t[0] = 0, at least two samples.
        u: (nt, nx) along-wind fluctuation (m/s), positive in the mean-wind direction; the
            along-wind speed is mean_speed + u.
        w: (nt, nx) vertical fluctuation (m/s), positive up.
        mean_speed: mean wind speed U (m/s) at the deck height.
    """

    x: FloatArray
    t: FloatArray
    u: FloatArray
    w: FloatArray
    mean_speed: float

    def __post_init__(self) -> None:
        _check_nodes(self.x)
        t = np.asarray(self.t)
        if t.ndim != 1 or t.size < 2 or t[0] != 0.0:
            raise ValueError("t must be a 1-D array of at least two times starting at 0 s")
        step = np.diff(t)
        # np.allclose(step, step[0], rtol=1e-9, atol=0), without its per-call overhead.
        if step[0] <= 0.0 or np.abs(step - step[0]).max() > 1e-9 * step[0]:
            raise ValueError("t must be uniformly spaced and increasing")
        shape = (t.size, np.asarray(self.x).size)
        if np.shape(self.u) != shape or np.shape(self.w) != shape:
            raise ValueError(f"u and w must have shape (nt, nx) = {shape}")

    @property
    def dt(self) -> float:
        """Sample interval (s)."""
        return float(self.t[1] - self.t[0])

    @property
    def t_end(self) -> float:
        """Last sample time (s); the field is defined on [0, t_end]."""
        return float(self.t[-1])

    def time_index_weights(self, t: ArrayLike) -> tuple[NDArray[np.intp], FloatArray]:
        """Interval index i and fraction in [0, 1] with t = t[i] + frac dt, for t in [0, t_end].

        Values are ``(1 - frac) a[i] + frac a[i + 1]`` for any node array ``a`` of length nt.
        Raises ValueError outside [0, t_end] (up to 1e-9 dt of rounding).
        """
        tq = np.asarray(t, dtype=float)
        t_end = self.t_end
        dt = self.dt
        tol = 1e-9 * dt
        if not np.all((tq >= -tol) & (tq <= t_end + tol)):
            raise ValueError(f"t must lie in the simulated range [0, {t_end}] s")
        pos = np.clip(tq, 0.0, t_end) / dt
        i = np.minimum(np.floor(pos).astype(np.intp), self.t.size - 2)
        return i, np.clip(pos - i, 0.0, 1.0)

    def node_index_weights(self, x: ArrayLike) -> tuple[NDArray[np.intp], FloatArray]:
        """Node interval index k and fraction in [0, 1] for positions x (m).

        Outside the node range the end node value is held (fraction clamped to 0 or 1).
        """
        xq = np.asarray(x, dtype=float)
        nodes = self.x
        if nodes.size == 1:
            zero = np.zeros(xq.shape, dtype=np.intp)
            return zero, np.zeros(xq.shape)
        k = np.clip(np.searchsorted(nodes, xq, side="right") - 1, 0, nodes.size - 2)
        frac = (xq - nodes[k]) / (nodes[k + 1] - nodes[k])
        return k, np.clip(frac, 0.0, 1.0)

    def at_time(self, t: float) -> tuple[FloatArray, FloatArray]:
        """(u, w) at all nodes at time t (s), linear in time; each of shape (nx,)."""
        # Scalar arithmetic: this is called once per integration step.
        t = float(t)
        t_end = self.t_end
        dt = self.dt
        if not -1e-9 * dt <= t <= t_end + 1e-9 * dt:
            raise ValueError(f"t must lie in the simulated range [0, {t_end}] s")
        pos = min(max(t, 0.0), t_end) / dt
        i = min(int(pos), self.t.size - 2)
        frac = min(pos - i, 1.0)
        u = (1.0 - frac) * self.u[i] + frac * self.u[i + 1]
        w = (1.0 - frac) * self.w[i] + frac * self.w[i + 1]
        return u, w

    def at(self, x: ArrayLike, t: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(u, w) in m/s at positions x (m) and times t (s), broadcast against each other.

        Bilinear: linear in x between nodes (end node value held outside the node range) and
        linear in t between samples. t outside [0, t_end] raises ValueError.
        """
        xq, tq = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(t, dtype=float))
        i, ft = self.time_index_weights(tq)
        k, fx = self.node_index_weights(xq)
        k1 = np.minimum(k + 1, self.x.size - 1)

        def bilinear(a: FloatArray) -> FloatArray:
            lo = (1.0 - fx) * a[i, k] + fx * a[i, k1]
            hi = (1.0 - fx) * a[i + 1, k] + fx * a[i + 1, k1]
            return np.asarray((1.0 - ft) * lo + ft * hi)

        return bilinear(self.u), bilinear(self.w)


def node_positions(x_start: float, x_end: float, spacing: float) -> FloatArray:
    """Nodes k * spacing (grid aligned to x = 0) covering [x_start, x_end].

    The first node is <= x_start and the last >= x_end.
    """
    _require_positive("spacing", spacing)
    if not (math.isfinite(x_start) and math.isfinite(x_end) and x_end >= x_start):
        raise ValueError(f"need finite x_start <= x_end, got x_start={x_start!r}, x_end={x_end!r}")
    k0 = math.floor(x_start / spacing)
    if k0 * spacing > x_start:  # rounding of the quotient
        k0 -= 1
    k1 = math.ceil(x_end / spacing)
    if k1 * spacing < x_end:
        k1 += 1
    return np.arange(k0, k1 + 1) * float(spacing)


def _synthesis_factors(
    params: WindParams, mean_speed: float, x: FloatArray, fft_len: int
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The seed-independent factors of the synthesis (module docstring), cached.

    Returns ``innovation`` (N_nodes, 2, N): sqrt(2 G(n_l) dn) sqrt(1 - rho_j^2) (times the
    fft_len / 2 that turns the irfft into the cosine sum), and ``rho`` (N_nodes - 1, 2, N):
    rho_j = exp(-C n_l (x_j - x_{j-1}) / U), for u (index 0) and w (index 1) at n_l = l dn.
    """
    return _cached_factors(params, float(mean_speed), x.tobytes(), fft_len)


@lru_cache(maxsize=16)
def _cached_factors(
    params: WindParams, mean_speed: float, x_bytes: bytes, fft_len: int
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    x = np.frombuffer(x_bytes, dtype=np.float64)
    dt = params.time_step_s
    n_freq = fft_len // params.time_oversampling  # the top line n_freq dn <= f_max
    dn = 1.0 / (fft_len * dt)
    freq = np.arange(1, n_freq + 1) * dn
    psd = np.stack([params.u_psd(freq, mean_speed), params.w_psd(freq, mean_speed)])
    a = np.array([params.decay_u, params.decay_w])[:, None] * freq / mean_speed  # (2, N)
    # |H_jm(n)| sqrt(2 dn) = sqrt(2 G dn) L_jm; the factor fft_len / 2 turns the irfft (which
    # averages over fft_len bins and counts each positive bin twice) into the cosine sum.
    amplitude = np.sqrt(2.0 * psd * dn) * (0.5 * fft_len)
    scale = _innovation_scale(np.broadcast_to(a[:, :, None], (*a.shape, x.size)), x)
    innovation = (amplitude[:, :, None] * scale).transpose(2, 0, 1).astype(np.float32)
    rho = np.exp(-a[None, :, :] * np.diff(x)[:, None, None]).astype(np.float32)
    for array in (innovation, rho):
        array.setflags(write=False)
    return innovation, rho


def _time_steps(params: WindParams, duration_s: float) -> int:
    # The small offset tolerates rounding of the quotient.
    return max(1, math.ceil(duration_s / params.time_step_s - 1e-9))


def check_field_size(params: WindParams, duration_s: float, n_nodes: int) -> None:
    """ValueError if a field of ``duration_s`` at ``n_nodes`` nodes (what
    :func:`simulate_wind_field` would draw) exceeds ``params.max_field_points``."""
    _require_positive("duration_s", duration_s)
    nt = _time_steps(params, duration_s) + 1
    if nt * n_nodes > params.max_field_points:
        raise ValueError(
            f"a wind field of {duration_s:.6g} s at {n_nodes:,} nodes takes {nt:,} x "
            f"{n_nodes:,} = {nt * n_nodes:,} points, more than max_field_points = "
            f"{params.max_field_points:,} (WindParams.max_field_points; raise it, or shorten "
            f"the crossing)"
        )


def simulate_wind_field(
    params: WindParams,
    mean_speed: float,
    x_nodes: ArrayLike,
    duration_s: float,
    rng: np.random.Generator,
) -> WindField:
    """Simulate u and w fluctuations at x_nodes over [0, duration_s] (spectral representation,
    Shinozuka and Jan 1972; module docstring): :func:`wind_spectrum`, then its samples.

    Time grid: dt = params.time_step_s and nt = ceil(duration_s / dt) + 1 samples from t = 0,
    so t[-1] >= duration_s (up to 1e-9 dt of rounding, which :meth:`WindField.at` accepts).
    Frequency step: dn = 1 / (fft_len dt), with the FFT length
    fft_len >= time_oversampling * (floor((nt - 1) / time_oversampling) + 1) >= nt rounded up
    to a fast size; then the period 1 / dn exceeds duration_s, so the sample does not repeat
    within the duration. The N = floor(fft_len / time_oversampling) frequencies n_l = l dn lie
    in (0, f_max_hz], the highest within dn of f_max_hz.

    The phases are drawn from rng alone (u first, then w) and their number does not depend on
    mean_speed, so the same rng state gives the same field, and zero wind leaves rng in the
    same state as any other speed. mean_speed = 0 (or below ``CALM_WIND_M_S``) gives zero
    fluctuations.
    """
    return wind_spectrum(params, mean_speed, x_nodes, duration_s, rng).field()


@dataclass(frozen=True, eq=False)
class WindSpectrum:
    """The Fourier lines of a simulated field, before the FFT (:func:`wind_spectrum`).

    Linear combinations of the nodes' samples (modal loads) can be transformed directly, one
    FFT per combination instead of one per node.

    Attributes:
        x: node positions (m).
        dt: sample interval (s).
        nt: number of samples (from t = 0).
        fft_len: FFT length (the period is fft_len dt).
        mean_speed: mean wind speed U (m/s).
        lines: (N, 2, N_nodes) complex amplitudes of the lines n_l = l dn, l = 1..N, of u
            (index 0) and w (index 1), scaled for ``irfft``; None for calm wind.
    """

    x: FloatArray
    dt: float
    nt: int
    fft_len: int
    mean_speed: float
    lines: NDArray[np.complex64] | None

    @property
    def t(self) -> FloatArray:
        """Sample times (s)."""
        return np.arange(self.nt) * self.dt

    def samples(self, component: int, weights: FloatArray | None = None) -> FloatArray:
        """Samples (nt, N_nodes) of component 0 (u) or 1 (w) in m/s; with ``weights``
        (N_nodes, k), the combinations sum_j weights[j, c] f_j(t) instead, (nt, k)."""
        k = self.x.size if weights is None else weights.shape[1]
        if self.lines is None:
            return np.zeros((self.nt, k))
        lines = self.lines[:, component]
        if weights is not None:
            lines = lines @ weights.astype(np.float32)
        return self._transform(lines[:, None, :])[:, 0]

    def samples_with(self, weights: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``samples(0)`` and ``samples(1, weights)`` from one batched FFT: (nt, N_nodes) and
        (nt, k), views of one array."""
        n = self.x.size
        if self.lines is None:
            both = np.zeros((self.nt, n + weights.shape[1]))
        else:
            # u's lines and w's combinations written straight into the FFT's input.
            coeff = np.zeros((self.lines.shape[0] + 1, 1, n + weights.shape[1]), np.complex64)
            coeff[1:, 0, :n] = self.lines[:, 0]
            np.matmul(self.lines[:, 1], weights.astype(np.float32), out=coeff[1:, 0, n:])
            both = self._transform_coefficients(coeff)[:, 0]
        return both[:, :n], both[:, n:]

    def field(self) -> WindField:
        """The samples of u and w at the nodes as a :class:`WindField`."""
        if self.lines is None:
            zeros = np.zeros((self.nt, self.x.size))
            u, w = zeros, zeros.copy()
        else:
            both = self._transform(self.lines)
            u, w = both[:, 0], both[:, 1]
        return WindField(x=self.x, t=self.t, u=u, w=w, mean_speed=float(self.mean_speed))

    def _transform(self, lines: NDArray[np.complex64]) -> FloatArray:
        """irfft of (N, c, k) lines (bin 0, the mean, is 0): (nt, c, k) float64 samples."""
        n_lines, n_comp, k = lines.shape
        coeff = np.zeros((n_lines + 1, n_comp, k), dtype=np.complex64)
        coeff[1:] = lines
        return self._transform_coefficients(coeff)

    def _transform_coefficients(self, coeff: NDArray[np.complex64]) -> FloatArray:
        """irfft of (N + 1, c, k) Fourier coefficients, bin 0 included: (nt, c, k) samples."""
        _, n_comp, k = coeff.shape
        out = np.empty((self.nt, n_comp, k))
        # Time on the first axis, so that the output is (nt, node) in WindField's layout; in
        # batches of nodes that bound the FFT's memory for long records.
        batch = max(1, _FFT_BATCH_ELEMENTS // (n_comp * self.fft_len))
        for j0 in range(0, k, batch):
            j1 = min(j0 + batch, k)
            samples = irfft(coeff[:, :, j0:j1], n=self.fft_len, axis=0)  # zero-padded
            out[:, :, j0:j1] = samples[: self.nt]
        return out


def wind_spectrum(
    params: WindParams,
    mean_speed: float,
    x_nodes: ArrayLike,
    duration_s: float,
    rng: np.random.Generator,
) -> WindSpectrum:
    """The Fourier lines of :func:`simulate_wind_field`'s field (same arguments, same draws)."""
    if not (math.isfinite(mean_speed) and 0.0 <= mean_speed <= params.max_mean_speed_m_s):
        raise ValueError(
            f"mean_speed must be in [0, {params.max_mean_speed_m_s}] m/s, got {mean_speed!r}"
        )
    _require_positive("duration_s", duration_s)
    return spectrum_at_nodes(params, mean_speed, _check_nodes(x_nodes), duration_s, rng)


def spectrum_at_nodes(
    params: WindParams,
    mean_speed: float,
    x: FloatArray,
    duration_s: float,
    rng: np.random.Generator,
) -> WindSpectrum:
    """:func:`wind_spectrum` for arguments already checked: ``x`` a float64 vector of
    increasing finite node positions, ``mean_speed`` and ``duration_s`` in range (a crossing
    engine's own nodes at every reset: their checks are four numpy calls, some 20 us of a
    reset)."""
    n_nodes = x.size
    oversampling = params.time_oversampling
    n_steps = _time_steps(params, duration_s)
    check_field_size(params, duration_s, n_nodes)
    fft_len = next_fast_len(oversampling * (n_steps // oversampling + 1), real=True)
    n_freq = fft_len // oversampling  # N frequencies; the top one n_freq dn <= f_max
    grid = {"x": x, "dt": params.time_step_s, "nt": n_steps + 1, "fft_len": fft_len}

    phases = rng.uniform(0.0, 2.0 * np.pi, size=(2, n_freq, n_nodes))
    if mean_speed < CALM_WIND_M_S:
        return WindSpectrum(**grid, mean_speed=float(mean_speed), lines=None)

    innovation, rho = _synthesis_factors(params, mean_speed, x, fft_len)
    # Source amplitudes sqrt(2 G dn) sqrt(1 - rho_j^2) exp(i phi_lj) by node, (N_nodes, 2, N).
    ph = phases.transpose(2, 0, 1).astype(np.float32)
    lines = np.empty(ph.shape, dtype=np.complex64)
    np.multiply(np.cos(ph), innovation, out=lines.real)
    np.multiply(np.sin(ph), innovation, out=lines.imag)
    # L applied to them: the first-order recursion along the span (module docstring).
    if _kernel.AVAILABLE:
        _kernel.span_recursion(lines.view(np.float32), rho)
    else:  # pragma: no cover - without numba
        carried = np.empty(lines.shape[1:], dtype=np.complex64)
        for j in range(1, n_nodes):
            np.multiply(rho[j - 1], lines[j - 1], out=carried)
            lines[j] += carried
    return WindSpectrum(
        **grid, mean_speed=float(mean_speed), lines=np.ascontiguousarray(lines.transpose(2, 1, 0))
    )
