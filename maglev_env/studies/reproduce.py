"""Regenerate the studies of Kwon et al. (2008), section 4 (Figs. 7-14), with this simulator.

:func:`reproduce` runs the grid of a :class:`ReproductionGrid` (vehicle speeds x mean wind speeds
x seeds, on the rigid ground and on the bridge, plus the bridge under wind alone), draws the
figures as PNG files and writes ``report.md``, which sets each finding of the paper next to the
numbers obtained here with a verdict. ``python -m maglev_env reproduce`` is the command line.

The bridge under wind alone (Figs. 9-10) has no vehicle, so it is not a crossing:
:func:`wind_alone_response` integrates the diagonal modal equations (Eq. 2)

    q_i'' + 2 (zeta_i + zeta_aero_i) w_i q_i' + w_i^2 q_i = F_i(t)

under the static plus buffeting modal forces F_i (Eq. 6-7) of one simulated wind field (Eq. 12)
on the nodes a crossing uses, with the aerodynamic damping zeta_aero_i of Eq. 5, by Newmark's
average-acceleration rule (:class:`~maglev_env.physics.newmark.NewmarkIntegrator`), starting at
rest in the static mean-wind deflection q_i = F_i,static / w_i^2. The dynamic displacement is the
displacement minus that static deflection, as in a crossing's summary.

Definitions used throughout (paper, section 4.2-4.4, unless stated):

- DMF = max |dynamic displacement| / max |static displacement under the vehicle weight| at the same
  point (:meth:`~maglev_env.physics.simulate.CrossingResult.summary`); with wind the static
  mean-wind deflection is removed from the dynamic displacement first.
- Peak and RMS cabin vertical acceleration are taken at the cabin centre while the vehicle centre
  is over the deck, 0 <= x <= L, in every case (on the ground too), so that the 2 x 100 m of rigid
  approach and exit, the same in all cases, do not dilute the difference between ground and bridge.
- PSDs are one-sided Welch estimates (:func:`~maglev_env.physics.metrics.one_sided_psd`) of the same
  section.

matplotlib is optional (extra ``plots``); it is imported only when figures are drawn.
"""

from __future__ import annotations

import csv
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from .. import __version__
from ..arrays import FloatArray
from ._reproduce_figures import FIG9_WINDOW_S as FIG9_WINDOW_S
from ._reproduce_figures import PLOTS_HINT as PLOTS_HINT
from ._reproduce_figures import PSD_PLOT_HZ as PSD_PLOT_HZ
from ._reproduce_figures import (
    _fig7,
    _fig8,
    _fig9,
    _fig10,
    _fig11,
    _fig12,
    _fig13,
    _fig14,
    _require_matplotlib,
)
from ._reproduce_findings import DMF_ONSET as DMF_ONSET
from ._reproduce_findings import Finding as Finding
from ._reproduce_findings import _findings, _observations
from ._reproduce_studies import (
    FULL_SPEEDS_KMH,
    ReproductionGrid,
    StudyData,
    WindAloneResponse,
    integrate_modal,
    run_studies,
    wind_alone_response,
)
from ._reproduce_studies import HUMP_BAND_HZ as HUMP_BAND_HZ
from ._reproduce_studies import HUMP_PROMINENCE as HUMP_PROMINENCE
from ._reproduce_studies import HUMP_VALLEY_FROM_HZ as HUMP_VALLEY_FROM_HZ
from ._reproduce_studies import LOW_BAND_HZ as LOW_BAND_HZ

__all__ = [
    "FULL_SPEEDS_KMH",
    "ReproductionGrid",
    "StudyData",
    "WindAloneResponse",
    "check_output_dir",
    "integrate_modal",
    "load_limit_curve",
    "reproduce",
    "run_studies",
    "wind_alone_response",
    "write_outputs",
]


# ------------------------------------------------------------------------------------------------
# Limit curve and output folder
# ------------------------------------------------------------------------------------------------


