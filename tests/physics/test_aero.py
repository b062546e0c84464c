"""The Theodorsen function, the flat-plate flutter derivatives and the aerodynamic damping of
the bridge modes (maglev_env.physics.aero; Theodorsen 1935, Scanlan convention)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.special import j0, j1, y0, y1

from maglev_env.physics.aero import aerodynamic_damping_ratios, flat_plate_derivatives, theodorsen
from maglev_env.physics.bridge import paper_bridge
from maglev_env.physics.params import DeckParams, PaperBridgeParams

FloatArray = np.ndarray


def theodorsen_bessel(k: FloatArray) -> tuple[FloatArray, FloatArray]:
    """C(k) = F + i G written with real Bessel functions (Theodorsen 1935)."""
    a, b = j1(k) + y0(k), y1(k) - j0(k)
    den = a**2 + b**2
    return (j1(k) * a + y1(k) * b) / den, -(y1(k) * y0(k) + j1(k) * j0(k)) / den


def test_theodorsen_matches_bessel_form() -> None:
    k = np.logspace(-4, 2, 25)
    f, g = theodorsen(k)
    f_ref, g_ref = theodorsen_bessel(k)
    # Same function, two algebraic routes: round-off only.
    np.testing.assert_allclose(f, f_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(g, g_ref, rtol=0, atol=1e-12)


@pytest.mark.parametrize(
    ("reduced_velocity", "expected"),
    [
        (4.0, {"F": 0.5555, "G": -0.1179, "H1": -2.222, "A2": -0.186}),
        (8.0, {"H1": -5.019, "A2": -0.609}),
    ],
)
def test_flat_plate_check_values(reduced_velocity: float, expected: dict[str, float]) -> None:
    big_k = np.array(2.0 * np.pi / reduced_velocity)  # U_r = U / (n B) = 2 pi / K
    f, g = theodorsen(big_k / 2.0)
    h1, a2, p1 = flat_plate_derivatives(big_k, drag_coefficient=0.15)
    got = {"F": float(f), "G": float(g), "H1": float(h1), "A2": float(a2)}
    for name, value in expected.items():
        # The check values have 3-4 significant digits: half a unit of the last one.
        digits = len(str(value).split(".")[1])
        assert got[name] == pytest.approx(value, abs=0.5 * 10.0**-digits), name
    assert float(p1) == pytest.approx(-2.0 * 0.15 / big_k, rel=1e-15)


def test_theodorsen_quasi_steady_limit() -> None:
    k = np.array([1e-4, 1e-5, 1e-6])
    f, g = theodorsen(k)
    # Small-k expansion: F = 1 - pi k / 2 + O(k^2 ln^2 k), G = k (ln(k / 2) + gamma) + O(k^2 ...).
    # Relative to the leading terms the rest is of order k ln^2 k, below 1e-2 for k <= 1e-4.
    np.testing.assert_allclose(1.0 - f, np.pi * k / 2.0, rtol=1e-2)
    np.testing.assert_allclose(g, k * (np.log(k / 2.0) + np.euler_gamma), rtol=1e-2)
    assert np.all(np.diff(1.0 - f) < 0) and np.all(np.diff(np.abs(g)) < 0)
    assert abs(f[-1] - 1.0) < 2e-6 and abs(g[-1]) < 2e-5
    with pytest.raises(ValueError, match="reduced frequency"):
        theodorsen(np.array([0.0]))


def test_aerodynamic_damping_by_hand() -> None:
    p = PaperBridgeParams()
    bridge = paper_bridge(p)
    deck = DeckParams()
    rho, speed, b = 1.225, 20.0, deck.width_m
    omega = bridge.omega
    zeta = aerodynamic_damping_ratios(bridge, deck, speed, rho)
    f, g = theodorsen_bessel(b * omega / (2.0 * speed))
    big_k = b * omega / speed
    m, i_m = p.mass_per_length_kg_m, p.torsional_inertia_kg_m2_per_m
    # Heave: L_se = 1/2 rho U^2 B K H1* h'/U with H1* = -2 pi F / K is the lift -pi rho U B F h';
    # on a mass-normalised vertical mode (int phi_z^2 = 1/m) it is a dashpot pi rho U B F / m,
    # so zeta = pi rho U B F / (2 w m).
    heave = np.pi * rho * speed * b * f / (2.0 * omega * m)
    # Sway: quasi-steady drag 1/2 rho (U - p')^2 B C_D linearises to -rho U B C_D p'.
    sway = rho * speed * b * deck.drag_coefficient / (2.0 * omega * m)
    # Torsion: M_se = 1/2 rho U^2 B^2 K A2* a'/U, zeta = -rho B^4 A2* / (4 I_m).
    a2 = -(np.pi / (8.0 * big_k)) * (1.0 - f - 4.0 * g / big_k)
    torsion = -rho * b**4 * a2 / (4.0 * i_m)
    expected = np.concatenate([heave[:2], sway[2:4], torsion[4:]])
    np.testing.assert_allclose(zeta, expected, rtol=1e-9)  # identical algebra up to round-off
    assert np.all(zeta > 0)  # a flat plate damps heave and sway; torsion at these K as well
    assert zeta[0] == pytest.approx(0.037, abs=1e-3)  # V1, K = 1.04: F = 0.594

    np.testing.assert_array_equal(aerodynamic_damping_ratios(bridge, deck, 0.0, rho), 0.0)
    off = DeckParams(aerodynamic_damping=False)
    np.testing.assert_array_equal(aerodynamic_damping_ratios(bridge, off, speed, rho), 0.0)
