"""The benchmark's run: every controller on every scenario, the outputs written, and the
command line ``python -m agents.benchmark`` (its documentation: :mod:`agents.benchmark`)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from maglev_env.fileio import atomic_path, atomic_write_text
from maglev_env.physics.levitation import SUSPENSIONS
from maglev_env.task import TaskConfig

from ..runfolder import (
    SCHEDULE_FILE,
    RunFolderError,
    check_creatable,
    hold,
    read_config,
    read_schedule,
)
from .episodes import (
    Trace,
    _controller_row,
    _episode_rows,
    _run_episodes,
    group_rows,
)
from .grid import draw_grid, parse_pair
from .outputs import (
    BenchmarkResult,
    _csv,
    _markdown,
    plain,
    plot_bars,
    plot_psd,
    plot_timeseries,
)
from .specs import (
    CONTROLLER_ENV_KEYS,
    DEFAULT_OUT,
    DEFAULT_SCENARIOS,
    DEFAULT_SEED,
    SCENARIO_KEYS,
    BenchmarkError,
    ControllerSpec,
    ControllerUnavailable,
    Scenario,
    _SB3Factory,
    make_scenario,
    parse_controllers,
    parse_scenarios,
    passive_spec,
    sb3_spec,
    scheduled_spec,
)

# -- the benchmark ------------------------------------------------------------------------------


def check_out(out: Path, overwrite: bool) -> None:
    """Check ``out`` as :func:`prepare_out` would use it; writes nothing. BenchmarkError (one
    line) for a file, a folder under a file, a non-empty folder without ``overwrite`` or a
    location that cannot be written."""
    if out.exists() and not out.is_dir():
        raise BenchmarkError(f"--out {out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise BenchmarkError(f"output folder {out} is not empty; pass --overwrite to replace")
    try:
        check_creatable(out)
    except RunFolderError as exc:
        raise BenchmarkError(str(exc)) from None


def prepare_out(out: Path, overwrite: bool) -> None:
    """Create ``out``; refuse a non-empty folder unless ``overwrite`` (files are replaced)."""
    check_out(out, overwrite)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BenchmarkError(
            f"--out {out}: cannot make the folder: {exc.strerror or exc}"
        ) from None


@dataclass
class _Collected:
    """What the runs of every scenario add up to."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    episodes: list[dict[str, Any]] = field(default_factory=list)
    unavailable: list[dict[str, str]] = field(default_factory=list)
    traces: dict[tuple[str, str], list[Trace]] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)  # import failures hold for every scenario


def benchmark(
    controllers: Sequence[ControllerSpec],
    scenarios: Sequence[Scenario],
    episodes: int = 2,
    seed: int = DEFAULT_SEED,
    out: str | Path | None = None,
    overwrite: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
    figures: bool = True,
    command: str | None = None,
    log: Callable[[str], None] | None = None,
    run_past_band_exit: bool = True,
) -> BenchmarkResult:
    """Run every controller on every scenario for ``episodes`` seeded episodes.

    Args:
        controllers: specs (:func:`parse_controllers`, or custom ones); passive is added first
            when missing, as the reference of the reductions.
        scenarios: the first one is the headline (time-history figure).
        episodes: episodes per controller and scenario, seeds ``seed``, ``seed + 1``, ...
        seed: first seed (default 1_000_000, held out from training).
        out: folder for results.md/.csv/.json and the figures; None writes nothing.
        overwrite: allow a non-empty ``out``.
        env_kwargs: TaskConfig fields for every controller's environment (e.g. ``simulation``
            for another route); the scenario and the controllers' own options take precedence.
        figures: draw the figures (with ``out``).
        command: the command line recorded in results.md.
        log: progress messages (e.g. ``print`` to stderr).
        run_past_band_exit: run every crossing to its end (``terminate_on_band_exit=False``:
            band exits are recorded), so that all controllers cover the same track; False
            ends an episode at its band exit, as in training.
    """
    base = _base_env_kwargs(episodes, scenarios, env_kwargs, run_past_band_exit)
    specs = list(controllers)
    _common_estimator_settle(base, specs)
    if not any(s.name == "passive" for s in specs):
        specs.insert(0, passive_spec())
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        prepare_out(out_path, overwrite)
    say = log or (lambda _msg: None)
    seeds = [seed + k for k in range(episodes)]
    start = time.perf_counter()
    collected = _Collected()
    for sc in scenarios:
        _run_scenario(sc, specs, base, seeds, collected, say)
    rows = collected.rows + group_rows(collected.rows, specs)
    result = BenchmarkResult(
        rows=rows,
        episodes=collected.episodes,
        unavailable=collected.unavailable,
        scenarios=list(scenarios),
        seeds=seeds,
        controllers=[
            {"name": s.name, "description": s.description, "env_kwargs": s.env_kwargs}
            for s in specs
        ],
        command=command or "agents.benchmark.benchmark(...)",
        runtime_s=time.perf_counter() - start,
        env_kwargs=base,
        out=out_path,
        traces=collected.traces,
    )
    if out_path is not None:
        write_outputs(result, out_path, figures)
    return result


