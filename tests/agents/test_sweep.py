"""agents.sweep: sweep files and their checks, the result tables, and real sweeps on Ray Tune
(the quick sweep, and a sweep interrupted with SIGINT and resumed)."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from agents import sweep as sw

ROOT = Path(__file__).resolve().parents[2]
# The sweep is under test, not the physics: the numpy path compiles nothing, so four processes
# starting at once never compile the kernels side by side.
ENV = {**os.environ, "OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1", "MAGLEV_ENV_NO_NUMBA": "1"}
GOOD = """
algo: ppo
env_id: MaglevGround-v1
overrides: {n_envs: 4, env_kwargs: {w_effort: 0.002}}
grid:
  env_kwargs.w_gap: [0.01, 0.1]
  learning_rate: [1.0e-4, 3.0e-4]
seeds: [0, 1]
total_timesteps: 4096
benchmark: {scenarios: "ground:140:10", episodes: 1}
"""


def _write(tmp_path: Path, text: str, name: str = "s.yml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("algo: a2c\nenv_id: MaglevGround-v1\nseeds: 1\n", "algo must be one of ppo, sac, td3"),
        ("algo: ppo\nseeds: 1\n", "env_id is required"),
        ("algo: ppo\nenv_id: Nope-v0\nseeds: 1\n", "env_id must be one of"),
        (GOOD + "grids: {}\n", "unknown key(s) ['grids'] in the sweep file; allowed: name,"),
        (GOOD.replace("seeds: [0, 1]", "seeds: [0, 0]"), "seeds must be a non-empty list"),
        (GOOD.replace("seeds: [0, 1]", "seeds: [200000]"), "seeds must be an integer in [0,"),
        (GOOD.replace("[1.0e-4, 3.0e-4]", "1.0e-4"), "grid.learning_rate must be a non-empty"),
        (GOOD + "search: {num_samples: 2, space: {gamma: {uniform: [0.9, 0.99]}}}\n", "not both"),
        (
            "algo: ppo\nenv_id: MaglevGround-v1\nseeds: 1\n"
            "search: {num_samples: 2, space: {gamma: {normal: [0, 1]}}}\n",
            "unknown distribution 'normal'; allowed: uniform, loguniform, int, choice",
        ),
        (GOOD.replace("learning_rate:", "learnin_rate:"), "unknown PPO hyperparameter(s)"),
        (GOOD.replace("env_kwargs.w_gap", "env_kwargs.w_gapp"), "unknown argument(s) ['w_gapp']"),
        (GOOD.replace("ground:140:10", "ground:140"), "benchmark.scenarios"),
        (GOOD.replace("episodes: 1", "episodes: 0"), "benchmark.episodes must be an integer >= 1"),
        (GOOD.replace("episodes: 1", "episodez: 1"), "unknown key(s) ['episodez'] in benchmark"),
        (GOOD + "  bad: [\n", "is not valid YAML"),
    ],
)
def test_a_bad_sweep_file_is_one_line_and_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    code = sw.main([str(_write(tmp_path, text)), "--check"])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err, err
    assert err.count("\n") == 1 and err.startswith("python -m agents.sweep: error:")


def test_configurations_merge_the_overrides_and_set_dotted_keys(tmp_path: Path) -> None:
    sweep = sw.load_sweep(_write(tmp_path, GOOD))
    plan = sw.make_plan(sweep)
    assert plan["mode"] == "grid" and sw.n_trials(plan) == 8
    assert list(plan["configs"]) == [
        "c00_w_gap-0.01_learning_rate-0.0001",
        "c01_w_gap-0.01_learning_rate-0.0003",
        "c02_w_gap-0.1_learning_rate-0.0001",
        "c03_w_gap-0.1_learning_rate-0.0003",
    ]
    entry = plan["configs"]["c02_w_gap-0.1_learning_rate-0.0001"]["entry"]
    # The hyperparameter file's env_kwargs are kept: overrides and grid values merge into them.
    assert entry["env_kwargs"]["w_gap"] == 0.1 and entry["env_kwargs"]["w_effort"] == 0.002
    assert entry["env_kwargs"]["speed_kmh"] == [60.0, 140.0]
    assert entry["learning_rate"] == 1.0e-4 and entry["n_envs"] == 4
    assert entry["total_timesteps"] == 4096
    # The same sweep file gives the same plan (what a resumed sweep checks).
    assert sw.plan_hash(sw.make_plan(sw.load_sweep(tmp_path / "s.yml"))) == sw.plan_hash(plan)


def test_the_committed_sweep_files_check(capsys: pytest.CaptureFixture[str]) -> None:
    before = dict(os.environ)
    for path in sorted((ROOT / "agents" / "sweeps").glob("*.yml")):
        assert sw.main([str(path), "--check"]) == 0, path
    out = capsys.readouterr().out
    assert "reward_weights: PPO on MaglevGround-v1, seeds 0, 1, 2, 6 trial(s)" in out
    assert sw.main(["--quick", "--check"]) == 0
    assert "4 trial(s)" in capsys.readouterr().out
    # The trials get one thread each through their own environment, not the caller's: a
    # NUMBA_NUM_THREADS left behind would reach every later child process of the caller.
    assert dict(os.environ) == before


def test_a_search_space_becomes_tune_domains(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    text = GOOD.replace(
        "grid:\n  env_kwargs.w_gap: [0.01, 0.1]\n  learning_rate: [1.0e-4, 3.0e-4]\n",
        "search:\n  num_samples: 3\n  space:\n    learning_rate: {loguniform: [1.0e-5, 1.0e-3]}\n"
        "    n_epochs: {int: [2, 4]}\n    env_kwargs.w_gap: {choice: [0.01, 0.1]}\n",
    )
    plan = sw.make_plan(sw.load_sweep(_write(tmp_path, text)))
    assert plan["mode"] == "search" and sw.n_trials(plan) == 3
    space = sw._param_space(plan)
    assert space["n_epochs"].lower == 2 and space["n_epochs"].upper == 5  # both ends included
    cid, _, entry, seeds = sw.trial_config(
        {**plan, "out": str(tmp_path)},
        {"learning_rate": 1e-4, "n_epochs": 3, "env_kwargs.w_gap": 0.1},
    )
    assert cid.startswith("o_") and seeds == [0, 1]
    assert entry["n_epochs"] == 3 and entry["env_kwargs"]["w_gap"] == 0.1


def _record(cid: str, seed: int, wk: float, passive: float, exits: int = 0) -> dict:
    base = {
        "scenario": "ground:140:10",
        "case": "ground",
        "episodes": 1,
        "seeds": [1_000_000],
        "gap_terminations": 0,
        "passive_gap_terminations": 0,
        "speed_kmh": 140.0,
        "wind_speed": 10.0,
        "load": 0.0,
    }
    from agents.benchmark import METRIC_KEYS

    metrics = dict.fromkeys(METRIC_KEYS, 1.0)
    passive_row = {
        **base,
        **metrics,
        "controller": "passive",
        "cabin_vertical_awk": passive,
        "vertical_awk_reduction_pct": 0.0,
        "lateral_awd_reduction_pct": 0.0,
        "band_exits": 0,
    }
    trained = {
        **passive_row,
        "controller": sw.TRAINED,
        "cabin_vertical_awk": wk,
        "vertical_awk_reduction_pct": 100 * (1 - wk / passive),
        "band_exits": exits,
    }
    return {
        "config": cid,
        "params": {"env_kwargs.w_gap": 0.01 if cid.startswith("c00") else 0.1},
        "seed": seed,
        "train_wall_s": 10.0 + seed,
        "rows": [passive_row, trained],
    }


def test_tables_hold_every_configuration_with_intervals_over_seeds(tmp_path: Path) -> None:
    pytest.importorskip("rliable")
    sweep = sw.load_sweep(_write(tmp_path, GOOD.replace("  learning_rate: [1.0e-4, 3.0e-4]\n", "")))
    plan = sw.make_plan(sweep)
    c00, c01 = plan["configs"]
    records = [_record(c00, s, wk, 0.06) for s, wk in enumerate([0.045, 0.048, 0.050])]
    records.append(_record(c01, 0, 0.05, 0.06, exits=1))
    failures = [{"config": c01, "seed": 1, "error": "train.py exited with status 1"}]
    tables = sw.config_tables(plan, records, failures)
    assert [t["config"] for t in tables] == [c00, c01]
    row = tables[0]["rows"][0]
    assert row["seeds"] == 3 and row["wk"] == pytest.approx(0.143 / 3)
    assert row["wk_lo"] < row["wk"] < row["wk_hi"]
    assert row["reduction_lo"] < row["reduction_pct"] < row["reduction_hi"]
    assert row["train_wall_s"] == pytest.approx(11.0)
    # One seed has no interval; a configuration with a failed seed says so.
    assert tables[1]["rows"][0]["reduction_lo"] is None and tables[1]["failures"] == failures
    text = sw.write_results(tmp_path, plan, records, failures, 0, "cmd", 1.0)
    assert f"| {c00} (best) | w_gap=0.01 | 3 | +20.6 [+16.7, +25.0] | 0/3 |" in text
    assert "Failed: seed 1: train.py exited with status 1" in text
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + 2 * 2  # per configuration: the scenario and the mean
    data = json.loads((tmp_path / "results.json").read_text())
    assert len(data["configurations"]) == 2 and len(data["trials"]) == 4
    assert (tmp_path / "reduction.png").stat().st_size > 1000


def test_the_output_folder_must_be_new_or_this_sweep(tmp_path: Path) -> None:
    plan = sw.make_plan(sw.load_sweep(_write(tmp_path, GOOD)))
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(sw.SweepError, match="is not a sweep folder"):
        sw.prepare_out(other, plan)
    out = tmp_path / "out"
    assert sw.prepare_out(out, plan) is False
    assert sw.prepare_out(out, plan) is True  # the same sweep: resumed
    changed = sw.make_plan(sw.load_sweep(_write(tmp_path, GOOD.replace("4096", "2048"))))
    with pytest.raises(sw.SweepError, match="the sweep file changed"):
        sw.prepare_out(out, changed)


# -- real sweeps on Ray Tune -------------------------------------------------------------------


def _sweep_cmd(out: Path) -> list[str]:
    return [sys.executable, "-m", "agents.sweep", "--quick", "--out", str(out), "--cpus", "2"]


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess:
    """Run ``cmd`` in its own session; on a timeout the whole session is killed (Ray, the
    trials' train.py), not just the driver."""
    with subprocess.Popen(
        cmd,
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    ) as proc:
        try:
            stdout, stderr = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            stdout, stderr = proc.communicate()
            pytest.fail(f"{cmd} ran past {timeout} s: {stdout[-3000:]}{stderr[-3000:]}")
    return subprocess.CompletedProcess(cmd, proc.returncode, stdout, stderr)


def _records(out: Path) -> dict[str, tuple[float, str]]:
    return {
        str(p.relative_to(out)): (p.stat().st_mtime, p.read_text())
        for p in out.glob("trials/*/*/result.json")
    }


def _processes_naming(path: Path) -> list[str]:
    """Command lines of the running processes that name ``path`` (Linux: /proc)."""
    found = []
    for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
        try:
            text = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if str(path) in text:
            found.append(text)
    return found


@pytest.mark.slow
def test_quick_sweep_prints_the_table_with_intervals(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "quick"
    # About 2.5 minutes on the 2-core machine (under 5 minutes is the aim).
    proc = _run(_sweep_cmd(out), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "[sweep] finished c00_w_gap-0.01 seed 0" in proc.stdout
    for cid in ("c00_w_gap-0.01", "c01_w_gap-0.1"):
        assert f"| {cid}" in proc.stdout
    assert "| ground:140:10 | 0.0" in proc.stdout and " [+" in proc.stdout
    assert len(_records(out)) == 4
    for name in ("results.md", "results.csv", "results.json", "reduction.png", "sweep.json"):
        assert (out / name).is_file(), name
    import yaml

    for seed in (0, 1):
        cfg = yaml.safe_load((out / f"trials/c01_w_gap-0.1/seed{seed}/run/config.yml").read_text())
        assert cfg["seed"] == seed and cfg["threads"] == 1 and cfg["env_kwargs"]["w_gap"] == 0.1
        assert cfg["total_timesteps"] == 2048
    tables = json.loads((out / "results.json").read_text())["configurations"]
    assert [len(t["seeds_finished"]) for t in tables] == [2, 2]
    assert all(math.isfinite(t["summary"]["reduction_lo"]) for t in tables)


@pytest.mark.slow
def test_an_interrupted_sweep_resumes_without_rerunning_finished_trials(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "resume"
    # Ctrl-C in a terminal signals the whole foreground process group: so does this.
    log = tmp_path / "first.log"
    with open(log, "w") as fh:
        proc = subprocess.Popen(
            _sweep_cmd(out),
            cwd=ROOT,
            env=ENV,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    try:
        deadline = time.monotonic() + 480
        while not _records(out) and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
        assert _records(out), f"no trial finished: {log.read_text()[-3000:]}"
        os.killpg(proc.pid, signal.SIGINT)
        proc.wait(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    first = log.read_text()
    assert proc.returncode == 130, first[-3000:]
    assert "Unfinished:" in first
    done = _records(out)
    assert 1 <= len(done) < 4
    # No training of the sweep outlives it.
    time.sleep(2)
    assert not _processes_naming(out)

    again = _run(_sweep_cmd(out), timeout=600)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert "resuming" in again.stdout
    after = _records(out)
    assert len(after) == 4
    for name, (mtime, text) in done.items():
        assert after[name] == (mtime, text), f"{name} was run again"
    tables = json.loads((out / "results.json").read_text())["configurations"]
    assert [len(t["seeds_finished"]) for t in tables] == [2, 2]
