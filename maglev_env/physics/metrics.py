"""Ride-comfort metrics: Sperling's ride index, PSD checks, floor motion and ride summaries.

All inputs are SI (accelerations in m/s^2, frequencies in Hz, times in s) unless a name says
otherwise; Sperling's formula is defined in cm/s^2 and the conversion is done inside.

The ISO 2631-1 weightings (Wk, Wd: analog response, discrete filter, a_w, VDV, a_v and the comfort
label) are in :mod:`maglev_env.physics.iso2631`; this module re-exports them, so that every
ride metric is importable from here.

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

Ride-quality scale. :func:`sperling_label` treats each mark of the scale as the upper limit of its
grade, so it picks the more severe grade where the scale is ambiguous (as
:func:`~maglev_env.physics.iso2631.comfort_label` does for ISO 2631-1 Annex C).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from .._checks import finite_array, finite_scalar, positive_scalar, signal_1d
from ..arrays import FloatArray

# The ISO 2631-1 names stay importable from here (explicit re-exports).
from .iso2631 import FS_MAX_HZ as FS_MAX_HZ
from .iso2631 import FS_MIN_HZ as FS_MIN_HZ
from .iso2631 import WEIGHTING_MAGNITUDE_TOLERANCE as WEIGHTING_MAGNITUDE_TOLERANCE
from .iso2631 import ComplexArray as ComplexArray
from .iso2631 import OnlineWeighting as OnlineWeighting
from .iso2631 import WeightingKind as WeightingKind
from .iso2631 import check_sample_rate as check_sample_rate
from .iso2631 import combined_vibration_total as combined_vibration_total
from .iso2631 import comfort_label as comfort_label
from .iso2631 import vdv as vdv
from .iso2631 import weighted_rms as weighted_rms
from .iso2631 import weighted_signal as weighted_signal
from .iso2631 import weighting_magnitude as weighting_magnitude
from .iso2631 import weighting_response as weighting_response
from .iso2631 import weighting_sos as weighting_sos

Direction = Literal["vertical", "lateral"]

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


def _check_direction(direction: object) -> Direction:
    if direction not in ("vertical", "lateral"):
        raise ValueError(f"direction must be 'vertical' or 'lateral', got {direction!r}")
    return direction  # type: ignore[return-value]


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
    fs = positive_scalar("fs", fs)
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
    xs = signal_1d("x", x, min_samples=8)
    fs_v = positive_scalar("fs", fs)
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
    from scipy import signal  # imported on use: scipy.signal is slow to import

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
    fv = signal_1d("f", f)
    pv = signal_1d("psd", psd)
    lf = signal_1d("limit_f", limit_f, min_samples=2)
    lp = signal_1d("limit_psd", limit_psd, min_samples=2)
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
    f = finite_array("f_hz", f_hz, min_ndim=0)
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
    lo = finite_scalar("band_hz[0]", band_hz[0])
    hi = finite_scalar("band_hz[1]", band_hz[1])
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
    f = signal_1d("f_hz", f_hz, min_samples=2)
    g = signal_1d("psd", psd, min_samples=2)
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
    v = finite_scalar("wz", wz)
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
    a = finite_array("a_vehicle", a_vehicle, min_ndim=2)
    if a.ndim != 2 or a.shape[1] != N_VEHICLE_DOF:
        raise ValueError(f"a_vehicle must have shape (N, {N_VEHICLE_DOF}), got {a.shape}")
    x = finite_array("points_x_m", points_x_m)
    if x.ndim != 1:
        raise ValueError(f"points_x_m must be a sequence of positions, got shape {x.shape}")
    h = finite_scalar("floor_below_cg_m", floor_below_cg_m)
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
    fs_v = check_sample_rate(fs)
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
        return positive_scalar("t_or_fs", t_or_fs)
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
    av = signal_1d("acc_vertical", acc_vertical, min_samples=8)
    al = signal_1d("acc_lateral", acc_lateral, min_samples=8)
    if al.size != av.size:
        raise ValueError(
            f"acc_lateral must have the length of acc_vertical ({av.size}), got {al.size}"
        )
    fs = check_sample_rate(_sample_rate(t_or_fs, av.size), "t_or_fs (as a sample rate)")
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
