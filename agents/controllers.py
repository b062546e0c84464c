"""Controllers with one interface: ``act(obs) -> action`` and ``reset()``.

``obs`` is one observation (single env) or a batch (vector env, first axis the members); ``act``
returns actions of the same leading shape in [-1, 1]. ``reset(mask=None)`` clears internal state
(of the masked members), e.g. at the start of an episode.
"""

from __future__ import annotations

import importlib
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from maglev_env.control import Controller
from maglev_env.fileio import atomic_path
from maglev_env.task import TaskConfig, observation_groups

# The observation statistics of a VecNormalize as plain arrays (np.load with
# allow_pickle=False cannot run code), written beside SB3's vecnormalize.pkl.
NORMALISER_FILE = "vecnormalize.npz"
NORMALISER_FORMAT = 1


class PassiveController:
    """Zero modulation: the passive EMS suspension of the paper."""

    name = "passive"

    def __init__(self, n_actions: int = 6) -> None:
        self.n_actions = n_actions

    def act(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        return np.zeros((*obs.shape[:-1], self.n_actions), dtype=np.float32)

    def reset(self, mask: np.ndarray | None = None) -> None:
        return None


@dataclass(frozen=True)
class ObsNormaliser:
    """The observation transform of a VecNormalize: clip((obs - mean) / sqrt(var + epsilon))."""

    mean: np.ndarray
    var: np.ndarray
    count: float
    clip_obs: float
    epsilon: float
    norm_obs: bool

    @classmethod
    def from_vec_normalize(cls, vec_normalize: Any) -> ObsNormaliser:
        """The statistics of a Stable-Baselines3 ``VecNormalize`` (Box observations)."""
        rms = vec_normalize.obs_rms
        if isinstance(rms, dict):
            raise ValueError("dictionary observation spaces are not supported")
        return cls(
            mean=np.array(rms.mean, dtype=np.float64),
            var=np.array(rms.var, dtype=np.float64),
            count=float(rms.count),
            clip_obs=float(vec_normalize.clip_obs),
            epsilon=float(vec_normalize.epsilon),
            norm_obs=bool(vec_normalize.norm_obs),
        )

    def save(self, path: str | Path) -> Path:
        """Write the statistics to ``path`` (.npz, plain arrays only), atomically."""
        path = Path(path)
        with atomic_path(path) as tmp:
            np.savez(
                tmp,
                format=np.int64(NORMALISER_FORMAT),
                mean=self.mean,
                var=self.var,
                count=np.float64(self.count),
                clip_obs=np.float64(self.clip_obs),
                epsilon=np.float64(self.epsilon),
                norm_obs=np.bool_(self.norm_obs),
            )
        return path

    @classmethod
    def load(cls, path: str | Path) -> ObsNormaliser:
        """Read statistics written by :meth:`save`; never unpickles anything."""
        try:
            with np.load(path, allow_pickle=False) as data:
                fields = {k: data[k] for k in data.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path} is not a normaliser statistics file: {exc}") from None
        missing = {"mean", "var", "count", "clip_obs", "epsilon", "norm_obs"} - set(fields)
        if missing:
            raise ValueError(f"{path} lacks the normaliser field(s) {sorted(missing)}")
        mean = np.asarray(fields["mean"], dtype=np.float64)
        var = np.asarray(fields["var"], dtype=np.float64)
        if mean.ndim != 1 or var.shape != mean.shape:
            raise ValueError(
                f"{path}: mean and var must be vectors of one length, got shapes "
                f"{mean.shape} and {var.shape}"
            )
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)):
            raise ValueError(f"{path}: mean must be finite and var finite and >= 0")
        clip_obs, epsilon = float(fields["clip_obs"]), float(fields["epsilon"])
        if not (clip_obs > 0 and epsilon >= 0):
            raise ValueError(f"{path}: clip_obs must be > 0 and epsilon >= 0")
        return cls(
            mean=mean,
            var=var,
            count=float(fields["count"]),
            clip_obs=clip_obs,
            epsilon=epsilon,
            norm_obs=bool(fields["norm_obs"]),
        )


def load_normaliser(path: str | Path) -> ObsNormaliser:
    """The observation statistics in ``path``: the safe ``.npz``, or SB3's ``.pkl``.

    A ``.pkl`` with a ``.npz`` of the same name beside it is read from the ``.npz``: the
    pickle, which can run code when loaded, is opened only for folders that lack it.
    """
    path = Path(path)
    safe = path.with_suffix(".npz")
    if safe.is_file():
        return ObsNormaliser.load(safe)
    if not path.is_file():
        raise FileNotFoundError(f"normaliser file {path} does not exist")
    with open(path, "rb") as fh:
        vn = pickle.load(fh)
    return ObsNormaliser.from_vec_normalize(vn)


