"""Training of Stable-Baselines3 agents on the maglev environments (the logic behind train.py).

A run folder holds everything needed to reuse and to reproduce the run:

- ``config.yml``: the resolved configuration (command line, algorithm, environment id and
  arguments, hyperparameters, seed, package versions);
- ``tb/``: tensorboard logs; ``monitor.csv``: every training episode (VecMonitor);
- ``checkpoints/``: periodic model checkpoints;
- ``best_model.zip``: the best model by periodic evaluation on held-out seeds (the same
  crossings at every evaluation), and
  ``evaluations.npz``: the evaluation history;
- ``final_model.zip`` (or ``interrupted_model.zip`` after Ctrl-C) and ``vecnormalize.pkl``, the
  observation normaliser to use with any of the models;
- ``learning_curve.png``: training episode returns and evaluation returns against steps.

Seeds: the training vehicles are seeded ``seed + i``; evaluation uses ``seed + 10_000``; the
benchmark (agents.benchmark) uses seeds from 1_000_000, never used here.
"""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from .residual import check_residual
from .sb3_vec_env import MaglevSB3VecEnv

ALGOS = ("ppo", "sac", "td3")
ENV_IDS = ("MaglevBridge-v0", "MaglevGround-v0")
HYPERPARAMS_DIR = Path(__file__).parent / "hyperparams"
EVAL_SEED_OFFSET = 10_000

# Keys of a hyperparameter entry that configure the run rather than the algorithm.
RUN_KEYS = (
    "n_envs",
    "total_timesteps",
    "normalize",
    "env_kwargs",
    "eval_env_kwargs",
    "eval_freq",
    "n_eval_episodes",
    "checkpoint_freq",
    "action_noise",
    "base",
    "residual_scale",
)


@dataclass
class TrainArgs:
    """Arguments of train.py (see ``python train.py --help``)."""

    algo: str = "ppo"
    env_id: str = "MaglevBridge-v0"
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    total_timesteps: int | None = None
    n_envs: int | None = None
    seed: int = 0
    config: Path | None = None
    out: Path | None = None
    overwrite: bool = False
    progress_bar: bool = True
    verbose: int = 0


