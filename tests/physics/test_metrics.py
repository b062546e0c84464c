"""Tests of the ride-comfort metrics (ISO 2631-1, Sperling, Welch PSD, PSD limits, floor motion)."""

from __future__ import annotations

import copy
import math
import pickle

import numpy as np
import pytest
from scipy import signal

from maglev_env.physics import iso2631, metrics
from maglev_env.physics.metrics import (
    WEIGHTING_MAGNITUDE_TOLERANCE,
    OnlineWeighting,
    acceleration_stats,
    combined_vibration_total,
    comfort_label,
    default_nperseg,
    floor_accelerations,
    one_sided_psd,
    psd_limit_check,
    ride_summary,
    sperling,
    sperling_from_psd,
    sperling_label,
    sperling_weighting,
    vdv,
    weighted_rms,
    weighted_signal,
    weighting_magnitude,
    weighting_response,
    weighting_sos,
)

# ISO 2631-1:1997 weighting table values at nominal one-third-octave frequencies (3 digits).
WK_CHECK = [(1.0, 0.482), (2.0, 0.531), (5.0, 1.039), (6.3, 1.054), (8.0, 1.036), (16.0, 0.769)]
WK_CHECK += [(31.5, 0.405)]
WD_CHECK = [(0.5, 0.853), (1.0, 1.011), (2.0, 0.890), (4.0, 0.512), (8.0, 0.253)]


def _sine(amplitude: float, f: float, fs: float, duration: float, phase: float = 0.0):
    t = np.arange(round(duration * fs)) / fs
    return amplitude * np.sin(2.0 * np.pi * f * t + phase)


# ---------------------------------------------------------------------------------------------
# ISO 2631-1 weightings


@pytest.mark.parametrize(("f", "expected"), WK_CHECK)
def test_wk_check_values(f, expected) -> None:
    # The table gives three digits: rounding allows 5e-4, the stated test tolerance is 1e-3.
    assert weighting_magnitude("Wk", f) == pytest.approx(expected, abs=1e-3)


@pytest.mark.parametrize(("f", "expected"), WD_CHECK)
def test_wd_check_values(f, expected) -> None:
    assert weighting_magnitude("Wd", f) == pytest.approx(expected, abs=1e-3)


def test_analog_response_asymptotes() -> None:
    # H_h blocks DC; between f1 and f3 the Wd transition is flat (|Wd| ~ 1); the Wk step gives
    # (f5/f6)^2 at low and 1 at high frequency before the transition takes over.
    assert weighting_response("Wk", 0.0) == 0.0
    assert abs(weighting_response("Wd", 0.0)) == 0.0
    wk = iso2631._analog_factors("Wk")["step"]
    low = abs(iso2631._eval_factor(wk, np.array(0.0j)))
    assert low == pytest.approx((2.37 / 3.35) ** 2, rel=1e-12)
    # Above f2 the response falls as f^-3 (transition f^-1 times low-pass f^-2).
    ratio = weighting_magnitude("Wk", 4000.0) / weighting_magnitude("Wk", 2000.0)
    assert ratio == pytest.approx(1.0 / 8.0, rel=0.02)


@pytest.mark.parametrize("kind", ["Wk", "Wd"])
@pytest.mark.parametrize("fs", [50.0, 100.0, 200.0, 250.0, 300.0, 500.0, 1000.0, 2000.0])
def test_discrete_magnitude_matches_analog(kind, fs) -> None:
    f = np.geomspace(0.5, min(40.0, 0.3 * fs), 1500)
    _, h = signal.sosfreqz(weighting_sos(kind, fs), worN=f, fs=fs)
    err = np.abs(np.abs(h) / weighting_magnitude(kind, f) - 1.0)
    assert err.max() <= WEIGHTING_MAGNITUDE_TOLERANCE


