"""Every controller of a benchmark starts its crossings alike (TaskConfig.estimator_settle_s)."""

from __future__ import annotations

from typing import Any, ClassVar

import pytest

from agents.benchmark import BenchmarkError, benchmark, make_scenario, parse_controllers
from agents.benchmark.runner import _cli_env_kwargs, _parser
from agents.benchmark.specs import ControllerSpec


class _Reader:
    """A passive controller that records the settle time of the environment it is built for."""

    seen: ClassVar[list[float]] = []

    def __init__(self, config: Any) -> None:
        self.n_actions = config.n_actions
        _Reader.seen.append(config.estimator_settle_s)

    def act(self, obs: Any) -> Any:
        import numpy as np

        return np.zeros((*np.shape(obs)[:-1], self.n_actions), dtype=np.float32)

    def reset(self, mask: Any = None) -> None:
        pass


def _spec(name: str, **env_kwargs: Any) -> ControllerSpec:
    return ControllerSpec(name, _Reader, env_kwargs)


def _run(specs: list[ControllerSpec], **kwargs: Any) -> list[float]:
    _Reader.seen = []
    sc = make_scenario("ground", 140.0, 0.0)
    benchmark(specs, [sc], episodes=1, out=None, figures=False, **kwargs)
    return _Reader.seen


def test_a_trained_controllers_settle_time_is_every_controllers() -> None:
    # As if trained with 10 s: the classical reader beside it gets the same start.
    assert _run([_spec("classical"), _spec("trained", estimator_settle_s=10.0)]) == [10.0, 10.0]
    assert _run([_spec("classical")]) == [0.0]


def test_a_given_settle_time_overrides_the_trained_ones() -> None:
    specs = [_spec("classical"), _spec("trained", estimator_settle_s=10.0)]
    assert _run(specs, env_kwargs={"estimator_settle_s": 0.0}) == [0.0, 0.0]


def test_controllers_trained_with_different_starts_need_a_choice() -> None:
    specs = [_spec("a", estimator_settle_s=10.0), _spec("b", estimator_settle_s=5.0)]
    with pytest.raises(BenchmarkError, match=r"different estimator_settle_s \(a: 10 s, b: 5 s\)"):
        _run(specs)


def test_the_command_line_option() -> None:
    args = _parser().parse_args(["--estimator-settle", "10"])
    assert _cli_env_kwargs(args) == {"estimator_settle_s": 10.0}
    assert _cli_env_kwargs(_parser().parse_args([])) == {}
    assert parse_controllers("passive")[0].env_kwargs == {}
