"""Parameters: frozen, validated records, their TOML files and the built-in presets.

- :mod:`~lugretool.params.records`: the records (``Cylinder``, ``Air``, ``Valve``,
  ``Friction``, ``Sensors``, ``Controller``, ``Simulation``, ``Plant``, ``Setup``), SI inside;
- :mod:`~lugretool.params.files`: their dict and TOML forms (units and sources as comments),
  the parameters a log carries, and the presets by name;
- :mod:`~lugretool.params.presets`: the built-in parameter sets (``sobczyk2016``) and Table 1's
  gain sets;
- :mod:`~lugretool.params.show`: the table of ``lugretool params show`` and the file of
  ``params init``.

The names of the first two are exported here.
"""

from lugretool.params.files import (
    checked_log_parameters,
    load_setup,
    preset,
    preset_names,
    preset_sources,
    record_from_dict,
    record_to_dict,
    save_setup,
    setup_from_dict,
    setup_to_dict,
    setup_to_toml,
)
from lugretool.params.records import (
    ADAPTATION_LAWS,
    ALL_GROUPS,
    DIFFERENTIATORS,
    FRICTION_MODELS,
    PLANT_GROUPS,
    Air,
    Controller,
    Cylinder,
    Friction,
    Plant,
    Sensors,
    Setup,
    Simulation,
    Valve,
    ValveProcess,
    flatten,
)

__all__ = [
    "ADAPTATION_LAWS",
    "ALL_GROUPS",
    "DIFFERENTIATORS",
    "FRICTION_MODELS",
    "PLANT_GROUPS",
    "Air",
    "Controller",
    "Cylinder",
    "Friction",
    "Plant",
    "Sensors",
    "Setup",
    "Simulation",
    "Valve",
    "ValveProcess",
    "checked_log_parameters",
    "flatten",
    "load_setup",
    "preset",
    "preset_names",
    "preset_sources",
    "record_from_dict",
    "record_to_dict",
    "save_setup",
    "setup_from_dict",
    "setup_to_dict",
    "setup_to_toml",
]
