"""Command line: ``python -m maglev_env`` or ``maglev-env``.

Subcommands:
    modes     natural frequencies of the vehicle (rigid guideway) and of the bridge modes
    simulate  one passive crossing of one of the paper's four cases
    reproduce regenerate the paper's Figs. 7-14 and a report comparing its findings
    bench     performance figures (steps per second, real-time factor, reset cost, memory)

Bad arguments print one line, ``maglev-env <command>: error: ...``, and exit with status 2.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import sys
import time
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from .fileio import check_writable
from .physics.bridge import BridgeFileError, ModalBridge, paper_bridge
from .physics.params import MAX_SPEED_KMH, MIN_SPEED_KMH, UTM01, check_speed_kmh
from .physics.simulate import CASES, Crossing, Scenario, SimulationConfig, save_result
from .physics.vehicle import utm01_modes
from .studies.reproduce import ReproductionGrid, check_output_dir, load_limit_curve, reproduce


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are a single line (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message}\n")


class UsageError(Exception):
    """A bad argument found after parsing; reported as one line with exit status 2."""


def _float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _build_parser() -> _Parser:
    parser = _Parser(
        prog="maglev-env",
        description="Coupled maglev vehicle / suspension bridge / gusty wind simulator "
        "(Kwon et al. 2008).",
    )
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    modes = sub.add_parser(
        "modes",
        help="natural frequencies of the vehicle and the bridge",
        description="Natural frequencies of the UTM-01 vehicle alone on a rigid guideway, with "
        "mode names, and the bridge modes with their damping ratios.",
    )
    modes.add_argument("--json", action="store_true", help="print JSON instead of a table")
    modes.add_argument("--bridge-file", type=Path, help="modal data of another bridge (.json/.csv)")
    modes.add_argument(
        "--load",
        type=_float,
        default=0.0,
        help="payload fraction, 0 empty (Table 2) to 1 fully loaded (default 0)",
    )

    sim = sub.add_parser(
        "simulate",
        help="one passive crossing",
        description="One passive crossing of the whole bridge, with approach and exit on rigid "
        "ground, for one of the paper's four cases.",
    )
    sim.add_argument(
        "--case",
        choices=CASES,
        default="bridge-wind",
        help="ground, ground-wind, bridge or bridge-wind (default bridge-wind)",
    )
    sim.add_argument(
        "--speed-kmh",
        type=_float,
        default=100.0,
        help=f"vehicle speed in km/h, [{MIN_SPEED_KMH:g}, {MAX_SPEED_KMH:g}] (default 100)",
    )
    sim.add_argument(
        "--wind-speed",
        type=_float,
        default=20.0,
        help="mean wind speed at deck height in m/s, [0, 30] (default 20; ignored "
        "in the cases without wind)",
    )
    sim.add_argument("--seed", type=int, default=0, help="roughness and wind seed (default 0)")
    sim.add_argument(
        "--dt", type=_float, default=None, help="physics time step in s (default 0.002)"
    )
    sim.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help=f"most physics steps of the crossing (default "
        f"{SimulationConfig.max_steps:,}); a longer crossing is refused before it starts",
    )
    sim.add_argument(
        "--load",
        type=_float,
        default=0.0,
        help="payload fraction, 0 empty (Table 2) to 1 fully loaded (default 0)",
    )
    sim.add_argument(
        "--bridge-file",
        type=Path,
        help="modal data of another bridge (.json/.csv) instead of the paper's",
    )
    sim.add_argument("--json", action="store_true", help="print the results as JSON")
    sim.add_argument("--save", type=Path, metavar="FILE.npz", help="write the time histories")
    sim.add_argument("--overwrite", action="store_true", help="allow --save to replace a file")

    rep = sub.add_parser(
        "reproduce",
        help="regenerate the paper's Figs. 7-14 and a report",
        description="Run the paper's studies (bridge DMF, bridge under wind alone, cabin "
        "acceleration histories, RMS and PSD on the ground and on the bridge, with and without "
        "wind), write PNG figures and DIR/report.md comparing each of the paper's findings with "
        "the numbers obtained. Needs matplotlib (pip install 'maglev_env[plots]'). The full grid "
        "takes about 15-20 minutes on two cores with the default seeds; --quick about 1.",
    )
    rep.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder")
    rep.add_argument(
        "--quick",
        action="store_true",
        help="reduced grid: 5 speeds, 1 seed, 300 s wind-alone records",
    )
    rep.add_argument(
        "--seeds",
        type=int,
        default=None,
        metavar="N",
        help="roughness / wind samples, seeds 0..N-1 (default 10, or 1 with --quick)",
    )
    rep.add_argument(
        "--limit-curve",
        type=Path,
        metavar="FILE.csv",
        help="PSD limit curve to draw and check (columns frequency_hz,psd in (m/s^2)^2/Hz), "
        "e.g. the UTACV criterion; none is shipped",
    )
    rep.add_argument(
        "--overwrite", action="store_true", help="allow writing into a non-empty --out folder"
    )
    from .studies import bench  # imported here: it measures the environments too

    bench.add_parser(sub)
    return parser


def _bridge(path: Path | None) -> ModalBridge:
    if path is None:
        return paper_bridge()
    try:
        return ModalBridge.from_file(path)
    except BridgeFileError as exc:
        raise UsageError(str(exc)) from None


def _vehicle(load: float):
    try:
        return UTM01.with_load(load)
    except ValueError:
        raise UsageError(
            f"--load must be in [0, 1] (0 empty, 1 fully loaded), got {load}"
        ) from None


def _cmd_modes(args: argparse.Namespace) -> int:
    vehicle = _vehicle(args.load)
    bridge = _bridge(args.bridge_file)
    data = {
        "vehicle": [{"name": m.name, "frequency_hz": m.frequency_hz} for m in utm01_modes(vehicle)],
        "bridge": [
            {"name": name, "frequency_hz": float(f), "damping_ratio": float(z)}
            for name, f, z in zip(
                bridge.mode_names, bridge.frequencies_hz, bridge.damping_ratios, strict=True
            )
        ],
    }
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    print("Vehicle alone on a rigid guideway (UTM-01)")
    for m in data["vehicle"]:
        print(f"  {m['name']:<28s} {m['frequency_hz']:8.3f} Hz")
    print(f"Bridge: {bridge.name}")
    for m in data["bridge"]:
        print(f"  {m['name']:<28s} {m['frequency_hz']:8.3f} Hz   zeta {m['damping_ratio']:.3f}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    try:
        check_speed_kmh(args.speed_kmh, "--speed-kmh")
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    config = SimulationConfig(vehicle=_vehicle(args.load))
    if args.max_steps is not None:
        try:
            config = replace(config, max_steps=args.max_steps)
        except ValueError as exc:
            raise UsageError(f"--{str(exc).replace('_', '-', 1)}") from None
    if not 0.0 <= args.wind_speed <= config.wind.max_mean_speed_m_s:
        raise UsageError(
            f"--wind-speed must be in [0, {config.wind.max_mean_speed_m_s:g}] m/s, "
            f"got {args.wind_speed:g}"
        )
    if args.seed < 0:
        raise UsageError(f"--seed must be an integer >= 0, got {args.seed}")
    if args.save is not None:
        target = (
            args.save
            if args.save.suffix == ".npz"
            else args.save.with_name(args.save.name + ".npz")
        )
        if target.is_dir():
            raise UsageError(f"--save: {target} is a folder")
        if target.exists() and not args.overwrite:
            raise UsageError(f"--save: {target} exists; pass --overwrite to replace it")
        if not target.parent.exists():
            raise UsageError(f"--save: folder {target.parent} does not exist")
        try:  # now, not after the whole crossing
            check_writable(target.parent)
        except OSError as exc:
            raise UsageError(f"--save: {exc}") from None
    bridge = _bridge(args.bridge_file) if args.bridge_file is not None else None
    if args.dt is not None:
        try:
            config = replace(config, dt_s=args.dt)
        except ValueError as exc:
            raise UsageError(f"--dt: {exc}") from None
    scenario = Scenario(
        case=args.case, speed_kmh=args.speed_kmh, wind_speed=args.wind_speed, seed=args.seed
    )
    try:
        crossing = Crossing(scenario, config, bridge)
    except ValueError as exc:
        message = str(exc)
        if message.startswith("dt must"):
            message = "--" + message
        elif "max_steps" in message:
            message += "; pass --max-steps"
        raise UsageError(message) from None
    start = time.perf_counter()
    result = crossing.run()
    wall = time.perf_counter() - start
    summary = result.summary()
    summary["wall_time_s"] = wall
    if args.save is not None:
        try:
            summary["saved"] = str(save_result(result, args.save, overwrite=args.overwrite))
        except OSError as exc:  # e.g. the file appeared or the disk filled up meanwhile
            raise UsageError(f"--save: {exc}") from None
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for key, value in summary.items():
            shown = f"{value:.6g}" if isinstance(value, float) else str(value)
            print(f"{key:<34s} {shown}")
    if not scenario.windy and args.wind_speed and not args.json:
        print(f"note: case {scenario.case} has no wind; --wind-speed was ignored", file=sys.stderr)
    return 0


def _command_line(args: argparse.Namespace) -> str:
    """The command as typed when run from a shell, else rebuilt from the parsed arguments."""
    prog = Path(sys.argv[0]).name if sys.argv else "maglev-env"
    prog = "python -m maglev_env" if prog == "__main__.py" else prog
    if sys.argv[1:2] == ["reproduce"]:
        return f"{prog} {shlex.join(sys.argv[1:])}"
    parts = ["maglev-env", "reproduce", "--out", str(args.out)]
    parts += ["--quick"] if args.quick else []
    parts += ["--seeds", str(args.seeds)] if args.seeds is not None else []
    parts += ["--limit-curve", str(args.limit_curve)] if args.limit_curve is not None else []
    parts += ["--overwrite"] if args.overwrite else []
    return shlex.join(parts)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    if args.seeds is not None and args.seeds < 1:
        raise UsageError(f"--seeds must be an integer >= 1, got {args.seeds}")
    try:
        check_output_dir(args.out, args.overwrite)
    except (FileExistsError, NotADirectoryError) as exc:
        raise UsageError(f"--out: {exc}") from None
    if args.limit_curve is not None:
        try:
            load_limit_curve(args.limit_curve)
        except ValueError as exc:
            raise UsageError(f"--limit-curve: {exc}") from None
    grid = ReproductionGrid.quick() if args.quick else ReproductionGrid.full()
    if args.seeds is not None:
        grid = replace(grid, seeds=args.seeds)
    start = time.perf_counter()
    try:
        report = reproduce(
            grid,
            args.out,
            limit_curve=args.limit_curve,
            command_line=_command_line(args),
            overwrite=args.overwrite,
        )
    except ImportError as exc:
        raise UsageError(str(exc)) from None
    print(f"wrote {report} ({time.perf_counter() - start:.0f} s)")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``maglev-env``; returns the exit status."""
    parser = _build_parser()
    args = parser.parse_args(argv)
    handlers = {"modes": _cmd_modes, "simulate": _cmd_simulate, "reproduce": _cmd_reproduce}
    if args.command == "bench":
        from .studies import bench  # on use, as in _build_parser

        return bench.run(args)
    try:
        return handlers[args.command](args)
    except UsageError as exc:
        print(f"maglev-env {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
