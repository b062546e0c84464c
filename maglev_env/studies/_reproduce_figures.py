"""The figures of :func:`maglev_env.studies.reproduce.write_outputs`: Figs. 7-14 of Kwon et al.
(2008) drawn from a :class:`~maglev_env.studies.reproduce.StudyData` with matplotlib on the Agg
canvas.

matplotlib is optional (extra ``plots``); it is imported only when a figure is drawn.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..arrays import FloatArray
from ._reproduce_studies import (
    HUMP_PROMINENCE,
    LOW_BAND_HZ,
    StudyData,
    _alone,
    _curve,
    _hump,
    _power_exponent,
    _values,
)

PLOTS_HINT = "pip install 'maglev_env[plots]'"

PSD_PLOT_HZ = (0.1, 30.0)
FIG9_WINDOW_S = 120.0


def _require_matplotlib() -> None:
    try:
        import matplotlib  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"reproduce draws figures with matplotlib: {PLOTS_HINT}") from exc


def _figure(nrows: int, ncols: int, size: tuple[float, float], **kwargs: Any) -> tuple[Any, Any]:
    """A figure on the Agg canvas, without pyplot's global state."""
    _require_matplotlib()
    # matplotlib (the optional plots extra) is imported where a figure is drawn.
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kwargs)
    return fig, axes


def _save(fig: Any, out: Path, name: str) -> str:
    fig.savefig(out / name, dpi=110)
    return name


def _scenario_line(data: StudyData) -> str:
    g = data.grid
    seeds = "seed 0" if g.seeds == 1 else f"mean of seeds 0-{g.seeds - 1}, bars min-max"
    return f"UTM-01 (empty), paper bridge 128+404+128 m; {seeds}"