def _base_env_kwargs(
    episodes: int,
    scenarios: Sequence[Scenario],
    env_kwargs: Mapping[str, Any] | None,
    run_past_band_exit: bool,
) -> dict[str, Any]:
    """The checked arguments of :func:`benchmark`: the options every environment gets."""
    if not (isinstance(episodes, int) and episodes >= 1):
        raise BenchmarkError(f"episodes must be an integer >= 1, got {episodes!r}")
    if not scenarios:
        raise BenchmarkError("no scenario given")
    base = dict(env_kwargs or {})
    bad = set(base) & {*SCENARIO_KEYS, "on_bridge"}
    if bad:
        raise BenchmarkError(f"env_kwargs must not set {sorted(bad)}: scenarios set them")
    base.setdefault("terminate_on_band_exit", not run_past_band_exit)
    return base


def _common_estimator_settle(base: dict[str, Any], specs: Sequence[ControllerSpec]) -> None:
    """Every controller's crossings start alike (``TaskConfig.estimator_settle_s``): as given
    in ``env_kwargs``, else as the trained controllers were trained (they must agree), else
    the default; written into ``base``."""
    key = "estimator_settle_s"
    if key in base:
        return
    given = [(s.name, float(s.env_kwargs[key])) for s in specs if key in s.env_kwargs]
    if len({value for _, value in given}) > 1:
        listed = ", ".join(f"{name}: {value:g} s" for name, value in given)
        raise BenchmarkError(
            f"controllers trained with different estimator_settle_s ({listed}): choose one "
            f"for every controller (--estimator-settle)"
        )
    if given:
        base[key] = given[0][1]


def _run_scenario(
    sc: Scenario,
    specs: Sequence[ControllerSpec],
    base: Mapping[str, Any],
    seeds: Sequence[int],
    collected: _Collected,
    say: Callable[[str], None],
) -> None:
    """Every controller on one scenario; passive runs first, as the reductions' reference."""
    passive_row: dict[str, Any] | None = None
    passive_eps: dict[int, dict[str, Any]] = {}
    for spec in specs:
        if spec.name in collected.failed:
            collected.unavailable.append(
                {"controller": spec.name, "scenario": sc.name, "error": collected.failed[spec.name]}
            )
            continue
        t0 = time.perf_counter()
        try:
            eps = _run_episodes(spec, sc, base, seeds)
        except ControllerUnavailable as exc:
            msg = str(exc)
            if isinstance(exc.__cause__, (ImportError, AttributeError)):
                collected.failed[spec.name] = msg
            collected.unavailable.append(
                {"controller": spec.name, "scenario": sc.name, "error": msg}
            )
            say(f"{spec.name} unavailable on {sc.name}: {msg}")
            continue
        except Exception as exc:  # a controller's own failure must not lose the others
            if spec.name == "passive":
                raise
            msg = f"{type(exc).__name__}: {exc}"
            collected.unavailable.append(
                {"controller": spec.name, "scenario": sc.name, "error": msg}
            )
            say(f"{spec.name} failed on {sc.name}: {msg}")
            continue
        collected.traces[(spec.name, sc.name)] = [tr for _, tr, _ in eps]
        mine = _episode_rows(spec, sc, eps, passive_eps)
        collected.episodes.extend(mine)
        row = _controller_row(spec, sc, seeds, mine, passive_row)
        if spec.name == "passive":
            passive_row = row
        collected.rows.append(row)
        say(
            f"{spec.name:>10s} {sc.name:<16s} {len(seeds)} ep, "
            f"Wk {row['cabin_vertical_awk']:.4f} m/s^2, "
            f"{row['gap_terminations']} gap term., {time.perf_counter() - t0:.1f} s"
        )


