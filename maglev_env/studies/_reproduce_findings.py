"""The report's findings: each finding of Kwon et al. (2008) as a :class:`Finding` with the
numbers of a :class:`~maglev_env.studies.reproduce.StudyData` and a verdict (:func:`_findings`),
and the other observations on the model's validity (:func:`_observations`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..arrays import FloatArray
from ..physics.bridge import paper_bridge
from ..physics.metrics import PsdLimitResult, psd_limit_check
from ..physics.vehicle import utm01_modes
from ._reproduce_studies import (
    HUMP_BAND_HZ,
    HUMP_PROMINENCE,
    LOW_BAND_HZ,
    ReproductionGrid,
    StudyData,
    _alone,
    _band_energy,
    _curve,
    _fmt,
    _fmt_spread,
    _hump,
    _parabola_r2,
    _power_exponent,
    _ratio_over_seeds,
    _values,
)

# DMF level taken as the onset of the hump (10 % above the paper's plateau of about 1.1).
DMF_ONSET = 1.2


@dataclass
class Finding:
    """One finding of the paper (physics reference, section 5) and what this run gives."""

    title: str
    paper: str
    ours: list[str]
    verdict: str
    explanation: str = ""


def _grade(value: float, agree: tuple[float, float], partly: tuple[float, float]) -> str:
    if not math.isfinite(value):
        return "not assessed (grid too small)"
    if agree[0] <= value <= agree[1]:
        return "agrees"
    if partly[0] <= value <= partly[1]:
        return "partly"
    return "does not agree"


def _speed_list(speeds: Iterable[float], values: Iterable[str]) -> str:
    return ", ".join(f"{v:g} km/h: {s}" for v, s in zip(speeds, values, strict=True))


def _slope(x: FloatArray, y: FloatArray) -> float:
    return float(np.polyfit(x, y, 1)[0]) if x.size >= 2 else math.nan


def _findings(
    data: StudyData, limit: tuple[FloatArray, FloatArray] | None
) -> tuple[list[Finding], dict[tuple[str, float], PsdLimitResult]]:
    """The paper's findings in its order (sections 1-5), and the PSD limit checks."""
    out = _bridge_calm_findings(data) + _wind_findings(data)
    ground, rms_ground = _ground_findings(data)
    out += ground + _bridge_findings(data, rms_ground)
    psd, checks = _psd_findings(data, limit)
    return out + psd, checks


def _bridge_calm_findings(data: StudyData) -> list[Finding]:
    """1. Bridge, no wind: the midspan response and the DMF against speed (Figs. 7-8)."""
    return [_midspan_growth_finding(data), *_dmf_findings(data)]


