"""A learned controller against the best classical one, scenario by scenario, from a benchmark.

    python -m agents.benchmark.heldout runs/grid/results.json [MORE.json ...] --learned schedule

Reads a benchmark's ``results.json`` (several: their rows together, the first file's row
kept where two have the same controller in the same scenario, as benchmarks of one grid and
seed, run apart, have) (``python -m agents.benchmark ... --grid N --grid-seed S``)
and, per scenario, takes the best classical controller (the lowest Wk-RMS among ``--classical``
that ran there) and sets the learned one's Wk-RMS and band exits beside it. A scenario
*qualifies* when that best classical controller is at least ``--min-gain`` (10 %) quieter than
passive: only there is beating it a claim. The summary counts the qualifying scenarios where
the learned controller is quieter and leaves the band on no larger share of its crossings (a
*win*: a learned row over several training seeds has that many times the crossings, so exits
are compared as shares, not counts), the largest shortfall in
points of Wk reduction against passive where it is not, and the scenarios where it is louder
than passive. Prints a Markdown table and the summary; ``--json`` prints both as JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

CLASSICAL = ("skyhook", "lqr", "lqr-full", "lqg-scheduled", "lqg-deck")
"""The classical controllers of the benchmark (those a results file has are compared)."""


class HeldoutError(ValueError):
    """A results file or argument that cannot be compared; the message names it."""


@dataclass(frozen=True)
class Row:
    """One scenario: passive, the best classical controller and the learned one."""

    scenario: str
    passive_wk: float
    best: str
    best_wk: float
    best_exits: int
    learned_wk: float
    learned_exits: int
    best_crossings: int = 1
    learned_crossings: int = 1

    @property
    def best_gain_pct(self) -> float:
        return 100.0 * (1.0 - self.best_wk / self.passive_wk)

    @property
    def learned_gain_pct(self) -> float:
        return 100.0 * (1.0 - self.learned_wk / self.passive_wk)

    @property
    def behind_points(self) -> float:
        """Points of Wk reduction the learned controller is behind the best (negative: ahead)."""
        return self.best_gain_pct - self.learned_gain_pct

    def qualifies(self, min_gain_pct: float) -> bool:
        return self.best_gain_pct >= min_gain_pct

    @property
    def win(self) -> bool:
        # Exit shares compared by cross-multiplying the counts: exact for integers.
        fewer_exits = (
            self.learned_exits * self.best_crossings <= self.best_exits * self.learned_crossings
        )
        return self.learned_wk < self.best_wk and fewer_exits


@dataclass(frozen=True)
class Summary:
    scenarios: int
    qualifying: int
    wins: int
    win_share: float
    max_behind_points: float
    louder_than_passive: list[str]


def _rows_of(path: Path) -> list[dict[str, Any]]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise HeldoutError(f"{path}: cannot read a benchmark's results.json ({exc})") from None
    rows = data.get("rows") if isinstance(data, dict) else data
    if not isinstance(rows, list) or not all(isinstance(r, dict) for r in rows):
        raise HeldoutError(f"{path}: no result rows (a benchmark's results.json has 'rows')")
    return rows


def _crossings(row: dict[str, Any]) -> int:
    """The crossings behind a row (a several-seed row's ``episodes`` counts them all)."""
    n = row.get("episodes", 1)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise HeldoutError(
            f"scenario {row.get('scenario')}, controller {row.get('controller')}: 'episodes' "
            f"must be a positive integer, got {n!r}"
        )
    return n


def compare(
    rows: Sequence[dict[str, Any]], learned: str, classical: Sequence[str] = CLASSICAL
) -> list[Row]:
    """Per scenario, passive, the best of ``classical`` and ``learned`` (module docstring)."""
    by: dict[str, dict[str, dict[str, Any]]] = {}
    for r in rows:
        by.setdefault(str(r["scenario"]), {})[str(r["controller"])] = r
    out = []
    for scenario, ctrl in by.items():
        if "passive" not in ctrl or learned not in ctrl:
            continue
        present = [c for c in classical if c in ctrl]
        if not present:
            raise HeldoutError(
                f"scenario {scenario}: none of the classical controllers {classical}"
            )
        best = min(present, key=lambda c: float(ctrl[c]["cabin_vertical_awk"]))
        out.append(
            Row(
                scenario,
                float(ctrl["passive"]["cabin_vertical_awk"]),
                best,
                float(ctrl[best]["cabin_vertical_awk"]),
                int(ctrl[best].get("band_exits", 0)),
                float(ctrl[learned]["cabin_vertical_awk"]),
                int(ctrl[learned].get("band_exits", 0)),
                _crossings(ctrl[best]),
                _crossings(ctrl[learned]),
            )
        )
    if not out:
        raise HeldoutError(f"no scenario has both passive and {learned!r}")
    return out


def summarise(rows: Sequence[Row], min_gain_pct: float = 10.0) -> Summary:
    qual = [r for r in rows if r.qualifies(min_gain_pct)]
    wins = sum(r.win for r in qual)
    behind = [r.behind_points for r in qual if not r.win]
    return Summary(
        scenarios=len(rows),
        qualifying=len(qual),
        wins=wins,
        win_share=wins / len(qual) if qual else float("nan"),
        max_behind_points=max(behind) if behind else 0.0,
        louder_than_passive=[r.scenario for r in rows if r.learned_wk > r.passive_wk],
    )


def markdown(rows: Sequence[Row], learned: str, min_gain_pct: float = 10.0) -> str:
    lines = [
        f"| scenario | passive Wk | best classical (Wk, reduction) | {learned} (Wk, reduction) "
        "| behind (points) | band exits/crossings (best) | qualifies |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mark = "**" if r.win else ""
        lines.append(
            f"| {r.scenario} | {r.passive_wk:.4f} | {r.best} {r.best_wk:.4f} "
            f"({r.best_gain_pct:+.1f} %) | {mark}{r.learned_wk:.4f} ({r.learned_gain_pct:+.1f} %)"
            f"{mark} | {r.behind_points:+.1f} | {r.learned_exits}/{r.learned_crossings} "
            f"({r.best_exits}/{r.best_crossings}) | "
            f"{'yes' if r.qualifies(min_gain_pct) else 'no'} |"
        )
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.benchmark.heldout", description=__doc__.split("\n")[0]
    )
    p.add_argument("results", type=Path, nargs="+", help="benchmarks' results.json files")
    p.add_argument("--learned", required=True, help="the learned controller's name in it")
    p.add_argument("--classical", default=",".join(CLASSICAL), help="comma-separated names")
    p.add_argument("--min-gain", type=float, default=10.0, help="percent (default 10)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    try:
        if not 0.0 <= args.min_gain < 100.0:
            raise HeldoutError(f"--min-gain must be in [0, 100) percent, got {args.min_gain}")
        classical = [c for c in args.classical.split(",") if c]
        merged: dict[tuple[str, str], dict[str, Any]] = {}
        for path in args.results:
            for row in _rows_of(path):
                merged.setdefault((str(row["scenario"]), str(row["controller"])), row)
        rows = compare(list(merged.values()), args.learned, classical)
    except HeldoutError as exc:
        print(f"python -m agents.benchmark.heldout: error: {exc}", file=sys.stderr)
        return 2
    summary = summarise(rows, args.min_gain)
    if args.json:
        print(json.dumps({"rows": [asdict(r) for r in rows], "summary": asdict(summary)}, indent=2))
        return 0
    print(markdown(rows, args.learned, args.min_gain))
    print(
        f"\n{summary.wins} of {summary.qualifying} qualifying scenarios won "
        f"({100 * summary.win_share:.0f} %), at most {summary.max_behind_points:.1f} points "
        f"behind where not; louder than passive in {len(summary.louder_than_passive)} of "
        f"{summary.scenarios}"
        + (f": {', '.join(summary.louder_than_passive)}" if summary.louder_than_passive else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