# -- outputs ------------------------------------------------------------------------------------


def write_outputs(result: BenchmarkResult, out: Path, figures: bool = True) -> None:
    """results.md, results.csv, results.json and (``figures``) the three figures in ``out``.

    Each file is written under a temporary name and renamed over the old one when complete,
    so an interrupted or failing write leaves the previous file, never a truncated one.
    """
    atomic_write_text(out / "results.md", _markdown(result))
    atomic_write_text(out / "results.csv", _csv(result.rows))
    atomic_write_text(out / "results.json", json.dumps(result.to_json(), indent=2) + "\n")
    if figures and result.rows:
        for plot, name in (
            (plot_bars, "awk_bars.png"),
            (plot_psd, "psd_vertical.png"),
            (plot_timeseries, "timeseries_headline.png"),
        ):
            with atomic_path(out / name) as tmp:
                plot(result, tmp)


# -- a trained run ------------------------------------------------------------------------------


def benchmark_run(
    run_dir: str | Path,
    episodes: int = 3,
    seed: int = DEFAULT_SEED,
    out: str | Path | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> str:
    """Benchmark a train.py run's best (else final) model against passive on its evaluation
    scenario; writes the outputs to ``out`` (default RUN/benchmark, replaced) and returns the
    markdown table. RUN's lock (agents.runfolder) is held while it writes RUN/benchmark (the
    lock of ``out`` for another folder)."""
    run = Path(run_dir)
    with hold(run if out is None else out, "agents.benchmark", "run folder"):
        if (run / SCHEDULE_FILE).is_file():
            return _benchmark_scheduled(run, episodes, seed, out, env_kwargs)
        return _benchmark_one(run, episodes, seed, out, env_kwargs)


def _benchmark_one(
    run: Path,
    episodes: int,
    seed: int,
    out: str | Path | None,
    env_kwargs: Mapping[str, Any] | None,
) -> str:
    config = run / "config.yml"
    if not config.is_file():
        raise BenchmarkError(f"{run} has no config.yml")
    try:
        cfg = read_config(config)
    except RunFolderError as exc:
        raise BenchmarkError(str(exc)) from None
    case = "ground" if str(cfg.env_id or "").startswith("MaglevGround") else "bridge"
    ev = dict(cfg.eval_env_kwargs or cfg.env_kwargs)
    defaults = TaskConfig()
    scenario = make_scenario(case, *(ev.get(k, getattr(defaults, k)) for k in SCENARIO_KEYS))
    # The run's evaluation crossing settings (gap limit, reward weights, ...) for every
    # controller; the model's sensing and actuation options come with its spec.
    base = {k: v for k, v in ev.items() if k not in (*SCENARIO_KEYS, *CONTROLLER_ENV_KEYS)}
    base.update(env_kwargs or {})
    spec = sb3_spec(cfg.algo, run)
    out_path = Path(out) if out is not None else run / "benchmark"
    result = benchmark(
        [passive_spec(), spec],
        [scenario],
        episodes,
        seed,
        out_path,
        overwrite=True,
        env_kwargs=base,
        command=f"agents.benchmark.benchmark_run({str(run)!r}, episodes={episodes}, seed={seed})",
    )
    head = (
        f"Benchmark on {scenario.name}, seeds {seed}..{seed + episodes - 1} (files in {out_path}):"
    )
    notes = [f"unavailable: {u['controller']}: {u['error']}" for u in result.unavailable]
    return "\n\n".join([head, result.markdown_table(), *notes])


def _benchmark_scheduled(
    run: Path,
    episodes: int,
    seed: int,
    out: str | Path | None,
    env_kwargs: Mapping[str, Any] | None,
) -> str:
    """benchmark_run of a scheduled run folder: the schedule against passive, skyhook and LQG
    on the plan's scenarios (default: the benchmark's default scenarios)."""
    try:
        _, _, record = read_schedule(run)
    except RunFolderError as exc:
        raise BenchmarkError(str(exc)) from None
    scenarios = parse_scenarios(record.get("scenarios") or DEFAULT_SCENARIOS)
    specs = [*parse_controllers("passive,skyhook,lqr"), scheduled_spec("scheduled", run)]
    out_path = Path(out) if out is not None else run / "benchmark"
    result = benchmark(
        specs,
        scenarios,
        episodes,
        seed,
        out_path,
        overwrite=True,
        env_kwargs=dict(env_kwargs or {}),
        command=f"agents.benchmark.benchmark_run({str(run)!r}, episodes={episodes}, seed={seed})",
    )
    head = (
        f"Benchmark on {', '.join(sc.name for sc in scenarios)}, seeds {seed}..."
        f"{seed + episodes - 1} (files in {out_path}):"
    )
    notes = [f"unavailable: {u['controller']}: {u['error']}" for u in result.unavailable]
    return "\n\n".join([head, result.markdown_table(), *notes])


# -- command line -------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="python -m agents.benchmark",
        description="Benchmark suspension controllers against the passive EMS on held-out "
        "crossings (see the docstring of agents/benchmark/__init__.py).",
    )
    p.add_argument(
        "--controllers",
        default="passive,skyhook,lqr",
        help="passive,skyhook,lqr,lqr-full,NAME=PATH (run folder or model .zip); "
        "default passive,skyhook,lqr",
    )
    p.add_argument(
        "--scenarios",
        default="default",
        help=f"case:km/h:m/s[:load],... or 'default' ({DEFAULT_SCENARIOS})",
    )
    p.add_argument(
        "--grid",
        type=int,
        default=None,
        metavar="N",
        help="instead of --scenarios: N scenarios drawn at random (agents/benchmark/grid.py), "
        "ground and bridge in turn, speeds and winds uniform in --grid-speed and --grid-wind",
    )
    p.add_argument("--grid-seed", type=int, default=None, help="seed of the --grid draw (required)")
    p.add_argument("--grid-speed", default="60,140", help="speed range of --grid, km/h (60,140)")
    p.add_argument("--grid-wind", default="0,25", help="mean wind range of --grid, m/s (0,25)")
    p.add_argument("--grid-load", default=None, help="payload range of --grid (default: none)")
    p.add_argument("--episodes", type=int, default=2, help="episodes per scenario (default 2)")
    p.add_argument(
        "--seed",
        type=int,
        default=DEFAULT_SEED,
        help=f"first seed (default {DEFAULT_SEED}; training uses seeds < 100000)",
    )
    p.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output folder")
    p.add_argument("--json", action="store_true", help="print the result rows as JSON")
    p.add_argument("--overwrite", action="store_true", help="write into a non-empty --out")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument(
        "--suspension",
        choices=SUSPENSIONS,
        default="linear",
        help="the vertical primary suspension of every environment: linear (the paper's "
        "spring and dashpot, default) or ems (the nonlinear magnets, docs/ems.md)",
    )
    p.add_argument(
        "--estimator-settle",
        type=float,
        default=None,
        metavar="S",
        help="every controller's on-board Kalman filters start a crossing settled S seconds "
        "on its first sensor frame (TaskConfig.estimator_settle_s, 0-600); default: as the "
        "trained controllers were trained (they must agree), else 0",
    )
    return p


