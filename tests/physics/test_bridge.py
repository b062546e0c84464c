"""The modal bridge (maglev_env.physics.bridge) and the physics built on it, against closed forms.

- bridge files: a simply supported beam, whose mass-normalised modes are known exactly, written as
  JSON and CSV, plus one malformed file per error the loader must name;
- moving constant force (Fryba, *Vibration of solids and structures under moving loads*, 1972):
  the package's Newmark integrator on the loaded beam against the closed-form series;
- sprung mass on a beam (Biggs 1964; Yang and Yau 1997) through CoupledSystem, against an
  independent solve_ivp solution and the published figures;
- the paper's suspension bridge (Kwon et al. 2008, Table 1), nodal load projection, and the
  Theodorsen flat-plate derivatives and aerodynamic damping (Theodorsen 1935, Scanlan convention).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import cast

import numpy as np
import pytest
from scipy.integrate import simpson, solve_ivp
from scipy.special import j0, j1, y0, y1

from maglev_env.physics import bridge as bridge_module
from maglev_env.physics.aero import aerodynamic_damping_ratios, flat_plate_derivatives, theodorsen
from maglev_env.physics.bridge import BridgeFileError, ModalBridge, paper_bridge
from maglev_env.physics.coupled import CoupledSystem
from maglev_env.physics.newmark import NewmarkCoefficients, NewmarkIntegrator
from maglev_env.physics.params import DeckParams, PaperBridgeParams
from maglev_env.physics.simulate import Scenario, SimulationConfig, simulate
from maglev_env.physics.vehicle import sprung_mass_model

FloatArray = np.ndarray

# Biggs (1964) / Yang and Yau (1997) beam: L = 25 m, E = 2.87e9 Pa, I = 2.90 m^4, 2303 kg/m.
SPAN_M = 25.0
EI_N_M2 = 2.87e9 * 2.90
MU_KG_M = 2303.0
GRAVITY_M_S2 = 9.81


# --- simply supported beam: exact modes and bridge files --------------------------------------


def beam_frequencies_hz(n_modes: int) -> FloatArray:
    """f_j = (j pi / L)^2 sqrt(EI / mu) / (2 pi)."""
    j = np.arange(1, n_modes + 1)
    return (j * np.pi / SPAN_M) ** 2 * math.sqrt(EI_N_M2 / MU_KG_M) / (2.0 * np.pi)


def beam_shapes(x: FloatArray, n_modes: int) -> FloatArray:
    """Mass-normalised modes sqrt(2 / (mu L)) sin(j pi x / L), (n_modes, x.size)."""
    j = np.arange(1, n_modes + 1)[:, None]
    return math.sqrt(2.0 / (MU_KG_M * SPAN_M)) * np.sin(j * np.pi * np.asarray(x) / SPAN_M)


def raw_scale(j: int) -> float:
    # Arbitrary, different per mode and of alternating sign: a loader that skipped, shared or
    # sign-flipped the normalisation would not recover the exact modes.
    return (-1.0) ** j * (0.5 + j) / math.sqrt(2.0 / (MU_KG_M * SPAN_M))


def beam_modes(
    x_local: FloatArray, n_modes: int, normalised: bool, damped: bool = False
) -> list[dict[str, object]]:
    """Mode records of the beam sampled at x_local (m from the left support).

    Undamped, or with damping ratio 0.01 j for mode j (distinct values for the loader tests).
    """
    shapes = beam_shapes(x_local, n_modes)
    freqs = beam_frequencies_hz(n_modes)
    return [
        {
            "name": f"V{j}",
            "frequency_hz": float(freqs[j - 1]),
            "damping_ratio": 0.01 * j if damped else 0.0,
            "vertical": (shapes[j - 1] * (1.0 if normalised else raw_scale(j))).tolist(),
        }
        for j in range(1, n_modes + 1)
    ]


def beam_file_data(
    n_modes: int, normalised: bool, n_samples: int = 101, damped: bool = False
) -> dict[str, object]:
    x = np.linspace(0.0, SPAN_M, n_samples)
    data: dict[str, object] = {
        "name": "simply supported beam",
        "x_m": x.tolist(),
        "modes": beam_modes(x, n_modes, normalised, damped),
    }
    if not normalised:
        data["mass_normalised"] = False
        data["mass_per_length_kg_m"] = MU_KG_M
    return data


def write_json(path: Path, data: object) -> Path:
    path.write_text(json.dumps(data))
    return path


def csv_text(
    n_modes: int, normalised: bool, n_samples: int = 101, damped: bool = False, x0_m: float = 100.0
) -> str:
    """Long-format CSV of the beam, positions starting at x0_m and listed backwards per mode."""
    x_local = np.linspace(0.0, SPAN_M, n_samples)
    lines = [] if normalised else ["# mass_normalised=false", f"# mass_per_length_kg_m={MU_KG_M!r}"]
    lines.append("mode,frequency_hz,damping_ratio,x_m,vertical")
    for mode in beam_modes(x_local, n_modes, normalised, damped):
        shape = cast(list[float], mode["vertical"])
        for x, z in reversed(list(zip((x0_m + x_local).tolist(), shape, strict=True))):
            lines.append(
                f"{mode['name']},{mode['frequency_hz']!r},{mode['damping_ratio']!r},{x!r},{z!r}"
            )
    return "\n".join(lines) + "\n"


def load_beam(
    path: Path, fmt: str, n_modes: int, normalised: bool, n_samples: int, damped: bool = False
) -> ModalBridge:
    if fmt == "json":
        write_json(path / "beam.json", beam_file_data(n_modes, normalised, n_samples, damped))
        return ModalBridge.from_file(path / "beam.json")
    (path / "beam.csv").write_text(csv_text(n_modes, normalised, n_samples, damped))
    return ModalBridge.from_file(path / "beam.csv")


# --- 1. loader -------------------------------------------------------------------------------


@pytest.mark.parametrize("normalised", [True, False], ids=["normalised", "loader-normalises"])
@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_loader_recovers_simply_supported_modes(tmp_path: Path, fmt: str, normalised: bool) -> None:
    n_modes = 3
    bridge = load_beam(tmp_path, fmt, n_modes, normalised, n_samples=101, damped=True)
    peak = math.sqrt(2.0 / (MU_KG_M * SPAN_M))

    # The CSV starts at x = 100 m: positions are measured from the first sample.
    assert bridge.length_m == pytest.approx(SPAN_M, rel=1e-14)
    assert bridge.mode_names == ("V1", "V2", "V3")
    # Written with repr (CSV) or by json: the values must survive bit for bit.
    np.testing.assert_array_equal(bridge.frequencies_hz, beam_frequencies_hz(n_modes))
    np.testing.assert_array_equal(bridge.damping_ratios, [0.01, 0.02, 0.03])
    assert bridge.frequencies_hz[0] == pytest.approx(4.78, rel=5e-3)

    # Cubic spline through 101 samples (h = 0.25 m): error <= 5/384 (3 pi h / L)^4 peak = 1e-6
    # peak for V3 (not-a-knot ends a few times more); 1e-5 peak leaves margin and still catches
    # any wrong scale, sign or position by orders of magnitude.
    # Normalising divides by sqrt(modal mass), so a raw shape keeps its sign.
    sign = np.array([1.0 if normalised else math.copysign(1.0, raw_scale(j)) for j in (1, 2, 3)])
    expected = sign[:, None] * beam_shapes(bridge.grid_m, n_modes)
    np.testing.assert_allclose(bridge.vertical, expected, rtol=0, atol=1e-5 * peak)
    assert not bridge.lateral.any() and not bridge.torsional.any()

    # Modal mass by Simpson's rule on the grid (independent of the loader's trapezoid): its own
    # error is ~1e-12; a pre-normalised file carries the spline error into it at twice its
    # relative size, 2 x 1e-6 by the bound above.
    modal_mass = simpson(MU_KG_M * bridge.vertical**2, x=bridge.grid_m, axis=1)
    np.testing.assert_allclose(modal_mass, 1.0, rtol=2e-6)

    # Between grid nodes shapes_at interpolates linearly: (3 pi / 2000)^2 / 8 = 2.8e-6 peak.
    x = np.random.default_rng(7).uniform(0.0, SPAN_M, 200)
    np.testing.assert_allclose(
        bridge.shapes_at(x)[:, 0, :].T,
        sign[:, None] * beam_shapes(x, n_modes),
        rtol=0,
        atol=1e-5 * peak,
    )


def _valid_json() -> dict:
    return beam_file_data(2, normalised=True, n_samples=11)


def _json_with(edit: Callable[[dict], None]) -> Callable[[Path], Path]:
    def make(tmp_path: Path) -> Path:
        data = _valid_json()
        edit(data)
        return write_json(tmp_path / "bridge.json", data)

    return make


def _text_file(name: str, text: str) -> Callable[[Path], Path]:
    def make(tmp_path: Path) -> Path:
        path = tmp_path / name
        path.write_text(text)
        return path

    return make


def _set(data: dict, key: str, value: object, mode: int | None = None) -> None:
    (data if mode is None else data["modes"][mode])[key] = value


def _swap_x(data: dict) -> None:
    data["x_m"][3], data["x_m"][4] = data["x_m"][4], data["x_m"][3]


def _nan_at(data: dict, key: str, mode: int | None = None) -> None:
    (data[key] if mode is None else data["modes"][mode][key])[5] = math.nan


_CSV_HEADER = "mode,frequency_hz,damping_ratio,x_m,vertical\n"
# Mass-normalised: the triangle's int phi^2 dx = 8.3e-4 implies a deck of 1.2 t/m.
_CSV_ROWS = "V1,4.78,0.0,0.0,0.0\nV1,4.78,0.0,12.5,1.0e-2\nV1,4.78,0.0,25.0,0.0\n"

MALFORMED: list[tuple[str, Callable[[Path], Path], str]] = [
    ("missing file", lambda p: p / "absent.json", r"does not exist"),
    (
        "wrong extension",
        _text_file("bridge.txt", json.dumps(_valid_json())),
        r"extension must be \.json or \.csv",
    ),
    (
        "invalid JSON",
        _text_file("bridge.json", '{"x_m": [0.0, 1.0], "modes": ['),
        r"not valid JSON",
    ),
    ("missing x_m", _json_with(lambda d: d.pop("x_m")), r"missing x_m"),
    ("missing modes", _json_with(lambda d: d.pop("modes")), r"missing modes"),
    (
        "missing frequency_hz",
        _json_with(lambda d: d["modes"][0].pop("frequency_hz")),
        r"mode 'V1': missing frequency_hz",
    ),
    (
        "negative frequency",
        _json_with(lambda d: _set(d, "frequency_hz", -4.78, mode=1)),
        r"mode 'V2': frequency_hz must be > 0 Hz, got -4\.78",
    ),
    (
        "damping 1",
        _json_with(lambda d: _set(d, "damping_ratio", 1.0, mode=0)),
        r"mode 'V1': damping_ratio must be in \[0, 1\), got 1\.0",
    ),
    (
        "sample count",
        _json_with(lambda d: d["modes"][1]["vertical"].pop()),
        r"mode 'V2': vertical has 10 samples, x_m has 11",
    ),
    ("non-increasing x", _json_with(_swap_x), r"x_m must be .*strictly increasing"),
    ("NaN in x", _json_with(lambda d: _nan_at(d, "x_m")), r"x_m must be .*finite"),
    (
        "NaN in shape",
        _json_with(lambda d: _nan_at(d, "vertical", mode=0)),
        r"mode 'V1': vertical must be finite",
    ),
    (
        "JSON no mass",
        _json_with(lambda d: _set(d, "mass_normalised", False)),
        r"mass_normalised is false but mass_per_length_kg_m is missing",
    ),
    (
        "CSV missing column",
        _text_file("bridge.csv", "mode,frequency_hz,damping_ratio,vertical\nV1,4.78,0.0,0.0\n"),
        r"missing column 'x_m'",
    ),
    # No comment lines, so the reported row is the file line (the second data row, line 3).
    (
        "CSV non-numeric",
        _text_file("bridge.csv", _CSV_HEADER + _CSV_ROWS.replace("1.0", "one")),
        r"line 3: every value must be a number",
    ),
    (
        "CSV two frequencies",
        _text_file(
            "bridge.csv", _CSV_HEADER + _CSV_ROWS.replace("V1,4.78,0.0,25.0", "V1,4.80,0.0,25.0")
        ),
        r"line 4: mode 'V1' has more than one frequency or damping ratio",
    ),
    (
        "CSV other positions",
        _text_file(
            "bridge.csv",
            _CSV_HEADER
            + _CSV_ROWS
            + _CSV_ROWS.replace("V1,4.78", "V2,9.0").replace("12.5", "12.0"),
        ),
        r"mode 'V2' is sampled at other positions than the first mode",
    ),
    (
        "CSV no mass",
        _text_file("bridge.csv", "# mass_normalised=false\n" + _CSV_HEADER + _CSV_ROWS),
        r"mass_normalised is false but mass_per_length_kg_m is missing",
    ),
]


@pytest.mark.parametrize(
    ("make", "problem"), [m[1:] for m in MALFORMED], ids=[m[0] for m in MALFORMED]
)
def test_malformed_file_names_problem_and_file(
    tmp_path: Path, make: Callable[[Path], Path], problem: str
) -> None:
    path = make(tmp_path)
    with pytest.raises(BridgeFileError, match=problem) as info:
        ModalBridge.from_file(path)
    assert isinstance(info.value, ValueError)
    assert str(path) in str(info.value), "the message must name the file"


def test_valid_fixtures_of_the_malformed_cases_load(tmp_path: Path) -> None:
    # Guards the cases above: each breaks exactly one thing of a file that loads.
    assert ModalBridge.from_file(write_json(tmp_path / "ok.json", _valid_json())).n_modes == 2
    (tmp_path / "ok.csv").write_text(_CSV_HEADER + _CSV_ROWS)
    assert ModalBridge.from_file(tmp_path / "ok.csv").length_m == 25.0


# --- 2. moving constant force (Fryba) --------------------------------------------------------

FRYBA_DAF = {0.05: 1.048, 0.10: 1.097, 0.15: 1.170, 0.30: 1.411, 0.50: 1.705}
"""Published midspan DAF of an undamped simply supported beam under a moving constant force."""

FRYBA_MODES = 10


def fryba_midspan(alpha: float, tau: FloatArray, n_terms: int) -> FloatArray:
    """Downward midspan deflection over the static P L^3 / (48 EI) at tau = c t / L in [0, 1].

    w = (2 P L^3 / (pi^4 EI)) sum_j [sin(j W t) - (alpha/j) sin(w_j t)] sin(j pi/2)
    / (j^2 (j^2 - alpha^2)) with W t = pi tau and w_j t = j^2 pi tau / alpha.
    """
    j = np.arange(1, n_terms + 1)[:, None]
    terms = (
        (np.sin(j * np.pi * tau) - (alpha / j) * np.sin(j**2 * np.pi * tau / alpha))
        * np.sin(j * np.pi / 2.0)
        / (j**2 * (j**2 - alpha**2))
    )
    return 96.0 / np.pi**4 * terms.sum(axis=0)


def fryba_exit_amplitudes(alpha: float, n_terms: int) -> FloatArray:
    """Free-vibration amplitude of each term at midspan after the force leaves (static units)."""
    j = np.arange(1, n_terms + 1)
    coef = 96.0 / np.pi**4 * np.abs(np.sin(j * np.pi / 2.0)) / (j**2 * (j**2 - alpha**2))
    w_tau = j**2 * np.pi / alpha  # w_j in units of c / L
    q = coef * (np.sin(j * np.pi) - (alpha / j) * np.sin(w_tau))
    dq = coef * (j * np.pi * np.cos(j * np.pi) - (alpha / j) * w_tau * np.cos(w_tau))
    return np.hypot(q, dq / w_tau)


@pytest.mark.parametrize("alpha", sorted(FRYBA_DAF))
def test_closed_form_reproduces_published_daf(alpha: float) -> None:
    # The series is the reference for the Newmark run below, so check it first. 401 terms and
    # 40001 instants: truncation < 1e-8 and peak sampling < 1e-5 of static.
    tau = np.linspace(0.0, 1.0, 40001)
    during = fryba_midspan(alpha, tau, 401).max()
    # After exit the deflection cannot exceed the sum of the free amplitudes; here that bound is
    # below the maximum during the crossing, so the DAF is the crossing maximum.
    assert fryba_exit_amplitudes(alpha, 401).sum() < during
    # Published to 3 decimals. The series gives 1.0482, 1.0965, 1.1703, 1.4105, 1.7054: 1.097
    # and 1.411 are 5.5e-4 and 5.1e-4 above it, just beyond rounding, hence 1e-3.
    assert during == pytest.approx(FRYBA_DAF[alpha], abs=1e-3)


@pytest.fixture(scope="module")
def fryba_beam(tmp_path_factory: pytest.TempPathFactory) -> ModalBridge:
    path = tmp_path_factory.mktemp("fryba")
    return load_beam(path, "json", FRYBA_MODES, normalised=True, n_samples=201)


@pytest.mark.parametrize("alpha", sorted(FRYBA_DAF))
def test_newmark_moving_force_matches_fryba(fryba_beam: ModalBridge, alpha: float) -> None:
    bridge = fryba_beam
    force_n = 1.0e5
    static = force_n * SPAN_M**3 / (48.0 * EI_N_M2)
    f1 = float(bridge.frequencies_hz[0])
    speed = 2.0 * f1 * SPAN_M * alpha
    # T1 / 1200 makes the crossing (1 / (2 alpha) periods) a whole number of steps.
    dt = 1.0 / (1200.0 * f1)
    n_cross = round(SPAN_M / (speed * dt))
    n_steps = n_cross + 1200  # then one period of free vibration of mode 1
    n = bridge.n_modes
    omega = bridge.omega
    integrator = NewmarkIntegrator(
        np.eye(n), np.zeros((n, n)), np.diag(omega**2), NewmarkCoefficients(dt)
    )

    def load(t: float) -> FloatArray:
        # z is up and P pushes down; shapes_at is zero once the force is off the deck.
        return -force_n * bridge.shapes_at(speed * t)[0]

    t, q, _, _ = integrator.run(np.zeros(n), np.zeros(n), load, n_steps)
    down = -(q @ bridge.shapes_at(0.5 * SPAN_M)[0]) / static

    # While the force is on the beam: the series with the same 10 terms is the exact solution of
    # the modal equations. Newmark period elongation (w_j dt)^2 / 12 shifts the phase of the free
    # terms (amplitude A_j at midspan) by w_j t (w_j dt)^2 / 12, at most 2 A_j; shape resampling
    # and interpolation add < 1e-5 of static.
    on = slice(0, n_cross + 1)
    series = fryba_midspan(alpha, t[on] * speed / SPAN_M, FRYBA_MODES)
    j = np.arange(1, n + 1)
    free = (
        96.0 / np.pi**4 * (alpha / j) / (j**2 * (j**2 - alpha**2)) * np.abs(np.sin(j * np.pi / 2.0))
    )
    phase = omega * t[n_cross] * (omega * dt) ** 2 / 12.0
    bound = float(np.sum(free * np.minimum(2.0, phase))) + 1e-5
    error = np.max(np.abs(down[on] - series))
    assert error <= bound, f"max error {error:.2e} of static exceeds the estimate {bound:.2e}"

    # DAF over the crossing and the free vibration after it. Against the full series (401 terms):
    # 10 modes drop sum_{odd j > 10} 96 / (pi^4 j^4) = 1.5e-4 of static, plus the bound above.
    daf = down.max()
    tau = np.linspace(0.0, 1.0, 40001)
    full = fryba_midspan(alpha, tau, 401).max()
    assert daf == pytest.approx(full, abs=2e-4 + bound)
    assert daf == pytest.approx(FRYBA_DAF[alpha], abs=1e-3)  # published, see the test above


# --- 3. sprung mass on a simply supported beam (Biggs; Yang and Yau) ---------------------------

SPRUNG_MASS_KG = 5750.0
SPRUNG_STIFFNESS_N_M = 1.595e6
SPRUNG_SPEED_M_S = 100.0 / 3.6
SPRUNG_MODES = 5  # the midspan acceleration converges slowly in modes: 3 at least, 5 here


def sprung_mass_reference(n_modes: int) -> tuple[float, float]:
    """Max downward midspan deflection (m) and peak |acceleration| of the mass (m/s^2).

    Written without the package: generalised coordinates Y_j of w(x, t) = sum Y_j sin(j pi x/L),
    (mu L / 2)(Y_j'' + w_j^2 Y_j) = -F sin(j pi c t / L), m z'' = -k (z - w(c t)), with the
    downward contact force F = m g + k (w(c t) - z) and z the mass displacement from its
    static position on rigid ground. The crossing ends when the mass reaches x = L.
    """
    m, k, c = SPRUNG_MASS_KG, SPRUNG_STIFFNESS_N_M, SPRUNG_SPEED_M_S
    j = np.arange(1, n_modes + 1)
    omega = (j * np.pi / SPAN_M) ** 2 * math.sqrt(EI_N_M2 / MU_KG_M)
    modal_mass = 0.5 * MU_KG_M * SPAN_M

    def rhs(t: float, s: FloatArray) -> FloatArray:
        y, yd, z, zd = s[:n_modes], s[n_modes : 2 * n_modes], s[-2], s[-1]
        shape = np.sin(j * np.pi * c * t / SPAN_M)
        w = shape @ y
        contact = m * GRAVITY_M_S2 + k * (w - z)
        ydd = -(omega**2) * y - shape * contact / modal_mass
        return np.concatenate([yd, ydd, [zd, -k / m * (z - w)]])

    t_end = SPAN_M / c
    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.zeros(2 * n_modes + 2),
        method="DOP853",
        rtol=1e-11,
        atol=1e-14,
        dense_output=True,
    )
    assert sol.success
    t = np.linspace(0.0, t_end, 40001)
    s = sol.sol(t)
    mid = np.sin(j * np.pi / 2.0) @ s[:n_modes]
    under = np.einsum("jt,jt->t", np.sin(j[:, None] * np.pi * c * t / SPAN_M), s[:n_modes])
    accel = -k / m * (s[-2] - under)
    return float(-mid.min()), float(np.abs(accel).max())


@pytest.fixture(scope="module")
def sprung_beam(tmp_path_factory: pytest.TempPathFactory) -> ModalBridge:
    path = tmp_path_factory.mktemp("sprung")
    return load_beam(path, "csv", SPRUNG_MODES, normalised=True, n_samples=201)


def test_sprung_mass_crossing_matches_independent_solution(sprung_beam: ModalBridge) -> None:
    bridge = sprung_beam
    n = bridge.n_modes
    vehicle = sprung_mass_model(SPRUNG_MASS_KG, SPRUNG_STIFFNESS_N_M)
    weight = SPRUNG_MASS_KG * GRAVITY_M_S2
    assert vehicle.static_load_n == pytest.approx([weight], rel=1e-12)

    # Beam f_1 = 4.78 Hz and static midspan deflection 2.206 mm (quoted digits).
    assert bridge.frequencies_hz[0] == pytest.approx(4.78, rel=5e-3)
    static = weight * SPAN_M**3 / (48.0 * EI_N_M2)
    assert static == pytest.approx(2.206e-3, abs=5e-7)

    dt = 2.0e-4
    system = CoupledSystem(vehicle, bridge, dt, track_eccentricity_m=0.0)
    mid_shape = bridge.shapes_at(0.5 * SPAN_M)[0]

    # Static check with the mass parked at midspan: the modal sum of the static deflection is
    # static (96 / pi^4) sum_{j <= 5} sin^2(j pi / 2) / j^4 (7e-4 short of the full series).
    # Midspan is a sample of the file, where the spline is exact: round-off only, hence 1e-9.
    # The mass sinks with the beam, its spring force unchanged.
    phi_mid = system.contact_shapes(np.array([0.5 * SPAN_M]))
    parked = system.static_state(phi_mid, system.external_force(phi_mid, None, None, None))
    j = np.arange(1, n + 1)
    modal_static = static * 96.0 / np.pi**4 * np.sum(np.sin(j * np.pi / 2.0) ** 2 / j**4)
    assert -(parked.u[0, :n] @ mid_shape) == pytest.approx(modal_static, rel=1e-9)
    assert parked.u[0, n] == pytest.approx(parked.u[0, :n] @ mid_shape, rel=1e-9)

    # The mass enters at x = 0, where every shape is zero: the beam carries nothing and the
    # spring is pre-compressed by the weight, which is the zero state of these deviation
    # coordinates. static_state at x = 0 must say so (exactly: the load vector is zero).
    phi = system.contact_shapes(np.zeros(1))
    state = system.static_state(phi, system.external_force(phi, None, None, None))
    assert not (state.u.any() or state.v.any() or state.a.any())

    n_steps = round(SPAN_M / (SPRUNG_SPEED_M_S * dt))
    deflection = np.empty(n_steps)
    accel = np.empty(n_steps)
    for step in range(1, n_steps + 1):
        phi = system.contact_shapes(np.array([SPRUNG_SPEED_M_S * step * dt]))
        system.step(state, phi, system.external_force(phi, None, None, None))
        deflection[step - 1] = -(state.u[0, :n] @ mid_shape)
        accel[step - 1] = state.a[0, n]
    max_deflection = float(deflection.max())
    peak_accel = float(np.abs(accel).max())

    ref_deflection, ref_accel = sprung_mass_reference(SPRUNG_MODES)
    # Same model, different integrators: Newmark period error (w dt)^2 / 12 is 3e-5 for mode 1
    # and the mass (2.65 Hz), 2e-3 for mode 5 (a small share of the acceleration); peaks between
    # steps are missed by < (w dt)^2 / 8. 2e-3 is well inside the 1 % asked of the stepper.
    assert max_deflection == pytest.approx(ref_deflection, rel=2e-3)
    assert peak_accel == pytest.approx(ref_accel, rel=2e-3)

    # Published: about 2.41 mm (DAF about 1.09) and 0.15 m/s^2, read from the literature with
    # 3 and 2 significant digits; 1 % and 5 % allow for that.
    assert max_deflection == pytest.approx(2.41e-3, rel=0.01)
    assert max_deflection / static == pytest.approx(1.09, abs=0.01)
    assert peak_accel == pytest.approx(0.15, rel=0.05)


# --- 4. the paper's suspension bridge ------------------------------------------------------------


def test_paper_bridge_frequencies_are_table_1() -> None:
    bridge = paper_bridge()
    np.testing.assert_array_equal(bridge.frequencies_hz, [0.254, 0.205, 0.223, 0.560, 1.008, 1.843])
    assert [name.split()[0] for name in bridge.mode_names] == ["V1", "V2", "L1", "L2", "T1", "T2"]
    assert bridge.length_m == 660.0
    assert bridge.main_span_m == (128.0, 532.0)
    assert bridge.midspan_m == 330.0
    np.testing.assert_array_equal(bridge.damping_ratios, 0.01)


def test_paper_bridge_modes_are_mass_normalised() -> None:
    p = PaperBridgeParams()
    bridge = paper_bridge(p)

    def modal_mass(s: FloatArray, x: FloatArray) -> FloatArray:
        m, i_m = p.mass_per_length_kg_m, p.torsional_inertia_kg_m2_per_m
        return np.trapezoid(m * s[0] ** 2 + m * s[1] ** 2 + i_m * s[2] ** 2, x, axis=-1)

    grid = np.stack([bridge.vertical, bridge.lateral, bridge.torsional])
    np.testing.assert_allclose(modal_mass(grid, bridge.grid_m), 1.0, rtol=1e-12)
    # As the model sees them (linear between grid nodes), on a 100 times finer sampling: the
    # square of a linear interpolant differs by O((h k pi / 404)^2) = 3e-5 relative, hence 1e-4.
    x = np.linspace(0.0, 660.0, 200001)
    np.testing.assert_allclose(
        modal_mass(bridge.shapes_at(x).transpose(1, 2, 0), x), 1.0, rtol=1e-4
    )
    # Each mode moves in its own family only.
    for mode, component in enumerate((0, 0, 1, 1, 2, 2)):
        others = np.delete(grid[:, mode], component, axis=0)
        assert not others.any(), bridge.mode_names[mode]
    # V1 by hand: sin on the main span, -0.3 sin on each side span; int phi^2 = 202 + 2 0.09 64.
    amplitude = 1.0 / math.sqrt(p.mass_per_length_kg_m * (202.0 + 2 * 0.09 * 64.0))
    # 330 m is a grid node; the side-span crests are not, and linear interpolation there errs by
    # up to h^2 / 8 (pi / 128)^2 = 8e-6 relative (h = 0.33 m).
    assert bridge.shapes_at(330.0)[0, 0] == pytest.approx(amplitude, rel=1e-9)
    assert bridge.shapes_at(64.0)[0, 0] == pytest.approx(-0.3 * amplitude, rel=1e-5)
    assert bridge.shapes_at(596.0)[0, 0] == pytest.approx(-0.3 * amplitude, rel=1e-5)


def test_paper_bridge_shapes_vanish_at_supports_and_off_deck() -> None:
    bridge = paper_bridge()
    grid = np.stack([bridge.vertical, bridge.lateral, bridge.torsional])  # (3, n, grid)
    peak = np.abs(grid).max(axis=(0, 2))
    # x = 0 and 660 m are grid nodes: zero to round-off.
    for x in (0.0, 660.0):
        np.testing.assert_allclose(bridge.shapes_at(x), 0.0, atol=1e-15 * peak.max())
    # The towers fall between grid nodes (spacing 0.33 m); the interpolant of a shape that is zero
    # there is at most one node step away from zero: max |phi(x_k+1) - phi(x_k)|.
    step = np.abs(np.diff(grid, axis=2)).max(axis=(0, 2))
    for x in (128.0, 532.0):
        assert np.all(np.abs(bridge.shapes_at(x)).max(axis=0) <= step), x
        assert np.all(step < 0.01 * peak)  # so a tower 2 m off would show
    for x in (-1e3, -1e-6, 660.0 + 1e-6, 700.0):
        assert not bridge.shapes_at(x).any(), x


def test_paper_bridge_symmetry_about_midspan() -> None:
    bridge = paper_bridge()
    d = np.linspace(0.0, 330.0, 1201)
    right = bridge.shapes_at(330.0 + d)
    left = bridge.shapes_at(330.0 - d)
    scale = np.abs(right).max()
    # k = 1 symmetric, k = 2 anti-symmetric (V2 in particular); grid and sines mirror exactly up
    # to round-off.
    for i, name in enumerate(bridge.mode_names):
        sign = -1.0 if name.split()[0].endswith("2") else 1.0
        np.testing.assert_allclose(
            right[..., i], sign * left[..., i], rtol=0, atol=1e-12 * scale, err_msg=name
        )
    assert np.abs(right[:, 0, 1]).max() > 0.5 * np.abs(bridge.vertical[1]).max()


def test_paper_bridge_extra_modes_scale_like_a_string() -> None:
    p = PaperBridgeParams(modes_per_family=4)
    bridge = paper_bridge(p)
    assert bridge.n_modes == 12
    expected = []
    for table in (p.vertical_hz, p.transverse_hz, p.torsional_hz):
        expected += [table[0], table[1], 1.5 * table[1], 2.0 * table[1]]
    np.testing.assert_allclose(bridge.frequencies_hz, expected, rtol=1e-15)
    assert [n.split()[0] for n in bridge.mode_names] == [
        f"{tag}{k}" for tag in "VLT" for k in range(1, 5)
    ]
    # k half-waves on the main span: V4 crosses zero at 128 + 404 j / 4.
    for s in (101.0, 202.0, 303.0):
        assert abs(bridge.shapes_at(128.0 + s)[0, 3]) < 0.01 * np.abs(bridge.vertical[3]).max()


# --- 5. nodal projection ---------------------------------------------------------------------


def _fine_projection(
    bridge: ModalBridge, nodes: FloatArray, f_nodes: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """int phi_c_i f dx and int |phi_c_i f| dx by a 100 times finer trapezoid, (3, n_modes)."""
    x = np.linspace(0.0, bridge.length_m, 200001)
    product = bridge.shapes_at(x) * np.interp(x, nodes, f_nodes)[:, None, None]
    return np.trapezoid(product, x, axis=0), np.trapezoid(np.abs(product), x, axis=0)


@pytest.mark.parametrize("spacing", ["grid nodes", "paper 25 m"])
def test_nodal_projection_of_linear_load(spacing: str) -> None:
    bridge = paper_bridge()
    h = bridge.length_m / (bridge.grid_m.size - 1)
    # 33 m = 100 grid steps; 25 m (the paper's wind nodes) is not a multiple of 0.33 m.
    nodes = (
        np.linspace(0.0, 660.0, 21)
        if spacing == "grid nodes"
        else np.append(np.arange(0.0, 660.0, 25.0), 660.0)
    )
    f_nodes = np.random.default_rng(3).uniform(500.0, 1500.0, nodes.size)
    projection = bridge.nodal_projection(nodes)
    assert projection.shape == (3, bridge.n_modes, nodes.size)
    direct, scale = _fine_projection(bridge, nodes, f_nodes)
    # Trapezoid on the grid against the finer one: 1e-6 of int |phi f| for a smooth product. A
    # kink of the load between grid nodes costs at most h^2 / 8 |jump of f'| max|phi| more.
    slopes = np.diff(f_nodes) / np.diff(nodes)
    on_grid = np.isclose(np.round(nodes / h) * h, nodes, rtol=0, atol=1e-9)
    jumps = np.abs(np.diff(slopes))[~on_grid[1:-1]].sum()
    peak = np.abs(np.stack([bridge.vertical, bridge.lateral, bridge.torsional])).max(axis=-1)
    tolerance = 1e-6 * scale + h**2 / 8.0 * jumps * peak
    assert np.all(np.abs(projection @ f_nodes - direct) <= tolerance)


def test_nodal_projection_of_uniform_load_is_integral_of_shape() -> None:
    p = PaperBridgeParams()
    bridge = paper_bridge(p)
    projection = bridge.nodal_projection(np.arange(0.0, 661.0, 33.0))
    got = projection.sum(axis=-1)  # f = 1 N/m everywhere
    # By hand: int_main sin(k pi s / 404) = 2 404 / (k pi) for odd k, 0 for even; the side spans
    # of V1 and T1 add -0.3 2 (2 128 / pi); normalised by sqrt(inertia int phi^2).
    expected = np.zeros((3, 6))
    for family, (row, inertia) in enumerate(
        (
            (0, p.mass_per_length_kg_m),
            (1, p.mass_per_length_kg_m),
            (2, p.torsional_inertia_kg_m2_per_m),
        )
    ):
        sides = row != 1
        norm = math.sqrt(inertia * (202.0 + (2 * 0.09 * 64.0 if sides else 0.0)))
        expected[row, 2 * family] = 2 * 404.0 / np.pi - (0.3 * 4 * 128.0 / np.pi if sides else 0)
        expected[row, 2 * family] /= norm
    # The towers sit between grid nodes where V1 and T1 have a kink: the trapezoid misses at most
    # h^2 / 8 |slope jump| per tower, 2e-6 of the integral; 5e-6 of int |phi| for margin.
    scale = np.trapezoid(
        np.abs(np.stack([bridge.vertical, bridge.lateral, bridge.torsional])),
        bridge.grid_m,
        axis=-1,
    )
    assert np.all(np.abs(got - expected) <= 5e-6 * scale)


# --- 6. Theodorsen function, flat-plate derivatives, aerodynamic damping ----------------------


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


# --- 7. bridge files that would give wrong results or crash later ------------------------------

SHORT_ROUTE = SimulationConfig(approach_m=10.0, exit_m=10.0)


def _unit_amplitude(data: dict) -> dict:
    """The beam file with shapes of unit amplitude (a common FE export) in place of the
    mass-normalised ones."""
    peak = math.sqrt(2.0 / (MU_KG_M * SPAN_M))
    for mode in data["modes"]:
        mode["vertical"] = (np.asarray(mode["vertical"]) / peak).tolist()
    return data


def _load_json(tmp_path: Path, data: object, name: str = "bridge.json") -> ModalBridge:
    return ModalBridge.from_file(write_json(tmp_path / name, data))


def _load_text(tmp_path: Path, name: str, text: str | bytes) -> ModalBridge:
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return ModalBridge.from_file(path)


@pytest.mark.parametrize("fmt", ["json", "csv"])
def test_unit_amplitude_shapes_marked_normalised_are_refused(tmp_path: Path, fmt: str) -> None:
    # Without the deck mass the shapes imply a deck of 2 / L = 0.08 kg/m.
    data = _unit_amplitude(beam_file_data(2, normalised=True, n_samples=51))
    if fmt == "json":
        path = write_json(tmp_path / "b.json", data)
    else:
        lines = ["mode,frequency_hz,damping_ratio,x_m,vertical"]
        for mode in data["modes"]:
            for x, z in zip(data["x_m"], mode["vertical"], strict=True):
                lines.append(f"{mode['name']},{mode['frequency_hz']!r},0.0,{x!r},{z!r}")
        path = tmp_path / "b.csv"
        path.write_text("\n".join(lines) + "\n")
    with pytest.raises(BridgeFileError) as info:
        ModalBridge.from_file(path)
    message = str(info.value)
    assert "mode 'V1'" in message and "deck mass of 0.08 kg/m" in message
    assert "factor 125" in message and "mass_normalised: false" in message
    assert str(path) in message and "\n" not in message


def test_modal_mass_is_checked_against_the_deck_mass_in_the_file(tmp_path: Path) -> None:
    data = _unit_amplitude(beam_file_data(2, normalised=True, n_samples=51))
    data["mass_per_length_kg_m"] = MU_KG_M  # mass_normalised left at its default, true
    with pytest.raises(
        BridgeFileError,
        match=r"mode 'V1': modal mass .* is 2\.88e\+04 .*"
        r"a factor 2\.88e\+04 .*allowed 0\.5 to 2.*mass_normalised: false",
    ):
        _load_json(tmp_path, data)
    # The same file marked as it is loads, normalised by the loader.
    data["mass_normalised"] = False
    bridge = _load_json(tmp_path, data)
    modal_mass = np.trapezoid(MU_KG_M * bridge.vertical**2, bridge.grid_m, axis=1)
    np.testing.assert_allclose(modal_mass, 1.0, rtol=1e-12)


@pytest.mark.parametrize(("scale", "ok"), [(0.75, True), (1.0, True), (1.35, True), (1.5, False)])
def test_modal_mass_tolerance_is_half_to_twice(tmp_path: Path, scale: float, ok: bool) -> None:
    # Shapes scaled by s have modal mass s^2: 0.56, 1, 1.82 pass; 2.25 is refused.
    data = beam_file_data(1, normalised=True, n_samples=51)
    data["mass_per_length_kg_m"] = MU_KG_M
    data["modes"][0]["vertical"] = (scale * np.asarray(data["modes"][0]["vertical"])).tolist()
    if ok:
        assert _load_json(tmp_path, data).n_modes == 1
    else:
        with pytest.raises(BridgeFileError, match=r"factor 2\.25"):
            _load_json(tmp_path, data)


def test_torsional_shapes_without_inertia_are_checked_against_their_upper_bound(
    tmp_path: Path,
) -> None:
    x = np.linspace(0.0, SPAN_M, 51)
    sine = np.sin(np.pi * x / SPAN_M)
    i_m = 7.0e4
    torsion = (sine * math.sqrt(2.0 / (i_m * SPAN_M))).tolist()
    mode = {"name": "T1", "frequency_hz": 2.0, "damping_ratio": 0.01, "torsional": torsion}
    data = {"x_m": x.tolist(), "modes": [mode], "mass_per_length_kg_m": MU_KG_M}
    assert _load_json(tmp_path, data).n_modes == 1  # torsion alone: its mass is unknown
    mode["vertical"] = (3.0 * sine * math.sqrt(2.0 / (MU_KG_M * SPAN_M))).tolist()
    with pytest.raises(BridgeFileError, match=r"mode 'T1': modal mass .* at least 9"):
        _load_json(tmp_path, data)
    data["torsional_inertia_kg_m2_per_m"] = i_m  # 9 + 1: refused as well, now exactly
    with pytest.raises(BridgeFileError, match=r"mode 'T1': modal mass .* is 10 "):
        _load_json(tmp_path, data)


def test_implied_torsional_inertia_is_checked(tmp_path: Path) -> None:
    x = np.linspace(0.0, SPAN_M, 51)
    mode = {
        "name": "T1",
        "frequency_hz": 2.0,
        "damping_ratio": 0.01,
        "torsional": np.sin(np.pi * x / SPAN_M).tolist(),  # unit amplitude
    }
    with pytest.raises(BridgeFileError, match=r"mode 'T1': .* torsional inertia of 0\.08 kg m"):
        _load_json(tmp_path, {"x_m": x.tolist(), "modes": [mode]})


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_duplicate_modes_are_refused(tmp_path: Path, sign: float) -> None:
    data = beam_file_data(2, normalised=True, n_samples=21)
    copy = dict(data["modes"][0], name="V1 again")
    copy["vertical"] = (sign * np.asarray(copy["vertical"])).tolist()
    data["modes"].append(copy)
    with pytest.raises(BridgeFileError, match=r"modes 'V1' and 'V1 again' have the same frequency"):
        _load_json(tmp_path, data)


def test_modes_of_one_frequency_and_different_shapes_load(tmp_path: Path) -> None:
    # A vertical and a lateral mode may coincide in frequency.
    data = beam_file_data(1, normalised=True, n_samples=21)
    lateral = dict(data["modes"][0], name="L1")
    lateral["lateral"] = lateral.pop("vertical")
    data["modes"].append(lateral)
    assert _load_json(tmp_path, data).n_modes == 2


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (
            lambda d: _set(d, "frequency_hz", True, mode=0),
            r"frequency_hz must be a number, got True",
        ),
        (lambda d: _set(d, "damping_ratio", False, mode=1), r"damping_ratio must be a number"),
        (
            lambda d: _set(d, "frequency_hz", None, mode=0),
            r"frequency_hz must be a number, got None",
        ),
        (lambda d: _set(d, "frequency_hz", [4.78], mode=0), r"frequency_hz must be a number"),
        (lambda d: d["modes"][0]["vertical"].__setitem__(3, True), r"vertical must be a list of"),
        (lambda d: _set(d, "x_m", [[0.0, 1.0]]), r"x_m must be a list of numbers"),
        (lambda d: _set(d, "mass_normalised", "maybe"), r"mass_normalised must be true or false"),
        (lambda d: _set(d, "mass_normalised", 0), r"mass_normalised must be true or false"),
        (lambda d: _set(d, "mass_per_length_kg_m", True), r"mass_per_length_kg_m must be a num"),
    ],
    ids=[
        "frequency true",
        "damping false",
        "frequency null",
        "frequency list",
        "shape true",
        "nested x",
        "flag maybe",
        "flag 0",
        "mass true",
    ],
)
def test_non_numbers_are_refused(
    tmp_path: Path, edit: Callable[[dict], None], problem: str
) -> None:
    data = _valid_json()
    edit(data)
    with pytest.raises(BridgeFileError, match=problem):
        _load_json(tmp_path, data)


@pytest.mark.parametrize("normalised", [True, False])
def test_all_zero_shape_is_refused(tmp_path: Path, normalised: bool) -> None:
    data = beam_file_data(2, normalised=normalised, n_samples=11)
    data["modes"][1]["vertical"] = [0.0] * 11
    with pytest.raises(BridgeFileError, match=r"mode 'V2': every shape component is zero"):
        _load_json(tmp_path, data)


def test_lateral_only_bridge_runs_and_has_no_dmf(tmp_path: Path) -> None:
    data = beam_file_data(2, normalised=True, n_samples=51)
    for mode in data["modes"]:
        mode["lateral"] = mode.pop("vertical")
    bridge = _load_json(tmp_path, data)
    summary = simulate(Scenario(case="bridge", speed_kmh=150.0), SHORT_ROUTE, bridge).summary()
    # Nothing deflects the deck vertically under the vehicle weight: no DMF, no division by 0.
    assert summary["dmf_midspan"] is None and summary["dmf_quarter"] is None
    assert summary["bridge_midspan_disp_max"] == 0.0
    assert math.isfinite(float(summary["cabin_vertical_acc_rms"]))


def test_micrometre_deck_is_refused_and_a_deck_no_magnet_reaches_has_no_dmf(
    tmp_path: Path,
) -> None:
    data = beam_file_data(1, normalised=True, n_samples=11)
    data["x_m"] = (np.asarray(data["x_m"]) * 1e-6 / SPAN_M).tolist()
    with pytest.raises(BridgeFileError, match=r"x_m spans 1e-06 m; a deck must be at least 1 m"):
        _load_json(tmp_path, data)
    # Built directly, such a deck lies between two steps of every magnet.
    grid = np.linspace(0.0, 1e-6, 11)
    tiny = ModalBridge(
        name="tiny",
        length_m=1e-6,
        vertical=np.sin(np.pi * grid / 1e-6)[None, :],
        lateral=np.zeros((1, 11)),
        torsional=np.zeros((1, 11)),
        frequencies_hz=np.array([5.0]),
        damping_ratios=np.array([0.01]),
        mode_names=("V1",),
    )
    summary = simulate(Scenario(case="bridge", speed_kmh=150.0), SHORT_ROUTE, tiny).summary()
    assert summary["dmf_midspan"] is None


def test_header_only_csv_is_refused(tmp_path: Path) -> None:
    with pytest.raises(BridgeFileError, match=r"no data rows after the header"):
        _load_text(tmp_path, "b.csv", "# mass_normalised=true\n" + _CSV_HEADER)


@pytest.mark.parametrize("name", ["b.csv", "b.json"])
def test_non_utf8_file_is_refused(tmp_path: Path, name: str) -> None:
    text = _CSV_HEADER + _CSV_ROWS if name.endswith(".csv") else json.dumps(_valid_json())
    latin1 = ("# name=Pont de l'\u00cele\n" + text).encode("latin-1")
    with pytest.raises(BridgeFileError, match=r"not UTF-8 text \(byte 0xce at offset \d+\)"):
        _load_text(tmp_path, name, latin1)


@pytest.mark.parametrize("name", ["b.csv", "b.json"])
def test_utf8_byte_order_mark_is_accepted(tmp_path: Path, name: str) -> None:
    text = _CSV_HEADER + _CSV_ROWS if name.endswith(".csv") else json.dumps(_valid_json())
    plain = _load_text(tmp_path, name, text)
    marked = _load_text(tmp_path, "marked" + name[1:], b"\xef\xbb\xbf" + text.encode())
    np.testing.assert_array_equal(marked.vertical, plain.vertical)
    assert marked.mode_names == plain.mode_names


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_frequency_is_reported_as_such(tmp_path: Path, value: str) -> None:
    rows = _CSV_ROWS.replace("4.78", value)
    with pytest.raises(BridgeFileError, match=rf"line 2: frequency_hz is not finite \('{value}'\)"):
        _load_text(tmp_path, "b.csv", _CSV_HEADER + rows)
    data = _valid_json()
    data["modes"][0]["frequency_hz"] = float(value)
    with pytest.raises(BridgeFileError, match=r"mode 'V1': frequency_hz .* \(not finite\)"):
        _load_json(tmp_path, data)


def test_far_too_low_frequency_is_refused(tmp_path: Path) -> None:
    data = _valid_json()
    data["modes"][0]["frequency_hz"] = 1e-9
    with pytest.raises(BridgeFileError, match=r"mode 'V1': frequency_hz must be >= 0\.01 Hz"):
        _load_json(tmp_path, data)


def _dense_projection(bridge: ModalBridge, nodes: FloatArray) -> FloatArray:
    """The projection with every hat function sampled on the whole grid."""
    x = bridge.grid_m
    eye = np.eye(nodes.size)
    hats = np.stack([np.interp(x, nodes, eye[k]) for k in range(nodes.size)], axis=0)
    shapes = np.stack([bridge.vertical, bridge.lateral, bridge.torsional], axis=0)
    return np.trapezoid(shapes[:, :, None, :] * hats[None, None, :, :], x, axis=-1)


@pytest.mark.parametrize(
    "nodes",
    [np.arange(-125.0, 800.0, 25.0), np.array([330.0]), np.array([10.0, 300.0, 500.5])],
    ids=["route nodes", "one node", "uneven nodes inside the deck"],
)
def test_nodal_projection_equals_the_dense_hat_integral(
    nodes: FloatArray, monkeypatch: pytest.MonkeyPatch
) -> None:
    bridge = paper_bridge()
    dense = _dense_projection(bridge, nodes)
    np.testing.assert_array_equal(bridge.nodal_projection(nodes), dense)  # the dense path
    # The sparse path of long decks, forced here: the same integral to round-off.
    monkeypatch.setattr(bridge_module, "_DENSE_PROJECTION_ELEMENTS", 0)
    np.testing.assert_allclose(
        bridge.nodal_projection(nodes), dense, rtol=0, atol=1e-14 * np.abs(dense).max()
    )


def test_nodal_projection_of_a_very_long_deck_stays_small() -> None:
    # 1e7 m at the 25 m node spacing: 400,000 nodes; grid x nodes would be 6 TB of hats.
    bridge = paper_bridge(PaperBridgeParams(side_span_m=1e6, main_span_m=8e6))
    nodes = np.arange(0.0, bridge.length_m + 25.0, 25.0)
    projection = bridge.nodal_projection(nodes)
    assert projection.shape == (3, 6, nodes.size)
    # A uniform load of 1 N/m projects on the integral of each shape.
    np.testing.assert_allclose(
        projection.sum(axis=-1)[0, 0], np.trapezoid(bridge.vertical[0], bridge.grid_m), rtol=1e-9
    )


@pytest.mark.parametrize(
    ("edit", "problem"),
    [
        (lambda d: d["modes"][0]["vertical"].__setitem__(2, 6.5e153), r"mode 'V1': "),
        (lambda d: d["x_m"].__setitem__(-1, 1.3e154), r"bridge file"),
        (lambda d: d["x_m"].__setitem__(-1, 1.7e308), r"mode 'V1': vertical"),
        (lambda d: _set(d, "x_m", [-1.7e308, 0.0, 1.0, 2.0, 1.7e308]), r"x_m spans more than"),
        (lambda d: _set(d, "vertical", [0.0, 0.0, 1e-320, 0.0, 0.0], mode=0), r"mode 'V1': "),
    ],
    ids=["huge shape value", "huge position", "float limit", "span beyond floats", "subnormal"],
)
def test_values_at_the_float_limits_are_refused_without_warnings(
    tmp_path: Path, edit: Callable[[dict], None], problem: str
) -> None:
    # RuntimeWarnings are errors in this test run: the loader must not overflow on the way.
    for normalised in (True, False):
        data = beam_file_data(1, normalised=normalised, n_samples=5)
        edit(data)
        with pytest.raises(BridgeFileError, match=problem):
            _load_json(tmp_path, data)
