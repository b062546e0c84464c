"""The README's plain Stable-Baselines3 example runs the pretrained policy with its base and
reproduces the benchmark's figure for that crossing."""

from __future__ import annotations

import contextlib
import io
import re
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")

ROOT = Path(__file__).resolve().parents[2]
HEADING = "### The pretrained policy in plain Stable-Baselines3"
RUN = "agents/pretrained/ppo_bridge_seed0"


def _section() -> str:
    text = (ROOT / "README.md").read_text()
    assert HEADING in text, f"README.md has no section {HEADING!r}"
    return text.split(HEADING, 1)[1].split("\n## ", 1)[0]


def _snippet(section: str) -> str:
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.DOTALL)
    assert len(blocks) == 1, "the section must hold one python example"
    return blocks[0]


def test_readme_example_reproduces_the_benchmark(monkeypatch: pytest.MonkeyPatch) -> None:
    from agents.benchmark import benchmark, make_scenario, sb3_spec

    section = _section()
    code = _snippet(section)
    assert 'base="skyhook"' in code and "PPO.load" in code and "VecNormalize.load" in code
    assert "agents." not in code.replace(RUN, "")  # plain SB3 and the installed package only
    monkeypatch.chdir(ROOT)  # the snippet names the policy folder from the repository root
    out = io.StringIO()
    namespace: dict[str, object] = {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), namespace)
    wk = float(namespace["wk"])  # type: ignore[arg-type]
    assert f"Wk-RMS {wk:.4f}" in out.getvalue()

    result = benchmark(
        [sb3_spec("ppo", ROOT / RUN)],
        [make_scenario("bridge", 100.0, 20.0)],
        episodes=1,
        figures=False,
    )
    (row,) = [r for r in result.rows if r["controller"] == "ppo"]
    assert result.seeds == [1_000_000]
    # The same crossing and actions; only the float32 observation the Wk is taken from differs.
    assert wk == pytest.approx(row["cabin_vertical_awk"], rel=1e-6)
