"""Bridge files (ModalBridge.from_file): the simply supported beam of ``beam.py`` written as
JSON and CSV, whose exact modes the loader must recover, and one malformed file per error the
loader must name, among them files that would give wrong results or crash later."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import simpson

from maglev_env.physics.bridge import BridgeFileError, ModalBridge
from maglev_env.physics.simulate import Scenario, SimulationConfig, simulate
from tests.physics.beam import (
    MU_KG_M,
    SPAN_M,
    beam_file_data,
    beam_frequencies_hz,
    beam_shapes,
    load_beam,
    raw_scale,
    write_json,
)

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


# --- 2. bridge files that would give wrong results or crash later ------------------------------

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
