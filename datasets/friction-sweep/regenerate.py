"""Regenerate the reference friction-sweep log: python datasets/friction-sweep/regenerate.py

Runs `lugretool simulate --scenario friction-sweep --speeds 0.012,0.025,0.2,0.35 --substeps 4
--seed 0` on the sobczyk2016 bench and keeps the channels a rig records (the true_* plant
state, the differentiated signals and the observer's estimates are left out to keep the
file small). The scenario's
metrics.json, with the plateaus it commanded, is written beside the log.
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from lugretool.commands.simulate import simulate_command
from lugretool.logs import read_log, write_log

HERE = Path(__file__).resolve().parent
# what the sensors and the controller output give; velocity and acceleration are derived
CHANNELS = ("position", "pressure_1", "pressure_2", "valve_command", "position_ref", "velocity_ref", "mode")


def main() -> None:
    with tempfile.TemporaryDirectory() as scratch:
        simulate_command(Path(scratch), scenario="friction-sweep", speeds="0.012,0.025,0.2,0.35", seed=0, substeps=4)
        log = read_log(Path(scratch) / "log.mcap")
        columns = {"time_ns": log.time_ns, **{name: log[name] for name in CHANNELS}}
        # the shipped logs are JSON MCAP (readable as text in any MCAP viewer); keep them so
        write_log(columns, HERE / "log.mcap", parameters=log.parameters, message_encoding="json")
        shutil.copyfile(Path(scratch) / "metrics.json", HERE / "metrics.json")


if __name__ == "__main__":
    main()
