"""agents.benchmark.heldout: the learned controller against the best classical one per scenario."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest

from agents.benchmark.heldout import compare, main, summarise


def _row(scenario: str, controller: str, wk: float, exits: int = 0) -> dict:
    return {"scenario": scenario, "controller": controller, "cabin_vertical_awk": wk,
            "band_exits": exits}  # fmt: skip


ROWS = [
    # a: the learned one wins; b: loses by 5 points; c: the classical side gains < 10 %
    # (not a claim either way); d: quieter but with more band exits (not a win).
    _row("a", "passive", 0.1), _row("a", "lqr", 0.05), _row("a", "skyhook", 0.06),
    _row("a", "rl", 0.04),
    _row("b", "passive", 0.1), _row("b", "lqr", 0.07), _row("b", "lqg-scheduled", 0.05),
    _row("b", "rl", 0.055),
    _row("c", "passive", 0.1), _row("c", "lqr", 0.095), _row("c", "rl", 0.11),
    _row("d", "passive", 0.1), _row("d", "lqr", 0.06, 0), _row("d", "rl", 0.05, 1),
]  # fmt: skip


def test_best_classical_wins_and_shortfalls() -> None:
    rows = {r.scenario: r for r in compare(ROWS, "rl")}
    assert rows["b"].best == "lqg-scheduled" and rows["a"].best == "lqr"
    assert rows["b"].behind_points == pytest.approx(5.0)
    assert rows["a"].win and not rows["b"].win and not rows["d"].win
    s = summarise(list(rows.values()))
    assert (s.scenarios, s.qualifying, s.wins) == (4, 3, 1)
    assert s.win_share == pytest.approx(1 / 3)
    # d is behind by -1 point (quieter) but not a win; the largest shortfall is b's.
    assert s.max_behind_points == pytest.approx(5.0)
    assert s.louder_than_passive == ["c"]
    assert summarise(list(rows.values()), min_gain_pct=45.0).qualifying == 2  # a and b


def test_band_exits_are_compared_as_shares_of_crossings() -> None:
    # Three training seeds of 2 crossings each: 6 of 6 against 2 of 2 is the same share (a
    # win where quieter); 3 of 6 against 0 of 2 and 4 of 6 against 1 of 2 are not.
    def rows(learned_exits: int, best_exits: int) -> list[dict]:
        return [
            {**_row("e", "passive", 0.1), "episodes": 2},
            {**_row("e", "lqr", 0.06, best_exits), "episodes": 2},
            {**_row("e", "rl", 0.05, learned_exits), "episodes": 6},
        ]

    assert compare(rows(6, 2), "rl")[0].win
    assert compare(rows(3, 1), "rl")[0].win
    assert not compare(rows(3, 0), "rl")[0].win
    assert not compare(rows(4, 1), "rl")[0].win
    bad = rows(0, 0)
    bad[2]["episodes"] = 0
    with pytest.raises(ValueError, match="'episodes' must be a positive integer"):
        compare(bad, "rl")


def test_the_command_reads_a_results_file(tmp_path: Path) -> None:
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"rows": ROWS}))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main([str(path), "--learned", "rl", "--json"]) == 0
    data = json.loads(out.getvalue())
    assert data["summary"]["wins"] == 1 and len(data["rows"]) == 4


@pytest.mark.parametrize(
    ("content", "argv", "message"),
    [
        ("not json", [], "cannot read"),
        (json.dumps({"rows": 3}), [], "no result rows"),
        (json.dumps({"rows": ROWS}), ["--learned", "nobody"], "no scenario has both"),
        (json.dumps({"rows": ROWS}), ["--min-gain", "120"], "--min-gain must be in"),
        (json.dumps({"rows": ROWS}), ["--classical", "none"], "none of the classical"),
    ],
)
def test_bad_input_is_one_line(tmp_path: Path, content: str, argv: list, message: str) -> None:
    path = tmp_path / "results.json"
    path.write_text(content)
    err = io.StringIO()
    args = [str(path), *argv] if "--learned" in argv else [str(path), "--learned", "rl", *argv]
    with contextlib.redirect_stderr(err):
        assert main(args) == 2
    assert message in err.getvalue() and len(err.getvalue().strip().splitlines()) == 1


def test_several_results_files_are_read_together(tmp_path: Path) -> None:
    first, second = tmp_path / "a.json", tmp_path / "b.json"
    classical = [r for r in ROWS if r["controller"] != "rl"]
    learned = [r for r in ROWS if r["controller"] == "rl"]
    first.write_text(json.dumps({"rows": classical}))
    second.write_text(json.dumps({"rows": [*learned, _row("a", "lqr", 0.01)]}))
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main([str(first), str(second), "--learned", "rl", "--json"]) == 0
    data = json.loads(out.getvalue())
    assert data["summary"]["wins"] == 1  # the first file's lqr row of a (0.05) is kept
