"""One line per controller a run uses: which law, which gains, which schedule, and where they came
from (``validate``, ``replay``, ``simulate`` and ``check`` print it, and their JSON and reports carry it)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from lugretool.params.axis import PositionController
from lugretool.params.files import preset
from lugretool.params.presets import GAIN_SETS


def describe_controller(controller: Any, origin: str, schedule: str = "") -> str:
    """One line saying which controller (and schedule) a run uses and where it came from, e.g.
    ``controller: preset sobczyk2016, gain set 1 (the log carries none); schedule 15/30 s``."""
    if isinstance(controller, PositionController):
        c = controller
        return (
            f"controller: {origin}, linear position law (kp {c.position_gain:g} 1/s, kv {c.velocity_gain:g} V/(m/s), "
            f"saturation {c.command_limit:g} V, output gain {c.output_gain:.6g} N/V, loop delay {c.loop_delay})"
        )
    gains = (controller.sliding_gain, controller.damping_gain)
    number = next((i + 1 for i, g in enumerate(GAIN_SETS) if g == gains), None)
    what = f"gain set {number}" if number is not None else "gains"
    what += f" (lambda {gains[0]:g} 1/s, KD {gains[1]:g} N s/m)"
    text = f"controller: {origin}, {what}"
    sched = schedule or (
        f"schedule {controller.compensation_start:g}/{controller.adaptation_start:g} s (compensation/adaptation start)"
    )
    return f"{text}; {sched}"


def describe_gain_sets(
    setup: Any,
    preset_name: str,
    plant_file: Any = None,
    controller_file: Any = None,
    numbers: Sequence[int] | None = None,
) -> str:
    """The line of a simulation of Table 1's gain sets ``numbers`` (None: all): which controller
    and schedule its runs use and where they came from (``simulate``, and ``check``'s simulate
    entries). ``plant_file`` and ``controller_file`` are the parameter files read over the preset
    ``preset_name``, if any."""
    if controller_file is not None:
        origin = str(controller_file)
    elif setup.controller == preset(preset_name).controller:
        origin = f"preset {preset_name}" + (f" ({plant_file} holds none)" if plant_file is not None else "")
    else:
        origin = str(plant_file)
    chosen = list(numbers or range(1, len(GAIN_SETS) + 1))
    sets = ("gain set " if len(chosen) == 1 else "gain sets ") + ", ".join(str(n) for n in chosen)
    c = setup.controller
    return (
        f"controller: {origin}, with the lambda and KD of Table 1's {sets}; "
        f"schedule {c.compensation_start:g}/{c.adaptation_start:g} s (compensation/adaptation start)"
    )
