"""Hyperparameter sweeps and multi-seed training on Ray Tune, scored on the held-out benchmark.

    python -m agents.sweep agents/sweeps/reward_weights.yml          # all cores of this machine
    python -m agents.sweep --quick                                   # 2 configs x 2 seeds, ~2 min
    python -m agents.sweep SWEEP.yml --address auto --storage /shared/tune --out /shared/sweep

Each trial is one ``train.py`` run (a subprocess, one CPU, one thread) in its own run folder,
then :func:`agents.benchmark.benchmark` of that run against the passive suspension on the
sweep's scenarios and held-out seeds. The trials of one configuration differ only in the
training seed; the results are one table per configuration with, per scenario, the mean over
the seeds and its 95 % bootstrap interval (:func:`agents.benchmark.seed_interval`) of the
Wk-weighted r.m.s. cabin acceleration, of its reduction against passive, the band exits and
the training wall time, and a plot of the reductions. Every configuration is recorded.

The sweep file (YAML)::

    name: reward_weights          # optional; default: the file name
    algo: ppo                     # ppo, sac or td3
    env_id: MaglevGround-v1       # an id train.py accepts
    config: agents/hyperparams/ppo.yml   # optional: train.py's --config (default ALGO.yml)
    overrides:                    # optional: merged into the hyperparameter entry of env_id
      n_envs: 8
      env_kwargs: {w_effort: 0.001}
    grid:                         # optional: every combination is a configuration
      env_kwargs.w_gap: [0.01, 0.1]      # dotted keys reach into nested mappings
      learning_rate: [1.0e-4, 3.0e-4]
    search:                       # instead of grid: Optuna (TPE) over a space
      num_samples: 16             #   configurations tried
      seed: 0                     #   optional: the sampler's seed
      max_concurrent: 4           #   optional
      space:
        learning_rate: {loguniform: [1.0e-5, 1.0e-3]}
        env_kwargs.w_gap: {choice: [0.01, 0.1, 0.5]}
        n_epochs: {int: [5, 20]}  #   integers, both ends included
        gamma: {uniform: [0.95, 0.999]}
    seeds: [0, 1, 2]              # training seeds (or a count N: 0..N-1), below 100000
    total_timesteps: 200000       # optional: else the hyperparameter file's
    benchmark:                    # optional: the benchmark's defaults otherwise
      scenarios: default          #   or "ground:100:20,bridge:60:0" or a list
      episodes: 2
      seed: 1000000               #   first held-out seed
      env_kwargs: {}              #   TaskConfig fields for every controller's crossing

Without grid and search the sweep trains the one configuration (overrides) on every seed. With
``search``, Optuna proposes each configuration (metric: the mean Wk reduction over the
scenarios and seeds, maximised) and one trial trains all of its seeds in turn. Every
configuration is checked with train.py's own checks before anything runs; a bad sweep file
stops with one line naming the key (exit status 2). A trial runs train.py on the hyperparameter
file with ``--set`` for each value its configuration changes (the overrides, the swept values,
``total_timesteps``); its ``config.yml`` records them under ``set``, and a trial whose recorded
hyperparameters differ from the plan (a file changed since) fails.

Output folder (``--out``, default runs/sweeps/NAME): ``sweep.json`` (the resolved plan),
``trials/CONFIG/seedS/`` (the train.py run folder ``run/``, its log ``train.log``, the
benchmark in ``benchmark/`` and ``result.json`` once the trial is done),
``results.md`` / ``results.csv`` / ``results.json`` and ``reduction.png``; Tune's experiment
state goes to ``--storage`` (default OUT/tune).

One driver at a time writes an output folder: it holds the folder's lock (agents.runfolder),
and a second one on the same ``--out`` (a resume while the sweep still runs) is refused in one
line. Ctrl-C stops the sweep (the tables of the finished trials are written, exit status 130); the
same command started again resumes it (``Tuner.restore``): finished trials are not rerun, the
interrupted ones start again. A finished trial's ``result.json`` is also reused by any later
attempt of the same trial. On a cluster (``--address``), the code is shipped to the workers
(Ray's ``working_dir``), and ``--out`` and ``--storage`` must be paths every node can write
(a shared file system; ``--storage`` may also be a URI such as s3://bucket/path); a ``config``
outside the repository must be readable on every node.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

from ._sweep_file import (
    BENCHMARK_KEYS,
    DISTRIBUTIONS,
    MAX_TRAINING_SEED,
    PROG,
    REPO_ROOT,
    SEARCH_KEYS,
    TOP_KEYS,
    Sweep,
    SweepError,
    base_entry,
    check_benchmark_env_kwargs,
    check_entry,
    config_arg,
    config_id,
    deep_merge,
    entry_for,
    file_entry,
    get_dotted,
    grid_configurations,
    load_sweep,
    make_plan,
    n_trials,
    overrides_for,
    params_label,
    parse_sweep,
    plan_hash,
    quick_sweep,
    set_dotted,
)
from ._sweep_results import (
    config_tables,
    csv_text,
    markdown,
    plot_reductions,
    write_results,
)
from ._sweep_tune import (
    METRIC,
    SWEEP_KIND,
    THREAD_ENV,
    TRAINED,
    WORKING_DIR_EXCLUDES,
    TrialError,
    _param_space,
    _trial_label,
    _trial_name,
    prepare_out,
    run_sweep,
    run_trial,
    summarise,
    train_and_score,
    trial_config,
)

__all__ = [
    "BENCHMARK_KEYS",
    "DISTRIBUTIONS",
    "MAX_TRAINING_SEED",
    "METRIC",
    "PROG",
    "REPO_ROOT",
    "SEARCH_KEYS",
    "SWEEP_KIND",
    "THREAD_ENV",
    "TOP_KEYS",
    "TRAINED",
    "WORKING_DIR_EXCLUDES",
    "Sweep",
    "SweepError",
    "TrialError",
    # Used by the tests (_param_space) and named by the Tune experiment state that a
    # resumed sweep reads back (_trial_name, _trial_label).
    "_param_space",
    "_trial_label",
    "_trial_name",
    "base_entry",
    "check_benchmark_env_kwargs",
    "check_entry",
    "config_arg",
    "config_id",
    "config_tables",
    "csv_text",
    "deep_merge",
    "entry_for",
    "file_entry",
    "get_dotted",
    "grid_configurations",
    "load_sweep",
    "make_plan",
    "markdown",
    "n_trials",
    "overrides_for",
    "params_label",
    "parse_sweep",
    "plan_hash",
    "plot_reductions",
    "prepare_out",
    "quick_sweep",
    "run_sweep",
    "run_trial",
    "set_dotted",
    "summarise",
    "train_and_score",
    "trial_config",
    "write_results",
]


# -- command line ------------------------------------------------------------------------------


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog=PROG,
        description="Hyperparameter sweeps and multi-seed training on Ray Tune, each trial a "
        "train.py run scored on the held-out benchmark (see the module docstring of "
        "agents/sweep.py for the sweep file).",
    )
    p.add_argument("sweep_file", nargs="?", type=Path, help="the sweep file (YAML)")
    p.add_argument(
        "--check",
        action="store_true",
        help="check the sweep file and list its configurations; runs nothing",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="a tiny built-in sweep (2 configurations x 2 seeds, 2048 steps each)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default runs/sweeps/NAME); the same folder resumes",
    )
    p.add_argument(
        "--address",
        default=None,
        help="an existing Ray cluster (e.g. auto or ray://host:10001); default: a "
        "local Ray on this machine",
    )
    p.add_argument(
        "--storage",
        default=None,
        help="Tune's storage_path, shared by every node on a cluster (default OUT/tune)",
    )
    p.add_argument(
        "--cpus",
        type=int,
        default=None,
        help="CPUs of the local Ray, one trial each (default: all cores)",
    )
    p.add_argument(
        "--verbose",
        type=int,
        choices=(0, 1, 2),
        default=0,
        help="Tune's own status output (default 0: the sweep's progress lines only)",
    )
    p.add_argument(
        "--status-every",
        type=float,
        default=60.0,
        help="seconds between progress status lines (default 60)",
    )
    return p


def describe(plan: Mapping[str, Any]) -> str:
    """What ``--check`` prints: the configurations (or the search space) and the trials."""
    bench = plan["benchmark"]
    lines = [
        f"sweep {plan['name']}: {plan['algo'].upper()} on {plan['env_id']}, seeds "
        f"{', '.join(map(str, plan['seeds']))}, {n_trials(plan)} trial(s)",
        f"benchmark: {bench['scenarios']}, {bench['episodes']} episode(s) from seed "
        f"{bench['seed']}",
    ]
    if plan["mode"] == "grid":
        for cid, spec in plan["configs"].items():
            steps = spec["entry"].get("total_timesteps", "default")
            lines.append(f"  {cid}: {params_label(spec['params'])} ({steps} steps)")
    else:
        search = plan["search"]
        lines.append(
            f"  Optuna: {search['num_samples']} configurations, sampler seed "
            f"{search['seed']}, every seed of each in one trial"
        )
        lines += [f"  {key}: {spec}" for key, spec in search["space"].items()]
    return "\n".join(lines)


def _require_tune(plan: Mapping[str, Any]) -> None:
    try:
        import ray  # noqa: F401
        from ray import tune  # noqa: F401

        if plan["mode"] == "search":
            import optuna  # noqa: F401
    except ImportError as exc:
        raise SweepError(
            f"{exc.name or 'ray'} is not installed: pip install -e '.[train,sweep]'"
        ) from None


def main(argv: Sequence[str] | None = None) -> int:
    from .runfolder import RunFolderError, check_creatable, hold

    args = _parser().parse_args(argv)
    argv_list = list(sys.argv[1:] if argv is None else argv)
    command = " ".join([PROG, *argv_list])
    start = time.monotonic()
    try:
        if args.quick == (args.sweep_file is not None):
            raise SweepError("give a sweep file or --quick (one of them)")
        if args.cpus is not None and args.cpus < 1:
            raise SweepError(f"--cpus must be >= 1, got {args.cpus}")
        if args.cpus is not None and args.address is not None:
            raise SweepError("--cpus applies to the local Ray; a cluster has its own")
        sweep = quick_sweep() if args.quick else load_sweep(args.sweep_file)
        plan = make_plan(sweep)
        if args.check:
            print(describe(plan))
            return 0
        _require_tune(plan)
        out = args.out if args.out is not None else Path("runs") / "sweeps" / sweep.name
        check_creatable(out)
        # One driver at a time: a second one on the same --out (a resume while the sweep
        # still runs) is refused.
        with hold(out, PROG):
            resumed = prepare_out(out, plan)
            return _run(plan, out, args, command, start, resumed)
    except (SweepError, RunFolderError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2


def _run(
    plan: dict[str, Any],
    out: Path,
    args: argparse.Namespace,
    command: str,
    start: float,
    resumed: bool,
) -> int:
    if resumed:
        print(f"[sweep] {out} was started before: resuming", flush=True)
    records, failures, unfinished = run_sweep(
        plan, out, args.address, args.storage, args.cpus, args.verbose, args.status_every
    )
    text = write_results(
        out.absolute(), plan, records, failures, unfinished, command, time.monotonic() - start
    )
    print(text)
    print(f"files in {out}/ ({time.monotonic() - start:.0f} s)")
    if unfinished:
        print(
            f"{PROG}: {unfinished} trial(s) unfinished; run the same command to resume",
            file=sys.stderr,
        )
        return 130
    if failures:
        print(f"{PROG}: {len(failures)} trial(s) failed (see results.md)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
