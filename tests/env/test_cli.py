"""The command line: output keys, saved arrays and one-line errors with exit status 2."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from maglev_env.cli import main
from maglev_env.physics.simulate import Crossing

SUMMARY_KEYS = {
    "cabin_vertical_acc_rms",
    "cabin_vertical_acc_max",
    "cabin_lateral_acc_rms",
    "gap_deviation_max",
    "bridge_midspan_disp_max",
    "bridge_quarter_disp_max",
    "dmf_midspan",
    "dmf_quarter",
    "cabin_vertical_awk",
    "cabin_lateral_awd",
    "sperling_vertical",
    "sperling_lateral",
    "comfort_label",
}


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_modes_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, "modes", "--json")
    assert code == 0
    data = json.loads(out)
    assert len(data["vehicle"]) == 11
    assert {"name", "frequency_hz"} <= set(data["vehicle"][0])
    heave = [m["frequency_hz"] for m in data["vehicle"] if m["name"] == "cabin heave"]
    assert heave and heave[0] == pytest.approx(0.97, rel=0.03)
    assert [round(m["frequency_hz"], 3) for m in data["bridge"]] == [
        0.254,
        0.205,
        0.223,
        0.560,
        1.008,
        1.843,
    ]
    assert all(m["damping_ratio"] == 0.01 for m in data["bridge"])


def test_modes_table(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = _run(capsys, "modes")
    assert code == 0
    assert "cabin sway" in out and "V1 vertical symmetric" in out


@pytest.mark.parametrize("case", ["ground", "ground-wind", "bridge", "bridge-wind"])
def test_simulate_json_every_case(capsys: pytest.CaptureFixture[str], case: str) -> None:
    code, out, _ = _run(
        capsys,
        "simulate",
        "--case",
        case,
        "--speed-kmh",
        "100",
        "--wind-speed",
        "20",
        "--seed",
        "3",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert set(data) >= SUMMARY_KEYS
    assert data["cabin_vertical_acc_rms"] > 0
    assert 0 < data["cabin_vertical_awk"] < 2 * data["cabin_vertical_acc_rms"]
    assert 0 < data["sperling_vertical"] < 5 and isinstance(data["comfort_label"], str)
    assert data["gap_deviation_max"] > 0
    if case.startswith("bridge"):
        assert data["bridge_midspan_disp_max"] > 0 and data["dmf_midspan"] > 0.5
    else:
        assert data["bridge_midspan_disp_max"] is None
    if case.endswith("wind"):
        assert data["wind_speed_m_s"] == 20 and data["cabin_lateral_acc_rms"] > 0
    else:
        assert data["wind_speed_m_s"] == 0 and data["cabin_lateral_acc_rms"] == 0


def test_simulate_save_writes_arrays_and_refuses_overwrite(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    target = tmp_path / "run.npz"
    code, _, _ = _run(
        capsys,
        "simulate",
        "--case",
        "bridge-wind",
        "--speed-kmh",
        "150",
        "--seed",
        "1",
        "--json",
        "--save",
        str(target),
    )
    assert code == 0
    data = np.load(target)
    n = data["t"].size
    assert data["q_vehicle"].shape == (n, 11)
    for key in ("v_vehicle", "a_vehicle"):
        assert data[key].shape == (n, 11)
    assert data["q_bridge"].shape == (n, 6)
    for key in ("z_guideway", "y_guideway", "r_vertical", "gap"):
        assert data[key].shape == (n, 6)
    assert data["x_vehicle"].shape == data["wind_u_vehicle"].shape == (n,)
    assert np.all(np.isfinite(data["a_vehicle"]))
    # Gap = nominal + guideway motion + irregularity - bogie heave (sign conventions).
    expected = 0.010 + data["z_guideway"] + data["r_vertical"] - data["q_vehicle"][:, 5:]
    assert np.allclose(data["gap"], expected, atol=1e-12)

    before = target.read_bytes()
    code, _, err = _run(capsys, "simulate", "--save", str(target))
    assert code == 2 and "exists" in err and "--overwrite" in err
    assert target.read_bytes() == before


def _no_crossing(monkeypatch: pytest.MonkeyPatch) -> None:
    def run(self: Crossing) -> None:
        raise AssertionError("the crossing ran before the destination was checked")

    monkeypatch.setattr(Crossing, "run", run)


def test_simulate_save_checks_the_destination_before_simulating(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    readonly_dir: Path,
) -> None:
    _no_crossing(monkeypatch)
    code, _, err = _run(capsys, "simulate", "--save", str(readonly_dir / "run.npz"))
    assert code == 2 and "--save" in err and "not writable" in err and err.count("\n") == 1
    (tmp_path / "dir.npz").mkdir()
    code, _, err = _run(capsys, "simulate", "--save", str(tmp_path / "dir.npz"), "--overwrite")
    assert code == 2 and "is a folder" in err


@pytest.fixture
def python_sigint() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt, as in a terminal, whatever pytest inherited."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def test_simulate_save_interrupted_keeps_the_old_file(
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    tmp_path: Path,
    python_sigint: None,
) -> None:
    target = tmp_path / "old.npz"
    np.savez(target, t=np.arange(5.0))
    before = target.read_bytes()
    real_savez = np.savez_compressed

    def half_then_ctrl_c(file: Any, **arrays: Any) -> None:
        real_savez(file, **arrays)
        with open(file, "r+b") as fh:  # as if cut off halfway
            fh.truncate(os.path.getsize(file) // 2)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)  # the KeyboardInterrupt comes first

    monkeypatch.setattr(np, "savez_compressed", half_then_ctrl_c)
    argv = ["simulate", "--case", "ground", "--speed-kmh", "200", "--save", str(target)]
    with pytest.raises(KeyboardInterrupt):
        main([*argv, "--overwrite"])
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["old.npz"]
    monkeypatch.setattr(np, "savez_compressed", real_savez)
    code, _, _ = _run(capsys, *argv, "--overwrite")
    assert code == 0 and np.load(target)["t"].size > 5


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["simulate", "--speed-kmh", "-10"], "--speed-kmh"),
        (["simulate", "--speed-kmh", "0"], "--speed-kmh"),
        (["simulate", "--case", "moon"], "--case"),
        (["simulate", "--wind-speed", "45"], "--wind-speed"),
        (["simulate", "--wind-speed", "nan"], "--wind-speed"),
        (["simulate", "--dt", "0.05"], "--dt"),
        (["simulate", "--dt", "-0.001"], "--dt"),
        (["simulate", "--load", "2"], "--load"),
        (["simulate", "--bridge-file", "/nonexistent/bridge.json"], "does not exist"),
        (["simulate", "--seed", "-1"], "--seed"),
    ],
)
def test_bad_arguments_one_line_exit_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], needle: str
) -> None:
    with pytest.raises(SystemExit) as info:
        code = main(argv)
        raise SystemExit(code)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_module_entry_point_help_and_error() -> None:
    for sub in ([], ["modes"], ["simulate"]):
        done = subprocess.run(
            [sys.executable, "-m", "maglev_env", *sub, "--help"],
            capture_output=True,
            text=True,
            check=False,
        )
        assert done.returncode == 0 and "usage" in done.stdout
    done = subprocess.run(
        [sys.executable, "-m", "maglev_env", "simulate", "--speed-kmh", "-5"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
