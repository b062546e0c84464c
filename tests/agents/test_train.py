"""train.py end to end through a subprocess, for each algorithm; its checks and signals."""

from __future__ import annotations

import contextlib
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents import training
from agents.training import TrainingInterrupted, _Signals, trainer
from maglev_env.fileio import MARKER, read_marker, write_marker
from train import main as train_main

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--total-timesteps", "300", "--n-envs", "2", "--no-benchmark", "--no-progress"]


def _train(out: Path, *extra: str, timeout: float = 240) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "train.py", *SHORT, "--out", str(out), *extra]
    return subprocess.run(
        cmd, cwd=ROOT, capture_output=True, text=True, timeout=timeout, check=False
    )


def _fake_run(path: Path) -> Path:
    """A run folder as train.py marks it, with a file to tell whether it was replaced."""
    path.mkdir(parents=True)
    write_marker(path, "run", tool="train.py")
    (path / "config.yml").write_text("algo: ppo\n")
    (path / "old_model.zip").write_bytes(b"old run")
    return path


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def _main(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = train_main([*SHORT, *argv])
    return code, capsys.readouterr().err


# SAC and TQC are slow-marked: TD3 covers the off-policy path (and two threads) in the default
# run, whose time in a fresh clone (the kernels compiled from scratch) is near its budget.
@pytest.mark.parametrize(
    "algo",
    [
        "ppo",
        pytest.param("sac", marks=pytest.mark.slow),
        "td3",
        pytest.param("tqc", marks=pytest.mark.slow),
        "sbx_sac",
    ],
)
def test_train_writes_the_run_folder(tmp_path: Path, algo: str) -> None:
    extra = {"tqc": "sb3_contrib", "sbx_sac": "sbx"}
    if algo in extra:  # the algos extra
        pytest.importorskip(extra[algo])
    out = tmp_path / algo
    # 2 threads where they cost nothing: 300 steps of TD3 do no gradient step.
    threads = 2 if algo == "td3" else 1
    env_kwargs = '{"wind_speed": 10}'
    done = _train(
        out, "--algo", algo, "--seed", "3", "--env-kwargs", env_kwargs, "--threads", str(threads)
    )
    assert done.returncode == 0, done.stderr[-2000:]
    for name in (
        "config.yml",
        "final_model.zip",
        "vecnormalize.pkl",
        "vecnormalize.npz",
        "monitor.csv",
        "learning_curve.png",
        "training.json",
    ):
        assert (out / name).is_file(), name
    assert any((out / "tb").iterdir())
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["algo"] == algo and cfg["seed"] == 3 and cfg["env_kwargs"]["wind_speed"] == 10
    assert cfg["eval_env_kwargs"]["wind_speed"] == 10
    assert "train.py" in cfg["command"] and cfg["versions"]["torch"].startswith("2.13")
    marker = read_marker(out)
    assert marker is not None and marker["kind"] == "run"
    assert not [p for p in out.rglob("*") if ".tmp" in p.name or ".partial" in p.name]
    # --threads: torch's count, and numba's bounded by its pool (NUMBA_NUM_THREADS).
    assert cfg["threads"] == threads and cfg["thread_counts"]["torch"] == threads
    try:
        import numba
    except ImportError:
        assert cfg["thread_counts"]["numba"] is None
    else:
        assert cfg["thread_counts"]["numba"] == min(threads, numba.config.NUMBA_NUM_THREADS)
    if algo == "sbx_sac":
        assert cfg["thread_counts"]["xla"] == threads and "jax" in cfg["versions"]
    # The benchmark and the controllers load the model, its algorithm told by the file (in a
    # child process: JAX started here would make every later fork of the tests unsafe).
    code = (
        "import sys; from agents.controllers import SB3Controller; "
        "c = SB3Controller(sys.argv[1] + '/final_model.zip', sys.argv[1] + '/vecnormalize.npz'); "
        "print(type(c.model).__module__.split('.')[0], type(c.model).__name__)"
    )
    child = subprocess.run(
        [sys.executable, "-c", code, str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    assert child.returncode == 0, child.stderr[-2000:]
    expected = {"tqc": "sb3_contrib TQC", "sbx_sac": "sbx SAC"}
    assert child.stdout.split("\n")[-2] == expected.get(algo, f"stable_baselines3 {algo.upper()}")


def test_saved_model_reloads_and_acts_the_same(tmp_path: Path) -> None:
    from agents.controllers import SB3Controller
    from maglev_env.envs import MaglevBridgeEnv

    out = tmp_path / "ppo"
    assert _train(out).returncode == 0
    a = SB3Controller(out / "final_model.zip", out / "vecnormalize.pkl")
    b = SB3Controller(out / "final_model.zip", out / "vecnormalize.npz")
    # The plain-array statistics are those of the pickle.
    with open(out / "vecnormalize.pkl", "rb") as fh:
        import pickle

        vn = pickle.load(fh)
    np.testing.assert_array_equal(b.obs_mean, vn.obs_rms.mean)
    np.testing.assert_array_equal(b.obs_var, vn.obs_rms.var)
    assert (b.clip_obs, b.epsilon) == (vn.clip_obs, vn.epsilon)
    env = MaglevBridgeEnv()
    obs, _ = env.reset(seed=1_000_000)
    for _ in range(20):
        act_a, act_b = a.act(obs), b.act(obs)
        np.testing.assert_array_equal(act_a, act_b)
        obs, *_ = env.step(act_a)


def test_refuses_to_overwrite_a_run_folder(tmp_path: Path) -> None:
    out = tmp_path / "run"
    out.mkdir()
    (out / "keep.txt").write_text("user data")
    done = _train(out)
    assert done.returncode == 2 and "--overwrite" in done.stderr
    assert (out / "keep.txt").read_text() == "user data"


def test_bad_arguments_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, err = _main(capsys, "--out", str(tmp_path / "x"), "--env-kwargs", "[1, 2]")
    assert code == 2 and "JSON object" in err
    code, err = _main(capsys, "--out", str(tmp_path / "y"), "--env-kwargs", '{"wind_speed": 99}')
    assert code == 2 and "wind_speed" in err and err.count("\n") == 1, err
    assert not any(tmp_path.iterdir())  # checked before anything was written


def test_overwrite_checks_every_argument_before_touching_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = _fake_run(tmp_path / "run")
    before = _snapshot(run)
    bad_file = tmp_path / "bad.yml"
    cases: list[tuple[list[str], str]] = [
        (["--env-kwargs", '{"load": 5}'], "load"),
        (["--env-kwargs", '{"wind_speeed": 5}'], "wind_speeed"),
        (["--algo", "sac", "--env-kwargs", '{"history": 0}'], "history"),
        (["--config", str(tmp_path / "missing.yml")], "does not exist"),
        (["--config", str(bad_file)], "bad.yml"),
        (["--threads", "0"], "--threads"),
        (["--n-envs", "0"], "--n-envs"),
    ]
    bad_file.write_text("MaglevBridge-v1: {n_envs: [\n")
    for extra, needle in cases:
        code, err = _main(capsys, "--out", str(run), "--overwrite", *extra)
        assert code == 2 and needle in err and err.count("\n") == 1, (extra, err)
        assert _snapshot(run) == before, extra
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yml", "run"]


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("MaglevBridge-v1: {n_envs: [\n", "not valid YAML"),
        ("MaglevBridge-v1: 5\n", "must be a mapping"),
        ("- 1\n- 2\n", "must map environment ids"),
        ("MaglevBridge-v1: {learning_rat: 0.001}\n", "learning_rat"),
        ("MaglevBridge-v1: {n_eval_episodes: two}\n", "n_eval_episodes"),
        ("MaglevBridge-v1: {normalize: {norm_obs: true, clip: 3}}\n", "clip"),
        ("MaglevBridge-v1: {normalize: {clip_reward: 1.0e6}}\n", "normalize.clip_reward"),
        ("MaglevBridge-v1: {normalize: {norm_reward: 1}}\n", "normalize.norm_reward"),
        ("MaglevBridge-v1: {normalize: {gamma: 1.5}}\n", "normalize.gamma"),
        ("MaglevBridge-v1: {action_noise: {sigma: 0.1}}\n", "action_noise"),
        ("MaglevBridge-v1: {env_kwargs: [1]}\n", "env_kwargs"),
        ("MaglevBridge-v1: {eval_env_kwargs: {speed_kmh: 0}}\n", "speed_kmh"),
        ("MaglevBridge-v1: {policy_kwargs: {net_arc: [8]}}\n", "net_arc"),
        ("MaglevBridge-v1: {base: skyhok}\n", "skyhok"),
        ("MaglevBridge-v1: {shield: {band: [0.9, 0.2]}}\n", "shield: shield band must be"),
        ("MaglevBridge-v1: {env_kwargs: {shield: lqg}}\n", "['shield'] cannot be set as env"),
        ("MaglevBridge-v1: {balance_wind_bin_ms: 0}\n", "balance_wind_bin_ms must be null"),
        *(
            (f"MaglevBridge-v1: {{total_timesteps: 300, stages: {stages}}}\n", needle)
            for stages, needle in [
                ("[]", "stages must be a non-empty list"),
                ("[{timesteps: 0}]", "stages[0].timesteps"),
                ("[{timesteps: 10, wind: 1}]", "stages[0] takes timesteps, env_kwargs and env_id"),
                ("[{timesteps: 10, env_id: MaglevRail-v1}]", "stages[0].env_id must be one of"),
                ("[{timesteps: 10, env_id: MaglevGround-v0}]", "stages[0].env_id MaglevGround-v0"),
                ("[{timesteps: 10, env_kwargs: {wind_speed: 99}}]", "stages[0].env_kwargs"),
                ("[{timesteps: 500}]", "total_timesteps must be > 500"),
            ]
        ),
    ],
)
def test_bad_hyperparameter_files_give_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, needle: str
) -> None:
    config = tmp_path / "hp.yml"
    config.write_text(text)
    out = tmp_path / "run"
    code, err = _main(capsys, "--config", str(config), "--out", str(out))
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert "Traceback" not in err
    assert not out.exists()  # nothing blocks the rerun