def load_limit_curve(path: str | Path) -> tuple[FloatArray, FloatArray]:
    """Read a PSD limit curve: CSV with two columns frequency_hz, psd ((m/s^2)^2/Hz).

    Blank lines and lines starting with ``#`` are skipped; a first row that is not numeric is
    taken as a header. Raises ValueError with a one-line message on a bad file.
    """
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"limit curve {str(p)!r} does not exist")
    rows: list[tuple[float, float]] = []
    lines = [(n, s.strip()) for n, s in enumerate(p.read_text().splitlines(), start=1)]
    lines = [(n, s) for n, s in lines if s and not s.startswith("#")]
    for i, (number, line) in enumerate(lines):
        cells = [c.strip() for c in line.split(",")]
        try:
            if len(cells) != 2:
                raise ValueError
            rows.append((float(cells[0]), float(cells[1])))
        except ValueError:
            if i == 0:
                continue  # header row
            raise ValueError(
                f"limit curve {str(p)!r}, line {number}: expected two numbers frequency_hz,psd"
            ) from None
    f = np.array([r[0] for r in rows])
    s = np.array([r[1] for r in rows])
    if f.size < 2:
        raise ValueError(f"limit curve {str(p)!r}: needs at least two rows frequency_hz,psd")
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(s))):
        raise ValueError(f"limit curve {str(p)!r}: values must be finite")
    if f[0] <= 0.0 or np.any(np.diff(f) <= 0.0):
        raise ValueError(f"limit curve {str(p)!r}: frequencies must be > 0 and increasing")
    if np.any(s <= 0.0):
        raise ValueError(f"limit curve {str(p)!r}: PSD values must be > 0")
    return f, s