@pytest.mark.parametrize("kind", ["Wk", "Wd"])
@pytest.mark.parametrize("fs", [100.0, 1000.0])
def test_discrete_phase_is_analog_up_to_a_time_shift(kind, fs) -> None:
    f = np.geomspace(0.5, min(40.0, 0.3 * fs), 1500)
    _, h = signal.sosfreqz(weighting_sos(kind, fs), worN=f, fs=fs)
    phase = np.unwrap(np.angle(h / weighting_response(kind, f)))
    w = 2.0 * np.pi * f
    shift = -np.sum(phase * w) / np.sum(w * w)  # least-squares pure delay (s)
    assert abs(shift) < 0.01  # a lead of a few ms at most (module docstring)
    assert np.degrees(np.max(np.abs(phase + w * shift))) < 3.0


def test_weighting_sos_is_stable_over_the_rate_range() -> None:
    for kind in ("Wk", "Wd"):
        for fs in np.geomspace(metrics.FS_MIN_HZ, metrics.FS_MAX_HZ, 25):
            sos = weighting_sos(kind, fs)
            _, p, _ = signal.sos2zpk(sos)
            assert np.all(np.abs(p) < 1.0)


@pytest.mark.parametrize(
    ("kind", "f"), [("Wk", 1.0), ("Wk", 4.0), ("Wk", 8.0), ("Wk", 16.0), ("Wd", 0.5), ("Wd", 2.0)]
)
@pytest.mark.parametrize("fs", [100.0, 500.0, 1000.0])
def test_aw_of_sinusoid_is_weighting_times_rms(kind, f, fs) -> None:
    x = _sine(0.7, f, fs, 60.0)
    # Discard the first 10 s: the 0.4 Hz high-pass decays with a 0.56 s time constant.
    aw = weighted_signal(x, fs, kind)[round(10.0 * fs) :]
    expected = weighting_magnitude(kind, f) * 0.7 / math.sqrt(2.0)
    assert np.sqrt(np.mean(aw**2)) == pytest.approx(expected, rel=5e-3)


def test_weighted_rms_and_vdv_work_along_an_axis() -> None:
    fs = 200.0
    x = np.stack([_sine(0.3, 2.0, fs, 20.0), _sine(0.6, 5.0, fs, 20.0)], axis=1)
    both = weighted_rms(x, fs, "Wk", axis=0)
    assert both.shape == (2,)
    assert both[1] == pytest.approx(weighted_rms(x[:, 1], fs, "Wk"), rel=1e-12)
    assert vdv(x, fs, "Wk", axis=0)[0] == pytest.approx(vdv(x[:, 0], fs, "Wk"), rel=1e-12)


@pytest.mark.parametrize(
    ("kind", "f", "fs"), [("Wk", 5.0, 100.0), ("Wk", 1.0, 1000.0), ("Wd", 2.0, 500.0)]
)
def test_vdv_of_sinusoid_closed_form(kind, f, fs) -> None:
    # VDV = (integral (A |W| sin)^4 dt)^(1/4) = (3 T / 8)^(1/4) A |W| over whole periods. Over
    # 400 s the start-up transient of the weighting changes the integral by under 0.1 %.
    duration, amplitude = 400.0, 0.4
    got = vdv(_sine(amplitude, f, fs, duration), fs, kind)
    expected = (3.0 * duration / 8.0) ** 0.25 * amplitude * weighting_magnitude(kind, f)
    assert got == pytest.approx(expected, rel=5e-3)


def test_combined_vibration_total() -> None:
    assert combined_vibration_total(0.3, 0.4, 0.0) == pytest.approx(0.5, rel=1e-15)
    # Health factors (ISO 2631-1, 7.2): kx = ky = 1.4, kz = 1.
    got = combined_vibration_total(0.1, 0.2, 0.3, kx=1.4, ky=1.4)
    assert got == pytest.approx(math.sqrt(0.14**2 + 0.28**2 + 0.3**2), rel=1e-15)