def _midspan_growth_finding(data: StudyData) -> Finding:
    """1a. The maximum midspan displacement against speed (Fig. 7)."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    disp = _curve(data, "bridge", 0.0, "disp_midspan_max")[0]
    rising = int(np.count_nonzero(np.diff(disp) > 0))
    growth = float(disp[-1] / disp[0]) if v.size >= 2 else math.nan
    half = v.size // 2
    # Upper half of the speeds against the lower half: robust to the phase-dependent wiggles.
    halves = float(disp[half:].mean() / disp[:half].mean()) if v.size >= 2 else math.nan
    verdict = _grade(halves, (1.05, math.inf), (1.0, math.inf))
    return Finding(
        "1a. Bridge, no wind: midspan response grows with speed (Fig. 7)",
        "the response of the bridge at mid-span increases gradually with a higher vehicle velocity",
        [
            "max midspan vertical displacement (mm): "
            + _speed_list(
                v,
                [_fmt_spread(_values(data, "bridge", 0.0, s, "disp_midspan_max"), 1e3) for s in v],
            ),
            f"ratio {v[-1]:g} / {v[0]:g} km/h = {_fmt(growth)}; mean over the upper half of "
            f"the speeds / lower half = {_fmt(halves)}; it rises at {rising} of "
            f"{v.size - 1} speed steps",
        ],
        verdict,
        "Verdict rule: agrees if the upper half of the speeds gives a mean maximum at least "
        "5 % above the lower half (partly: above it). The wiggles come from the phase of the "
        "deck's free vibration when the vehicle leaves the main span.",
    )


def _dmf_findings(data: StudyData) -> list[Finding]:
    """1b-1d. The DMF at midspan and at the quarter point against speed (Fig. 8)."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    out: list[Finding] = []
    dmf_mid = _curve(data, "bridge", 0.0, "dmf_midspan")[0]
    dmf_q = _curve(data, "bridge", 0.0, "dmf_quarter")[0]
    low = v <= 100.0
    low_mean = float(dmf_mid[low].mean()) if low.any() else math.nan
    low_max = float(dmf_mid[low].max()) if low.any() else math.nan
    out.append(
        Finding(
            "1b. Bridge, no wind: DMF about 1.1 below 100 km/h (Fig. 8)",
            "the DMF at mid-span remains at around 1.1 for a vehicle speed below 100 km/h",
            [
                "DMF midspan: "
                + _speed_list(
                    v, [_fmt_spread(_values(data, "bridge", 0.0, s, "dmf_midspan")) for s in v]
                ),
                "DMF quarter point: "
                + _speed_list(
                    v, [_fmt_spread(_values(data, "bridge", 0.0, s, "dmf_quarter")) for s in v]
                ),
                f"mean midspan DMF at <= 100 km/h: {_fmt(low_mean)} (largest {_fmt(low_max)})",
            ],
            _grade(low_max, (1.0, 1.2), (1.0, 1.3)),
            "Verdict rule: agrees if every midspan DMF at <= 100 km/h is within 1.0-1.2.",
        )
    )

    hi = v >= 120.0
    slope_low = _slope(v[low], dmf_mid[low]) * 10.0
    slope_high = _slope(v[hi], dmf_mid[hi]) * 10.0
    ratio = slope_high / slope_low if slope_low > 0 else math.nan
    rise = float(dmf_mid[-1] - dmf_mid[hi][0]) if np.count_nonzero(hi) >= 2 else math.nan
    alpha = _speed_parameters(g, f0)
    if not (math.isfinite(ratio) and math.isfinite(rise)):
        verdict = "not assessed (grid too small)"
    elif ratio >= 3.0 and rise >= 0.2:
        verdict = "agrees"
    else:
        verdict = "partly" if ratio >= 1.5 and rise >= 0.1 else "does not agree"
    out.append(
        Finding(
            "1c. Bridge, no wind: DMF rises sharply above 120 km/h (Fig. 8)",
            "[the DMF] increases dramatically for a vehicle speed higher than 120 km/h",
            [
                f"slope of the midspan DMF: {_fmt(slope_low)} per 10 km/h at <= 100 km/h, "
                f"{_fmt(slope_high)} per 10 km/h at >= 120 km/h (ratio {_fmt(ratio)})",
                f"midspan DMF at the top speed {v[-1]:g} km/h: {_fmt(float(dmf_mid[-1]))}, "
                f"a rise of {_fmt(rise)} from 120 km/h",
                f"moving-load speed parameters at {f0:g} km/h: {alpha}",
            ],
            verdict,
            "Verdict rule: agrees if the slope above 120 km/h is at least 3 times the slope below "
            "100 km/h and the DMF rises by at least 0.2 above 120 km/h (partly: 1.5 times and "
            "0.1). A single vehicle crossing a 404 m span at these "
            "speeds has a small speed parameter alpha = k c / (2 f_k L) (Fryba 1972; physics "
            "reference, section 4), for which moving-load theory predicts a smooth growth of "
            "the DMF (1.17 at alpha 0.15, 1.41 at 0.3) and no threshold near 120 km/h; the "
            "paper itself reports no resonance. A sharp rise would need a bridge mode whose "
            "speed parameter passes a resonance within 120-150 km/h, which the Table 1 "
            "frequencies with the assumed half-sine shapes (README) do not give.",
        )
    )

    onset_mid = _onset(v, dmf_mid)
    onset_q = _onset(v, dmf_q)
    if math.isnan(onset_q):
        verdict = (
            "not assessed (no hump within the grid)"
            if math.isnan(onset_mid)
            else ("does not agree")
        )
    elif math.isnan(onset_mid) or onset_q < onset_mid:
        verdict = "agrees"
    else:
        verdict = "partly" if onset_q == onset_mid else "does not agree"
    out.append(
        Finding(
            "1d. Bridge, no wind: the hump appears first at the quarter point (Fig. 8)",
            "the hump of the DMF first appears at the quarter point at a relatively lower "
            "vehicle velocity than that at the half point because of the anti-symmetry of the "
            "first vertical mode",
            [
                f"lowest speed with DMF >= {DMF_ONSET}: quarter point "
                f"{_fmt(onset_q)} km/h, midspan {_fmt(onset_mid)} km/h ('n/a': not reached)",
                f"DMF quarter / midspan at {f0:g} km/h: "
                f"{_fmt(float(dmf_q[v == f0][0]))} / {_fmt(float(dmf_mid[v == f0][0]))}",
            ],
            verdict,
            "The quarter point is dominated by the anti-symmetric mode V2 (0.205 Hz, two "
            "half-waves on the main span), whose speed parameter is about 2 x 0.254 / 0.205 = "
            "2.5 times that of the symmetric V1 governing the midspan, so its dynamic "
            "amplification starts at a lower speed, as the paper explains.",
        )
    )
    return out


