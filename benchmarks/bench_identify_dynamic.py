"""Dynamic-friction identification speed: identify dynamic on a 30 s presliding log, and a
grey-box fit of two plant parameters on a 60 s tracking log.

Simulates the two logs once (the presliding programme with seven cycles per level, 30.6 s;
the paper's sine tracking test for 60 s, gain set 1), then times, several times each, the whole
library call (read the MCAP, fit, write the plant file; no report): ``identify_dynamic`` and
``identify_greybox --fit sigma0,valve.fill_1.max_flow`` started 30 % off. Prints the medians,
the recovered values and the ratio to the targets: 10 s and 30 s.

    python benchmarks/bench_identify_dynamic.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from lugretool.identify.dynamic import identify_dynamic
from lugretool.identify.greybox import identify_greybox, with_values
from lugretool.params import PLANT_GROUPS, preset, save_setup
from lugretool.params.presets import with_gain_set
from lugretool.sim import scenarios
from lugretool.sim.protocol import run_scenario

DYNAMIC_TARGET = 10.0  # s, 30 s presliding log
GREYBOX_TARGET = 30.0  # s, 2 parameters on a 60 s tracking log


def _median(fn, repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    setup = with_gain_set(preset("sobczyk2016"), 1)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        program = scenarios.presliding(setup.plant.friction.static_friction, setup.plant.cylinder.area, cycles=7)
        run_scenario(setup, program, tmp / "pre", seed=1)
        run_scenario(setup, scenarios.tracking(duration=60.0), tmp / "trk", seed=1)
        start = with_values(setup, ["friction.sigma0", "valve.fill_1.max_flow"], [5e4 * 1.3, 7e-3 * 0.7])
        save_setup(start, tmp / "start.toml", groups=PLANT_GROUPS)
        # one untimed call of each compiles (or loads) the numba kernels
        identify_dynamic([tmp / "pre" / "log.mcap"], out=tmp / "d.toml")

        def dynamic():
            return identify_dynamic([tmp / "pre" / "log.mcap"], out=tmp / "d.toml")

        def greybox():
            return identify_greybox(
                [tmp / "trk" / "log.mcap"],
                ["sigma0", "valve.fill_1.max_flow"],
                plant=tmp / "start.toml",
                out=tmp / "g.toml",
                keep_undetermined=True,
            )

        t_dynamic, r_dynamic = _median(dynamic, args.repeats)
        t_greybox, r_greybox = _median(greybox, args.repeats)
    duration = program.times[-1] + 1e-3
    print(
        f"identify dynamic, {duration:.1f} s presliding log: median {t_dynamic:.2f} s "
        f"(target {DYNAMIC_TARGET:g} s, ratio {t_dynamic / DYNAMIC_TARGET:.2f})"
    )
    for p in r_dynamic.parameters:
        print(f"    {p.name} = {p.value:.6g} {p.unit} (95 % CI {p.ci95[0]:.6g} .. {p.ci95[1]:.6g})")
    print(
        f"identify greybox, 2 parameters, 60 s tracking log: median {t_greybox:.2f} s "
        f"(target {GREYBOX_TARGET:g} s, ratio {t_greybox / GREYBOX_TARGET:.2f})"
    )
    for p in r_greybox.parameters:
        print(f"    {p.name} = {p.fitted:.6g} {p.unit} (truth {5e4 if 'sigma0' in p.name else 7e-3:g})")


if __name__ == "__main__":
    main()
