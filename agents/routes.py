"""A route schedule: one scheduled run's experts for the rigid guideway, another's for the bridge.

    python -m agents.routes GROUND_RUN BRIDGE_RUN --out OUT [--bridge-experts light@0,moderate@3]

A wind schedule's experts learn the ride of the route they were trained on. Experts trained on
the rigid guideway (``MaglevGround-v1``) have never felt the deck move; experts trained on the
bridge route with the deck observer's channels (``deck_observer``) use the deck's motion but
ride the rigid guideway worse (docs/learning.md, "Held-out conditions"). The vehicle knows which
line it runs on, as it knows the bridge's modal data that the deck observer needs: OUT blends,
on each route, the experts trained for it by the estimated mean crosswind
(:class:`~maglev_env.control.schedule.ScheduleSpec` ``routes``). On the bridge route the
environment gives the deck observer's channels, and an expert trained without them gets the
channels it was trained on (:class:`~agents.controllers.ChannelSelect`).

Either run may be a single train.py run folder instead of a scheduled one: that route's one
expert, which acts alone there at every wind (named and anchored by ``--ROUTE-experts NAME``).

OUT is a scheduled run folder (``schedule.yml``, ``experts/ground_NAME``,
``experts/bridge_NAME``, copies of the two runs' experts) that the benchmark and publish read as
any other. It must not exist; it is written beside itself and renamed into place when whole.
Bad input is one line and exit status 2.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from maglev_env.control.schedule import DEFAULT_SCHEDULE_TAU_S, ROUTES, ScheduleSpec
from maglev_env.fileio import atomic_write_text, make_temp_folder, replace_folder

from .runfolder import RunFolderError, check_creatable, check_run, hold, read_config, read_schedule
from .scheduled import EXPERTS_DIR, SCHEDULE_FILE, SCHEDULE_FORMAT, SCHEDULED_KIND


def parse_picks(text: str, option: str) -> list[tuple[str, float | None]]:
    """``NAME[@ANCHOR],...`` (an ``--ground-experts`` / ``--bridge-experts`` value): the experts
    to take, in order, each with the anchor wind (m/s) it gets or None for its run's own."""
    picks: list[tuple[str, float | None]] = []
    for item in text.split(","):
        name, _, anchor = item.strip().partition("@")
        if not name.isidentifier():
            raise RunFolderError(f"{option}: expert name {name!r} is not a name (NAME[@ANCHOR])")
        try:
            value = float(anchor) if anchor else None
        except ValueError:
            raise RunFolderError(
                f"{option}: anchor {anchor!r} of {name} is not a wind speed in m/s"
            ) from None
        picks.append((name, value))
    if len({n for n, _ in picks}) != len(picks):
        raise RunFolderError(f"{option}: an expert is named twice in {text!r}")
    return picks


Picks = list[tuple[str, float | None]]


