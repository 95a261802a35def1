"""The paper's findings (docs/model.md section 6) judged on simulated runs of the protocol."""

from __future__ import annotations

import numpy as np

from lugretool.control import Mode
from lugretool.sim.run import SimulationResult

#: how long the paper adapts: 300 s runs, adaptation from 30 s [s]
PAPER_ADAPTIVE_SECONDS = 270.0


def verdict(finding: dict) -> str:
    """``yes``, ``no`` or ``not judged`` (the run is too short for the finding)."""
    holds = finding["holds"]
    return "not judged" if holds is None else ("yes" if holds else "no")


#: the short name of each finding, for the terminal (the report gives the whole sentence)
SHORT = {
    "without compensation, stiction stops the piston short at reversals": "stiction stops the piston short",
    "compensation with the nominal estimates overcompensates: errors grow": "nominal estimates overcompensate",
    "with adaptation, the smallest peak error (last window) is the paper's, within 50 %": "adaptive peak 29 mm +-50 %",
    "largest errors occur at reversals": "largest errors at reversals",
    "sigma1_hat rises monotonically in every gain set": "sigma1_hat rises",
    "for gain set 5, sigma2_hat falls to its lower bound 0": "set 5: sigma2_hat falls to 0",
}


def format_finding(finding: dict, width: int = 100) -> str:
    """One short line (about ``width`` characters at most): the finding's short name, whether it
    holds, and the simulated figure in brief; the report has the paper's figure and the details."""
    name = SHORT.get(finding["finding"], finding["finding"])
    brief = finding.get("brief") or finding["simulated"]
    if finding["holds"] is None:
        line = f"{name}: {brief}"
    else:
        line = f"{name}: {verdict(finding)}, {brief}"
    return line if len(line) <= width else line[: width - 3].rstrip(" ,;") + "..."


def _span_of(fractions: list[float]) -> str:
    """``60-100`` (percent), or ``100`` when they all agree."""
    low, high = f"{100 * min(fractions):.0f}", f"{100 * max(fractions):.0f}"
    return low if low == high else f"{low}-{high}"


def reversal_share(result: SimulationResult, where: np.ndarray) -> float | None:
    """Share of the worst 1 % tracking errors of the samples ``where`` (one phase) that fall
    where |v_ref| is below half its peak; the phase's first reference cycle (pi s, its
    transient) is left out. None when less than one cycle remains."""
    index = np.flatnonzero(where)
    if index.size == 0:
        return None
    t = result.time[index]
    keep = index[t >= t[0] + np.pi]
    if keep.size * result.setup.controller.control_period < np.pi:
        return None
    speed = np.abs(result["velocity_ref"][keep])
    error = np.abs(result.tracking_error[keep])
    worst = error >= np.quantile(error, 0.99)
    return float(np.mean(speed[worst] < 0.5 * speed.max()))


def _span(low: float, high: float) -> str:
    """``31.9`` when both ends read the same at one decimal, else ``28.1 to 31.9``."""
    a, b = f"{low:.1f}", f"{high:.1f}"
    return a if a == b else f"{a} to {b}"


def _whole_span(low: float, high: float) -> str:
    """``32`` when both ends round to the same whole number, else ``28-32``."""
    a, b = f"{low:.0f}", f"{high:.0f}"
    return a if a == b else f"{a}-{b}"


def _not_judged(finding: str, paper: str, why: str) -> dict:
    return {"finding": finding, "paper": paper, "simulated": f"not judged: {why}", "holds": None}


