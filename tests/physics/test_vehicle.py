"""The 11-DOF UTM-01 model against the paper's stated frequencies and hand-derived matrices."""

from __future__ import annotations

import math

import numpy as np
import pytest

from maglev_env.physics.params import LOADED_PAYLOAD_KG, UTM01, VehicleParams
from maglev_env.physics.vehicle import (
    BOGIE0,
    HEAVE,
    PITCH,
    ROLL,
    SWAY,
    YAW,
    utm01_model,
    utm01_modes,
)


def _frequency(name: str, params: VehicleParams = UTM01) -> float:
    matches = [m.frequency_hz for m in utm01_modes(params) if m.name == name]
    assert len(matches) == 1, f"expected one mode named {name!r}"
    return matches[0]


def test_vertical_fundamental_matches_paper() -> None:
    # Paper section 4.1: 0.97 Hz vertical, within 3 %. Bogies on the flexible primary bring it
    # to about 0.95 Hz (the cabin on the secondary alone: 0.972 Hz, the test below).
    assert _frequency("cabin heave") == pytest.approx(0.97, rel=0.03)


def test_transverse_fundamental_matches_paper() -> None:
    # 2.30 Hz: k_h is calibrated on it with the Box V sway mass, so this checks the calibration
    # and that sway is a clean mode of the assembled matrices (within 3 %).
    assert _frequency("cabin sway") == pytest.approx(2.30, rel=0.03)
    assert UTM01.k_h == pytest.approx(7.456e5, rel=1e-3)


def test_heave_with_rigid_primary_is_the_secondary_closed_form() -> None:
    # With the EMS infinitely stiff the cabin rides on 6 k_s alone: sqrt(6 k_s / m_c) / 2 pi =
    # 0.972 Hz (Table 2 values). 1e-4 relative: k_v = 1e12 leaves a 1e-7 series compliance.
    stiff = VehicleParams(primary_vertical_stiffness_n_m=1e12)
    expected = math.sqrt(6 * 75300.0 / 12120.0) / (2 * math.pi)
    assert _frequency("cabin heave", stiff) == pytest.approx(expected, rel=1e-4)
    assert expected == pytest.approx(0.972, abs=5e-4)


def test_cabin_rotation_frequencies_closed_form_with_rigid_primary() -> None:
    # Roll: sum e_j^2 k_s / I_x; pitch: sum a_j^2 k_s / I_y; yaw: sum a_j^2 k_h / (I_z + sum a^2 m).
    stiff = VehicleParams(primary_vertical_stiffness_n_m=1e12)
    ks, a = 75300.0, 3.62
    roll = math.sqrt(6 * ks / 22100.0) / (2 * math.pi)
    pitch = math.sqrt(4 * a**2 * ks / 242200.0) / (2 * math.pi)
    assert _frequency("cabin roll", stiff) == pytest.approx(roll, rel=1e-4)
    assert _frequency("cabin pitch", stiff) == pytest.approx(pitch, rel=1e-4)
    yaw = math.sqrt(4 * a**2 * UTM01.k_h / (245700.0 + 4 * a**2 * 1550.0)) / (2 * math.pi)
    assert _frequency("cabin yaw") == pytest.approx(yaw, rel=1e-9)


def test_mass_matrix_is_box_v() -> None:
    m = utm01_model(UTM01).mass
    assert m[SWAY, SWAY] == pytest.approx(12120.0 + 6 * 1550.0)
    assert m[SWAY, YAW] == pytest.approx(0.0, abs=1e-9)  # sum a_j m_j = 0 for this layout
    assert m[HEAVE, HEAVE] == 12120.0
    assert m[ROLL, ROLL] == 22100.0
    assert m[PITCH, PITCH] == 242200.0
    assert m[YAW, YAW] == pytest.approx(245700.0 + 4 * 3.62**2 * 1550.0)
    assert np.allclose(np.diag(m)[BOGIE0:], 1550.0)
    off = m - np.diag(np.diag(m))
    assert np.count_nonzero(np.abs(off) > 1e-9) == 0


