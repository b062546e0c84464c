"""Copy a train.py run folder into a small, committable pretrained-policy folder and benchmark it.

    python -m agents.publish runs/NAME agents/pretrained/NAME [--episodes 8] [--overwrite]

Kept: ``config.yml`` (command, seed, hyperparameters, versions), the selected model
(``best_model.zip``, else ``final_model.zip``), ``vecnormalize.npz`` and ``vecnormalize.pkl``,
``evaluations.npz``, ``monitor.csv``, ``training.json`` and ``learning_curve.png``; left out:
checkpoints and tensorboard logs. A scheduled run folder (``train.py --schedule``) is published
as its ``schedule.yml`` and the same files of each expert, in ``DEST/experts/NAME``. Then the
benchmark (agents.benchmark, held-out seeds from
1,000,000) of the published policy against passive, skyhook and LQR on the default scenarios
goes to ``DEST/benchmark`` (its results.md records the command).

DEST is marked as a published folder (maglev_env.fileio). It must not be RUN, lie inside RUN or
contain it; ``--overwrite`` replaces only a published folder (marked, or holding only the files
listed above), and only once the new copy is complete.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path

from maglev_env.fileio import (
    OutputFolderError,
    check_output_folder,
    make_temp_folder,
    replace_folder,
)

from .benchmark import DEFAULT_SCENARIOS, DEFAULT_SEED, MODEL_FILES
from .scheduled import EXPERTS_DIR, SCHEDULE_FILE, read_schedule

REPO_ROOT = Path(__file__).resolve().parents[1]
PUBLISHED_KIND = "published"  # the kind of marker of a published folder
KEEP = (
    "config.yml",
    "vecnormalize.npz",
    "vecnormalize.pkl",
    "evaluations.npz",
    "monitor.csv",
    "training.json",
    "learning_curve.png",
)


# What a published folder holds: a folder with only these may be replaced without a marker.
LAYOUT = (*KEEP, *MODEL_FILES, "benchmark", SCHEDULE_FILE, EXPERTS_DIR)


def check_apart(run: Path, dest: Path) -> None:
    """Refuse a DEST that is RUN, lies inside it or contains it (replacing it deletes RUN)."""
    r, d = run.resolve(), dest.resolve()
    if d == r:
        raise OutputFolderError(f"DEST {dest} is the run folder {run} itself; name a new folder")
    if r in d.parents:
        raise OutputFolderError(f"DEST {dest} is inside the run folder {run}; name a new folder")
    if d in r.parents:
        raise OutputFolderError(
            f"the run folder {run} is inside DEST {dest}: replacing DEST would delete it"
        )


def publish(run: Path, dest: Path, overwrite: bool = False) -> Path:
    """Copy the files of ``run`` listed in the module docstring to ``dest``; returns the model
    (a scheduled run: its ``schedule.yml``).

    Raises FileNotFoundError (not a run folder), FileExistsError (a non-empty ``dest`` without
    ``overwrite``) or OutputFolderError (see the module docstring) before writing anything.
    """
    run, dest = Path(run), Path(dest)
    scheduled = (run / SCHEDULE_FILE).is_file()
    if scheduled:
        _, experts, _ = read_schedule(run)
        sources = [(run / SCHEDULE_FILE, Path(SCHEDULE_FILE))]
        for _, folder in experts:
            sources += _run_files(folder, folder.relative_to(run))
    else:
        sources = _run_files(run, Path("."))
    check_apart(run, dest)
    check_output_folder(
        dest, PUBLISHED_KIND, overwrite, "DEST", protected=(REPO_ROOT,), known_layout=LAYOUT
    )
    # Copied beside DEST and swapped in: an interrupted copy leaves the old DEST.
    tmp = make_temp_folder(dest, PUBLISHED_KIND, tool="agents.publish", source=str(run))
    try:
        for source, rel in sources:
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, tmp / rel)
        replace_folder(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest / sources[0][1]


def _run_files(run: Path, rel: Path) -> list[tuple[Path, Path]]:
    """(source, path in DEST) of the files kept from the train.py run folder ``run``, the
    selected model first."""
    if not (run / "config.yml").is_file():
        raise FileNotFoundError(f"{run} is not a train.py run folder (no config.yml)")
    model = next((run / f for f in MODEL_FILES[:2] if (run / f).is_file()), None)
    if model is None:
        raise FileNotFoundError(f"{run} holds neither {MODEL_FILES[0]} nor {MODEL_FILES[1]}")
    files = [(model, rel / model.name)]
    files += [(run / name, rel / name) for name in KEEP if (run / name).is_file()]
    return files


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m agents.publish", description=__doc__.split("\n")[0])
    p.add_argument("run", type=Path, help="train.py run folder")
    p.add_argument("dest", type=Path, help="destination, e.g. agents/pretrained/ppo_bridge")
    p.add_argument("--episodes", type=int, default=8, help="benchmark episodes per scenario")
    p.add_argument("--scenarios", default=DEFAULT_SCENARIOS)
    p.add_argument("--name", default=None, help="controller label (default: the algorithm)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing destination")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error("--episodes must be >= 1")
    try:
        publish(args.run, args.dest, args.overwrite)
    except (OSError, ValueError) as exc:
        print(f"agents.publish: error: {exc}", file=sys.stderr)
        return 2
    import yaml

    from .benchmark import main as benchmark_main

    if (args.dest / SCHEDULE_FILE).is_file():
        name = args.name or "scheduled"
    else:
        name = args.name or str(yaml.safe_load((args.dest / "config.yml").read_text())["algo"])
    bench_args = [
        "--controllers",
        f"passive,skyhook,lqr,{name}={args.dest}",
        "--scenarios",
        args.scenarios,
        "--episodes",
        str(args.episodes),
        "--seed",
        str(DEFAULT_SEED),
        "--out",
        str(args.dest / "benchmark"),
        "--overwrite",
    ]
    return benchmark_main(bench_args)


if __name__ == "__main__":
    sys.exit(main())