@pytest.mark.parametrize(
    ("a_w", "label"),
    [
        (0.0, "not uncomfortable"),
        (0.3149, "not uncomfortable"),
        (0.315, "a little uncomfortable"),
        (0.4999, "a little uncomfortable"),
        (0.5, "fairly uncomfortable"),
        (0.63, "fairly uncomfortable"),
        (0.7999, "fairly uncomfortable"),
        (0.8, "uncomfortable"),
        (1.0, "uncomfortable"),
        (1.2499, "uncomfortable"),
        (1.25, "very uncomfortable"),
        (1.6, "very uncomfortable"),
        (1.9999, "very uncomfortable"),
        (2.0, "extremely uncomfortable"),
        (2.5, "extremely uncomfortable"),
        (30.0, "extremely uncomfortable"),
    ],
)
def test_comfort_label_boundaries(a_w, label) -> None:
    assert comfort_label(a_w) == label


def test_comfort_label_lies_in_its_iso_band() -> None:
    bands = {
        "not uncomfortable": (0.0, 0.315),
        "a little uncomfortable": (0.315, 0.63),
        "fairly uncomfortable": (0.5, 1.0),
        "uncomfortable": (0.8, 1.6),
        "very uncomfortable": (1.25, 2.5),
        "extremely uncomfortable": (2.0, math.inf),
    }
    for a in np.linspace(0.0, 4.0, 4001):
        lo, hi = bands[comfort_label(a)]
        assert lo <= a <= hi


# ---------------------------------------------------------------------------------------------
# Online weighting


@pytest.mark.parametrize("batch_shape", [(), (5,), (4, 3)])
@pytest.mark.parametrize(("kind", "fs"), [("Wk", 100.0), ("Wd", 1000.0), ("Wk", 250.0)])
def test_online_weighting_equals_sosfilt(batch_shape, kind, fs) -> None:
    rng = np.random.default_rng(3)
    x = rng.standard_normal((1500, *batch_shape))
    online = OnlineWeighting(kind, fs, batch_shape)
    y = np.stack([online.step(xi) for xi in x])
    ref = signal.sosfilt(weighting_sos(kind, fs), x, axis=0)
    np.testing.assert_allclose(y, ref, rtol=0.0, atol=1e-12)