def _log_axis(ax: Any) -> None:
    """Log y axis labelled 1-2-5 in plain numbers (the default 10^k labels read poorly here)."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter  # the plots extra

    ax.set_yscale("log")
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda y, _: f"{y:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())


def _errorbar(ax: Any, x: FloatArray, curve: tuple[FloatArray, ...], **kwargs: Any) -> None:
    mean, lo, hi = curve
    ax.errorbar(x, mean, yerr=[mean - lo, hi - mean], capsize=3, marker="o", ms=4, **kwargs)


def _fig7(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 1, (8.0, 6.5), sharex=True)
    for ax, key, label in ((axes[0, 0], "midspan", "midspan"), (axes[1, 0], "quarter", "quarter")):
        for speed in g.history_speeds_kmh:
            h = data.histories[("bridge", 0.0, speed)]
            ax.plot(h["x"], 1e3 * h[key], lw=1.0, label=f"{speed:g} km/h")
        if data.static_line is not None:
            x, mid, quarter = data.static_line
            ax.plot(x, 1e3 * (mid if key == "midspan" else quarter), "k--", lw=1.0, label="static")
        ax.set_ylabel(f"{label} vertical displacement (mm, up)")
        ax.set_title(f"({'a' if key == 'midspan' else 'b'}) main-span {label} point")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=2)
    length = g.config.bridge.length_m
    axes[1, 0].set_xlabel(f"vehicle-centre position x (m); deck from 0 to {length:g} m")
    fig.suptitle(
        "Fig. 7 - bridge displacement under the vehicle, no wind (case bridge), seed 0\n"
        + _scenario_line(data).split(";")[0],
        fontsize=10,
    )
    return _save(fig, out, "fig07_bridge_displacement_histories.png")


def _fig8(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(1, 1, (7.0, 4.5))
    ax = axes[0, 0]
    v = np.asarray(g.speeds_kmh)
    _errorbar(ax, v, _curve(data, "bridge", 0.0, "dmf_midspan"), label="midspan (1/2 point)")
    _errorbar(ax, v, _curve(data, "bridge", 0.0, "dmf_quarter"), label="quarter point (1/4)")
    ax.axhline(1.1, color="grey", ls=":", lw=1.0, label="paper: about 1.1 below 100 km/h")
    ax.set_xlabel("vehicle speed (km/h)")
    ax.set_ylabel("DMF = max dynamic / max static displacement (-)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        "Fig. 8 - DMF of the main span, no wind (case bridge)\n" + _scenario_line(data), fontsize=10
    )
    return _save(fig, out, "fig08_dmf_vs_speed.png")


def _fig9(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 1, (8.0, 6.5), sharex=True)
    # A whole 600 s record is too dense to read; the maxima (Fig. 10) use the whole record.
    shown = min(FIG9_WINDOW_S, g.wind_alone_duration_s)
    for ax, key, tag in ((axes[0, 0], "midspan", "a"), (axes[1, 0], "quarter", "b")):
        for wind in sorted(g.wind_alone_history_speeds, reverse=True):
            r = data.wind_alone_histories[wind]
            keep = r.t <= shown
            ax.plot(r.t[keep], 1e3 * getattr(r, key)[keep], lw=0.8, label=f"U = {wind:g} m/s")
        ax.set_ylabel(f"{key} dynamic vertical disp. (mm)")
        ax.set_title(f"({tag}) main-span {key} point")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, ncol=3)
    axes[1, 0].set_xlabel("time (s)")
    fig.suptitle(
        "Fig. 9 - bridge under wind alone (no vehicle), static mean-wind deflection removed, "
        f"seed 0\nbuffeting (Eq. 6-7) + aerodynamic damping (Eq. 5), paper bridge; first "
        f"{shown:g} s of {g.wind_alone_duration_s:g} s records",
        fontsize=10,
    )
    return _save(fig, out, "fig09_wind_alone_histories.png")


def _fig10(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(1, 1, (7.0, 4.5))
    ax = axes[0, 0]
    u = np.asarray(g.wind_alone_speeds)
    fine = np.linspace(0.0, u.max(), 100)
    for key, label in (("max_midspan", "midspan"), ("max_quarter", "quarter point")):
        curve = _alone(data, key)
        scaled = tuple(1e3 * c for c in curve)
        _errorbar(ax, u, scaled, label=label)
        p = _power_exponent(u, scaled[0])
        ok = u > 0
        if math.isfinite(p):
            c = float(np.exp(np.mean(np.log(scaled[0][ok]) - p * np.log(u[ok]))))
            ax.plot(fine, c * fine**p, ls="--", lw=1.0, label=f"{label}: fit c U^{p:.2f}")
    ax.set_xlabel("mean wind speed U at deck height (m/s)")
    ax.set_ylabel("max |dynamic vertical displacement| (mm)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(
        f"Fig. 10 - maximum bridge displacement, wind alone, {g.wind_alone_duration_s:g} s "
        f"records\n{_scenario_line(data)}",
        fontsize=10,
    )
    return _save(fig, out, "fig10_wind_alone_max.png")


def _fig11(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(1, 2, (11.0, 4.5), sharey=True)
    v = np.asarray(g.speeds_kmh)
    for ax, key, tag in (
        (axes[0, 0], "dmf_midspan", "(a) midspan"),
        (axes[0, 1], "dmf_quarter", "(b) quarter point"),
    ):
        # Shift each wind's markers a little so that the min-max bars do not hide each other.
        step = 0.1 * float(np.min(np.diff(v))) if v.size > 1 else 0.0
        for i, wind in enumerate(g.wind_speeds):
            shift = step * (i - 0.5 * (len(g.wind_speeds) - 1))
            _errorbar(ax, v + shift, _curve(data, "bridge", wind, key), label=f"U = {wind:g} m/s")
        ax.set_xlabel("vehicle speed (km/h)")
        ax.set_title(tag)
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
    axes[0, 0].set_ylabel("DMF = max dynamic / max static (vehicle) displacement (-)")
    fig.suptitle(
        "Fig. 11 - DMF with vehicle and wind (cases bridge / bridge-wind)\n" + _scenario_line(data),
        fontsize=10,
    )
    return _save(fig, out, "fig11_dmf_vs_speed_wind.png")


def _fig12(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 2, (11.0, 6.5), sharex=True)
    panels = (
        ("ground", 0.0),
        ("ground", g.strong_wind),
        ("bridge", 0.0),
        ("bridge", g.strong_wind),
    )
    for k, (surface, wind) in enumerate(panels):
        ax = axes[k // 2, k % 2]
        h = data.histories[(surface, wind, g.focus_speed_kmh)]
        # The history's float dict carries the on-deck flag as a bool array.
        t, az, on = h["t"], h["az"], np.asarray(h["on"], dtype=bool)
        ax.plot(t, az, lw=0.5)
        ax.axvspan(t[on][0], t[on][-1], color="orange", alpha=0.08, label="over the deck span")
        sec = az[on]
        ax.set_title(
            f"({'abcd'[k]}) {surface}, U = {wind:g} m/s: peak {np.max(np.abs(sec)):.3f}, "
            f"RMS {np.sqrt(np.mean(sec**2)):.3f} m/s^2",
            fontsize=9,
        )
        ax.set_ylabel("cabin vertical acc. (m/s^2)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    for ax in axes[1]:
        ax.set_xlabel("time (s)")
    for row in axes:  # share the scale within ground and within bridge, as the comparison needs
        lim = max(abs(y) for ax in row for y in ax.get_ylim())
        for ax in row:
            ax.set_ylim(-lim, lim)
    fig.suptitle(
        f"Fig. 12 - cabin-centre vertical acceleration at {g.focus_speed_kmh:g} km/h, seed 0 "
        "(peak / RMS over the deck span)",
        fontsize=10,
    )
    return _save(fig, out, "fig12_cabin_acc_histories.png")


def _fig13(data: StudyData, out: Path) -> str:
    g = data.grid
    fig, axes = _figure(2, 2, (11.0, 8.0))
    v = np.asarray(g.speeds_kmh)
    u = np.asarray(g.wind_speeds)
    ax = axes[0, 0]
    for surface in ("ground", "bridge"):
        _errorbar(ax, v, _curve(data, surface, 0.0, "rms"), label=surface)
    ax.set_xlabel("vehicle speed (km/h)")
    ax.set_title("(a) no wind: ground and bridge", fontsize=9)
    for ax, surface, tag in (
        (axes[0, 1], "ground", "(b) ground"),
        (axes[1, 0], "bridge", "(c) bridge"),
    ):
        for speed in g.history_speeds_kmh:
            rows = [_values(data, surface, w, speed, "rms") for w in g.wind_speeds]
            curve = tuple(np.array([f(r) for r in rows]) for f in (np.mean, np.min, np.max))
            _errorbar(ax, u, curve, label=f"{speed:g} km/h")
        ax.set_xlabel("mean wind speed U (m/s)")
        ax.set_title(f"{tag} in gusty wind", fontsize=9)
    ax = axes[1, 1]
    colors = [f"C{i}" for i in range(len(g.wind_speeds))]
    for wind, color in zip(g.wind_speeds, colors, strict=True):
        for surface, style in (("ground", "--"), ("bridge", "-")):
            mean = _curve(data, surface, wind, "rms")[0]
            ax.plot(
                v, mean, style, color=color, marker="o", ms=3, label=f"{surface}, U = {wind:g} m/s"
            )
    _log_axis(ax)
    ax.set_xlabel("vehicle speed (km/h)")
    ax.set_title("(d) all cases (means; dashed ground, solid bridge)", fontsize=9)
    for ax in axes.flat:
        ax.set_ylabel("RMS cabin vertical acc. (m/s^2)")
        ax.grid(alpha=0.3, which="both")
    for ax in (axes[0, 0], axes[0, 1], axes[1, 0]):
        ax.legend(fontsize=7, ncol=2)
    # Eight curves: the legend goes below the panel, where it hides none of them.
    axes[1, 1].legend(fontsize=7, ncol=4, loc="upper center", bbox_to_anchor=(0.5, -0.14))
    fig.suptitle(
        "Fig. 13 - RMS cabin-centre vertical acceleration over the deck span\n"
        + _scenario_line(data),
        fontsize=10,
    )
    return _save(fig, out, "fig13_cabin_rms.png")


def _fig14(data: StudyData, out: Path, limit: tuple[FloatArray, FloatArray] | None) -> str:
    g = data.grid
    n = len(g.wind_speeds)
    fig, axes = _figure(2, n, (3.0 * n + 1.0, 6.5), sharex=True, sharey=True)
    k, top = 0, 0.0
    for row, surface in enumerate(("ground", "bridge")):
        for col, wind in enumerate(g.wind_speeds):
            ax = axes[row, col]
            f, pxx = data.psd[(surface, wind)]
            keep = (f > 0) & (f <= PSD_PLOT_HZ[1])
            mean = pxx.mean(axis=0)
            top = max(top, float(pxx[:, keep].max()))
            ax.loglog(f[keep], mean[keep], lw=1.0, label="PSD")
            if pxx.shape[0] > 1:
                ax.fill_between(
                    f[keep], pxx.min(axis=0)[keep], pxx.max(axis=0)[keep], alpha=0.3, lw=0
                )
            f_hump, prominence = _hump(f, mean)
            if prominence >= HUMP_PROMINENCE:
                j = int(np.argmin(np.abs(f - f_hump)))
                ax.plot(f[j], 3.0 * mean[j], "rv", ms=5, label=f"hump {f_hump:.2f} Hz")
            if limit is not None:
                ax.loglog(limit[0], limit[1], "k--", lw=1.0, label="limit curve")
            ax.axvline(LOW_BAND_HZ, color="grey", ls=":", lw=1.0)
            ax.set_xlim(*PSD_PLOT_HZ)
            ax.set_title(f"({'abcdefghijkl'[k]}) {surface}, U = {wind:g} m/s", fontsize=9)
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=7, loc="lower left")
            k += 1
    # Seven decades below the largest value: the roll-off above 20 Hz would squash the rest.
    axes[0, 0].set_ylim(top * 1e-7, top * 5.0)
    for ax in axes[1]:
        ax.set_xlabel("frequency (Hz)")
    for ax in axes[:, 0]:
        ax.set_ylabel("PSD of cabin vertical acc.\n((m/s^2)^2/Hz)")
    fig.suptitle(
        f"Fig. 14 - PSD of the cabin-centre vertical acceleration at {g.focus_speed_kmh:g} km/h, "
        "Welch, over the deck span (dotted: 1 Hz)\n"
        + _scenario_line(data).replace("bars min-max", "band min-max"),
        fontsize=10,
    )
    return _save(fig, out, "fig14_cabin_psd.png")
