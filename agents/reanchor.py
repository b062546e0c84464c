"""Give a scheduled run folder the anchors, fades, speed gates and ``run_with`` of a plan,
without retraining.

    python -m agents.reanchor RUN PLAN

The experts of a wind schedule are trained independently of where the blend hands over between
them: the anchors only shape the blend on the vehicle, and an expert's fade (``fade_ms``) only where
its action falls to zero. So a run trained under an earlier version of a plan can take the
plan's current anchors and fades: RUN's ``schedule.yml`` gets PLAN's anchor and fade for each
expert (matched by name; every expert of RUN must be in PLAN and the other way round) and the
plan's ``run_with`` (how its crossings start), and keeps its earlier ones under
``reanchored_from``, written atomically under RUN's lock.
Prints the old and the new anchors; bad input is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import yaml

from maglev_env.control.schedule import ScheduleSpec
from maglev_env.fileio import atomic_write_text

from .runfolder import RunFolderError, hold, read_schedule
from .scheduled import SCHEDULE_FILE, load_plan


def reanchor(run: str | Path, plan: str | Path) -> tuple[list[float], list[float]]:
    """Write PLAN's anchors into RUN's schedule record; returns (old, new) in RUN's order.

    Raises:
        RunFolderError: a bad run folder, plan, or experts that do not match by name.
    """
    run = Path(run)
    try:
        spec_plan = load_plan(plan)
    except (OSError, ValueError) as exc:
        raise RunFolderError(f"plan {plan}: {exc}") from None
    with hold(run, "agents.reanchor", "RUN"):
        _, experts, record = read_schedule(run)
        names = [name for name, _ in experts]
        planned = {e.name: float(e.anchor_ms) for e in spec_plan.experts}
        if sorted(names) != sorted(planned):
            raise RunFolderError(
                f"{run}: experts {names} do not match the plan's {sorted(planned)} by name"
            )
        fades = {e.name: e.fade_ms for e in spec_plan.experts}
        gates = {e.name: e.speed_gate_kmh for e in spec_plan.experts}
        old = [float(item["anchor_ms"]) for item in record["experts"]]
        new = [planned[item["name"]] for item in record["experts"]]
        old_fades = [item.get("fade_ms") for item in record["experts"]]
        new_fades = [fades[item["name"]] for item in record["experts"]]
        old_gates = [item.get("speed_gate_kmh") for item in record["experts"]]
        new_gates = [gates[item["name"]] for item in record["experts"]]
        for item, anchor, fade, gate in zip(
            record["experts"], new, new_fades, new_gates, strict=True
        ):
            item["anchor_ms"] = anchor
            item.pop("fade_ms", None)
            if fade is not None:
                item["fade_ms"] = [float(v) for v in fade]
            item.pop("speed_gate_kmh", None)
            if gate is not None:
                item["speed_gate_kmh"] = [float(v) for v in gate]
        schedule = dict(record.get("schedule") or {}, anchors_ms=new)
        schedule.pop("fades_ms", None)
        if any(f is not None for f in new_fades):
            schedule["fades_ms"] = [None if f is None else [float(v) for v in f] for f in new_fades]
        schedule.pop("speed_gates_kmh", None)
        if any(g is not None for g in new_gates):
            schedule["speed_gates_kmh"] = [
                None if g is None else [float(v) for v in g] for g in new_gates
            ]
        record["schedule"] = schedule
        earlier: dict[str, object] = {"anchors_ms": old, "plan": str(plan)}
        if record.get("run_with") or spec_plan.run_with:
            earlier["run_with"] = record.get("run_with")
        record.pop("run_with", None)
        if spec_plan.run_with:
            record["run_with"] = dict(spec_plan.run_with)
        if any(f is not None for f in old_fades):
            earlier["fades_ms"] = old_fades
        if any(g is not None for g in old_gates):
            earlier["speed_gates_kmh"] = old_gates
        record.setdefault("reanchored_from", []).append(earlier)
        try:  # the anchors and fades in RUN's expert order must make a schedule
            ScheduleSpec.parse(record["schedule"])
        except ValueError as exc:
            raise RunFolderError(f"{run}: the plan's anchors in the run's order: {exc}") from None
        text = yaml.safe_dump(record, sort_keys=False)
        atomic_write_text(run / SCHEDULE_FILE, text)
    return old, new


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m agents.reanchor", description=__doc__.split("\n")[0]
    )
    p.add_argument("run", type=Path, help="a scheduled run folder (train.py --schedule)")
    p.add_argument("plan", type=Path, help="the plan whose anchors it takes")
    args = p.parse_args(argv)
    try:
        old, new = reanchor(args.run, args.plan)
    except RunFolderError as exc:
        print(f"python -m agents.reanchor: error: {exc}", file=sys.stderr)
        return 2
    print(f"{args.run}: anchors {old} -> {new} m/s")  # fades: in the record
    return 0


if __name__ == "__main__":
    sys.exit(main())