def test_overwrite_refuses_what_is_not_one_run_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    runs = tmp_path / "runs"
    _fake_run(runs / "a")
    _fake_run(runs / "b")
    user = tmp_path / "user"
    user.mkdir()
    (user / "thesis.tex").write_text("years of work")
    (tmp_path / "file.txt").write_text("a file")
    before = _snapshot(tmp_path)
    cases = [
        (runs, "holds other output folders"),
        (user, "no marker"),
        (tmp_path / "file.txt", "is a file"),
        (tmp_path / "file.txt" / "run", "not a folder"),
    ]
    for out, needle in cases:
        code, err = _main(capsys, "--out", str(out), "--overwrite")
        assert code == 2 and needle in err and err.count("\n") == 1, (out, err)
    monkeypatch.chdir(runs / "a")
    for out_text in (".", "..", str(tmp_path)):
        code, err = _main(capsys, "--out", out_text, "--overwrite")
        assert code == 2 and "current folder" in err, err
    assert _snapshot(tmp_path) == before


def test_overwrite_replaces_a_run_only_when_the_new_one_is_done(tmp_path: Path) -> None:
    run = _fake_run(tmp_path / "run")
    done = _train(run, "--overwrite")
    assert done.returncode == 0, done.stderr[-2000:]
    assert "replaces" in done.stderr  # trained beside it
    assert not (run / "old_model.zip").exists() and (run / "final_model.zip").is_file()
    assert (run / MARKER).is_file()
    assert [p.name for p in tmp_path.iterdir()] == ["run"]  # no temporary folder left