def _wind_findings(data: StudyData) -> list[Finding]:
    """2. The bridge under wind alone (Figs. 9-10) and with the vehicle (Fig. 11)."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    u_max = g.strong_wind
    out: list[Finding] = []
    ua = np.asarray(g.wind_alone_speeds)
    max_mid = _alone(data, "max_midspan")[0]
    max_q = _alone(data, "max_quarter")[0]
    p_mid = _power_exponent(ua, max_mid)
    p_q = _power_exponent(ua, max_q)
    r2 = _parabola_r2(ua, max_mid)
    damping = ", ".join(
        f"{u:g} m/s: " + "/".join(f"{100 * z:.1f}" for z in data.added_damping[u][:2])
        for u in g.wind_alone_speeds
    )
    worst = min(p_mid, p_q) if math.isfinite(p_mid) and math.isfinite(p_q) else math.nan
    best = max(p_mid, p_q) if math.isfinite(p_mid) and math.isfinite(p_q) else math.nan
    verdict = _grade(worst, (1.6, 2.4), (1.2, 2.8))
    if verdict == "agrees" and _grade(best, (1.6, 2.4), (1.2, 2.8)) != "agrees":
        verdict = "partly"
    out.append(
        Finding(
            "2a. Wind alone: maximum displacement grows parabolically with the mean wind "
            "(Figs. 9-10)",
            "the maximum dynamic displacements increase parabolically with higher mean wind "
            "velocities",
            [
                f"max |dynamic vertical displacement| over {g.wind_alone_duration_s:g} s (mm), "
                "midspan: "
                + ", ".join(
                    f"{u:g} m/s: "
                    + _fmt_spread(
                        np.array([r["max_midspan"] for r in data.wind_alone if r["wind"] == u]),
                        1e3,
                    )
                    for u in ua
                ),
                "quarter point: "
                + ", ".join(
                    f"{u:g} m/s: "
                    + _fmt_spread(
                        np.array([r["max_quarter"] for r in data.wind_alone if r["wind"] == u]),
                        1e3,
                    )
                    for u in ua
                ),
                f"power-law fit max = c U^p (log-log least squares, U > 0): p = {_fmt(p_mid)} "
                f"(midspan), {_fmt(p_q)} (quarter); R^2 of max = a U^2 at midspan: {_fmt(r2)}",
                f"aerodynamic damping (Eq. 5) of V1/V2 in % of critical: {damping}",
            ],
            verdict,
            "Verdict rule: agrees if both exponents lie in 1.6-2.4 (partly: 1.2-2.8). The "
            "buffeting lift grows as U w ~ U^2 (Eq. 6, w ~ u* ~ U), so a quasi-static response "
            "would give p = 2; the aerodynamic damping, which grows with U, lowers the resonant "
            "part, and the Kaimal / Lumley-Panofsky spectra shift energy towards the bridge "
            "frequencies as U grows, which raises it.",
        )
    )

    ratios = np.array(
        [
            np.mean(
                _ratio_over_seeds(
                    data, ("bridge", u_max, s), ("bridge", 0.0, s), "disp_midspan_max"
                )
            )
            for s in v
        ]
    )
    spread0 = _cv(_curve(data, "bridge", 0.0, "dmf_midspan")[0])
    spread_w = _cv(_curve(data, "bridge", u_max, "dmf_midspan")[0])
    alone_std = [r["std_midspan"] for r in data.wind_alone if r["wind"] == u_max]
    alone_max = [r["max_midspan"] for r in data.wind_alone if r["wind"] == u_max]
    vehicle_max = _values(data, "bridge", 0.0, f0, "disp_midspan_max")
    both_max = _values(data, "bridge", u_max, f0, "disp_midspan_max")
    governs = float(ratios.mean()) if u_max > 0 else math.nan
    out.append(
        Finding(
            "2b. Vehicle with strong wind: the wind governs the bridge response (Fig. 11)",
            "the dynamic displacements of the bridge caused by the vehicle are insignificant "
            "compared with those induced by turbulent wind forces ... when the vehicle and "
            "strong winds are applied simultaneously, the wind effects essentially govern the "
            "response of the bridge",
            [
                f"max midspan displacement with vehicle + {u_max:g} m/s wind over vehicle alone: "
                + _speed_list(v, [_fmt(float(r)) for r in ratios])
                + f" (mean {_fmt(governs)})",
                f"at {f0:g} km/h: vehicle alone {_fmt_spread(vehicle_max, 1e3)} mm, vehicle + "
                f"{u_max:g} m/s wind {_fmt_spread(both_max, 1e3)} mm; wind alone at {u_max:g} "
                f"m/s: standard deviation {_fmt_spread(np.array(alone_std), 1e3)} mm, max over "
                f"{g.wind_alone_duration_s:g} s {_fmt_spread(np.array(alone_max), 1e3)} mm",
                f"coefficient of variation of the midspan DMF across speeds: {_fmt(spread0)} "
                f"without wind, {_fmt(spread_w)} at {u_max:g} m/s",
            ],
            _grade(governs, (2.0, math.inf), (1.2, math.inf)),
            "Verdict rule: agrees if the strong wind at least doubles the vehicle-alone maximum "
            "(partly: +20 %). At the strong wind the DMF falls slowly with speed because a "
            "faster crossing samples the stationary buffeting for a shorter time; the spread "
            "across speeds otherwise reflects the random wind samples.",
        )
    )
    return out


def _ground_findings(data: StudyData) -> tuple[list[Finding], FloatArray]:
    """3. The cabin acceleration on the ground (Figs. 12-13), and the no-wind RMS per speed."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    u_max = g.strong_wind
    out: list[Finding] = []
    rms_g = _curve(data, "ground", 0.0, "rms")[0]
    p_g = _power_exponent(v, rms_g)
    speed_ratio = float(rms_g[-1] / rms_g[0]) if v.size >= 2 else math.nan
    out.append(
        Finding(
            "3a. Ground: speed has little effect on the vertical acceleration (Fig. 13(a))",
            "the velocity of the vehicle has no particular effect on the vertical acceleration "
            "of the vehicle running on the ground in the absence of wind",
            [
                "RMS cabin vertical acceleration on the ground, no wind (m/s^2): "
                + _speed_list(v, [_fmt_spread(_values(data, "ground", 0.0, s, "rms")) for s in v]),
                f"ratio {v[-1]:g} / {v[0]:g} km/h = {_fmt(speed_ratio)}; power-law exponent "
                f"RMS ~ V^p: p = {_fmt(p_g)}",
            ],
            _grade(speed_ratio, (0.77, 1.3), (0.5, 2.0)),
            "Verdict rule: agrees if the RMS changes by less than 30 % over the speed range "
            "(partly: a factor 2). With a fixed spatial roughness PSD S(W) (Eq. 11), the "
            "acceleration PSD of the rail profile seen by a magnet at frequency f is "
            "(2 pi f)^4 S(2 pi f / V) 2 pi / V (the usual space-to-time transformation), which "
            "for S ~ W^-n grows like V^(n-1) at every f. The FRA-type PSD used here (README) "
            "falls like W^-2 at wavelengths above 7.6 m and like W^-4 below, so the input grows "
            "like V^1 to V^3 and the RMS with it. The paper's flat ground curve points to a "
            "roughness input that does not scale with speed in this way; its Tsunashima-Abe "
            "PSD is not in the text, so the difference cannot be pinned down further.",
        )
    )

    if u_max > 0:
        peak_ratio = _ratio_over_seeds(data, ("ground", u_max, f0), ("ground", 0.0, f0), "peak")
        rms_ratio = _ratio_over_seeds(data, ("ground", u_max, f0), ("ground", 0.0, f0), "rms")
        peak_all = np.array(
            [
                np.mean(_ratio_over_seeds(data, ("ground", u_max, s), ("ground", 0.0, s), "peak"))
                for s in v
            ]
        )
        rms_all = np.array(
            [
                np.mean(_ratio_over_seeds(data, ("ground", u_max, s), ("ground", 0.0, s), "rms"))
                for s in v
            ]
        )
    else:
        peak_ratio = rms_ratio = peak_all = rms_all = np.array([math.nan])
    out.append(
        Finding(
            f"3b. Ground: {u_max:g} m/s wind only about doubles the peak acceleration (Fig. 12)",
            "the maximum acceleration under a wind velocity of 30 m/s is only twice that of the "
            "maximum acceleration without wind when the vehicle runs on the ground",
            [
                f"peak |a_z| with / without {u_max:g} m/s wind at {f0:g} km/h: "
                f"{_fmt_spread(peak_ratio)}",
                "same ratio at each speed: " + _speed_list(v, [_fmt(float(r)) for r in peak_all]),
            ],
            _grade(float(np.mean(peak_ratio)), (1.5, 2.5), (1.2, 3.0)),
            "Verdict rule: agrees if the ratio is 1.5-2.5 (partly: 1.2-3.0). The cabin "
            "aerodynamics (side area, height, coefficient curves) are assumptions (README); "
            "the gust lift and rolling moment scale with them.",
        )
    )
    yaw = math.degrees(math.atan2(u_max, f0 / 3.6))
    rms_w = [
        f"{w:g} m/s: " + _fmt_spread(_values(data, "ground", w, f0, "rms")) for w in g.wind_speeds
    ]
    out.append(
        Finding(
            f"3c. Ground: {u_max:g} m/s wind barely changes the RMS acceleration (Fig. 13(b))",
            "the rms of the vehicle does not increase sensitively, even under a high wind speed",
            [
                f"RMS on the ground at {f0:g} km/h (m/s^2): " + ", ".join(rms_w),
                f"RMS with / without {u_max:g} m/s wind at {f0:g} km/h: {_fmt_spread(rms_ratio)}",
                "same ratio at each speed: " + _speed_list(v, [_fmt(float(r)) for r in rms_all]),
            ],
            _grade(float(np.mean(rms_ratio)), (0.0, 1.2), (0.0, 1.5)),
            "Verdict rule: agrees if the RMS grows by less than 20 % (partly: 50 %). The wind "
            "adds a part that hardly depends on the speed (gust lift and rolling moment on the "
            f"cabin, Eq. 8-9; the relative wind meets the cabin at {yaw:.0f} deg at "
            f"{f0:g} km/h), while the roughness part grows with the speed (finding 3a), so the "
            "ratio falls with speed; over a ground response as flat as the paper's it would not. "
            "Its size follows the assumed cabin area, height and coefficient curves (README).",
        )
    )
    return out, rms_g