def load_hyperparams(algo: str, env_id: str, path: Path | None = None) -> dict[str, Any]:
    """The hyperparameter entry of ``env_id`` in ``path`` (default agents/hyperparams/ALGO.yml)."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    path = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo}.yml"
    if not path.is_file():
        raise FileNotFoundError(f"hyperparameter file {path} does not exist")
    data = yaml.safe_load(path.read_text()) or {}
    if env_id not in data:
        raise ValueError(f"{path} has no entry for {env_id!r} (entries: {sorted(data)})")
    return dict(data[env_id])


def make_vec_env(
    env_id: str,
    env_kwargs: dict[str, Any],
    n_envs: int,
    seed: int,
    normalize: dict[str, Any] | None,
    training: bool = True,
    base: str | None = None,
    residual_scale: float = 1.0,
):
    """MaglevSB3VecEnv -> VecMonitor -> VecNormalize (if ``normalize``).

    ``base``: the agent learns a residual on this controller (agents.residual).
    """
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    if env_id not in ENV_IDS:
        raise ValueError(f"env_id must be one of {ENV_IDS}, got {env_id!r}")
    venv = MaglevSB3VecEnv(
        num_envs=n_envs,
        on_bridge=env_id == "MaglevBridge-v0",
        base=base,
        residual_scale=residual_scale,
        reseed=None if training else seed,
        **_ranges(env_kwargs),
    )
    venv.seed(seed)
    venv = VecMonitor(venv)
    if normalize:
        venv = VecNormalize(venv, training=training, **normalize)
    return venv


def _ranges(kwargs: dict[str, Any]) -> dict[str, Any]:
    # YAML and JSON give lists; the environment takes (low, high) tuples.
    return {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}


def resolve(args: TrainArgs) -> dict[str, Any]:
    """The full configuration of a run (what config.yml records)."""
    hp = load_hyperparams(args.algo, args.env_id, args.config)
    run = {k: hp.pop(k) for k in RUN_KEYS if k in hp}
    env_kwargs = {**run.get("env_kwargs", {}), **args.env_kwargs}
    eval_kwargs = {**env_kwargs, **run.get("eval_env_kwargs", {})}
    for key in ("speed_kmh", "wind_speed", "load"):
        if key in args.env_kwargs:  # a scenario the user fixed applies to evaluation too
            eval_kwargs[key] = args.env_kwargs[key]
    n_envs = args.n_envs or int(run.get("n_envs", 4))
    total = args.total_timesteps or int(run.get("total_timesteps", 100_000))
    if n_envs < 1 or total < 1:
        raise ValueError("n_envs and total_timesteps must be >= 1")
    base = run.get("base")
    residual_scale = float(run.get("residual_scale", 1.0))
    check_residual(base, residual_scale)
    return {
        "algo": args.algo,
        "env_id": args.env_id,
        "seed": args.seed,
        "n_envs": n_envs,
        "total_timesteps": total,
        "env_kwargs": env_kwargs,
        "eval_env_kwargs": eval_kwargs,
        "normalize": run.get("normalize"),
        "eval_freq": int(run.get("eval_freq", 50_000)),
        "n_eval_episodes": int(run.get("n_eval_episodes", 2)),
        "checkpoint_freq": int(run.get("checkpoint_freq", run.get("eval_freq", 50_000))),
        "action_noise": run.get("action_noise"),
        "base": base,
        "residual_scale": residual_scale,
        "hyperparams": hp,
        "hyperparams_file": _shown(Path(args.config or HYPERPARAMS_DIR / f"{args.algo}.yml")),
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
        "versions": _versions(),
    }


def _shown(path: Path) -> str:
    """``path`` relative to the repository when inside it (what another checkout would use)."""
    root = HYPERPARAMS_DIR.parents[1]
    try:
        return str(path.resolve().relative_to(root))
    except ValueError:
        return str(path)


def _versions() -> dict[str, str]:
    import gymnasium
    import stable_baselines3
    import torch

    import maglev_env

    return {
        "python": platform.python_version(),
        "maglev_env": str(maglev_env.__version__),
        "stable_baselines3": str(stable_baselines3.__version__),
        "torch": str(torch.__version__),
        "gymnasium": str(gymnasium.__version__),
        "numpy": str(np.__version__),
    }


def default_out(algo: str, env_id: str, seed: int) -> Path:
    return Path("runs") / f"{algo}_{env_id.split('-')[0].lower()}_seed{seed}"


def prepare_out(out: Path, overwrite: bool) -> None:
    """Create the run folder; refuse to reuse a non-empty one unless ``overwrite``."""
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise FileExistsError(
                f"run folder {out} exists and is not empty; pass --overwrite to replace it"
            )
        import shutil

        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def train(args: TrainArgs) -> Path:
    """Train, save everything in the run folder (see the module docstring), return the folder."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.noise import NormalActionNoise

    cfg = resolve(args)
    out = Path(args.out) if args.out is not None else default_out(args.algo, args.env_id, args.seed)
    prepare_out(out, args.overwrite)
    (out / "config.yml").write_text(yaml.safe_dump(_plain(cfg), sort_keys=False))
    torch.set_num_threads(1)  # the physics batch and the small networks share two cores

    residual = {"base": cfg["base"], "residual_scale": cfg["residual_scale"]}
    venv = make_vec_env(
        cfg["env_id"], cfg["env_kwargs"], cfg["n_envs"], cfg["seed"], cfg["normalize"], **residual
    )
    eval_env = make_vec_env(
        cfg["env_id"],
        cfg["eval_env_kwargs"],
        1,
        cfg["seed"] + EVAL_SEED_OFFSET,
        cfg["normalize"],
        training=False,
        **residual,
    )
    if cfg["normalize"]:
        eval_env.norm_reward = False

    classes = {"ppo": PPO, "sac": SAC, "td3": TD3}
    hp = dict(cfg["hyperparams"])
    policy = hp.pop("policy", "MlpPolicy")
    if cfg["action_noise"]:
        sigma = float(cfg["action_noise"].get("sigma", 0.1))
        n = venv.action_space.shape[0]
        hp["action_noise"] = NormalActionNoise(np.zeros(n), sigma * np.ones(n))
    model = classes[args.algo](
        policy,
        venv,
        seed=cfg["seed"],
        device="cpu",
        tensorboard_log=str(out / "tb"),
        verbose=args.verbose,
        **hp,
    )
    every = max(cfg["eval_freq"] // cfg["n_envs"], 1)
    episodes = _EpisodeLog()
    callbacks = CallbackList(
        [
            EvalCallback(
                eval_env,
                n_eval_episodes=cfg["n_eval_episodes"],
                eval_freq=every,
                best_model_save_path=str(out),
                log_path=str(out),
                deterministic=True,
                verbose=args.verbose,
            ),
            CheckpointCallback(
                max(cfg["checkpoint_freq"] // cfg["n_envs"], 1),
                str(out / "checkpoints"),
                name_prefix=args.algo,
            ),
            episodes.callback(),
        ]
    )
    start = time.perf_counter()
    final = "final_model"
    try:
        model.learn(
            cfg["total_timesteps"],
            callback=callbacks,
            progress_bar=args.progress_bar,
            tb_log_name=args.algo,
        )
    except KeyboardInterrupt:
        final = "interrupted_model"
        print(f"\ninterrupted: saving the model so far to {out / final}.zip", file=sys.stderr)
    wall = time.perf_counter() - start
    model.save(out / final)
    if cfg["normalize"]:
        venv.save(str(out / "vecnormalize.pkl"))
    episodes.write(out / "monitor.csv")
    summary = {
        "wall_time_s": wall,
        "timesteps": int(model.num_timesteps),
        "fps": model.num_timesteps / wall if wall > 0 else None,
        "final_model": final,
    }
    (out / "training.json").write_text(json.dumps(summary, indent=2))
    learning_curve(out)
    venv.close()
    eval_env.close()
    return out


class _EpisodeLog:
    """Training episode returns and lengths against the step count (for the learning curve)."""

    def __init__(self) -> None:
        self.rows: list[tuple[int, float, int]] = []

    def callback(self):
        from stable_baselines3.common.callbacks import BaseCallback

        log = self

        class _Cb(BaseCallback):
            def _on_step(self) -> bool:
                for info in self.locals.get("infos", []):
                    ep = info.get("episode")
                    if ep is not None:
                        log.rows.append((self.num_timesteps, float(ep["r"]), int(ep["l"])))
                return True

        return _Cb()

    def write(self, path: Path) -> None:
        lines = ["timesteps,return,length"] + [f"{s},{r},{n}" for s, r, n in self.rows]
        path.write_text("\n".join(lines) + "\n")


def learning_curve(out: Path) -> Path | None:
    """Plot training and evaluation returns of a run folder to learning_curve.png."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    fig, ax = plt.subplots(figsize=(7, 4))
    monitor = out / "monitor.csv"
    if monitor.is_file():
        data = np.loadtxt(monitor, delimiter=",", skiprows=1, ndmin=2)
        if data.size:
            ax.plot(data[:, 0], data[:, 1], ".", ms=3, alpha=0.5, label="training episodes")
    evals = out / "evaluations.npz"
    if evals.is_file():
        ev = np.load(evals)
        results = ev["results"]
        mean = results.mean(axis=1)
        # The range of the episodes, not a standard deviation: one gap termination among a
        # few evaluation crossings makes a symmetric band meaningless.
        ax.errorbar(
            ev["timesteps"],
            mean,
            yerr=np.stack([mean - results.min(axis=1), results.max(axis=1) - mean]),
            fmt="o-",
            color="tab:red",
            capsize=3,
            label="evaluation (held-out seeds): mean, min-max",
        )
    cfg = yaml.safe_load((out / "config.yml").read_text())
    ax.set_xlabel("environment steps")
    ax.set_ylabel("episode return")
    ax.set_yscale("symlog")
    ax.set_title(f"{cfg['algo'].upper()} on {cfg['env_id']}, seed {cfg['seed']}", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "learning_curve.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "__dataclass_fields__"):
        return _plain(asdict(obj))
    return obj
