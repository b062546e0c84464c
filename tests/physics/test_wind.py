"""Tests of the gusty-wind model: target spectra, coherence, simulated statistics, interpolation."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import integrate, signal
from scipy.fft import next_fast_len

from maglev_env.physics.wind import (
    WindField,
    WindParams,
    davenport_cholesky,
    davenport_coherence,
    friction_velocity,
    kaimal_u_psd,
    lumley_panofsky_w_psd,
    node_positions,
    simulate_wind_field,
)

Z, Z0, U = 40.0, 0.05, 20.0
U_STAR = 0.4 * U / math.log(Z / Z0)  # log law, kappa = 0.4


# --- target spectra and coherence --------------------------------------------------------------


def test_friction_velocity_log_law() -> None:
    assert friction_velocity(U, Z, Z0) == pytest.approx(U_STAR, rel=1e-14)
    assert WindParams().friction_velocity(U) == pytest.approx(U_STAR, rel=1e-14)


def test_kaimal_closed_form_values() -> None:
    n = np.array([0.01, 0.1, 1.0, 4.0])
    f = n * Z / U
    expected = U_STAR**2 * 200.0 * f / (1.0 + 50.0 * f) ** (5.0 / 3.0) / n
    np.testing.assert_allclose(kaimal_u_psd(n, U, Z, Z0), expected, rtol=1e-12)
    # n -> 0 limit: 200 u*^2 z / U.
    assert kaimal_u_psd(0.0, U, Z, Z0) == pytest.approx(200.0 * U_STAR**2 * Z / U, rel=1e-12)


def test_kaimal_peak_and_variance() -> None:
    # d/df [f (1 + 50 f)^(-5/3)] = 0  <=>  1 + 50 f = (250 / 3) f  <=>  f = 0.03.
    f = np.linspace(0.001, 0.2, 199_001)
    n = f * U / Z
    peak = f[np.argmax(n * kaimal_u_psd(n, U, Z, Z0))]
    assert peak == pytest.approx(0.03, abs=2e-6)  # grid step 1e-6
    # int_0^inf 200 / (1 + 50 f)^(5/3) df = 200 * (3 / 2) / 50 = 6, so sigma_u^2 = 6 u*^2.
    var, _ = integrate.quad(lambda nn: float(kaimal_u_psd(nn, U, Z, Z0)), 0.0, np.inf, limit=500)
    assert var == pytest.approx(6.0 * U_STAR**2, rel=1e-5)


def test_lumley_panofsky_closed_form_values() -> None:
    n = np.array([0.01, 0.1, 1.0, 4.0])
    f = n * Z / U
    expected = U_STAR**2 * 3.36 * f / (1.0 + 10.0 * f ** (5.0 / 3.0)) / n
    np.testing.assert_allclose(lumley_panofsky_w_psd(n, U, Z, Z0), expected, rtol=1e-12)
    assert lumley_panofsky_w_psd(0.0, U, Z, Z0) == pytest.approx(3.36 * U_STAR**2 * Z / U)


def test_lumley_panofsky_peak_and_variance() -> None:
    # d/df [f / (1 + 10 f^(5/3))] = 0  <=>  1 = (20 / 3) f^(5/3)  <=>  f = 0.15^(3/5).
    f = np.linspace(0.01, 1.0, 99_001)
    n = f * U / Z
    peak = f[np.argmax(n * lumley_panofsky_w_psd(n, U, Z, Z0))]
    assert peak == pytest.approx(0.15**0.6, abs=2e-5)  # grid step 1e-5
    # With g = 10^(3/5) f and int_0^inf dg / (1 + g^a) = (pi / a) / sin(pi / a), a = 5/3.
    a = 5.0 / 3.0
    expected = 3.36 * 10.0 ** (-0.6) * (math.pi / a) / math.sin(math.pi / a) * U_STAR**2
    var, _ = integrate.quad(
        lambda nn: float(lumley_panofsky_w_psd(nn, U, Z, Z0)), 0.0, np.inf, limit=500
    )
    assert var == pytest.approx(expected, rel=1e-5)


def test_spectra_vanish_without_wind() -> None:
    n = np.linspace(0.0, 5.0, 11)
    assert np.all(kaimal_u_psd(n, 0.0, Z, Z0) == 0.0)
    assert np.all(lumley_panofsky_w_psd(n, 0.0, Z, Z0) == 0.0)


def test_davenport_coherence_form() -> None:
    n = np.array([0.0, 0.05, 0.5, 2.0])
    assert np.all(davenport_coherence(n, 0.0, U, 10.0) == 1.0)
    dx = np.array([[25.0], [-50.0]])
    np.testing.assert_allclose(
        davenport_coherence(n, dx, U, 10.0), np.exp(-10.0 * n * np.abs(dx) / U), rtol=1e-14
    )


def test_davenport_cholesky_matches_numpy() -> None:
    x = np.array([0.0, 7.0, 25.0, 26.5, 60.0, 100.0])  # deliberately uneven
    n = np.array([0.0, 0.01, 0.2, 1.5])
    coh = davenport_coherence(n[:, None, None], x[:, None] - x[None, :], U, 10.0)
    lower = davenport_cholesky(n, x, U, 10.0)
    # n = 0 is fully coherent (rank 1), which np.linalg.cholesky cannot factor.
    np.testing.assert_allclose(lower @ np.swapaxes(lower, -1, -2), coh, atol=1e-14)
    np.testing.assert_allclose(lower[1:], np.linalg.cholesky(coh[1:]), atol=1e-12)


def test_davenport_cholesky_nearly_coincident_nodes() -> None:
    x = np.array([0.0, 1e-9, 25.0])
    n = np.array([0.01, 1.0])
    lower = davenport_cholesky(n, x, U, 10.0)
    coh = davenport_coherence(n[:, None, None], x[:, None] - x[None, :], U, 10.0)
    assert np.all(np.isfinite(lower))
    np.testing.assert_allclose(lower @ np.swapaxes(lower, -1, -2), coh, atol=1e-14)


# --- simulated statistics ----------------------------------------------------------------------

PARAMS = WindParams()
SPAN = node_positions(0.0, 250.0, PARAMS.node_spacing_m)  # 11 nodes, 25 m apart


@pytest.fixture(scope="module")
def long_fields() -> list[WindField]:
    return [
        simulate_wind_field(PARAMS, U, SPAN, 600.0, np.random.default_rng(seed))
        for seed in range(4)
    ]


@pytest.mark.parametrize(("component", "psd"), [("u", kaimal_u_psd), ("w", lumley_panofsky_w_psd)])
def test_simulated_psd_matches_target(long_fields: list[WindField], component: str, psd) -> None:
    fs = 1.0 / long_fields[0].dt
    est = np.mean(
        [signal.welch(getattr(f, component), fs=fs, nperseg=4096, axis=0)[1] for f in long_fields],
        axis=(0, 2),
    )
    freq = signal.welch(long_fields[0].u[:, 0], fs=fs, nperseg=4096)[0]
    target = psd(freq, U, Z, Z0)
    # Each band averages >= 5 Welch bins x ~10 segments x 4 seeds x 11 (partly coherent) nodes,
    # so the ratio scatters by a few percent; Hann-window leakage on the -5/3 slope adds < 2 %.
    # 8 % still fails a 10 % error in the spectral amplitudes.
    edges = [0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 3.0]
    for lo, hi in itertools.pairwise(edges):
        band = (freq >= lo) & (freq < hi)
        ratio = est[band].mean() / target[band].mean()
        assert ratio == pytest.approx(1.0, abs=0.08), f"{component} band {lo}-{hi} Hz"


@pytest.mark.parametrize(
    ("component", "psd", "tol"), [("u", kaimal_u_psd, 0.10), ("w", lumley_panofsky_w_psd, 0.05)]
)
def test_simulated_variance_matches_band_integral(
    long_fields: list[WindField], component: str, psd, tol: float
) -> None:
    target, _ = integrate.quad(lambda n: float(psd(n, U, Z, Z0)), 0.0, PARAMS.f_max_hz, limit=200)
    # The process has zero mean by construction, so the mean square is the variance estimate
    # (subtracting the record mean would remove about G(0) / (2 T) ~ 5 % of the u energy).
    mean_square = np.mean([np.mean(getattr(f, component) ** 2) for f in long_fields])
    # u carries its energy near 0.03 U / z ~ 0.015 Hz (integral time scale ~ 8 z / U ~ 17 s),
    # so one 600 s record scatters by ~10-15 %; four seeds bring that to ~6 %. w peaks ten times
    # higher in frequency and scatters far less.
    assert mean_square / target == pytest.approx(1.0, abs=tol)


@pytest.mark.parametrize(("component", "decay"), [("u", PARAMS.decay_u), ("w", PARAMS.decay_w)])
@pytest.mark.parametrize("lag", [1, 2])
def test_simulated_coherence_matches_davenport(component: str, decay: float, lag: int) -> None:
    # Coherence matters at low frequency only, so a coarse, long record is enough and cheap.
    params = WindParams(f_max_hz=1.0, time_oversampling=4)
    sxy = sxx = syy = 0.0
    for seed in range(4):
        field = simulate_wind_field(params, U, SPAN, 2400.0, np.random.default_rng(100 + seed))
        a = getattr(field, component)
        fs = 1.0 / field.dt
        freq, pxy = signal.csd(a[:, :-lag], a[:, lag:], fs=fs, nperseg=1024, axis=0)
        sxy = sxy + pxy.sum(axis=1)
        sxx = sxx + signal.welch(a[:, :-lag], fs=fs, nperseg=1024, axis=0)[1].sum(axis=1)
        syy = syy + signal.welch(a[:, lag:], fs=fs, nperseg=1024, axis=0)[1].sum(axis=1)
    norm = np.sqrt(sxx * syy)
    co, quad = np.real(sxy) / norm, np.imag(sxy) / norm
    target = davenport_coherence(freq, lag * params.node_spacing_m, U, decay)
    band = (freq > 0.0) & (target > 0.3)  # where the coherence is significant
    assert band.sum() >= 8
    # Per bin: ~17 segments x 4 seeds x (11 - lag) partly dependent pairs; the co-coherence
    # estimate scatters by ~(1 - coh^2) / sqrt(averages) <~ 0.05, so 0.12 per bin and 0.04 on
    # the band mean. The target is real (zero phase), so the quad-coherence must vanish too.
    np.testing.assert_allclose(co[band], target[band], atol=0.12)
    assert np.mean(co[band] - target[band]) == pytest.approx(0.0, abs=0.04)
    assert np.mean(np.abs(quad[band])) < 0.05


def test_field_is_the_cosine_sum_of_the_cholesky_factor() -> None:
    # The FFT and the recursion along the span against the simulation formula written out:
    # f_j(t) = sum_m sum_l sqrt(2 G(n_l) dn) L_jm(n_l) cos(2 pi n_l t + phi_ml), L from
    # davenport_cholesky, on uneven nodes, with the phases drawn as simulate_wind_field does.
    x = np.array([0.0, 10.0, 35.0, 37.0, 80.0])
    duration = 3.0
    field = simulate_wind_field(PARAMS, U, x, duration, np.random.default_rng(4))
    n_steps = field.t.size - 1
    oversampling = PARAMS.time_oversampling
    fft_len = next_fast_len(oversampling * (n_steps // oversampling + 1), real=True)
    n_freq = fft_len // oversampling
    dn = 1.0 / (fft_len * field.dt)
    phases = np.random.default_rng(4).uniform(0.0, 2.0 * np.pi, size=(2, n_freq, x.size))
    n = np.arange(1, n_freq + 1) * dn
    for k, (psd, decay) in enumerate(
        [(PARAMS.u_psd, PARAMS.decay_u), (PARAMS.w_psd, PARAMS.decay_w)]
    ):
        h = np.sqrt(2.0 * psd(n, U) * dn)[:, None, None] * davenport_cholesky(n, x, U, decay)
        angle = 2.0 * np.pi * n[None, :, None] * field.t[:, None, None] + phases[k][None, :, :]
        expected = np.einsum("ljm,tlm->tj", h, np.cos(angle))
        got = field.u if k == 0 else field.w
        # Single-precision synthesis: about 1e-7 of the amplitude, summed over N x N_nodes lines.
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-5 * np.abs(expected).max())


# --- reproducibility, zero wind, time grid -----------------------------------------------------


def test_same_seed_same_field_and_no_global_state() -> None:
    # The legacy global generator must be left alone: the rng argument is the only source.
    np.random.seed(1)  # noqa: NPY002
    state = np.random.get_state()[1].copy()  # noqa: NPY002
    a = simulate_wind_field(PARAMS, U, SPAN, 30.0, np.random.default_rng(7))
    b = simulate_wind_field(PARAMS, U, SPAN, 30.0, np.random.default_rng(7))
    c = simulate_wind_field(PARAMS, U, SPAN, 30.0, np.random.default_rng(8))
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.w, b.w)
    assert not np.allclose(a.u, c.u)
    assert not np.allclose(a.w, c.w)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # noqa: NPY002


def test_u_and_w_independent(long_fields: list[WindField]) -> None:
    # Independent phases: the normalised cross-covariance of u and w at a node is O(1/sqrt(n_eff))
    # with n_eff ~ 600 s / 17 s per record and 4 records, so |r| < 0.2 with a wide margin.
    r = [np.corrcoef(f.u[:, 3], f.w[:, 3])[0, 1] for f in long_fields]
    assert abs(np.mean(r)) < 0.2


def test_zero_mean_speed_gives_zero_field() -> None:
    field = simulate_wind_field(PARAMS, 0.0, SPAN, 12.3, np.random.default_rng(0))
    assert np.all(field.u == 0.0)
    assert np.all(field.w == 0.0)
    assert field.u.shape == (field.t.size, SPAN.size)
    assert field.t[-1] >= 12.3


def test_zero_wind_consumes_the_same_random_numbers() -> None:
    r0, r1 = np.random.default_rng(3), np.random.default_rng(3)
    simulate_wind_field(PARAMS, 0.0, SPAN, 20.0, r0)
    simulate_wind_field(PARAMS, 15.0, SPAN, 20.0, r1)
    assert r0.random() == r1.random()


def test_time_grid() -> None:
    field = simulate_wind_field(PARAMS, U, SPAN, 80.0, np.random.default_rng(0))
    dt = 1.0 / (PARAMS.f_max_hz * PARAMS.time_oversampling)
    assert field.dt == pytest.approx(dt, rel=1e-12)
    assert PARAMS.time_step_s == pytest.approx(dt, rel=1e-12)
    assert field.t[0] == 0.0
    assert field.t.size == 3201  # 80 s / 0.025 s steps, both ends included
    np.testing.assert_array_equal(field.x, SPAN)
    assert field.mean_speed == U


def test_field_does_not_repeat_within_duration() -> None:
    # A periodic sample would match a shifted copy of itself; compare the first and last thirds.
    field = simulate_wind_field(PARAMS, U, SPAN, 60.0, np.random.default_rng(5))
    third = field.t.size // 3
    assert not np.allclose(field.u[:third], field.u[-third:], atol=0.1)


# --- input validation --------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("height_m", 0.01),  # below the roughness length
        ("height_m", math.inf),
        ("roughness_length_m", 0.0),
        ("decay_u", -1.0),
        ("decay_w", 0.0),
        ("node_spacing_m", 0.0),
        ("f_max_hz", math.nan),
        ("time_oversampling", 2),
        ("time_oversampling", 8.0),
        ("air_density_kg_m3", -1.2),
        ("max_mean_speed_m_s", 0.0),
    ],
)
def test_wind_params_validation(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        WindParams(**{field: value})


@pytest.mark.parametrize("speed", [-0.1, 30.01, math.nan])
def test_mean_speed_range(speed: float) -> None:
    with pytest.raises(ValueError, match=r"mean_speed must be in \[0, 30.0\]"):
        simulate_wind_field(PARAMS, speed, SPAN, 10.0, np.random.default_rng(0))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"duration_s": 0.0}, "duration_s"),
        ({"x_nodes": np.array([0.0, 25.0, 25.0])}, "x_nodes"),
        ({"x_nodes": np.array([])}, "x_nodes"),
    ],
)
def test_simulation_input_validation(kwargs: dict, match: str) -> None:
    args = {"x_nodes": SPAN, "duration_s": 10.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate_wind_field(
            PARAMS, U, args["x_nodes"], args["duration_s"], np.random.default_rng(0)
        )


def test_spectrum_and_coherence_validation() -> None:
    with pytest.raises(ValueError, match="n_hz"):
        kaimal_u_psd(-0.1, U, Z, Z0)
    with pytest.raises(ValueError, match="mean_speed"):
        lumley_panofsky_w_psd(0.1, -1.0, Z, Z0)
    with pytest.raises(ValueError, match="height_m"):
        kaimal_u_psd(0.1, U, 0.01, Z0)
    with pytest.raises(ValueError, match="mean_speed"):
        davenport_coherence(0.1, 25.0, 0.0, 10.0)
    with pytest.raises(ValueError, match="decay"):
        davenport_coherence(0.1, 25.0, U, -1.0)


# --- interpolation -----------------------------------------------------------------------------


def _hand_field() -> WindField:
    x = np.array([0.0, 25.0, 50.0])
    t = np.arange(4) * 0.5
    rng = np.random.default_rng(0)
    return WindField(x=x, t=t, u=rng.normal(size=(4, 3)), w=rng.normal(size=(4, 3)), mean_speed=U)


def test_at_exact_at_nodes_and_samples() -> None:
    field = _hand_field()
    u, w = field.at(field.x[None, :], field.t[:, None])
    np.testing.assert_array_equal(u, field.u)
    np.testing.assert_array_equal(w, field.w)


def test_at_linear_between_nodes_and_samples() -> None:
    field = _hand_field()
    # x = 30 m is 1/5 of the way from node 1 to node 2; t = 1.2 s is 2/5 from sample 2 to 3.
    u, _ = field.at(30.0, 1.2)
    lo = 0.8 * field.u[2, 1] + 0.2 * field.u[2, 2]
    hi = 0.8 * field.u[3, 1] + 0.2 * field.u[3, 2]
    assert float(u) == pytest.approx(0.6 * lo + 0.4 * hi, rel=1e-13)
    # Linear along x at a sample time: equally spaced points give equal increments.
    u_line, _ = field.at(np.linspace(25.0, 50.0, 6), 0.5)
    np.testing.assert_allclose(np.diff(u_line), np.diff(u_line)[0], rtol=1e-10, atol=1e-14)
    # at_time gives the same node values as at.
    u_nodes, w_nodes = field.at_time(1.2)
    u_ref, w_ref = field.at(field.x, 1.2)
    np.testing.assert_allclose(u_nodes, u_ref, rtol=1e-14)
    np.testing.assert_allclose(w_nodes, w_ref, rtol=1e-14)


def test_at_holds_end_values_and_broadcasts() -> None:
    field = _hand_field()
    u, w = field.at(np.array([-100.0, 1e4]), 0.5)
    np.testing.assert_array_equal(u, field.u[1, [0, 2]])
    np.testing.assert_array_equal(w, field.w[1, [0, 2]])
    u, w = field.at(np.zeros((3, 1)), np.array([0.0, 0.5, 1.0, 1.5]))
    assert u.shape == w.shape == (3, 4)


def test_at_rejects_times_outside_record() -> None:
    field = _hand_field()
    with pytest.raises(ValueError, match=r"\[0, 1.5\]"):
        field.at(0.0, 1.6)
    with pytest.raises(ValueError, match=r"\[0, 1.5\]"):
        field.at(0.0, -0.1)
    with pytest.raises(ValueError, match=r"\[0, 1.5\]"):
        field.at_time(2.0)


def test_time_index_weights() -> None:
    field = _hand_field()
    i, frac = field.time_index_weights(np.array([0.0, 0.75, 1.5]))
    np.testing.assert_array_equal(i, [0, 1, 2])
    np.testing.assert_allclose(frac, [0.0, 0.5, 1.0])


# --- nodes -------------------------------------------------------------------------------------


def test_node_positions_cover_and_align() -> None:
    np.testing.assert_array_equal(node_positions(10.0, 90.0, 25.0), [0.0, 25.0, 50.0, 75.0, 100.0])
    np.testing.assert_array_equal(node_positions(-30.0, -25.0, 25.0), [-50.0, -25.0])
    np.testing.assert_array_equal(node_positions(50.0, 50.0, 25.0), [50.0])
    x = node_positions(0.0, 850.0, 25.0)
    assert x.size == 35
    np.testing.assert_allclose(np.diff(x), 25.0)
    x = node_positions(0.3, 0.7, 0.1)  # quotients that do not round exactly
    assert x[0] <= 0.3 and x[-1] >= 0.7
    with pytest.raises(ValueError, match="spacing"):
        node_positions(0.0, 1.0, 0.0)
    with pytest.raises(ValueError, match="x_start"):
        node_positions(2.0, 1.0, 1.0)