def check_output_dir(path: str | Path, overwrite: bool) -> Path:
    """The output folder, refused if it is a file or a non-empty folder (unless ``overwrite``)."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out} exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise FileExistsError(f"{out} is not empty; pass --overwrite to write into it")
    return out


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _grid_lines(g: ReproductionGrid) -> list[str]:
    cfg = g.config
    return [
        f"- grid `{g.name}`: vehicle speeds {', '.join(f'{s:g}' for s in g.speeds_kmh)} km/h; "
        f"mean wind speeds {', '.join(f'{w:g}' for w in g.wind_speeds)} m/s; ground and bridge; "
        f"{g.n_crossings()} crossings",
        f"- seeds 0-{g.seeds - 1} (roughness and wind samples; the same seed gives the same "
        "roughness in every case)",
        f"- wind alone: {', '.join(f'{w:g}' for w in g.wind_alone_speeds)} m/s, "
        f"{g.wind_alone_duration_s:g} s per record, from rest in the static mean-wind "
        "deflection (nothing discarded)",
        f"- time histories (Figs. 7, 9, 12) show seed 0; Figs. 12 and 14 at "
        f"{g.focus_speed_kmh:g} km/h, strong wind {g.strong_wind:g} m/s",
        f"- route: {cfg.approach_m:g} m rigid approach, bridge, {cfg.exit_m:g} m rigid exit; "
        f"time step {cfg.dt_s:g} s; vehicle empty (Table 2)",
        "- cabin peak / RMS / PSD over the deck span (vehicle centre at 0 <= x <= 660 m) in every "
        "case; DMF as in the crossing summary (max dynamic over max static vehicle deflection)",
    ]


def write_outputs(
    data: StudyData,
    out_dir: str | Path,
    limit_curve: tuple[FloatArray, FloatArray] | None = None,
    limit_curve_name: str | None = None,
    command_line: str | None = None,
) -> Path:
    """Draw the figures, write ``report.md`` and the result tables into ``out_dir``."""
    _require_matplotlib()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "7": _fig7(data, out),
        "8": _fig8(data, out),
        "9": _fig9(data, out),
        "10": _fig10(data, out),
        "11": _fig11(data, out),
        "12": _fig12(data, out),
        "13": _fig13(data, out),
        "14": _fig14(data, out, limit_curve),
    }
    _write_csv(out / "crossings.csv", data.runs)
    _write_csv(out / "wind_alone.csv", data.wind_alone)
    findings, _ = _findings(data, limit_curve)

    stamp = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    command = command_line or "(called from Python: maglev_env.studies.reproduce.reproduce)"
    lines = [
        "# Reproduction of Kwon et al. (2008), section 4 (Figs. 7-14)",
        "",
        f"Command: `{command}`",
        "",
        f"- date: {stamp}; maglev_env {__version__}; run time {data.wall_time_s / 60:.1f} min",
        *_grid_lines(data.grid),
    ]
    if limit_curve is not None:
        lines.append(
            f"- PSD limit curve: {limit_curve_name or 'given'} ({limit_curve[0].size} break points)"
        )
    lines += [
        "",
        "The paper is Kwon, Lee, Moon, Kim, *Dynamic interaction analysis of urban transit maglev "
        "vehicle and guideway suspension bridge subjected to gusty wind*, Engineering Structures "
        "30 (2008) 3445-3456. Its findings are qualitative (its figures carry the numbers, which "
        "the extracted text does not); each is quoted below next to the numbers of this run and "
        "a verdict. Numbers are means over the seeds with [min, max] where there are several. "
        "The bridge mode shapes, deck and cabin aerodynamics, roughness PSD and wind-site "
        "parameters are assumptions of this project where the paper is silent (README, *What "
        "the paper leaves open*); disagreements are discussed against them.",
        "",
        "## Verdicts",
        "",
        "| finding | verdict |",
        "|---|---|",
    ]
    lines += [f"| {f.title} | {f.verdict} |" for f in findings]
    lines += ["", "## Findings", ""]
    for f in findings:
        lines += [f"### {f.title}", "", f'Paper: "{f.paper}".', "", "This run:", ""]
        lines += [f"- {item}" for item in f.ours]
        lines += ["", f"Verdict: **{f.verdict}**.", ""]
        if f.explanation:
            lines += [f.explanation, ""]
    lines += ["## Other observations (not findings of the paper)", ""]
    lines += [f"- {item}" for item in _observations(data)]
    lines += ["", "## Figures", ""]
    captions = {
        "7": "Fig. 7 - bridge displacement histories under the vehicle, no wind",
        "8": "Fig. 8 - DMF against vehicle speed, no wind",
        "9": "Fig. 9 - bridge displacement histories under wind alone",
        "10": "Fig. 10 - maximum bridge displacement against mean wind speed, wind alone",
        "11": "Fig. 11 - DMF against vehicle speed for several mean wind speeds",
        "12": "Fig. 12 - cabin vertical acceleration histories",
        "13": "Fig. 13 - RMS cabin vertical acceleration against speed and wind",
        "14": "Fig. 14 - PSD of the cabin vertical acceleration",
    }
    for key, name in figures.items():
        lines += [f"![{captions[key]}]({name})", "", f"*{captions[key]}.*", ""]
    lines += [
        "## Data",
        "",
        "- `crossings.csv`: one row per crossing (surface, wind m/s, speed km/h, seed, `rms` and "
        "`peak` m/s^2 over the deck span, `rms_record` over the whole run, `awk` ISO 2631 "
        "weighted RMS, `gap_min` m, DMFs and maximum displacements m)",
        "- `wind_alone.csv`: one row per wind-alone record (maxima and standard deviations of "
        "the dynamic vertical displacement, m)",
        "",
    ]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report


def reproduce(
    grid: ReproductionGrid,
    out_dir: str | Path,
    *,
    limit_curve: str | Path | None = None,
    command_line: str | None = None,
    progress: bool = True,
    overwrite: bool = False,
) -> Path:
    """Run ``grid`` and write the figures, tables and ``report.md`` into ``out_dir``.

    Refuses a non-empty ``out_dir`` unless ``overwrite`` (files of the same names are then
    replaced, others left alone). Checks matplotlib and the limit curve before the runs.
    Returns the path of the report.
    """
    out = check_output_dir(out_dir, overwrite)
    _require_matplotlib()
    curve = None if limit_curve is None else load_limit_curve(limit_curve)
    data = run_studies(grid, progress=progress)
    name = None if limit_curve is None else Path(limit_curve).name
    return write_outputs(data, out, curve, name, command_line)