def test_online_weighting_reset_mask_restarts_masked_members() -> None:
    fs, n = 200.0, 400
    rng = np.random.default_rng(4)
    x = rng.standard_normal((2 * n, 3))
    sos = weighting_sos("Wk", fs)
    online = OnlineWeighting("Wk", fs, (3,))
    first = np.stack([online.step(xi) for xi in x[:n]])
    online.reset(np.array([False, True, False]))
    second = np.stack([online.step(xi) for xi in x[n:]])
    full = signal.sosfilt(sos, x, axis=0)
    restarted = signal.sosfilt(sos, x[n:, 1])
    np.testing.assert_allclose(first, full[:n], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(second[:, [0, 2]], full[n:, [0, 2]], rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(second[:, 1], restarted, rtol=0.0, atol=1e-12)
    online.reset()
    assert not np.any(online.state)


def test_online_weighting_reset_member_is_reset_of_that_member() -> None:
    rng = np.random.default_rng(6)
    x = rng.standard_normal((300, 3))
    by_mask, by_index = OnlineWeighting("Wd", 100.0, (3,)), OnlineWeighting("Wd", 100.0, (3,))
    for xi in x[:150]:
        by_mask.step(xi)
        by_index.step(xi)
    by_mask.reset(np.array([False, False, True]))
    by_index.reset_member(2)
    np.testing.assert_array_equal(by_index.state, by_mask.state)
    assert np.any(by_index.state[..., :2]) and not np.any(by_index.state[..., 2])
    for i in (3, -1):
        with pytest.raises(ValueError, match="member must be in"):
            by_index.reset_member(i)
    with pytest.raises(ValueError, match="member must be in"):
        OnlineWeighting("Wk", 100.0, (2, 2)).reset_member(0)


def test_online_weighting_copies_and_pickles() -> None:
    rng = np.random.default_rng(5)
    x = rng.standard_normal((300, 2))
    online = OnlineWeighting("Wd", 100.0, (2,))
    for xi in x[:100]:
        online.step(xi)
    clones = [pickle.loads(pickle.dumps(online)), copy.deepcopy(online)]
    expected = np.stack([online.step(xi) for xi in x[100:]])
    for clone in clones:
        np.testing.assert_array_equal(np.stack([clone.step(xi) for xi in x[100:]]), expected)


def test_online_weighting_rejects_bad_samples() -> None:
    online = OnlineWeighting("Wk", 100.0, (2,))
    with pytest.raises(ValueError, match="batch_shape"):
        online.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        online.step(np.array([0.0, np.nan]))
    with pytest.raises(ValueError, match="mask"):
        online.reset(np.array([1, 0]))
    with pytest.raises(ValueError, match="batch_shape"):
        OnlineWeighting("Wk", 100.0, (0,))


# ---------------------------------------------------------------------------------------------
# Welch PSD


def test_default_segment_length() -> None:
    assert default_nperseg(30_000, 100.0) == 1024
    assert default_nperseg(30_000, 200.0) == 2048
    assert default_nperseg(30_000, 500.0) == 4096
    assert default_nperseg(30_000, 1000.0) == 8192
    assert default_nperseg(3_000, 1000.0) == 2048  # short record: largest power of two that fits


def test_psd_parseval_identity_is_exact() -> None:
    # sum(P) df equals the mean over segments of sum(w^2 x_d^2) / sum(w^2), x_d = x - mean.
    rng = np.random.default_rng(6)
    fs, x = 200.0, rng.standard_normal(5000) + 0.2
    f, p = one_sided_psd(x, fs)
    nper = default_nperseg(x.size, fs)
    step = nper // 2
    w = signal.get_window("hann", nper)
    segs = [x[i : i + nper] - x[i : i + nper].mean() for i in range(0, x.size - nper + 1, step)]
    expected = np.mean([np.sum(w**2 * s**2) / np.sum(w**2) for s in segs])
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(expected, rel=1e-12)


def test_psd_integral_equals_variance() -> None:
    rng = np.random.default_rng(7)
    fs = 500.0
    noise = rng.standard_normal(2**16) * 0.3 + 1.0
    f, p = one_sided_psd(noise, fs)
    # 2^16 samples in 31 half-overlapping segments: estimation error well under 2 %.
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(np.var(noise), rel=0.02)
    sine = _sine(0.5, 3.7, fs, 60.0, phase=0.4)
    f, p = one_sided_psd(sine, fs)
    assert np.sum(p) * (f[1] - f[0]) == pytest.approx(0.5**2 / 2.0, rel=1e-3)


# ---------------------------------------------------------------------------------------------
# Sperling


@pytest.mark.parametrize("direction", ["vertical", "lateral"])
@pytest.mark.parametrize("f", [1.0, 2.0, 5.0, 10.0, 20.0])
@pytest.mark.parametrize("fs", [100.0, 500.0])
def test_sperling_of_sinusoid_closed_form(direction, f, fs) -> None:
    # W_z = (100 A B(f))^0.3. Welch spreads the line over a few 0.1 Hz bins where B^2 is almost
    # linear (error < 0.1 %); the tolerance of 0.5 % leaves room for that.
    amplitude = 0.5
    wz = sperling(_sine(amplitude, f, fs, 60.0, phase=0.3), fs, direction)
    expected = (100.0 * amplitude * sperling_weighting(f, direction)) ** 0.3
    assert wz == pytest.approx(expected, rel=5e-3)


def test_sperling_matches_the_single_frequency_formula() -> None:
    # Sperling's 0.896 (A^3 F(f) / f)^0.1, A in cm/s^2, agrees with the factor-2 PSD form within
    # 2.5 % (vertical) and 3.2 % (lateral) over 1-10 Hz.
    f = np.linspace(1.0, 10.0, 181)
    amplitude_cm = 80.0
    for direction, (c_low, f_knee, c_high), tol in [
        ("vertical", (0.325, 5.9, 400.0), 0.025),
        ("lateral", (0.8, 5.4, 650.0), 0.032),
    ]:
        correction = np.where(f < f_knee, c_low * f**2, c_high / f**2)
        classic = 0.896 * (amplitude_cm**3 * correction / f) ** 0.1
        psd_form = (amplitude_cm * sperling_weighting(f, direction)) ** 0.3
        assert np.max(np.abs(psd_form / classic - 1.0)) <= tol


def test_sperling_from_psd_of_a_flat_spectrum() -> None:
    # A flat PSD G0 gives W_z = (2 G0 1e4 integral B^2 df)^0.15; check against fine quadrature.
    f = np.linspace(0.0, 50.0, 5001)
    g0 = 1e-4
    fq = np.linspace(0.5, 30.0, 200_001)
    integral = np.trapezoid(sperling_weighting(fq) ** 2, fq)
    expected = (2.0 * g0 * 1e4 * integral) ** 0.15
    assert sperling_from_psd(f, np.full_like(f, g0)) == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize(
    ("wz", "label"),
    [
        (0.0, "very good"),
        (1.0, "very good"),
        (1.01, "good"),
        (2.0, "good"),
        (3.0, "satisfactory"),
        (3.5, "acceptable for running"),
        (4.0, "acceptable for running"),
        (4.2, "not acceptable for running"),
        (4.5, "not acceptable for running"),
        (4.51, "dangerous"),
        (6.0, "dangerous"),
    ],
)
def test_sperling_label(wz, label) -> None:
    assert sperling_label(wz) == label


# ---------------------------------------------------------------------------------------------
# PSD limit check


def test_psd_limit_loglog_interpolation_is_exact_on_a_power_law() -> None:
    # Two break points of L = c f^-2: log-log interpolation reproduces L exactly in between.
    f = np.linspace(0.0, 40.0, 801)
    c = 3e-3
    limit_f, limit_psd = np.array([0.5, 20.0]), c * np.array([0.5, 20.0]) ** -2.0
    inside = (f >= 0.5) & (f <= 20.0)
    psd = np.zeros_like(f)
    psd[inside] = 0.8 * c * f[inside] ** -2.0
    result = psd_limit_check(f, psd, limit_f, limit_psd)
    assert result.passed
    assert result.worst_ratio == pytest.approx(0.8, rel=1e-12)
    assert result.worst_band_hz is None and result.exceeding_bands_hz == ()
    assert result.compared_range_hz == (0.5, 20.0)


def test_psd_limit_known_band() -> None:
    # Constant PSD 1e-3 against the power law L = 1e-2 / f: ratio 0.1 f exceeds 1 above 10 Hz;
    # log ratio is linear in log f, so the interpolated edge is exact.
    f = np.linspace(0.1, 25.0, 250)
    result = psd_limit_check(f, np.full_like(f, 1e-3), [1.0, 100.0], [1e-2, 1e-4])
    assert not result.passed
    assert result.worst_ratio == pytest.approx(0.1 * 25.0, rel=1e-12)
    assert result.worst_frequency_hz == pytest.approx(25.0)
    lo, hi = result.worst_band_hz
    assert lo == pytest.approx(10.0, rel=1e-12)
    assert hi == pytest.approx(25.0)
    assert result.compared_range_hz == (f[f >= 1.0][0], 25.0)


def test_psd_limit_two_bumps() -> None:
    # ratio = 2 exp(-u^2) around 4 Hz and 1.5 exp(-u^2) around 12 Hz, u = ln(f / f0) / 0.2:
    # exceeding where u^2 < ln(peak), i.e. f0 exp(+-0.2 sqrt(ln peak)).
    f = np.linspace(0.5, 30.0, 29_501)
    limit = 1e-3

    def bump(peak: float, f0: float):
        return peak * np.exp(-((np.log(f / f0) / 0.2) ** 2))

    psd = limit * (bump(2.0, 4.0) + bump(1.5, 12.0))
    result = psd_limit_check(f, psd, [0.1, 100.0], [limit, limit])
    assert not result.passed
    assert len(result.exceeding_bands_hz) == 2
    for (lo, hi), (peak, f0) in zip(
        result.exceeding_bands_hz, [(2.0, 4.0), (1.5, 12.0)], strict=True
    ):
        half = 0.2 * math.sqrt(math.log(peak))
        assert lo == pytest.approx(f0 * math.exp(-half), rel=1e-4)
        assert hi == pytest.approx(f0 * math.exp(half), rel=1e-4)
    assert result.worst_frequency_hz == pytest.approx(4.0, abs=2e-3)
    assert result.worst_band_hz == result.exceeding_bands_hz[0]


# ---------------------------------------------------------------------------------------------
# Floor accelerations and summaries


def test_floor_accelerations_follow_rigid_body_kinematics() -> None:
    rng = np.random.default_rng(8)
    a = rng.standard_normal((50, 11))
    h = 1.3
    points = (3.62, 0.0, -3.62)
    vertical, lateral = floor_accelerations(a, points, floor_below_cg_m=h)
    theta = a[:, [2, 3, 4]]  # roll, pitch, yaw (rad/s^2)
    for i, x in enumerate(points):
        # A small rotation theta moves the point r = (x, 0, -h) by theta x r.
        moved = np.cross(theta, np.array([x, 0.0, -h]))
        np.testing.assert_allclose(lateral[:, i], a[:, 0] + moved[:, 1], rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(vertical[:, i], a[:, 1] + moved[:, 2], rtol=1e-14, atol=1e-14)
    # Same rule as the package's cabin points (Eq. 3b): z_cj = z_c - th_y a_j + th_x e_j.
    np.testing.assert_allclose(vertical[:, 0], a[:, 1] - 3.62 * a[:, 3], rtol=1e-14)


def test_acceleration_stats() -> None:
    fs = 100.0
    n = round(40.0 * fs)
    a = np.zeros((n, 11))
    a[:, 1] = _sine(0.2, 4.0, fs, 40.0)  # heave
    a[:, 3] = _sine(0.05, 1.0, fs, 40.0)  # pitch
    stats = acceleration_stats(a, fs)
    assert set(stats) == {"centre", "front", "middle", "rear"}
    assert stats["centre"]["vertical_rms"] == pytest.approx(0.2 / math.sqrt(2.0), rel=1e-3)
    assert stats["middle"]["vertical_peak"] == np.max(np.abs(a[:, 1]))
    assert stats["front"]["vertical_rms"] == pytest.approx(
        math.sqrt(0.2**2 + (3.62 * 0.05) ** 2) / math.sqrt(2.0), rel=2e-3
    )
    assert stats["centre"]["lateral_rms"] == 0.0
    assert stats["front"]["vertical_awk"] == pytest.approx(
        weighted_rms(a[:, 1] - 3.62 * a[:, 3], fs, "Wk"), rel=1e-12
    )


def test_ride_summary_keys_and_values() -> None:
    fs = 200.0
    rng = np.random.default_rng(9)
    av = _sine(0.3, 1.5, fs, 30.0) + 0.02 * rng.standard_normal(6000)
    al = _sine(0.1, 2.5, fs, 30.0)
    summary = ride_summary(fs, av, al)
    for key in (
        "cabin_vertical_awk",
        "cabin_lateral_awd",
        "sperling_vertical",
        "sperling_lateral",
        "comfort_label",
        "cabin_vertical_vdv",
        "cabin_lateral_vdv",
        "cabin_vertical_rms",
        "cabin_lateral_rms",
        "cabin_vertical_peak",
        "cabin_lateral_peak",
    ):
        assert key in summary
    assert summary["cabin_vertical_awk"] == pytest.approx(weighted_rms(av, fs, "Wk"), rel=1e-12)
    assert summary["cabin_lateral_vdv"] == pytest.approx(vdv(al, fs, "Wd"), rel=1e-12)
    assert summary["sperling_vertical"] == pytest.approx(sperling(av, fs), rel=1e-12)
    a_v = math.hypot(summary["cabin_vertical_awk"], summary["cabin_lateral_awd"])
    assert summary["cabin_combined_av"] == pytest.approx(a_v, rel=1e-12)
    assert summary["comfort_label"] == comfort_label(a_v)
    t = np.arange(6000) / fs
    assert ride_summary(t, av, al) == pytest.approx(summary)


# ---------------------------------------------------------------------------------------------
# Input validation


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda: weighting_sos("Wk", 40.0), r"fs must be in \[50"),
        (lambda: weighting_sos("Wk", float("nan")), "fs"),
        (lambda: weighting_sos("Wb", 100.0), "kind"),
        (lambda: weighting_magnitude("Wk", -1.0), "f_hz"),
        (lambda: weighted_rms([0.0, np.nan], 100.0, "Wk"), "acc"),
        (lambda: weighted_rms(np.zeros(5), 100.0, "Wk", axis=2), "axis"),
        (lambda: combined_vibration_total(-0.1, 0.0, 0.0), "a_wx"),
        (lambda: combined_vibration_total(0.1, 0.0, 0.0, kz=-1.0), "kz"),
        (lambda: comfort_label(-0.1), "a_w"),
        (lambda: comfort_label(float("inf")), "a_w"),
        (lambda: sperling_label(float("nan")), "wz"),
        (lambda: one_sided_psd(np.zeros(4), 100.0), "x"),
        (lambda: one_sided_psd(np.zeros(100), 0.0), "fs"),
        (lambda: one_sided_psd(np.zeros(100), 100.0, nperseg=200), "nperseg"),
        (lambda: one_sided_psd(np.zeros(100), 100.0, nperseg=64, noverlap=64), "noverlap"),
        (lambda: sperling(np.zeros(1000), 50.0), "band_hz"),
        (lambda: sperling(np.zeros(1000), 100.0, direction="up"), "direction"),
        (lambda: sperling_from_psd([0.0, 50.0], [1.0, 1.0], band_hz=(5.0, 1.0)), "band_hz"),
        (lambda: sperling_from_psd([0.0, 50.0], [1.0, -1.0]), "psd"),
        (lambda: psd_limit_check([1.0, 2.0], [1.0, 1.0], [2.0, 1.0], [1.0, 1.0]), "limit_f"),
        (lambda: psd_limit_check([1.0, 2.0], [1.0, 1.0], [0.0, 1.0], [1.0, 1.0]), "limit_f"),
        (lambda: psd_limit_check([1.0, 2.0], [1.0, 1.0], [1.0, 2.0], [1.0, 0.0]), "limit_psd"),
        (lambda: psd_limit_check([1.0, 2.0], [1.0], [1.0, 2.0], [1.0, 1.0]), "psd"),
        (lambda: psd_limit_check([1.0, 2.0], [1.0, 1.0], [5.0, 6.0], [1.0, 1.0]), "f must overlap"),
        (lambda: floor_accelerations(np.zeros((10, 5))), "a_vehicle"),
        (lambda: floor_accelerations(np.zeros((10, 11)), floor_below_cg_m=np.inf), "floor_below"),
        (lambda: acceleration_stats(np.zeros((10, 11)), 10.0), "fs"),
        (lambda: ride_summary(100.0, np.zeros(100), np.zeros(99)), "acc_lateral"),
        (lambda: ride_summary(30.0, np.zeros(100), np.zeros(100)), "t_or_fs"),
        (lambda: ride_summary(np.r_[0.0, np.ones(99)], np.zeros(100), np.zeros(100)), "t_or_fs"),
    ],
)
def test_bad_inputs_raise_value_error_naming_the_parameter(call, match) -> None:
    with pytest.raises(ValueError, match=match):
        call()
