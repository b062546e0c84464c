"""Tests of the guideway irregularity model (Kwon et al. 2008, Eq. 11)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy import signal

from maglev_env.physics.roughness import (
    FRAGuidewayPSD,
    PowerLawPSD,
    RoughnessParams,
    RoughnessProfile,
    generate_profile,
    psd_band_variance,
)

# Routes of (2^15 - 1) grid steps at the default dx: the FFT length is then exactly 2^15 and the
# profile covers one full period, on which Parseval's identity holds without sampling error.
DX = RoughnessParams().dx_m
FULL_PERIOD_ROUTE_M = (2**15 - 1) * DX


def _fra_band_integral(psd: FRAGuidewayPSD, w_lo: float, w_hi: float) -> float:
    # W_c^2 / (W^2 (W^2 + W_c^2)) = 1/W^2 - 1/(W^2 + W_c^2), integrated in closed form.
    wc = psd.cutoff_rad_m

    def antiderivative(w: float) -> float:
        return -1.0 / w - np.arctan(w / wc) / wc

    return psd.k * psd.amplitude_m2_rad_m * (antiderivative(w_hi) - antiderivative(w_lo))


def test_band_variance_matches_closed_form() -> None:
    params = RoughnessParams()
    expected = _fra_band_integral(params.psd, params.omega_min, params.omega_max)
    # Adaptive quadrature at epsrel 1e-10 on a smooth integrand.
    assert psd_band_variance(params) == pytest.approx(expected, rel=1e-8)
    scaled = RoughnessParams(amplitude_scale=2.0)
    assert psd_band_variance(scaled) == pytest.approx(4.0 * expected, rel=1e-8)


@pytest.mark.parametrize(
    "psd",
    [
        FRAGuidewayPSD(),
        PowerLawPSD(coefficient=1e-7, exponent=2.0),
        lambda w: np.full_like(w, 1e-8),  # any callable works: white spectrum
    ],
    ids=["fra", "power_law", "white_callable"],
)
def test_variance_equals_band_integral(psd) -> None:
    params = RoughnessParams(psd=psd)
    profile = generate_profile(params, 0.0, FULL_PERIOD_ROUTE_M, np.random.default_rng(11))
    assert profile.nx == 2**15
    r = profile.values[0]
    # Over one full period the cross terms of the wave sum vanish exactly, so the mean square is
    # sum a_k^2 / 2 = the bin integrals of S. The remaining error is Simpson's rule per bin
    # (measured 2e-6 for the FRA PSD); 1e-4 leaves margin for the steeper power law.
    assert np.mean(r**2) == pytest.approx(psd_band_variance(params), rel=1e-4)
    # No W = 0 component: the mean vanishes up to rounding.
    assert abs(np.mean(r)) < 1e-12 * np.sqrt(np.mean(r**2))


def test_welch_psd_recovers_target() -> None:
    params = RoughnessParams()
    n_seeds, route = 4, 4000.0
    fs = 1.0 / params.dx_m  # samples per metre, so welch's f is in cycles/m
    nperseg = 2**15  # 819 m segments: 0.0077 rad/m resolution, 8 bins below the band edge
    s_f = np.zeros(nperseg // 2 + 1)
    for seed in range(n_seeds):
        r = generate_profile(params, 0.0, route, np.random.default_rng(100 + seed)).values[0]
        f, p = signal.welch(r, fs=fs, nperseg=nperseg)
        s_f += p / n_seeds
    omega = 2.0 * np.pi * f
    s_omega = s_f / (2.0 * np.pi)  # S_W dW = S_f df with dW = 2 pi df
    # The Hann window smears the sharp band edges over a few bins; stay 20 % inside them.
    lo, hi = 1.2 * params.omega_min, params.omega_max / 1.2
    inside = (omega > lo) & (omega < hi)
    ratio = s_omega[inside] / params.psd(omega[inside])
    # Eq. 11 fixes each wave's amplitude and randomises only its phase, so the averaged
    # periodogram scatters less than for a Gaussian process: over six seed sets the band mean was
    # within 0.3 % and the four sub-band means (factor 3.4 wide, >= 24 bins) within 3.5 % of 1.
    # 5 % and 10 % leave margin for that scatter yet catch a wrong shape, scale or 2 pi slip.
    assert ratio.mean() == pytest.approx(1.0, abs=0.05)
    edges = np.geomspace(lo, hi, 5)
    omega_in = omega[inside]
    for a, b in itertools.pairwise(edges):
        band = (omega_in >= a) & (omega_in < b)
        assert band.sum() >= 20
        assert ratio[band].mean() == pytest.approx(1.0, abs=0.10), (a, b)


def test_slope_is_derivative_of_elevation() -> None:
    params = RoughnessParams(dx_m=0.002, rails_share_profile=False)
    profile = generate_profile(params, 10.0, 60.0, np.random.default_rng(5))
    h = profile.dx
    central = (profile.values[:, 2:] - profile.values[:, :-2]) / (2.0 * h)
    slope = profile.slopes[:, 1:-1]
    # Central differences err by (W h)^2 / 6 of each wave's slope, 4e-5 at W_max = 4 pi rad/m;
    # 1e-3 of the peak slope is loose for that yet far below any wrong factor or sign.
    assert np.max(np.abs(central - slope)) < 1e-3 * np.max(np.abs(slope))


@pytest.mark.parametrize("shared", [True, False])
def test_profile_and_slope_are_eq_11_wave_sum(shared: bool) -> None:
    # Eq. 11 summed term by term at a few grid points, against the FFT synthesis: phases drawn
    # as documented (one row of uniform draws per stored rail), the frequency grid W_k = k dW of
    # the synthesis period. With the synthesis's own bin variances the sums agree to rounding;
    # with the closed-form bin integrals of the FRA PSD to the error of Simpson's rule on the
    # steep low-frequency bins (1e-5 of the peak).
    from scipy import fft

    from maglev_env.physics.roughness import _bin_variances, _grid_sizes

    params = RoughnessParams(rails_share_profile=shared)
    x_start, x_end = 5.0, 305.0
    profile = generate_profile(params, x_start, x_end, np.random.default_rng(11))
    _, n_points = _grid_sizes(params, x_start, x_end)
    d_omega = 2.0 * np.pi / (fft.next_fast_len(n_points, real=True) * params.dx_m)
    k, variances = _bin_variances(params.psd, params.omega_min, params.omega_max, d_omega)
    lo = np.clip((k - 0.5) * d_omega, params.omega_min, params.omega_max)
    hi = np.clip((k + 0.5) * d_omega, params.omega_min, params.omega_max)
    assert isinstance(params.psd, FRAGuidewayPSD)
    exact = [_fra_band_integral(params.psd, *b) for b in zip(lo, hi, strict=True)]
    phases = np.random.default_rng(11).uniform(0.0, 2.0 * np.pi, (profile.values.shape[0], k.size))
    j = np.array([0, 1, 777, 4321, profile.nx - 1])
    arg = (k * d_omega)[None, None, :] * (j * params.dx_m)[None, :, None] - phases[:, None, :]
    scale_r, scale_s = np.abs(profile.values).max(), np.abs(profile.slopes).max()
    for bin_variance, tol in ((variances, 1e-12), (np.array(exact), 1e-4)):
        a = np.sqrt(2.0 * bin_variance)
        r = np.sum(a * np.cos(arg), axis=-1)
        slope = -np.sum(a * k * d_omega * np.sin(arg), axis=-1)
        np.testing.assert_allclose(profile.values[:, j], r, rtol=0, atol=tol * scale_r)
        np.testing.assert_allclose(profile.slopes[:, j], slope, rtol=0, atol=tol * scale_s)


def test_finer_grid_samples_the_same_wave_sum() -> None:
    coarse_params = RoughnessParams()
    fine_params = RoughnessParams(dx_m=coarse_params.dx_m / 2.0)
    # Both grids have the FFT period 2^15 dx, so the same phases draw the same waves.
    coarse = generate_profile(coarse_params, 0.0, FULL_PERIOD_ROUTE_M, np.random.default_rng(3))
    fine = generate_profile(fine_params, 0.0, FULL_PERIOD_ROUTE_M, np.random.default_rng(3))
    scale = np.max(np.abs(coarse.values))
    np.testing.assert_allclose(fine.values[0, ::2], coarse.values[0], rtol=0, atol=1e-12 * scale)
    # The odd fine points are exact midpoints: the linear-interpolation error there is
    # dx^2 r'' / 8 to leading order; r'' from the fine slopes, 5 % margin for higher orders.
    x_mid = fine.x[1::2]
    err = coarse.elevation(x_mid) - fine.values[0, 1::2]
    curvature = np.gradient(fine.slopes[0], fine.dx)
    assert np.max(np.abs(err)) <= 1.05 * coarse.dx**2 / 8.0 * np.max(np.abs(curvature))
    # Documented scale: below 1e-3 of the profile's r.m.s. (measured 6e-5).
    assert np.sqrt(np.mean(err**2)) < 1e-3 * np.std(coarse.values)


def test_peak_over_860_m_is_about_10_mm() -> None:
    params = RoughnessParams()
    peaks = [
        np.max(np.abs(generate_profile(params, 0.0, 860.0, np.random.default_rng(s)).values))
        for s in range(20)
    ]
    # Kwon et al. (2008) report about 10 mm; measured median 10.4 mm (200 seeds: 10.6 mm).
    assert 6e-3 < np.median(peaks) < 15e-3


def test_reproducible_and_seed_dependent() -> None:
    params = RoughnessParams()
    a = generate_profile(params, 0.0, 200.0, np.random.default_rng(42))
    b = generate_profile(params, 0.0, 200.0, np.random.default_rng(42))
    c = generate_profile(params, 0.0, 200.0, np.random.default_rng(43))
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.slopes, b.slopes)
    assert np.max(np.abs(a.values - c.values)) > 0.1 * np.std(a.values)


def test_shared_and_independent_rails() -> None:
    x = np.linspace(0.0, 300.0, 1001)
    shared = generate_profile(RoughnessParams(), 0.0, 300.0, np.random.default_rng(7))
    assert shared.n_rails == 1
    assert shared.shared
    np.testing.assert_array_equal(shared.elevation(x, 0), shared.elevation(x, 1))
    np.testing.assert_array_equal(shared.slope(x, 0), shared.slope(x, 1))

    params = RoughnessParams(rails_share_profile=False)
    indep = generate_profile(params, 0.0, 300.0, np.random.default_rng(7))
    assert indep.values.shape == (2, shared.nx)
    left, right = indep.elevation(x, 0), indep.elevation(x, 1)
    assert np.max(np.abs(left - right)) > 0.1 * np.std(left)
    # The left rail draws the first row of phases, which is the shared profile of that seed.
    np.testing.assert_array_equal(indep.values[0], shared.values[0])


def test_amplitude_scale() -> None:
    base = generate_profile(RoughnessParams(), 0.0, 100.0, np.random.default_rng(1))
    doubled = generate_profile(
        RoughnessParams(amplitude_scale=2.0), 0.0, 100.0, np.random.default_rng(1)
    )
    off = generate_profile(
        RoughnessParams(amplitude_scale=0.0), 0.0, 100.0, np.random.default_rng(1)
    )
    np.testing.assert_allclose(doubled.values, 2.0 * base.values, rtol=1e-12, atol=0)
    assert not np.any(off.values)
    assert not np.any(off.slopes)


def test_interpolation_exact_on_grid_points() -> None:
    profile = generate_profile(
        RoughnessParams(rails_share_profile=False), 2.0, 50.0, np.random.default_rng(9)
    )
    x = profile.x
    assert x[0] == 2.0
    assert x[-1] >= 50.0 - 1e-9
    scale_v = np.max(np.abs(profile.values))
    scale_s = np.max(np.abs(profile.slopes))
    # Grid coordinates carry rounding of a few ulp, so "exact" means to ~1e-12 of the scale.
    for rail in (0, 1):
        np.testing.assert_allclose(
            profile.elevation(x, rail), profile.values[rail], rtol=0, atol=1e-12 * scale_v
        )
        np.testing.assert_allclose(
            profile.slope(x, rail), profile.slopes[rail], rtol=0, atol=1e-12 * scale_s
        )
    # End points exactly.
    assert profile.elevation(profile.x0, 1) == profile.values[1, 0]
    assert profile.elevation(profile.x_end, 1) == pytest.approx(profile.values[1, -1], abs=1e-15)


def test_interpolation_is_linear_between_points() -> None:
    profile = generate_profile(RoughnessParams(), 0.0, 10.0, np.random.default_rng(2))
    j = 17
    x = profile.x0 + (j + 0.25) * profile.dx
    expected = 0.75 * profile.values[0, j] + 0.25 * profile.values[0, j + 1]
    assert profile.elevation(x) == pytest.approx(expected, rel=1e-12)


def test_broadcasting_and_fast_path_agree() -> None:
    profile = generate_profile(
        RoughnessParams(rails_share_profile=False), 0.0, 100.0, np.random.default_rng(4)
    )
    x = np.linspace(1.0, 99.0, 12).reshape(3, 4)
    rails = np.array([0, 1, 1, 0])
    out = profile.elevation(x, rails)
    assert out.shape == (3, 4)
    assert profile.elevation(5.0, 1).shape == ()

    x6 = np.array([3.1, 3.1, 40.7, 40.7, 99.99, 0.0])
    r6 = np.array([0, 1, 0, 1, 0, 1])
    elev, slope = profile.elevation_slope_many(x6, r6)
    np.testing.assert_array_equal(elev, profile.elevation(x6, r6))
    np.testing.assert_array_equal(slope, profile.slope(x6, r6))
    np.testing.assert_array_equal(profile.elevation_many(x6, r6), elev)
    np.testing.assert_array_equal(profile.slope_many(x6, r6), slope)

    shared = generate_profile(RoughnessParams(), 0.0, 100.0, np.random.default_rng(4))
    np.testing.assert_array_equal(
        shared.elevation_many(x6, r6), shared.elevation(x6, np.zeros(6, dtype=int))
    )


def test_out_of_range_queries_raise() -> None:
    profile = generate_profile(RoughnessParams(), 0.0, 10.0, np.random.default_rng(0))
    for bad in (-0.01, profile.x_end + 0.01):
        with pytest.raises(ValueError, match="x must lie"):
            profile.elevation(bad)
        with pytest.raises(ValueError, match="x must lie"):
            profile.elevation_many(np.array([1.0, bad]), np.array([0, 1]))
    with pytest.raises(ValueError, match="rail"):
        profile.elevation(1.0, 2)
    with pytest.raises(ValueError, match="rail"):
        profile.slope(1.0, 0.5)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"wavelength_min_m": 0.0}, "wavelength_min_m"),
        ({"wavelength_max_m": 0.4}, "wavelength_max_m"),
        ({"wavelength_max_m": np.inf}, "wavelength_max_m"),
        ({"dx_m": 0.2}, "dx_m"),
        ({"dx_m": -0.01}, "dx_m"),
        ({"amplitude_scale": -1.0}, "amplitude_scale"),
        ({"amplitude_scale": np.nan}, "amplitude_scale"),
        ({"rails_share_profile": 1}, "rails_share_profile"),
        ({"psd": 3.0}, "psd"),
        ({"psd": lambda w: -np.ones_like(w)}, "psd"),
        ({"psd": lambda w: np.ones(3)}, "psd"),
    ],
)
def test_bad_params_raise(kwargs: dict, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        RoughnessParams(**kwargs)


@pytest.mark.parametrize(
    ("factory", "name"),
    [
        (lambda: FRAGuidewayPSD(amplitude_m2_rad_m=0.0), "amplitude_m2_rad_m"),
        (lambda: FRAGuidewayPSD(cutoff_rad_m=-1.0), "cutoff_rad_m"),
        (lambda: FRAGuidewayPSD(k=np.inf), "k"),
        (lambda: PowerLawPSD(coefficient=0.0), "coefficient"),
        (lambda: PowerLawPSD(coefficient=1e-7, exponent=7.0), "exponent"),
    ],
)
def test_bad_psd_raise(factory, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        factory()


def test_psd_rejects_non_positive_frequency() -> None:
    with pytest.raises(ValueError, match="omega"):
        FRAGuidewayPSD()(np.array([0.0, 1.0]))
    with pytest.raises(ValueError, match="omega"):
        PowerLawPSD(coefficient=1e-7)(np.array([-1.0]))


def test_bad_generate_arguments_raise() -> None:
    params = RoughnessParams()
    with pytest.raises(ValueError, match="x_end"):
        generate_profile(params, 10.0, 10.0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        generate_profile(params, 0.0, 10.0, np.random.RandomState(0))  # type: ignore[arg-type]


def test_profile_validates_arrays() -> None:
    with pytest.raises(ValueError, match="dx"):
        RoughnessProfile(x0=0.0, dx=0.0, values=np.zeros((1, 4)), slopes=np.zeros((1, 4)))
    with pytest.raises(ValueError, match="values"):
        RoughnessProfile(x0=0.0, dx=0.1, values=np.zeros((3, 4)), slopes=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="slopes"):
        RoughnessProfile(x0=0.0, dx=0.1, values=np.zeros((1, 4)), slopes=np.zeros((1, 5)))
    profile = RoughnessProfile(x0=0.0, dx=0.1, values=np.zeros((1, 4)), slopes=np.zeros((1, 4)))
    with pytest.raises(ValueError, match="read-only"):
        profile.values[0, 0] = 1.0