def _bridge_findings(data: StudyData, rms_g: FloatArray) -> list[Finding]:
    """4. The cabin acceleration on the bridge (Fig. 13); ``rms_g``: the ground's, no wind."""
    g = data.grid
    v = np.asarray(g.speeds_kmh)
    f0 = g.focus_speed_kmh
    u_max = g.strong_wind
    out: list[Finding] = []
    rms_b = _curve(data, "bridge", 0.0, "rms")[0]
    p_b = _power_exponent(v, rms_b)
    fit = np.polyfit(v, rms_b, 1) if v.size >= 2 else np.array([math.nan, math.nan])
    bridge_over_ground = rms_b / rms_g
    out.append(
        Finding(
            "4a. Bridge, no wind: acceleration grows almost proportionally to speed (Fig. 13(a))",
            "the acceleration of the vehicle increases almost proportionally to its velocity, "
            "which confirms the existence of a strong interaction between the vehicle and the "
            "guideway bridge",
            [
                "RMS on the bridge, no wind (m/s^2): "
                + _speed_list(v, [_fmt_spread(_values(data, "bridge", 0.0, s, "rms")) for s in v]),
                f"linear fit RMS = a + b V: b = {_fmt(100 * float(fit[0]))} m/s^2 per 100 km/h, "
                f"a = {_fmt(float(fit[1]))} m/s^2; power-law exponent p = {_fmt(p_b)} "
                f"(1 = proportional)",
                "bridge / ground RMS: "
                + _speed_list(v, [_fmt(float(r)) for r in bridge_over_ground]),
            ],
            _grade(p_b, (0.75, 1.3), (0.5, 1.8)),
            "Verdict rule: agrees if the exponent is 0.75-1.3 (partly: 0.5-1.8). Most of the "
            "growth here is the roughness input itself (finding 3a: the ground RMS grows with "
            "speed too); the bridge / ground ratio isolates the interaction and stays small "
            "without wind. The deck's vertical modes (0.21-0.25 Hz) lie far below the cabin "
            "heave (0.95 Hz), so the cabin follows the deflected deck almost quasi-statically; "
            "the bridge adds energy below 0.5 Hz (finding 5a) but little to the RMS, which the "
            "roughness-driven band around 1 Hz dominates.",
        )
    )

    if u_max > 0:
        spread_speed0 = float(rms_b[-1] / rms_b[0]) if v.size >= 2 else math.nan
        rms_bw = _curve(data, "bridge", u_max, "rms")[0]
        spread_speedw = float(rms_bw[-1] / rms_bw[0]) if v.size >= 2 else math.nan
        gain = _ratio_over_seeds(data, ("bridge", u_max, f0), ("bridge", 0.0, f0), "rms")
        gain_v = float(np.mean(gain))
        ok_gain = gain_v >= 2.0
        ok_spread = (not math.isfinite(spread_speed0)) or spread_speedw < spread_speed0
        verdict = (
            "agrees"
            if ok_gain and ok_spread
            else ("partly" if ok_gain or ok_spread else "does not agree")
        )
    else:
        spread_speed0 = spread_speedw = math.nan
        gain = np.array([math.nan])
        verdict = "not assessed (no wind in the grid)"
    rms_bw_list = [
        f"{w:g} m/s: " + _fmt_spread(_values(data, "bridge", w, f0, "rms")) for w in g.wind_speeds
    ]
    out.append(
        Finding(
            "4b. Bridge with wind: the wind speed governs at high wind speeds (Fig. 13(c, d))",
            "even if the velocity of the vehicle constituted the major parameter influencing "
            "the acceleration of the vehicle under low wind speeds, the wind speed becomes the "
            "governing factor for higher wind speeds",
            [
                f"RMS on the bridge at {f0:g} km/h (m/s^2): " + ", ".join(rms_bw_list),
                f"RMS with / without {u_max:g} m/s wind at {f0:g} km/h: {_fmt_spread(gain)}",
                f"RMS ratio {v[-1]:g} / {v[0]:g} km/h: {_fmt(spread_speed0)} without wind, "
                f"{_fmt(spread_speedw)} at {u_max:g} m/s",
            ],
            verdict,
            "Verdict rule: agrees if the strong wind at least doubles the RMS and the "
            "speed dependence is weaker at the strong wind than without wind.",
        )
    )
    return out