def test_a_failing_run_leaves_the_previous_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    from stable_baselines3 import PPO

    def boom(self: object, *args: object, **kwargs: object) -> None:
        raise RuntimeError("diverged")

    monkeypatch.setattr(PPO, "learn", boom)
    monkeypatch.setattr(trainer, "set_threads", lambda n: {})  # leave this process's threads
    run = _fake_run(tmp_path / "run")
    before = _snapshot(run)
    with pytest.raises(RuntimeError, match="diverged"):
        train_main([*SHORT, "--out", str(run), "--overwrite"])
    assert _snapshot(run) == before
    kept = [p for p in tmp_path.iterdir() if p.name != "run"]
    assert len(kept) == 1 and kept[0].name.startswith(".run.partial-")
    assert "unfinished run is kept" in capsys.readouterr().err


@pytest.fixture
def python_signals() -> Iterator[None]:
    """SIGINT and SIGTERM as in a process started from a terminal, whatever pytest inherited."""
    old = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)


def test_signals_stop_then_are_ignored_until_saved(python_signals: None) -> None:
    with _Signals() as signals:
        with pytest.raises(TrainingInterrupted) as info:  # setting up: stop at once
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        assert info.value.exit_code == 130
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with _Signals() as signals:
        signals.defer()  # training: recorded, never raised
        for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGTERM):
            os.kill(os.getpid(), sig)
            time.sleep(0.01)
        assert signals.received == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    # A signal ignored when the process started stays ignored.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with _Signals() as signals:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        assert signals.received is None


