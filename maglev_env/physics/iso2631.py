"""ISO 2631-1:1997 whole-body vibration: the Wk and Wd weightings, a_w, VDV, a_v, comfort.

Frequency weightings (ISO 2631-1:1997, Annex A). The analog weighting is the product

    H(s) = H_h(s) H_l(s) H_t(s) H_s(s),       w_i = 2 pi f_i,

    H_h = s^2 / (s^2 + w1 s / Q1 + w1^2)                 band-limiting high-pass, Q1 = 1/sqrt 2
    H_l = w2^2 / (s^2 + w2 s / Q2 + w2^2)                band-limiting low-pass,  Q2 = 1/sqrt 2
    H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2)  acceleration-velocity transition
    H_s = (s^2 + w5 s / Q5 + w5^2) / (s^2 + w6 s / Q6 + w6^2)   upward step (Wk only)

(H_s is ISO's form [(1 + s/(Q5 w5) + s^2/w5^2) / (1 + s/(Q6 w6) + s^2/w6^2)] (w5/w6)^2
rewritten with monic polynomials), with Wk: f1 = 0.4, f2 = 100, f3 = f4 = 12.5 Hz, Q4 = 0.63,
f5 = 2.37 Hz, Q5 = 0.91, f6 = 3.35 Hz, Q6 = 0.91; Wd: f1 = 0.4, f2 = 100, f3 = f4 = 2.0 Hz,
Q4 = 0.63, no step. At the nominal one-third-octave frequencies this gives |Wk| = 0.4825,
0.5314, 1.0388, 1.0544, 1.0364, 0.7687, 0.4048 at 1, 2, 5, 6.3, 8, 16, 31.5 Hz and
|Wd| = 0.8528, 1.0110, 0.8902, 0.5119, 0.2531 at 0.5, 1, 2, 4, 8 Hz, the values of the
standard's weighting table to its three digits.

Discrete weighting (:func:`weighting_sos`). A plain bilinear transform maps the whole analog
frequency axis below Nyquist, f_a = (fs / pi) tan(pi f / fs), so the 1/f slope of H_t above f4
comes out 28 % low at 30 Hz for fs = 100 Hz. Instead, per factor:

- H_h and H_s, which are flat above their corners (where the warping acts), use the bilinear
  transform pre-warped at their natural frequency, f1 and sqrt(f5 f6) (Oppenheim and Schafer,
  Discrete-Time Signal Processing, 3rd ed., 2010, sec. 7.2).
- H_t H_l: poles mapped exactly, z = exp(s_p / fs) (the pole map of the matched-z and impulse-
  invariant designs); a fourth-order numerator whose squared magnitude, a cosine polynomial
  sum_k c_k cos(k w), is fitted by linear least squares in relative error to |H_t H_l|^2 |A|^2
  (weight 1 on 0 .. min(0.4 fs, 120 Hz), 0.1 above), then factored into its minimum-phase
  spectral factor. This is the least-squares extension of the magnitude-matched design of
  Vicanek ("Matched Second Order Digital Filters", 2016), which matches three frequencies only.
- Band-limiting low-pass: its poles (f2 = 100 Hz) are kept where f2 <= 0.35 fs (fs >= 286 Hz).
  At lower fs they lie near or beyond Nyquist, so they are dropped and |H_l| (a droop of 0.08 %
  at 20 Hz, 1.3 % at 40 Hz) is folded into the numerator fit; its phase, close to a pure delay
  of sqrt 2 / (2 pi f2) = 2.25 ms, is not reproduced.

Accuracy, evaluated over fs = 50 .. 20 000 Hz: the magnitude ratio |H_d| / |H_a| is within
0.65 % (Wk) and 0.35 % (Wd) of 1 over 0.5 Hz .. min(40 Hz, 0.3 fs); the stated tolerance is
:data:`WEIGHTING_MAGNITUDE_TOLERANCE` = 1 %. The phase equals the analog phase plus a pure time
advance (the minimum-phase filter lacks the delay of the analog response above Nyquist: 5.7 ms at
fs = 100 Hz, 1.1 ms at 1 kHz, at most 10 ms) to within 2 degrees; a time shift leaves a_w, VDV
and peak values unchanged.

Comfort scale. ISO 2631-1 Annex C gives overlapping bands of a_w (m/s^2); :func:`comfort_label`
resolves the overlaps by the lower-bound convention (the most severe band whose lower bound the
value reaches), so it picks the more severe grade where the scale is ambiguous.

:mod:`maglev_env.physics.metrics` re-exports every public name of this module.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import finite_array, finite_scalar
from ..arrays import FloatArray

__all__ = [
    "FS_MAX_HZ",
    "FS_MIN_HZ",
    "WEIGHTING_MAGNITUDE_TOLERANCE",
    "ComplexArray",
    "OnlineWeighting",
    "WeightingKind",
    "check_sample_rate",
    "combined_vibration_total",
    "comfort_label",
    "vdv",
    "weighted_rms",
    "weighted_signal",
    "weighting_magnitude",
    "weighting_response",
    "weighting_sos",
]

ComplexArray = NDArray[np.complex128]

WeightingKind = Literal["Wk", "Wd"]

FS_MIN_HZ = 50.0
"""Lowest sample rate for the discrete weighting: Nyquist 25 Hz still covers 0.5 .. 15 Hz."""
FS_MAX_HZ = 20000.0
"""Highest sample rate for the discrete weighting (accuracy verified up to here)."""
WEIGHTING_MAGNITUDE_TOLERANCE = 0.01
"""Stated bound on |H_d|/|H_a| - 1 over 0.5 Hz .. min(40 Hz, 0.3 fs)."""

_Q_BUTTERWORTH = 1.0 / math.sqrt(2.0)
# The low-pass poles are kept in the discrete filter only this far below fs (see module doc).
_LOWPASS_KEEP_RATIO = 0.35
# Least-squares fit band of the H_t H_l numerator: up to min(0.4 fs, 120 Hz), weight 0.1 above.
_FIT_BAND_RATIO = 0.4
_FIT_BAND_MAX_HZ = 120.0
_FIT_OUT_OF_BAND_WEIGHT = 0.1
_FIT_NUMERATOR_ORDER = 4
_FIT_POINTS_IN_BAND = 400
_FIT_POINTS_OUT_OF_BAND = 200


def _check_kind(kind: object) -> WeightingKind:
    if kind not in _WEIGHTINGS:
        raise ValueError(f"kind must be one of {sorted(_WEIGHTINGS)}, got {kind!r}")
    return kind  # type: ignore[return-value]


def check_sample_rate(fs: object, name: str = "fs") -> float:
    """``fs`` (Hz) as a float, checked against the range of the discrete weighting."""
    v = finite_scalar(name, fs)
    if not FS_MIN_HZ <= v <= FS_MAX_HZ:
        raise ValueError(
            f"{name} must be in [{FS_MIN_HZ:g}, {FS_MAX_HZ:g}] Hz for the ISO 2631-1 weighting "
            f"(minimum {FS_MIN_HZ:g} Hz), got {fs!r}"
        )
    return v


def _signal(name: str, value: ArrayLike, axis: int, min_samples: int = 1) -> FloatArray:
    x = finite_array(name, value)
    if not -x.ndim <= axis < x.ndim:
        raise ValueError(f"axis must be in [{-x.ndim}, {x.ndim - 1}] for {name}, got {axis!r}")
    if x.shape[axis] < min_samples:
        raise ValueError(
            f"{name} must have at least {min_samples} sample(s) along axis {axis}, "
            f"got {x.shape[axis]}"
        )
    return x


def _as_result(values: FloatArray) -> float | FloatArray:
    return float(values) if values.ndim == 0 else values


@dataclass(frozen=True)
class _WeightingParams:
    """Corner frequencies (Hz) and quality factors of ISO 2631-1:1997, Annex A."""

    f1: float
    f2: float
    f3: float
    f4: float
    q4: float
    f5: float | None = None
    q5: float | None = None
    f6: float | None = None
    q6: float | None = None


_WEIGHTINGS: dict[str, _WeightingParams] = {
    "Wk": _WeightingParams(0.4, 100.0, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91),
    "Wd": _WeightingParams(0.4, 100.0, 2.0, 2.0, 0.63),
}

# An analog biquad factor: (numerator, denominator) coefficients in s, highest power first.
_Biquad = tuple[tuple[float, float, float], tuple[float, float, float]]


def _analog_factors(kind: WeightingKind) -> dict[str, _Biquad]:
    p = _WEIGHTINGS[kind]
    w1, w2, w3, w4 = (2.0 * math.pi * f for f in (p.f1, p.f2, p.f3, p.f4))
    q = _Q_BUTTERWORTH
    factors: dict[str, _Biquad] = {
        "highpass": ((1.0, 0.0, 0.0), (1.0, w1 / q, w1**2)),
        "lowpass": ((0.0, 0.0, w2**2), (1.0, w2 / q, w2**2)),
        "transition": ((0.0, w4**2 / w3, w4**2), (1.0, w4 / p.q4, w4**2)),
    }
    if p.f5 is not None and p.q5 is not None and p.f6 is not None and p.q6 is not None:
        w5, w6 = 2.0 * math.pi * p.f5, 2.0 * math.pi * p.f6
        factors["step"] = ((1.0, w5 / p.q5, w5**2), (1.0, w6 / p.q6, w6**2))
    return factors


def _eval_factor(factor: _Biquad, s: ComplexArray) -> ComplexArray:
    num, den = factor
    return np.polyval(num, s) / np.polyval(den, s)


def weighting_response(kind: WeightingKind, f_hz: ArrayLike) -> ComplexArray:
    """Analog ISO 2631-1:1997 weighting H(j 2 pi f) = H_h H_l H_t H_s (Annex A).

    Args:
        kind: "Wk" (vertical, z axis) or "Wd" (horizontal, x and y axes).
        f_hz: frequencies (Hz), finite and >= 0, any shape.

    Returns:
        Complex response of the shape of ``f_hz``.
    """
    kind = _check_kind(kind)
    f = finite_array("f_hz", f_hz, min_ndim=0)
    if np.any(f < 0.0):
        raise ValueError("f_hz must be >= 0 Hz everywhere")
    s = np.asarray(2j * math.pi * f, dtype=np.complex128)
    h = np.ones(f.shape, dtype=np.complex128)
    for factor in _analog_factors(kind).values():
        h = h * _eval_factor(factor, s)
    return h


def weighting_magnitude(kind: WeightingKind, f_hz: ArrayLike) -> FloatArray:
    """|H(j 2 pi f)| of the analog ISO 2631-1 weighting (see :func:`weighting_response`)."""
    return np.abs(weighting_response(kind, f_hz))


def _bilinear_prewarped(factor: _Biquad, fs: float, f_warp: float) -> FloatArray:
    # Bilinear transform s = K (1 - z^-1) / (1 + z^-1), K chosen so f_warp maps exactly.
    k = 2.0 * math.pi * f_warp / math.tan(math.pi * f_warp / fs)

    def mapped(c: tuple[float, float, float]) -> FloatArray:
        c0, c1, c2 = c[0] * k * k, c[1] * k, c[2]
        return np.array([c0 + c1 + c2, 2.0 * (c2 - c0), c0 - c1 + c2])

    b, a = mapped(factor[0]), mapped(factor[1])
    return np.concatenate([b / a[0], a / a[0]])


def _matched_poles(den: tuple[float, float, float], fs: float) -> FloatArray:
    # s^2 + (w/Q) s + w^2 with Q > 1/2: poles -sigma +- j w_d map to exp(s_p / fs).
    w = math.sqrt(den[2])
    sigma = den[1] / 2.0
    w_d = math.sqrt(w * w - sigma * sigma)
    r = math.exp(-sigma / fs)
    return np.array([1.0, -2.0 * r * math.cos(w_d / fs), r * r])


def _fit_min_phase_numerator(
    target_sq: Callable[[FloatArray], FloatArray], a: FloatArray, fs: float, f_band: float
) -> tuple[ComplexArray, float]:
    """Zeros and gain of a minimum-phase FIR numerator B with |B/A|^2 ~ target_sq.

    Linear least squares on the cosine polynomial |B(e^jw)|^2 = sum_k c_k cos(k w) in relative
    error, then spectral factorisation (Fejer-Riesz: the zeros inside the unit circle).
    """
    m = _FIT_NUMERATOR_ORDER
    w_band = 2.0 * math.pi * f_band / fs
    w = np.concatenate(
        [
            np.linspace(0.0, w_band, _FIT_POINTS_IN_BAND),
            np.linspace(w_band, math.pi, _FIT_POINTS_OUT_OF_BAND + 1)[1:],
        ]
    )
    weight = np.concatenate(
        [np.ones(_FIT_POINTS_IN_BAND), np.full(_FIT_POINTS_OUT_OF_BAND, _FIT_OUT_OF_BAND_WEIGHT)]
    )
    a_mag_sq = np.abs(np.exp(-1j * np.outer(w, np.arange(a.size))) @ a) ** 2
    y = target_sq(w * fs / (2.0 * math.pi)) * a_mag_sq
    scale = weight / y
    basis = np.cos(np.outer(w, np.arange(m + 1)))
    c, *_ = np.linalg.lstsq(basis * scale[:, None], y * scale, rcond=None)
    w_check = np.linspace(0.0, math.pi, 8 * (m + 1) * 64 + 1)
    if np.min(np.cos(np.outer(w_check, np.arange(m + 1))) @ c) <= 0.0:
        raise RuntimeError("weighting design failed: fitted |B|^2 is not positive")
    # z^m P(z) with P(z) = c0 + sum_k (c_k / 2) (z^k + z^-k); its roots come in pairs (r, 1/r).
    laurent = np.concatenate([c[:0:-1] / 2.0, [c[0]], c[1:] / 2.0])
    roots = np.roots(laurent)
    zeros = roots[np.argsort(np.abs(roots))[:m]]
    if np.max(np.abs(zeros)) >= 1.0:
        raise RuntimeError("weighting design failed: no minimum-phase factor")
    b_monic = np.real(np.poly(zeros))
    b_mag_sq = np.abs(np.exp(-1j * np.outer(w, np.arange(m + 1))) @ b_monic) ** 2
    gain = math.sqrt(
        float(np.mean((basis @ c)[:_FIT_POINTS_IN_BAND] / b_mag_sq[:_FIT_POINTS_IN_BAND]))
    )
    return np.asarray(zeros, dtype=np.complex128), gain


@functools.lru_cache(maxsize=64)
def _design_sos(kind: WeightingKind, fs: float) -> FloatArray:
    factors = _analog_factors(kind)
    p = _WEIGHTINGS[kind]
    sections = [_bilinear_prewarped(factors["highpass"], fs, p.f1)]
    if "step" in factors and p.f5 is not None and p.f6 is not None:
        sections.append(_bilinear_prewarped(factors["step"], fs, math.sqrt(p.f5 * p.f6)))

    keep_lowpass = p.f2 <= _LOWPASS_KEEP_RATIO * fs
    a = _matched_poles(factors["transition"][1], fs)
    if keep_lowpass:
        a = np.convolve(a, _matched_poles(factors["lowpass"][1], fs))

    def target_sq(f: FloatArray) -> FloatArray:
        s = np.asarray(2j * math.pi * f, dtype=np.complex128)
        h = _eval_factor(factors["transition"], s) * _eval_factor(factors["lowpass"], s)
        return np.abs(h) ** 2

    f_band = min(_FIT_BAND_RATIO * fs, _FIT_BAND_MAX_HZ)
    zeros, gain = _fit_min_phase_numerator(target_sq, a, fs, f_band)
    poles = np.roots(a)
    from scipy import signal  # imported on use: scipy.signal is slow to import

    sections.extend(signal.zpk2sos(zeros, poles, gain))
    sos = np.array(sections, dtype=np.float64)
    sos.setflags(write=False)
    return sos


def weighting_sos(kind: WeightingKind, fs: float) -> FloatArray:
    """Discrete ISO 2631-1 weighting as second-order sections (``scipy.signal`` format).

    The design (module docstring) matches the analog magnitude within
    :data:`WEIGHTING_MAGNITUDE_TOLERANCE` (1 %) over 0.5 Hz .. min(40 Hz, 0.3 fs) for every
    fs in [:data:`FS_MIN_HZ`, :data:`FS_MAX_HZ`] and has its phase up to a pure time advance.

    Args:
        kind: "Wk" or "Wd".
        fs: sample rate (Hz), in [50, 20000].

    Returns:
        Array (n_sections, 6) of [b0, b1, b2, 1, a1, a2] rows (a new, writable copy).
    """
    return _design_sos(_check_kind(kind), check_sample_rate(fs)).copy()


def weighted_signal(acc: ArrayLike, fs: float, kind: WeightingKind, axis: int = -1) -> FloatArray:
    """Frequency-weighted acceleration a_w(t) (ISO 2631-1:1997, 6.4), filtered from rest.

    Args:
        acc: acceleration (m/s^2), finite, any shape; time along ``axis``.
        fs: sample rate (Hz), in [50, 20000].
        kind: "Wk" or "Wd".
        axis: time axis.
    """
    sos = weighting_sos(kind, fs)
    x = _signal("acc", acc, axis)
    from scipy import signal  # on use, as above

    return signal.sosfilt(sos, x, axis=axis)


def weighted_rms(
    acc: ArrayLike, fs: float, kind: WeightingKind, axis: int = -1
) -> float | FloatArray:
    """Weighted r.m.s. acceleration a_w = [(1/T) integral a_w(t)^2 dt]^(1/2) (m/s^2).

    ISO 2631-1:1997, 6.1 (basic evaluation method). The weighting starts from rest, so the
    first seconds carry its transient (time constant about 0.6 s of the 0.4 Hz high-pass).
    """
    aw = weighted_signal(acc, fs, kind, axis)
    return _as_result(np.sqrt(np.mean(aw * aw, axis=axis)))


def vdv(acc: ArrayLike, fs: float, kind: WeightingKind, axis: int = -1) -> float | FloatArray:
    """Fourth-power vibration dose value VDV = [integral a_w(t)^4 dt]^(1/4) (m/s^1.75).

    ISO 2631-1:1997, 6.3.2; the integral is the rectangle sum over samples, sum a_w^4 / fs. For
    a sinusoid of amplitude A over a whole number of periods T this is (3 T / 8)^(1/4) A |W(f)|.
    """
    aw = weighted_signal(acc, fs, kind, axis)
    return _as_result((np.sum(aw**4, axis=axis) / float(fs)) ** 0.25)


def combined_vibration_total(
    a_wx: float, a_wy: float, a_wz: float, kx: float = 1.0, ky: float = 1.0, kz: float = 1.0
) -> float:
    """Vibration total value a_v = (kx^2 a_wx^2 + ky^2 a_wy^2 + kz^2 a_wz^2)^(1/2) (m/s^2).

    ISO 2631-1:1997, 6.5. The defaults are the comfort factors for a seated person at the seat
    surface, kx = ky = kz = 1 (8.2); for health use kx = ky = 1.4, kz = 1 (7.2).

    Args:
        a_wx, a_wy, a_wz: weighted r.m.s. accelerations (m/s^2), finite and >= 0.
        kx, ky, kz: multiplying factors (-), finite and >= 0.
    """
    total = 0.0
    for name, value in (("a_wx", a_wx), ("a_wy", a_wy), ("a_wz", a_wz)):
        if finite_scalar(name, value) < 0.0:
            raise ValueError(f"{name} must be a finite number >= 0 m/s^2, got {value!r}")
    for name, value in (("kx", kx), ("ky", ky), ("kz", kz)):
        if finite_scalar(name, value) < 0.0:
            raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
    for k, a in ((kx, a_wx), (ky, a_wy), (kz, a_wz)):
        total += (float(k) * float(a)) ** 2
    return math.sqrt(total)


# ISO 2631-1:1997, Annex C: (lower bound of the band in m/s^2, label), most severe last.
_COMFORT_BANDS: tuple[tuple[float, str], ...] = (
    (0.0, "not uncomfortable"),
    (0.315, "a little uncomfortable"),
    (0.5, "fairly uncomfortable"),
    (0.8, "uncomfortable"),
    (1.25, "very uncomfortable"),
    (2.0, "extremely uncomfortable"),
)


def comfort_label(a_w: float) -> str:
    """Comfort reaction for a weighted acceleration a_w or a_v (m/s^2), ISO 2631-1 Annex C.

    Annex C's bands overlap (< 0.315 not uncomfortable, 0.315-0.63 a little, 0.5-1 fairly,
    0.8-1.6 uncomfortable, 1.25-2.5 very, > 2 extremely uncomfortable). The label is that of
    the most severe band whose lower bound a_w reaches (a lower bound belongs to its band), so
    a_w = 0.5 is "fairly uncomfortable"; the label's band always contains a_w.

    Args:
        a_w: finite and >= 0 (m/s^2).
    """
    v = finite_scalar("a_w", a_w)
    if v < 0.0:
        raise ValueError(f"a_w must be a finite number >= 0 m/s^2, got {a_w!r}")
    label = _COMFORT_BANDS[0][1]
    for lower, name in _COMFORT_BANDS:
        if v >= lower:
            label = name
    return label


class OnlineWeighting:
    """Streaming ISO 2631-1 weighting of a batch of signals, one sample per :meth:`step`.

    Runs the direct-form II transposed biquad recursion of ``scipy.signal.sosfilt``,

        y = b0 x + z1,   z1 <- b1 x - a1 y + z2,   z2 <- b2 x - a2 y,

    section after section, with numpy arrays over the batch and in the same operation order, so
    the output equals ``sosfilt(weighting_sos(kind, fs), x)`` along time (to round-off, in
    practice bit for bit). The state is plain arrays: instances copy and pickle.

    Args:
        kind: "Wk" or "Wd".
        fs: sample rate (Hz), in [50, 20000].
        batch_shape: shape of one sample, e.g. () for one signal, (n,) or (n, k); an integer n
            means (n,).
    """

    def __init__(
        self, kind: WeightingKind, fs: float, batch_shape: int | Sequence[int] = ()
    ) -> None:
        self.kind: WeightingKind = _check_kind(kind)
        self.fs = check_sample_rate(fs)
        shape = (batch_shape,) if isinstance(batch_shape, (int, np.integer)) else tuple(batch_shape)
        if not all(isinstance(n, (int, np.integer)) and n >= 1 for n in shape):
            raise ValueError(f"batch_shape must be a tuple of integers >= 1, got {batch_shape!r}")
        self.batch_shape: tuple[int, ...] = tuple(int(n) for n in shape)
        self.sos = weighting_sos(self.kind, self.fs)
        # Python floats: array-by-scalar products are the cheapest numpy operations per step.
        self._coefficients = tuple(
            (float(b0), float(b1), float(b2), float(a1), float(a2))
            for b0, b1, b2, _, a1, a2 in self.sos
        )
        self.state: FloatArray = np.zeros((self.sos.shape[0], 2, *self.batch_shape))
        """DF2T state (n_sections, 2, *batch_shape), as ``zi`` of ``sosfilt``."""

    def step(self, x: ArrayLike) -> FloatArray:
        """Weight one sample per batch member; returns a new array of ``batch_shape``."""
        u = np.asarray(x, dtype=np.float64)
        if u.shape != self.batch_shape:
            raise ValueError(f"x must have shape batch_shape = {self.batch_shape}, got {u.shape}")
        if not np.isfinite(u).all():
            raise ValueError("x must contain only finite values (no NaN or inf)")
        state = self.state
        for s, (b0, b1, b2, a1, a2) in enumerate(self._coefficients):
            z = state[s]
            y = b0 * u + z[0]
            z[0] = b1 * u - a1 * y + z[1]
            z[1] = b2 * u - a2 * y
            u = y
        return np.array(u, dtype=np.float64, copy=True)

    def reset(self, mask: ArrayLike | None = None) -> None:
        """Zero the state of all members, or of those where ``mask`` (bool, batch_shape) is True."""
        if mask is None:
            self.state[...] = 0.0
            return
        m = np.asarray(mask)
        if m.dtype != np.bool_ or m.shape != self.batch_shape:
            raise ValueError(
                f"mask must be a bool array of shape batch_shape = {self.batch_shape}, "
                f"got dtype {m.dtype} and shape {m.shape}"
            )
        self.state[:, :, m] = 0.0

    def reset_member(self, i: int) -> None:
        """Zero the state of member ``i`` of a one-dimensional batch (``reset`` of one member,
        without building and checking a mask)."""
        if len(self.batch_shape) != 1 or not 0 <= i < self.batch_shape[0]:
            raise ValueError(f"member must be in [0, {self.batch_shape}), got {i!r}")
        self.state[:, :, i] = 0.0