def _psd_findings(
    data: StudyData, limit: tuple[FloatArray, FloatArray] | None
) -> tuple[list[Finding], dict[tuple[str, float], PsdLimitResult]]:
    """5. The cabin acceleration PSD (Fig. 14), and its limit checks."""
    limit_finding, checks = _psd_limit_finding(data, limit)
    return [*_psd_band_findings(data), limit_finding], checks


def _psd_band_findings(data: StudyData) -> list[Finding]:
    """5a-5b. The energy below 1 Hz and the hump near 5 Hz."""
    g = data.grid
    f0 = g.focus_speed_kmh
    out: list[Finding] = []
    low_rows = []
    hump_rows = []
    energy: dict[tuple[str, float], float] = {}
    fraction: dict[tuple[str, float], float] = {}
    very_low: dict[tuple[str, float], float] = {}
    humps: dict[tuple[str, float], tuple[float, float]] = {}
    for surface in ("ground", "bridge"):
        for w in g.wind_speeds:
            f, pxx = data.psd[(surface, w)]
            total = _band_energy(f, pxx, 0.0, math.inf)
            energy[(surface, w)] = _band_energy(f, pxx, 0.0, LOW_BAND_HZ)
            very_low[(surface, w)] = _band_energy(f, pxx, 0.0, 0.5 * LOW_BAND_HZ)
            fraction[(surface, w)] = energy[(surface, w)] / total if total > 0 else math.nan
            humps[(surface, w)] = _hump(f, pxx.mean(axis=0))
        low_rows.append(
            f"{surface}: "
            + ", ".join(
                f"{w:g} m/s: {_fmt(100 * fraction[(surface, w)], 2)} % "
                f"({_fmt(energy[(surface, w)], 2)} (m/s^2)^2)"
                for w in g.wind_speeds
            )
        )
        hump_rows.append(
            f"{surface}: "
            + ", ".join(f"{w:g} m/s: " + _hump_text(*humps[(surface, w)]) for w in g.wind_speeds)
        )
    low_gain = energy[("bridge", 0.0)] / energy[("ground", 0.0)]
    very_low_gain = (
        very_low[("bridge", 0.0)] / very_low[("ground", 0.0)]
        if very_low[("ground", 0.0)] > 0
        else math.inf
    )
    out.append(
        Finding(
            "5a. PSD: the bridge puts energy below 1 Hz (Fig. 14)",
            "the vibrations at a frequency lower than 1 Hz are mainly induced by the bridge",
            [
                f"share of the cabin vertical acceleration variance below {LOW_BAND_HZ:g} Hz at "
                f"{f0:g} km/h (and the mean square below {LOW_BAND_HZ:g} Hz): " + low_rows[0],
                low_rows[1],
                f"mean square bridge / ground without wind: {_fmt(low_gain)} below "
                f"{LOW_BAND_HZ:g} Hz, {_fmt(very_low_gain)} below {0.5 * LOW_BAND_HZ:g} Hz",
            ],
            _grade(low_gain, (2.0, math.inf), (1.2, math.inf)),
            "Verdict rule: agrees if the bridge at least doubles the energy below 1 Hz without "
            "wind (partly: +20 %). The cabin heave mode (0.95 Hz) sits at the band edge, so "
            "part of the ground energy below 1 Hz is the cabin's own resonance on the roughness; "
            "the bridge's vertical modes (0.21-0.25 Hz) show below 0.5 Hz.",
        )
    )
    ref = humps[("ground", 0.0)][0]
    levels = np.array([math.nan])
    level_rows = []
    if math.isfinite(ref):
        f, _ = data.psd[("ground", 0.0)]
        j = int(np.argmin(np.abs(f - ref)))
        base = float(data.psd[("ground", 0.0)][1].mean(axis=0)[j])
        levels = np.array(
            [
                float(data.psd[(s_, w)][1].mean(axis=0)[j]) / base
                for s_ in ("ground", "bridge")
                for w in g.wind_speeds
            ]
        )
        level_rows.append(
            f"PSD at {ref:.2f} Hz relative to the ground without wind: "
            + ", ".join(
                f"{s_} {w:g} m/s: {_fmt(float(r))}"
                for (s_, w), r in zip(
                    [(s_, w) for s_ in ("ground", "bridge") for w in g.wind_speeds],
                    levels,
                    strict=True,
                )
            )
        )
    calm = [humps[(s_, 0.0)] for s_ in ("ground", "bridge")]
    present = all(p >= HUMP_PROMINENCE for _, p in calm)
    same_level = bool(np.all((levels >= 0.7) & (levels <= 1.4)))
    near_five = all(4.0 <= fh <= 6.5 for fh, _ in calm)
    if present and same_level:
        verdict = "agrees" if near_five else "partly"
    else:
        verdict = "partly" if present else "does not agree"
    a_row = float(np.max(np.abs(g.config.vehicle.bogie_x_m)))
    c = f0 / 3.6
    out.append(
        Finding(
            "5b. PSD: a hump near 5 Hz from the guideway roughness (Fig. 14)",
            "the local humps of PSD near 5 Hz can thus be attributed to the guideway roughness, "
            "without dependence on the bridge vibrations or turbulent components of the wind",
            [
                f"largest PSD in {HUMP_BAND_HZ[0]:g}-{HUMP_BAND_HZ[1]:g} Hz at {f0:g} km/h "
                "(and its height over the lowest PSD between 2 Hz and it): " + hump_rows[0],
                hump_rows[1],
                *level_rows,
                f"zeros of the bogie-row filter (1 + 2 cos(2 pi f a / V)) / 3, a = {a_row:g} m, "
                f"at {f0:g} km/h: {c / (3 * a_row):.2f} Hz and {2 * c / (3 * a_row):.2f} Hz",
            ],
            verdict,
            f"Verdict rule: agrees if both no-wind cases show a hump (height >= "
            f"{HUMP_PROMINENCE:g}) at 4-6.5 Hz whose level is within 0.7-1.4 times the ground "
            "no-wind level in all eight cases; partly if the hump is there and independent of "
            "bridge and wind but elsewhere in 3-8 Hz. In this model the band is shaped by the "
            "roughness seen through the bogies: the cabin heave sums the three bogie rows at "
            f"a = +-{a_row:g} m and 0, whose filter has zeros at V / (3 a) and 2 V / (3 a) "
            "(above), and the bogie heave on the EMS primary suspension (5.8 Hz, `maglev-env "
            "modes`) lifts the band around it, so the humps sit on either side of the second "
            "zero and move with the speed.",
        )
    )
    return out


