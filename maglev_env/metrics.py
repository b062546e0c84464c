"""Ride-comfort metrics: ISO 2631-1 weighting, Sperling's ride index, PSD checks, floor motion.

All inputs are SI (accelerations in m/s^2, frequencies in Hz, times in s) unless a name says
otherwise; Sperling's formula is defined in cm/s^2 and the conversion is done inside.

ISO 2631-1:1997 frequency weightings (Annex A). The analog weighting is the product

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

Sperling's ride index (Sperling and Betzhold 1956, "Beitrag zur Beurteilung des Fahrkomforts in
Schienenfahrzeugen", Glasers Annalen 80; spectral form as in Garg and Dukkipati, Dynamics of
Railway Vehicle Systems, 1984). EN 12299 itself defines the comfort index N_MV, not W_z. Here

    W_z = [2 integral_{f_lo}^{f_hi} B(f)^2 G(f) df]^0.15,   0.15 = 3/20 (often written 1/6.67),

    B_z(f) = 0.588 sqrt[(1.911 f^2 + (0.25 f^2)^2)
                        / ((1 - 0.277 f^2)^2 + (1.563 f - 0.0368 f^3)^2)],   B_y = 1.25 B_z,

with G the one-sided acceleration PSD in (cm/s^2)^2/Hz over 0.5 .. 30 Hz by default. A sinusoid
of amplitude A (cm/s^2) has one-sided power A^2 / 2, so this form gives W_z = (B(f) A)^0.3. The
factor 2 makes this agree with Sperling's single-frequency formula 0.896 (A^3 F(f) / f)^0.1
(vertical F = 0.325 f^2 below 5.9 Hz, 400 / f^2 to 20 Hz) within 2.5 % over 1 .. 10 Hz (largest
at the kink of F at 5.9 Hz; lateral, with its own F, within 3.2 %), B being a smooth fit of that
curve; without the factor W_z would be 1 - 2^-0.15 = 10 % low everywhere.

Comfort scales. ISO 2631-1 Annex C gives overlapping bands of a_w (m/s^2); :func:`comfort_label`
resolves the overlaps by the lower-bound convention (the most severe band whose lower bound the
value reaches). :func:`sperling_label` treats each mark of the ride-quality scale as the upper
limit of its grade. Both thus pick the more severe grade where a scale is ambiguous.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .arrays import FloatArray

ComplexArray = NDArray[np.complex128]

WeightingKind = Literal["Wk", "Wd"]
Direction = Literal["vertical", "lateral"]

FS_MIN_HZ = 50.0
"""Lowest sample rate for the discrete weighting: Nyquist 25 Hz still covers 0.5 .. 15 Hz."""
FS_MAX_HZ = 20000.0
"""Highest sample rate for the discrete weighting (accuracy verified up to here)."""
WEIGHTING_MAGNITUDE_TOLERANCE = 0.01
"""Stated bound on |H_d|/|H_a| - 1 over 0.5 Hz .. min(40 Hz, 0.3 fs)."""

SPERLING_BAND_HZ = (0.5, 30.0)
"""Default integration band of Sperling's index (the range of Sperling's F(f) correction)."""
_SPERLING_EXPONENT = 0.15  # 3/20: W_z scales as a^0.3 (Sperling's a^3, tenth root).
_CM_PER_M = 100.0

BOGIE_X_M = (3.62, 0.0, -3.62)
"""Longitudinal positions of the front, middle and rear bogies of UTM-01 (Kwon et al. 2008)."""
FLOOR_POINTS: Mapping[str, float] = {"front": 3.62, "middle": 0.0, "rear": -3.62}
"""Cabin floor points above the bogies on the centre line: name -> longitudinal position (m)."""
N_VEHICLE_DOF = 11
_SWAY, _HEAVE, _ROLL, _PITCH, _YAW = 0, 1, 2, 3, 4  # DOF order of Kwon et al. (2008), Eq. 10.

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


# --------------------------------------------------------------------------------------------
# Validation helpers


def _finite_scalar(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be a finite real number, got {value!r}")
    return v


def _positive_scalar(name: str, value: object) -> float:
    v = _finite_scalar(name, value)
    if v <= 0.0:
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return v


def _check_kind(kind: object) -> WeightingKind:
    if kind not in _WEIGHTINGS:
        raise ValueError(f"kind must be one of {sorted(_WEIGHTINGS)}, got {kind!r}")
    return kind  # type: ignore[return-value]


def _check_direction(direction: object) -> Direction:
    if direction not in ("vertical", "lateral"):
        raise ValueError(f"direction must be 'vertical' or 'lateral', got {direction!r}")
    return direction  # type: ignore[return-value]


def _check_fs(fs: object, name: str = "fs") -> float:
    v = _finite_scalar(name, fs)
    if not FS_MIN_HZ <= v <= FS_MAX_HZ:
        raise ValueError(
            f"{name} must be in [{FS_MIN_HZ:g}, {FS_MAX_HZ:g}] Hz for the ISO 2631-1 weighting "
            f"(minimum {FS_MIN_HZ:g} Hz), got {fs!r}"
        )
    return v


def _finite_array(name: str, value: ArrayLike, min_ndim: int = 1) -> FloatArray:
    try:
        x = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of finite real numbers") from None
    if x.ndim < min_ndim:
        raise ValueError(f"{name} must have at least {min_ndim} dimension(s), got {x.ndim}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must contain only finite values (no NaN or inf)")
    return x


def _signal(name: str, value: ArrayLike, axis: int, min_samples: int = 1) -> FloatArray:
    x = _finite_array(name, value)
    if not -x.ndim <= axis < x.ndim:
        raise ValueError(f"axis must be in [{-x.ndim}, {x.ndim - 1}] for {name}, got {axis!r}")
    if x.shape[axis] < min_samples:
        raise ValueError(
            f"{name} must have at least {min_samples} sample(s) along axis {axis}, "
            f"got {x.shape[axis]}"
        )
    return x


def _signal_1d(name: str, value: ArrayLike, min_samples: int = 1) -> FloatArray:
    x = _finite_array(name, value)
    if x.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {x.shape}")
    if x.size < min_samples:
        raise ValueError(f"{name} must have at least {min_samples} samples, got {x.size}")
    return x


def _as_result(values: FloatArray) -> float | FloatArray:
    return float(values) if values.ndim == 0 else values


# --------------------------------------------------------------------------------------------
# ISO 2631-1 weightings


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
    f = _finite_array("f_hz", f_hz, min_ndim=0)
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
    return _design_sos(_check_kind(kind), _check_fs(fs)).copy()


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
    from scipy import signal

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
        if _finite_scalar(name, value) < 0.0:
            raise ValueError(f"{name} must be a finite number >= 0 m/s^2, got {value!r}")
    for name, value in (("kx", kx), ("ky", ky), ("kz", kz)):
        if _finite_scalar(name, value) < 0.0:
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
    v = _finite_scalar("a_w", a_w)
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
        self.fs = _check_fs(fs)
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


# --------------------------------------------------------------------------------------------
# PSD estimate and limit check


def default_nperseg(n_samples: int, fs: float) -> int:
    """Welch segment length: the power of two nearest (in log) to 10 s, at most n_samples.

    About 10 s (7.1 .. 14.1 s) resolves 0.1 Hz and still averages 4 to 6 half-overlapping
    segments over a 30 s crossing at 100 .. 1000 Hz; shorter records fall back to the largest
    power of two that fits.

    Args:
        n_samples: record length, integer >= 1.
        fs: sample rate (Hz), > 0.
    """
    if not (isinstance(n_samples, (int, np.integer)) and n_samples >= 1):
        raise ValueError(f"n_samples must be an integer >= 1, got {n_samples!r}")
    fs = _positive_scalar("fs", fs)
    target = 2 ** round(math.log2(10.0 * fs))
    fitting = 2 ** math.floor(math.log2(n_samples))
    return int(min(target, fitting))


def one_sided_psd(
    x: ArrayLike,
    fs: float,
    nperseg: int | None = None,
    noverlap: int | None = None,
    window: str = "hann",
    detrend: Literal["constant", "linear", False] = "constant",
) -> tuple[FloatArray, FloatArray]:
    """One-sided PSD by Welch's method (Welch 1967; ``scipy.signal.welch``, density scaling).

    Defaults: Hann window, segments of :func:`default_nperseg` samples (about 10 s), 50 %
    overlap, mean removed per segment. Parseval: ``sum(Pxx) * df`` (df = fs / nperseg) equals
    the mean over segments of the window-weighted mean square sum(w^2 x^2) / sum(w^2) of the
    detrended segments, exactly; for a stationary signal that estimates its variance.

    Args:
        x: one-dimensional signal, finite, at least 8 samples (unit U).
        fs: sample rate (Hz), > 0.
        nperseg: segment length, integer in [8, len(x)]; None for the default.
        noverlap: overlap, integer in [0, nperseg - 1]; None for nperseg // 2.
        window: any window name ``scipy.signal.get_window`` accepts.
        detrend: "constant", "linear" or False.

    Returns:
        (f, Pxx): frequencies 0 .. fs/2 (Hz) and the PSD in U^2/Hz.
    """
    xs = _signal_1d("x", x, min_samples=8)
    fs_v = _positive_scalar("fs", fs)
    if nperseg is None:
        nperseg = default_nperseg(xs.size, fs_v)
    elif not (isinstance(nperseg, (int, np.integer)) and 8 <= nperseg <= xs.size):
        raise ValueError(f"nperseg must be an integer in [8, len(x) = {xs.size}], got {nperseg!r}")
    if noverlap is None:
        noverlap = nperseg // 2
    elif not (isinstance(noverlap, (int, np.integer)) and 0 <= noverlap < nperseg):
        raise ValueError(f"noverlap must be an integer in [0, nperseg - 1], got {noverlap!r}")
    if detrend not in ("constant", "linear", False):
        raise ValueError(f"detrend must be 'constant', 'linear' or False, got {detrend!r}")
    from scipy import signal

    f, pxx = signal.welch(
        xs,
        fs=fs_v,
        window=window,
        nperseg=int(nperseg),
        noverlap=int(noverlap),
        detrend=detrend,
        return_onesided=True,
        scaling="density",
    )
    return f, pxx


@dataclass(frozen=True)
class PsdLimitResult:
    """Outcome of :func:`psd_limit_check`.

    Attributes:
        passed: True when the PSD nowhere exceeds the limit in the compared range.
        worst_ratio: max psd / limit over the compared frequencies (-).
        worst_frequency_hz: frequency of that maximum (Hz).
        worst_band_hz: the exceeding band around the worst point, (f_lo, f_hi) in Hz, or None
            when passed.
        exceeding_bands_hz: all contiguous bands where psd / limit > 1, in increasing frequency.
        compared_range_hz: (f_lo, f_hi), the first and last PSD frequencies compared (those
            inside the overlap of the PSD and limit frequency ranges).
    """

    passed: bool
    worst_ratio: float
    worst_frequency_hz: float
    worst_band_hz: tuple[float, float] | None
    exceeding_bands_hz: tuple[tuple[float, float], ...]
    compared_range_hz: tuple[float, float]


def _crossing(f0: float, r0: float, f1: float, r1: float) -> float:
    # Where log(ratio) crosses 0 on the line through (log f0, log r0), (log f1, log r1).
    if r0 <= 0.0:
        return f1  # a zero PSD sample: the exceedance starts at the next sample
    t = -math.log(r0) / (math.log(r1) - math.log(r0))
    return math.exp(math.log(f0) + t * (math.log(f1) - math.log(f0)))


def psd_limit_check(
    f: ArrayLike, psd: ArrayLike, limit_f: ArrayLike, limit_psd: ArrayLike
) -> PsdLimitResult:
    """Compare a PSD with a limit curve given as (frequency, PSD) break points.

    The limit is interpolated linearly in log f - log PSD (straight lines on a log-log plot, the
    usual way such criteria are drawn, e.g. the UTACV ride criterion; no curve is shipped here)
    and compared at the PSD's frequencies inside the overlap of both ranges. Band edges are
    where log(psd / limit) crosses zero, interpolated log-log between samples; a band that
    reaches the end of the compared range ends at that range's end sample.

    Args:
        f: PSD frequencies (Hz), finite, strictly increasing, >= 0 (a 0 Hz bin is skipped).
        psd: PSD values, finite and >= 0, same length as f (any unit U^2/Hz).
        limit_f: limit break-point frequencies (Hz), strictly increasing and > 0, at least two.
        limit_psd: limit values at limit_f, finite and > 0, in the unit of psd.
    """
    fv = _signal_1d("f", f)
    pv = _signal_1d("psd", psd)
    lf = _signal_1d("limit_f", limit_f, min_samples=2)
    lp = _signal_1d("limit_psd", limit_psd, min_samples=2)
    if pv.size != fv.size:
        raise ValueError(f"psd must have the length of f ({fv.size}), got {pv.size}")
    if lp.size != lf.size:
        raise ValueError(f"limit_psd must have the length of limit_f ({lf.size}), got {lp.size}")
    if np.any(np.diff(fv) <= 0.0) or fv[0] < 0.0:
        raise ValueError("f must be strictly increasing and >= 0 Hz")
    if np.any(pv < 0.0):
        raise ValueError("psd must be >= 0 everywhere")
    if np.any(np.diff(lf) <= 0.0) or lf[0] <= 0.0:
        raise ValueError("limit_f must be strictly increasing and > 0 Hz")
    if np.any(lp <= 0.0):
        raise ValueError("limit_psd must be > 0 everywhere")
    inside = (fv >= lf[0]) & (fv <= lf[-1]) & (fv > 0.0)
    if not np.any(inside):
        raise ValueError(
            f"f must overlap limit_f's range [{lf[0]:g}, {lf[-1]:g}] Hz in at least one "
            f"frequency, got f in [{fv[0]:g}, {fv[-1]:g}] Hz"
        )
    fc, pc = fv[inside], pv[inside]
    limit = 10.0 ** np.interp(np.log10(fc), np.log10(lf), np.log10(lp))
    ratio = pc / limit
    worst = int(np.argmax(ratio))

    bands: list[tuple[float, float]] = []
    over = ratio > 1.0
    i, n = 0, fc.size
    while i < n:
        if not over[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and over[j + 1]:
            j += 1
        lo = fc[i] if i == 0 else _crossing(fc[i - 1], ratio[i - 1], fc[i], ratio[i])
        # The falling edge is the rising-edge formula walked from j + 1 down to j.
        hi = fc[j] if j == n - 1 else _crossing(fc[j + 1], ratio[j + 1], fc[j], ratio[j])
        bands.append((float(lo), float(hi)))
        i = j + 1
    worst_band = None
    if over[worst]:
        worst_band = next(b for b in bands if b[0] <= fc[worst] <= b[1])
    return PsdLimitResult(
        passed=not bool(np.any(over)),
        worst_ratio=float(ratio[worst]),
        worst_frequency_hz=float(fc[worst]),
        worst_band_hz=worst_band,
        exceeding_bands_hz=tuple(bands),
        compared_range_hz=(float(fc[0]), float(fc[-1])),
    )


# --------------------------------------------------------------------------------------------
# Sperling's ride index


def sperling_weighting(f_hz: ArrayLike, direction: Direction = "vertical") -> FloatArray:
    """Sperling's weighting B(f) (-): B_z as in the module docstring, B_y = 1.25 B_z.

    Args:
        f_hz: frequencies (Hz), finite and >= 0.
        direction: "vertical" (B_z) or "lateral" (B_y).
    """
    direction = _check_direction(direction)
    f = _finite_array("f_hz", f_hz, min_ndim=0)
    if np.any(f < 0.0):
        raise ValueError("f_hz must be >= 0 Hz everywhere")
    f2 = f * f
    num = 1.911 * f2 + (0.25 * f2) ** 2
    den = (1.0 - 0.277 * f2) ** 2 + (1.563 * f - 0.0368 * f * f2) ** 2
    b = 0.588 * np.sqrt(num / den)
    return 1.25 * b if direction == "lateral" else b


def _check_band(band_hz: Sequence[float]) -> tuple[float, float]:
    if len(band_hz) != 2:
        raise ValueError(f"band_hz must be a pair (f_lo, f_hi), got {band_hz!r}")
    lo = _finite_scalar("band_hz[0]", band_hz[0])
    hi = _finite_scalar("band_hz[1]", band_hz[1])
    if not 0.0 < lo < hi:
        raise ValueError(f"band_hz must satisfy 0 < f_lo < f_hi, got {band_hz!r}")
    return lo, hi


def sperling_from_psd(
    f_hz: ArrayLike,
    psd: ArrayLike,
    direction: Direction = "vertical",
    band_hz: Sequence[float] = SPERLING_BAND_HZ,
) -> float:
    """Sperling's ride index W_z = [2 integral B^2 G df]^0.15 from a one-sided PSD.

    The integral is the trapezoidal rule over the band, with the integrand at the band edges
    interpolated linearly. For a sinusoid of amplitude A (m/s^2) at f this gives
    W_z = (100 A B(f))^0.3 (module docstring).

    Args:
        f_hz: frequencies (Hz), finite, strictly increasing, covering band_hz.
        psd: one-sided acceleration PSD in (m/s^2)^2/Hz (converted to (cm/s^2)^2/Hz), >= 0.
        direction: "vertical" or "lateral".
        band_hz: integration band (f_lo, f_hi) in Hz, 0 < f_lo < f_hi.
    """
    direction = _check_direction(direction)
    lo, hi = _check_band(band_hz)
    f = _signal_1d("f_hz", f_hz, min_samples=2)
    g = _signal_1d("psd", psd, min_samples=2)
    if g.size != f.size:
        raise ValueError(f"psd must have the length of f_hz ({f.size}), got {g.size}")
    if np.any(np.diff(f) <= 0.0):
        raise ValueError("f_hz must be strictly increasing")
    if np.any(g < 0.0):
        raise ValueError("psd must be >= 0 everywhere")
    if f[0] > lo or f[-1] < hi:
        raise ValueError(
            f"f_hz must cover band_hz = ({lo:g}, {hi:g}) Hz, got [{f[0]:g}, {f[-1]:g}] Hz "
            "(lower band_hz[1] or raise the sample rate)"
        )
    integrand = sperling_weighting(f, direction) ** 2 * g * _CM_PER_M**2
    inner = (f > lo) & (f < hi)
    fb = np.concatenate([[lo], f[inner], [hi]])
    yb = np.concatenate(
        [[np.interp(lo, f, integrand)], integrand[inner], [np.interp(hi, f, integrand)]]
    )
    integral = float(np.sum(0.5 * (yb[1:] + yb[:-1]) * np.diff(fb)))
    return (2.0 * integral) ** _SPERLING_EXPONENT


def sperling(
    acc: ArrayLike,
    fs: float,
    direction: Direction = "vertical",
    psd_kwargs: Mapping[str, Any] | None = None,
    band_hz: Sequence[float] = SPERLING_BAND_HZ,
) -> float:
    """Sperling's ride index of an acceleration record (m/s^2) via :func:`one_sided_psd`.

    Args:
        acc: one-dimensional acceleration (m/s^2), finite.
        fs: sample rate (Hz), > 0; the Nyquist frequency must reach band_hz[1] (60 Hz by
            default).
        direction: "vertical" or "lateral".
        psd_kwargs: extra keyword arguments of :func:`one_sided_psd` (nperseg, noverlap, ...).
        band_hz: integration band (Hz).
    """
    f, pxx = one_sided_psd(acc, fs, **dict(psd_kwargs or {}))
    return sperling_from_psd(f, pxx, direction, band_hz)


# Ride-quality marks of Sperling's scale: each is the upper limit of its grade.
_SPERLING_GRADES: tuple[tuple[float, str], ...] = (
    (1.0, "very good"),
    (2.0, "good"),
    (3.0, "satisfactory"),
    (4.0, "acceptable for running"),
    (4.5, "not acceptable for running"),
)


def sperling_label(wz: float) -> str:
    """Ride-quality grade of Sperling's index: 1 very good, 2 good, 3 satisfactory,
    4 acceptable for running, 4.5 not acceptable for running, 5 dangerous.

    Each mark is the upper limit of its grade (W_z = 2 is "good", 2.01 "satisfactory"); above
    4.5 the grade is "dangerous".

    Args:
        wz: Sperling index, finite and >= 0.
    """
    v = _finite_scalar("wz", wz)
    if v < 0.0:
        raise ValueError(f"wz must be a finite number >= 0, got {wz!r}")
    for upper, name in _SPERLING_GRADES:
        if v <= upper:
            return name
    return "dangerous"


# --------------------------------------------------------------------------------------------
# Cabin floor accelerations and summaries


def floor_accelerations(
    a_vehicle: ArrayLike,
    points_x_m: Sequence[float] = BOGIE_X_M,
    floor_below_cg_m: float = 1.0,
) -> tuple[FloatArray, FloatArray]:
    """Vertical and lateral accelerations at cabin floor points on the centre line.

    Rigid-body kinematics for small rotations with x forward, y left, z up and right-hand
    rotations (the package's convention, Kwon et al. 2008, Eq. 3): a rotation vector theta
    moves a point r by theta x r, so the point (a, 0, -h), h below the centre of gravity, moves

        vertical  z = z_c - a th_y
        lateral   y = y_c + a th_z + h th_x

    (roll th_x > 0 lowers the left side and swings points below the CG to the left).

    Args:
        a_vehicle: accelerations (N, 11) of [y_c, z_c, th_x, th_y, th_z, z_1 .. z_6] in m/s^2
            and rad/s^2 (only the five cabin DOFs are used).
        points_x_m: longitudinal positions a (m) of the points, finite; default front, middle
            and rear bogie, +3.62, 0, -3.62 m.
        floor_below_cg_m: h, the floor's depth below the cabin centre of gravity (m), finite.
            The default 1.0 m is an assumption (the paper gives no cabin geometry).

    Returns:
        (vertical, lateral), each (N, len(points_x_m)) in m/s^2.
    """
    a = _finite_array("a_vehicle", a_vehicle, min_ndim=2)
    if a.ndim != 2 or a.shape[1] != N_VEHICLE_DOF:
        raise ValueError(f"a_vehicle must have shape (N, {N_VEHICLE_DOF}), got {a.shape}")
    x = _finite_array("points_x_m", points_x_m)
    if x.ndim != 1:
        raise ValueError(f"points_x_m must be a sequence of positions, got shape {x.shape}")
    h = _finite_scalar("floor_below_cg_m", floor_below_cg_m)
    vertical = a[:, [_HEAVE]] - a[:, [_PITCH]] * x[None, :]
    lateral = a[:, [_SWAY]] + a[:, [_YAW]] * x[None, :] + h * a[:, [_ROLL]]
    return vertical, lateral


def _stats(vertical: FloatArray, lateral: FloatArray, fs: float) -> dict[str, float]:
    return {
        "vertical_rms": float(np.sqrt(np.mean(vertical**2))),
        "vertical_peak": float(np.max(np.abs(vertical))),
        "vertical_awk": float(weighted_rms(vertical, fs, "Wk")),
        "lateral_rms": float(np.sqrt(np.mean(lateral**2))),
        "lateral_peak": float(np.max(np.abs(lateral))),
        "lateral_awd": float(weighted_rms(lateral, fs, "Wd")),
    }


def acceleration_stats(
    a_vehicle: ArrayLike,
    fs: float,
    points: Mapping[str, float] = FLOOR_POINTS,
    floor_below_cg_m: float = 1.0,
) -> dict[str, dict[str, float]]:
    """R.m.s., peak and ISO-weighted r.m.s. accelerations at the cabin centre and floor points.

    "centre" is the cabin centre of gravity (z_c'', y_c''); the other keys are the floor points
    of :func:`floor_accelerations`. Each entry holds vertical_rms, vertical_peak, vertical_awk
    (Wk), lateral_rms, lateral_peak and lateral_awd (Wd), in m/s^2; r.m.s. values are about zero,
    not about the mean.

    Args:
        a_vehicle: (N, 11) vehicle accelerations, DOF order of :func:`floor_accelerations`.
        fs: sample rate (Hz), in [50, 20000].
        points: name -> longitudinal position (m) of the floor points; "centre" is reserved.
        floor_below_cg_m: floor depth below the cabin centre of gravity (m).
    """
    fs_v = _check_fs(fs)
    if "centre" in points:
        raise ValueError("points must not contain the reserved name 'centre'")
    names = list(points)
    vertical, lateral = floor_accelerations(a_vehicle, [points[n] for n in names], floor_below_cg_m)
    a = np.asarray(a_vehicle, dtype=np.float64)
    out = {"centre": _stats(a[:, _HEAVE], a[:, _SWAY], fs_v)}
    for i, name in enumerate(names):
        out[name] = _stats(vertical[:, i], lateral[:, i], fs_v)
    return out


def _sample_rate(t_or_fs: float | ArrayLike, n_samples: int) -> float:
    t = np.asarray(t_or_fs, dtype=np.float64) if not np.isscalar(t_or_fs) else None
    if t is None or t.ndim == 0:
        return _positive_scalar("t_or_fs", t_or_fs)
    if t.ndim != 1 or t.size != n_samples or not np.all(np.isfinite(t)):
        raise ValueError(
            f"t_or_fs must be a sample rate (Hz) or a finite time vector of {n_samples} samples"
        )
    dt = np.diff(t)
    step = float(np.mean(dt))
    if step <= 0.0 or np.max(np.abs(dt - step)) > 1e-6 * step:
        raise ValueError(
            "t_or_fs must be uniformly spaced and increasing (relative jitter <= 1e-6)"
        )
    return 1.0 / step


def ride_summary(
    t_or_fs: float | ArrayLike,
    acc_vertical: ArrayLike,
    acc_lateral: ArrayLike,
    psd_kwargs: Mapping[str, Any] | None = None,
    sperling_band_hz: Sequence[float] = SPERLING_BAND_HZ,
) -> dict[str, float | str]:
    """Ride-comfort figures of one cabin record (vertical and lateral acceleration, m/s^2).

    Keys: cabin_vertical_awk, cabin_lateral_awd (ISO 2631-1 a_w, m/s^2), cabin_combined_av
    (a_v of the two axes with the comfort factors k = 1; no longitudinal axis is simulated),
    comfort_label (Annex C label of a_v), sperling_vertical, sperling_lateral and their
    *_label, cabin_vertical_vdv, cabin_lateral_vdv (m/s^1.75), cabin_*_rms and cabin_*_peak
    (unweighted, m/s^2), cabin_*_crest_factor (weighted peak / a_w; ISO 2631-1 6.2 accepts the
    r.m.s. method up to 9), duration_s and fs_hz.

    Args:
        t_or_fs: sample rate (Hz) or the uniformly spaced time vector (s).
        acc_vertical, acc_lateral: one-dimensional records of equal length, finite.
        psd_kwargs: keyword arguments of :func:`one_sided_psd` for Sperling's index.
        sperling_band_hz: Sperling integration band (Hz).
    """
    av = _signal_1d("acc_vertical", acc_vertical, min_samples=8)
    al = _signal_1d("acc_lateral", acc_lateral, min_samples=8)
    if al.size != av.size:
        raise ValueError(
            f"acc_lateral must have the length of acc_vertical ({av.size}), got {al.size}"
        )
    fs = _check_fs(_sample_rate(t_or_fs, av.size), "t_or_fs (as a sample rate)")
    aw_v = weighted_signal(av, fs, "Wk")
    aw_l = weighted_signal(al, fs, "Wd")
    awk = float(np.sqrt(np.mean(aw_v**2)))
    awd = float(np.sqrt(np.mean(aw_l**2)))
    a_v = combined_vibration_total(0.0, awd, awk)
    wz_v = sperling(av, fs, "vertical", psd_kwargs, sperling_band_hz)
    wz_l = sperling(al, fs, "lateral", psd_kwargs, sperling_band_hz)

    def crest(aw: FloatArray, rms: float) -> float:
        return float(np.max(np.abs(aw)) / rms) if rms > 0.0 else 0.0

    return {
        "cabin_vertical_awk": awk,
        "cabin_lateral_awd": awd,
        "cabin_combined_av": a_v,
        "comfort_label": comfort_label(a_v),
        "sperling_vertical": wz_v,
        "sperling_lateral": wz_l,
        "sperling_vertical_label": sperling_label(wz_v),
        "sperling_lateral_label": sperling_label(wz_l),
        "cabin_vertical_vdv": float((np.sum(aw_v**4) / fs) ** 0.25),
        "cabin_lateral_vdv": float((np.sum(aw_l**4) / fs) ** 0.25),
        "cabin_vertical_rms": float(np.sqrt(np.mean(av**2))),
        "cabin_lateral_rms": float(np.sqrt(np.mean(al**2))),
        "cabin_vertical_peak": float(np.max(np.abs(av))),
        "cabin_lateral_peak": float(np.max(np.abs(al))),
        "cabin_vertical_crest_factor": crest(aw_v, awk),
        "cabin_lateral_crest_factor": crest(aw_l, awd),
        "duration_s": av.size / fs,
        "fs_hz": fs,
    }