def _default_signals() -> None:
    # In the child, before exec: SIGINT and SIGTERM at their defaults, whatever this process
    # inherited (a shell's background job ignores SIGINT, and Python then installs no handler).
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


@dataclass
class _Child:
    proc: subprocess.Popen[str]
    out: Path
    lines: queue.Queue[str]

    def stderr(self, wait: float) -> str:
        seen = []
        with contextlib.suppress(queue.Empty):
            while True:
                seen.append(self.lines.get(timeout=wait))
        return "".join(seen)


@pytest.fixture
def training_child(tmp_path: Path) -> Iterator[_Child]:
    """train.py for 10M steps in a new session; killed, with its group, whatever happens."""
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "train.py", *SHORT, "--out", str(out)]
    cmd[cmd.index("300")] = "10000000"
    proc = subprocess.Popen(
        cmd,
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_signals,
        start_new_session=True,
    )
    lines: queue.Queue[str] = queue.Queue()
    stream = proc.stderr
    assert stream is not None
    reader = threading.Thread(target=lambda: [lines.put(x) for x in stream], daemon=True)
    reader.start()
    try:
        yield _Child(proc, out, lines)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        reader.join(timeout=10)


def _interrupt(child: _Child, sig: int, n: int) -> str:
    """Wait until training has started, send ``sig`` ``n`` times 3 ms apart; its stderr."""
    deadline = time.monotonic() + 120
    seen = ""
    while "\ntraining " not in "\n" + seen:
        assert time.monotonic() < deadline and child.proc.poll() is None, seen[-2000:]
        seen += child.stderr(wait=0.5)
    time.sleep(1.0)  # inside model.learn
    for _ in range(n):
        child.proc.send_signal(sig)
        time.sleep(0.003)
    child.proc.wait(timeout=120)
    return seen + child.stderr(wait=2)


def _check_saved(out: Path) -> None:
    from stable_baselines3 import PPO

    from agents.controllers import ObsNormaliser

    model = out / "interrupted_model.zip"
    assert model.is_file() and model.stat().st_size > 0
    PPO.load(model, device="cpu")
    assert (out / "vecnormalize.pkl").stat().st_size > 0
    ObsNormaliser.load(out / "vecnormalize.npz")
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    summary = json.loads((out / "training.json").read_text())
    assert summary["final_model"] == "interrupted_model"


def test_ctrl_c_saves_the_model_so_far(training_child: _Child) -> None:
    # Two Ctrl-C 3 ms apart: the second must not cut the save short.
    err = _interrupt(training_child, signal.SIGINT, 2)
    assert training_child.proc.returncode == 130, err[-2000:]
    _check_saved(training_child.out)
    summary = json.loads((training_child.out / "training.json").read_text())
    assert summary["interrupted_by"] == "SIGINT" and "no benchmark" in err


def test_sigterm_saves_the_model_so_far(training_child: _Child) -> None:
    err = _interrupt(training_child, signal.SIGTERM, 1)
    assert training_child.proc.returncode == 143, err[-2000:]
    _check_saved(training_child.out)
    summary = json.loads((training_child.out / "training.json").read_text())
    assert summary["interrupted_by"] == "SIGTERM"


