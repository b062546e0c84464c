"""Reproduction of the paper's studies: modal integrator, wind alone, report, command line."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from maglev_env.cli import main
from maglev_env.physics.bridge import paper_bridge
from maglev_env.physics.simulate import SimulationConfig
from maglev_env.studies.reproduce import (
    ReproductionGrid,
    integrate_modal,
    load_limit_curve,
    reproduce,
    wind_alone_response,
)

FINDING_IDS = ("1a.", "1b.", "1c.", "1d.", "2a.", "2b.", "3a.", "3b.", "3c.", "4a.", "4b.")
FINDING_IDS += ("5a.", "5b.", "5c.")


def test_constant_force_settles_at_static_deflection() -> None:
    # Step response of a damped oscillator: q -> F / w^2, first peak F / w^2 (1 + exp(-pi z /
    # sqrt(1 - z^2))) (e.g. Chopra, Dynamics of Structures, section 4.3).
    w, z, force = 2.0 * math.pi * 0.5, 0.05, 3.0
    dt = 0.005
    t, q = integrate_modal(
        np.array([w]), np.array([z]), np.array([0.0, 100.0]), np.full((2, 1), force), dt, 16_000
    )
    static = force / w**2
    assert q[-1, 0] == pytest.approx(static, rel=1e-4)
    overshoot = 1.0 + math.exp(-math.pi * z / math.sqrt(1.0 - z**2))
    assert q[:, 0].max() == pytest.approx(static * overshoot, rel=2e-3)
    assert t[-1] == pytest.approx(80.0)


def test_harmonic_force_gives_the_steady_state_amplitude() -> None:
    # Two uncoupled modes, F_i = F0_i sin(W t): amplitude F0 / sqrt((w^2 - W^2)^2 + (2 z w W)^2)
    # (Chopra, section 3.2); mode 1 at resonance, where the amplitude is F0 / (2 z w^2).
    w = np.array([2.0 * math.pi * 0.25, 2.0 * math.pi * 1.0])
    z = np.array([0.05, 0.1])
    f0 = np.array([1.0, 5.0])
    big_w = 2.0 * math.pi * 0.25
    t_f = np.arange(0.0, 400.0 + 1e-9, 0.01)
    force = np.sin(big_w * t_f)[:, None] * f0
    t, q = integrate_modal(w, z, t_f, force, 0.01, 40_000)
    expected = f0 / np.sqrt((w**2 - big_w**2) ** 2 + (2.0 * z * w * big_w) ** 2)
    tail = t > 300.0  # transients decay as exp(-z w t): below 1e-10 of the start by then
    np.testing.assert_allclose(np.abs(q[tail]).max(axis=0), expected, rtol=2e-3)


def test_integrate_modal_rejects_bad_input() -> None:
    with pytest.raises(ValueError, match="omega"):
        integrate_modal(np.array([-1.0]), np.array([0.0]), np.zeros(2), np.zeros((2, 1)), 0.1, 5)


def test_wind_alone_static_deflection_and_calm() -> None:
    bridge = paper_bridge()
    cfg = SimulationConfig()
    calm = wind_alone_response(0.0, 10.0, seed=0, config=cfg)
    assert np.all(calm.midspan == 0.0) and np.all(calm.quarter == 0.0)
    windy = wind_alone_response(20.0, 10.0, seed=0, config=cfg)
    # Only drag acts statically (C_L = C_M = 0): mode L1 (sin on the main span, normalised to
    # unit modal mass) gets F = q B C_D int phi dx = q B C_D (2 L / pi) / sqrt(m L / 2) (Eq. 6-7).
    p, deck = cfg.bridge, cfg.deck
    q_dyn = 0.5 * cfg.wind.air_density_kg_m3 * 20.0**2
    force = (
        q_dyn
        * deck.width_m
        * deck.drag_coefficient
        * (2.0 * p.main_span_m / math.pi)
        / math.sqrt(p.mass_per_length_kg_m * p.main_span_m / 2.0)
    )
    l1 = bridge.mode_names.index("L1 lateral symmetric")
    assert windy.static_q[l1] == pytest.approx(force / bridge.omega[l1] ** 2, rel=1e-3)
    assert windy.q[0] == pytest.approx(windy.static_q)  # starts from the static deflection
    assert windy.midspan[0] == 0.0 and np.max(np.abs(windy.midspan)) > 1e-3
    assert np.all(windy.added_damping > 0.0)


@pytest.fixture(scope="module")
def tiny_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("tiny") / "out"
    curve = out.parent / "limit.csv"
    curve.write_text("# a flat test curve\nfrequency_hz,psd\n0.1,1e-3\n30,1e-3\n")
    grid = ReproductionGrid(
        speeds_kmh=(160.0, 200.0),
        wind_speeds=(0.0, 20.0),
        seeds=1,
        history_speeds_kmh=(200.0,),
        focus_speed_kmh=200.0,
        wind_alone_speeds=(0.0, 10.0, 20.0),
        wind_alone_history_speeds=(20.0,),
        wind_alone_duration_s=20.0,
        config=replace(SimulationConfig(), approach_m=20.0, exit_m=20.0),
        name="tiny",
    )
    return reproduce(
        grid, out, limit_curve=curve, command_line="maglev-env reproduce --x", progress=False
    )


def test_tiny_grid_writes_figures_and_report(tiny_report: Path) -> None:
    image = pytest.importorskip("PIL.Image")
    out = tiny_report.parent
    pngs = sorted(out.glob("fig*.png"))
    assert [p.name[:5] for p in pngs] == [f"fig{n:02d}" for n in range(7, 15)]
    for png in pngs:
        with image.open(png) as im:
            im.verify()
            assert im.format == "PNG" and im.size[0] > 400 and im.size[1] > 300
    text = tiny_report.read_text()
    assert text.startswith("# Reproduction") and "`maglev-env reproduce --x`" in text
    for fid in FINDING_IDS:
        assert f"### {fid}" in text
    assert text.count("Verdict: **") == len(FINDING_IDS)
    for png in pngs:
        assert f"]({png.name})" in text
    assert "limit check" in text and "fails" in text  # the flat curve is exceeded below 1 Hz
    rows = (out / "crossings.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 2 * 2  # header, surfaces x winds x speeds


def test_limit_curve_reader(tmp_path: Path) -> None:
    good = tmp_path / "c.csv"
    good.write_text("frequency_hz,psd\n# comment\n0.5, 2e-3\n\n10,1e-4\n")
    f, s = load_limit_curve(good)
    np.testing.assert_allclose(f, [0.5, 10.0])
    np.testing.assert_allclose(s, [2e-3, 1e-4])
    bad = tmp_path / "bad.csv"
    bad.write_text("1,2\n0.5,1\n")
    with pytest.raises(ValueError, match="increasing"):
        load_limit_curve(bad)


def test_grid_validation() -> None:
    with pytest.raises(ValueError, match="focus_speed_kmh"):
        ReproductionGrid(speeds_kmh=(60.0, 80.0), history_speeds_kmh=(60.0,))
    with pytest.raises(ValueError, match="wind_speeds"):
        ReproductionGrid(wind_speeds=(10.0, 20.0))
    assert ReproductionGrid.quick().n_crossings() < ReproductionGrid.full().n_crossings()


def _cli(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().err


def test_cli_refuses_non_empty_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "keep.txt").write_text("saved by the user")
    code, err = _cli(capsys, "reproduce", "--quick", "--out", str(tmp_path))
    assert code == 2 and "not empty" in err and "--overwrite" in err
    assert err.count("\n") == 1
    assert (tmp_path / "keep.txt").read_text() == "saved by the user"
    afile = tmp_path / "keep.txt"
    code, err = _cli(capsys, "reproduce", "--out", str(afile))
    assert code == 2 and "not a folder" in err


def test_cli_rejects_bad_seeds_and_curve(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, err = _cli(capsys, "reproduce", "--out", str(tmp_path / "o"), "--seeds", "0")
    assert code == 2 and "--seeds" in err and err.count("\n") == 1
    code, err = _cli(
        capsys, "reproduce", "--out", str(tmp_path / "o"), "--limit-curve", str(tmp_path / "no")
    )
    assert code == 2 and "--limit-curve" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_cli_help(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "--help"])
    assert exc.value.code == 0
    assert "--limit-curve" in capsys.readouterr().out


@pytest.mark.slow
def test_quick_grid_through_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["reproduce", "--quick", "--out", str(tmp_path / "q")])
    assert code == 0
    text = (tmp_path / "q" / "report.md").read_text()
    assert "grid `quick`" in text and "not assessed (grid too small)" not in text