def _psd_limit_finding(
    data: StudyData, limit: tuple[FloatArray, FloatArray] | None
) -> tuple[Finding, dict[tuple[str, float], PsdLimitResult]]:
    """5c. The seed-mean PSD against a limit curve, where one is given."""
    title = "5c. PSD: the passive vehicle on the bridge fails the UTACV criterion (Fig. 14)"
    paper = (
        "the simulated accelerations of the maglev fail to satisfy the UTACV criterion "
        "because of the strong vibration at low frequency range caused by the bridge "
        "oscillations"
    )
    checks: dict[tuple[str, float], PsdLimitResult] = {}
    if limit is None:
        not_checked = (
            "not checked: no UTACV curve is shipped (its break points are not in the "
            "paper's extracted text); pass one with `--limit-curve FILE.csv` "
            "(frequency_hz,psd in (m/s^2)^2/Hz)"
        )
        return Finding(title, paper, [not_checked], "not assessed (no limit curve given)"), checks
    g = data.grid
    rows = []
    for surface in ("ground", "bridge"):
        for w in g.wind_speeds:
            f, pxx = data.psd[(surface, w)]
            res = psd_limit_check(f, pxx.mean(axis=0), *limit)
            checks[(surface, w)] = res
            rows.append(
                f"{surface} {w:g} m/s: {'passes' if res.passed else 'fails'}, worst ratio "
                f"{_fmt(res.worst_ratio)} at {_fmt(res.worst_frequency_hz)} Hz"
                + (
                    ""
                    if res.passed
                    else "; exceeds in "
                    + ", ".join(f"{a:.2g}-{b:.2g} Hz" for a, b in res.exceeding_bands_hz)
                )
            )
    bridge_checks = [checks[("bridge", w)] for w in g.wind_speeds]
    fails_low = [(not r.passed) and r.worst_frequency_hz < LOW_BAND_HZ for r in bridge_checks]
    if all(fails_low):
        verdict = "agrees"
    elif any(not r.passed for r in bridge_checks):
        verdict = "partly"
    else:
        verdict = "does not agree"
    finding = Finding(
        title,
        paper,
        ["limit check of the seed-mean PSD (`psd_limit_check`): " + rows[0], *rows[1:]],
        verdict,
        "Verdict rule: agrees if every bridge case fails with its worst exceedance below "
        "1 Hz (partly: fails elsewhere). The curve is the one passed with "
        "--limit-curve, not necessarily the paper's.",
    )
    return finding, checks


