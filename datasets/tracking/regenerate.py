"""Regenerate the reference tracking log: python datasets/tracking/regenerate.py

Simulates gain set 5 of Table 1 on the sobczyk2016 bench for 16 s with the schedule
compressed (compensation from 4 s, adaptation from 8 s), seed 0, sensor noise on, and keeps
the channels a real rig logs plus the controller's estimates (the true_* signals and the
observer's internals are left out to keep the file small).
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

from lugretool.commands.simulate import simulate_command
from lugretool.logs import read_log, write_log
from lugretool.params import preset, save_setup
from lugretool.params.presets import with_gain_set

HERE = Path(__file__).resolve().parent
CHANNELS = (
    "position",
    "velocity",
    "acceleration",
    "pressure_1",
    "pressure_2",
    "valve_command",
    "position_ref",
    "velocity_ref",
    "acceleration_ref",
    "jerk_ref",
    "mode",
    "sigma0_hat",
    "sigma1_hat",
    "sigma2_hat",
)


def main() -> None:
    base = with_gain_set(preset("sobczyk2016"), 5)
    controller = dataclasses.replace(base.controller, compensation_start=4.0, adaptation_start=8.0)
    controller_file = HERE / "controller.toml"
    save_setup(
        dataclasses.replace(base, controller=controller),
        controller_file,
        groups=("controller",),
        header="Controller of the reference tracking dataset, as the log stores it (its metadata's\n"
        "controller group): the sobczyk2016 preset with gain set 5 of Table 1 (lambda 90 1/s,\n"
        "KD 30 N s/m) and the schedule compressed (compensation from 4 s, adaptation from 8 s).",
    )
    with tempfile.TemporaryDirectory() as scratch:
        # 4 RK4 substeps: the default when this dataset was made (now 2)
        simulate_command(
            Path(scratch), gain_set="5", duration=16.0, seed=0, controller_file=controller_file, substeps=4
        )
        log = read_log(Path(scratch) / "gain_set_5" / "log.mcap")
        columns = {"time_ns": log.time_ns, **{name: log[name] for name in CHANNELS}}
        # the shipped logs are JSON MCAP (readable as text in any MCAP viewer); keep them so
        write_log(columns, HERE / "log.mcap", parameters=log.parameters, message_encoding="json")


if __name__ == "__main__":
    main()