def paper_findings(metrics: dict[int, dict], results: dict[int, SimulationResult]) -> list[dict]:
    """Each finding of the paper (docs/model.md section 6) with the simulated figure and a verdict.

    ``holds`` is True or False, or None ("not judged") when the runs lack the phase the finding
    needs: e.g. no 15 s window lies in the adaptive phase of a short run.
    """
    findings = []
    numbers = sorted(metrics)

    def phase(n: int, mode: Mode) -> np.ndarray:
        return results[n]["mode"] == mode

    def adaptive_seconds(n: int) -> float:
        r = results[n]
        return float(np.count_nonzero(phase(n, Mode.ADAPTIVE)) * r.setup.controller.control_period)

    def adaptive_windows(n: int) -> list[dict]:
        start = results[n].setup.controller.adaptation_start
        return [w for w in metrics[n]["windows"] if w["start"] >= start - 1e-9]

    # 1. no compensation: the piston stops short of the reference at reversals
    name, paper = "without compensation, stiction stops the piston short at reversals", "qualitative (Sec. 5)"
    shortfalls = []
    for n in numbers:
        r = results[n]
        sel = phase(n, Mode.NONE)
        if np.count_nonzero(sel) * r.setup.controller.control_period < np.pi:  # not one reference cycle
            continue
        ref, pos = r["position_ref"][sel], r["position"][sel]
        shortfalls.append(float(max(ref.max() - pos.max(), pos.min() - ref.min())))
    if len(shortfalls) == len(numbers):
        findings.append(
            {
                "finding": name,
                "paper": paper,
                "simulated": f"turning points short by {_span(1e3 * min(shortfalls), 1e3 * max(shortfalls))} mm "
                "(no-compensation phase)",
                "brief": f"{_whole_span(1e3 * min(shortfalls), 1e3 * max(shortfalls))} mm short",
                "holds": bool(min(shortfalls) > 1e-3),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "the no-compensation phase is shorter than a reference cycle"))
    # 2. nominal estimates overcompensate: errors grow from the uncompensated to the fixed phase
    name = "compensation with the nominal estimates overcompensates: errors grow"
    paper = "rms error grows from 0-15 s (no compensation) to 15-30 s (fixed estimates)"
    rms = {}
    for n in numbers:
        error = results[n].tracking_error
        none, fixed = phase(n, Mode.NONE), phase(n, Mode.FIXED)
        if np.any(none) and np.any(fixed):
            rms[n] = (float(np.sqrt(np.mean(error[none] ** 2))), float(np.sqrt(np.mean(error[fixed] ** 2))))
    if len(rms) == len(numbers):
        findings.append(
            {
                "finding": name,
                "paper": paper,
                "simulated": "; ".join(f"set {n}: {1e3 * a:.1f} -> {1e3 * b:.1f} mm rms" for n, (a, b) in rms.items()),
                "brief": "fixed/none rms " + ", ".join(f"{b / a:.2f}" for a, b in rms.values()) + " (grows above 1)",
                "holds": bool(all(b > a for a, b in rms.values())),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "the run lacks the no-compensation or the fixed-estimates phase"))
    # 3. smallest peak with adaptation (last window, which must lie in the adaptive phase)
    name = "with adaptation, the smallest peak error (last window) is the paper's, within 50 %"
    paper = "29 mm (7.3 % of the amplitude)"
    if all(adaptive_windows(n) for n in numbers):
        last_peaks = {n: adaptive_windows(n)[-1]["peak_error"] for n in numbers}
        best = min(last_peaks, key=last_peaks.__getitem__)
        findings.append(
            {
                "finding": name,
                "paper": paper,
                "simulated": f"{1e3 * last_peaks[best]:.1f} mm (gain set {best}, last window)",
                "brief": f"{1e3 * last_peaks[best]:.1f} mm (set {best})",
                "holds": bool(abs(last_peaks[best] - 0.029) <= 0.5 * 0.029),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "no 15 s window lies in the adaptive phase"))
    # 4. largest errors at reversals, "with or without compensation": judged in each phase of
    # the schedule apart (pooled, the uncompensated phase's errors, 10-100 times the others,
    # would decide alone), each phase's first reference cycle (its transient) left out
    name, paper = "largest errors occur at reversals", "qualitative (Sec. 5), with or without compensation"
    by_phase: dict[str, list[float]] = {}
    for mode, label in ((Mode.NONE, "no compensation"), (Mode.FIXED, "fixed"), (Mode.ADAPTIVE, "adaptive")):
        shares = []
        for n in numbers:
            share = reversal_share(results[n], phase(n, mode))
            if share is not None:
                shares.append(share)
        if len(shares) == len(numbers):
            by_phase[label] = shares
    if by_phase:
        held = [label for label, shares in by_phase.items() if min(shares) > 0.5]
        findings.append(
            {
                "finding": name,
                "paper": paper,
                "simulated": "share of the worst 1 % errors at |v_ref| < half its peak, per gain set: "
                + "; ".join(f"{label} " + ", ".join(f"{100 * f:.0f} %" for f in s) for label, s in by_phase.items()),
                "brief": f"holds in {len(held)} of {len(by_phase)} phases" + (f" ({', '.join(held)})" if held else ""),
                "phases": {label: min(s) > 0.5 for label, s in by_phase.items()},
                "holds": len(held) == len(by_phase),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "no phase of the schedule lasts two reference cycles"))
    # 5. sigma1_hat rises monotonically in every gain set
    name, paper = "sigma1_hat rises monotonically in every gain set", "monotonic rise (Fig. 6)"
    fractions = [metrics[n]["estimates"]["sigma1_hat"]["rising_window_fraction"] for n in numbers]
    if all(f == f for f in fractions):  # NaN: fewer than two adaptive windows to compare
        findings.append(
            {
                "finding": name,
                "paper": paper,
                "simulated": "share of adaptive windows whose mean rose over the previous one: "
                + ", ".join(f"{100 * f:.0f} %" for f in fractions),
                "brief": f"rises in {_span_of(fractions)} % of adaptive windows",
                "holds": bool(min(fractions) == 1.0),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "fewer than two 15 s windows lie in the adaptive phase"))
    # 6. gain set 5: sigma2_hat falls to its lower bound
    if 5 in metrics:
        name, paper = "for gain set 5, sigma2_hat falls to its lower bound 0", "reaches 0"
        est = metrics[5]["estimates"]["sigma2_hat"]
        figure = f"final {est['final']:.3g} N s/m, minimum {est['min']:.3g} N s/m"
        if est["first_time_at_lower_bound"] is not None:
            findings.append({"finding": name, "paper": paper, "simulated": figure, "holds": True})
        elif adaptive_seconds(5) < PAPER_ADAPTIVE_SECONDS:
            findings.append(
                _not_judged(
                    name,
                    paper,
                    f"the adaptive phase lasts {adaptive_seconds(5):.4g} s, the paper's "
                    f"{PAPER_ADAPTIVE_SECONDS:g} s ({figure})",
                )
            )
        else:
            findings.append({"finding": name, "paper": paper, "simulated": figure, "holds": False})
    return findings