def _cli_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """The options of every environment given on the command line; the defaults are left
    out, so that the recorded options stay as they were before each option."""
    kwargs: dict[str, Any] = {}
    if args.suspension != "linear":
        kwargs["suspension"] = args.suspension
    if args.estimator_settle is not None:
        kwargs["estimator_settle_s"] = args.estimator_settle
    return kwargs


def _scenarios_of(args: argparse.Namespace) -> list[Scenario]:
    """The scenarios of ``--scenarios``, or of ``--grid`` with its seed and ranges."""
    grid_options = ("grid_seed", "grid_load")
    if args.grid is None:
        given = [name for name in grid_options if getattr(args, name) is not None]
        if given:
            raise BenchmarkError(f"--{given[0].replace('_', '-')} needs --grid N")
        text = DEFAULT_SCENARIOS if args.scenarios == "default" else args.scenarios
        return parse_scenarios(text)
    if args.scenarios != "default":
        raise BenchmarkError("--grid and --scenarios exclude each other: give one")
    if args.grid_seed is None:
        raise BenchmarkError("--grid needs --grid-seed S (the grid's seed, recorded with it)")
    load = None if args.grid_load is None else parse_pair(args.grid_load, "--grid-load")
    return draw_grid(
        args.grid,
        args.grid_seed,
        parse_pair(args.grid_speed, "--grid-speed"),
        parse_pair(args.grid_wind, "--grid-wind"),
        load,
    )


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    prog = "python -m agents.benchmark"
    argv_list = list(sys.argv[1:] if argv is None else argv)
    try:
        if args.episodes < 1:
            raise BenchmarkError(f"--episodes must be >= 1, got {args.episodes}")
        if args.seed < 0:
            raise BenchmarkError(f"--seed must be >= 0, got {args.seed}")
        scenarios = _scenarios_of(args)
        specs = parse_controllers(args.controllers)
        check_out(args.out, args.overwrite)
        with hold(args.out, "agents.benchmark"):  # one benchmark at a time writes --out
            prepare_out(args.out, args.overwrite)
            return _run(args, specs, scenarios, prog, argv_list)
    except (BenchmarkError, RunFolderError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2


def _run(
    args: argparse.Namespace,
    specs: list[ControllerSpec],
    scenarios: list[Scenario],
    prog: str,
    argv_list: list[str],
) -> int:
    if any(isinstance(s.make, _SB3Factory) for s in specs):
        import torch  # on use: the torch of the train extra, needed by SB3 models only

        torch.set_num_threads(1)  # one observation at a time: threads only add overhead
    try:
        result = benchmark(
            specs,
            scenarios,
            args.episodes,
            args.seed,
            args.out,
            overwrite=True,
            figures=not args.no_figures,
            command=" ".join([prog, *argv_list]),
            log=lambda msg: print(msg, file=sys.stderr),
            # The default leaves the recorded options as they were before the option.
            env_kwargs=_cli_env_kwargs(args),
        )
    except BenchmarkError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # e.g. the output folder became unwritable or the disk filled up
        print(f"{prog}: error: writing the results: {exc}", file=sys.stderr)
        return 1
    for u in {u["controller"]: u for u in result.unavailable}.values():
        print(f"{prog}: warning: {u['controller']} unavailable: {u['error']}", file=sys.stderr)
    if args.json:
        print(json.dumps(plain(result.rows), indent=2))
    else:
        print(result.markdown_table())
        print(f"\nfiles in {args.out}/ ({result.runtime_s:.0f} s)")
    # A model that ran in no scenario leaves a table of the baselines alone: a failure.
    ran = {row["controller"] for row in result.rows}
    lost = [s.name for s in specs if isinstance(s.make, _SB3Factory) and s.name not in ran]
    if lost:
        print(f"{prog}: error: {', '.join(lost)} ran in no scenario (see above)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