def _observations(data: StudyData) -> list[str]:
    """Checks of the model's validity and of sensitivities that the findings depend on."""
    g = data.grid
    cfg = g.config
    nominal = cfg.vehicle.nominal_gap_m
    gaps = []
    for surface in ("ground", "bridge"):
        for w in g.wind_speeds:
            gmin = min(
                float(r["gap_min"]) for r in data.runs if r["surface"] == surface and r["wind"] == w
            )
            gaps.append(f"{surface} {w:g} m/s: {1e3 * gmin:.1f} mm")
    closed = [r for r in data.runs if float(r["gap_min"]) <= 0.0]
    where = sorted({(str(r["surface"]), float(r["wind"])) for r in closed})
    out = [
        f"EMS gap (nominal {1e3 * nominal:g} mm): smallest gap over all speeds and seeds: "
        + ", ".join(gaps)
        + f". Crossings with a gap <= 0 (magnet on the rail, outside the linearised EMS model): "
        f"{len(closed)} of {len(data.runs)}"
        + ("" if not where else " (" + ", ".join(f"{s_} {w:g} m/s" for s_, w in where) + ")")
        + ". The passive EMS spring also carries the mean wind load, which a gap controller with "
        "integral action would take off.",
    ]
    bridge = paper_bridge(cfg.bridge)
    heave = [m.frequency_hz for m in utm01_modes(cfg.vehicle) if m.name == "cabin heave"]
    torsion = [
        f
        for n, f in zip(bridge.mode_names, bridge.frequencies_hz, strict=True)
        if n.startswith("T1")
    ]
    if heave and torsion:
        f_t = float(torsion[0])
        f, _ = data.psd[("bridge", 0.0)]
        j = int(np.argmin(np.abs(f - f_t)))
        ratios = [
            f"{w:g} m/s: "
            + _fmt(
                float(
                    data.psd[("bridge", w)][1].mean(axis=0)[j]
                    / data.psd[("ground", w)][1].mean(axis=0)[j]
                )
            )
            for w in g.wind_speeds
        ]
        out.append(
            f"The first torsional bridge mode ({f_t:.3f} Hz) lies "
            f"{100 * (f_t / heave[0] - 1):.0f} % above the cabin heave mode ({heave[0]:.3f} Hz), "
            f"and the rails sit {cfg.deck.track_eccentricity_m:g} +- 1 m off the girder axis, so "
            "deck torsion moves them vertically. Cabin PSD at "
            f"{f[j]:.2f} Hz at {g.focus_speed_kmh:g} km/h, bridge / ground: "
            + ", ".join(ratios)
            + ". Where this ratio is large the wind-driven torsion shakes the cabin near its own "
            "resonance, a result that depends on the assumed torsional inertia and moment slope "
            "of the deck (README).",
        )
    rows = [
        f"{s_} {w:g} m/s: {_fmt(float(np.mean(_values(data, s_, w, g.focus_speed_kmh, 'awk'))))}"
        for s_ in ("ground", "bridge")
        for w in g.wind_speeds
    ]
    out.append(
        f"ISO 2631-1 Wk-weighted RMS of the cabin vertical acceleration over the whole run at "
        f"{g.focus_speed_kmh:g} km/h (m/s^2): " + ", ".join(rows) + "; Wk weights the "
        "bridge-induced band below 1 Hz down (|Wk| = 0.48 at 1 Hz and falls below), so the "
        "weighted figures differ less than the RMS.",
    )
    return out


def _hump_text(f_hump: float, prominence: float) -> str:
    if not math.isfinite(f_hump):
        return "n/a"
    if prominence == 0.0:
        return f"none (maximum on the band edge, {f_hump:.2f} Hz)"
    return f"{f_hump:.2f} Hz (x{prominence:.2g})"


def _speed_parameters(grid: ReproductionGrid, speed_kmh: float) -> str:
    """alpha_k = k c / (2 f_k L) of the vertical main-span modes (Fryba 1972)."""
    p = grid.config.bridge
    c = speed_kmh / 3.6
    parts = []
    for k, f in enumerate(p.vertical_hz, start=1):
        parts.append(f"V{k} ({f:g} Hz) alpha = {k * c / (2.0 * f * p.main_span_m):.3f}")
    return ", ".join(parts)


def _onset(v: FloatArray, dmf: FloatArray) -> float:
    above = np.flatnonzero(dmf >= DMF_ONSET)
    return float(v[above[0]]) if above.size else math.nan


def _cv(values: FloatArray) -> float:
    return float(np.std(values) / np.mean(values)) if values.size >= 2 else math.nan
