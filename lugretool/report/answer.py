"""What the protocol report leads with: which assumption of the simulated bench moves which of
the paper's findings, as measured.

The figures are from 292 runs of the paper's protocol (5 gain sets of 300 s, seed 0, noise on),
varying the preset's assumptions one at a time and in combinations, judged by
:func:`lugretool.sim.findings.paper_findings` (docs/model.md section 6 has the table and how to
run it again with ``lugretool sweep``).
"""

from __future__ import annotations

from typing import Any

#: (assumption: the preset's value -> values tried, what it moves, as measured)
ASSUMPTIONS: tuple[tuple[str, str], ...] = (
    (
        "valve spool: instant -> 200, 100, 50, 25 Hz",
        "peak error (3): 0.6 -> 2.3, 7.1, 13.8, 26.2 mm; a 200/s rate limit at 100 Hz: 15.5 mm",
    ),
    ("differentiator cutoff: 60 -> 40, 24, 15 Hz", "peak error (3): 0.6 -> 4.7, 15.7, 31.5 mm"),
    ("position noise: 0.02 -> 0.2, 0.5 mm rms", "peak error (3): 0.6 -> 9.0, 24.1 mm"),
    ("loop delay: 0 -> 1, 3, 5 periods", "peak error (3): 0.6 -> 1.6, 9.4, 14.4 mm (not enough alone)"),
    ("observer gain mu0: 10 -> 1 1/s", "removes the cm-level peak on a rig-like bench (3.4 mm)"),
    ("bench viscous friction sigma2: 89.9 -> 0 N s/m", "reversals (4): worst errors at reversals in every set"),
    (
        "pressure sensors, supply, qmax, bench sigma0/sigma1, gamma, chi",
        "nothing (peak 0.4-1.1 mm); no chi makes sigma2_hat reach 0 (6)",
    ),
)

#: why findings 2, 4 and 6 cannot hold on a valve, sensor or gain variant of the preset
CANNOT = (
    "2 (overcompensation): without compensation the errors are the friction lag (Fc + sigma2 v)/(KD lambda), "
    "39-141 mm rms on every bench; compensation adds about 930 N s/m of damping, so the fixed phase is "
    "3-20 times better unless the bench's friction is lower than the identified map.",
    "4 (errors at reversals): uncompensated, the error is a viscous lag that peaks at full speed "
    "(sigma2 v = 72 N at 0.8 m/s against Fc 64 N); only a bench with sigma2 near 0 turns it. Judged per "
    "phase, the preset's adaptive phase holds it.",
    "6 (sigma2_hat to 0 for set 5): s2h' = -chi v s falls only while the piston leads the reference; "
    "valve lag, delay and filtering make it lag, so sigma2_hat rises.",
)


def bench_name(setup: Any) -> str | None:
    """The preset whose bench (plant) ``setup`` simulates, if it is one."""
    from lugretool.params.presets import NAMES, get

    for name in NAMES:
        if get(name).plant == setup.plant:
            return name
    return None


def lead(page: Any, findings: list[dict], setup: Any) -> None:
    """The answer first: how many findings hold here, which assumption moves which finding,
    and why three of them cannot hold on this model."""
    judged = [f for f in findings if f["holds"] is not None]
    held = [i + 1 for i, f in enumerate(findings) if f["holds"]]
    name = bench_name(setup)
    bench = f"the preset {name}" if name else "this bench"
    page.heading("The answer first")
    page.text(
        f"On {bench}, {len(held)} of the {len(judged)} findings judged hold"
        + (f" (findings {', '.join(map(str, held))})" if held else "")
        + ". The preset sobczyk2016 simulates an ideal bench: an instant valve and a 60 Hz "
        "differentiator on 20 um of position noise, so it tracks to 0.6 mm, 50 times closer than the "
        "paper's 29 mm. Only the peak error (finding 3) moves with the bench's electronics; "
        "'stiction stops the piston short' (1) and 'sigma1_hat rises' (5) hold on every bench tried. "
        "Measured over 292 runs of this protocol, one assumption at a time:"
    )
    page.table(["assumption: preset -> tried", "what it moves (finding)"], [list(row) for row in ASSUMPTIONS])
    page.text(
        "The rig-like preset sobczyk2016-rig (lugretool simulate --preset sobczyk2016-rig: a 100 Hz, "
        "rate-limited spool, 0.1 mm of position noise, 16/12-bit ADCs, 40 Hz differentiator, one period of "
        "delay; lugretool params show --preset sobczyk2016-rig gives each value's source) reaches 24 mm and "
        "holds findings 1, 3 and 5. Its cm-level error is a valve limit cycle fed by the growing mu0 "
        "sigma1_hat, mid-stroke, not the paper's errors at reversals. The other three cannot hold on this "
        "model with the paper's friction map:"
    )
    for line in CANNOT:
        page.text(line)