def test_config_records_the_registered_arguments_of_the_version() -> None:
    from agents.training import TrainArgs, resolve

    old = resolve(TrainArgs(algo="sac", env_id="MaglevGround-v0"))
    new = resolve(TrainArgs(algo="sac", env_id="MaglevGround-v1"))
    assert (old["env_kwargs"]["w_gap"], old["env_kwargs"]["w_effort"]) == (0.5, 0.05)
    assert "w_gap" not in new["env_kwargs"]  # the current TaskConfig defaults apply
    assert new["env_id"] == "MaglevGround-v1"


def test_config_records_the_shield_in_its_plain_form() -> None:
    from agents.training import TrainArgs, _pipeline_kwargs, resolve

    plain = resolve(TrainArgs(algo="ppo", env_id="MaglevGround-v1"))
    assert plain["shield"] is None
    cfg = resolve(
        TrainArgs(algo="ppo", env_id="MaglevGround-v1", overrides={"shield": {"tau_s": 1}})
    )
    assert cfg["shield"] == {"guard": "lqg", "band": [0.6, 0.9], "tau_s": 1.0}
    assert yaml.safe_load(yaml.safe_dump(cfg["shield"])) == cfg["shield"]
    assert _pipeline_kwargs(cfg)["shield"] == cfg["shield"]