def test_sway_yaw_mass_coupling_for_asymmetric_bogies() -> None:
    # Box V: M[y_c, th_z] = sum a_j m_j, non-zero once the bogie layout is not symmetric.
    shifted = VehicleParams(bogie_x_m=(4.0, 4.0, 0.5, 0.5, -3.0, -3.0))
    m = utm01_model(shifted).mass
    assert m[SWAY, YAW] == pytest.approx(1550.0 * 2 * (4.0 + 0.5 - 3.0))
    assert m[YAW, SWAY] == m[SWAY, YAW]


def test_secondary_stiffness_is_box_viii() -> None:
    k = utm01_model(UTM01).stiffness
    ks = 75300.0
    a = np.array(UTM01.bogie_x_m)
    e = np.array(UTM01.bogie_y_m)
    assert k[HEAVE, HEAVE] == pytest.approx(6 * ks)
    assert k[ROLL, ROLL] == pytest.approx(np.sum(e**2) * ks)
    assert k[PITCH, PITCH] == pytest.approx(np.sum(a**2) * ks)
    assert k[HEAVE, PITCH] == pytest.approx(-np.sum(a) * ks, abs=1e-9)
    for j in range(6):
        assert k[HEAVE, BOGIE0 + j] == pytest.approx(-ks)
        assert k[ROLL, BOGIE0 + j] == pytest.approx(-e[j] * ks)
        assert k[PITCH, BOGIE0 + j] == pytest.approx(a[j] * ks)
        assert k[BOGIE0 + j, BOGIE0 + j] == pytest.approx(ks)  # k_v enters through the primary
    assert np.allclose(k, k.T)
    # Sway and yaw have no secondary stiffness: they are held by the EMS guidance only.
    assert np.allclose(k[SWAY], 0.0) and np.allclose(k[YAW], 0.0)


def test_static_loads_carry_the_weight() -> None:
    model = utm01_model(UTM01)
    weight = (12120.0 + 6 * 1550.0) * 9.81
    assert model.static_load_n.sum() == pytest.approx(weight, rel=1e-12)
    assert np.allclose(model.static_load_n, weight / 6, rtol=1e-12)


def test_payload_lowers_heave_frequency() -> None:
    loaded = UTM01.with_load(1.0)
    assert loaded.payload_kg == LOADED_PAYLOAD_KG
    assert loaded.total_mass_kg == pytest.approx(21420.0 + 9000.0)
    stiff_empty = VehicleParams(primary_vertical_stiffness_n_m=1e12)
    stiff_loaded = VehicleParams(primary_vertical_stiffness_n_m=1e12, payload_kg=9000.0)
    ratio = _frequency("cabin heave", stiff_loaded) / _frequency("cabin heave", stiff_empty)
    assert ratio == pytest.approx(math.sqrt(12120.0 / 21120.0), rel=1e-4)


def test_every_cabin_mode_is_named_once() -> None:
    names = [m.name for m in utm01_modes(UTM01)]
    for dof in ("sway", "heave", "roll", "pitch", "yaw"):
        assert names.count(f"cabin {dof}") == 1
    assert sum(n.startswith("bogie") for n in names) == 6
    assert len(set(names)) == 11


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("cabin_mass_kg", -1.0),
        ("bogie_mass_kg", 0.0),
        ("primary_vertical_stiffness_n_m", float("nan")),
        ("secondary_vertical_damping_n_s_m", -5.0),
        ("payload_kg", 1e6),
        ("nominal_gap_m", 0.0),
        ("primary_lateral_stiffness_n_m", -1.0),
    ],
)
def test_bad_vehicle_parameters_name_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        VehicleParams(**{field: value})


def test_bad_load_fraction() -> None:
    with pytest.raises(ValueError, match="load"):
        UTM01.with_load(1.5)
