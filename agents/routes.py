"""A route schedule: one scheduled run's experts for the rigid guideway, another's for the bridge.

    python -m agents.routes GROUND_RUN BRIDGE_RUN --out OUT

A wind schedule's experts learn the ride of the route they were trained on. Experts trained on
the rigid guideway (``MaglevGround-v1``) have never felt the deck move; experts trained on the
bridge route with the deck observer's channels (``deck_observer``) use the deck's motion but
ride the rigid guideway worse (docs/learning.md, "Held-out conditions"). The vehicle knows which
line it runs on, as it knows the bridge's modal data that the deck observer needs: OUT blends,
on each route, the experts trained for it by the estimated mean crosswind
(:class:`~maglev_env.control.schedule.ScheduleSpec` ``routes``). On the bridge route the
environment gives the deck observer's channels, and an expert trained without them gets the
channels it was trained on (:class:`~agents.controllers.ChannelSelect`).

OUT is a scheduled run folder (``schedule.yml``, ``experts/ground_NAME``,
``experts/bridge_NAME``, copies of the two runs' experts) that the benchmark and publish read as
any other. It must not exist; it is written beside itself and renamed into place when whole.
Bad input is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import yaml

from maglev_env.control.schedule import ROUTES, ScheduleSpec
from maglev_env.fileio import atomic_write_text, make_temp_folder, replace_folder

from .runfolder import (
    EXPERTS_DIR,
    SCHEDULE_FILE,
    SCHEDULE_FORMAT,
    RunFolderError,
    check_creatable,
    check_run,
    hold,
    read_schedule,
)
from .scheduled import SCHEDULED_KIND


def combine(ground: str | Path, bridge: str | Path, out: str | Path) -> Path:
    """Write the route schedule of ``ground``'s and ``bridge``'s experts to ``out``.

    Raises:
        RunFolderError: a bad run folder, a schedule that is already a route schedule, runs
            of different time constants, or an ``out`` that exists.
    """
    out = Path(out)
    if out.exists():
        raise RunFolderError(f"--out {out} exists: a route schedule is written to a new folder")
    check_creatable(out)
    sources = {"ground": Path(ground), "bridge": Path(bridge)}
    read = {}
    for route, run in sources.items():
        spec, runs, record = read_schedule(run)
        if spec.routes is not None:
            raise RunFolderError(f"{run} is a route schedule already; give a one-route run")
        for _, expert in runs:
            check_run(expert)
        read[route] = (spec, runs, record)
    taus = {read[r][0].tau_s for r in ROUTES}
    if len(taus) > 1:
        raise RunFolderError(f"the two runs differ in the schedule's tau_s ({sorted(taus)})")
    experts: list[dict[str, Any]] = []
    for route in ROUTES:
        spec, runs, _ = read[route]
        for (name, _), anchor in zip(runs, spec.anchors_ms, strict=True):
            experts.append(
                {
                    "name": f"{route}_{name}",
                    "anchor_ms": float(anchor),
                    "route": route,
                    "path": f"{EXPERTS_DIR}/{route}_{name}",
                }
            )
    schedule = ScheduleSpec(
        tuple(e["anchor_ms"] for e in experts),
        taus.pop(),
        tuple(e["route"] for e in experts),
    )
    record = {
        "format": SCHEDULE_FORMAT,
        "env_id": read["bridge"][2].get("env_id"),
        "seed": read["ground"][2].get("seed"),
        "schedule": {"tau_s": schedule.tau_s},
        "experts": experts,
        "routes_from": {route: str(sources[route]) for route in ROUTES},
        "command_line": f"python -m agents.routes {ground} {bridge} --out {out}",
    }
    with hold(out, "agents.routes"):
        tmp = make_temp_folder(out, SCHEDULED_KIND, tool="agents.routes")
        try:
            for route in ROUTES:
                for name, run in read[route][1]:
                    shutil.copytree(run, tmp / EXPERTS_DIR / f"{route}_{name}", symlinks=True)
            atomic_write_text(tmp / SCHEDULE_FILE, yaml.safe_dump(record, sort_keys=False))
            read_schedule(tmp)  # reads back whole before it is renamed into place
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        replace_folder(tmp, out)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m agents.routes",
        description="Combine a ground run's and a bridge run's wind schedules into a route "
        "schedule (module docstring).",
    )
    parser.add_argument("ground", help="scheduled run folder trained on MaglevGround-v1")
    parser.add_argument("bridge", help="scheduled run folder trained on MaglevBridge-v1")
    parser.add_argument("--out", required=True, help="the route schedule's new folder")
    args = parser.parse_args(argv)
    try:
        out = combine(args.ground, args.bridge, args.out)
    except (RunFolderError, OSError, ValueError) as exc:
        print(f"agents.routes: {exc}", file=sys.stderr)
        return 2
    print(f"route schedule: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