def test_stages_train_on_each_stage_s_environment_in_turn(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "hp.yml"
    config.write_text(
        "MaglevGround-v1:\n"
        "  n_envs: 2\n  total_timesteps: 96\n  n_steps: 16\n  batch_size: 32\n  n_epochs: 1\n"
        "  normalize: {norm_obs: true, norm_reward: true}\n"
        "  env_kwargs: {wind_speed: 15.0, observation: estimate}\n"
        "  eval_freq: 1000\n"
        "  stages: [{timesteps: 32, env_kwargs: {wind_speed: 0.0}},"
        " {timesteps: 32, env_kwargs: {wind_speed: 5.0}}]\n"
    )
    # Every reset of a training vehicle, with the vec env it belongs to, in the order it came.
    from agents.training.sb3_vec_env import MaglevSB3VecEnv

    resets: list[tuple[MaglevSB3VecEnv, float]] = []  # the envs held: ids stay unique

    reset_member = MaglevSB3VecEnv._reset_member

    def spy(self: MaglevSB3VecEnv, i: int) -> np.ndarray:
        obs = reset_member(self, i)
        if self.reseed is None:  # training vehicles (evaluation reseeds)
            resets.append((self, self.reset_infos[i]["wind_speed"]))
        return obs

    monkeypatch.setattr(MaglevSB3VecEnv, "_reset_member", spy)
    out = tmp_path / "run"
    code, err = _main(
        capsys, "--config", str(config), "--env-id", "MaglevGround-v1", "--out", str(out)
    )
    assert code == 0, err
    assert err.count("Ctrl-C stops and saves") == 1, err  # said once, not per stage
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert [st["env_kwargs"]["wind_speed"] for st in cfg["stages"]] == [0.0, 5.0]
    # The entry's other arguments hold in the stages (stage arguments are set over them).
    assert all(st["env_kwargs"]["observation"] == "estimate" for st in cfg["stages"])
    # Three vec envs, learnt on in turn: calm, 5 m/s, then the entry's 15 m/s.
    winds: dict[int, set[float]] = {}
    order: list[int] = []
    for env, wind in resets:
        winds.setdefault(id(env), set()).add(wind)
        if id(env) not in order:
            order.append(id(env))
    assert [winds[e] for e in order] == [{0.0}, {5.0}, {15.0}]
    assert json.loads((out / "training.json").read_text())["timesteps"] >= 96
    # The normaliser carries over: its count is that of every stage's steps.
    stats = np.load(out / "vecnormalize.npz")
    assert float(stats["count"]) >= 96


def test_a_stage_can_ride_the_other_route(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    config = tmp_path / "hp.yml"
    config.write_text(
        "MaglevBridge-v1:\n"
        "  n_envs: 2\n  total_timesteps: 64\n  n_steps: 16\n  batch_size: 32\n  n_epochs: 1\n"
        "  normalize: {norm_obs: true, norm_reward: true}\n"
        "  env_kwargs: {observation: estimate}\n  eval_freq: 1000\n"
        "  stages: [{timesteps: 32, env_id: MaglevGround-v1}]\n"
    )
    from agents.training.sb3_vec_env import MaglevSB3VecEnv

    routes: list[bool] = []  # the route of each training vec env, in the order they step
    step_wait = MaglevSB3VecEnv.step_wait

    def spy(self: MaglevSB3VecEnv) -> Any:
        on_bridge = bool(self.task.config.on_bridge)
        if self.reseed is None and (not routes or routes[-1] != on_bridge):
            routes.append(on_bridge)
        return step_wait(self)

    monkeypatch.setattr(MaglevSB3VecEnv, "step_wait", spy)
    out = tmp_path / "run"
    code, err = _main(
        capsys, "--config", str(config), "--env-id", "MaglevBridge-v1", "--out", str(out)
    )
    assert code == 0, err
    assert routes == [False, True]  # the rigid guideway first, then the bridge
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["stages"][0]["env_id"] == "MaglevGround-v1"


def test_set_applies_over_the_file_entry_and_is_recorded(tmp_path: Path) -> None:
    out = tmp_path / "run"
    sets = [
        "--set",
        "learning_rate=3e-4",  # YAML 1.1 would read 3e-4 as a string
        "--set",
        "policy_kwargs.net_arch.pi=[16, 16]",
        "--set",
        "env_kwargs.w_gap=0.05",
        "--set",
        "n_eval_episodes=1",
    ]
    done = _train(out, *sets)
    assert done.returncode == 0, done.stderr[-2000:]
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["set"] == {
        "learning_rate": 3e-4,
        "policy_kwargs.net_arch.pi": [16, 16],
        "env_kwargs.w_gap": 0.05,
        "n_eval_episodes": 1,
    }
    hp = cfg["hyperparams"]
    assert hp["learning_rate"] == 3e-4
    # A dotted key changes that value only: the rest of the file's mapping stays.
    assert hp["policy_kwargs"] == {
        "log_std_init": -2.0,
        "net_arch": {"pi": [16, 16], "vf": [128, 128]},
    }
    assert cfg["env_kwargs"]["w_gap"] == 0.05 and cfg["env_kwargs"]["speed_kmh"] == [80.0, 120.0]
    assert cfg["n_eval_episodes"] == 1
    # What was trained is what was set.
    from stable_baselines3 import PPO

    model = PPO.load(out / "final_model.zip", device="cpu")
    widths = [
        m.out_features for m in model.policy.mlp_extractor.policy_net if hasattr(m, "out_features")
    ]
    assert widths == [16, 16]
    assert model.learning_rate == 3e-4


@pytest.mark.parametrize(
    ("sets", "needle"),
    [
        (["learnin_rate=0.1"], "--set learnin_rate: unknown PPO hyperparameter(s)"),
        (["learning_rate"], "--set takes KEY=VALUE"),
        (["policy_kwargs..x=1"], "--set takes KEY=VALUE"),
        (["n_epochs=[1,"], "--set n_epochs: the value '[1,' is not YAML"),
        (["policy_kwargs.net_arch.pi.x=1"], "policy_kwargs.net_arch.pi is [128, 128]"),
        (["n_eval_episodes=two"], "n_eval_episodes must be an integer >= 1"),
        (["env_kwargs.wind_speed=99"], "wind_speed"),
        (["noise_std=0.1"], "action_noise applies to the off-policy algorithms"),
        (["batch_size=1"], "with --set: the PPO hyperparameters are not accepted"),
    ],
)
def test_a_bad_set_gives_one_line_before_anything_is_written(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], sets: list[str], needle: str
) -> None:
    out = tmp_path / "run"
    argv = [arg for item in sets for arg in ("--set", item)]
    code, err = _main(capsys, "--out", str(out), *argv)
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert not out.exists()


def test_set_values_read_back_as_given() -> None:
    from agents.training import format_override, parse_overrides

    values = [1e-5, 3, -2.5e-3, None, True, "skyhook", "1e-4", "a: b", [64, 64], {"pi": [8]}, []]
    for value in values:
        arg = format_override("k", value)
        assert parse_overrides([arg]) == {"k": value}, arg
    # The last of a key given twice holds, applied where it stands.
    assert list(parse_overrides(["a=1", "b=2", "a=3"]).items()) == [("b", 2), ("a", 3)]


def test_hyperparameter_files_take_the_zoo_names(tmp_path: Path) -> None:
    from agents.training import load_hyperparams

    config = tmp_path / "hp.yml"
    config.write_text(
        "MaglevGround-v1: {n_timesteps: 500, noise_type: normal, noise_std: 0.2}\n"
        "train.py:\n  MaglevGround-v1: {eval_freq: 100, base: skyhook}\n"
    )
    entry = load_hyperparams("td3", "MaglevGround-v1", config)
    assert entry == {
        "total_timesteps": 500,
        "action_noise": {"type": "normal", "sigma": 0.2},
        "eval_freq": 100,
        "base": "skyhook",
    }
    for text, needle in [
        ("MaglevGround-v1: {n_timesteps: 5, total_timesteps: 5}\n", "not both"),
        (
            "MaglevGround-v1: {noise_std: 0.1, action_noise: {sigma: 0.1}}\n",
            "or action_noise, not both",
        ),
        (
            "MaglevGround-v1: {eval_freq: 5}\ntrain.py: {MaglevGround-v1: {eval_freq: 6}}\n",
            "['eval_freq'] set both in MaglevGround-v1 and in train.py.MaglevGround-v1",
        ),
        ("MaglevGround-v1: {}\ntrain.py: [1]\n", "train.py must map environment ids"),
    ]:
        config.write_text(text)
        with pytest.raises(ValueError, match=None) as info:
            load_hyperparams("td3", "MaglevGround-v1", config)
        assert needle in str(info.value), text


def test_the_committed_files_resolve_for_every_environment() -> None:
    from agents.training import ALGOS, ENV_IDS, TrainArgs, resolve

    for algo in ALGOS:
        path = training.HYPERPARAMS_DIR / f"{algo}.yml"
        entries = [e for e in yaml.safe_load(path.read_text()) if e in ENV_IDS]
        # Every algorithm has an entry for train.py's default environment.
        assert "MaglevBridge-v1" in entries, algo
        if algo == "sbx_sac":
            continue  # not here: JAX in the test process (see above); its run is tested
        if algo == "tqc":
            pytest.importorskip("sb3_contrib")
        for env_id in entries:
            cfg = resolve(TrainArgs(algo=algo, env_id=env_id))
            assert cfg["total_timesteps"] >= 1 and cfg["eval_freq"] >= 1, (algo, env_id)


def test_sb3_reads_the_training_episodes(tmp_path: Path) -> None:
    from stable_baselines3.common.monitor import load_results

    # A narrow gap band ends the crossings within a few steps: many episodes in a short run,
    # over two curriculum stages and the last one.
    config = tmp_path / "hp.yml"
    config.write_text(
        "MaglevGround-v1:\n"
        "  n_envs: 2\n  n_timesteps: 192\n  n_steps: 32\n  batch_size: 32\n  n_epochs: 1\n"
        "  normalize: {norm_obs: true, norm_reward: true}\n"
        "  env_kwargs: {gap_limit_m: 0.0002, wind_speed: 20.0}\n"
        "train.py:\n"
        "  MaglevGround-v1:\n"
        "    eval_freq: 1000\n"
        "    stages: [{timesteps: 64, env_kwargs: {wind_speed: 0.0}}]\n"
    )
    out = tmp_path / "run"
    done = _train(out, "--config", str(config), "--env-id", "MaglevGround-v1", "--n-envs", "2")
    assert done.returncode == 0, done.stderr[-2000:]
    (header, columns) = (out / "monitor.csv").read_text().splitlines()[:2]
    assert header.startswith("#{") and '"env_id": "MaglevGround-v1"' in header
    assert columns == "r,l,t"
    episodes = load_results(str(out))
    steps = json.loads((out / "training.json").read_text())["timesteps"]
    assert len(episodes) >= 4 and 0 < episodes["l"].sum() <= steps
    assert np.isfinite(episodes["r"]).all() and (episodes["t"] >= 0).all()
    # One file for the stages and the rest: the episodes run up to the last step.
    assert len(list(out.glob("*monitor.csv"))) == 1
    assert episodes["l"].sum() > steps - 2 * episodes["l"].max()
    assert (out / "learning_curve.png").stat().st_size > 0
