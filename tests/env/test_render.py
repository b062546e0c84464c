"""The side-view renderer: real-time video rate, reused figure, pictures drawn at a film's rate."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import gymnasium

import maglev_env  # noqa: F401  (registers the environments)
from maglev_env.envs import MaglevBridgeEnv
from maglev_env.envs import render as render_module


@pytest.mark.parametrize(("control_dt", "fps"), [(0.01, 100), (0.02, 50)])
def test_render_fps_is_the_control_rate(tmp_path, control_dt: float, fps: int) -> None:
    from gymnasium.wrappers import RecordVideo

    env = gymnasium.make("MaglevGround-v1", render_mode="rgb_array", control_dt=control_dt)
    assert env.metadata["render_fps"] == fps
    assert MaglevBridgeEnv.metadata["render_fps"] == 100  # the default control rate
    # RecordVideo takes a frame per step and plays them at render_fps: real time. It needs
    # moviepy (the video extra).
    pytest.importorskip("moviepy")
    assert RecordVideo(env, str(tmp_path / "video"), disable_logger=True).frames_per_sec == fps


def _steps(env: MaglevBridgeEnv, n: int) -> list[np.ndarray]:
    zero = np.zeros(env.action_space.shape, np.float32)
    frames = []
    for _ in range(n):
        env.step(zero)
        frames.append(env.render())
    return frames


def test_a_reused_figure_draws_what_a_new_one_does(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(render_module, "DRAWN_FPS", 1e9)  # a new picture every step
    env = MaglevBridgeEnv(render_mode="rgb_array", wind_speed=20.0)
    env.reset(seed=3)
    frames = _steps(env, 60)
    assert not np.array_equal(frames[0], frames[-1])  # the picture follows the state
    used = env._renderer
    fresh = render_module.SideViewRenderer()
    fresh.t.extend(used.t)
    fresh.acc.extend(used.acc)
    fresh._acc_range = used._acc_range  # the range grows over an episode
    np.testing.assert_array_equal(fresh.frame(env.task), frames[-1])
    # A new route (the bridge, then rigid ground) redraws the background.
    ground = MaglevBridgeEnv(render_mode="rgb_array", on_bridge=False)
    ground.reset(seed=3)
    ground._renderer = used
    (picture,) = _steps(ground, 1)
    other = render_module.SideViewRenderer()
    other.t.extend(used.t)
    other.acc.extend(used.acc)
    other._acc_range = used._acc_range
    np.testing.assert_array_equal(other.frame(ground.task), picture)


def test_pictures_are_drawn_at_the_film_rate_and_repeated_between() -> None:
    env = MaglevBridgeEnv(render_mode="rgb_array")
    env.reset(seed=0)
    frames = _steps(env, 12)  # 0.12 s at 100 steps per second
    per_picture = round(1.0 / (render_module.DRAWN_FPS * 0.01))
    assert per_picture == 4
    distinct = {id(f) for f in frames}
    assert len(distinct) == 3
    for i in range(12):
        assert frames[i] is frames[i - i % per_picture]
    assert all(f.shape == (450, 800, 3) and f.dtype == np.uint8 for f in frames)
    assert not frames[0].flags.writeable  # shared between the steps it stands for
    with pytest.raises(ValueError):
        frames[0][0, 0, 0] = 0
    # A new episode starts with a new picture.
    env.reset(seed=1)
    (first,) = _steps(env, 1)
    assert first is not frames[-1]


def test_nice_ceiling() -> None:
    nice = render_module._nice_ceiling
    assert nice(0.0) == render_module.MIN_ACC_RANGE
    assert nice(float("nan")) == render_module.MIN_ACC_RANGE
    assert [nice(v) for v in (0.11, 0.2, 0.21, 0.7, 1.0, 3.3, 12.0)] == pytest.approx(
        [0.2, 0.2, 0.5, 1.0, 1.0, 5.0, 20.0]
    )
