"""Sweeps with fewer distinct plateau speeds than map parameters are refused.

Three reference speeds in both directions give six plateaus but only three values of |v|, which
cannot determine the four parameters of the static map (Fc, Fs, vs, sigma2). Before the speeds
were counted with a tolerance, the +-v plateaus' noise-sized difference in mean speed made them
six "distinct" speeds, and ``--speeds 0.01,0.05,0.2`` returned Fs = 398.9 N (CI 398.88..398.93)
for a truth of 75 N.
"""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from lugretool.cli import app
from lugretool.commands.simulate import simulate_command
from lugretool.identify.staticmap import distinct_speeds


def test_distinct_speeds_by_hand():
    # +-0.01 with noise-sized differences are one speed; 0.05 and 0.2 one each
    assert distinct_speeds(np.array([0.009997, -0.009994, 0.05001, -0.04998, 0.2, -0.19999])) == 3
    # within 5 % of a group's first speed is in the group; groups do not chain
    assert distinct_speeds(np.array([0.100, 0.104, 0.108, 0.112])) == 2
    assert distinct_speeds(np.array([0.100, 0.106])) == 2
    assert distinct_speeds(np.array([])) == 0
    # the default sweep's nine speeds stay nine, and a dense sweep 9.5 % apart keeps all 30
    assert distinct_speeds(np.array([0.004, 0.008, 0.015, 0.025, 0.04, 0.07, 0.12, 0.2, 0.35])) == 9
    assert distinct_speeds(np.geomspace(0.01, 0.14, 30)) == 30


@pytest.mark.parametrize("speeds", ["0.01,0.05,0.2", "0.01,0.03,0.2"])
def test_three_speed_sweeps_are_refused(tmp_path, speeds):
    simulate_command(tmp_path / "sim", scenario="friction-sweep", speeds=speeds, seed=0)
    res = CliRunner().invoke(
        app, ["identify", "friction", str(tmp_path / "sim" / "log.mcap"), "--out", str(tmp_path / "p.toml")]
    )
    assert res.exit_code == 1, res.output
    assert "static_friction" in res.output and "stribeck_velocity" in res.output
    assert "only 3 distinct plateau speeds" in res.output
    assert not (tmp_path / "p.toml").exists()