def combine(
    ground: str | Path,
    bridge: str | Path,
    out: str | Path,
    picks: Mapping[str, Picks | None] | None = None,
) -> Path:
    """Write the route schedule of ``ground``'s and ``bridge``'s experts to ``out``.

    ``picks``: per route (``"ground"``, ``"bridge"``), the experts to take and their anchors
    (:func:`parse_picks`); None or a missing route: every expert at its run's anchor.

    Raises:
        RunFolderError: a bad run folder, a schedule that is already a route schedule, runs
            of different time constants, an expert a run does not have, anchors that do not
            increase on a route, or an ``out`` that exists.
    """
    picks = picks or {}
    out = Path(out)
    if out.exists():
        raise RunFolderError(f"--out {out} exists: a route schedule is written to a new folder")
    check_creatable(out)
    sources = {"ground": Path(ground), "bridge": Path(bridge)}
    read = {}
    for route, run in sources.items():
        if not (run / SCHEDULE_FILE).is_file() and (run / "config.yml").is_file():
            # One train.py run: the route's one expert, named and anchored by the picks.
            check_run(run)
            first = (picks.get(route) or [("expert", None)])[0]
            single = ScheduleSpec((first[1] or 0.0,), DEFAULT_SCHEDULE_TAU_S, (route,))
            config = read_config(run / "config.yml")
            read[route] = (
                single,
                [(first[0], run)],
                {"env_id": config.env_id, "seed": config.seed},
            )
            continue
        spec, runs, record = read_schedule(run)
        if spec.routes is not None:
            raise RunFolderError(f"{run} is a route schedule already; give a one-route run")
        for _, expert in runs:
            check_run(expert)
        read[route] = (spec, runs, record)
    # A single run takes the schedule run's time constant.
    scheduled = [r for r in ROUTES if (sources[r] / SCHEDULE_FILE).is_file()]
    taus = {read[r][0].tau_s for r in scheduled} or {DEFAULT_SCHEDULE_TAU_S}
    if len(taus) > 1:
        raise RunFolderError(f"the two runs differ in the schedule's tau_s ({sorted(taus)})")
    experts: list[dict[str, Any]] = []
    chosen: dict[str, list[tuple[str, Path]]] = {}
    for route in ROUTES:
        spec, runs, _ = read[route]
        fades = spec.fades_ms or (None,) * len(runs)  # each expert keeps its own fade
        gates = spec.speed_gates_kmh or (None,) * len(runs)  # and its own speed gate
        own = {
            name: (path, anchor, fade, gate)
            for (name, path), anchor, fade, gate in zip(
                runs, spec.anchors_ms, fades, gates, strict=True
            )
        }
        wanted = picks.get(route) or [(name, None) for name, _ in runs]
        chosen[route] = []
        for name, anchor in wanted:
            if name not in own:
                raise RunFolderError(
                    f"--{route}-experts: {sources[route]} has no expert {name!r} "
                    f"(it has {sorted(own)})"
                )
            chosen[route].append((name, own[name][0]))
            fade, gate = own[name][2], own[name][3]
            experts.append(
                {
                    "name": f"{route}_{name}",
                    "anchor_ms": float(own[name][1] if anchor is None else anchor),
                    "route": route,
                    **({} if fade is None else {"fade_ms": [float(v) for v in fade]}),
                    **({} if gate is None else {"speed_gate_kmh": [float(v) for v in gate]}),
                    "path": f"{EXPERTS_DIR}/{route}_{name}",
                }
            )
    try:
        schedule = ScheduleSpec(
            tuple(e["anchor_ms"] for e in experts),
            taus.pop(),
            tuple(e["route"] for e in experts),
            tuple(tuple(e["fade_ms"]) if "fade_ms" in e else None for e in experts)
            if any("fade_ms" in e for e in experts)
            else None,
            tuple(tuple(e["speed_gate_kmh"]) if "speed_gate_kmh" in e else None for e in experts)
            if any("speed_gate_kmh" in e for e in experts)
            else None,
        )
    except ValueError as exc:
        raise RunFolderError(str(exc)) from None
    record = {
        "format": SCHEDULE_FORMAT,
        "env_id": read["bridge"][2].get("env_id"),
        "seed": read["ground"][2].get("seed"),
        "schedule": {"tau_s": schedule.tau_s},
        "experts": experts,
        "routes_from": {route: str(sources[route]) for route in ROUTES},
        "command_line": " ".join(
            [
                f"python -m agents.routes {ground} {bridge} --out {out}",
                *(
                    f"--{route}-experts "
                    + ",".join(n if a is None else f"{n}@{a:g}" for n, a in picks[route] or [])
                    for route in ROUTES
                    if picks.get(route)
                ),
            ]
        ),
    }
    with hold(out, "agents.routes"):
        tmp = make_temp_folder(out, SCHEDULED_KIND, tool="agents.routes")
        try:
            for route in ROUTES:
                for name, run in chosen[route]:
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
    parser.add_argument(
        "ground", help="scheduled run folder (or one train.py run) trained on MaglevGround-v1"
    )
    parser.add_argument(
        "bridge", help="scheduled run folder (or one train.py run) trained on MaglevBridge-v1"
    )
    parser.add_argument("--out", required=True, help="the route schedule's new folder")
    for route in ROUTES:
        parser.add_argument(
            f"--{route}-experts",
            help=f"the {route} run's experts to take, NAME[@ANCHOR],... (anchor in m/s; "
            "default: every expert at its run's anchor)",
        )
    args = parser.parse_args(argv)
    try:
        picks = {
            route: parse_picks(text, f"--{route}-experts")
            for route in ROUTES
            if (text := getattr(args, f"{route}_experts")) is not None
        }
        out = combine(args.ground, args.bridge, args.out, picks)
    except (RunFolderError, OSError, ValueError) as exc:
        print(f"agents.routes: {exc}", file=sys.stderr)
        return 2
    print(f"route schedule: {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