class SB3Controller:
    """A saved Stable-Baselines3 model (and its VecNormalize statistics) as a controller.

    Args:
        model_path: ``.zip`` written by ``model.save`` (e.g. ``runs/NAME/best_model.zip``).
        vecnormalize_path: the observation statistics saved with it, or None:
            ``vecnormalize.npz`` (plain arrays) or the ``VecNormalize`` pickle
            ``vecnormalize.pkl``, which is read from the ``.npz`` beside it when there is one
            (see :func:`load_normaliser`). Only the observation statistics are used (clip and
            epsilon as saved).
        algo: "ppo", "sac", "td3", "tqc" or "ars" (sb3-contrib) or "sbx_sac" (sbx-rl); None infers
            it from the file.
        deterministic: use the mean action.

    The model zip itself holds cloudpickled objects: load only models you trust.
    """

    def __init__(
        self,
        model_path: str | Path,
        vecnormalize_path: str | Path | None = None,
        algo: str | None = None,
        deterministic: bool = True,
        name: str = "sb3",
    ) -> None:
        model_path = Path(model_path)
        if not model_path.is_file():
            raise FileNotFoundError(f"model file {model_path} does not exist")
        if algo is None:
            algo = _infer_algo(model_path)
        if algo not in MODEL_CLASSES:
            raise ValueError(f"algo must be one of {sorted(MODEL_CLASSES)}, got {algo!r}")
        self.model = _model_class(algo).load(model_path, device="cpu")
        self.deterministic = deterministic
        self.name = name
        self.obs_mean: np.ndarray | None = None
        self.obs_var: np.ndarray | None = None
        if vecnormalize_path is not None:
            stats = load_normaliser(vecnormalize_path)
            if stats.norm_obs:
                self.obs_mean = stats.mean.copy()
                self.obs_var = stats.var.copy()
            self.clip_obs = stats.clip_obs
            self.epsilon = stats.epsilon
            shape = getattr(self.model.observation_space, "shape", None)
            if stats.norm_obs and shape is not None and stats.mean.shape != tuple(shape):
                raise ValueError(
                    f"{vecnormalize_path}: statistics of observations of shape "
                    f"{stats.mean.shape}, but {model_path} takes {tuple(shape)}"
                )

    def normalise(self, obs: np.ndarray) -> np.ndarray:
        """The VecNormalize observation transform: clip((obs - mean) / sqrt(var + eps))."""
        if self.obs_mean is None or self.obs_var is None:
            return obs
        z = (obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(z, -self.clip_obs, self.clip_obs).astype(np.float32)

    def act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(
            self.normalise(np.asarray(obs, dtype=np.float32)), deterministic=self.deterministic
        )
        return np.clip(np.asarray(action, dtype=np.float32), -1.0, 1.0)

    def reset(self, mask: np.ndarray | None = None) -> None:
        return None


def channels_of(frame: TaskConfig, own: TaskConfig) -> np.ndarray:
    """The columns of an observation of ``frame`` that make one of ``own``: its channel groups
    picked by name (``own``'s groups must all be in ``frame``, each of the same size)."""

    def spans(config: TaskConfig) -> dict[str, tuple[int, int]]:
        out, start = {}, 0
        # Sizes only: the nominal gap sets the gap's range, not its width.
        for name, size, *_ in observation_groups(config, 0, 0.01):
            out[name] = (start, size)
            start += size
        return out

    have, want = spans(frame), spans(own)
    missing = [n for n in want if n not in have or have[n][1] != want[n][1]]
    if missing:
        raise ValueError(f"the observation lacks the channel group(s) {missing}")
    if frame.history != 1 or own.history != 1:
        raise ValueError("channels can be picked from single frames only (history 1)")
    return np.concatenate(
        [np.arange(have[n][0], have[n][0] + size) for n, (_, size) in want.items()]
    )


class ChannelSelect:
    """A controller fed the channels it was trained on out of a larger observation (an expert
    trained without the deck observer in a schedule whose other experts use it)."""

    def __init__(self, controller: Controller, columns: np.ndarray) -> None:
        self.controller = controller
        self.columns = np.asarray(columns, dtype=np.intp)
        self.name = controller.name

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.controller.act(np.asarray(obs)[..., self.columns])

    def reset(self, mask: np.ndarray | None = None) -> None:
        self.controller.reset(mask)


# algo -> (module, class); the policy module a saved model names, to tell its algorithm.
MODEL_CLASSES = {
    "ppo": ("stable_baselines3", "PPO"),
    "sac": ("stable_baselines3", "SAC"),
    "td3": ("stable_baselines3", "TD3"),
    "tqc": ("sb3_contrib", "TQC"),
    "sbx_sac": ("sbx", "SAC"),
    "ars": ("sb3_contrib", "ARS"),
}
_POLICY_MODULES = {
    "sac": "stable_baselines3.sac.policies",
    "td3": "stable_baselines3.td3.policies",
    "tqc": "sb3_contrib.tqc.policies",
    "sbx_sac": "sbx.sac.policies",
    "ars": "sb3_contrib.ars.policies",
}


def _model_class(algo: str) -> Any:
    module, name = MODEL_CLASSES[algo]
    try:
        return getattr(importlib.import_module(module), name)
    except ImportError as exc:
        raise ValueError(f"a {algo} model needs {module} installed: {exc}") from None


def _infer_algo(path: Path) -> str:
    with zipfile.ZipFile(path) as zf:
        data = zf.read("data").decode("utf-8", "replace")
    # The saved policy class tells: the off-policy algorithms have their own, PPO the common
    # actor-critic.
    for algo, module in _POLICY_MODULES.items():
        if module in data:
            return algo
    if "ActorCriticPolicy" in data or "stable_baselines3.ppo" in data:
        return "ppo"
    raise ValueError(f"cannot tell the algorithm of {path}; pass algo=")
