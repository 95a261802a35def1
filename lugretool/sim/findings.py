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


def format_finding(finding: dict) -> str:
    """One line: the finding, the paper's figure, the simulated one and whether it holds (or why
    it is not judged)."""
    head = f"{finding['finding']} | paper: {finding['paper']}"
    if finding["holds"] is None:
        return f"{head} | {finding['simulated']}"
    return f"{head} | simulated: {finding['simulated']} | holds: {verdict(finding)}"


def _span(low: float, high: float) -> str:
    """``31.9`` when both ends read the same at one decimal, else ``28.1 to 31.9``."""
    a, b = f"{low:.1f}", f"{high:.1f}"
    return a if a == b else f"{a} to {b}"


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
                "holds": bool(abs(last_peaks[best] - 0.029) <= 0.5 * 0.029),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "no 15 s window lies in the adaptive phase"))
    # 4. largest errors at reversals (the start-up transient of the first cycle left out)
    name, paper = "largest errors occur at reversals", "qualitative (Sec. 5)"
    at_reversal = []
    for n in numbers:
        r = results[n]
        settled = r.time >= r.time[0] + np.pi
        if np.count_nonzero(settled) * r.setup.controller.control_period < np.pi:  # not one cycle after it
            continue
        speed = np.abs(r["velocity_ref"][settled])
        error = np.abs(r.tracking_error[settled])
        worst = error >= np.quantile(error, 0.99)
        at_reversal.append(float(np.mean(speed[worst] < 0.5 * speed.max())))
    if len(at_reversal) == len(numbers):
        findings.append(
            {
                "finding": name,
                "paper": paper,
                "simulated": "share of the worst 1 % errors at |v_ref| < half its peak: "
                + ", ".join(f"{100 * f:.0f} %" for f in at_reversal),
                "holds": bool(min(at_reversal) > 0.5),
            }
        )
    else:
        findings.append(_not_judged(name, paper, "the run is shorter than one reference cycle after the start-up"))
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
